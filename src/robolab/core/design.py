"""Pole-placement design of P, PD and PID joint controllers (176.18-176.48).

Each design equates the closed-loop characteristic polynomial of the plant 176.8 under
unity feedback with the target 176.17 (times ``s + d`` for PID, 176.48):

- P   (176.22-176.23): K_p = w_nd^2 T_m / K_m, and zeta is then fixed at 1/(2 w_nd T_m).
- PD  (176.32, corrected 176.33): K_p = w_nd^2 T_m / K_m, K_D = (2 zeta_d w_nd T_m - 1)/K_m.
- PID (errata "Closed-form PID gains"):
      K_P = T_m (w_nd^2 + 2 zeta_d w_nd d) / K_m
      K_D = [T_m (2 zeta_d w_nd + d) - 1] / K_m
      K_I = T_m w_nd^2 d / K_m
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..errors import DesignError, check_number
from .motor import Motor, Plant
from .specs import Spec

__all__ = ["CONTROLLERS", "Gains", "design"]

CONTROLLERS = ("P", "PD", "PID")
"""Controller structures the single-joint designer knows, in teaching order."""

ZERO_RULE = 3.0
"""Dominant-pole rule: zeros and extra poles should lie this many times further left."""

_GAIN_LIMIT = 1e12


def _controller_name(controller: str) -> str:
    name = str(controller).strip().upper()
    if name not in CONTROLLERS:
        raise DesignError(f"controller must be one of 'P', 'PD', 'PID' (got {controller!r})")
    return name


@dataclass(frozen=True)
class Gains:
    """Controller gains K(s) = K_p + K_D s (+ K_I / s), 176.18, 176.28, 176.45.

    Built by hand (manual sliders) or by :func:`design`, which also fills in the diagnostics.
    """

    Kp: float
    """Proportional gain [V/rad]."""
    Kd: float = 0.0
    """Derivative gain [V s/rad]."""
    Ki: float = 0.0
    """Integral gain [V/(rad s)]."""
    controller: str | None = None
    """"P", "PD" or "PID"; derived from which gains are nonzero when not given."""
    zeta_reached: float | None = None
    """Damping ratio the design actually reaches, where it differs from the spec (P, 176.23)."""
    feasible: bool = True
    """False when the design needs a negative gain (e.g. 2 zeta_d w_nd T_m < 1)."""
    reason: str = ""
    """Why the design is infeasible (empty when feasible)."""
    warnings: tuple[str, ...] = ()
    """Things a student should know about the design (zeros too close, spec unreachable)."""
    extra_pole: float | None = None
    """The extra target pole d of a PID design, placed at s = -d [1/s] (176.48)."""
    target_poles: tuple[complex, ...] = field(default=())
    """Closed-loop poles the design aims at [1/s]."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("Kp", "Kd", "Ki"):
            value = getattr(self, name)
            # check_number's own result for a float in range is the float itself (the design
            # builds a Gains or two on every slider event)
            if type(value) is float and -_GAIN_LIMIT <= value <= _GAIN_LIMIT:
                continue
            set_(
                self,
                name,
                check_number(name, value, low=-_GAIN_LIMIT, low_open=False, high=_GAIN_LIMIT),
            )
        if self.controller is None:
            name = "PID" if self.Ki != 0.0 else ("PD" if self.Kd != 0.0 else "P")
        else:
            name = _controller_name(self.controller)
            if name == "P" and (self.Kd != 0.0 or self.Ki != 0.0):
                raise DesignError("a P controller has Kd = Ki = 0")
            if name == "PD" and self.Ki != 0.0:
                raise DesignError("a PD controller has Ki = 0")
        set_(self, "controller", name)
        set_(self, "warnings", tuple(self.warnings))
        set_(self, "target_poles", tuple(map(complex, self.target_poles)))

    @property
    def num(self) -> np.ndarray:
        """Numerator of K(s), highest power first: K_D s^2 + K_P s + K_I (PID) or K_D s + K_p."""
        if self.controller == "PID":
            return np.array([self.Kd, self.Kp, self.Ki])
        return np.array([self.Kd, self.Kp])

    @property
    def den(self) -> np.ndarray:
        """Denominator of K(s): s for PID (176.45), 1 otherwise."""
        return np.array([1.0, 0.0]) if self.controller == "PID" else np.array([1.0])

    @functools.cached_property
    def zeros(self) -> tuple[complex, ...]:
        """Zeros of K(s), which are the closed-loop zeros under unity feedback (176.30, 176.46).

        Computed once per Gains (the design, its warnings and the readout all ask)."""
        # self.num's coefficients as Python floats (the same divisions as the array's; the
        # gains are finite, so max() finds np.max's maximum)
        cs = (self.Kd, self.Kp, self.Ki) if self.controller == "PID" else (self.Kd, self.Kp)
        scale = max(map(abs, cs))
        if scale == 0.0:
            return ()
        num = [c / scale for c in cs]
        # Leading coefficients below 1e-300 of the largest (a denormal K_D, say) are zeros at
        # infinity: dropping them keeps np.roots' companion matrix finite.
        while len(num) > 1 and abs(num[0]) < 1e-300:
            del num[0]
        if len(num) <= 1:
            return ()
        # Degree 1 or 2: the closed forms of the locus module (np.roots' companion matrix and
        # eigenvalue call cost 60 us of a 1 ms studio frame; the oracle tests compare both).
        from .locus import rootlist

        return tuple(rootlist(tuple(num)))

    def tf(self):
        """``control.TransferFunction`` of K(s)."""
        import control

        return control.tf(list(self.num), list(self.den))


