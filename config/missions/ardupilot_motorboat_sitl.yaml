# ArduPilot Rover's own SITL (`ardurover --model motorboat-skid`, skid-steer defaults, docs/ardupilot.md)
# flown by the daemon: the scene of issue 10 (three charted ellipses, the target 52 m ahead; for the
# target behind set target_motion.north_m: -52). Nothing needs setting on Rover's side: the daemon reads
# the GCS id (MAV_GCS_SYSID or SYSID_MYGCS), PILOT_STEER_TYPE, the RC calibration and the mixer, sets
# MOT_SLEWRATE and RC_OVERRIDE_TIME, sets the mode and arms.
#   usv-companion run --config config/missions/ardupilot_motorboat_sitl.yaml
# For GUIDED: output.profile: guided_velocity and safety.mode: GUIDED.
name: ardupilot_motorboat_sitl
vessel: ../vessels/ardupilot_motorboat.yaml
link:
  connect: tcp:127.0.0.1:5760
  system_id: 1
  component_id: 191
  stream_rate_hz: 40            # >= 27 Hz for this vessel (sway 37 ms); Rover denies 50 Hz (its loop rate)
inputs:
  pose: local_position          # LOCAL_POSITION_NED + ATTITUDE from the EKF
  target: mission
  target_motion: {north_m: 52.0, east_m: 0.0}
  obstacles: [chart]
  chart:
    - {id: 1, north_m: 14.0, east_m: 1.0, semi_major_m: 4.0, semi_minor_m: 2.0, orientation_deg: 80.0}
    - {id: 2, north_m: 28.0, east_m: -3.0, semi_major_m: 5.0, semi_minor_m: 2.5, orientation_deg: 30.0}
    - {id: 3, north_m: 41.0, east_m: 3.0, semi_major_m: 3.5, semi_minor_m: 2.0, orientation_deg: -20.0}
  merge_touching: false
output:
  profile: ardupilot_skid
  gcs_system_id: 255
  max_command_rate_per_s: 4.0   # 0.25 s from stop to full thrust: no full-scale RC steps at switches
  steering_filter_s: 0.05       # at 40-50 Hz the yaw law alternates the steering every step otherwise
safety:
  arm: true                     # SITL only: on a real boat a person arms
  mode: MANUAL
  catch_radius_m: 1.0
  watchdog_s: 2.0
autopilot_params:
  MOT_SLEWRATE: 0               # Rover's 100 %/s throttle slew lags the sliding-mode law
planner:
  speed_cap_mps: 2.0
  hull_margin_m: 1.0
controller:
  boundary1: 0.2
  boundary2: 0.3
logs:
  directory: /tmp/usv-companion-rover-sitl
  step_every: 1
