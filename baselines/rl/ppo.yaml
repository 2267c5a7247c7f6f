# PPO hyper-parameters for `trax-gym train --algo ppo`, keyed by training target.
# 'default' applies to every target; a section named after the target (scenario names joined by
# '+', e.g. 'StraightCorridor+LTurn', or 'ladder') overrides it. Fields: trax_gym.rl.train.TrainConfig.
default:
  total_timesteps: 500000
  n_envs: 8
  observation: v1                 # trax_gym.rl.observation: 19 laser sectors, path ahead, last command
  action_low: [0.0, -0.15]        # u1, u2 in the chair's units; u1 <= 0.20 (about 0.9 m/s):
  action_high: [0.20, 0.15]       # a narrow corridor needs no more than that of the 2.8 m/s top speed
  net_arch: [64, 64]
  algo_kwargs:
    learning_rate: 0.0003
    n_steps: 256                  # x 8 envs = 2048 steps per update
    batch_size: 256
    n_epochs: 10
    gamma: 0.99                   # a 10 Hz control period: a horizon of about 10 s
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  eval_freq: 50000
  eval_episodes: 6
  checkpoint_freq: 50000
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
  total_timesteps: 150000

StraightCorridor+LTurn:
  total_timesteps: 300000

ladder:
  total_timesteps: 2000000

# The buildings train split (trax_gym.rl.targets: the 225 feasible worlds of 250), for policies
# that generalise: a different floor every episode, a different chair every episode, and a memory.
buildings-train:
  total_timesteps: 150000         # what 15 min of the 2 cores allow while other jobs share them;
                                  # a short run (see docs/rl.md): far from converged
  observation: v2                 # v1 + the last second of commands and 4 frames of odometry motion:
                                  # the steering delay and slew hide where the wheels are going
  net_arch: [128, 128]            # 58 inputs and 225 floors: twice v1's width, still 0.3 ms a step
  algo_kwargs:
    n_steps: 512                  # x 8 envs = 4096 steps per update: a room-door-corridor route is
                                  # 300-1000 steps, so each update sees several whole episodes
    batch_size: 512
    ent_coef: 0.002               # a little exploration: the door turns need a wide swing that a
                                  # collapsed policy never tries
  eval_freq: 75000                # SB3's EvalCallback on 4 random train worlds (best_model.zip)
  eval_episodes: 4
  curve_freq: 30000               # the learning curve: 12 fixed test worlds (eval/curve.csv)
  randomise:                      # trax_gym.rl.randomise: the ranges and where each comes from
    enabled: true
