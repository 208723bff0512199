"""ArduPilot Rover's path from RC input to servo PWM for a skid-steer boat, and PWM to force.

Written from ArduPilot's behaviour (RC_Channel angle scaling with dead zone, Mode's pilot input
by PILOT_STEER_TYPE with the skid-steer saturation rule, AP_MotorsUGV throttle slew,
output_skid_steering with thrust asymmetry and MOT_STR_THR_MIX priority, throttle min/expo
scaling, SRV_Channel angle-to-PWM), and checked against Rover 4.8's SITL (docs/ardupilot.md):

    steering, throttle in [-1, 1]  ->  left = throttle + steering, right = throttle - steering

Rover reads a stick as an integer `control_in` (RC_Channel::get_control_in): steering in
centidegrees (+-4500), throttle and the lateral input in percent (+-100), each truncated toward
zero, so a throttle 4 us beyond the dead zone is still 0 % and throttle moves in 1 % steps. Servo
PWM is truncated toward trim likewise (SRV_Channel::pwm_from_angle).

Servo functions: 73 ThrottleLeft, 74 ThrottleRight, 51..66 RCIN1..16 (pass-through of an RC
input), 0 disabled (no pulses). The ESC of each propeller maps PWM to a normalised command
(pwm - 1500) / 500 and the vessel's thruster curve maps that to newtons.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

THROTTLE_LEFT = 73         # servo function ThrottleLeft
THROTTLE_RIGHT = 74        # servo function ThrottleRight
#: the propellers' ESCs: neutral pulse, half range (full ahead = neutral + half range) and the
#: shortest pulse they take for a command (below it: no pulses, no thrust)
ESC_NEUTRAL_PWM = 1500
ESC_HALF_RANGE_PWM = 500
ESC_MIN_PULSE_PWM = 800
RCIN1 = 51
RCIN16 = 66
N_SERVOS = 8
STEER_MAX = 4500           # the steering channel's angle (centidegrees at full stick)
THROTTLE_MAX = 100         # the throttle and lateral channels' angle (percent)
#: PILOT_STEER_TYPE (Rover/defines.h PilotSteerType)
STEER_DEFAULT, STEER_TWO_PADDLES, STEER_DIR_REVERSED, STEER_DIR_UNCHANGED = 0, 1, 2, 3


def rc_normalised(pwm: float, rmin: float, trim: float, rmax: float, dz: float = 0.0,
                  reversed_: bool = False) -> float:
    """An RC input as a centred control in [-1, 1], with a dead zone around trim."""
    r = min(max(pwm, rmin), rmax)
    hi, lo = trim + dz, trim - dz
    sign = -1.0 if reversed_ else 1.0
    if r > hi and rmax != hi:
        return sign * (r - hi) / (rmax - hi)
    if r < lo and lo != rmin:
        return sign * (r - lo) / (lo - rmin)
    return 0.0


def control_in(pwm: float, rmin: float, trim: float, rmax: float, dz: float, high: int,
               reversed_: bool = False) -> int:
    """RC_Channel's `control_in` of an angle channel: +-`high` beyond trim +- dz, truncated
    toward zero (an int16 in Rover). 0 means neutral (the arming check's test)."""
    r = min(max(pwm, rmin), rmax)
    hi, lo = trim + dz, trim - dz
    sign = -1 if reversed_ else 1
    if r > hi and rmax != hi:
        return sign * int(high * (r - hi) / (rmax - hi))
    if r < lo and lo != rmin:
        return sign * int(high * (r - lo) / (lo - rmin))
    return 0


def skid_steer(steering: float, throttle: float, asymmetry: float = 1.0,
               steer_throttle_mix: float = 0.5) -> tuple[float, float]:
    """(left, right) motor outputs in [-1, 1] from steering and throttle in [-1, 1]."""
    asym = max(asymmetry, 1.0)
    lower = -1.0 / asym
    best = (1.0 + lower) * 0.5                       # throttle with the widest steering range
    st_range = (max(throttle, 0.0) - lower) if throttle < best else (1.0 - best)
    steering = min(max(steering, -st_range), st_range)
    throttle = min(max(throttle, lower), 1.0)
    hi = throttle + abs(steering)
    lo = throttle - abs(steering)
    sat = max(hi, lo / lower)
    if sat > 1.0:
        mix = min(max(steer_throttle_mix, 0.0), 1.0)
        fair = 1.0 / sat
        if mix >= 0.5:                               # steering has priority
            steering *= fair + (1.0 - fair) * (mix - 0.5) / 0.5
            throttle = 1.0 - abs(steering) if throttle >= best else abs(steering) + lower
        else:                                        # throttle has priority
            throttle *= fair + (1.0 - fair) * (0.5 - mix) / 0.5
            sign = 1.0 if steering > 0.0 else -1.0
            steering = ((1.0 - throttle) if throttle >= best else (throttle - lower)) * sign
    left, right = throttle + steering, throttle - steering
    if left < 0.0:
        left *= asym
    if right < 0.0:
        right *= asym
    return left, right


def scaled_throttle(t: float, thr_min_pct: float = 0.0, expo: float = 0.0) -> float:
    """MOT_THR_MIN and MOT_THST_EXPO applied to a throttle in [-1, 1]."""
    if t == 0.0:
        return 0.0
    if thr_min_pct > 0.0:
        m = thr_min_pct / 100.0
        t = math.copysign(m, t) + t * (1.0 - m)
    if expo == 0.0 or not -1.0 <= expo <= 1.0:
        return t
    a = min(abs(t), 1.0)
    return math.copysign(((expo - 1.0) + math.sqrt((1.0 - expo) ** 2 + 4.0 * expo * a)) / (2.0 * expo), t)


def servo_pwm(value: float, smin: float, trim: float, smax: float, reversed_: bool = False) -> int:
    """A centred output in [-1, 1] as servo PWM (µs) between SERVOn_MIN/TRIM/MAX."""
    v = min(max(value, -1.0), 1.0)
    if reversed_:
        v = -v
    # truncated toward trim, as Rover; the 1e-6 keeps a sum that is whole in Rover's float32
    # (0.6 - 0.4 of 500 us) whole in double precision too. Within 1 us of Rover's.
    if v >= 0.0:
        return int(trim) + int(v * (smax - trim) + 1e-6)
    return int(trim) - int(-v * (trim - smin) + 1e-6)


def esc_pwm(command: float) -> int:
    """The ESC pulse (µs) of a normalised propeller command in [-1, 1] (the inverse of `esc_command`)."""
    return int(round(ESC_NEUTRAL_PWM + ESC_HALF_RANGE_PWM * command))


def esc_command(pwm: float) -> float:
    """Normalised propeller command of an ESC calibrated 1000-2000 µs; 0 without pulses."""
    if pwm < ESC_MIN_PULSE_PWM:
        return 0.0
    return min(max((pwm - ESC_NEUTRAL_PWM) / ESC_HALF_RANGE_PWM, -1.0), 1.0)


@dataclass
class MixerState:
    steering: float = 0.0          # after the pilot-input rules, [-1, 1]
    throttle: float = 0.0
    left: float = 0.0              # motor outputs, [-1, 1]
    right: float = 0.0


class RoverMixer:
    """Stateful Rover output stage: parameters read through `param(name)` on every update."""

    def __init__(self, param: Callable[[str], float], version: Callable[[], int] = lambda: 0):
        self.p = param
        self.version = version
        self.throttle_prev = 0.0
        self.state = MixerState()
        self._servo_cfg: list = []
        self._servo_ver = None

    def _servos(self) -> list:
        v = self.version()
        if v != self._servo_ver or not self._servo_cfg:
            self._servo_ver = v
            self._servo_cfg = [(int(self.p(f"SERVO{n}_FUNCTION")), self.p(f"SERVO{n}_MIN"),
                                self.p(f"SERVO{n}_TRIM"), self.p(f"SERVO{n}_MAX"),
                                bool(self.p(f"SERVO{n}_REVERSED"))) for n in range(1, N_SERVOS + 1)]
        return self._servo_cfg

    def reset(self):
        self.throttle_prev = 0.0
        self.state = MixerState()

    def _slew(self, throttle: float, dt: float) -> float:
        rate = self.p("MOT_SLEWRATE") / 100.0
        if rate <= 0.0:
            return throttle
        step = rate * dt
        return min(max(throttle, self.throttle_prev - step), self.throttle_prev + step)

    def _channel(self, n: int) -> tuple:
        return (self.p(f"RC{n}_MIN"), self.p(f"RC{n}_TRIM"), self.p(f"RC{n}_MAX"), self.p(f"RC{n}_DZ"))

    def rc_input(self, channel: int, rc: Callable[[int], Optional[int]]) -> float:
        """An RC input in [-1, 1] with its dead zone (RC_Channel::norm_input_dz); 0 without one."""
        pwm = rc(channel)
        if pwm is None:
            return 0.0
        return rc_normalised(pwm, *self._channel(channel), bool(self.p(f"RC{channel}_REVERSED")))

    def control_in(self, channel: int, rc: Callable[[int], Optional[int]], high: int) -> int:
        """RC_Channel::get_control_in of an angle channel of +-`high`; 0 without an input."""
        pwm = rc(channel)
        if pwm is None:
            return 0
        return control_in(pwm, *self._channel(channel), high, bool(self.p(f"RC{channel}_REVERSED")))

    def pilot_input(self, rc: Callable[[int], Optional[int]]) -> tuple[float, float]:
        """Rover's Mode::get_pilot_input: (steering, throttle) in [-1, 1] by PILOT_STEER_TYPE:
        0 default and 2 (direction reversed when backing up): steering reversed while the throttle
        input is negative; 1 two paddles: the steering channel is the left paddle and the
        throttle channel the right one (throttle their mean, steering half their difference);
        3 (direction unchanged when backing up): both as they are. Used by every mode that
        reads the sticks."""
        st_ch, th_ch = int(self.p("RCMAP_ROLL")), int(self.p("RCMAP_THROTTLE"))
        if rc(st_ch) is None and rc(th_ch) is None:
            return 0.0, 0.0                          # radio failsafe: centred, zero throttle
        kind = int(self.p("PILOT_STEER_TYPE"))
        if kind == STEER_TWO_PADDLES:
            left, right = self.rc_input(st_ch, rc), self.rc_input(th_ch, rc)
            return 0.5 * (left - right), 0.5 * (left + right)
        steering = self.control_in(st_ch, rc, STEER_MAX) / STEER_MAX
        throttle = self.control_in(th_ch, rc, THROTTLE_MAX) / THROTTLE_MAX
        if kind != STEER_DIR_UNCHANGED and throttle < 0.0:
            steering = -steering
        return steering, throttle

    def pilot(self, rc: Callable[[int], Optional[int]], dt: float) -> tuple[float, float]:
        """MANUAL-mode steering and throttle from the RC inputs (Mode::
        get_pilot_desired_steering_and_throttle): the pilot input, scaled back together when
        |steering| + |throttle| > 1 (skid steering), the throttle slew-limited (MOT_SLEWRATE)
        and, for PILOT_STEER_TYPE 0 and 2, the steering reversed again while the limit holds the
        throttle on the other side of zero."""
        steering, throttle = self.pilot_input(rc)
        sat = abs(steering) + abs(throttle)
        if sat > 1.0:
            steering, throttle = steering / sat, throttle / sat
        limited = self._slew(throttle, dt)
        if (throttle < 0.0) != (limited < 0.0) and \
                int(self.p("PILOT_STEER_TYPE")) in (STEER_DEFAULT, STEER_DIR_REVERSED):
            steering = -steering
        return steering, limited

    def output(self, armed: bool, steering: float, throttle: float, dt: float) -> MixerState:
        """Motor outputs for steering and throttle demands (throttle slew-limited here)."""
        if not armed:
            throttle = 0.0
        tmax = self.p("MOT_THR_MAX") / 100.0
        throttle = min(max(throttle, -tmax), tmax)
        throttle = self._slew(throttle, dt)
        self.throttle_prev = throttle
        steering = min(max(steering, -1.0), 1.0)
        if not armed:
            self.state = MixerState(steering, 0.0, 0.0, 0.0)
            return self.state
        left, right = skid_steer(steering, throttle, self.p("MOT_THST_ASYM"), self.p("MOT_STR_THR_MIX"))
        thr_min, expo = self.p("MOT_THR_MIN"), self.p("MOT_THST_EXPO")
        self.state = MixerState(steering, throttle, scaled_throttle(left, thr_min, expo),
                                scaled_throttle(right, thr_min, expo))
        return self.state

    def servo_outputs(self, armed: bool, rc: Callable[[int], Optional[int]]) -> list[int]:
        """PWM of SERVO1..8 from the last `output` and the RC inputs (pass-through functions)."""
        out = []
        st = self.state
        safe_zero = bool(self.p("MOT_SAFE_DISARM"))
        for fn, smin, trim, smax, rev in self._servos():
            if fn in (THROTTLE_LEFT, THROTTLE_RIGHT):
                if not armed:
                    out.append(0 if safe_zero else int(trim))
                else:
                    out.append(servo_pwm(st.left if fn == THROTTLE_LEFT else st.right, smin, trim, smax, rev))
            elif RCIN1 <= fn <= RCIN16:
                pwm = rc(fn - RCIN1 + 1) if armed else None
                out.append(int(trim) if pwm is None else int(min(max(pwm, smin), smax)))
            else:
                out.append(0)
        return out
