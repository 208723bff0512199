# Paper Section 4.1, case 2: a target moving "down" (paper -y -> west) at 0.08 m/s through four
# moving, rotating obstacles (Table III). Paper x -> north, y -> east: the map is the mirror
# image of the paper's figures, with identical numbers.
name: paper_sim_case2
vessel: ../vessels/paper_usv.yaml
start: {north_m: 0.0, east_m: 0.0, yaw_deg: 60.0}
target:
  north_m: 11.0
  east_m: 10.0
  velocity: {north_mps: 0.0, east_mps: -0.08}
obstacles:
  - {id: 1, north_m: 8.0, east_m: 8.0, semi_major_m: 1.75, semi_minor_m: 1.0, orientation_deg: -30.0,
     velocity: {north_mps: -0.008, east_mps: 0.01}, turn_rate_rad_s: -0.005}
  - {id: 2, north_m: 5.0, east_m: 4.0, semi_major_m: 1.5, semi_minor_m: 1.0, orientation_deg: -30.0,
     velocity: {north_mps: 0.02, east_mps: 0.02}, turn_rate_rad_s: -0.005}
  - {id: 3, north_m: 4.0, east_m: 8.0, semi_major_m: 2.0, semi_minor_m: 1.25, orientation_deg: 0.0,
     velocity: {north_mps: -0.008, east_mps: 0.005}, turn_rate_rad_s: 0.008}
  - {id: 4, north_m: 2.0, east_m: 3.0, semi_major_m: 2.0, semi_minor_m: 1.0, orientation_deg: 90.0,
     velocity: {north_mps: 0.005, east_mps: 0.008}, turn_rate_rad_s: -0.003}
planner:
  target_gain: 0.25
  cycle_gain: 0.04
  cycle_rate: 0.05
  transition_s: 0.2
  speed_cap_mps: 1.2
  inflation_m: 0.0        # point vessel, as in the paper
controller:
  lambda1: 2.0
  lambda2: 2.0
  eta1: 1.0
  eta2: 1.0
  boundary1: 0.1
  boundary2: 0.1
simulation:
  duration_s: 90.0
  dt_s: 0.01
  control_period_s: 0.01
  catch_radius_m: 0.1
  collision_model: point
