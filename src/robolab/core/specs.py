"""Time-domain specifications and the target second-order system (176.12-176.17).

The printed 176.15 and 176.16 write ``ln(2M)`` for ``ln^2 M`` and drop a minus sign
(errata rows 176.15, 176.16); the corrected forms are

    zeta_d = -ln M / sqrt(pi^2 + ln^2 M)
    w_nd   = -4 sqrt(pi^2 + ln^2 M) / (t_s ln M)  =  4 / (zeta_d t_s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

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

    # zeta and wn are read ~17 times each per studio frame (design, target lines, locus
    # region, readouts): computed once per Spec, with the same expressions.
    @cached_property
    def zeta(self) -> float:
        """Desired damping ratio zeta_d = -ln M / sqrt(pi^2 + ln^2 M) (corrected 176.15)."""
        lnm = math.log(self.overshoot)
        return -lnm / math.sqrt(math.pi**2 + lnm**2)

    @cached_property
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
        M = 5 % the target really settles at 1.034 s for a 1 s spec. Memoised per
        (zeta_d, w_nd) (:func:`_spec_settling_time`): the studio reads it on every frame.
        """
        return _spec_settling_time(self.zeta, self.wn)


def ideal_step(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    """Unit-step response r_1(t) of w_n^2/(s^2 + 2 zeta w_n s + w_n^2) for 0 < zeta < 1 (176.39).

    176.39 reads 1 - e^(-zeta w_n t) [zeta/sqrt(1 - zeta^2) sin(w_d t) + cos(w_d t)] with
    w_d = w_n sqrt(1 - zeta^2) (176.41). With cos(phi) = zeta and sin(phi) = sqrt(1 - zeta^2),
    the bracket is sin(w_d t + phi)/sqrt(1 - zeta^2), so it is evaluated as

        r_1(t) = 1 - e^(-zeta w_n t) sin(w_d t + phi) / sqrt(1 - zeta^2),  phi = acos(zeta)

    (one sine per sample instead of a sine and a cosine; equal to the printed form to
    rounding, checked in the tests).
    """
    t = np.asarray(t, dtype=float)
    s = math.sqrt(1.0 - zeta * zeta)
    wd = wn * s  # 176.41
    phi = math.atan2(s, zeta)
    # in place: two temporaries for the whole evaluation (the studio plots it every frame)
    x = np.empty_like(t)
    e = np.empty_like(t)
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        np.multiply(t, wd, out=x)
        x += phi
        np.sin(x, out=x)
        np.multiply(t, -zeta * wn, out=e)
        np.exp(e, out=e)
        x *= e
        x *= -1.0 / s
        x += 1.0
    return x if x.ndim else x[()]


def ideal_settling_time(zeta: float, wn: float, band: float = 0.02) -> float:
    """Last time the 176.39 response leaves the +/- ``band`` tube around 1 [s] (0 < zeta < 1).

    Memoised per (zeta, wn, band) (:func:`_settling_time`, the computation itself).
    """
    # floats in range pass check_number unchanged (read on every studio frame)
    if (
        type(zeta) is float
        and 0.0 < zeta < 1.0
        and type(wn) is float
        and 0.0 < wn <= 1e9
        and type(band) is float
        and 0.0 < band < 1.0
    ):
        return _settling_time(zeta, wn, band)
    z = check_number("zeta", zeta, low=0, high=1, high_open=True)
    w = check_number("wn", wn, unit="rad/s", high=1e9)
    b = check_number("band", band, high=1, high_open=True)
    return _settling_time(z, w, b)


@lru_cache(maxsize=256)
def _spec_settling_time(zeta: float, wn: float) -> float:
    """:func:`ideal_settling_time` of a Spec's (zeta_d, w_nd), memoised (Spec is frozen, so its
    target system depends on these two floats only)."""
    return ideal_settling_time(zeta, wn)


@lru_cache(maxsize=256)
def _settling_time(z: float, w: float, band: float) -> float:
    """The 2 % (``band``) settling time of 176.39, bracketed in closed form.

    |r_1(t) - 1| = e^(-zeta w_n t) |sin(w_d t + phi)| / sqrt(1 - zeta^2) (see
    :func:`ideal_step`). r_1 is extremal where its derivative, the impulse response
    w_n e^(-zeta w_n t) sin(w_d t) / sqrt(1 - zeta^2), vanishes: at t_j = j pi / w_d, where
    |r_1 - 1| = M^j with M = exp(-zeta pi / sqrt(1 - zeta^2)) the overshoot (176.13; j = 0 is
    the start, |r_1 - 1| = 1). So the last extremum outside the band is the largest j with
    M^j >= band, j* = floor(ln band / ln M), and the response enters the band for good
    between t_j* and the next zero of r_1 - 1, t_0 = ((j* + 1) pi - phi) / w_d, where
    |r_1 - 1| falls monotonically: one bracketed root (Brent), no sampling. (It was a
    4001-sample scan of [0, t_env], which missed the last exit once a lightly damped
    response oscillated more than ~1000 times before settling.)
    """
    s = math.sqrt(1.0 - z * z)
    wd = w * s  # 176.41
    sigma = z * w
    phi = math.atan2(s, z)
    exp, sin = math.exp, math.sin

    def f(tt: float) -> float:
        return abs(exp(-sigma * tt) * sin(wd * tt + phi)) / s - band

    j = math.floor(math.log(band) * s / (-z * math.pi))
    # the floor of a rounded quotient can be off by one: check it on the response itself
    while j > 0 and f(j * math.pi / wd) < 0.0:
        j -= 1
    while f((j + 1) * math.pi / wd) >= 0.0:
        j += 1
    lo = j * math.pi / wd
    hi = ((j + 1) * math.pi - phi) / wd
    if f(lo) <= 0.0:
        return lo
    # to full precision (relative 4 eps, brentq's floor; xtol ~0 so that a fast target, w_n
    # up to 1e9 rad/s, settling in nanoseconds, gets the same relative accuracy)
    return float(brentq(f, lo, hi, xtol=1e-300, rtol=_RTOL))


_RTOL = 4.0 * float(np.finfo(float).eps)
