# trax-gym vehicle profile 'ideal': the trax chair with every error source switched off.
# The true chair equals its nominal description; no per-drive randomness, no delays, no slew
# limit, no drift, no sensor noise, and encoders so fine that quantisation is below rounding.
# For exact tests against the thesis's closed forms.
name: ideal
description: Trax geometry and models with every error source off, for exact tests.
geometry:
  wheelbase: 0.75
  track: 0.56
  length: 1.10
  width: 0.65
  rear_overhang: 0.25
  laser_x: 0.85
  laser_y: 0.0
  laser_yaw: 0.0
wheels:
  radius_right: 0.17
  radius_left: 0.17
  gear_ratio: 18.0
  counts_per_rev: 1.0e+9
truth:
  radius_right_scale: 1.0
  radius_left_scale: 1.0
  track_scale: 1.0
  slip_std: 0.0
speed:
  a1: -3.59
  a2: 15.9
  u1_stop: 0.10
  u1_sat: 0.29
acceleration:
  time_constant: [0.0, 0.0]
  ramp_rate: [.inf, .inf]
  linear_below_u1: 0.20
speed_spread:
  steady_speed_factor: [1.0, 1.0]
turn_slowdown:
  max_drop: 0.0
  delay: [0.0, 0.0]
steering:
  right: {c1: 0.3610847035123162, c2: 20.0, c3: -0.06, c4: -0.6360847035123162}
  left: {c1: 0.39391058564979947, c2: 25.0, c3: 0.05, c4: -0.0939105856497994}
  dead_band: 0.01
  u2_right_sat: -0.11
  u2_left_sat: 0.09
  u1_coupling: 0.0
  u1_reference: 0.15
  delay: 0.0
  slew_rate: .inf
  drift_std: 0.0
laser:
  beams: 181
  fov: 3.141592653589793
  max_range: 8.0
  range_noise_std: 0.0
  phantom_probability: 0.0
rates:
  control_hz: 10.0
  physics_hz: 50.0
  encoder_hz: 250.0
