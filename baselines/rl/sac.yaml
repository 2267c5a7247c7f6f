# SAC hyper-parameters for `trax-gym train --algo sac`, keyed by training target (see ppo.yaml).
default:
  total_timesteps: 300000
  n_envs: 2
  observation: v1
  action_low: [0.0, -0.15]
  action_high: [0.20, 0.15]
  net_arch: [64, 64]
  algo_kwargs:
    learning_rate: 0.0003
    buffer_size: 200000
    learning_starts: 10000
    batch_size: 256
    tau: 0.005
    gamma: 0.99
    train_freq: 1                 # every step of the 2 envs (2 transitions) ...
    gradient_steps: 1             # ... one gradient step (4 transitions per step learnt too slowly)
  eval_freq: 25000
  eval_episodes: 6
  checkpoint_freq: 25000
  curve_scenarios: []             # the learning curve's fixed worlds (eval/curve.csv); empty: none,
                                  # or for a buildings-train target 12 feasible test-split worlds
  curve_freq: 50000
  curve_time_limit: 90.0          # [s] a curve episode still driving then is a timeout (routes: 20-40 s)
  randomise:                      # domain randomisation of the training episodes, trax_gym.rl.randomise
    enabled: false                # off by default; evaluation and the benchmark never randomise.
    # Each episode draws its chair uniformly in these [low, high] from the episode's reset seed
    # (a stream of its own); the module docstring gives each range's source.
    speed_gain: [0.85, 1.15]      # K: factor on V(u1) = exp(A1 + A2 u1), over the per-drive factor
    time_constant: [0.2, 1.1]     # T: the speed's first-order lag tau [s]
    ramp_rate: [0.5, 1.1]         # the small-u1 linear acceleration [m/s^2]
    lock_scale: [0.85, 1.05]      # factor on each side's tansig (4.5) (C1, C4), right and left drawn apart
    u1_coupling: [1.0, 3.0]       # k of the u1 cross-coupling of the steering
    steering_delay: [0.1, 0.35]   # u2 to the wheels moving [s]
    slew_rate: [0.55, 1.3]        # front wheels' rate [rad/s]
    drift_std: [0.005, 0.02]      # straight-line drift [rad]
    max_drop: [0.2, 0.45]         # speed lost at full lock (tip-over protection)
    turn_delay: [0.1, 0.9]        # u2 to the slow-down [s]
    range_noise_std: [0.005, 0.03]      # laser range noise [m]
    phantom_probability: [0.0, 0.003]   # laser reflections per beam and scan
    dropout_probability: [0.0, 0.02]    # laser beams without echo (read max range)
    radius_scale: [0.998, 1.002]  # true/nominal wheel radius, per wheel: the calibration's residual
    track_scale: [0.995, 1.005]   # true/nominal track

StraightCorridor:
  total_timesteps: 100000

StraightCorridor+LTurn:
  total_timesteps: 300000
