# Not from the paper: the 2.5 m workboat (config/vessels/workboat_2m5.yaml) crosses a harbour
# to a slowly moving target, past a moored boat, a buoy and a pontoon, with a noisy pose (3 cm, 0.5 deg
# as from an RTK GPS and compass), a propeller lag and a light current. The paper's gains are
# for a 0.45 m boat: the workboat's are gentler (eta is an acceleration, m/s^2).
name: workboat_harbour
vessel: ../vessels/workboat_2m5.yaml
start: {north_m: 0.0, east_m: 0.0, yaw_deg: 20.0}
target:
  north_m: 60.0
  east_m: 25.0
  hold_s: 20.0
  speed_mps: 0.1
  course_deg: 90.0
obstacles:
  - {id: 1, north_m: 20.0, east_m: 6.0, semi_major_m: 7.0, semi_minor_m: 2.5, orientation_deg: 80.0}   # moored boat
  - {id: 2, north_m: 42.0, east_m: 22.0, semi_major_m: 2.0, semi_minor_m: 2.0}                          # buoy
  - {id: 3, north_m: 50.0, east_m: -2.0, semi_major_m: 10.0, semi_minor_m: 3.0, orientation_deg: 10.0}  # pontoon
planner:
  target_gain: 0.1
  cycle_gain: 0.05
  cycle_rate: 0.05
  transition_s: 1.0
  speed_cap_mps: 1.0
  hull_margin_m: 1.0
controller:
  lambda1: 1.0
  lambda2: 1.0
  eta1: 0.2
  eta2: 0.2
  boundary1: 0.3
  boundary2: 0.3
estimator:
  position_sigma_m: 0.03
  heading_sigma_deg: 0.5
  estimate_current: true
plant:
  scale: {m11: 1.05, m22: 0.95, m33: 1.10, d1: 0.95, d2: 1.05, d3: 1.05}
  current: {north_mps: 0.05, east_mps: -0.03}
simulation:
  duration_s: 400.0
  dt_s: 0.01
  control_period_s: 0.05
  seed: 3
  position_noise_m: 0.03
  heading_noise_deg: 0.5
  catch_radius_m: 1.0
  collision_model: hull
