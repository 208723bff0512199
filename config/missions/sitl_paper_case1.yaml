# Fly the paper's case 1 against the bundled simulator, through ArduPilot Rover's skid-steer
# RC path, as a real boat would be flown. In one terminal:
#   usv-sitl config/scenarios/paper_sim_case1.yaml --out udp:127.0.0.1:14551 --out udp:127.0.0.1:14550
# in another (QGroundControl or MAVProxy may listen on 14550):
#   usv-companion run --config config/missions/sitl_paper_case1.yaml
name: sitl_paper_case1
vessel: ../vessels/paper_usv.yaml
link:
  connect: udpin:127.0.0.1:14551
  stream_rate_hz: 100
inputs:
  pose: odometry
  target: follow_target
  obstacles: [ellipse]
  merge_touching: false
output:
  profile: ardupilot_skid
safety:
  arm: true            # the SITL has no person to arm it
  mode: MANUAL
  pose_stale_s: 0.3
  watchdog_s: 1.0
autopilot_params:
  MOT_SLEWRATE: 0      # Rover's throttle slew would lag the sliding-mode law
planner:
  target_gain: 0.25
  cycle_gain: 0.04
  cycle_rate: 0.05
  transition_s: 0.2
  speed_cap_mps: 1.2
  hull_margin_m: 0.05  # half the hull length + 5 cm: the SITL judges the hull rectangle
logs:
  directory: ../../usv-logs
