# SAC hyper-parameters for `trax-gym train --algo sac`, keyed by training target (see ppo.yaml).
default:
  total_timesteps: 200000
  n_envs: 4
  observation: v1
  action_low: [0.0, -0.15]
  action_high: [0.20, 0.15]
  net_arch: [64, 64]
  algo_kwargs:
    learning_rate: 0.0003
    buffer_size: 200000
    learning_starts: 5000
    batch_size: 256
    tau: 0.005
    gamma: 0.99
    train_freq: 1                 # every step of the 4 envs (4 transitions) ...
    gradient_steps: 1             # ... one gradient step
  eval_freq: 25000
  eval_episodes: 6
  checkpoint_freq: 25000

StraightCorridor:
  total_timesteps: 60000
