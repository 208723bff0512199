"""Output profiles: a Pilot command as the messages one kind of autopilot acts on.

- `ardupilot_skid`: RC_CHANNELS_OVERRIDE of the steering and throttle inputs in MANUAL, the
  inverse of Rover's input path (RC scaling with dead zone, the PILOT_STEER_TYPE rule of
  Mode::get_pilot_input, skid-steer mix left = throttle + steering, right = throttle -
  steering, MOT_THST_ASYM on reverse, MOT_THR_MIN and MOT_THST_EXPO), sent with the GCS system
  id Rover accepts overrides from (MAV_GCS_SYSID, SYSID_MYGCS before Rover 4.7).
- `ardupilot_passthrough`: one RC channel per propeller (SERVOn_FUNCTION = RCINn).
- `sitl_exact`: the bundled simulator's USV_EXACT_THRUST (newtons).
- `guided_velocity`: planner only: the field's desired velocity as SET_POSITION_TARGET_LOCAL_NED
  with position, acceleration, yaw and yaw rate ignored (ArduPilot GUIDED); Rover then turns to
  the vector's direction and drives forward at its length, in every direction. Velocity with a
  yaw would make Rover back up whenever the north component is negative
  (GCS_MAVLink_Rover.cpp, handle_set_position_target_local_ned). Stop is zero velocity with a
  zero turn rate (no speed, no turn, not astern).

Forces become normalised propeller commands through the vessel's thruster curve; the command
may first pass the output stage's rate limit (`CommandSlew`, `output.max_command_rate_per_s`).
Every profile
also has `stop()` (zero thrust, still overriding) and `release()` (hand control back). The
autopilot's own parameters reach a profile only through `calibrate()`.
"""

from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass
from typing import Mapping, Optional

from ..core.types import Status, ThrustCommand
from ..core.vessel import Vessel
from ..mavlink import dialect as d
from .mission import OutputConfig, PassthroughProfile, SkidProfile
from ..config.profiles import PROFILE_MODES, RC_OVERRIDE_PROFILES


@dataclass(frozen=True)
class Outgoing:
    """A message to send; `source_system` overrides the link's own system id when set."""

    msg: object
    source_system: Optional[int] = None


def inverse_thrust_scaling(out: float, throttle_min_pct: float, expo: float) -> float:
    """The Rover throttle in [-1, 1] whose MOT_THR_MIN / MOT_THST_EXPO scaling gives `out`."""
    if out == 0.0:
        return 0.0
    a = min(abs(out), 1.0)
    if expo != 0.0:
        a = a * ((1.0 - expo) + expo * a)        # inverse of the expo linearisation
    m = throttle_min_pct / 100.0
    if m > 0.0:
        if a < m:                                # Rover jumps from 0 to MOT_THR_MIN: round
            return 0.0 if a < m / 2.0 else math.copysign(1e-9, out)
        a = (a - m) / (1.0 - m)
    return math.copysign(a, out)


def inverse_skid_mix(left: float, right: float, asymmetry: float) -> tuple[float, float]:
    """(steering, throttle) for motor outputs (left, right) in [-1, 1] (AP_MotorsUGV skid steer).

    Rover multiplies a reverse output by MOT_THST_ASYM; feasible outputs need no saturation
    handling, so the mix inverts exactly.
    """
    asym = max(asymmetry, 1.0)
    lp = left if left >= 0.0 else left / asym
    rp = right if right >= 0.0 else right / asym
    return (lp - rp) / 2.0, (lp + rp) / 2.0


#: PILOT_STEER_TYPE (Rover/defines.h): 0 default and 2 reverse the steering input while the
#: throttle input is negative, 1 reads the two inputs as left and right paddles, 3 passes both
STEER_DEFAULT, STEER_TWO_PADDLES, STEER_DIR_REVERSED, STEER_DIR_UNCHANGED = 0, 1, 2, 3
STEER_TYPES = (STEER_DEFAULT, STEER_TWO_PADDLES, STEER_DIR_REVERSED, STEER_DIR_UNCHANGED)
THROTTLE_RANGE = 100         # Rover's throttle input is an integer percent (RC_Channel control_in)
#: a steering override this close (µs) to the dead zone's edge is sent as trim: Rover reads it
#: as 0.2 % at most, and 1469 / 1531 µs flickering with the sign of a steering that is really
#: zero looked like 8 reversals a second on its SITL
STEERING_EDGE_US = 1


