"""Per-joint drive model, effective inertia and the controller's (possibly wrong) model.

Each joint is driven by a DC motor through a gearbox of ratio N = motor speed / link speed
(N >= 1; robolab.Motor's r is 1/N, errata row 176.1). Seen from the joint:

- rotor inertia reflected to the joint: N^2 J_m, added to the diagonal of the inertia matrix
  (pinocchio's ``model.armature``, which ``aba``, ``rnea`` and ``crba`` all include);
- viscous friction reflected to the joint: N^2 B_m, so F(theta') = N^2 B_m theta' in 176.49;
- torque input: the joint torque tau is commanded directly, saturated at the effort limit;
- voltage input (armature inductance neglected, L = 0, the reduced model of 176.5-176.8):
  motor current i = (e_m - K_b N theta') / R, joint torque tau = N K_t i, saturated at the
  effort limit; the back-EMF adds N^2 K_t K_b / R of damping.

With these, the joint i with everything else frozen is exactly the single-joint plant of the
analysis core with J_l = D_ii(theta): J = J_m + D_ii / N^2 at the motor shaft (176.1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from ..core.motor import Motor
from ..errors import ParameterError, check_number
from .robots import Robot

__all__ = [
    "Drive",
    "ModelError",
    "drives_for",
    "effective_inertia",
    "inertia_range",
    "motor_for_joint",
]

_BIG = 1e9


def _is_inf(x: object) -> bool:
    """True for +inf given as a number (the "no limit" value of the limits)."""
    return isinstance(x, float | int) and not isinstance(x, bool) and x == math.inf


@dataclass(frozen=True)
class Drive:
    """A joint's motor and gearbox (Figure 176.2), in SI units at the motor shaft.

    Defaults describe a generic servo: a 100:1 gearbox and a small DC motor whose own
    mechanical time constant J_m R / (R B_m + K_t K_b) is 33 ms, so 1 kHz integration of its
    damping is accurate (reflected rotor inertia 0.3 kg m^2, friction 0.1 N m s/rad).
    """

    gear_ratio: float = 100.0
    """Gear reduction N = motor speed / link speed, >= 1 [-] (robolab.Motor's r is 1/N)."""
    rotor_inertia: float = 3e-5
    """Rotor inertia J_m at the motor shaft [kg m^2]; reflected to the joint as N^2 J_m."""
    viscous_friction: float = 1e-5
    """Viscous friction B_m at the motor shaft [N m s/rad]; reflected as N^2 B_m."""
    effort_limit: float | None = None
    """Joint torque limit [N m] (N for a prismatic joint); None = the URDF's effort limit;
    inf = none."""
    K_t: float = 0.03
    """Torque constant [N m/A] (voltage input only)."""
    K_b: float = 0.03
    """Back-EMF constant [V s/rad] (voltage input only)."""
    R: float = 1.0
    """Armature resistance [Ohm] (voltage input only)."""
    voltage_limit: float = math.inf
    """Motor voltage limit |e_m| [V] (voltage input only); inf = none."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        n = self.gear_ratio
        try:
            nf = float(n)
        except (TypeError, ValueError):
            nf = math.nan
        if math.isfinite(nf) and 0 < nf < 1:
            # The mirror of robolab.Motor's most common slip: r typed where N is asked.
            raise ParameterError(
                f"gear_ratio must be a finite number in [1, 1e+09] (got {nf:g}); it is motor "
                f"speed / link speed, so r = {nf:g} is gear_ratio = {1 / nf:.6g}",
                "gear_ratio",
            )
        set_(self, "gear_ratio", check_number("gear_ratio", n, low=1, low_open=False, high=_BIG))
        set_(
            self,
            "rotor_inertia",
            check_number(
                "rotor_inertia",
                self.rotor_inertia,
                unit="kg m^2",
                low=0,
                low_open=False,
                high=_BIG,
            ),
        )
        set_(
            self,
            "viscous_friction",
            check_number(
                "viscous_friction",
                self.viscous_friction,
                unit="N m s/rad",
                low=0,
                low_open=False,
                high=_BIG,
            ),
        )
        e = self.effort_limit
        if e is not None and not _is_inf(e):
            set_(self, "effort_limit", check_number("effort_limit", e, unit="N m", high=_BIG))
        elif e is not None:
            set_(self, "effort_limit", math.inf)
        set_(self, "K_t", check_number("K_t", self.K_t, unit="N m/A", high=_BIG))
        set_(self, "K_b", check_number("K_b", self.K_b, unit="V s/rad", high=_BIG))
        set_(self, "R", check_number("R", self.R, unit="Ohm", high=_BIG))
        v = self.voltage_limit
        if not _is_inf(v):
            set_(self, "voltage_limit", check_number("voltage_limit", v, unit="V", high=_BIG))
        else:
            set_(self, "voltage_limit", math.inf)

    @classmethod
    def from_motor(
        cls, motor: Motor, effort_limit: float | None = None, voltage_limit: float = math.inf
    ) -> Drive:
        """The drive of a :class:`robolab.Motor`: N = 1/r, J_m, B (as B_m), K_t, K_b, R.

        ``motor.J_l`` and ``motor.L`` are not used: the link inertia comes from the URDF and
        the arm simulation uses the reduced (L = 0) motor model.
        """
        return cls(
            gear_ratio=1.0 / motor.r,
            rotor_inertia=motor.J_m,
            viscous_friction=motor.B,
            effort_limit=effort_limit,
            K_t=motor.K_t,
            K_b=motor.K_b,
            R=motor.R,
            voltage_limit=voltage_limit,
        )

    @property
    def r(self) -> float:
        """Link speed / motor speed r = 1/N [-], as in robolab.Motor and 176.1."""
        return 1.0 / self.gear_ratio

    @property
    def reflected_inertia(self) -> float:
        """Rotor inertia seen at the joint N^2 J_m [kg m^2] (176.1 times N^2)."""
        return self.gear_ratio**2 * self.rotor_inertia

    @property
    def reflected_friction(self) -> float:
        """Viscous friction seen at the joint N^2 B_m [N m s/rad]."""
        return self.gear_ratio**2 * self.viscous_friction

    @property
    def back_emf_damping(self) -> float:
        """Damping of the back-EMF under voltage input, N^2 K_t K_b / R [N m s/rad]."""
        return self.gear_ratio**2 * self.K_t * self.K_b / self.R

    @property
    def torque_per_volt(self) -> float:
        """Stall joint torque per volt N K_t / R [N m/V]."""
        return self.gear_ratio * self.K_t / self.R


def drives_for(robot: Robot, drives: Drive | Sequence[Drive] | None = None) -> tuple[Drive, ...]:
    """One :class:`Drive` per joint of ``robot`` with effort limits filled in from the URDF.

    ``drives`` may be None (robolab's default per robot: a 50:1 teaching motor for
    single_link, :class:`Drive` defaults otherwise), a single Drive for every joint, or one per
    joint.
    """
    if drives is None:
        if robot.name == "single_link" and robot.info.source == "robolab":
            base: tuple[Drive, ...] = (
                Drive(gear_ratio=50.0, rotor_inertia=5e-5, viscous_friction=1e-4),
            ) * robot.nv
        else:
            base = (Drive(),) * robot.nv
    elif isinstance(drives, Drive):
        base = (drives,) * robot.nv
    else:
        base = tuple(drives)
        if len(base) != robot.nv or not all(isinstance(d, Drive) for d in base):
            raise ParameterError(
                f"drives must be a Drive or {robot.nv} Drives, one per joint of {robot.name!r} "
                f"(got {len(base)} items)",
                "drives",
            )
    out = []
    for d, limit in zip(base, robot.effort_limit, strict=True):
        if d.effort_limit is None:
            d = replace(d, effort_limit=float(limit))
        out.append(d)
    return tuple(out)


def _vec(drives: Sequence[Drive], attr: str) -> np.ndarray:
    return np.array([getattr(d, attr) for d in drives], dtype=float)


def effective_inertia(
    robot: Robot, theta: np.ndarray, drives: Drive | Sequence[Drive] | None = None
) -> np.ndarray:
    """Effective inertia of each joint D_ii(theta) + N^2 J_m [kg m^2] (176.1 at the joint).

    D(theta) is the link inertia matrix of 176.49 (pinocchio's crba, without armature); the
    value changes with the configuration, which the independent-joint design treats as
    constant (section 176.4): the coupling then acts as a disturbance.
    """
    ds = drives_for(robot, drives)
    q = robot.to_pinocchio(theta)
    model = robot.model
    D = pin.crba(model, robot.work_data(), q)  # includes model.armature (0 for a URDF)
    return np.diag(D) - model.armature + _vec(ds, "reflected_inertia")


def inertia_range(
    robot: Robot,
    drives: Drive | Sequence[Drive] | None = None,
    samples: int = 256,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) of :func:`effective_inertia` per joint over random configurations [kg m^2].

    Configurations are drawn uniformly within the joint limits (or (-pi, pi] where a joint
    has none). A large max/min ratio means strong coupling: it is largest for low gear ratios,
    where the reflected rotor inertia N^2 J_m no longer dominates D_ii(theta).
    """
    samples = int(check_number("samples", samples, low=1, low_open=False, high=1e6))
    rng = np.random.default_rng(seed)
    lo, hi = robot.sample_limits
    vals = np.array([effective_inertia(robot, rng.uniform(lo, hi), drives) for _ in range(samples)])
    return vals.min(axis=0), vals.max(axis=0)


def motor_for_joint(robot: Robot, joint: int, theta: np.ndarray, drive: Drive) -> Motor:
    """The single-joint :class:`robolab.Motor` seen by joint ``joint`` at configuration theta.

    J_l = D_ii(theta) (link inertia at the joint), r = 1/N, B = B_m, L = 0: the plant the
    independent-joint design of section 176.4 uses (176.1, corrected 176.5-176.6).
    """
    D_ii = float(effective_inertia(robot, theta, drive)[joint] - drive.reflected_inertia)
    return Motor(
        J_m=drive.rotor_inertia if drive.rotor_inertia > 0 else 1e-12,
        J_l=max(D_ii, 0.0),
        r=drive.r,
        B=drive.viscous_friction,
        R=drive.R,
        L=0.0,
        K_t=drive.K_t,
        K_b=drive.K_b,
    )


@dataclass(frozen=True)
class ModelError:
    """How wrong the controller's model is (the computed-torque "model-error knob").

    The plant always follows the URDF; the controller computes 176.49-176.52 with a perturbed
    copy of the model, so a nonzero error shows why computed torque needs an accurate model.
    """

    inertia: float = 0.0
    """Error of every link's mass and rotational inertia in the controller's model [%]
    (+10 = the controller believes every link is 10 % heavier), in (-100, 1000]."""
    payload: float = 0.0
    """Error of the last link's mass and inertia (the payload carried at the end effector) in
    the controller's model [%], in (-100, 1000]; applied on top of ``inertia``."""

    def __post_init__(self) -> None:
        for name in ("inertia", "payload"):
            object.__setattr__(
                self,
                name,
                check_number(name, getattr(self, name), unit="%", low=-100, high=1000),
            )

    @property
    def exact(self) -> bool:
        """True when the controller's model equals the plant's."""
        return self.inertia == 0.0 and self.payload == 0.0

    def apply(self, model: pin.Model, payload_joint: int | None = None) -> pin.Model:
        """A copy of ``model`` with masses and inertias scaled as described (COMs unchanged).

        ``payload_joint`` is the pinocchio joint index whose body carries the payload
        (default: the last joint, the end effector's for a serial arm).
        """
        out = pin.Model(model)
        s_all = 1.0 + self.inertia / 100.0
        last = out.njoints - 1 if payload_joint is None else int(payload_joint)
        for i in range(1, out.njoints):
            s = s_all * (1.0 + self.payload / 100.0) if i == last else s_all
            if s != 1.0:
                Y = out.inertias[i]
                out.inertias[i] = pin.Inertia(Y.mass * s, Y.lever.copy(), Y.inertia * s)
        return out
