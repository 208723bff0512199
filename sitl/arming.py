"""Rover's arming checks, sans I/O (AP_Arming.cpp, Rover/AP_Arming_Rover.cpp, AP_MotorsUGV).

Arming runs the *pre-arm* checks and, if they pass, the *arm* checks; each failure is one
STATUSTEXT "Arm: <reason>" (CRITICAL) and the command is answered MAV_RESULT_FAILED. The
pre-arm checks also run once a second while disarmed: their result is SYS_STATUS's PREARM_CHECK
health bit, and their failures are announced as "PreArm: <reason>" at once when they start
failing and every 30 s while they do (AP_Arming::update).

- pre-arm: the steering and throttle inputs' calibration (RCn_MIN <= 1300, RCn_MAX >= 1700) and
  every channel's MIN <= TRIM <= MAX (the RC checks); the skid-steer outputs (ThrottleLeft and
  ThrottleRight both or neither; AP_MotorsUGV sends that text itself, always "PreArm: ...");
  a positive waypoint speed (the parameter checks); a mode that allows arming (not RTL,
  SMART_RTL).
- arm: with an RC input received in the last second (RC overrides and MANUAL_CONTROL count;
  the SITL has no radio), the roll (steering, RCMAP_ROLL) and yaw (lateral, RCMAP_YAW) inputs must
  be neutral, and with RC_OPTIONS bit 5 (the default, 32) the throttle too: `control_in` 0, i.e.
  within RCn_TRIM +- RCn_DZ (and the 1 % truncation of the throttle). Rover never sets up its
  pitch channel, whose `control_in` stays 0, so RC2 never fails (measured on Rover 4.8's SITL).
  RC_OPTIONS bit 6 (64) skips roll/pitch/yaw.
- which checks run: ARMING_SKIPCHK (Rover 4.7+) is a bitmask of checks to skip, ARMING_CHECK
  (before) a bitmask of checks to run with bit 0 meaning all (sitl/version.py). With every check
  skipped only the mandatory ones run (none are modelled), arming says "Warning: Arming Checks
  Disabled", and the PREARM_CHECK bit is not enabled.
- force: COMMAND_LONG 400 with param2 2989 or 21196 (GCS_MAVLINK's magic force values) arms
  without the checks.
"""

from __future__ import annotations

from typing import Callable, Optional

from .mixer import STEER_MAX, THROTTLE_MAX, THROTTLE_LEFT, THROTTLE_RIGHT, control_in

CHECK_ALL_OLD = 1                          # ARMING_CHECK bit 0 before 4.7
CHECK_PARAMETERS = 1 << 5
CHECK_RC = 1 << 6
KNOWN_CHECKS = ((1 << 21) - 1) & ~1        # AP_Arming::Check up to CHECK_LAST, without the old ALL bit
FORCE_ARM_VALUES = (2989.0, 21196.0)       # GCS_MAVLINK::magic_force_arm_value, magic_force_arm_disarm_value
RC_CALIB_MIN_LIMIT_PWM = 1300
RC_CALIB_MAX_LIMIT_PWM = 1700
RC_OPTION_ARMING_CHECK_THROTTLE = 1 << 5
RC_OPTION_ARMING_SKIP_CHECK_RPY = 1 << 6
RC_INPUT_RECENT_US = 1_000_000             # rc_arm_checks only looks at inputs of the last second
PREARM_DISPLAY_PERIOD_US = 30_000_000
PREARM_REPORT_AGAIN_US = 4_000_000
CHECK_PERIOD_US = 1_000_000
N_RC = 8


