"""Fit of the vessel model (paper Eq. 26, signed powers) to a flight log.

With u = R(ψ)ᵀ(ṗ − c) the body velocity through the water (c: a constant current), ω = ψ̇,
f = f_p + f_s and T = (f_p − f_s) B/2 the propeller wrench (each force a first-order lag of
its command, time constant τ), Eq. 26 reads

    surge   m11 u̇x − m22 uy ω + d1 g1(ux)               = f
    sway    m22 u̇y + m11 ux ω + d2 g2(uy)               = 0
    yaw     m33 ω̇ + (m22 − m11) ux uy + d3 g3(ω)        = T,      g_i(v) = sgn(v)|v|^α_i

Every equation is filtered with the modulating kernel of `smoothing` (so no acceleration is
ever differentiated from noise), then, for fixed (α1, α2, α3, c, τ), the six coefficients
m11 m22 m33 d1 d2 d3 follow from one weighted linear least-squares problem; the outer
parameters are found by Levenberg-Marquardt on that projected problem (variable projection).
Each equation is weighted by the inverse of its own residual level.

Confidence intervals: the Jacobian of all free parameters at the optimum, with a Newey-West
(Bartlett) covariance of the score so that residuals correlated in time (filtering, unmodelled
dynamics) do not shrink them. A parameter is *not identified* when its equation had no
excitation in the log (it keeps the prior's value and is named in a warning), and *poorly
identified* when its interval is wide.

Force scale: the forces are the log's, i.e. the thruster curve's. Multiplying every force by
k multiplies every m and d by k and leaves α, τ, c and the ratios unchanged: from commands
alone the coefficients are known only up to that scale, which the fit reports rather than
invents (see `FitResult.force_scale`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..core.model import ModelParams
from ..core.vessel import Vessel
from .flightlog import FlightLog, LogError, manoeuvre_of, phase_of
from .smoothing import (filtered, interval_means, lagged, modulating_kernel, resample, savgol,
                        segments, signed_power, velocity_kernel)

LINEAR = ("m11", "m22", "m33", "d1", "d2", "d3")
OUTER = ("alpha1", "alpha2", "alpha3", "current_n", "current_e", "time_constant_s")
EQUATIONS = ("surge", "sway", "yaw")
ACCEL_UNITS = {"surge": "m/s^2", "sway": "m/s^2", "yaw": "rad/s^2"}
#: which equation each coefficient is identified from (the first) and appears in
NEEDS = {"m11": ("surge",), "d1": ("surge",), "alpha1": ("surge",),
         "m22": ("sway", "yaw"), "d2": ("sway",), "alpha2": ("sway",),
         "m33": ("yaw",), "d3": ("yaw",), "alpha3": ("yaw",)}
CLOSED_LOOP_PHASES = ("return", "align")
BOUNDS = {"alpha1": (0.8, 3.0), "alpha2": (0.8, 3.0), "alpha3": (0.8, 3.0),
          "current_n": (-2.0, 2.0), "current_e": (-2.0, 2.0), "time_constant_s": (0.0, 2.0)}


@dataclass(frozen=True)
class FitSettings:
    smoothing_s: float = 0.6          # Savitzky-Golay window of the poses
    kernel_s: float = 1.5             # modulating kernel width
    decimate: int = 0                 # keep every n-th filtered sample (0: automatic)
    estimate_current: bool = True
    estimate_lag: bool = True
    hold_out: Optional[str] = None    # manoeuvre label (or index) kept out for validation; "" none
    closed_loop: bool = False         # also fit the program's closed-loop phases (return, align)
    max_iterations: int = 40
    poor_relative: float = 0.25       # 95 % half-width / value above this: poorly identified
    poor_alpha: float = 0.15          # 95 % half-width of an alpha above this: poorly identified


@dataclass
class Estimate:
    name: str
    value: float
    half_width: float                 # 95 % confidence half-width (nan if not estimated)
    status: str                       # "identified", "poor", "not identified", "fixed"
    note: str = ""
    prior: float = math.nan

    @property
    def low(self) -> float:
        return self.value - self.half_width

    @property
    def high(self) -> float:
        return self.value + self.half_width


@dataclass
class HeldOut:
    label: str
    t: np.ndarray
    measured: np.ndarray              # N x 3: ux, uy, ω from the smoothed poses
    predicted: np.ndarray             # N x 3: the fitted model driven by the logged forces
    nrmse: tuple                      # per axis: RMS error / range of the measured signal


@dataclass
class FitResult:
    model: ModelParams
    time_constant_s: float
    current: tuple[float, float]
    estimates: dict                   # name -> Estimate (model coefficients, current, lag)
    residuals: dict                   # equation -> {"rms", "r2", "unit"}
    excitation: dict                  # equation -> (excited: bool, reason)
    warnings: list = field(default_factory=list)
    force_scale: str = "measured"     # or "nominal"
    held_out: Optional[HeldOut] = None
    samples: int = 0
    duration_s: float = 0.0
    manoeuvres: list = field(default_factory=list)
    settings: FitSettings = FitSettings()
    iterations: int = 0


# --- data preparation -------------------------------------------------------------------
@dataclass
class _Segment:
    t: np.ndarray
    vn: np.ndarray
    ve: np.ndarray
    psi: np.ndarray
    w: np.ndarray
    port: np.ndarray
    stbd: np.ndarray
    label: np.ndarray
    cmd_offset: int = 0               # port/stbd start this many samples before t


def _prepare(log: FlightLog, settings: FitSettings, exclude: Optional[str]) -> tuple[list[_Segment], float, int, int]:
    if len(log) < 10:
        raise LogError(log.source, f"only {len(log)} pose samples: nothing to fit")
    dt = float(np.median(np.diff(log.t)))
    if not dt > 0:
        raise LogError(log.source, "pose times do not increase")
    h_sg = max(2, int(round(settings.smoothing_s / dt / 2)))
    h_k = max(3, int(round(settings.kernel_s / dt / 2)))
    keep = np.isfinite(log.port_n) & np.isfinite(log.starboard_n)     # NaN: forces unknown there
    if exclude:
        keep &= _label_mask(log.label, lambda lb: manoeuvre_of(lb) != exclude)
    if not settings.closed_loop:
        # where the program steers on the measured pose its commands answer the pose noise,
        # which would bias the fit (the lag most): open-loop phases only
        keep &= _label_mask(log.label, lambda lb: phase_of(lb) not in CLOSED_LOOP_PHASES)
    out = []
    for a, b in segments(log.t):
        # runs of kept samples inside the gap-free segment
        k = keep[a:b]
        edges = np.flatnonzero(np.diff(np.concatenate(([0], k.astype(int), [0]))))
        for s0, s1 in zip(edges[::2], edges[1::2]):
            i0, i1 = a + s0, a + s1
            if i1 - i0 < 2 * (h_sg + h_k) + 10:
                continue
            t = log.t[i0:i1]
            psi = np.unwrap(log.yaw[i0:i1])
            grid, (n, e, p), (port, stbd, idx) = resample(
                t, dt, log.north[i0:i1], log.east[i0:i1], psi,
                hold=(log.port_n[i0:i1], log.starboard_n[i0:i1], np.arange(i1 - i0)))
            vn, ve = savgol(n, h_sg, 3, 1, dt), savgol(e, h_sg, 3, 1, dt)
            ps, w = savgol(p, h_sg, 3, 0, dt), savgol(p, h_sg, 3, 1, dt)
            sl = slice(h_sg, len(grid) - h_sg)
            # commands over the whole run, so the lag starts from the right state
            out.append(_Segment(grid[sl], vn[sl], ve[sl], ps[sl], w[sl], port, stbd,
                                log.label[i0:i1][idx.astype(int)][sl], h_sg))
    if not out:
        raise LogError(log.source, "no stretch of the log is long enough to fit "
                       f"(need {2 * (h_sg + h_k) + 10} consecutive pose samples)")
    return out, dt, h_k, h_sg


def _label_mask(labels: np.ndarray, test) -> np.ndarray:
    """test(label) for every sample, evaluated once per distinct label."""
    verdict = {lb: bool(test(lb)) for lb in set(labels.tolist())}
    return np.fromiter((verdict[lb] for lb in labels.tolist()), dtype=bool, count=len(labels))


class _Problem:
    """Filtered regressors for given outer parameters; the weighted linear solve."""

    def __init__(self, segs: list[_Segment], dt: float, h_k: int, separation: float, decimate: int,
                 h_sg: int):
        self.segs, self.dt, self.h_k, self.B = segs, dt, h_k, separation
        self.h_sg_kernel = velocity_kernel(h_sg, 3, dt)
        self.k, self.dk = modulating_kernel(h_k, dt)
        self.step = decimate if decimate > 0 else max(1, h_k // 4)
        self._lag_cache: dict = {}
        # terms that do not depend on the outer parameters
        self.Dw, self.Fg3_cache = [], {}
        for s in segs:
            self.Dw.append(filtered(s.w, self.dk, dt, self.step))
        self.Dw = np.concatenate(self.Dw)
        self.t = np.concatenate([self._dec(s.t[h_k:len(s.t) - h_k]) for s in segs])
        self.labels = np.concatenate([self._dec(s.label[h_k:len(s.label) - h_k]) for s in segs])
        self.segment_of = np.concatenate([np.full(len(self._dec(s.t[h_k:len(s.t) - h_k])), i)
                                          for i, s in enumerate(segs)])

    def _dec(self, x):
        return x[::self.step]

    def forces(self, tau: float):
        key = round(tau, 9)
        if key not in self._lag_cache:
            if len(self._lag_cache) > 8:
                self._lag_cache.clear()
            f_all, T_all = [], []
            for s in self.segs:
                # interval-mean forces, smoothed as the velocities were (same samples as s.t)
                h = self.h_sg_kernel
                fp = np.convolve(interval_means(s.port, tau, self.dt)[:-1], h, mode="valid")
                fs = np.convolve(interval_means(s.stbd, tau, self.dt)[:-1], h, mode="valid")
                f_all.append(filtered(fp + fs, self.k, self.dt, self.step))
                T_all.append(filtered((fp - fs) * self.B / 2.0, self.k, self.dt, self.step))
            self._lag_cache[key] = (np.concatenate(f_all), np.concatenate(T_all))
        return self._lag_cache[key]

    def columns(self, outer: dict) -> dict:
        """The filtered signals of the three equations for the outer parameters `outer`:
        D* = filtered derivatives (the accelerations), the others filtered terms."""
        a1, a2, a3 = outer["alpha1"], outer["alpha2"], outer["alpha3"]
        cn, ce = outer["current_n"], outer["current_e"]
        cols = {k: [] for k in ("Dux", "Duy", "uyw", "uxw", "uxuy", "g1", "g2", "g3")}
        dt, k, dk = self.dt, self.k, self.dk
        for s in self.segs:
            c, sn = np.cos(s.psi), np.sin(s.psi)
            ux = c * (s.vn - cn) + sn * (s.ve - ce)
            uy = -sn * (s.vn - cn) + c * (s.ve - ce)
            for name, x, kern in (("Dux", ux, dk), ("Duy", uy, dk), ("uyw", uy * s.w, k),
                                  ("uxw", ux * s.w, k), ("uxuy", ux * uy, k),
                                  ("g1", signed_power(ux, a1), k), ("g2", signed_power(uy, a2), k),
                                  ("g3", signed_power(s.w, a3), k)):
                cols[name].append(filtered(x, kern, dt, self.step))
        C = {n: np.concatenate(v) for n, v in cols.items()}
        C["f"], C["T"] = self.forces(outer["time_constant_s"])
        C["Dw"] = self.Dw
        return C


def predicted(C: dict, p: dict) -> dict:
    """Eq. 26 solved for the (filtered) accelerations."""
    m11, m22, m33 = p["m11"], p["m22"], p["m33"]
    return {"surge": (C["f"] + m22 * C["uyw"] - p["d1"] * C["g1"]) / m11,
            "sway": (-m11 * C["uxw"] - p["d2"] * C["g2"]) / m22,
            "yaw": (C["T"] - (m22 - m11) * C["uxuy"] - p["d3"] * C["g3"]) / m33}


MEASURED = {"surge": "Dux", "sway": "Duy", "yaw": "Dw"}


def residuals(C: dict, p: dict) -> dict:
    pred = predicted(C, p)
    return {eq: C[MEASURED[eq]] - pred[eq] for eq in EQUATIONS}


def _linear_start(C: dict, prior: ModelParams, active) -> dict:
    """Per-equation linear least squares in ratio form (1/m11, m22/m11, d1/m11, ...), as a
    starting point; whatever comes out non-physical keeps the prior's value."""
    p = {n: getattr(prior, n) for n in LINEAR}

    def lsq(cols, y):
        A = np.column_stack(cols)
        return np.linalg.lstsq(A, y, rcond=None)[0]

    a1, a2, a3 = lsq([C["f"], C["uyw"], -C["g1"]], C["Dux"])
    if a1 > 0:
        p["m11"] = 1.0 / a1
        if a3 > 0:
            p["d1"] = a3 / a1
    if "yaw" in active:
        c1, c2, c3 = lsq([C["T"], -C["uxuy"], -C["g3"]], C["Dw"])
        if c1 > 0:
            p["m33"] = 1.0 / c1
            if c3 > 0:
                p["d3"] = c3 / c1
            if p["m11"] + c2 / c1 > 0:
                p["m22"] = p["m11"] + c2 / c1
    if "sway" in active:
        b1, b2 = lsq([-C["uxw"], -C["g2"]], C["Duy"])
        if b1 > 0:
            p["m22"] = p["m11"] / b1
            if b2 > 0:
                p["d2"] = b2 * p["m22"]
    return p


