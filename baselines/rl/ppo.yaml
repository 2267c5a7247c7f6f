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

StraightCorridor:
  total_timesteps: 150000

StraightCorridor+LTurn:
  total_timesteps: 300000

ladder:
  total_timesteps: 2000000