def _zero_warnings(gains_zeros: tuple[complex, ...], sigma: float) -> list[str]:
    out = []
    for z in gains_zeros:
        ratio = -z.real / sigma
        if ratio < ZERO_RULE:
            where = f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g} {z.imag:+.4g}j"
            out.append(
                f"zero at {where} is only {ratio:.2f}x as far left as the dominant poles "
                f"(Re = {-sigma:.4g}); the {ZERO_RULE:g}x rule fails, so expect more overshoot "
                "than the spec"
            )
            break  # one warning per controller is enough to read
    return out


def design(
    plant: Plant | Motor,
    spec: Spec,
    controller: str,
    extra_pole: float | None = None,
    *,
    p_match: Literal["wn", "zeta"] = "wn",
) -> Gains:
    """Pole-placement gains for ``controller`` ("P", "PD" or "PID") meeting ``spec``.

    ``plant`` is a :class:`Plant` or a :class:`Motor` (its reduced plant is used: the
    chapter designs on 176.8). ``extra_pole`` is the PID's third target pole d [1/s],
    default 5 zeta_d w_nd. For P, ``p_match="wn"`` follows the chapter (176.22: match w_nd,
    zeta follows from 176.23); ``p_match="zeta"`` picks K_p = 1/(4 zeta_d^2 K_m T_m) to meet
    the overshoot instead.
    """
    name = _controller_name(controller)
    if isinstance(plant, Motor):
        plant = plant.plant()
    if not isinstance(plant, Plant):
        raise DesignError(f"plant must be a Plant or a Motor (got {type(plant).__name__})")
    if not isinstance(spec, Spec):
        raise DesignError(f"spec must be a Spec (got {type(spec).__name__})")
    try:
        return _design(plant, spec, name, extra_pole, p_match)
    except OverflowError:
        raise DesignError(
            "the design overflows: the plant or spec is too extreme for pole placement "
            f"(K_m = {plant.K_m:.3g}, T_m = {plant.T_m:.3g}, w_nd = {spec.wn:.3g})"
        ) from None


def _check_gains(plant: Plant, **gains: float) -> None:
    """Raise DesignError when a designed gain is beyond what :class:`Gains` accepts."""
    for name, value in gains.items():
        if not (abs(value) <= _GAIN_LIMIT):
            raise DesignError(
                f"the design needs {name} = {value:.3g}, beyond +/-{_GAIN_LIMIT:.0e}: the plant "
                f"(K_m = {plant.K_m:.3g}, T_m = {plant.T_m:.3g}) or the spec is too extreme"
            )