# --- excitation checks ------------------------------------------------------------------
def _excitation(prob: _Problem, segs, vessel: Vessel) -> dict:
    w = np.concatenate([s.w for s in segs])
    speed = np.concatenate([np.hypot(s.vn, s.ve) for s in segs])
    port = np.concatenate([s.port for s in segs])
    stbd = np.concatenate([s.stbd for s in segs])
    fmax = max(vessel.max_forward_n, 1e-9)
    Tmax = fmax * vessel.separation_m
    f_cmd = port + stbd
    T_cmd = (port - stbd) * vessel.separation_m / 2.0
    out = {}
    moving = float(np.percentile(speed, 95)) if len(speed) else 0.0
    f_frac = float(np.percentile(np.abs(f_cmd), 99)) / (2 * fmax)
    if f_frac < 0.05 or moving < 0.02:
        out["surge"] = (False, f"no surge excitation (peak surge force {100 * f_frac:.0f} % of the "
                               f"propellers' limit, 95th-percentile speed {moving:.3f} m/s)")
    else:
        out["surge"] = (True, "")
    T_frac = float(np.percentile(np.abs(T_cmd), 99)) / Tmax
    w95 = float(np.percentile(np.abs(w), 95))
    if T_frac < 0.05 or w95 < 0.05:
        out["yaw"] = (False, f"no turning (peak yaw moment {100 * T_frac:.0f} % of the propellers' "
                             f"differential limit, 95th-percentile yaw rate {w95:.3f} rad/s)")
    else:
        out["yaw"] = (True, "")
    uxw = np.abs(speed * w)
    turning = float(np.percentile(uxw, 95))
    if not out["yaw"][0] or turning < 0.01:
        out["sway"] = (False, f"no turning under way (95th percentile of speed x yaw rate "
                              f"{turning:.3f} m/s^2): the sway equation is not excited")
    else:
        out["sway"] = (True, "")
    return out


