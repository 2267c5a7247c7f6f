algo: sac
observation: v1
action_low:
- 0.0
- -0.15
action_high:
- 0.2
- 0.15
target:
- StraightCorridor
- LTurn
timesteps: 300000
wall_seconds: 1084.7
machine: x86_64, 2 CPUs, Linux
command: trax-gym train --algo sac --scenario StraightCorridor --scenario LTurn --out
  /work/rl_runs/sac-sl
versions:
  trax_gym: 0.1.0
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  numpy: 2.4.6
  python: 3.11.7
config:
  algo: sac
  target:
  - StraightCorridor
  - LTurn
  total_timesteps: 300000
  n_envs: 2
  seed: 0
  observation: v1
  action_low:
  - 0.0
  - -0.15
  action_high:
  - 0.2
  - 0.15
  net_arch:
  - 64
  - 64
  algo_kwargs:
    learning_rate: 0.0003
    buffer_size: 200000
    learning_starts: 10000
    batch_size: 256
    tau: 0.005
    gamma: 0.99
    train_freq: 1
    gradient_steps: 1
  eval_scenarios: []
  eval_freq: 25000
  eval_episodes: 6
  checkpoint_freq: 25000
  torch_threads: 1
  curriculum:
    start: 0
    top: 49
    window: 3
    threshold: 0.8
    episodes: 40
