"""Time-domain specifications and the target second-order system (176.12-176.17).

The printed 176.15 and 176.16 write ``ln(2M)`` for ``ln^2 M`` and drop a minus sign
(errata rows 176.15, 176.16); the corrected forms are

    zeta_d = -ln M / sqrt(pi^2 + ln^2 M)
    w_nd   = -4 sqrt(pi^2 + ln^2 M) / (t_s ln M)  =  4 / (zeta_d t_s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import check_number

__all__ = ["Spec", "ideal_settling_time", "ideal_step"]


@dataclass(frozen=True)
class Spec:
    """Desired closed-loop behaviour: maximum overshoot and 2 % settling time (176.13-176.14).

    ``overshoot`` is a fraction (0.05 for 5 %), not a percent (errata row 176.13).
    """

    overshoot: float
    """Maximum overshoot M_pd as a fraction of the final value, in (0, 1) [-]."""
    settling_time: float
    """2 % settling time t_sd [s], read as t_s = 4/(zeta_d w_nd) (176.14)."""

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "overshoot",
            check_number("overshoot", self.overshoot, low=0, high=1, high_open=True),
        )
        object.__setattr__(
            self,
            "settling_time",
            check_number("settling_time", self.settling_time, unit="s", high=1e6),
        )

    @classmethod
    def from_zeta_wn(cls, zeta: float, wn: float) -> Spec:
        """The spec whose target system has damping ``zeta`` in (0, 1) and ``wn`` [rad/s].

        Inverse of :attr:`zeta` / :attr:`wn`: M = exp(-zeta pi / sqrt(1 - zeta^2)) (176.13)
        and t_s = 4 / (zeta w_n) (176.14).
        """
        z = check_number("zeta", zeta, low=0, high=1, high_open=True)
        w = check_number("wn", wn, unit="rad/s", high=1e9)
        overshoot = math.exp(-z * math.pi / math.sqrt(1.0 - z * z))
        return cls(overshoot=overshoot, settling_time=4.0 / (z * w))

    @property
    def zeta(self) -> float:
        """Desired damping ratio zeta_d = -ln M / sqrt(pi^2 + ln^2 M) (corrected 176.15)."""
        lnm = math.log(self.overshoot)
        return -lnm / math.sqrt(math.pi**2 + lnm**2)

    @property
    def wn(self) -> float:
        """Natural frequency w_nd = -4 sqrt(pi^2 + ln^2 M)/(t_s ln M) [rad/s] (corrected 176.16)."""
        lnm = math.log(self.overshoot)
        return -4.0 * math.sqrt(math.pi**2 + lnm**2) / (self.settling_time * lnm)

    @property
    def sigma(self) -> float:
        """Decay rate zeta_d w_nd = 4 / t_s of the target poles [1/s] (176.14)."""
        return self.zeta * self.wn

    @property
    def wd(self) -> float:
        """Damped natural frequency w_d = w_nd sqrt(1 - zeta_d^2) [rad/s] (176.41)."""
        return self.wn * math.sqrt(1.0 - self.zeta**2)

    @property
    def poles(self) -> tuple[complex, complex]:
        """Target closed-loop poles -zeta_d w_nd +/- j w_d, roots of 176.17 [1/s]."""
        return (complex(-self.sigma, self.wd), complex(-self.sigma, -self.wd))

    @property
    def characteristic(self) -> tuple[float, float, float]:
        """Coefficients of s^2 + 2 zeta_d w_nd s + w_nd^2 (176.17), highest power first."""
        return (1.0, 2.0 * self.zeta * self.wn, self.wn**2)

    @property
    def true_settling_time(self) -> float:
        """Exact 2 % settling time of the target system 176.12 [s].

        The chapter calls 4/(zeta w_n) "conservative"; it is not (errata row 176.14): for
        M = 5 % the target really settles at 1.034 s for a 1 s spec.
        """
        return ideal_settling_time(self.zeta, self.wn)


def ideal_step(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    """Unit-step response r_1(t) of w_n^2/(s^2 + 2 zeta w_n s + w_n^2) for 0 < zeta < 1 (176.39)."""
    t = np.asarray(t, dtype=float)
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    k = zeta / math.sqrt(1.0 - zeta * zeta)
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        return 1.0 - np.exp(-zeta * wn * t) * (k * np.sin(wd * t) + np.cos(wd * t))


def ideal_settling_time(zeta: float, wn: float, band: float = 0.02) -> float:
    """Last time the 176.39 response leaves the +/- ``band`` tube around 1 [s] (0 < zeta < 1)."""
    z = check_number("zeta", zeta, low=0, high=1, high_open=True)
    w = check_number("wn", wn, unit="rad/s", high=1e9)
    # The envelope exp(-zeta w t)/sqrt(1-zeta^2) bounds |r_1 - 1|: past t_env it is inside.
    t_env = -math.log(band * math.sqrt(1.0 - z * z)) / (z * w)
    t = np.linspace(0.0, t_env, 4001)
    outside = np.nonzero(np.abs(ideal_step(z, w, t) - 1.0) >= band)[0]
    i = int(outside[-1])
    if i + 1 >= t.size:
        return float(t_env)

    def f(tt: float) -> float:
        return float(abs(ideal_step(z, w, np.array([tt]))[0] - 1.0) - band)

    return float(brentq(f, t[i], t[i + 1], xtol=1e-14, rtol=1e-12))
