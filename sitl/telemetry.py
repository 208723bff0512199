"""Telemetry messages built from one instant of the simulation (a `Snapshot`).

`STREAMS` maps each streamable message id to its builder; a builder returns a list (several
AIS_VESSEL / USV_ELLIPSE_OBSTACLE messages, or none during a pose dropout or when its sensor is
switched off). All time fields are simulated time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm

from .sensors import Measurement

SENSORS_PRESENT = (d.MAV_SYS_STATUS_SENSOR_3D_GYRO | d.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | d.MAV_SYS_STATUS_SENSOR_3D_MAG | d.MAV_SYS_STATUS_SENSOR_GPS
                   | d.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | d.MAV_SYS_STATUS_SENSOR_YAW_POSITION
                   | d.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | d.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                   | d.MAV_SYS_STATUS_SENSOR_RC_RECEIVER | d.MAV_SYS_STATUS_GEOFENCE | d.MAV_SYS_STATUS_AHRS
                   | d.MAV_SYS_STATUS_SENSOR_BATTERY | d.MAV_SYS_STATUS_PREARM_CHECK
                   | d.MAV_SYS_STATUS_SENSOR_PROXIMITY)


@dataclass
class Snapshot:
    """Everything the builders read at one instant (filled by the runner)."""

    t_us: int
    world: object            # sitl.world.World
    vehicle: object          # sitl.vehicle.Vehicle
    meas: Measurement
    pose_ok: bool            # False during a pose dropout
    cfg: object              # sitl.config.SitlConfig
    range_sensor: object     # sitl.sensors.RangeSensor

    @property
    def boot_ms(self) -> int:
        return (self.t_us // 1000) & 0xFFFFFFFF


def heartbeat(s: Snapshot) -> list:
    v = s.vehicle
    base = d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (d.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
    state = d.MAV_STATE_ACTIVE if v.armed else d.MAV_STATE_STANDBY
    return [d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                        base, int(v.mode), state, 3)]


def sys_status(s: Snapshot) -> list:
    healthy = SENSORS_PRESENT
    if not s.pose_ok:
        healthy &= ~(d.MAV_SYS_STATUS_SENSOR_GPS | d.MAV_SYS_STATUS_AHRS)
    if not s.vehicle.rc_active(s.t_us):
        healthy &= ~d.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    enabled = SENSORS_PRESENT
    prearm_enabled, prearm_healthy = s.vehicle.prearm_health()      # Rover's GCS::update_sensor_status_flags
    if not prearm_enabled:
        enabled &= ~d.MAV_SYS_STATUS_PREARM_CHECK
    if not prearm_healthy:
        healthy &= ~d.MAV_SYS_STATUS_PREARM_CHECK
    drop = int(min(s.vehicle.drop_rate, 1.0) * 10000)
    return [d.MAVLink_sys_status_message(SENSORS_PRESENT, enabled, healthy, 100, 12600, 0, 100,
                                         drop, 0, 0, 0, 0, 0, 0, 0, 0)]


def system_time(s: Snapshot) -> list:
    unix_us = int(round(s.cfg.epoch_unix_s * 1e6)) + s.t_us
    return [d.MAVLink_system_time_message(unix_us, s.boot_ms)]


def _latlon(s: Snapshot) -> tuple[int, int]:
    h = s.cfg.home
    lat, lon = mm.local_to_global(h.lat_deg, h.lon_deg, s.meas.north, s.meas.east)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def gps_raw_int(s: Snapshot) -> list:
    if not s.pose_ok:
        return []
    m = s.meas
    lat, lon = _latlon(s)
    speed = math.hypot(m.vn, m.ve)
    cog = mm.heading_cdeg(math.atan2(m.ve, m.vn)) if speed > 0.05 else 0xFFFF
    sigma_mm = max(int(round(s.world.cfg.noise.position_m * 1000.0)), 10)
    return [d.MAVLink_gps_raw_int_message(s.t_us, d.GPS_FIX_TYPE_3D_FIX, lat, lon,
                                          int(round(s.cfg.home.alt_m * 1000)), 80, 120,
                                          int(round(speed * 100)), cog, 14,
                                          int(round(s.cfg.home.alt_m * 1000)), sigma_mm, sigma_mm * 2, 50, 0, 0)]


def attitude(s: Snapshot) -> list:
    if not s.pose_ok:
        return []
    return [d.MAVLink_attitude_message(s.boot_ms, 0.0, 0.0, s.meas.yaw, 0.0, 0.0, s.meas.yaw_rate)]


def local_position_ned(s: Snapshot) -> list:
    if not s.pose_ok:
        return []
    m = s.meas
    return [d.MAVLink_local_position_ned_message(s.boot_ms, m.north, m.east, 0.0, m.vn, m.ve, 0.0)]


def global_position_int(s: Snapshot) -> list:
    if not s.pose_ok:
        return []
    m = s.meas
    lat, lon = _latlon(s)
    return [d.MAVLink_global_position_int_message(
        s.boot_ms, lat, lon, int(round(s.cfg.home.alt_m * 1000)), 0,
        int(round(m.vn * 100)), int(round(m.ve * 100)), 0, mm.heading_cdeg(m.yaw))]


def odometry(s: Snapshot) -> list:
    if not s.pose_ok:
        return []
    m = s.meas
    c, sn = math.cos(m.yaw), math.sin(m.yaw)
    vx, vy = m.vn * c + m.ve * sn, -m.vn * sn + m.ve * c        # body FRD
    n = s.world.cfg.noise
    pos_var = max(n.position_m, 0.01) ** 2
    yaw_var = max(n.heading_rad, 0.001) ** 2
    vel_var = max(n.velocity_mps, 0.01) ** 2
    rate_var = max(n.yaw_rate_rad_s, 0.001) ** 2
    pose_cov = [0.0] * 21
    vel_cov = [0.0] * 21
    for idx, var in zip((0, 6, 11, 15, 18, 20), (pos_var, pos_var, 1e-4, 1e-6, 1e-6, yaw_var)):
        pose_cov[idx] = var
    for idx, var in zip((0, 6, 11, 15, 18, 20), (vel_var, vel_var, 1e-4, 1e-6, 1e-6, rate_var)):
        vel_cov[idx] = var
    return [d.MAVLink_odometry_message(
        s.t_us, d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_FRD, m.north, m.east, 0.0,
        mm.yaw_quaternion(m.yaw), vx, vy, 0.0, 0.0, 0.0, m.yaw_rate, pose_cov, vel_cov,
        0, d.MAV_ESTIMATOR_TYPE_GPS_INS, 100)]


def servo_output_raw(s: Snapshot) -> list:
    pwm = (list(s.vehicle.servo_pwm) + [0] * 16)[:16]
    return [d.MAVLink_servo_output_raw_message(s.t_us & 0xFFFFFFFF, 0, *pwm)]


def rc_channels(s: Snapshot) -> list:
    vals = [s.vehicle.rc(ch, s.t_us) or 0 for ch in range(1, 19)]
    count = max((i + 1 for i, v in enumerate(vals) if v), default=0)
    return [d.MAVLink_rc_channels_message(s.boot_ms, count, *vals, 255 if count else 0)]


def vfr_hud(s: Snapshot) -> list:
    if not s.pose_ok:
        return []
    m = s.meas
    heading = int(round(math.degrees(m.yaw))) % 360
    thr = int(round(abs(s.vehicle.mixer.state.throttle) * 100))
    return [d.MAVLink_vfr_hud_message(0.0, math.hypot(m.vn, m.ve), heading, thr, s.cfg.home.alt_m, 0.0)]


def mission_current(s: Snapshot) -> list:
    v = s.vehicle
    m = v.missions
    return [d.MAVLink_mission_current_message(m.current_seq(), m.total(), m.mavlink_state(),
                                              int(int(v.mode) == 10))]          # mission_mode: AUTO


def home_position(s: Snapshot) -> list:
    v = s.vehicle
    lat, lon, alt = v.home_global()
    n, e = v.home_ne
    return [d.MAVLink_home_position_message(lat, lon, int(round(alt * 1000)), n, e, 0.0, [1.0, 0.0, 0.0, 0.0],
                                            0.0, 0.0, 0.0, s.t_us)]


def gps_global_origin(s: Snapshot) -> list:
    h = s.cfg.home
    return [d.MAVLink_gps_global_origin_message(int(round(h.lat_deg * 1e7)), int(round(h.lon_deg * 1e7)),
                                                int(round(h.alt_m * 1000)), s.t_us)]


def attitude_quaternion(s: Snapshot) -> list:
    if not s.pose_ok:
        return []
    q = mm.yaw_quaternion(s.meas.yaw)
    return [d.MAVLink_attitude_quaternion_message(s.boot_ms, *q, 0.0, 0.0, s.meas.yaw_rate, [0.0, 0.0, 0.0, 0.0])]


def follow_target(s: Snapshot) -> list:
    if not s.cfg.follow_target.enabled:
        return []
    tg = s.world.target()
    h = s.cfg.home
    lat, lon = mm.local_to_global(h.lat_deg, h.lon_deg, tg.north, tg.east)
    return [d.MAVLink_follow_target_message(
        s.t_us // 1000, 0b011, int(round(lat * 1e7)), int(round(lon * 1e7)), h.alt_m,
        [tg.vn, tg.ve, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0], 0)]


def ellipse_obstacles(s: Snapshot) -> list:
    if not s.cfg.ellipse.enabled:
        return []
    return [mm.ellipse_obstacle(ob, s.t_us, simulated=True) for ob in s.world.obstacles()]


def ais_vessels(s: Snapshot) -> list:
    a = s.cfg.ais
    if not a.enabled:
        return []
    h = s.cfg.home
    return [mm.ais_vessel(ob, h.lat_deg, h.lon_deg, a.mmsi_base + ob.id)
            for ob in s.world.obstacles() if 2.0 * ob.a >= a.min_length_m]


def obstacle_distance(s: Snapshot) -> list:
    r = s.cfg.obstacle_distance
    if not r.enabled:
        return []
    n, e, yaw = s.world.plant.pose
    rs = s.range_sensor
    dist = rs.scan_cm(n, e, yaw, s.world.obstacles())
    return [d.MAVLink_obstacle_distance_message(
        s.t_us, d.MAV_DISTANCE_SENSOR_LASER, dist, int(round(rs.increment_deg)),
        int(round(rs.min_range_m * 100)), int(round(rs.max_range_m * 100)),
        float(rs.increment_deg), 0.0, d.MAV_FRAME_BODY_FRD)]


def autopilot_version(s: Snapshot) -> list:
    caps = (d.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | d.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | d.MAV_PROTOCOL_CAPABILITY_MISSION_INT | d.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | d.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED | d.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | d.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | d.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
    version = s.vehicle.params.rover.flight_sw_version       # sitl.rover_version (sitl/version.py)
    return [d.MAVLink_autopilot_version_message(caps, version, 0, 0, 0, b"usvsitl\0", b"\0" * 8,
                                                b"\0" * 8, 0, 0, 0x5553560001, [0] * 18)]


Builder = Callable[[Snapshot], list]

#: message id -> (builder, name). Order is the order messages go out at one instant.
STREAMS: dict[int, tuple[Builder, str]] = {
    d.MAVLINK_MSG_ID_HEARTBEAT: (heartbeat, "HEARTBEAT"),
    d.MAVLINK_MSG_ID_SYS_STATUS: (sys_status, "SYS_STATUS"),
    d.MAVLINK_MSG_ID_SYSTEM_TIME: (system_time, "SYSTEM_TIME"),
    d.MAVLINK_MSG_ID_GPS_RAW_INT: (gps_raw_int, "GPS_RAW_INT"),
    d.MAVLINK_MSG_ID_ATTITUDE: (attitude, "ATTITUDE"),
    d.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: (attitude_quaternion, "ATTITUDE_QUATERNION"),
    d.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (local_position_ned, "LOCAL_POSITION_NED"),
    d.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (global_position_int, "GLOBAL_POSITION_INT"),
    d.MAVLINK_MSG_ID_ODOMETRY: (odometry, "ODOMETRY"),
    d.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: (servo_output_raw, "SERVO_OUTPUT_RAW"),
    d.MAVLINK_MSG_ID_RC_CHANNELS: (rc_channels, "RC_CHANNELS"),
    d.MAVLINK_MSG_ID_VFR_HUD: (vfr_hud, "VFR_HUD"),
    d.MAVLINK_MSG_ID_MISSION_CURRENT: (mission_current, "MISSION_CURRENT"),
    d.MAVLINK_MSG_ID_HOME_POSITION: (home_position, "HOME_POSITION"),
    d.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: (gps_global_origin, "GPS_GLOBAL_ORIGIN"),
    d.MAVLINK_MSG_ID_FOLLOW_TARGET: (follow_target, "FOLLOW_TARGET"),
    d.MAVLINK_MSG_ID_USV_ELLIPSE_OBSTACLE: (ellipse_obstacles, "USV_ELLIPSE_OBSTACLE"),
    d.MAVLINK_MSG_ID_AIS_VESSEL: (ais_vessels, "AIS_VESSEL"),
    d.MAVLINK_MSG_ID_OBSTACLE_DISTANCE: (obstacle_distance, "OBSTACLE_DISTANCE"),
    d.MAVLINK_MSG_ID_AUTOPILOT_VERSION: (autopilot_version, "AUTOPILOT_VERSION"),
}

#: every pose source's messages, streamed at the pose rate (ATTITUDE, LOCAL_POSITION_NED,
#: GLOBAL_POSITION_INT, ODOMETRY)
POSE_IDS = mm.pose_message_ids("camera", "local_position", "global_position", "odometry")


def default_rates(cfg) -> dict[int, float]:
    """Default stream rates (Hz) of a new link, from the `sitl:` configuration."""
    st = cfg.streams
    return {
        d.MAVLINK_MSG_ID_HEARTBEAT: st.heartbeat_hz,
        d.MAVLINK_MSG_ID_SYS_STATUS: st.sys_status_hz,
        d.MAVLINK_MSG_ID_SYSTEM_TIME: st.system_time_hz,
        d.MAVLINK_MSG_ID_GPS_RAW_INT: st.gps_raw_int_hz,
        **{i: cfg.pose_hz for i in POSE_IDS},
        d.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: st.servo_output_raw_hz,
        d.MAVLINK_MSG_ID_RC_CHANNELS: 0.0,
        d.MAVLINK_MSG_ID_VFR_HUD: st.vfr_hud_hz,
        d.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
        d.MAVLINK_MSG_ID_HOME_POSITION: 0.0,
        d.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 0.0,
        d.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.0,
        d.MAVLINK_MSG_ID_FOLLOW_TARGET: cfg.follow_target.rate_hz if cfg.follow_target.enabled else 0.0,
        d.MAVLINK_MSG_ID_USV_ELLIPSE_OBSTACLE: cfg.ellipse.rate_hz if cfg.ellipse.enabled else 0.0,
        d.MAVLINK_MSG_ID_AIS_VESSEL: cfg.ais.rate_hz if cfg.ais.enabled else 0.0,
        d.MAVLINK_MSG_ID_OBSTACLE_DISTANCE: cfg.obstacle_distance.rate_hz if cfg.obstacle_distance.enabled else 0.0,
        d.MAVLINK_MSG_ID_AUTOPILOT_VERSION: 0.0,
    }
