algo: dagger
expert: base-trajectory+loc
observation: v2
localized: true
action_low:
- 0.0
- -0.15
action_high:
- 0.2
- 0.15
target:
- buildings-train
timesteps: 610547
records: 610547
wall_seconds: 7044.8
machine: x86_64, 2 CPUs, Linux
command: trax-gym train --algo dagger --scenario buildings-train --seed 0
versions:
  trax_gym: 0.2.0.dev0
  python: 3.11.7
  numpy: 2.4.6
  gymnasium: 1.4.0
  pymunk: 7.4.0
  numba: 0.68.1
  scipy: 1.17.1
  pyyaml: 6.0.5
  pillow: 11.3.0
  torch: 2.13.0+cpu
  stable-baselines3: 2.9.2
  matplotlib: 3.11.2
  pygame: 2.6.1
  mcap: 1.6.0
  rosbags: 0.11.9
  ray: 2.61.0
config:
  target:
  - buildings-train
  seed: 0
  observation: v2
  localized: true
  action_low:
  - 0.0
  - -0.15
  action_high:
  - 0.2
  - 0.15
  net_arch:
  - 256
  - 256
  iterations: 3
  episodes: 0
  beta: 0.5
  noise_std: 0.02
  noise_correlation: 0.9
  epochs: 30
  batch_size: 1024
  learning_rate: 0.001
  workers: 2
  time_limit: 120.0
  randomise:
    enabled: false
    speed_gain:
    - 0.85
    - 1.15
    time_constant:
    - 0.2
    - 1.1
    ramp_rate:
    - 0.5
    - 1.1
    lock_scale:
    - 0.85
    - 1.05
    u1_coupling:
    - 1.0
    - 3.0
    steering_delay:
    - 0.1
    - 0.35
    slew_rate:
    - 0.55
    - 1.3
    drift_std:
    - 0.005
    - 0.02
    max_drop:
    - 0.2
    - 0.45
    turn_delay:
    - 0.1
    - 0.9
    range_noise_std:
    - 0.005
    - 0.03
    phantom_probability:
    - 0.0
    - 0.003
    dropout_probability:
    - 0.0
    - 0.02
    radius_scale:
    - 0.998
    - 1.002
    track_scale:
    - 0.995
    - 1.005
  curve_scenarios: []
  curve_time_limit: 90.0
  torch_threads: 2
  brake_rollouts: 12
  brake_horizon: 1.5
  brake_threshold: 0.5
  brake_epochs: 15
  brake_scenarios: []
brake:
  threshold: 0.5
  horizon: 1.5
  rollouts: 3000
  collided: 390
  records: 1898959
  positives: 5850
  loss: 0.001616
  wall_seconds: 816.1
