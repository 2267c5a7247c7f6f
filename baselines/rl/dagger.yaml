# DAgger hyper-parameters for `trax-gym train --algo dagger`: a policy that imitates the
# base-trajectory planner (trax_gym.rl.imitation). Keyed by target like ppo.yaml; fields:
# trax_gym.rl.imitation.ImitationConfig.
default:
  observation: v2                 # v1 + the last second of commands and 4 frames of motion: the
                                  # planner's command depends on where the wheels are going, which
                                  # the steering delay and slew hide from v1's last command
  localized: false                # the pose of the observation: odometry's (false) or the
                                  # map-localised one (trax_gym.agents.localized), for the planner
                                  # and the learner alike
  action_low: [0.0, -0.15]        # the box of the other policies; the planner drives u1 = 0.15
  action_high: [0.20, 0.15]       # and u2 within [-0.11, 0.09] on the buildings, all inside it
  net_arch: [256, 256]            # 58 inputs; a route is a sequence of sharp decisions (door
                                  # turns) that 128 x 128 fitted less closely (docs/rl.md)
  iterations: 3                   # DAgger collections after the planner's own
  episodes: 0                     # per iteration; 0: one per target world
  beta: 0.5                       # iteration k: the planner drives a period with probability 0.5^k
  noise_std: 0.02                 # iteration 0 (DART): an AR(1) noise on u2, 0.02 spread (about
  noise_correlation: 0.9          # 0.02 rad at the wheels), correlated over about 1 s: the steering's
                                  # lag filters out anything faster
  epochs: 30
  batch_size: 1024
  learning_rate: 0.001            # Adam, cosine-annealed over the epochs of each training
  workers: 2                      # the planner's replanning is most of the cost: one per core
  time_limit: 120.0               # [s] per collected episode (routes take 50-80 s at 0.3 m/s)
  curve_scenarios: []             # empty: for buildings-train, the 45 feasible test worlds
  curve_time_limit: 90.0
  randomise:
    enabled: false
  brake_rollouts: 24              # the learned brake (trax_gym.rl.brake): 24 rollouts of the final
                                  # policy per train world, the 25 infeasible ones included (6,000
                                  # on buildings-train, about 7 min); 8 per world caught fewer of
                                  # the collisions on the test split
  brake_horizon: 1.5              # [s] states this close before a collision are "collides": the
                                  # chair needs about 1 s to coast to a stop from 0.15 m/s; 2.5 s
                                  # stopped more often where it would have arrived (docs/rl.md)
  brake_threshold: 0.5            # 0.3: 6.8 % collisions, 80 % of the feasible worlds; 0.5: 7.6 %,
                                  # 84 %; 0.7: 8.0 %, 85 % (test split, 5 seeds)
  brake_epochs: 15

# The buildings train split: every world once per iteration.
buildings-train:
  localized: true                 # the planner finishes 96 % of the test split's feasible worlds
                                  # localised, 86 % on odometry; the policy trained on odometry
                                  # collided where drift put a door 0.17 m off (docs/rl.md)
  brake_rollouts: 12              # localised, a rollout costs about twice as much (24 per world
                                  # would take 25 min here); 12 per world, 3,000 rollouts
  randomise:                      # off: the planner, planning with the nominal profile, stops at
    enabled: false                # the last door of most randomised episodes (3 of 12 sampled
                                  # train worlds succeed, 19 of 24 without), so its labels would
                                  # end before the route does; the learner then never sees a
                                  # route's end (docs/rl.md)
