"""The single-joint DC-motor model of handbook section 176.3, with its errata fixed.

Physics (errata, "Physics used"): armature ``L di/dt + R i + K_b w = e_m`` and mechanics
``J dw/dt + B w = K_t i``, where ``w`` is the motor-shaft speed and ``J`` the inertia referred
to the motor shaft (176.1). The printed 176.2-176.6 drop a factor 1/(JL) and replace
``K_t K_b`` by ``K_t^2/(JL)``; here the corrected forms are used throughout.

Angles and speeds are those of the motor shaft; the link turns ``r`` times as fast
(``r`` = link speed / motor speed, so ``r < 1`` for a reduction gear).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, check_number

__all__ = ["Motor", "Plant"]

_BIG = 1e9  # generous upper bound on any motor constant: keeps arithmetic finite


def _poly_tf(num: np.ndarray, den: np.ndarray):  # -> control.TransferFunction
    # Imported lazily: python-control takes ~0.3 s to import and the fast paths never need it.
    import control

    return control.tf(list(num), list(den))


@dataclass(frozen=True)
class Plant:
    """Position plant ``G(s) = K_m / (s (T_m s + 1))`` from motor voltage to angle (176.8).

    Printed as "178.8" in the chapter (errata "numbering").
    """

    K_m: float
    """Open-loop link gain (velocity per volt) [rad/(V s)]."""
    T_m: float
    """Open-loop joint (mechanical) time constant [s]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "K_m", check_number("K_m", self.K_m, unit="rad/(V s)", high=_BIG))
        object.__setattr__(self, "T_m", check_number("T_m", self.T_m, unit="s", high=_BIG))

    @property
    def num(self) -> np.ndarray:
        """Numerator coefficients of G(s), highest power first."""
        return np.array([self.K_m])

    @property
    def den(self) -> np.ndarray:
        """Denominator coefficients of G(s) = K_m / (T_m s^2 + s), highest power first."""
        return np.array([self.T_m, 1.0, 0.0])

    @property
    def disturbance_num(self) -> np.ndarray:
        """Numerator of the angle response to a load disturbance at the plant input.

        For a bare ``Plant`` the disturbance is input-referred: a step of 1 V subtracted from
        the motor command (a load torque tau is ``R/K_t * tau`` volts of it). The
        denominator is :attr:`den`.
        """
        return -self.num

    @property
    def disturbance_unit(self) -> str:
        """Unit of the load-disturbance input of :attr:`disturbance_num`."""
        return "V"

    def tf(self):
        """``control.TransferFunction`` of G(s) (176.8)."""
        return _poly_tf(self.num, self.den)

    @property
    def poles(self) -> tuple[float, float]:
        """Open-loop poles 0 and -1/T_m [1/s] (176.25)."""
        return (0.0, -1.0 / self.T_m)