def rc_control_in(pwm: int, rc_min: int, rc_trim: int, rc_max: int, dead_zone: int, high: int) -> int:
    """The integer input Rover reads from `pwm` on an angle channel of +-`high` (dead zone
    around trim, truncated toward zero): its sign decides the PILOT_STEER_TYPE 0/2 reversal."""
    if pwm > rc_trim + dead_zone and rc_max > rc_trim + dead_zone:
        return int(high * (pwm - rc_trim - dead_zone) / (rc_max - rc_trim - dead_zone))
    if pwm < rc_trim - dead_zone and rc_trim - dead_zone > rc_min:
        return int(high * (pwm - rc_trim + dead_zone) / (rc_trim - dead_zone - rc_min))
    return 0


def rc_pwm(value: float, rc_min: int, rc_trim: int, rc_max: int, dead_zone: int = 0) -> int:
    """RC input PWM that Rover reads as `value` in [-1, 1] (inverse of its dead-zone scaling)."""
    v = min(max(value, -1.0), 1.0)
    if v > 0.0:
        pwm = rc_trim + dead_zone + v * (rc_max - rc_trim - dead_zone)
    elif v < 0.0:
        pwm = rc_trim - dead_zone + v * (rc_trim - dead_zone - rc_min)
    else:
        pwm = rc_trim
    return int(round(min(max(pwm, rc_min), rc_max)))


def _override(target_system: int, target_component: int, channels: dict[int, int]):
    """RC_CHANNELS_OVERRIDE setting `channels`, leaving every other channel alone (UINT16_MAX
    for 1-8, 0 for 9-18, as the message definition says)."""
    values = [0xFFFF] * 8 + [0] * 10
    for ch, pwm in channels.items():
        values[ch - 1] = pwm
    return d.MAVLink_rc_channels_override_message(target_system, target_component, *values)


class Profile:
    name = ""

    def __init__(self, cfg: OutputConfig, vessel: Vessel, target_system: int, target_component: int):
        self.cfg, self.vessel = cfg, vessel
        self.ts, self.tc = target_system, target_component
        self.gcs_system_id = cfg.gcs_system_id
        #: RC channels -> PWM of the last override sent (RC profiles), for the takeover check
        self.sent_channels: dict[int, int] = {}

    @property
    def modes(self) -> tuple[str, ...]:
        """The autopilot modes in which this profile's commands move the boat."""
        return PROFILE_MODES[self.name]

    @property
    def uses_rc_overrides(self) -> bool:
        return self.name in RC_OVERRIDE_PROFILES

    #: the autopilot parameter that bounds how long the last command acts when nothing follows
    #: (Rover's RC override timeout; the bundled SITL applies it to USV_EXACT_THRUST too)
    command_timeout_param: Optional[str] = None

    def configured_parameters(self) -> dict[str, float]:
        """The mission's own values of `autopilot_parameters()` (used where the autopilot's
        value is out of range)."""
        return {}

    def autopilot_parameters(self) -> tuple[str, ...]:
        """Names of the autopilot parameters `calibrate` wants (none for most profiles)."""
        return ()

    def calibrate(self, params: Mapping[str, float]) -> list[str]:
        """Take the autopilot's values of `autopilot_parameters()`; returns warnings."""
        return []

    def command(self, cmd: ThrustCommand, status: Status, time_boot_ms: int) -> list[Outgoing]:
        raise NotImplementedError

    def stop(self, time_boot_ms: int) -> list[Outgoing]:
        return self.command(ThrustCommand.zero(), None, time_boot_ms)

    def release(self) -> list[Outgoing]:
        return []


