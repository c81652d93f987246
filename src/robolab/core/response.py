"""Time responses of the unity-feedback joint loop: step, motor voltage, load disturbance.

The loop is Figure 176.3 with H = 1: e = theta_d - theta (176.10), the controller
K(s) = K_p + K_D s + K_I/s (176.18, 176.28, 176.45) drives the motor voltage e_m (176.11) and
the plant is the physical state model of the motor:

- :class:`Plant` (176.8):  theta' = w,  T_m w' = -w + K_m (e_m - d)   (d in V, input-referred)
- :class:`Motor`, full (corrected 176.2-176.3): theta' = w, J w' = -B w + K_t i - tau,
  L i' = -R i - K_b w + e_m  (tau, the load torque at the motor shaft, in N m)
- :class:`Motor`, reduced or L = 0 (176.4-176.7): theta' = w, T_m w' = -w + K_m e_m - T_m tau/J

Physical states (angle, speed, current) keep the stiff CTMS motor well conditioned (a
companion form of its transfer function mixes 1e-12 and 1 coefficients).

The derivative acts on the error, so a step of theta_d puts a Dirac impulse of area K_D into
e_m at t = 0 (E_m/Theta_d = K/(1 + K G) is improper by one degree for PD/PID). The impulse
moves the plant state by K_D b_u at t = 0+; for t > 0 the regular part is
e_m = K_p (theta_d - theta) - K_D w + K_I z with z' = theta_d - theta.

Sampling, two exact paths:

- modal (used whenever the closed-loop poles are distinct and nonzero): partial fractions
  N(s)/(s P(s)) = final/s + sum_i c_i/(s - p_i) give every step response as
  final + sum_i c_i e^(p_i t) (:func:`modal_coefficients`). With the poles from
  :func:`.locus.roots` (full relative accuracy per root) this stays exact for stiff loops,
  where a matrix exponential loses ~eps x |p_fast|/|p_slow| in the slow mode;
- zero-order hold (repeated or zero poles, where residues blow up): with the inputs held
  constant (steps) x_(k+1) = Ad x_k + Bd u is exact, so one ``expm`` of the augmented matrix
  [[A, B], [0, 0]] h gives every sample; the N samples come from log2(N) doublings (batched
  matrix products) of the powers of that matrix instead of a Python loop over N steps.

Metrics follow python-control's ``step_info`` conventions (2 % of the final value, last
time outside the band; 10-90 % rise; overshoot relative to the final value) but are refined
between samples with the cubic Hermite interpolant of y and its exact derivative, and then
by Newton steps on the exact modal sum when Hermite's error bound is above 1e-8 (coarse
grids, lightly damped loops), so they do not carry the grid's resolution error.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import AnalysisError
from .design import Gains
from .locus import Poly, padd, pmul, ptrim, pval
from .motor import Motor, Plant

__all__ = [
    "T_FINAL_MAX",
    "Disturbance",
    "LoopModel",
    "Modes",
    "PlantModel",
    "StepMetrics",
    "Voltage",
    "choose_t_final",
    "grid_modes",
    "hermite_is_exact",
    "loop_model",
    "modal_coefficients",
    "modal_eval",
    "modal_eval_grids",
    "modal_eval_quiet",
    "modal_exact",
    "mode_amplitudes",
    "peak_at",
    "peak_of",
    "plant_model",
    "simulate",
    "step_metrics",
]

SETTLING_BAND = 0.02
"""Settling band: 2 % of the final value (176.14; python-control's SettlingTimeThreshold)."""

RISE_LIMITS = (0.1, 0.9)
"""Rise time from 10 % to 90 % of the final value (python-control's RiseTimeLimits)."""

SAMPLES_PER_PERIOD = 12
"""The grid keeps at least this many samples per period of every significant oscillation."""

GROWTH_SHOWN = 1e3
"""An unstable response is shown until it has grown about this many times (plottable)."""

T_FINAL_MAX = 1e9
"""Largest final time of a response grid [s] (analyze() and the saturation simulation)."""


# --------------------------------------------------------------------------------------------
# result dataclasses (re-exported by analysis.py, which holds the contract)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StepMetrics:
    """Step-response figures (2 % of final value convention, as control.step_info)."""

    final_value: float
    """Final value of the response (DC gain of the closed loop) [-]; nan if unstable."""
    overshoot: float
    """Overshoot as a fraction of the final value (0.05 = 5 %) [-]; nan if unstable."""
    peak: float
    """Peak value max |y| [-] (as control.step_info's Peak); nan if unstable."""
    peak_time: float
    """Time of the peak [s]; nan if unstable."""
    settling_time: float
    """2 % settling time (last exit from +/- 2 % of the final value) [s]; nan if unstable or
    not settled within the time grid."""
    rise_time: float
    """10 % to 90 % rise time [s]; nan if unstable or not reached."""
    steady_state_error: float
    """1 - final value for a unit step [-] (0 for a type-1 loop); nan if unstable."""


@dataclass(frozen=True)
class Voltage:
    """Motor command e_m(t) for a unit step of theta_d (176.11, E_m/Theta_d = K/(1+KG))."""

    t: np.ndarray
    """Time [s] (same grid as the step response)."""
    e: np.ndarray
    """Regular part of e_m(t) per radian of step [V/rad]: e_m minus the impulse at t = 0."""
    impulse: float
    """Area of the Dirac impulse at t = 0 from the derivative term (K_D) [V s/rad]."""
    peak: float
    """max |e(t)| of the regular part over t > 0 [V/rad]."""


@dataclass(frozen=True)
class Disturbance:
    """Angle response to a unit step load disturbance at the plant input."""

    t: np.ndarray
    """Time [s]."""
    y: np.ndarray
    """Angle per unit of disturbance [rad per unit]."""
    unit: str
    """Unit of the disturbance: "V" (input-referred, Plant) or "N m" (load torque, Motor)."""
    steady_state_error: float
    """Final angle theta(inf) per unit disturbance with theta_d = 0 [rad per unit]: the loop
    settles this far off (the tracking error is its negative). -1/K_p for P/PD on a Plant,
    -R/(K_t K_p) on a Motor, 0 for PID (the integrator removes it); nan if unstable."""
    peak: float = math.nan
    """Largest deviation max |theta(t)| on the grid [rad per unit]."""
    peak_time: float = math.nan
    """Time of that largest deviation [s]."""


# --------------------------------------------------------------------------------------------
# plant and loop models
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantModel:
    """Transfer functions and physical state model of the plant analysed (internal)."""

    num: Poly
    """Numerator of G(s) = Theta/E_m, highest power first."""
    den: Poly
    """Denominator of G(s)."""
    dist_num: Poly
    """Numerator of Theta/D for the load disturbance (denominator ``den``)."""
    unit: str
    """Unit of the disturbance input: "V" or "N m"."""
    full: bool
    """True for the full Motor model with L > 0."""
    a: np.ndarray
    """State matrix, states (theta, w) or (theta, w, i)."""
    b_u: np.ndarray
    """Input vector of the motor voltage e_m."""
    b_d: np.ndarray
    """Input vector of the disturbance."""


@lru_cache(maxsize=64)
def plant_model(system: Plant | Motor, full: bool = True) -> PlantModel:
    """The :class:`PlantModel` of a Plant (176.8) or a Motor (full with L, or reduced).

    Its transfer functions are ``system.num/den`` and ``system.disturbance_num`` (the
    reduced Motor's load torque enters as (R/K_t) tau volts, errata row 176.4); the state
    model realises exactly these (checked in the tests).
    """
    if isinstance(system, Motor):
        J, B, R, L = system.J, system.B, system.R, system.L
        Kt, Kb = system.K_t, system.K_b
        if full and L > 0.0:
            a = np.array([[0.0, 1.0, 0.0], [0.0, -B / J, Kt / J], [0.0, -Kb / L, -R / L]])
            return PlantModel(
                num=ptrim(system.num),
                den=ptrim(system.den),
                dist_num=ptrim(system.disturbance_num),
                unit="N m",
                full=True,
                a=a,
                b_u=np.array([0.0, 0.0, 1.0 / L]),
                b_d=np.array([0.0, -1.0 / J, 0.0]),
            )
        pl = system.plant()
        tm, km = pl.T_m, pl.K_m
        return PlantModel(
            num=ptrim(pl.num),
            den=ptrim(pl.den),
            dist_num=(-km * R / Kt,),
            unit="N m",
            full=False,
            a=np.array([[0.0, 1.0], [0.0, -1.0 / tm]]),
            b_u=np.array([0.0, km / tm]),
            b_d=np.array([0.0, -1.0 / J]),
        )
    if isinstance(system, Plant):
        tm, km = system.T_m, system.K_m
        return PlantModel(
            num=ptrim(system.num),
            den=ptrim(system.den),
            dist_num=ptrim(system.disturbance_num),
            unit=system.disturbance_unit,
            full=False,
            a=np.array([[0.0, 1.0], [0.0, -1.0 / tm]]),
            b_u=np.array([0.0, km / tm]),
            b_d=np.array([0.0, -km / tm]),
        )
    raise AnalysisError(f"system must be a Plant or a Motor (got {type(system).__name__})")


@dataclass(frozen=True)
class LoopModel:
    """Closed-loop state model x' = A x + b_r theta_d + b_d d (internal, see module doc)."""

    a: np.ndarray
    """Closed-loop state matrix: plant states, then the integral of the error (PID)."""
    b_r: np.ndarray
    """Input vector of the reference theta_d."""
    b_d: np.ndarray
    """Input vector of the load disturbance."""
    x0: np.ndarray
    """State at t = 0+ after a unit reference step: the derivative kick K_D b_u."""
    c_e: np.ndarray
    """Row giving the regular part of e_m from the state (plus ``d_e`` theta_d)."""
    d_e: float
    """Feedthrough of theta_d into the regular part of e_m (K_p)."""


def loop_model(model: PlantModel, gains: Gains) -> LoopModel:
    """Close the loop of ``model`` under ``gains`` (u = K_p e - K_D w + K_I z, z' = e)."""
    kp, kd, ki = gains.Kp, gains.Kd, gains.Ki
    a_p, b_u = model.a, model.b_u
    n_p = a_p.shape[0]
    pid = gains.controller == "PID"
    n = n_p + (1 if pid else 0)
    a = np.zeros((n, n))
    a[:n_p, :n_p] = a_p
    a[:n_p, 0] -= kp * b_u
    a[:n_p, 1] -= kd * b_u
    c_e = np.zeros(n)
    c_e[0], c_e[1] = -kp, -kd
    b_r = np.zeros(n)
    b_r[:n_p] = kp * b_u
    if pid:
        a[:n_p, n_p] = ki * b_u
        a[n_p, 0] = -1.0
        b_r[n_p] = 1.0
        c_e[n_p] = ki
    b_d = np.zeros(n)
    b_d[:n_p] = model.b_d
    x0 = np.zeros(n)
    x0[:n_p] = kd * b_u
    return LoopModel(a=a, b_r=b_r, b_d=b_d, x0=x0, c_e=c_e, d_e=kp)


# Pade coefficients b_0..b_m of the [m/m] approximant of exp (Higham 2005, Table 2.3) and the
# 1-norm bounds theta_m up to which degree m is accurate to double precision.
_PADE = {
    3: (120.0, 60.0, 12.0, 1.0),
    5: (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0),
    7: (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0),
    9: (
        17643225600.0,
        8821612800.0,
        2075673600.0,
        302702400.0,
        30270240.0,
        2162160.0,
        110880.0,
        3960.0,
        90.0,
        1.0,
    ),
    13: (
        64764752532480000.0,
        32382376266240000.0,
        7771770303897600.0,
        1187353796428800.0,
        129060195264000.0,
        10559470521600.0,
        670442572800.0,
        33522128640.0,
        1323241920.0,
        40840800.0,
        960960.0,
        16380.0,
        182.0,
        1.0,
    ),
}
_THETA = {
    3: 1.495585217958292e-2,
    5: 2.539398330063230e-1,
    7: 9.504178996162932e-1,
    9: 2.097847961257068,
    13: 5.371920351148152,
}
_PADE_ODD = {m: np.array(b[1::2]) for m, b in _PADE.items()}
_PADE_EVEN = {m: np.array(b[0::2]) for m, b in _PADE.items()}
# 1/|c_(2m+1)|: the leading coefficient of the [m/m] Pade approximant's backward-error series
# (Al-Mohy and Higham 2009, after eq. 5.1; the same numbers as scipy's _ell).
_ELL_C = {
    3: 100800.0,
    5: 10059033600.0,
    7: 4487938430976000.0,
    9: 5914384781877411840000.0,
    13: 113250775606021113483283660800000000.0,
}


def _norm1(a: np.ndarray) -> float:
    return float(np.abs(a).sum(axis=0).max())


class _Ell:
    """Extra squarings so the [m/m] approximant of a non-normal A stays accurate.

    Al-Mohy and Higham (2009), eq. 5.1: for 2^-s A, alpha = |c_(2m+1)| || |A|^(2m+1) ||_1
    2^(-2ms) / ||A||_1 and ell = max(ceil(log2(alpha/u)/(2m)), 0). The norms of the powers
    are computed exactly (the matrices here are a few rows), as in scipy's ``_ell``, and
    one sequence (|A|^T)^k 1 serves every m.
    """

    def __init__(self, a: np.ndarray) -> None:
        self._abs_t = np.abs(a).T
        self._norm = float(self._abs_t.sum(axis=1).max())
        self._v = np.ones(a.shape[0])
        self._k = 0
        self._log2_power = 0.0  # log2 || |A|^k ||_1, kept as a log so it cannot overflow

    def __call__(self, m: int, s: int = 0) -> int:
        p = 2 * m + 1
        while self._k < p and self._log2_power > -math.inf:
            v = self._abs_t @ self._v
            top = float(v.max())
            if not top > 0.0 or not math.isfinite(top):  # nilpotent |A|, or NaN input
                self._log2_power = -math.inf
                break
            self._v = v / top
            self._log2_power += math.log2(top)
            self._k += 1
        if self._norm == 0.0 or not math.isfinite(self._log2_power):
            return 0
        log2_alpha = self._log2_power - math.log2(self._norm * _ELL_C[m]) - 2 * m * s
        return max(math.ceil((log2_alpha + 53.0) / (2 * m)), 0)


def _even_powers(a: np.ndarray, k: int) -> list[np.ndarray]:
    """[I, A^2, A^4, ..., A^(2k)] for k in 3..6, each from two lower powers."""
    a2 = a @ a
    a4 = a2 @ a2
    pw = [np.eye(a.shape[0]), a2, a4, a2 @ a4]
    if k >= 4:
        pw.append(a4 @ a4)
    if k >= 5:
        pw.append(a4 @ pw[3])
    if k >= 6:
        pw.append(pw[3] @ pw[3])
    return pw


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Pade approximant.

    Al-Mohy and Higham (2009), Algorithm 5.1, the algorithm of ``scipy.linalg.expm``: the
    degree m in {3, 5, 7, 9, 13} and the squarings s are chosen from ||A^k||^(1/k) rather
    than ||A||, with the extra squarings ell(A, m) of eq. 5.1, so strongly non-normal or
    nilpotent matrices are not over-scaled (the 2005 algorithm loses digits there). numpy
    only, on purpose: ``scipy.linalg.expm`` runs in scipy's own OpenBLAS, whose worker threads
    fall asleep between calls; on a loaded 2-core machine waking them took ~10 ms (median)
    after other work, against tens of us here (see the bench notes). Checked against scipy
    in the tests.
    """
    if not np.isfinite(a).all():
        return np.full_like(a, np.nan)
    # the unscaled powers only choose m and s; if they overflow, they are formed again from
    # the scaled matrix below, so overflow here is expected and quiet
    with np.errstate(over="ignore", invalid="ignore"):
        return _expm(a)


def _expm(a: np.ndarray) -> np.ndarray:
    n = a.shape[0]
    pw = _even_powers(a, 3)
    a4, a6 = pw[2], pw[3]
    d4 = _norm1(a4) ** 0.25
    d6 = _norm1(a6) ** (1.0 / 6.0)
    eta1 = max(d4, d6)
    ell = _Ell(a)
    s = 0
    m = 0
    if eta1 <= _THETA[3] and ell(3) == 0:
        m = 3
    elif eta1 <= _THETA[5] and ell(5) == 0:
        m = 5
    else:
        a8 = a4 @ a4
        pw.append(a8)
        d8 = _norm1(a8) ** 0.125
        eta3 = max(d6, d8)
        if eta3 <= _THETA[7] and ell(7) == 0:
            m = 7
        elif eta3 <= _THETA[9] and ell(9) == 0:
            m = 9
        else:
            m = 13
            a10 = a4 @ a6
            pw += [a10, a6 @ a6]
            d10 = _norm1(a10) ** 0.1
            eta5 = min(eta3, max(d8, d10))
            if not math.isfinite(eta5):  # the powers overflowed: scale by the 1-norm
                eta5 = _norm1(a)
            if eta5 > _THETA[13]:
                s = math.ceil(math.log2(eta5 / _THETA[13]))
            s += ell(13, s)
            if s:
                a = a * (0.5**s)
                if all(np.isfinite(p).all() for p in pw):
                    pw = [pw[0]] + [p * (0.25 ** (k * s)) for k, p in enumerate(pw[1:], 1)]
                else:  # an unscaled power overflowed: form them again from the scaled A
                    pw = _even_powers(a, 6)
    k = m // 2 + 1
    stack = np.stack(pw[:k]).reshape(k, n * n)
    u = a @ (_PADE_ODD[m] @ stack).reshape(n, n)
    v = (_PADE_EVEN[m] @ stack).reshape(n, n)
    r = np.linalg.solve(v - u, v + u)
    # exp(A) itself may overflow (an unstable mode over a long step): the result is then
    # inf/NaN, which every caller checks (the squarings run under expm's errstate)
    for _ in range(s):
        r = r @ r
    return r


_LEVELS: dict[int, int] = {}


def simulate(loop: LoopModel, t_final: float, n: int, columns: tuple[str, ...]) -> np.ndarray:
    """Exact samples at t_k = k t_final/(n-1) of the augmented state [x; theta_d; d].

    ``columns`` picks the experiments: "ref" (unit step of theta_d, from x0) and/or "dist"
    (unit step disturbance). Returns shape (len(x) + 2, n, len(columns)).
    """
    nx = loop.a.shape[0]
    m = nx + 2
    h = t_final / (n - 1)
    big = np.zeros((m, m))
    big[:nx, :nx] = loop.a * h
    big[:nx, nx] = loop.b_r * h
    big[:nx, nx + 1] = loop.b_d * h
    phi = expm(big)
    z = np.zeros((m, 1, len(columns)))
    for j, c in enumerate(columns):
        if c == "ref":
            z[:nx, 0, j] = loop.x0
            z[nx, 0, j] = 1.0
        else:
            z[nx + 1, 0, j] = 1.0
    levels = _LEVELS.get(n)
    if levels is None:
        levels = _LEVELS.setdefault(n, max(0, math.ceil(math.log2(n))))
    ncol = len(columns)
    p = phi
    for _ in range(levels):
        # samples [0, s) known; p = phi^s gives samples [s, 2s)
        z = np.concatenate([z, (p @ z.reshape(m, -1)).reshape(m, -1, ncol)], axis=1)
        p = p @ p
    return z[:, :n, :]


# --------------------------------------------------------------------------------------------
# modal (partial-fraction) evaluation
# --------------------------------------------------------------------------------------------

# np.copyto without its __array_function__ dispatch (plain ndarrays here)
_copyto = getattr(np.copyto, "_implementation", np.copyto)

MODAL_SEPARATION = 1e-4
"""Poles closer than this (relative) make residues large and cancelling: ZOH is used then."""


@dataclass(frozen=True)
class Modes:
    """Step responses as sums of modes (internal): final + Re sum_m c_m e^(p_m t).

    A conjugate pair is folded into one mode (its pole with Im > 0, twice its residue), so
    the sums are real parts of half as many terms.
    """

    poles: np.ndarray
    """One pole per real pole or conjugate pair [1/s]."""
    coeffs: np.ndarray
    """Residues, shape (number of responses, number of modes) (pairs doubled)."""
    finals: tuple[float, ...]
    """Final value N(0)/P(0) of each response."""
    pole_list: tuple[complex, ...] = ()
    """:attr:`poles` as Python complex numbers (filled by :func:`modal_coefficients`; the
    scalar helpers read it instead of converting the array on every call)."""
    coeff_lists: tuple[tuple[complex, ...], ...] = ()
    """:attr:`coeffs` as Python complex numbers, one tuple per response (as ``pole_list``)."""
    real_rows: np.ndarray | None = None
    """The sums as real dot products (filled by :func:`modal_coefficients`), shape
    (2 K, 2 M + 1) for K responses and M modes: row k holds Re c_km, -Im c_km per mode and
    then final_k; row K + k the same for the derivative (c_km p_m, final 0). As
    Re(c z) = Re c Re z - Im c Im z, a row times the rows Re e^(p_m t), Im e^(p_m t) of
    every mode and then the constant 1 is final + Re sum_m c_m e^(p_m t)."""

    def _terms(self, k: int) -> tuple[Sequence[complex], Sequence[complex]]:
        """(poles, residues of response k) as Python complex numbers."""
        if self.coeff_lists:
            return self.pole_list, self.coeff_lists[k]
        return self.poles.tolist(), self.coeffs[k].tolist()


def modal_coefficients(poles, char: Poly, numerators: list[Poly]) -> Modes | None:
    """Residues c_i of N(s)/(s P(s)) at the poles p_i of P, for each numerator N.

    The unit-step response of N/P is then N(0)/P(0) + sum_i c_i exp(p_i t) for t > 0, and
    its derivative sum_i c_i p_i exp(p_i t); c_i = N(p_i) / (p_i P'(p_i)) with
    P'(p_i) = lead prod_(j != i) (p_i - p_j). An improper N/P (the voltage K/(1 + K G) of a
    PD or PID, 176.11) has the same residues as its proper part, so this is the regular
    part without the impulse. Exact given accurate poles, which :func:`.locus.roots`
    delivers to full relative accuracy even for a stiff loop (a ZOH step of a matrix with
    |p_fast| / |p_slow| = 1e10 loses ~eps 1e10 in the slow mode). Returns None (use ZOH)
    when a pole is 0 or two poles are closer than ``MODAL_SEPARATION`` (relative).
    """
    # (plain loops and map(): a comprehension is a call of its own in Python 3.11)
    ps = list(map(complex, poles))
    lead = char[0]
    up: list[complex] = []
    n_below = 0
    for p in ps:
        if p.imag > 0.0:
            up.append(p)
        elif p.imag < 0.0:
            n_below += 1
    # fold conjugate pairs only when every pole above the axis has its exact mirror below
    pairs_ok = bool(up) and n_below == len(up)
    if pairs_ok:
        mirror = {p for p in ps if p.imag < 0.0}
        for p in up:
            if p.conjugate() not in mirror:
                pairs_ok = False
                break
    kept: list[complex] = []
    dp: list[complex] = []
    sep = MODAL_SEPARATION
    mags = list(map(abs, ps))
    isfinite = cmath.isfinite
    for i, p in enumerate(ps):
        if p == 0:
            return None
        ap = mags[i]
        prod = lead * p
        for j, q in enumerate(ps):
            if j != i:
                d = p - q
                if abs(d) <= sep * (ap + mags[j]):
                    return None
                prod *= d
        if prod == 0 or not isfinite(prod):  # under- or overflow: use ZOH instead
            return None
        if pairs_ok:
            if p.imag < 0.0:
                continue
            if p.imag > 0.0:
                prod *= 0.5
        kept.append(p)
        dp.append(prod)
    rows = []
    finals = []
    # the rows of Modes.real_rows: (Re, -Im) of c (values) and of c p (derivatives) per mode,
    # then the final value (times the constant 1)
    vals: list[list[float]] = []
    ders: list[list[float]] = []
    kd = list(zip(kept, dp, strict=True))
    d0 = char[-1] if char else 0.0
    for num in numerators:
        row = []
        val: list[float] = []
        der: list[float] = []
        for p, d in kd:
            v = 0j
            for c in num:
                v = v * p + c
            c_m = v / d
            row.append(c_m)
            cp = c_m * p
            val += (c_m.real, -c_m.imag)
            der += (cp.real, -cp.imag)
        rows.append(row)
        # dc_gain(num, char), inline
        final = (num[-1] if num else 0.0) / d0 if d0 != 0.0 else math.nan
        finals.append(final)
        val.append(final)
        der.append(0.0)
        vals.append(val)
        ders.append(der)
    return Modes(
        poles=np.array(kept, dtype=complex),
        coeffs=np.array(rows, dtype=complex),
        finals=tuple(finals),
        pole_list=tuple(kept),
        # the array's values (a complex128 round trip of a Python complex is exact)
        coeff_lists=tuple(map(tuple, rows)),
        real_rows=np.array(vals + ders),
    )


def modal_eval(modes: Modes, rows: slice, t: np.ndarray) -> np.ndarray:
    """The responses ``rows`` (then their derivatives) on the evenly spaced grid ``t``.

    e^(p t_k) = (e^(p h))^k: one cumulative product instead of a complex exponential per
    sample (4x cheaper; the relative error grows like k eps, below 1e-13 for 1e3 samples).
    """
    # A runaway (unstable or absurdly fast) mode overflows to inf/nan here; the callers check
    # the samples for finiteness and raise AnalysisError with a message, so stay quiet.
    with np.errstate(over="ignore", invalid="ignore"):
        return modal_eval_quiet(modes, rows, t)


def modal_eval_quiet(modes: Modes, rows: slice, t: np.ndarray) -> np.ndarray:
    """:func:`modal_eval` for a caller that has already silenced numpy's floating-point
    warnings (``analyze()`` does, once for the whole analysis)."""
    return modal_eval_grids(modes, [(rows, t)])[0]


def modal_eval_grids(modes: Modes, parts: Sequence[tuple[slice, np.ndarray]]) -> list[np.ndarray]:
    """:func:`modal_eval_quiet` of each (rows, evenly spaced grid) of ``parts`` (grids of one
    size), in one pass: the powers of every grid's e^(p h) in one cumulative product."""
    pl = modes.pole_list or tuple(modes.poles.tolist())
    m = len(pl)
    g = len(parts)
    n = parts[0][1].size
    z = np.empty((g * m, n), dtype=complex)
    z[:, 0] = 1.0
    w: list[complex] = []
    exp = cmath.exp
    for _, t in parts:
        h = t.item(-1) / (n - 1)
        start = len(w)
        try:
            for p in pl:
                w.append(exp(p * h))
        except (OverflowError, ValueError):  # a runaway mode: numpy's inf, caught by callers
            del w[start:]
            w += np.exp(np.array(pl, dtype=complex) * h).tolist()
    z[:, 1:] = np.array(w, dtype=complex)[:, None]
    np.multiply.accumulate(z, axis=1, out=z)  # np.cumprod without its wrapper
    # per grid, the rows Re e^(p_m t_k), Im e^(p_m t_k) of every mode, then the constant 1
    # (it carries the final values): the samples are real_rows times these, a real product
    zr = np.empty((g, 2 * m + 1, n))
    zr[:, 2 * m] = 1.0
    _copyto(
        zr[:, : 2 * m].reshape(g, m, 2, n),
        z.view(np.float64).reshape(g, m, n, 2).transpose(0, 1, 3, 2),
    )
    real_rows = modes.real_rows
    if real_rows is None:
        real_rows = _real_rows(modes)
    k_all = real_rows.shape[0] // 2
    out = []
    for j, (rows, _) in enumerate(parts):
        sel = range(k_all)[rows]
        k = len(sel)
        if k == k_all:
            out.append(real_rows @ zr[j])
            continue
        if sel.step != 1 or k == 0:
            out.append(real_rows[[*sel, *(k_all + i for i in sel)]] @ zr[j])
            continue
        # the values' rows, then the derivatives' (two slices: cheaper than a fancy index)
        a, b = sel.start, sel.stop
        res = np.empty((2 * k, n))
        np.matmul(real_rows[a:b], zr[j], out=res[:k])
        np.matmul(real_rows[k_all + a : k_all + b], zr[j], out=res[k:])
        out.append(res)
    return out


def _real_rows(modes: Modes) -> np.ndarray:
    """:attr:`Modes.real_rows` of a Modes built without it."""
    k, m = modes.coeffs.shape
    out = np.zeros((2 * k, 2 * m + 1))
    cp = modes.coeffs * modes.poles
    out[:k, 0 : 2 * m : 2] = modes.coeffs.real
    out[:k, 1 : 2 * m : 2] = -modes.coeffs.imag
    out[k:, 0 : 2 * m : 2] = cp.real
    out[k:, 1 : 2 * m : 2] = -cp.imag
    out[:k, 2 * m] = modes.finals
    return out


def modal_exact(modes: Modes, k: int) -> Exact:
    """Response k of ``modes`` and its first two derivatives at any time t."""
    final = modes.finals[k]
    pl, cl = modes._terms(k)
    terms = [(p, c, c * p, c * p * p) for p, c in zip(pl, cl, strict=True)]
    exp = cmath.exp

    def f(x: float) -> tuple[float, float, float]:
        y = d1 = d2 = 0j
        for p, c0, c1, c2 in terms:
            e = exp(p * x)
            y += c0 * e
            d1 += c1 * e
            d2 += c2 * e
        return final + y.real, d1.real, d2.real

    return f


def hermite_is_exact(modes: Modes, k: int, t_end: float, n: int, rel: float = 1e-8) -> bool:
    """Whether cubic Hermite interpolation of response k between samples is exact to ``rel``.

    Its error is at most h^4 max|y^(4)| / 384, and |y^(4)| <= sum |c_m| |p_m|^4 e^(Re p_m t),
    relative to the response's scale max(|final|, sum |c_m|). Newton polishing on the exact
    sum is only needed when this bound is larger (coarse grids, lightly damped loops).
    """
    h4 = (t_end / (n - 1)) ** 4 / 384.0
    bound = 0.0
    total = 0.0
    pl: Sequence[complex]
    cl: Sequence[complex]
    if modes.coeff_lists:  # modes._terms(k), inline
        pl, cl = modes.pole_list, modes.coeff_lists[k]
    else:
        pl, cl = modes._terms(k)
    for p, c in zip(pl, cl, strict=True):
        a = abs(c)
        total += a
        # float products, not ** and exp of a huge argument: they raise OverflowError, while
        # an inf bound just says "not exact"
        ap2 = abs(p) * abs(p)
        grow = math.exp(min(p.real * t_end, 709.0)) if p.real > 0.0 else 1.0
        bound += a * ap2 * ap2 * grow
    return h4 * bound <= rel * max(abs(modes.finals[k]), total)


# --------------------------------------------------------------------------------------------
# choosing the time grid from the poles
# --------------------------------------------------------------------------------------------


def mode_amplitudes(poles, char: Poly, numerators: list[Poly]) -> list[list[float]]:
    """|c_i| of each response's modes with the pole distances floored at 0.15 |p_i|.

    Used for the grid when the poles are (nearly) repeated and exact residues blow up: the
    floor makes a (near-)double pole count like the t exp(p t) term it is (it makes a double
    pole's estimate exact: 1 - (1 + s t) e^(-s t) settles at s t = 5.83).
    """
    ps = [complex(p) for p in poles]
    lead = char[0]
    dens = []
    for i, p in enumerate(ps):
        den = lead * p
        floor = 0.15 * abs(p)
        for j, q in enumerate(ps):
            if j != i:
                dq = p - q
                den *= dq if abs(dq) >= floor else floor
        dens.append(abs(den))
    return [
        [abs(pval(num, p)) / d if d else math.inf for p, d in zip(ps, dens, strict=True)]
        if num
        else [0.0] * len(ps)
        for num in numerators
    ]


def grid_modes(
    modes: Modes | None, poles, char: Poly, rows: list[int], numerators: list[Poly]
) -> tuple[np.ndarray, list[list[float]]]:
    """(poles, |c_i| per response) for :func:`choose_t_final`: the exact residues of
    ``modes`` (its ``rows``), or without them (ZOH path) :func:`mode_amplitudes` of
    ``numerators`` (the same responses)."""
    if modes is not None:
        if modes.coeff_lists:
            cl = modes.coeff_lists
            amps = []
            for r in rows:
                amps.append(list(map(abs, cl[r])))
            return modes.poles, amps
        return modes.poles, np.abs(modes.coeffs[rows]).tolist()
    return poles, mode_amplitudes(poles, char, numerators)


def choose_t_final(
    poles,
    amplitudes: list[list[float]],
    finals: list[float],
    n: int,
) -> tuple[list[float], float]:
    """Final times [s] that show the whole transient of each response, and the cap [s].

    Each response is final + sum of modes with amplitudes |c_m| at ``poles`` (exact
    residues of :func:`modal_coefficients`, or :func:`mode_amplitudes`). Each mode above
    2 % of the response's scale (its final value, or its largest mode when it returns to 0)
    needs ln(|c_m|/tol)/|Re p_m| to enter the band; the grid is 1.5 times the longest, so
    the settling lands at about 2/3 of the plot. Modes cancelled or nearly cancelled by a
    zero have a small residue and do not stretch the grid (the CTMS motor's 1.45e6 1/s pole
    is fast anyway). Unstable loops get the time in which the fastest-growing mode grows
    about 1e3 times; marginal ones five periods of the undamped oscillation. No grid has
    fewer than 12 samples per period of a significant oscillation (the returned cap; inf if
    none).
    """
    ps = poles.tolist() if isinstance(poles, np.ndarray) else [complex(p) for p in poles]
    # (plain loops: the max() of generators they replace cost more than the arithmetic)
    grow = -1.0
    w_unst = 0.0
    first_unst = True
    for i, p in enumerate(ps):
        if i == 0 or p.real > grow:
            grow = p.real
        if p.real >= 0.0 and (first_unst or abs(p.imag) > w_unst):
            w_unst, first_unst = abs(p.imag), False
    w_sig = w_unst if grow >= 0.0 else 0.0
    out: list[float] = []
    log = math.log
    for weights, final in zip(amplitudes, finals, strict=True):
        t_best = 0.0
        # the band is 2 % of the final value; a response that returns to 0 (a PID's
        # disturbance response) is measured against its largest mode instead
        returns_to_zero = not (math.isfinite(final) and final != 0.0)
        scale = max(weights, default=0.0) if returns_to_zero else abs(final)
        if scale > 0.0 and math.isfinite(scale):
            tol = SETTLING_BAND * scale
            for p, c_i in zip(ps, weights, strict=True):
                if c_i <= tol:
                    continue
                # w_sig = max(w_sig, |Im p|), t_best = max(t_best, ...): the comparisons max()
                # makes, without its call
                a_im = abs(p.imag)
                if a_im > w_sig:
                    w_sig = a_im
                if p.real < 0.0:
                    t_m = log(c_i / tol) / -p.real
                    if t_m > t_best:
                        t_best = t_m
        if grow > 0.0:
            t_final = math.log(GROWTH_SHOWN) / grow
        elif grow == 0.0:
            t_final = 5.0 * 2.0 * math.pi / w_unst if w_unst > 0.0 else 0.0
            t_final = max(t_final, 1.5 * t_best)
        else:
            t_final = 1.5 * t_best
        if not (t_final > 0.0 and math.isfinite(t_final)):
            nz = [abs(p) for p in ps if p != 0]
            t_final = 5.0 / min(nz) if nz else 1.0
        out.append(t_final)
    cap = (n - 1) * 2.0 * math.pi / (SAMPLES_PER_PERIOD * w_sig) if w_sig > 0.0 else math.inf
    capped = []
    for t in out:
        capped.append(min(t, cap))
    return capped, cap


# --------------------------------------------------------------------------------------------
# metrics, refined between samples
# --------------------------------------------------------------------------------------------


def _hermite(y0: float, y1: float, m0: float, m1: float) -> tuple[float, float, float, float]:
    """Coefficients c0..c3 (in tau in [0, 1]) of the cubic Hermite interpolant."""
    return (y0, m0, -3.0 * y0 - 2.0 * m0 + 3.0 * y1 - m1, 2.0 * y0 + m0 - 2.0 * y1 + m1)


def _cval(c: tuple[float, float, float, float], x: float) -> float:
    return ((c[3] * x + c[2]) * x + c[1]) * x + c[0]


def _critical(c: tuple[float, float, float, float]) -> list[float]:
    """Points in (0, 1) where the cubic's derivative c1 + 2 c2 x + 3 c3 x^2 vanishes."""
    a, b, cc = 3.0 * c[3], 2.0 * c[2], c[1]
    out: list[float] = []
    if a == 0.0:
        if b != 0.0:
            out.append(-cc / b)
    else:
        disc = b * b - 4.0 * a * cc
        if disc >= 0.0:
            q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
            out.append(q / a)
            if q != 0.0:
                out.append(cc / q)
    res = [x for x in out if 0.0 < x < 1.0]
    if len(res) == 2 and res[1] < res[0]:
        res.reverse()  # sorted(), for (at most) two points
    return res


def _crossing(c: tuple[float, float, float, float], level: float, last: bool) -> float | None:
    """First (or last) x in [0, 1] with cubic(x) = level, or None."""
    c0, c1, c2, c3 = c
    # the cubic and its derivative by Horner, and the pieces between the critical points of
    # _critical, inline (this runs a few times per metric)
    d2, d1 = 3.0 * c3, 2.0 * c2
    pts = _pieces(d2, d1, c1)
    k = len(pts) - 1
    for m in range(k - 1, -1, -1) if last else range(k):
        lo, hi = pts[m], pts[m + 1]
        flo = ((c3 * lo + c2) * lo + c1) * lo + c0 - level
        fhi = ((c3 * hi + c2) * hi + c1) * hi + c0 - level
        if flo == 0.0 and not last:
            return lo
        if fhi == 0.0 and last:
            return hi
        if (flo < 0.0) == (fhi < 0.0):
            continue
        # monotone piece with a sign change: safeguarded Newton / bisection
        x = lo + (hi - lo) * flo / (flo - fhi)
        neg_lo = flo < 0.0
        for _ in range(60):
            fx = ((c3 * x + c2) * x + c1) * x + c0 - level
            if fx == 0.0:
                return x
            if (fx < 0.0) == neg_lo:
                lo = x
            else:
                hi = x
            d = (d2 * x + d1) * x + c1
            xn = x - fx / d if d != 0.0 else 0.5 * (lo + hi)
            if not lo < xn < hi:
                xn = 0.5 * (lo + hi)
            ax = abs(x)
            if abs(xn - x) <= 1e-15 * (ax if ax > 1.0 else 1.0):  # max(1.0, |x|)
                return xn
            x = xn
        return x
    return None


def _pieces(a: float, b: float, cc: float) -> tuple[float, ...]:
    """(0, the points of :func:`_critical` in increasing order, 1) for the derivative
    cc + b x + a x^2 (a = 3 c3, b = 2 c2, cc = c1), without building lists."""
    if a == 0.0:
        if b != 0.0:
            x = -cc / b
            if 0.0 < x < 1.0:
                return (0.0, x, 1.0)
        return (0.0, 1.0)
    disc = b * b - 4.0 * a * cc
    if not disc >= 0.0:
        return (0.0, 1.0)
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    x1 = q / a
    in1 = 0.0 < x1 < 1.0
    if q != 0.0:
        x2 = cc / q
        if 0.0 < x2 < 1.0:
            if not in1:
                return (0.0, x2, 1.0)
            return (0.0, x2, x1, 1.0) if x2 < x1 else (0.0, x1, x2, 1.0)
    return (0.0, x1, 1.0) if in1 else (0.0, 1.0)


def _interval(t: np.ndarray, y: np.ndarray, dy: np.ndarray, i: int):
    """Step h and Hermite coefficients of interval [t_i, t_(i+1)] (Python floats)."""
    item_t, item_d = t.item, dy.item
    h = item_t(i + 1) - item_t(i)
    y0, y1 = y.item(i), y.item(i + 1)
    m0, m1 = h * item_d(i), h * item_d(i + 1)
    # _hermite(y0, y1, m0, m1), inline (this runs a few times per metric)
    return h, (y0, m0, -3.0 * y0 - 2.0 * m0 + 3.0 * y1 - m1, 2.0 * y0 + m0 - 2.0 * y1 + m1)


Exact = Callable[[float], tuple[float, float, float]]
"""y(t), y'(t), y''(t) of a response at any time (the modal sum), for Newton polishing."""


def _newton(exact: Exact, which: int, level: float, x: float, lo: float, hi: float) -> float:
    """Solve y^(which)(x) = level by Newton inside [lo, hi] from the Hermite estimate x.

    Newton converges quadratically from a good Hermite estimate, so once a correction is
    below 1e-7 of the interval the next one would be below rounding: stop there. When a step
    leaves the interval or six steps do not converge (a coarse interval over a fast mode, where
    the Hermite estimate is poor), the root is bracketed by the interval's ends and found by
    safeguarded Newton; without a bracket the Hermite value is kept.
    """
    tiny = 1e-7 * (hi - lo)
    x0 = x
    for _ in range(6):
        v = exact(x)
        d = v[which + 1]
        if d == 0.0:
            return x
        xn = x - (v[which] - level) / d
        if not lo <= xn <= hi:
            break
        if abs(xn - x) <= tiny:
            return xn
        x = xn
    return _bracketed(exact, which, level, x0, lo, hi)


def _bracketed(exact: Exact, which: int, level: float, x: float, lo: float, hi: float) -> float:
    """Safeguarded Newton (bisection when a step leaves the bracket) for y^(which) = level."""
    flo = exact(lo)[which] - level
    fhi = exact(hi)[which] - level
    if flo == 0.0:
        return lo
    if fhi == 0.0:
        return hi
    if (flo < 0.0) == (fhi < 0.0):
        return x
    neg_lo = flo < 0.0
    if not lo < x < hi:
        x = 0.5 * (lo + hi)
    for _ in range(100):
        v = exact(x)
        f = v[which] - level
        if f == 0.0:
            return x
        if (f < 0.0) == neg_lo:
            lo = x
        else:
            hi = x
        d = v[which + 1]
        xn = x - f / d if d != 0.0 else 0.5 * (lo + hi)
        if not lo < xn < hi:
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-15 * max(1.0, abs(x)) or hi - lo <= 1e-15 * max(1.0, abs(x)):
            return xn
        x = xn
    return x


def _flip(exact: Exact | None, sign: float) -> Exact | None:
    if exact is None or sign > 0:
        return exact

    def neg(x: float) -> tuple[float, float, float]:
        a, b, c = exact(x)
        return -a, -b, -c

    return neg


def peak_of(
    t: np.ndarray, y: np.ndarray, dy: np.ndarray, sign: float = 1.0, exact: Exact | None = None
) -> tuple[float, float]:
    """(time, value) of the maximum of sign * y: the sample maximum refined by the Hermite
    interpolant of y and y' on its two intervals, then by Newton on ``exact`` if given."""
    return peak_at(t, y, dy, int(y.argmax()) if sign > 0 else int(y.argmin()), sign, exact)


def peak_at(
    t: np.ndarray,
    y: np.ndarray,
    dy: np.ndarray,
    i: int,
    sign: float = 1.0,
    exact: Exact | None = None,
) -> tuple[float, float]:
    """:func:`peak_of` given i, the index of the sample maximum of sign * y (y.argmax() for
    sign > 0, y.argmin() otherwise; analyze() has it from choosing the sign)."""
    item_t, item_y, item_d = t.item, y.item, dy.item
    best_t, best_v = item_t(i), item_y(i)
    last = t.size - 1
    for j in (i - 1, i):
        if not 0 <= j < last:
            continue
        # _interval and _critical, inline (pieces without their ends 0 and 1)
        t0, t1 = item_t(j), item_t(j + 1)
        h = t1 - t0
        y0, y1 = item_y(j), item_y(j + 1)
        m0, m1 = h * item_d(j), h * item_d(j + 1)
        c2 = -3.0 * y0 - 2.0 * m0 + 3.0 * y1 - m1
        c3 = 2.0 * y0 + m0 - 2.0 * y1 + m1
        pts = _pieces(3.0 * c3, 2.0 * c2, m0)
        for m in range(1, len(pts) - 1):
            x = pts[m]
            tc = t0 + h * x
            if exact is not None:
                # every candidate is an exact value: the interpolant can overshoot
                tc = _newton(exact, 1, 0.0, tc, t0, t1)
                v = exact(tc)[0]
            else:
                v = ((c3 * x + c2) * x + m0) * x + y0
            if sign * v > sign * best_v:
                best_t, best_v = tc, v
    return best_t, best_v


def _first_reach(t, y, dy, level: float, exact: Exact | None = None) -> float:
    """First time y(t) >= level (y rising towards a positive final value); nan if never."""
    i = int((y >= level).argmax())
    return _reach_at(t, y, dy, level, i, exact)


def _reach_at(t, y, dy, level: float, i: int, exact: Exact | None) -> float:
    """:func:`_first_reach` given i, the first sample at or above the level (or 0)."""
    item_t, item_y = t.item, y.item
    if item_y(i) < level:
        return math.nan
    if i == 0:
        return item_t(0)
    # _interval(t, y, dy, i - 1), inline
    t0, t1 = item_t(i - 1), item_t(i)
    h = t1 - t0
    y0, y1 = item_y(i - 1), item_y(i)
    m0, m1 = h * dy.item(i - 1), h * dy.item(i)
    c = (y0, m0, -3.0 * y0 - 2.0 * m0 + 3.0 * y1 - m1, 2.0 * y0 + m0 - 2.0 * y1 + m1)
    x = _crossing(c, level, last=False)
    tc = t0 + h * (x if x is not None else 1.0)
    if exact is not None:
        tc = _newton(exact, 0, level, tc, t0, t1)
    return tc


def settling_of(
    t, y, dy, final: float, band: float = SETTLING_BAND, exact: Exact | None = None
) -> float:
    """Last time |y/final - 1| >= band, refined between samples; nan if not settled."""
    tol = band * abs(final)
    dev = np.subtract(y, final)
    np.abs(dev, out=dev)  # |y - final|, also read for the tail below
    outside = dev >= tol
    n = t.size
    i = n - 1 - int(outside[::-1].argmax())
    if not outside.item(i):
        return t.item(0)
    if i >= n - 1:
        return math.nan
    # _interval(t, y, dy, i), inline
    lo, hi = t.item(i), t.item(i + 1)
    h = hi - lo
    y0, y1 = y.item(i), y.item(i + 1)
    m0, m1 = h * dy.item(i), h * dy.item(i + 1)
    c = (y0, m0, -3.0 * y0 - 2.0 * m0 + 3.0 * y1 - m1, 2.0 * y0 + m0 - 2.0 * y1 + m1)
    level = final + math.copysign(tol, y0 - final)
    x = _crossing(c, level, last=True)
    if x is None:
        # Sample i is outside and i+1 inside, so the crossing exists; the cubic shows no
        # sign change only when a sample lies on the band edge to rounding: take that end.
        x = 1.0 if abs(_cval(c, 1.0) - level) < abs(_cval(c, 0.0) - level) else 0.0
    ts = lo + h * x
    # an excursion hidden between two samples inside the band needs an extremum there (a
    # sign change of y'), and can only rise above the samples' deviation by about
    # h |y''| h / 8 <= h |dy_(j+1) - dy_j| / 8: only such intervals near the band are checked
    tail_dy = dy[i + 1 :]
    sb = np.signbit(tail_dy)
    flips = (sb[:-1] != sb[1:]).nonzero()[0]
    near: list[int] = []
    if 0 < flips.size <= 16:
        # a few extrema (the usual case): the same test on Python floats, element by element
        dev_i, dy_i, hq = dev.item, dy.item, 0.25 * h
        for j in flips.tolist():
            a, b = dev_i(i + 1 + j), dev_i(i + 2 + j)
            m = a if (a >= b or a != a) else b  # np.maximum: NaN wins
            if abs(dy_i(i + 2 + j) - dy_i(i + 1 + j)) * hq + m >= tol:
                near.append(j)
    elif flips.size:
        dev = dev[i + 1 :]
        f1 = flips + 1
        ddy = tail_dy[f1] - tail_dy[flips]
        np.abs(ddy, out=ddy)
        ddy *= 0.25 * h
        ddy += np.maximum(dev[flips], dev[f1])
        near = flips[ddy >= tol].tolist()
    for j in reversed(near):
        j += i + 1
        h, c = _interval(t, y, dy, j)
        for xc in reversed(_critical(c)):
            v = _cval(c, xc)
            if abs(v - final) >= tol:
                level = final + math.copysign(tol, v - final)
                cc = (c[0] - level, c[1], c[2], c[3])
                xe = _crossing(cc, 0.0, last=True)
                ts = float(t[j]) + h * (xe if xe is not None else xc)
                lo, hi = float(t[j]), float(t[j + 1])
                break
        else:
            continue
        break
    if exact is not None:
        ts = _newton(exact, 0, level, ts, lo, hi)
    return ts


def step_metrics(
    t: np.ndarray, y: np.ndarray, dy: np.ndarray, final: float, exact: Exact | None = None
) -> StepMetrics:
    """Step-response figures of samples ``y`` (derivative ``dy``) with the given final value.

    Same conventions as ``control.step_info`` (peak = max |y| and its time; overshoot from
    max(sign(final) y); 2 % settling: last exit from the band; rise from the first time at
    10 % to the first at 90 %), refined between samples by Hermite interpolation and, when
    ``exact`` evaluates the response anywhere (the modal sum), by Newton steps on it.
    """
    nan = math.nan
    if not (math.isfinite(final) and final != 0.0):
        return StepMetrics(final, nan, nan, nan, nan, nan, 1.0 - final)
    sgn = 1.0 if final > 0 else -1.0
    ys, dys = (y, dy) if sgn > 0 else (-y, -dy)
    ex = _flip(exact, sgn)
    t_os, v_os = peak_of(t, ys, dys, 1.0, ex)
    overshoot = max(0.0, (v_os - abs(final)) / abs(final)) if v_os > 0 else 0.0
    # peak of |y| (python-control's Peak / PeakTime): the overshoot peak unless the response
    # undershoots further than it overshoots
    t_pk, v_pk = t_os, v_os
    if float(np.minimum.reduce(ys)) < -v_os:
        t_pk, v_pk = peak_of(t, ys, dys, -1.0, ex)
    l10, l90 = RISE_LIMITS[0] * abs(final), RISE_LIMITS[1] * abs(final)
    t10 = _reach_at(t, ys, dys, l10, int((ys >= l10).argmax()), ex)
    t90 = _reach_at(t, ys, dys, l90, int((ys >= l90).argmax()), ex)
    return StepMetrics(
        final_value=final,
        overshoot=overshoot,
        peak=abs(v_pk),
        peak_time=t_pk,
        settling_time=settling_of(t, y, dy, final, exact=exact),
        rise_time=t90 - t10,
        steady_state_error=1.0 - final,
    )


def dc_gain(num: Poly, char: Poly) -> float:
    """num(0)/char(0) [-] (nan when char(0) = 0)."""
    n0 = num[-1] if num else 0.0
    d0 = char[-1] if char else 0.0
    if d0 == 0.0:
        return math.nan
    return n0 / d0


def controller_polys(gains: Gains) -> tuple[Poly, Poly]:
    """(N_K, D_K) of K(s) as trimmed tuples: ptrim of ``gains.num`` and ``gains.den``
    (176.18, 176.28, 176.45), read from the gains without building the arrays."""
    if gains.controller == "PID":
        return ptrim((gains.Kd, gains.Kp, gains.Ki)), (1.0, 0.0)
    return ptrim((gains.Kd, gains.Kp)), (1.0,)


def loop_polys(
    model: PlantModel, gains: Gains, kn: Poly | None = None, kd: Poly | None = None
) -> tuple[Poly, Poly, Poly, Poly]:
    """(N, D, P, N_d): loop K G = N/D, closed-loop characteristic P = D + N, and the
    disturbance numerator N_d = G_d-numerator x K-denominator over P (176.9-176.11).

    ``kn``, ``kd``: :func:`controller_polys` of ``gains`` if the caller has them already."""
    if kn is None or kd is None:
        kn, kd = controller_polys(gains)
    num = pmul(kn, model.num)
    den = _pmul_fixed(kd, model.den)
    return num, den, padd(den, num), _pmul_fixed(model.dist_num, kd)


@lru_cache(maxsize=256)
def _pmul_fixed(p: Poly, q: Poly) -> Poly:
    """:func:`pmul` of the products that depend on the plant and the controller structure
    only (D_K D_G and the disturbance numerator times D_K), memoised: a slider drag
    re-analyses one plant and controller under new gains."""
    return pmul(p, q)
