"""The joint loop with a saturating amplifier: e_m clipped to +/- v_max (section 176.4).

The chapter ignores saturation ("The effect of saturation is ignored in the following
examples", after 176.10); this module shows what it does. The loop is that of
:mod:`.response` (same plant states, same PID law on the error e = theta_d - theta), with
the amplifier output clipped:

    e_m = clip(K_p e - K_D w + K_I z, -v_max, v_max),    z' = e  (or 0, see anti-windup)

Between switching instants every mode is linear with constant inputs, so each sampling
interval is advanced exactly by the matrix exponential of that mode (stiff-safe: the CTMS
motor's 1.45e6 1/s electrical pole needs no tiny steps). The mode is chosen at the start of
each interval from the unclipped command (a switching instant is located to within one
interval).

Modes: linear (|command| <= v_max); saturated at +v_max or -v_max with the integrator
running; with ``anti_windup=True`` (clamping, conditional integration) the integrator is
held while saturated and the error would drive the command further into the limit.

The derivative kick: the derivative acts on the error, so a step of theta_d asks for a
Dirac impulse of area K_D theta_step at t = 0 (Voltage.impulse of the linear analysis): the
amplifier saturates at t = 0 immediately. Three models of what the amplifier delivers:

- ``kick="sampled"`` (default): a digital controller sees the step within one sample
  ``sample_time``, so its derivative term asks for K_D theta_step / sample_time volts for one
  sample; clipped, the amplifier gives sign(K_D theta_step) v_max for
  min(|K_D theta_step| / v_max, sample_time) seconds. This is what a real drive does, and it
  tends to the linear response (impulse included) as v_max grows.
- ``kick="area"``: the whole area, sign v_max for |K_D theta_step| / v_max seconds (the limit
  of the sampled model for a slow controller; exaggerates at small v_max).
- ``kick="drop"``: an ideal clipped impulse delivers nothing (derivative on the measurement).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import ParameterError, SimulationError, check_number
from .design import Gains
from .locus import roots
from .motor import Motor, Plant
from .response import (
    SETTLING_BAND,
    T_FINAL_MAX,
    choose_t_final,
    expm,
    grid_modes,
    loop_polys,
    modal_coefficients,
    plant_model,
)

__all__ = ["SaturatedResponse", "simulate_saturated"]

V_MAX_LIMIT = 1e12
"""Largest amplifier limit accepted [V] (large enough to stand for 'no saturation')."""

STEP_LIMIT = 1e6
"""Largest step amplitude accepted [rad]."""


_DIVERGED = 1e9  # |theta| beyond this many step amplitudes (plus 1 rad) counts as divergence


@dataclass(frozen=True)
class SaturatedResponse:
    """Step response of the loop with the amplifier clipped to +/- v_max."""

    t: np.ndarray
    """Time [s]."""
    theta: np.ndarray
    """Angle theta(t) for the step of theta_d [rad]."""
    e_m: np.ndarray
    """Motor voltage the amplifier delivers at each sample, within +/- v_max [V]."""
    saturated: np.ndarray
    """True where the amplifier is at its limit (the derivative kick included) [-]."""
    v_max: float
    """Amplifier limit [V]."""
    theta_step: float
    """Step amplitude of theta_d [rad]."""
    anti_windup: bool
    """Whether the integrator was clamped while saturated."""
    kick: str
    """How the derivative kick was delivered: "area" or "drop"."""
    kick_duration: float
    """Time the amplifier spent delivering the kick at its limit [s] (0 for "drop")."""
    warnings: tuple[str, ...] = ()
    """Things to show the student."""


def _check_grid(t: object) -> np.ndarray:
    try:
        arr = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("t must be an array of times [s]", "t") from None
    if arr.ndim != 1 or arr.size < 2:
        raise ParameterError(
            f"t must be a 1-D array of at least 2 times (got shape {arr.shape})", "t"
        )
    if not np.isfinite(arr).all():
        raise ParameterError("t must be finite", "t")
    h = np.diff(arr)
    if arr[0] != 0.0 or not (h > 0).all():
        raise ParameterError("t must start at 0 and increase", "t")
    if float(np.ptp(h)) > 1e-9 * float(h.mean()) * 1e3:
        raise ParameterError("t must be evenly spaced", "t")
    return arr


def simulate_saturated(
    system: Plant | Motor,
    gains: Gains,
    *,
    v_max: float,
    step: float = 1.0,
    t: np.ndarray | None = None,
    t_final: float | None = None,
    n_samples: int = 1000,
    anti_windup: bool = False,
    full: bool = True,
    kick: Literal["sampled", "area", "drop"] = "sampled",
    sample_time: float = 1e-3,
) -> SaturatedResponse:
    """Step of ``step`` [rad] through the loop with the amplifier clipped to +/- ``v_max`` [V].

    ``t``: an evenly spaced grid from 0 (e.g. ``Analysis.t``); otherwise ``n_samples``
    points to ``t_final`` (None: the linear loop's grid stretched by the time the motor
    needs to cover the step at full speed, |step| / (K_m v_max)). ``full`` picks a Motor's
    full model (as in :func:`~robolab.core.analysis.analyze`). ``kick`` and ``sample_time``
    [s] choose how the derivative kick is delivered (module docstring). Raises
    :class:`ParameterError` for bad options and :class:`SimulationError` if the simulation
    diverges.
    """
    if not isinstance(gains, Gains):
        raise ParameterError(f"gains must be a Gains (got {type(gains).__name__})", "gains")
    if not isinstance(system, Plant | Motor):
        raise ParameterError(
            f"system must be a Plant or a Motor (got {type(system).__name__})", "system"
        )
    v_max = check_number("v_max", v_max, unit="V", high=V_MAX_LIMIT)
    step = check_number("step", step, unit="rad", low=-STEP_LIMIT, high=STEP_LIMIT, low_open=False)
    if not isinstance(anti_windup, bool):
        raise ParameterError(
            f"anti_windup must be True or False (got {anti_windup!r})", "anti_windup"
        )
    if not isinstance(full, bool):
        raise ParameterError(f"full must be True or False (got {full!r})", "full")
    if kick not in ("sampled", "area", "drop"):
        raise ParameterError(f"kick must be 'sampled', 'area' or 'drop' (got {kick!r})", "kick")
    sample_time = check_number("sample_time", sample_time, unit="s", high=1.0)

    model = plant_model(system, full)
    t_final_given = t_final
    if t is not None:
        grid = _check_grid(t)
    else:
        if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer):
            raise ParameterError(
                f"n_samples must be an integer in [10, 100000] (got {n_samples!r})", "n_samples"
            )
        if not 10 <= int(n_samples) <= 100_000:
            raise ParameterError(
                f"n_samples must be an integer in [10, 100000] (got {int(n_samples)})",
                "n_samples",
            )
        if t_final is None:
            num, _, char, _ = loop_polys(model, gains)
            poles = roots(char)
            modes = modal_coefficients(poles, char, [num])
            grid_poles, amps = grid_modes(modes, poles, char, [0], [num])
            (t_lin,), _ = choose_t_final(grid_poles, amps, [1.0], int(n_samples))
            km = system.K_m if isinstance(system, Plant) else system.plant().K_m
            t_final = min(t_lin + 1.5 * abs(step) / (km * v_max), T_FINAL_MAX)
        t_final = check_number("t_final", t_final, unit="s", high=T_FINAL_MAX)
        grid = np.linspace(0.0, t_final, int(n_samples))

    kp, kd, ki = gains.Kp, gains.Kd, gains.Ki
    a_p, b_u = model.a, model.b_u
    n_p = a_p.shape[0]
    pid = gains.controller == "PID"
    nx = n_p + (1 if pid else 0)
    # command row: u = c_u . x + kp * step   (x = plant states, then z)
    c_u = np.zeros(nx)
    c_u[0], c_u[1] = -kp, -kd
    if pid:
        c_u[n_p] = ki

    def mode_matrix(mode: int, hold: bool) -> np.ndarray:
        """Continuous augmented matrix [[A, c], [0, 0]] of a mode (0 linear, +1/-1 saturated)."""
        big = np.zeros((nx + 1, nx + 1))
        big[:n_p, :n_p] = a_p
        if mode == 0:
            big[:n_p, :nx] += np.outer(b_u, c_u)  # e_m = c_u x + K_p theta_step
            big[:n_p, nx] = b_u * (kp * step)
        else:
            big[:n_p, nx] = b_u * (mode * v_max)
        if pid and not hold:
            big[n_p, 0] = -1.0
            big[n_p, nx] = step
        return big

    def choose(xv: np.ndarray) -> tuple[int, bool, float]:
        u = float(c_u @ xv[:nx]) + kp * step
        if u > v_max:
            mode, out = 1, v_max
        elif u < -v_max:
            mode, out = -1, -v_max
        else:
            return 0, False, u
        # clamping: hold the integrator when the error pushes further into the limit
        hold = anti_windup and pid and (step - float(xv[0])) * mode > 0.0
        return mode, hold, out

    kick_area = kd * step
    tau = abs(kick_area) / v_max if (kick != "drop" and kick_area != 0.0) else 0.0
    if kick == "sampled":
        tau = min(tau, sample_time)
    kick_sign = 1.0 if kick_area > 0 else -1.0
    warnings: list[str] = []
    if kick == "drop" and kick_area != 0.0:
        warnings.append(
            f"the derivative kick (an impulse of {kick_area:.4g} V s) is clipped away entirely"
        )
    elif kick == "sampled" and tau > 0.0 and tau >= sample_time:
        warnings.append(
            f"the derivative kick asks for {abs(kick_area) / sample_time:.4g} V during the first "
            f"{sample_time:.3g} s controller sample; the amplifier delivers {v_max:.4g} V of it "
            f"({v_max * tau:.3g} of {abs(kick_area):.4g} V s)"
        )
    elif tau > 0.0:
        warnings.append(
            f"the derivative kick ({kick_area:.4g} V s) saturates the amplifier at t = 0 for "
            f"{tau:.4g} s"
        )
    limit = _DIVERGED * (abs(step) + 1.0)

    def run(grid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = grid.size
        h0 = float(grid[1] - grid[0])
        cache: dict[tuple[int, bool], np.ndarray] = {}

        def phi(mode: int, hold: bool, h: float) -> np.ndarray:
            if abs(h - h0) <= 1e-12 * h0:
                m = cache.get((mode, hold))
                if m is None:
                    m = cache.setdefault((mode, hold), expm(mode_matrix(mode, hold) * h0))
                return m
            return expm(mode_matrix(mode, hold) * h)

        x = np.zeros(nx + 1)
        x[nx] = 1.0
        theta = np.empty(n)
        e_m = np.empty(n)
        sat = np.zeros(n, dtype=bool)
        for k in range(n):
            tk = float(grid[k])
            in_kick = tau > 0.0 and tk < tau
            if in_kick:
                mode, out = int(kick_sign), kick_sign * v_max
                hold = anti_windup and pid and (step - float(x[0])) * mode > 0.0
            else:
                mode, hold, out = choose(x)
            theta[k] = x[0]
            e_m[k] = out
            sat[k] = mode != 0
            if k == n - 1:
                break
            t_next = float(grid[k + 1])
            if in_kick and t_next > tau:
                # split the interval at the end of the kick
                x = phi(mode, hold, tau - tk) @ x
                mode2, hold2, _ = choose(x)
                x = phi(mode2, hold2, t_next - tau) @ x
            else:
                x = phi(mode, hold, t_next - tk) @ x
            if not (np.isfinite(x).all() and abs(x[0]) <= limit):
                raise SimulationError(
                    f"the saturated simulation diverged at t = {t_next:.4g} s "
                    f"(theta = {x[0]:.4g} rad): the loop is unstable even with the "
                    "amplifier limit"
                )
        return theta, e_m, sat

    theta, e_m, sat = run(grid)
    if t is None and t_final_given is None:
        # the default grid grows until the response has settled (2 % band, amplifier out of
        # its limit) over the last fifth of the plot, for at most 6 doublings
        band = SETTLING_BAND * abs(step)
        tail = slice(int(0.8 * grid.size), None)

        def settled() -> bool:
            return step == 0.0 or (
                bool(np.abs(theta[tail] - step).max() < band) and not sat[tail].any()
            )

        for _ in range(6):
            if settled() or grid[-1] >= T_FINAL_MAX:
                break
            grid = np.linspace(0.0, min(2.0 * float(grid[-1]), T_FINAL_MAX), grid.size)
            theta, e_m, sat = run(grid)
        if not settled():
            warnings.append(f"the saturated response has not settled by t = {grid[-1]:.4g} s")

    return SaturatedResponse(
        t=grid,
        theta=theta,
        e_m=e_m,
        saturated=sat,
        v_max=v_max,
        theta_step=step,
        anti_windup=anti_windup,
        kick=kick,
        kick_duration=tau,
        warnings=tuple(warnings),
    )