def _heading_spread(segs) -> float:
    """Mean resultant length of the headings while moving (1: one heading only)."""
    psi = np.concatenate([s.psi for s in segs])
    speed = np.concatenate([np.hypot(s.vn, s.ve) for s in segs])
    sel = speed > 0.5 * max(float(np.percentile(speed, 90)), 1e-6)
    if sel.sum() < 10:
        return 1.0
    return float(np.hypot(np.cos(psi[sel]).mean(), np.sin(psi[sel]).mean()))


# --- the estimator ----------------------------------------------------------------------
class _Estimator:
    """Levenberg-Marquardt over the free parameters (log m, log d, and the outer ones), the
    residuals being measured minus predicted filtered accelerations, per equation weighted by
    the inverse of its residual level."""

    def __init__(self, prob: _Problem, values: dict, free: list, active):
        self.prob = prob
        self.values = dict(values)
        self.free = list(free)
        self.active = tuple(active)
        self.weights = {eq: 1.0 for eq in EQUATIONS}
        self._cols_key = None
        self._cols = None

    # parameters <-> vector
    def vector(self, values: dict) -> np.ndarray:
        return np.array([math.log(values[n]) if n in LINEAR else values[n] for n in self.free])

    def unpack(self, z) -> dict:
        v = dict(self.values)
        for n, x in zip(self.free, z):
            v[n] = math.exp(x) if n in LINEAR else float(x)
        return v

    def cols(self, v: dict) -> dict:
        key = tuple(v[n] for n in OUTER)
        if key != self._cols_key:
            self._cols_key, self._cols = key, self.prob.columns(v)
        return self._cols

    def stacked(self, v: dict, C: Optional[dict] = None) -> np.ndarray:
        r = residuals(C if C is not None else self.cols(v), v)
        return np.concatenate([self.weights[eq] * r[eq] for eq in self.active])

    def set_weights(self, v: dict):
        r = residuals(self.cols(v), v)
        self.weights = {eq: 1.0 / max(float(np.sqrt(np.mean(r[eq] ** 2))), 1e-12) for eq in EQUATIONS}

    def jacobian(self, z) -> tuple[np.ndarray, np.ndarray]:
        v = self.unpack(z)
        C = self.cols(v)
        r0 = self.stacked(v, C)
        pred = predicted(C, v)
        m11, m22, m33 = v["m11"], v["m22"], v["m33"]
        # d(measured - predicted)/d(parameter), per equation
        d = {"surge": {"m11": pred["surge"] / m11, "m22": -C["uyw"] / m11, "d1": C["g1"] / m11},
             "sway": {"m11": C["uxw"] / m22, "m22": pred["sway"] / m22, "d2": C["g2"] / m22},
             "yaw": {"m33": pred["yaw"] / m33, "m22": C["uxuy"] / m33, "m11": -C["uxuy"] / m33,
                     "d3": C["g3"] / m33}}
        J = np.zeros((len(r0), len(self.free)))
        for j, n in enumerate(self.free):
            if n in LINEAR:
                parts = [self.weights[eq] * d[eq].get(n, np.zeros_like(C["f"])) * v[n] for eq in self.active]
                J[:, j] = np.concatenate(parts)
            else:
                h = 1e-4 * max(1.0, abs(z[j])) if n != "time_constant_s" else 2e-4
                zp = np.array(z, dtype=float)
                lo, hi = BOUNDS[n]
                zp[j] = z[j] + h if z[j] + h <= hi else z[j] - h
                vp = self.unpack(zp)
                J[:, j] = (self.stacked(vp) - r0) / (zp[j] - z[j])
                self.cols(v)
        return J, r0

    def lm(self, iterations: int) -> int:
        z = self.vector(self.values)
        lo = np.array([BOUNDS[n][0] if n in BOUNDS else z[i] - 12 for i, n in enumerate(self.free)])
        hi = np.array([BOUNDS[n][1] if n in BOUNDS else z[i] + 12 for i, n in enumerate(self.free)])
        r = self.stacked(self.unpack(z))
        cost = float(r @ r)
        lam = 1e-3
        it = 0
        for it in range(1, iterations + 1):  # noqa: B007 (the count is the result)
            J, r = self.jacobian(z)
            H, g = J.T @ J, J.T @ r
            # parameters held at a bound by the gradient stay out of this step
            held = ((z <= lo + 1e-12) & (g > 0)) | ((z >= hi - 1e-12) & (g < 0))
            act = np.flatnonzero(~held)
            Ha, ga = H[np.ix_(act, act)], g[act]
            improved, gain = False, 0.0
            for _ in range(12):
                step = np.zeros_like(z)
                step[act] = np.linalg.solve(Ha + lam * np.diag(np.diag(Ha) + 1e-12), -ga)
                zn = np.clip(z + step, lo, hi)
                rn = self.stacked(self.unpack(zn))
                cn = float(rn @ rn)
                if cn < cost:
                    improved, gain = True, cost - cn
                    z, cost = zn, cn
                    lam = max(lam / 3.0, 1e-9)
                    break
                lam *= 4.0
            # converged: no decrease, or one that no confidence interval would notice
            if not improved or gain < max(1e-7 * cost, 1e-3):
                break
        self.values = self.unpack(z)
        return it

    def covariance(self) -> np.ndarray:
        """Newey-West (Bartlett) covariance of the free parameters in natural units."""
        z = self.vector(self.values)
        J, r = self.jacobian(z)
        # back from log parameters: d/dm = d/dlog m / m
        scale = np.array([self.values[n] if n in LINEAR else 1.0 for n in self.free])
        J = J / scale
        n_eq = len(self.active)
        block = len(r) // n_eq
        lags = max(1, int(round(2.0 * self.prob.h_k / self.prob.step)))
        P = J.shape[1]
        S = np.zeros((P, P))
        for b in range(n_eq):
            g = J[b * block:(b + 1) * block] * r[b * block:(b + 1) * block, None]
            S += g.T @ g
            for L in range(1, lags + 1):
                G = g[L:].T @ g[:-L]
                S += (1.0 - L / (lags + 1.0)) * (G + G.T)
        S *= len(r) / max(len(r) - P, 1)
        H = J.T @ J
        try:
            Hi = np.linalg.inv(H)
        except np.linalg.LinAlgError:
            Hi = np.linalg.pinv(H)
        return Hi @ S @ Hi


