# Not from the paper: the paper's USV crosses a small marina to a target that follows
# waypoints, with hull-sized clearance, noisy poses (3 mm, 0.15 deg), a model that is wrong by
# up to 15 %, propeller lag and a light current. Collisions are judged by the hull rectangle
# against the real (uninflated) ellipses.
name: marina_hull_margin_noise
vessel: ../vessels/paper_usv.yaml
start: {north_m: 0.0, east_m: 0.0, yaw_deg: 20.0}
target:
  north_m: 12.0
  east_m: 3.0
  hold_s: 10.0
  speed_mps: 0.06
  waypoints:
    - {north_m: 12.0, east_m: 6.0}
    - {north_m: 10.0, east_m: 8.0}
obstacles:
  - {id: 1, north_m: 4.0, east_m: 1.0, semi_major_m: 1.6, semi_minor_m: 0.5, orientation_deg: 80.0}   # moored boat
  - {id: 2, north_m: 7.5, east_m: 3.5, semi_major_m: 0.4, semi_minor_m: 0.4}                          # buoy
  - {id: 3, north_m: 9.0, east_m: -0.5, semi_major_m: 1.8, semi_minor_m: 0.6, orientation_deg: 10.0}  # pontoon
  - {id: 4, north_m: 6.0, east_m: 7.0, semi_major_m: 1.2, semi_minor_m: 0.45, orientation_deg: -90.0,
     velocity: {north_mps: 0.0, east_mps: -0.05}}                                                      # a dinghy crossing
  - {id: 5, north_m: 10.3, east_m: 4.5, semi_major_m: 0.7, semi_minor_m: 0.5, orientation_deg: 30.0,
     turn_rate_deg_s: 1.0}                                                                             # a swinging mooring
planner:
  target_gain: 0.25
  cycle_gain: 0.04
  cycle_rate: 0.1
  transition_s: 0.5
  speed_cap_mps: 0.8
  hull_margin_m: 0.10        # inflation = hull half-length (0.225 m) + 0.10 m
controller:
  lambda1: 2.0
  lambda2: 2.0
  eta1: 1.0
  eta2: 1.0
  boundary1: 0.2            # wider than the paper's 0.1: 3 mm pose noise and a wrong model
  boundary2: 0.3
estimator:
  position_sigma_m: 0.003
  heading_sigma_deg: 0.15
  estimate_current: true
plant:
  scale: {m11: 1.10, m22: 0.95, m33: 1.15, d1: 0.90, d2: 1.10, d3: 1.10}
  thruster_time_constant_s: 0.05
  current: {north_mps: 0.02, east_mps: -0.02}
simulation:
  duration_s: 120.0
  dt_s: 0.005
  control_period_s: 0.02
  seed: 7
  position_noise_m: 0.003
  heading_noise_deg: 0.15
  catch_radius_m: 0.1
  collision_model: hull
