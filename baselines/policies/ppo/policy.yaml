algo: ppo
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
- CorridorToDoor
- ChairsInCorridor
- Ladder00
- Ladder05
- Ladder10
- Ladder15
timesteps: 1501184
wall_seconds: 648.9
machine: x86_64, 2 CPUs, Linux
command: trax-gym train --algo ppo --scenario StraightCorridor --scenario LTurn --scenario
  CorridorToDoor --scenario ChairsInCorridor --scenario Ladder00 --scenario Ladder05
  --scenario Ladder10 --scenario Ladder15 --steps 1500000 --out /work/rl_runs/ppo-mix8
  --no-progress
versions:
  trax_gym: 0.1.0
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  numpy: 2.4.6
  python: 3.11.7
config:
  algo: ppo
  target:
  - StraightCorridor
  - LTurn
  - CorridorToDoor
  - ChairsInCorridor
  - Ladder00
  - Ladder05
  - Ladder10
  - Ladder15
  total_timesteps: 1500000
  n_envs: 8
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
    n_steps: 256
    batch_size: 256
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  eval_scenarios: []
  eval_freq: 50000
  eval_episodes: 6
  checkpoint_freq: 50000
  torch_threads: 1
  curriculum:
    start: 0
    top: 49
    window: 3
    threshold: 0.8
    episodes: 40