def _design(plant: Plant, spec: Spec, name: str, extra_pole: float | None, p_match: str) -> Gains:
    Km, Tm = plant.K_m, plant.T_m
    zeta, wn, sigma = spec.zeta, spec.wn, spec.sigma
    warnings: list[str] = []

    if name == "P":
        if p_match == "wn":
            Kp = wn**2 * Tm / Km  # 176.22
            wn_reached = wn
        elif p_match == "zeta":
            Kp = 1.0 / (4.0 * zeta**2 * Km * Tm)  # 176.22 with w = 1/(2 zeta T_m) from 176.23
            wn_reached = 1.0 / (2.0 * zeta * Tm)
        else:
            raise DesignError(f"p_match must be 'wn' or 'zeta' (got {p_match!r})")
        _check_gains(plant, K_p=Kp)
        zeta_reached = 1.0 / (2.0 * wn_reached * Tm)  # 176.23
        sigma_reached = 1.0 / (2.0 * Tm)
        disc = complex(sigma_reached**2 - wn_reached**2) ** 0.5
        poles: tuple[complex, ...] = (-sigma_reached + disc, -sigma_reached - disc)
        if sigma_reached < sigma * (1 - 1e-9):
            warnings.append(
                f"P control fixes zeta w_n = 1/(2 T_m) = {sigma_reached:.4g} 1/s; the spec needs "
                f"{sigma:.4g} 1/s, so a {spec.settling_time:.4g} s settling time is unreachable "
                f"(about {4.0 / sigma_reached:.4g} s)"
            )
        if zeta_reached < zeta * (1 - 1e-9):
            warnings.append(
                f"damping reached is zeta = {zeta_reached:.4g} < zeta_d = {zeta:.4g} (176.23): "
                "more overshoot than the spec"
            )
        return Gains(
            Kp,
            controller="P",
            zeta_reached=zeta_reached,
            warnings=tuple(warnings),
            target_poles=poles,
        )

    if name == "PD":
        if extra_pole is not None:
            raise DesignError("extra_pole is only used by a PID design")
        Kp = wn**2 * Tm / Km  # 176.32
        Kd = (2.0 * zeta * wn * Tm - 1.0) / Km  # corrected 176.33
        _check_gains(plant, K_p=Kp, K_D=Kd)
        feasible, reason = True, ""
        if Kd < 0:
            feasible = False
            reason = (
                f"K_D = {Kd:.4g} < 0: the spec asks for 2 zeta_d w_nd T_m = "
                f"{2 * zeta * wn * Tm:.4g} < 1, i.e. less damping than the motor has open-loop; "
                "relax the spec or use P control"
            )
        gains = Gains(
            Kp, Kd, controller="PD", feasible=feasible, reason=reason, target_poles=spec.poles
        )
        if feasible:
            warnings += _zero_warnings(gains.zeros, sigma)
        return _with_warnings(gains, warnings)

    # PID
    if extra_pole is None:
        d = 5.0 * sigma
    else:
        d = check_number("extra_pole", extra_pole, unit="1/s", high=1e9)
    Kp = Tm * (wn**2 + 2.0 * zeta * wn * d) / Km
    Kd = (Tm * (2.0 * zeta * wn + d) - 1.0) / Km
    Ki = Tm * wn**2 * d / Km
    _check_gains(plant, K_P=Kp, K_D=Kd, K_I=Ki)
    feasible, reason = True, ""
    if Kd < 0:
        feasible = False
        reason = (
            f"K_D = {Kd:.4g} < 0: T_m (2 zeta_d w_nd + d) = {Tm * (2 * zeta * wn + d):.4g} < 1; "
            "move the extra pole d further left or relax the spec"
        )
    poles = (*spec.poles, complex(-d, 0.0))
    gains = Gains(
        Kp,
        Kd,
        Ki,
        controller="PID",
        feasible=feasible,
        reason=reason,
        extra_pole=d,
        target_poles=poles,
    )
    if feasible:
        if d < ZERO_RULE * sigma:
            warnings.append(
                f"extra pole at -{d:.4g} is only {d / sigma:.2f}x as far left as the dominant "
                f"poles; the {ZERO_RULE:g}x rule fails, so it slows the response"
            )
        zs = gains.zeros
        if any(abs(z.imag) > 0 for z in zs):
            warnings.append(
                "the PID zeros are complex (K_P^2 < 4 K_D K_I), not on the real axis as the "
                "chapter's text says"
            )
        warnings += _zero_warnings(zs, sigma)
    return _with_warnings(gains, warnings)


def _with_warnings(gains: Gains, warnings: list[str]) -> Gains:
    """``replace(gains, warnings=...)``, written out (replace() inspects the fields on every
    call), keeping the zeros already computed (they do not depend on the warnings)."""
    if not warnings:
        return gains
    new = Gains(
        gains.Kp,
        gains.Kd,
        gains.Ki,
        gains.controller,
        gains.zeta_reached,
        gains.feasible,
        gains.reason,
        tuple(warnings),
        gains.extra_pole,
        gains.target_poles,
    )
    zeros = gains.__dict__.get("zeros")
    if zeros is not None:
        new.__dict__["zeros"] = zeros  # the cached_property's own slot
    return new
