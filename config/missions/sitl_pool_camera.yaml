# The paper's pool experiment closed through the camera, as in Section 4.2:
#   usv-sitl config/scenarios/paper_experiment.yaml --camera 127.0.0.1:8554 --out udp:127.0.0.1:14551
#   usv-companion run --config config/missions/sitl_pool_camera.yaml
name: sitl_pool_camera
vessel: ../vessels/paper_usv_pool.yaml
link:
  connect: udpin:127.0.0.1:14551
  stream_rate_hz: 16.7
inputs:
  pose: camera
  target: camera
  obstacles: [camera]
  merge_touching: false
  camera:
    source: http://127.0.0.1:8554/stream.mjpg
    reconnect_s: 0.5
    calibration:
      leds:
        colour: cyan
        points:
          - {north_m: 0.0, east_m: 0.0}
          - {north_m: 0.0, east_m: 1.22}
          - {north_m: 0.0, east_m: 4.88}
          - {north_m: 3.05, east_m: 4.88}
          - {north_m: 3.05, east_m: 2.44}
          - {north_m: 3.05, east_m: 0.0}
output:
  profile: sitl_exact
safety:
  arm: true
  mode: MANUAL
  pose_stale_s: 0.3
planner:
  target_gain: 0.25
  cycle_gain: 0.04
  cycle_rate: 0.2
  transition_s: 0.5
  speed_cap_mps: 0.35
  hull_margin_m: 0.05
controller:
  lambda1: 1.0
  lambda2: 1.0
  eta1: 0.1
  eta2: 0.1
  boundary1: 0.01
  boundary2: 0.01
logs:
  directory: ../../usv-logs