class ArmingChecks:
    """The checks of the vehicle whose parameters `params` are (a ParamTable with `.rover`)."""

    def __init__(self, params):
        self.p = params
        self.prearm_ok = False
        self._last_check_us: Optional[int] = None
        self._last_display_us = 0
        self._report_immediately = False

    # --- which checks --------------------------------------------------------------------
    def enabled_mask(self) -> int:
        """AP_Arming::get_enabled_checks: the known checks that run."""
        if self.p.rover.mav_namespace:
            skip = int(self.p["ARMING_SKIPCHK"]) & 0xFFFFFFFF
            return ~skip & KNOWN_CHECKS
        run = int(self.p["ARMING_CHECK"]) & 0xFFFFFFFF
        return KNOWN_CHECKS if run & CHECK_ALL_OLD else run & KNOWN_CHECKS

    def enabled(self, check: int) -> bool:
        return bool(self.enabled_mask() & check)

    def skip_all(self) -> bool:
        return self.enabled_mask() == 0

    # --- the checks ----------------------------------------------------------------------
    def prearm_failures(self, mode_armable: bool, default_speed: float) -> list[str]:
        """Reasons the pre-arm checks fail (without the "PreArm: "/"Arm: " prefix); texts the
        autopilot always sends with "PreArm: " start with that already."""
        if self.skip_all():
            return []
        p, out = self.p, []
        if self.enabled(CHECK_RC):
            out += self._rc_calibration()
        fns = [int(p[f"SERVO{n}_FUNCTION"]) for n in range(1, 9)]
        if (THROTTLE_LEFT in fns) != (THROTTLE_RIGHT in fns):
            out.append("PreArm: check skid steering config")
        if self.enabled(CHECK_PARAMETERS) and not default_speed > 0:
            out.append("WP_SPEED too low")
        if not mode_armable:
            out.append("Mode not armable")
        return out

    def _rc_calibration(self) -> list[str]:
        p = self.p
        for name, param in (("Steer", "RCMAP_ROLL"), ("Throttle", "RCMAP_THROTTLE")):
            ch = int(p[param])
            if not 1 <= ch <= N_RC:
                continue
            if p[f"RC{ch}_MIN"] > RC_CALIB_MIN_LIMIT_PWM:
                return [f"{name} radio min too high"]
            if p[f"RC{ch}_MAX"] < RC_CALIB_MAX_LIMIT_PWM:
                return [f"{name} radio max too low"]
        out = []
        for n in range(1, N_RC + 1):
            if p[f"RC{n}_MIN"] > p[f"RC{n}_TRIM"]:
                out.append(f"RC{n}_MIN is greater than RC{n}_TRIM")
            if p[f"RC{n}_MAX"] < p[f"RC{n}_TRIM"]:
                out.append(f"RC{n}_MAX is less than RC{n}_TRIM")
        return out

    def rc_neutral_failures(self, rc: Callable[[int], Optional[int]], last_input_us: Optional[int],
                            now_us: int) -> list[str]:
        """AP_Arming::rc_arm_checks: the sticks must be neutral if any RC input is recent."""
        if self.skip_all() or not self.enabled(CHECK_RC):
            return []
        if last_input_us is None or now_us - last_input_us > RC_INPUT_RECENT_US:
            return []
        p, out = self.p, []
        options = int(p["RC_OPTIONS"])
        checks = []
        if not options & RC_OPTION_ARMING_SKIP_CHECK_RPY:
            checks += [("Roll", int(p["RCMAP_ROLL"]), STEER_MAX), ("Yaw", int(p["RCMAP_YAW"]), THROTTLE_MAX)]
        if options & RC_OPTION_ARMING_CHECK_THROTTLE:
            checks += [("Throttle", int(p["RCMAP_THROTTLE"]), THROTTLE_MAX)]
        for name, ch, high in checks:
            pwm = rc(ch)
            if pwm is None or not 1 <= ch <= N_RC:
                continue
            if control_in(pwm, p[f"RC{ch}_MIN"], p[f"RC{ch}_TRIM"], p[f"RC{ch}_MAX"], p[f"RC{ch}_DZ"],
                          high, bool(p[f"RC{ch}_REVERSED"])) != 0:
                out.append(f"{name} (RC{ch}) is not neutral")
        return out

    # --- the 1 Hz pre-arm state ------------------------------------------------------------
    def update(self, now_us: int, armed: bool, mode_armable: bool, default_speed: float) -> list[str]:
        """Once a second while disarmed: the pre-arm result (`prearm_ok`) and the "PreArm: "
        texts due now."""
        if self._last_check_us is not None and now_us - self._last_check_us < CHECK_PERIOD_US:
            return []
        self._last_check_us = now_us
        if armed:
            self.prearm_ok = True
            return []
        fails = self.prearm_failures(mode_armable, default_speed)
        ok = not fails
        if not ok and self.prearm_ok:
            self._report_immediately = True
        self.prearm_ok = ok
        since = now_us - self._last_display_us
        if fails and ((self._report_immediately and since > PREARM_REPORT_AGAIN_US)
                      or since > PREARM_DISPLAY_PERIOD_US):
            self._report_immediately = False
            self._last_display_us = now_us
            return [f if f.startswith("PreArm: ") else f"PreArm: {f}" for f in fails]
        return []