#: Rover's input and mixer parameters the skid-steer profile inverts (plus RCn_MIN/TRIM/MAX/DZ
#: and the GCS system id: SYSID_MYGCS up to Rover 4.6, MAV_GCS_SYSID since; handshake.PARAM_ALIASES)
SKID_PARAMS = ("RCMAP_ROLL", "RCMAP_THROTTLE", "MOT_THST_ASYM", "MOT_THST_EXPO", "MOT_THR_MIN",
               "PILOT_STEER_TYPE", "SYSID_MYGCS")


class SkidSteerProfile(Profile):
    name = "ardupilot_skid"
    command_timeout_param = "RC_OVERRIDE_TIME"

    def __init__(self, *args, skid: Optional[SkidProfile] = None):
        super().__init__(*args)
        self.skid = skid or self.cfg.skid
        #: per-channel RC calibration (min, trim, max, dead zone); the autopilot's, once read
        self.calibration: dict[int, tuple[int, int, int, int]] = {}

    def autopilot_parameters(self) -> tuple[str, ...]:
        if not self.cfg.skid.read_parameters:
            return ()
        k = self.cfg.skid
        names = list(SKID_PARAMS)
        for ch in (k.steering_channel, k.throttle_channel):
            names += [f"RC{ch}_MIN", f"RC{ch}_TRIM", f"RC{ch}_MAX", f"RC{ch}_DZ"]
        return tuple(names)

    def configured_parameters(self) -> dict[str, float]:
        k = self.cfg.skid
        out = {"RCMAP_ROLL": k.steering_channel, "RCMAP_THROTTLE": k.throttle_channel,
               "MOT_THST_ASYM": k.thrust_asymmetry, "MOT_THST_EXPO": k.thrust_expo,
               "MOT_THR_MIN": k.throttle_min_pct, "PILOT_STEER_TYPE": k.pilot_steer_type,
               "SYSID_MYGCS": self.cfg.gcs_system_id}
        for ch in (k.steering_channel, k.throttle_channel):
            out.update({f"RC{ch}_MIN": k.rc_min, f"RC{ch}_TRIM": k.rc_trim, f"RC{ch}_MAX": k.rc_max,
                        f"RC{ch}_DZ": k.rc_dead_zone})
        return {n: float(v) for n, v in out.items() if n in self.autopilot_parameters()}

    def calibrate(self, params: Mapping[str, float]) -> list[str]:
        """Rover's channel map, mixer and RC calibration and GCS id, as the autopilot has them
        (each value already range-checked; see plausibility.AUTOPILOT_PARAM_RANGES)."""
        p, k = params, self.cfg.skid
        warnings = []
        st, th = int(p["RCMAP_ROLL"]), int(p["RCMAP_THROTTLE"])
        if st == th:
            warnings.append(f"autopilot maps steering and throttle both to {st}; keeping the mission's")
            st, th = k.steering_channel, k.throttle_channel
        elif (st, th) != (k.steering_channel, k.throttle_channel):
            warnings.append(f"autopilot maps steering/throttle to {st}/{th}")
        self.skid = dataclasses.replace(k, steering_channel=st, throttle_channel=th,
                                        thrust_asymmetry=max(p["MOT_THST_ASYM"], 1.0),
                                        thrust_expo=p["MOT_THST_EXPO"], throttle_min_pct=p["MOT_THR_MIN"],
                                        pilot_steer_type=int(p["PILOT_STEER_TYPE"]))
        for ch in (k.steering_channel, k.throttle_channel):
            cal = (int(p[f"RC{ch}_MIN"]), int(p[f"RC{ch}_TRIM"]), int(p[f"RC{ch}_MAX"]), int(p[f"RC{ch}_DZ"]))
            if cal[0] < cal[1] < cal[2] and cal[1] - cal[0] > cal[3] and cal[2] - cal[1] > cal[3]:
                self.calibration[ch] = cal
            else:
                warnings.append(f"RC{ch} calibration {cal} unusable; keeping the mission's")
        self.gcs_system_id = int(p["SYSID_MYGCS"])
        return warnings

    def _cal(self, channel: int) -> tuple[int, int, int, int]:
        k = self.skid
        return self.calibration.get(channel, (k.rc_min, k.rc_trim, k.rc_max, k.rc_dead_zone))

    def _pwm(self, channel: int, value: float) -> int:
        return rc_pwm(value, *self._cal(channel))

    def channels(self, cmd: ThrustCommand) -> dict[int, int]:
        """The two overrides whose reading by Rover (Mode::get_pilot_input for the vehicle's
        PILOT_STEER_TYPE, then the skid-steer mix) gives the command's motor outputs."""
        k = self.skid
        left = inverse_thrust_scaling(cmd.port_cmd, k.throttle_min_pct, k.thrust_expo)
        right = inverse_thrust_scaling(cmd.starboard_cmd, k.throttle_min_pct, k.thrust_expo)
        steering, throttle = inverse_skid_mix(left, right, k.thrust_asymmetry)
        st_ch, th_ch = k.steering_channel, k.throttle_channel
        if k.pilot_steer_type == STEER_TWO_PADDLES:
            # throttle = (L + R) / 2, steering = (L - R) / 2: the paddles are the mix's sides
            return {st_ch: self._pwm(st_ch, steering + throttle), th_ch: self._pwm(th_ch, throttle - steering)}
        th_pwm = self._pwm(th_ch, throttle)
        if k.pilot_steer_type != STEER_DIR_UNCHANGED and \
                rc_control_in(th_pwm, *self._cal(th_ch), THROTTLE_RANGE) < 0:
            steering = -steering             # Rover negates it again while its throttle input < 0
        st_pwm = self._pwm(st_ch, steering)
        _, trim, _, dz = self._cal(st_ch)
        if abs(st_pwm - trim) <= dz + STEERING_EDGE_US:
            st_pwm = trim
        return {st_ch: st_pwm, th_ch: th_pwm}

    def command(self, cmd, status, time_boot_ms):
        self.sent_channels = self.channels(cmd)
        return [Outgoing(_override(self.ts, self.tc, self.sent_channels), self.gcs_system_id)]

    def release(self):
        k = self.skid
        zero = {k.steering_channel: 0, k.throttle_channel: 0}
        if k.steering_channel > 8 or k.throttle_channel > 8:
            zero = {ch: (0 if ch <= 8 else 0xFFFE) for ch in zero}
        return [Outgoing(_override(self.ts, self.tc, zero), self.gcs_system_id)]


