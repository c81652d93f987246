"""``analyze()``: everything a student sees about one loop, as frozen data.

The loop is the unity-feedback configuration of Figure 176.3 (H = 1) with the controller
K(s) of :class:`Gains` and the plant of a :class:`Plant` (176.8) or a :class:`Motor`
(full third-order model with L, corrected 176.3). ``Analysis`` is pure data: the studio,
lessons, tests and benchmarks all read the same fields.

CONTRACT (other modules code against these names; add fields, never rename or remove):
see the dataclasses below. ``Locus`` and ``Asymptotes`` live in :mod:`.locus`, the response
dataclasses in :mod:`.response`; they are re-exported here unchanged.

The numbers come from: the closed-loop polynomial P = D_K D_G + N_K N_G (176.19, 176.29,
176.46 for the reduced plant; the same with the full motor's third-order denominator), its
roots (poles) and those of N_K N_G (zeros, 176.30); the root locus of 1 + k K G
(:mod:`.locus`); exact samples (sums of modes, or zero-order hold of the closed-loop state
model, :mod:`.response`) of the step (176.9), the motor voltage (176.11) and the load
disturbance responses.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError, ParameterError, check_number
from .design import Gains
from .locus import N_GAINS_RANGE, _trimmed, check_n_gains, pmul, root_locus_quiet, rootlist
from .locus import Asymptotes as Asymptotes
from .locus import Locus as Locus
from .motor import Motor, Plant
from .response import (
    T_FINAL_MAX,
    choose_t_final,
    controller_polys,
    dc_gain,
    grid_modes,
    hermite_is_exact,
    loop_model,
    loop_polys,
    modal_coefficients,
    modal_eval_grids,
    modal_eval_quiet,
    modal_exact,
    peak_at,
    plant_model,
    simulate,
    step_metrics,
)
from .response import Disturbance as Disturbance
from .response import StepMetrics as StepMetrics
from .response import Voltage as Voltage

__all__ = [
    "Analysis",
    "Asymptotes",
    "Disturbance",
    "Locus",
    "StepMetrics",
    "Voltage",
    "analyze",
]

N_SAMPLES_RANGE = (10, 100_000)
"""Allowed number of time samples."""

# The ufunc reduction behind ndarray.all, called directly: the method reaches it through
# numpy's Python-level wrapper, ~1 us a call on this machine (analyze() is timed).
_all = np.logical_and.reduce


_NAN_METRICS = StepMetrics(
    final_value=math.nan,
    overshoot=math.nan,
    peak=math.nan,
    peak_time=math.nan,
    settling_time=math.nan,
    rise_time=math.nan,
    steady_state_error=math.nan,
)


@dataclass(frozen=True)
class Analysis:
    """Everything about one unity-feedback loop K(s) G(s)."""

    gains: Gains
    """The controller analysed."""
    full: bool
    """True when the full model with L was used (a Motor with full=True)."""
    poles: tuple[complex, ...]
    """Closed-loop poles [1/s]."""
    zeros: tuple[complex, ...]
    """Closed-loop zeros [1/s]."""
    stable: bool
    """All closed-loop poles strictly in the left half plane."""
    locus: Locus
    """Root locus over the loop-gain multiplier."""
    t: np.ndarray
    """Time grid chosen from the poles so the whole transient shows [s]."""
    y: np.ndarray
    """Unit-step response theta(t)/theta_d [-]."""
    metrics: StepMetrics
    """Overshoot, peak, settling and rise time, steady-state error."""
    voltage: Voltage
    """Motor command voltage for a unit step."""
    disturbance: Disturbance
    """Response to a unit step load disturbance."""
    warnings: tuple[str, ...]
    """Things to show the student (unstable loop, metrics undefined, ...)."""


def _check_n_samples(n_samples: object) -> int:
    lo, hi = N_SAMPLES_RANGE
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer):
        raise ParameterError(
            f"n_samples must be an integer in [{lo}, {hi}] (got {n_samples!r})", "n_samples"
        )
    if not lo <= int(n_samples) <= hi:
        raise ParameterError(
            f"n_samples must be an integer in [{lo}, {hi}] (got {int(n_samples)})", "n_samples"
        )
    return int(n_samples)


def _fmt_pole(p: complex) -> str:
    if p.imag == 0.0:
        return f"{p.real:.4g}"
    return f"{p.real:.4g} {'+' if p.imag > 0 else '-'} {abs(p.imag):.4g}j"


def _finite(name: str, a: np.ndarray) -> None:
    # a finite sum means finite samples (one reduction); an inf/nan sum is checked in full
    # (finite samples can overflow the sum)
    if not math.isfinite(float(np.add.reduce(a, axis=None))) and not _all(
        np.isfinite(a), axis=None
    ):
        raise AnalysisError(
            f"the {name} is not finite (overflow): the loop's numbers are too extreme "
            "to simulate; check the motor constants and gains"
        )


_UNIT_GRID: dict[int, np.ndarray] = {}


def _grid(t_final: float, n: int) -> np.ndarray:
    """n evenly spaced times from 0 to t_final [s] (the unit grid is cached)."""
    unit = _UNIT_GRID.get(n)
    if unit is None:
        unit = _UNIT_GRID.setdefault(n, np.linspace(0.0, 1.0, n))
    t = unit * t_final
    t[-1] = t_final
    return t


def analyze(
    system: Plant | Motor,
    gains: Gains,
    *,
    full: bool = True,
    n_gains: int = 300,
    n_samples: int = 500,
    t_final: float | None = None,
) -> Analysis:
    """Analyse the unity-feedback loop of ``system`` under ``gains``.

    ``system`` is a :class:`Plant` (176.8) or a :class:`Motor`; ``full`` picks the Motor's
    full model with L (corrected 176.3) or its reduced one (176.8; ignored for a Plant).
    ``n_gains`` (20-100000) is the number of gains on the root locus, ``n_samples``
    (10-100000) that of the time grid, ``t_final`` [s] its end (None: chosen from the poles
    so the whole transient shows, see :func:`.response.choose_t_final`).

    Never raises for an unstable loop: it comes back with ``stable=False``, the growing
    response on a plottable grid, nan metrics and a warning. Raises :class:`ParameterError`
    for a bad option and :class:`AnalysisError` when a result is not finite.
    """
    # Extreme (yet admissible) inputs overflow inside numpy; every result is checked for
    # finiteness and turned into an AnalysisError, so numpy's RuntimeWarnings would only be
    # noise in the studio's server log.
    with np.errstate(all="ignore"):
        return _analyze(system, gains, full, n_gains, n_samples, t_final)


def _analyze(
    system: Plant | Motor,
    gains: Gains,
    full: bool,
    n_gains: int,
    n_samples: int,
    t_final: float | None,
) -> Analysis:
    if not isinstance(gains, Gains):
        raise AnalysisError(f"gains must be a Gains (got {type(gains).__name__})")
    if not isinstance(system, Plant | Motor):
        raise AnalysisError(f"system must be a Plant or a Motor (got {type(system).__name__})")
    if not isinstance(full, bool):
        raise ParameterError(f"full must be True or False (got {full!r})", "full")
    # the checks' own fast path for the usual plain ints (the same ranges)
    if not (type(n_gains) is int and N_GAINS_RANGE[0] <= n_gains <= N_GAINS_RANGE[1]):
        n_gains = check_n_gains(n_gains)
    if type(n_samples) is int and N_SAMPLES_RANGE[0] <= n_samples <= N_SAMPLES_RANGE[1]:
        n = n_samples
    else:
        n = _check_n_samples(n_samples)
    if t_final is not None:
        t_final = check_number("t_final", t_final, unit="s", high=T_FINAL_MAX)

    model = plant_model(system, full)
    kn, kd = controller_polys(gains)
    num, den, char, dnum = loop_polys(model, gains, kn, kd)
    # roots(char) and roots(num) as lists of Python complex (tiny: plain Python is faster)
    pole_list = rootlist(_trimmed(char))
    zero_list = rootlist(_trimmed(num))
    if not (all(map(cmath.isfinite, pole_list)) and all(map(cmath.isfinite, zero_list))):
        raise AnalysisError("the closed-loop poles are not finite: check the motor and gains")
    stable = char[-1] != 0.0
    if stable:
        for p in pole_list:
            if not p.real < 0.0:
                stable = False
                break
    warnings: list[str] = []
    if not num:
        warnings.append("all controller gains are zero: there is no feedback, the loop is open")
    if stable:
        y_final = dc_gain(num, char)
        d_final = dc_gain(dnum, char)
    else:
        y_final = d_final = math.nan
        worst = max(pole_list, key=lambda p: p.real) if pole_list else 0j
        kind = "unstable" if worst.real > 0.0 else "marginally stable"
        warnings.append(
            f"the closed loop is {kind} (pole at {_fmt_pole(complex(worst))} 1/s, not in the "
            "left half plane): the step metrics are undefined (nan)"
            + (" and the response grows without bound" if worst.real > 0.0 else "")
        )

    locus = root_locus_quiet(
        num, den, n_gains=n_gains, design_roots=pole_list, open_loop_zeros=zero_list
    )

    # every response as an exact sum of modes when the poles allow it, else exact ZOH
    vnum = pmul(kn, model.den)  # E_m/Theta_d = N_K D_G / P (176.11)
    nums = [num, vnum, dnum]
    modes = modal_coefficients(pole_list, char, nums)

    # -- time grid ----------------------------------------------------------------------
    if t_final is None:
        k_resp = 2 if stable else 1
        finals = [y_final if stable else 1.0, d_final][:k_resp]
        grid_poles, amps = grid_modes(modes, pole_list, char, [0, 2][:k_resp], [num, dnum][:k_resp])
        times, cap = choose_t_final(grid_poles, amps, finals, n)
        t_ref = min(times[0], T_FINAL_MAX)
        t_dist = min(times[1], T_FINAL_MAX) if stable else t_ref
        auto = True
    else:
        t_ref = t_dist = float(t_final)
        cap = math.inf
        auto = False
    # one grid for both experiments unless their transients differ in length (a PID's
    # disturbance dies out with its slow integral mode)
    shared = abs(t_dist - t_ref) <= 0.1 * t_ref
    if shared:
        t_dist = t_ref

    def exact_for(k: int, t_end: float):
        """The exact response for Newton polishing, unless Hermite is already exact."""
        if modes is None or hermite_is_exact(modes, k, t_end, n):
            return None
        return modal_exact(modes, k)

    # the disturbance on its own grid: sampled with the first step response (one pass over
    # the modes for both grids) unless the step's grid is redone
    dist_rows: list[np.ndarray] = []

    def responses(tf: float, with_dist: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, values y, e, [yd], derivatives) on a grid to tf."""
        t = _grid(tf, n)
        k = 3 if with_dist else 2
        if modes is not None:
            if with_dist or dist_rows:
                rows = modal_eval_quiet(modes, slice(0, k), t)
            else:
                td = _grid(t_dist, n)
                rows, rows_d = modal_eval_grids(modes, [(slice(0, k), t), (slice(2, 3), td)])
                dist_rows[:] = [td, rows_d]
        else:
            loop = loop_model(model, gains)
            sim = simulate(loop, tf, n, ("ref", "dist") if with_dist else ("ref",))
            nx = loop.a.shape[0]
            xs = sim[:nx, :, 0]
            e = loop.c_e @ xs + loop.d_e
            de = (loop.c_e @ loop.a) @ xs + float(loop.c_e @ loop.b_r)
            if with_dist:
                rows = np.stack([sim[0, :, 0], e, sim[0, :, 1], sim[1, :, 0], de, sim[1, :, 1]])
            else:
                rows = np.stack([sim[0, :, 0], e, sim[1, :, 0], de])
        _finite("step response", rows)
        return t, rows[:k], rows[k:]

    t, val, der = responses(t_ref, shared)
    y, dy = val[0], der[0]
    if stable:
        metrics = step_metrics(t, y, dy, y_final, exact_for(0, t_ref))
        if auto:
            # the pole-based estimate is checked against the response itself (once)
            ts = metrics.settling_time
            retry = None
            if math.isnan(ts) and t_ref < cap:
                retry = min(cap, 2.5 * t_ref)
            elif ts < 0.3 * t_ref:
                retry = max(1.5 * ts, 1e-3 * t_ref)
            if retry is not None:
                t_ref = min(retry, T_FINAL_MAX)
                if shared:
                    t_dist = t_ref
                t, val, der = responses(t_ref, shared)
                y, dy = val[0], der[0]
                metrics = step_metrics(t, y, dy, y_final, exact_for(0, t_ref))
        if math.isnan(metrics.settling_time):
            warnings.append(
                f"the step response has not settled within 2 % of its final value by "
                f"t = {t[-1]:.4g} s: the settling time is unknown (nan)"
                + (
                    f"; the oscillation needs {n} samples over at most {cap:.4g} s, "
                    "raise n_samples to see more"
                    if auto and t_ref >= cap
                    else ""
                )
            )
    else:
        metrics = _NAN_METRICS

    # -- voltage: the regular part of e_m; the impulse K_D at t = 0 is reported apart ------
    e, de = val[1], der[1]
    # sign = 1 if max(e) >= -min(e), from the sample extremes peak_of would look up again
    i_hi, i_lo = int(e.argmax()), int(e.argmin())
    sign = 1.0 if e.item(i_hi) >= -e.item(i_lo) else -1.0
    _, e_pk = peak_at(t, e, de, i_hi if sign > 0 else i_lo, sign, exact_for(1, t_ref))
    voltage = Voltage(t=t, e=e, impulse=gains.Kd, peak=abs(e_pk))

    # -- load disturbance ---------------------------------------------------------------
    if shared:
        td, yd, dyd = t, val[2], der[2]
    else:
        if dist_rows:
            td, rows_d = dist_rows
        else:
            td = _grid(t_dist, n)
            if modes is not None:
                rows_d = modal_eval_quiet(modes, slice(2, 3), td)
            else:
                rows_d = simulate(loop_model(model, gains), t_dist, n, ("dist",))[:2, :, 0]
        _finite("disturbance response", rows_d)
        yd, dyd = rows_d[0], rows_d[1]
    i_hi, i_lo = int(yd.argmax()), int(yd.argmin())
    sign = 1.0 if yd.item(i_hi) >= -yd.item(i_lo) else -1.0
    d_tpk, d_pk = peak_at(td, yd, dyd, i_hi if sign > 0 else i_lo, sign, exact_for(2, t_dist))
    disturbance = Disturbance(
        t=td,
        y=yd,
        unit=model.unit,
        steady_state_error=d_final,
        peak=abs(d_pk),
        peak_time=d_tpk,
    )

    return Analysis(
        gains=gains,
        full=model.full,
        poles=tuple(pole_list),
        zeros=tuple(zero_list),
        stable=stable,
        locus=locus,
        t=t,
        y=y,
        metrics=metrics,
        voltage=voltage,
        disturbance=disturbance,
        warnings=tuple(warnings),
    )
