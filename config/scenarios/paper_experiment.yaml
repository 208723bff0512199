# Paper Section 4.2: the pool experiment. Three static obstacles (Table IV); the target hides
# behind the large one, holds for 4.75 s, then moves at 0.104 m/s heading 73.3 deg from
# the paper's x axis (-> 73.3 deg from north toward east). Camera feedback every 0.06 s.
name: paper_experiment
vessel: ../vessels/paper_usv_pool.yaml
start: {north_m: 0.984, east_m: 0.375, yaw_deg: 80.0}
target:
  north_m: 0.56
  east_m: 2.14
  hold_s: 4.75
  speed_mps: 0.104
  course_deg: 73.3
obstacles:
  - {id: 1, north_m: 0.554, east_m: 1.378, semi_major_m: 0.75, semi_minor_m: 0.75, orientation_deg: 0.0}
  - {id: 2, north_m: 2.30, east_m: 1.75, semi_major_m: 0.50, semi_minor_m: 0.25, orientation_deg: 60.0}
  - {id: 3, north_m: 2.70, east_m: 3.00, semi_major_m: 0.50, semi_minor_m: 0.25, orientation_deg: 0.0}
planner:
  target_gain: 0.25
  cycle_gain: 0.04
  cycle_rate: 0.2
  transition_s: 0.5
  speed_cap_mps: 0.35
  inflation_m: 0.0
controller:
  lambda1: 1.0
  lambda2: 1.0
  eta1: 0.1
  eta2: 0.1
  boundary1: 0.01
  boundary2: 0.01
simulation:
  duration_s: 30.0
  dt_s: 0.01
  control_period_s: 0.06
  catch_radius_m: 0.1
  collision_model: point