def fit(log: FlightLog, prior: Vessel, settings: FitSettings = FitSettings(),
        force_scale: str = "measured") -> FitResult:
    """Fit Eq. 26 to a flight log. `prior` supplies the propeller separation, the thruster
    limits and the values kept for what the log cannot identify. `force_scale` says whether
    the log's forces are measured newtons (a bollard-pull thruster curve) or nominal."""
    hold = _hold_out_label(log, settings.hold_out)
    segs, dt, h_k, h_sg = _prepare(log, settings, hold)
    prob = _Problem(segs, dt, h_k, prior.separation_m, settings.decimate, h_sg)
    excited = _excitation(prob, segs, prior)
    warnings = []
    if not excited["surge"][0]:
        raise LogError(log.source, "the log cannot identify anything: " + excited["surge"][1])
    active = [eq for eq in EQUATIONS if excited[eq][0]]
    free_lin = [n for n in LINEAR if excited[NEEDS[n][0]][0] or (n == "m22" and excited["yaw"][0])]
    free_outer = [n for n in ("alpha1", "alpha2", "alpha3") if excited[NEEDS[n][0]][0]]
    if settings.estimate_current:
        if _heading_spread(segs) < 0.9:
            free_outer += ["current_n", "current_e"]
        else:
            warnings.append("current not identified: the log holds one heading only; assumed zero")
    if settings.estimate_lag:
        free_outer.append("time_constant_s")
    values = {n: getattr(prior.model, n) for n in LINEAR + ("alpha1", "alpha2", "alpha3")}
    values.update(current_n=0.0, current_e=0.0, time_constant_s=prior.thruster_time_constant_s)
    for n in free_outer:
        if n.startswith("alpha"):
            values[n] = min(max(values[n], 1.2), 2.2)
    start = _linear_start(prob.columns(values), prior.model, active)
    values.update({n: start[n] for n in free_lin})
    free = free_lin + free_outer
    est = _Estimator(prob, values, free, active)
    iterations = 0
    for _ in range(2):
        est.set_weights(est.values)
        iterations += est.lm(settings.max_iterations)
    cov = est.covariance()
    values = est.values
    half = {n: 1.96 * math.sqrt(max(cov[i, i], 0.0)) for i, n in enumerate(free)}

    # the estimates, their status and the warnings
    estimates = {}
    unidentified = []
    for n in LINEAR + ("alpha1", "alpha2", "alpha3"):
        prior_v = getattr(prior.model, n)
        if n in free:
            hw, v = half[n], values[n]
            poor = (hw > settings.poor_alpha) if n.startswith("alpha") else (hw / abs(v) > settings.poor_relative)
            estimates[n] = Estimate(n, v, hw, "poor" if poor else "identified", "", prior_v)
        else:
            reason = "; ".join(excited[eq][1] for eq in NEEDS[n] if not excited[eq][0])
            estimates[n] = Estimate(n, prior_v, math.nan, "not identified", reason, prior_v)
            unidentified.append(n)
    for n in ("current_n", "current_e", "time_constant_s"):
        if n in free:
            estimates[n] = Estimate(n, values[n], half[n], "identified")
        else:
            estimates[n] = Estimate(n, values[n], math.nan, "fixed",
                                    "not estimated" if n == "time_constant_s" else "assumed zero")
    if unidentified:
        reasons = sorted({estimates[n].note for n in unidentified})
        warnings.insert(0, f"cannot be identified from this log: {', '.join(unidentified)} "
                           f"({'; '.join(reasons)}); kept from the prior vessel file")
    poor = [n for n, e in estimates.items() if e.status == "poor"]
    if poor:
        warnings.append("poorly identified (wide confidence interval): " + ", ".join(
            f"{n} = {estimates[n].value:.4g} ± {estimates[n].half_width:.2g}" for n in poor)
            + "; fly more of the manoeuvres that excite them (docs/identify.md)")
    if force_scale != "measured":
        warnings.append("force scale unknown: the forces are the thruster curve's nominal newtons, so every "
                        "m and d is known only up to one common factor (true force / curve force); alpha, "
                        "the time constant, the current and the ratios m22/m11, m33/m11, d/m are not "
                        "affected. The vessel file is consistent for control with this same curve; measure "
                        "the curve with a bollard pull to make the masses physical")
    model = ModelParams(**{n: estimates[n].value for n in LINEAR + ("alpha1", "alpha2", "alpha3")})
    C = prob.columns(values)
    res = residuals(C, values)
    residual_stats = {}
    for eq in EQUATIONS:
        meas = C[MEASURED[eq]]
        var = float(np.var(meas))
        residual_stats[eq] = {"rms": float(np.sqrt(np.mean(res[eq] ** 2))),
                              "r2": 1.0 - float(np.var(res[eq])) / var if var > 0 else math.nan,
                              "unit": ACCEL_UNITS[eq], "used": eq in active}
    result = FitResult(model=model, time_constant_s=max(values["time_constant_s"], 0.0),
                       current=(values["current_n"], values["current_e"]), estimates=estimates,
                       residuals=residual_stats, excitation=excited, warnings=warnings,
                       force_scale=force_scale, samples=len(log), duration_s=log.duration_s,
                       manoeuvres=sorted({manoeuvre_of(lb) for lb in set(log.label) if manoeuvre_of(lb)},
                                         key=_label_order),
                       settings=settings, iterations=iterations)
    if hold:
        result.held_out = predict_held_out(log, hold, result, prior, settings)
    return result


