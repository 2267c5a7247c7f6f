# The planner parameters tests/equality_harness.py drives base-trajectory with: the shipped
# baselines/base_trajectory.yaml as the reference was recorded, every field written out, kept as
# they are when the shipped ones are retuned (the harness compares the simulator, not the planner).
# Speed signal, constant during the drive (§5.1) [-]: V ≈ 0.30 m/s, the thesis's pleasant indoor
# speed at which the steering model was identified (§4.3).
u1: 0.15
# Prediction horizon N [prediction steps]: 11.2 s ≈ 3.4 m at 0.30 m/s — two quarter circles at the
# minimum turning radius, so that a chair in the corridor is swerved around from far enough away,
# and a corner is seen whole.
horizon: 56
# A collision predicted within this many steps (5.6 s ≈ 1.7 m) rules a candidate out (C = −∞,
# 5.11); one predicted later only ends its rollout and costs ``tail_penalty``: the far part of a
# long horizon warns early without forbidding everything in a cluttered corridor. 0 means the
# whole horizon, as in the thesis.
hard_horizon: 28
# Cost of a collision after the hard horizon, times the unplayed fraction of the horizon.
tail_penalty: 3.0
# Control periods per prediction step (0.2 s): the steering cannot follow faster changes anyway
# (delay and slew, §5.3), and a coarser step buys a longer horizon.
predict_periods: 2
# Piecewise-constant u2 pieces per base trajectory (§5.3): 2.8 s each — far longer than the
# steering delay and slew, so that each piece is actually driven.
pieces: 4
# Steering angles φ [rad] of the pieces (u2 through the inverse steering model): full lock both
# ways, gentle and moderate turns, and straight; 9⁴ = 6561 base trajectories.
levels: [-0.55, -0.35, -0.18, -0.07, 0.0, 0.07, 0.18, 0.35, 0.6]
# Replan every 4 control periods, 0.4 s (≈ 0.12 m): well inside the horizon (§5.7).
replan_steps: 4
# Also replan once the chair has driven this far since the last plan [m]; 0 = by time only. (At
# the constant u1 of the thesis the two are the same up to the speed spread.)
replan_distance: 0.0
# Scale of the checked footprint points about the footprint's centre (§5.5).
footprint_scale: 1.0
# Checked points along each long side between the corners: 1 is the thesis's 7-point check (§5.5),
# which lets a door jamb slip between the corner and the middle of the side while the chair turns
# in the door; with 8 the points are 0.12 m apart, closer than the thinnest wall of the maps plus
# a cell.
side_points: 8
# Check points all round the footprint's outline, no more than this [m] apart, instead of
# ``side_points`` (0: the side-points rule). The side-points rule leaves 0.33 m between the
# front's three points, where a wall's end or a one-cell speck of a SLAM map slips in: the
# shield's collisions on the buildings split were all of this kind (48 of 48).
point_spacing: 0.0
# Poses per prediction step at which the footprint is checked (1: at the step's end, as the
# thesis): at 0.3 m/s a step of 0.2 s moves a corner 6 cm, and a corner moving diagonally can cut
# a wall's corner between two checked poses.
check_substeps: 1
# The map's walls are grown by this [m] for the check (the thesis: 0). The grid quantises it to
# whole cells: any margin up to 0.05 m grows the walls by one cell, which made 1.0 m doors
# impossible to enter from a corridor (0 of 8 CorridorToDoor runs, against 20 of 20 without). The
# price: in a passage as narrow as the chair (ladder level 54) the planner tries, and its
# prediction, blind to steering delay and odometry error, scrapes a jamb in 40 % of the runs.
# Growing the footprint instead (``footprint_scale`` 1.06) makes it stop there, and also in front
# of CorridorToDoor's door — the trade-off the thesis names (§5.5).
map_margin: 0.0
# Laser returns mark the cells within this radius [m] in the local layer: neighbouring returns
# from one obstacle merge into a wall the checked points cannot slip through.
obstacle_radius: 0.08
# Obstacle returns of this many previous replanning scans stay in the layer (in the odometry
# frame, then dropped): 0 is the thesis's layer from the current scan only; more remembers a chair
# the chair is passing, which the forward-looking laser no longer sees.
scan_memory: 8
# Returns closer than this [m] to a mapped wall are that wall, already in the map, and are not
# added to the layer (odometry drift of a few centimetres included).
wall_tolerance: 0.15
# A laser return enters the layer only if a neighbouring beam's range is within this [m]: lone
# returns are reflections (phantom obstacles, §1.4), not chairs.
neighbour_tolerance: 0.15
# Weight of the heading term f(γ) (5.8).
j1: 1.0
# Weight of the inverse summed distance to the path (5.8).
j2: 5.0
# Weight of the predicted segment switch S (5.8): progress along the path.
j3: 1.0
# Weight of the clearance term J4 min(d_min, d_cap) / d_cap, not the thesis's (0 there): d_min [m]
# is the smallest clearance of any checked footprint point to the map or the laser layer over the
# rollout. Without it every clear candidate is as good as another however close it passes a jamb,
# and the criterion picks the one that hugs the line — through a door that is the one that grazes
# the inner jamb.
j4: 0.0
# d_cap [m]: clearance beyond this scores no more (a chair 1.0 m wide in a 1.4 m corridor has 0.2
# m a side when centred).
clearance_cap: 0.2
# |γ| below which f = 1 (5.9) [rad].
alpha: 0.2
# |γ| below which f = 0.5 (5.9) [rad].
beta: 0.6
# Guard of J2 / Σ|Δl| against zero [m summed over the horizon]: a mean |Δl| of 0.1 m over 56
# steps. A floor near 0 lets J2 / Σ|Δl| dwarf every other term for candidates on the line, so the
# chair would keep to the line until an obstacle is too close to swerve around.
dl_floor: 5.6
# Gains (a [1/m], b [1/m²], c [1/m³]) of the feedback rule (5.2); a, b, c > 0 and ab − c = 1.9 >
# 0, so the rule is uniformly asymptotically stable (Kanayama & Hartman).
feedback: [1.6, 1.5, 0.5]
# Controls of the feedback trajectory change every 3 prediction steps (0.6 s, the path length s of
# §5.4).
feedback_steps: 3
# The planner stops when its estimate is within this fraction of the goal circle's radius, so that
# a few centimetres of odometry error do not leave it just outside.
finish_fraction: 0.5
# Recovery when no candidate is clear [s]: the chair stops and waits this long, replanning every
# ``replan_steps`` control periods on fresh scans (the remembered returns age out of the layer, a
# moved obstacle is seen gone, the prediction starts from standstill), before it calls for help
# (status STOPPED); 0 is the thesis's stop at once (§5.7). Backing out is not part of the
# recovery: the profiles' speed model is the thesis's forward one (§4.2, u1 ≥ 0) and the laser
# sees only forward, so a reverse manoeuvre would be driven blind on a model nobody identified.
wait_time: 0.0
# While waiting (``wait_time``) a candidate counts as clear only with the checked footprint grown
# by this [m] on every side: the chair stopped because everything it could do came too close, and
# a plan that clears only by the prediction's last centimetres from there (the wheels now
# straight, the speed from standstill) is one the odometry error and the steering lag turn into a
# collision. Measured without it (0.0): DoorToCorridor 3 collisions in 3 seeds with a 5 s wait.
resume_margin: 0.05
# Below this mean measured speed [m/s] the planner predicts with the intended speed.
# Frozen at 0 (the preferred margin came after these records, default 0.02 since).
preferred_margin: 0.0
margin_tolerance: 0.5
min_measured_speed: 0.05
# Predict with the controller's lags from the profile it is given (an identified profile improves
# it): the wheels start from the planner's own model of their angle, follow the commands still in
# the steering delay, then the candidate's, late by each side's delay and at each side's slew
# rate; and the hard horizon is never shorter than the replanning interval plus a stop with the
# slowest braking lag (3 τ_b). Off here (the thesis's rollout: the wheels at the commanded angle
# at once, §5.3), because on it did worse. Measured on the thesis suite and ladder levels 24, 30,
# 36, 42 (base-trajectory, trax profile, seeds 0–4). Off: every thesis scenario 5/5 but OfficeLoop
# 0/5 (stops); Ladder24 5/5, Ladder30 1/5, Ladder36 and 42 0/5. On, the wheels' angle from the
# measured curvature (a first version): DoorToCorridor 1/5, 4 collisions; from the planner's own
# model of them (as here): 3 collisions in the 3 seeds run. The exact prediction takes the door's
# inner jamb at 3 cm, where the blind prediction's late turns kept a margin. On with the footprint
# grown 3 %: DoorToCorridor 4/5 (a collision), Ladder24 4/5 (a stop), all else equal, times to
# goal up to 3 % shorter. On, grown 5 %: ObstacleBeforeCheckpoint 4/5 and ChairsInCorridor 3/5
# (stops). The footprint grown 3 % alone: no change on the six thesis scenarios run (29 episodes).
# The prediction is right to millimetres over a replanning interval; what is missing is a
# clearance term of the criterion to use it with. Cost: a replanning of 2,000 × 56 takes 1.10
# times the thesis rollout's (benchmarks/planner_speed.py, timed in turn on a busy machine).
delay_aware: false
# Free-form notes kept with the parameters (e.g. where they were tuned).
extra: {}