@dataclass(frozen=True)
class Motor:
    """A DC motor driving one link through a gear (Figure 176.2), in SI units.

    The constructor validates every field; a bad value raises
    :class:`robolab.errors.ParameterError` naming the field and its allowed range.
    """

    J_m: float
    """Rotor (motor) inertia [kg m^2]."""
    J_l: float
    """Link (load) inertia about the joint axis [kg m^2]."""
    r: float
    """Gear ratio r = link speed / motor speed, in (0, 1] [-]. A reduction N:1 is r = 1/N."""
    B: float
    """Effective viscous damping referred to the motor shaft [N m s/rad]."""
    R: float
    """Armature resistance [Ohm]."""
    L: float
    """Armature inductance [H]; 0 gives the reduced first-order model only."""
    K_t: float
    """Torque constant [N m/A]."""
    K_b: float
    """Back-EMF constant [V s/rad] (numerically equal to K_t in SI units, kept separate)."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "J_m", check_number("J_m", self.J_m, unit="kg m^2", high=_BIG))
        set_(
            self,
            "J_l",
            check_number("J_l", self.J_l, unit="kg m^2", low=0, low_open=False, high=_BIG),
        )
        r = self.r
        try:
            rf = float(r)
        except (TypeError, ValueError):
            rf = math.nan
        if math.isfinite(rf) and rf > 1:
            # The most common slip: typing the reduction N instead of r = 1/N.
            raise ParameterError(
                f"r must be a finite number in (0, 1] (got {rf:g}); r is link speed / motor "
                f"speed, so a {rf:g}:1 reduction gear is r = {1 / rf:.6g}",
                "r",
            )
        set_(self, "r", check_number("r", r, high=1.0))
        set_(
            self, "B", check_number("B", self.B, unit="N m s/rad", low=0, low_open=False, high=_BIG)
        )
        set_(self, "R", check_number("R", self.R, unit="Ohm", high=_BIG))
        set_(self, "L", check_number("L", self.L, unit="H", low=0, low_open=False, high=_BIG))
        set_(self, "K_t", check_number("K_t", self.K_t, unit="N m/A", high=_BIG))
        set_(self, "K_b", check_number("K_b", self.K_b, unit="V s/rad", high=_BIG))

    # -- reduced model (176.1, 176.5-176.7) -------------------------------------------------

    @property
    def J(self) -> float:
        """Effective inertia at the motor shaft J = J_m + r^2 J_l [kg m^2] (176.1).

        With a reduction N = motor/link speed this is J_m + J_l/N^2 (errata row 176.1).
        """
        return self.J_m + self.r**2 * self.J_l

    @property
    def T_m(self) -> float:
        """Mechanical time constant T_m = J R / (R B + K_t K_b) [s] (corrected 176.5)."""
        return self.J * self.R / (self.R * self.B + self.K_t * self.K_b)

    @property
    def K_m(self) -> float:
        """Link gain K_m = K_t / (R B + K_t K_b) [rad/(V s)] (corrected 176.6)."""
        return self.K_t / (self.R * self.B + self.K_t * self.K_b)

    def plant(self) -> Plant:
        """The reduced position plant K_m/(s (T_m s + 1)) of this motor (176.8)."""
        return Plant(self.K_m, self.T_m)

    # -- full model with inductance (corrected 176.2-176.3) ---------------------------------

    @property
    def velocity_den(self) -> np.ndarray:
        """Denominator of the corrected 176.3: J L s^2 + (J R + B L) s + (R B + K_t K_b)."""
        J, R, L, B = self.J, self.R, self.L, self.B
        if L == 0.0:
            return np.array([J * R, R * B + self.K_t * self.K_b])
        return np.array([J * L, J * R + B * L, R * B + self.K_t * self.K_b])

    @property
    def poles(self) -> tuple[complex, ...]:
        """Poles of the full velocity model (corrected 176.3), slowest first [1/s].

        One pole (the mechanical one) when L = 0.
        """
        den = self.velocity_den
        if den.size == 2:
            return (complex(-den[1] / den[0], 0.0),)
        # a s^2 + b s + c with a, b, c > 0 (b >= J R > 0): divide by b, then the stable
        # quadratic formula. np.roots would overflow for extreme (yet admissible) constants.
        a, c = float(den[0]) / float(den[1]), float(den[2]) / float(den[1])
        if a == 0.0 or not math.isfinite(a * c):
            # L J underflows next to J R (or c overflows): the first-order limit s = -c
            return (complex(-c, 0.0), complex(-math.inf, 0.0))
        disc = 1.0 - 4.0 * a * c
        if disc >= 0.0:
            q = -0.5 * (1.0 + math.sqrt(disc))
            fast = q / a
            slow = c / q
            return (complex(slow, 0.0), complex(fast, 0.0))
        re, im = -0.5 / a, 0.5 * math.sqrt(-disc) / a
        return (complex(re, im), complex(re, -im))

    @property
    def mechanical_pole(self) -> complex:
        """The slow (mechanical) pole of the full model, about -1/T_m [1/s] (errata 176.7)."""
        return self.poles[0]

    @property
    def electrical_pole(self) -> complex:
        """The fast (electrical) pole, about -R/L + K_t K_b/(J R) [1/s]; -inf when L = 0."""
        p = self.poles
        return p[1] if len(p) > 1 else complex(-math.inf, 0.0)

    @property
    def dominant_pole_ratio(self) -> float:
        """Re(electrical pole) / Re(mechanical pole) [-]; inf when L = 0.

        The chapter's dominant-pole rule accepts the reduced model when this is >= 3.
        A complex pair (strongly coupled electrical and mechanical dynamics) gives 1.
        """
        mech, elec = self.mechanical_pole, self.electrical_pole
        if math.isinf(elec.real):
            return math.inf
        if mech.real == 0.0:
            return math.inf
        return elec.real / mech.real

    @property
    def reduced_model_valid(self) -> bool:
        """Whether the 3x dominant-pole rule of section 176.3 holds for this motor."""
        return self.dominant_pole_ratio >= 3.0

    def velocity_tf(self, full: bool = True):
        """``control.TransferFunction`` from voltage to motor speed.

        ``full=True``: K_t / [J L s^2 + (J R + B L) s + R B + K_t K_b] (corrected 176.3);
        ``full=False`` (or L = 0): K_m / (T_m s + 1) (176.7, with corrected T_m, K_m).
        """
        if full and self.L > 0:
            return _poly_tf(np.array([self.K_t]), self.velocity_den)
        return _poly_tf(np.array([self.K_m]), np.array([self.T_m, 1.0]))

    # -- position model used by the analysis engine -----------------------------------------

    @property
    def num(self) -> np.ndarray:
        """Numerator of the full position plant Theta/E_m (corrected 176.3 times 1/s)."""
        return np.array([self.K_t])

    @property
    def den(self) -> np.ndarray:
        """Denominator of the full position plant: s [J L s^2 + (J R + B L) s + R B + K_t K_b]."""
        return np.append(self.velocity_den, 0.0)

    @property
    def disturbance_num(self) -> np.ndarray:
        """Numerator of Theta / T_load for a load torque at the motor shaft: -(L s + R).

        From ``J dw/dt + B w = K_t i - tau_load``; the denominator is :attr:`den`. A torque
        tau at the link appears at the motor shaft as r * tau.
        """
        if self.L == 0.0:
            return np.array([-self.R])
        return np.array([-self.L, -self.R])

    @property
    def disturbance_unit(self) -> str:
        """Unit of the load-disturbance input of :attr:`disturbance_num`."""
        return "N m"

    def tf(self, full: bool = True):
        """``control.TransferFunction`` of the position plant (full, or reduced 176.8)."""
        if full:
            return _poly_tf(self.num, self.den)
        return self.plant().tf()
