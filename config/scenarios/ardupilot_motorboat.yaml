# The bundled simulator as ArduPilot Rover 4.8's `motorboat-skid` SITL (docs/ardupilot.md): the
# vessel of config/vessels/ardupilot_motorboat.yaml, turning only while it moves (its yaw moment
# scaled by forward speed / 2 m/s, zero at rest, reversed astern, as the model's yaw rate), with
# the rover-skid and motorboat defaults Rover's autotest loads. The scene of issue 10: three
# charted ellipses and a target 52 m ahead (target_behind: -52 m; see tests/test_sitl_rover.py).
#   usv-sitl config/scenarios/ardupilot_motorboat.yaml --out udp:127.0.0.1:14551
name: ardupilot_motorboat
vessel: ../vessels/ardupilot_motorboat.yaml
start: {north_m: 0.0, east_m: 0.0, yaw_deg: 0.0}
target: {north_m: 52.0, east_m: 0.0}
obstacles:
  - {id: 1, north_m: 14.0, east_m: 1.0, semi_major_m: 4.0, semi_minor_m: 2.0, orientation_deg: 80.0}
  - {id: 2, north_m: 28.0, east_m: -3.0, semi_major_m: 5.0, semi_minor_m: 2.5, orientation_deg: 30.0}
  - {id: 3, north_m: 41.0, east_m: 3.0, semi_major_m: 3.5, semi_minor_m: 2.0, orientation_deg: -20.0}
planner:
  speed_cap_mps: 2.0
  hull_margin_m: 1.0
controller:
  boundary1: 0.2
  boundary2: 0.3
plant:
  speed_dependent_yaw: {reference_speed_mps: 2.0}   # as the vessel file's d3 was fitted
simulation:
  duration_s: 90.0
  collision_model: hull
  catch_radius_m: 1.0
sitl:
  rover_version: "4.8"
  params:               # rover-skid.parm and rover.parm (Tools/autotest/default_params)
    CRUISE_SPEED: 3
    CRUISE_THROTTLE: 75
    WP_SPEED: 3
    WP_RADIUS: 3
    LOIT_RADIUS: 2
    SRTL_ACCURACY: 2
