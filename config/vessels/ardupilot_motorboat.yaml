# ArduPilot's `motorboat-skid` SITL model (libraries/SITL/SIM_Sailboat.cpp, SIM_MotorBoat.h; the
# frame Rover's autotest flies with rover.parm, motorboat.parm and rover-skid.parm), as an Eq. 26
# vessel. Use it with the scenario's `plant: {speed_dependent_yaw: {reference_speed_mps: 2.0}}`
# (config/scenarios/ardupilot_motorboat.yaml) so that the bundled simulator turns like that model.
#
# How the numbers were found: the model is simple enough to read off its source, and steps of the
# real SITL (Rover 4.8.0-dev, MANUAL, MOT_SLEWRATE 0, RC overrides; forward speed and yaw rate from
# LOCAL_POSITION_NED and ATTITUDE at 20 Hz) confirm it. docs/ardupilot.md has the runs and how
# well this file reproduces them.
# - Surge: 2 kg, thrust 50 N x the mean of the two motor outputs (servo 1000..2000 us -> -1..1),
#   hull drag 0.5 v|v|: m11 = 2, d1 = 0.5, alpha1 = 2 exactly, and 25 N per propeller, linear,
#   the same astern. Top speed 10 m/s at full throttle (measured 10.05), 6.8 m/s at 46 %
#   (RC3 1750, measured 6.84); from rest at full throttle 25 m/s/s. No added mass.
# - Yaw: the model has no yaw dynamics; its rate is that of a circle of 1.8 m sin 35 deg /
#   sin(35 deg s) diameter driven at the forward speed v, s = left - right in -2..2:
#   w = 1.937 v sin(0.611 s), i.e. about 1.14 v s rad/s for |s| <= 1 (least squares; 4 % at the
#   ends; measured 2.21 rad/s at 3.7 m/s and s = 0.51, 3.55 at 6.1 m/s, 4.88 at 8.1 m/s). With
#   T = 25 s B / 2 and alpha3 = 1 the plant's steady rate is T (v / v_ref) / d3, so with B = 0.3 m
#   and v_ref = 2 m/s d3 = 25 * 0.3 / (2 * 1.14 * 2) = 1.645; m33 = 0.1645 gives a 0.1 s lag where
#   the model has none. The Pilot, which knows no speed-dependent yaw, is right at 2 m/s.
# - Sway: the model has no side slip at all (the velocity follows the bow). A stiff linear sway
#   drag and m22 close to m11 (a small Munk moment) come close: d2 = 60 (37 ms, so the daemon's
#   estimator, which predicts over the pose interval, stays stable at 20 Hz poses) slips 0.24
#   m/s and loses 8 % of the speed in a hard turn at 3.8 m/s (s = 0.51), 13 % at 6 m/s; the yaw
#   rate stays within 5 % at 3.8, 6 and 8 m/s.
# - Not reproduced: the model is car-like astern (its yaw rate has the sign of the speed; the
#   plant's speed-dependent yaw does the same) and, before the boat has ever moved (speed exactly
#   0), it pivots at 15.7 deg/s per unit of steering; after that it cannot pivot.
name: ardupilot_motorboat
model:
  m11: 2.0
  m22: 2.2
  m33: 0.1645
  d1: 0.5
  d2: 60.0
  d3: 1.645
  alpha1: 2.0
  alpha2: 1.0
  alpha3: 1.0
propeller_separation_m: 0.3     # B: the model has no geometry; a plausible one for a 1 m hull
hull:
  length_m: 1.0                 # the model has no hull; the size of a 2 kg RC boat
  beam_m: 0.35
  mass_kg: 2.0
thrusters:
  max_forward_n: 25.0           # 50 N at full throttle on both, MOT_THST_ASYM 1, MOT_THST_EXPO 0
  max_reverse_n: 25.0
  time_constant_s: 0.0          # the servo output acts at once (MOT_SLEWRATE aside)
# the turn-around guard turns on a circle at this speed or faster: at 1 m/s the model's tightest
# turn (s = 1) is the 1.8 m circle, 1.1 rad/s; at rest it does not turn at all
min_turn_speed_mps: 1.0