class PassthroughProfileOut(Profile):
    name = "ardupilot_passthrough"
    command_timeout_param = "RC_OVERRIDE_TIME"

    def _pwm(self, c: float, p: PassthroughProfile) -> int:
        return rc_pwm(c, p.pwm_min, p.pwm_trim, p.pwm_max)

    def command(self, cmd, status, time_boot_ms):
        p = self.cfg.passthrough
        self.sent_channels = {p.port_channel: self._pwm(cmd.port_cmd, p),
                              p.starboard_channel: self._pwm(cmd.starboard_cmd, p)}
        return [Outgoing(_override(self.ts, self.tc, self.sent_channels), self.gcs_system_id)]

    def release(self):
        p = self.cfg.passthrough
        return [Outgoing(_override(self.ts, self.tc, {p.port_channel: 0, p.starboard_channel: 0}),
                         self.gcs_system_id)]


class ExactProfile(Profile):
    name = "sitl_exact"
    command_timeout_param = "RC_OVERRIDE_TIME"

    def command(self, cmd, status, time_boot_ms):
        return [Outgoing(d.MAVLink_usv_exact_thrust_message(time_boot_ms * 1000, self.ts, self.tc, 0,
                                                            cmd.port_n, cmd.starboard_n))]

    def stop(self, time_boot_ms):
        return [Outgoing(d.MAVLink_usv_exact_thrust_message(time_boot_ms * 1000, self.ts, self.tc,
                                                            d.USV_THRUST_FLAGS_STOP, 0.0, 0.0))]


