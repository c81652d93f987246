"""``analyze()``: everything a student sees about one loop, as frozen data.

The loop is the unity-feedback configuration of Figure 176.3 (H = 1) with the controller
K(s) of :class:`Gains` and the plant of a :class:`Plant` (176.8) or a :class:`Motor`
(full third-order model with L, corrected 176.3). ``Analysis`` is pure data: the studio,
lessons, tests and benchmarks all read the same fields.

CONTRACT (other modules code against these names; add fields, never rename or remove):
see the dataclasses below.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .design import Gains
from .motor import Motor, Plant

__all__ = [
    "Analysis",
    "Asymptotes",
    "Disturbance",
    "Locus",
    "StepMetrics",
    "Voltage",
    "analyze",
]


@dataclass(frozen=True)
class Asymptotes:
    """Root-locus asymptotes of L(s) = k N(s)/D(s) for k -> inf."""

    centroid: float
    """Real-axis point where the asymptotes meet, (sum poles - sum zeros)/(n - m) [1/s]."""
    angles: tuple[float, ...]
    """Asymptote angles (2q + 1) pi / (n - m) [rad]."""


@dataclass(frozen=True)
class Locus:
    """Root locus of 1 + k K(s) G(s) = 0 over the loop-gain multiplier k >= 0.

    k = 1 is the current design. Branches are columns of ``roots``: row i holds the roots
    at ``gains[i]``, ordered so that each column is a continuous curve.
    """

    gains: np.ndarray
    """Loop-gain multipliers k, increasing, shape (n,) [-]; includes 0 and 1."""
    roots: np.ndarray
    """Closed-loop roots per gain, shape (n, n_branches), complex [1/s]."""
    open_loop_poles: tuple[complex, ...]
    """Poles of K(s)G(s) (branch start points) [1/s]."""
    open_loop_zeros: tuple[complex, ...]
    """Finite zeros of K(s)G(s) (branch end points) [1/s]."""
    asymptotes: Asymptotes | None
    """Asymptotes of the branches that go to infinity (None if there are none)."""
    breakaway: tuple[complex, ...]
    """Break-away / break-in points on the locus [1/s]."""
    crossings: tuple[tuple[float, float], ...]
    """(k, w): gain multiplier and frequency [rad/s] where a branch crosses the j-axis."""


@dataclass(frozen=True)
class StepMetrics:
    """Step-response figures (2 % of final value convention, as control.step_info)."""

    final_value: float
    """Final value of the response (DC gain of the closed loop) [-]."""
    overshoot: float
    """Overshoot as a fraction of the final value (0.05 = 5 %) [-]; nan if unstable."""
    peak: float
    """Peak value [-]."""
    peak_time: float
    """Time of the peak [s]."""
    settling_time: float
    """2 % settling time (last exit from +/- 2 % of the final value) [s]."""
    rise_time: float
    """10 % to 90 % rise time [s]."""
    steady_state_error: float
    """1 - final value for a unit step [-] (0 for a type-1 loop)."""


@dataclass(frozen=True)
class Voltage:
    """Motor command e_m(t) for a unit step of theta_d (176.11, E_m/Theta_d = K/(1+KG))."""

    t: np.ndarray
    """Time [s] (same grid as the step response)."""
    e: np.ndarray
    """Regular part of e_m(t) per radian of step [V/rad]."""
    impulse: float
    """Area of the Dirac impulse at t = 0 from the derivative term (K_D) [V s/rad]."""
    peak: float
    """max |e(t)| of the regular part [V/rad]."""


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
    """Final angle error per unit disturbance (nonzero for P/PD, 0 for PID) [rad per unit]."""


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


def analyze(system: Plant | Motor, gains: Gains, **options) -> Analysis:
    """Analyse the unity-feedback loop of ``system`` under ``gains``."""
    raise NotImplementedError("analysis engine: being written")