def _label_order(label: str):
    head = label.split(":")[0]
    return (int(head) if head.isdigit() else 10 ** 6, label)


def _hold_out_label(log: FlightLog, want: Optional[str]) -> Optional[str]:
    """The manoeuvre to keep out: `want` (a label or its index), or by default the last
    zig-zag, else the last turn; None when the log has no labels or `want` is ''."""
    if want == "":
        return None
    labels = sorted({manoeuvre_of(lb) for lb in set(log.label) if manoeuvre_of(lb)}, key=_label_order)
    if not labels:
        return None
    if want is not None:
        for lb in labels:
            if want in (lb, lb.split(":")[0], lb.split(":", 1)[-1]):
                return lb
        raise LogError(log.source, f"no manoeuvre {want!r} to hold out (the log has {', '.join(labels)})")
    if len(labels) < 4:
        return None
    for kind in ("zigzag", "turn"):
        pick = [lb for lb in labels if lb.split(":", 1)[-1].startswith(kind)]
        if pick:
            return pick[-1]
    return labels[-1]


def predict_held_out(log: FlightLog, label: str, result: FitResult, prior: Vessel,
                     settings: FitSettings) -> Optional[HeldOut]:
    """The fitted model driven by the logged forces over one manoeuvre, from its measured
    initial velocities, against the velocities measured there."""
    sel = _label_mask(log.label, lambda lb: manoeuvre_of(lb) == label)
    if sel.sum() < 20:
        return None
    idx = np.flatnonzero(sel)
    part = log.select(slice(idx[0], idx[-1] + 1))
    if not (np.isfinite(part.port_n).all() and np.isfinite(part.starboard_n).all()):
        return None                       # the operator took over during it: nothing to compare
    dt = float(np.median(np.diff(part.t)))
    h = max(2, int(round(settings.smoothing_s / dt / 2)))
    if len(part) < 2 * h + 10:
        return None
    grid, (n, e, p), (port, stbd) = resample(part.t, dt, part.north, part.east, np.unwrap(part.yaw),
                                             hold=(part.port_n, part.starboard_n))
    vn, ve = savgol(n, h, 3, 1, dt), savgol(e, h, 3, 1, dt)
    psi, w = savgol(p, h, 3, 0, dt), savgol(p, h, 3, 1, dt)
    cn, ce = result.current
    c, s = np.cos(psi), np.sin(psi)
    ux, uy = c * (vn - cn) + s * (ve - ce), -s * (vn - cn) + c * (ve - ce)
    fp = lagged(port, result.time_constant_s, dt)
    fs = lagged(stbd, result.time_constant_s, dt)
    f, T = fp + fs, (fp - fs) * prior.separation_m / 2.0
    sl = slice(h, len(grid) - h)
    meas = np.column_stack([ux, uy, w])[sl]
    pred = simulate_velocities(result.model, meas[0], f[sl], T[sl], dt)
    rng = np.ptp(meas, axis=0)
    err = np.sqrt(np.mean((pred - meas) ** 2, axis=0))
    nrmse = tuple(float(e_ / r_) if r_ > 0 else math.nan for e_, r_ in zip(err, rng))
    return HeldOut(label, grid[sl], meas, pred, nrmse)


def simulate_velocities(m: ModelParams, v0, f: np.ndarray, T: np.ndarray, dt: float) -> np.ndarray:
    """Body velocities (ux, uy, ω) of Eq. 26 under the wrench samples (RK4, linear between)."""
    from ..core.model import body_accelerations
    out = np.empty((len(f), 3))
    v = tuple(float(a) for a in v0)
    for k in range(len(f)):
        out[k] = v
        if k == len(f) - 1:
            break
        f0, f1, T0, T1 = f[k], f[k + 1], T[k], T[k + 1]
        fm, Tm = 0.5 * (f0 + f1), 0.5 * (T0 + T1)
        k1 = body_accelerations(m, *v, f0, T0)
        k2 = body_accelerations(m, *(a + 0.5 * dt * b for a, b in zip(v, k1)), fm, Tm)
        k3 = body_accelerations(m, *(a + 0.5 * dt * b for a, b in zip(v, k2)), fm, Tm)
        k4 = body_accelerations(m, *(a + dt * b for a, b in zip(v, k3)), f1, T1)
        v = tuple(a + dt / 6.0 * (b + 2 * c_ + 2 * d_ + e_) for a, b, c_, d_, e_ in zip(v, k1, k2, k3, k4))
    return out