_IGNORE_POS_ACC = (d.POSITION_TARGET_TYPEMASK_X_IGNORE | d.POSITION_TARGET_TYPEMASK_Y_IGNORE
                   | d.POSITION_TARGET_TYPEMASK_Z_IGNORE | d.POSITION_TARGET_TYPEMASK_AX_IGNORE
                   | d.POSITION_TARGET_TYPEMASK_AY_IGNORE | d.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
#: velocity only: Rover heads along the vector at its length, forward (yaw and yaw rate ignored)
GUIDED_VELOCITY_MASK = (_IGNORE_POS_ACC | d.POSITION_TARGET_TYPEMASK_YAW_IGNORE
                        | d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
#: stop: zero velocity and zero turn rate (yaw ignored): no speed and no turn
GUIDED_STOP_MASK = _IGNORE_POS_ACC | d.POSITION_TARGET_TYPEMASK_YAW_IGNORE
#: below this desired speed (m/s) the target is a stop (the vector's direction means nothing)
GUIDED_MIN_SPEED_MPS = 0.02


def cruise_throttle_pct(vessel: Vessel, speed_mps: float) -> float:
    """Rover's CRUISE_THROTTLE for CRUISE_SPEED = `speed_mps` on this vessel: the whole percent
    of each propeller's command whose thrust holds that speed against the surge drag
    (d1 v^alpha1, Eq. 26), 1..100."""
    m = vessel.model
    drag = m.d1 * speed_mps ** m.alpha1
    return float(min(max(round(100.0 * vessel.thrusters.command(drag / 2.0)), 1), 100))


class GuidedVelocityProfile(Profile):
    name = "guided_velocity"

    def __init__(self, *args, speed_cap_mps: Optional[float] = None):
        super().__init__(*args)
        self.speed_cap_mps = speed_cap_mps

    def speed_parameters(self) -> dict[str, float]:
        """Rover's speed parameters for GUIDED velocity targets (AR_AttitudeControl's speed
        loop, get_throttle_out_speed): WP_SPEED caps the target speed, and the throttle feed-
        forward is speed x CRUISE_THROTTLE / CRUISE_SPEED. With Rover's skid-boat defaults
        (3 m/s at 75 %) a 2 m/s target starts at 50 % throttle on a hull that needs 4 %: the
        boat overshot to 3.1 m/s. The planner's cap and the vessel's own throttle at it make
        the feed-forward right at the cap."""
        if self.speed_cap_mps is None:
            return {}
        v = self.speed_cap_mps
        return {"WP_SPEED": v, "CRUISE_SPEED": v, "CRUISE_THROTTLE": cruise_throttle_pct(self.vessel, v)}

    def _target(self, time_boot_ms: int, vn: float, ve: float):
        if math.hypot(vn, ve) > GUIDED_MIN_SPEED_MPS:
            mask = GUIDED_VELOCITY_MASK
        else:
            mask, vn, ve = GUIDED_STOP_MASK, 0.0, 0.0
        return d.MAVLink_set_position_target_local_ned_message(
            time_boot_ms & 0xFFFFFFFF, self.ts, self.tc, d.MAV_FRAME_LOCAL_NED, mask,
            0.0, 0.0, 0.0, vn, ve, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def command(self, cmd, status, time_boot_ms):
        if status is None:
            return self.stop(time_boot_ms)
        return [Outgoing(self._target(time_boot_ms, status.desired_vn, status.desired_ve))]

    def stop(self, time_boot_ms):
        return [Outgoing(self._target(time_boot_ms, 0.0, 0.0))]


PROFILE_CLASSES: dict[str, type[Profile]] = {
    cls.name: cls for cls in (SkidSteerProfile, PassthroughProfileOut, ExactProfile, GuidedVelocityProfile)}


def make_profile(cfg: OutputConfig, vessel: Vessel, target_system: int, target_component: int,
                 speed_cap_mps: Optional[float] = None) -> Profile:
    """`speed_cap_mps`: the planner's cap (the GUIDED profile sets Rover's speeds to it)."""
    cls = PROFILE_CLASSES[cfg.profile]
    if cls is GuidedVelocityProfile:
        return cls(cfg, vessel, target_system, target_component, speed_cap_mps=speed_cap_mps)
    return cls(cfg, vessel, target_system, target_component)
