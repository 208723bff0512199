# A template for a real boat: a Raspberry Pi beside an ArduPilot Rover (FRAME_CLASS 2, boat)
# with skid steering (SERVO1_FUNCTION 73 ThrottleLeft, SERVO3_FUNCTION 74 ThrottleRight),
# connected by serial, or through mavlink-router (then use udpin:127.0.0.1:14551).
# Identify your vessel first and write its own vessel file; until then use guided_velocity.
name: ardupilot_boat
vessel: ../vessels/paper_usv.yaml
link:
  connect: /dev/serial0,921600
  system_id: 1
  component_id: 191
  stream_rate_hz: 20
  # signing_key_file: /etc/usv-companion/signing.key
origin: {lat_deg: -35.363261, lon_deg: 149.165230}   # local NED origin; default: HOME_POSITION
inputs:
  pose: local_position          # LOCAL_POSITION_NED + ATTITUDE from the EKF
  target: mission
  target_motion:
    north_m: 40.0
    east_m: 10.0
  obstacles: [ais, obstacle_distance, chart]
  chart:
    - {id: 1, north_m: 20.0, east_m: 5.0, semi_major_m: 4.0, semi_minor_m: 2.0, orientation_deg: 30.0}
  obstacle_expiry_s: 3.0
  merge_touching: false         # the planner merges touching ellipses (planner.merge_touching)
output:
  profile: ardupilot_skid
  gcs_system_id: 255            # SYSID_MYGCS
  skid:
    read_parameters: true       # RC1/RC3 calibration, MOT_THST_ASYM/EXPO, MOT_THR_MIN from Rover
safety:
  arm: false                    # a person arms the boat
  mode: null                    # and selects MANUAL
  pose_stale_s: 0.3
  watchdog_s: 1.0
  catch_radius_m: 1.0
  max_thrust_fraction: 0.6
  geofence: [[-10, -20], [60, -20], [60, 40], [-10, 40]]
autopilot_params:
  MOT_SLEWRATE: 0
planner:
  speed_cap_mps: 0.8
  hull_margin_m: 0.3
  cycle_rate: 0.1
  transition_s: 0.5
controller:
  boundary1: 0.2
  boundary2: 0.3
estimator:
  position_sigma_m: 0.05
  heading_sigma_deg: 1.0
  estimate_current: true
logs:
  directory: /var/log/usv-companion
  step_every: 5
