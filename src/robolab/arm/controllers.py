"""The chapter's arm controllers (sections 176.4-176.6), with its errata fixed.

Each controller is a frozen configuration dataclass. ``make(robot, drives, dt, theta0)``
compiles it into a *law*: an object with preallocated buffers whose ``__call__(k, x, q, v,
pq)`` returns the command for step k of the current reference chunk (volts for the
independent-joint controller, joint torques otherwise). The simulator calls it 1000 times
per simulated second, so laws avoid per-step allocation and dataclass construction.

- :class:`IndependentJoint` (176.4): P / PD / PID on each joint's motor, gains from
  ``robolab.design`` for the single-joint plant with J_l = D_ii(theta) (the coupling of the
  other joints acts as a disturbance).
- :class:`ComputedTorque` (176.5): ``"feedforward"`` -- 176.49 evaluated on the desired
  trajectory and added to a PD loop -- or ``"inverse_dynamics"`` -- 176.50 with
  v = theta_d'' + K_D e' + K_P e, giving e'' + K_D e' + K_P e = 0 (176.51) when the model is
  exact.
- :class:`Cartesian` (176.6): 176.52-176.53 with e_p = p_d - p (errata; the printed
  theta_d - theta is available as ``position_error="theta_d - theta"`` to show that it does
  not converge) and e_o = 1/2 (n x n_d + s x s_d + a x a_d).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np
import pinocchio as pin

from ..core.design import CONTROLLERS, Gains, design
from ..core.specs import Spec
from ..errors import DesignError, ParameterError, check_number
from .dynamics import Drive, ModelError, drives_for, motor_for_joint
from .kinematics import INVERSES, TASK_AXES, manipulability, orientation_error, task_indices
from .robots import Robot
from .trajectory import CartesianSamples, JointSamples

__all__ = ["CONTROLLER_KINDS", "Cartesian", "ComputedTorque", "IndependentJoint"]

CONTROLLER_KINDS = ("independent_joint", "computed_torque", "cartesian")
"""The three controller families of sections 176.4, 176.5 and 176.6."""

_DEFAULT_SPEC = Spec(overshoot=0.05, settling_time=0.5)
# Independent-joint loops must be faster than the motor's own damping for a PD design to be
# feasible (2 zeta w_n T_m > 1, corrected 176.33): 0.2 s suits every default drive.
_DEFAULT_IJ_SPEC = Spec(overshoot=0.05, settling_time=0.2)
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _gain_vector(name: str, value, nv: int, unit: str) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(nv, float(arr[0]))
    if arr.size != nv:
        raise ParameterError(f"{name} must be one number or {nv} numbers (got {arr.size})", name)
    for x in arr:
        check_number(name, x, unit=unit, low=0, low_open=False, high=1e12)
    return arr


def _check_gain(name: str, value, unit: str):
    if value is None:
        return None
    if isinstance(value, int | float) and not isinstance(value, bool):
        return check_number(name, value, unit=unit, low=0, low_open=False, high=1e12)
    try:
        vals = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} must be a number or a sequence of numbers {unit} (got {value!r})", name
        ) from None
    for x in vals:
        check_number(name, x, unit=unit, low=0, low_open=False, high=1e12)
    return vals


# -- laws: compiled controllers ---------------------------------------------------------------


class Law:
    """A compiled controller: the simulator's per-step callable. Not built directly."""

    output: ClassVar[Literal["torque", "voltage"]] = "torque"
    reference_kind: ClassVar[str] = "joint"

    labels: tuple[str, ...]
    """Names of the tracking-error components."""
    warnings: tuple[str, ...] = ()
    """Warnings found while compiling (e.g. design warnings per joint)."""

    def set_reference(self, samples: JointSamples | CartesianSamples) -> None:
        """Take the reference for the next chunk: sample 0 is one step before step 0."""
        raise NotImplementedError  # pragma: no cover

    def reset(self) -> None:
        """Forget internal state (integrators, previous error)."""

    def __call__(self, k: int, x: np.ndarray, q: np.ndarray, v: np.ndarray, pq: np.ndarray):
        """Command for step k given the state x = [q; v] and pinocchio's configuration pq."""
        raise NotImplementedError  # pragma: no cover


class _IJLaw(Law):
    output = "voltage"

    def __init__(self, nv, N, Kp, Kd, Ki, dt, derivative, labels, warnings, gains):
        self.labels = labels
        self.warnings = warnings
        self.gains = gains
        self._nv = nv
        self._dt = dt
        # e_m = N (K_p e + K_D e' + K_I int e): the design is for the motor angle = N theta.
        self._kp = N * Kp
        self._kd = N * Kd
        self._ki = N * Ki
        self._kd_dt = self._kd / dt
        self._pid = bool(np.any(Ki != 0.0))
        self._measurement = derivative == "measurement"
        self._integral = np.zeros(nv)
        self._e_prev: np.ndarray | None = None
        self._u = np.zeros(nv)
        self._e = np.zeros(nv)
        self._t1 = np.zeros(nv)
        self._qref: list[np.ndarray] = []
        self._vref: list[np.ndarray] = []
        self._samples: JointSamples | None = None

    def reset(self) -> None:
        self._integral[:] = 0.0
        self._e_prev = None

    def set_reference(self, samples: JointSamples | CartesianSamples) -> None:
        assert isinstance(samples, JointSamples)  # reference_kind "joint"
        self._qref = list(samples.q)
        self._vref = list(samples.qd)
        self._samples = samples  # the simulator's inlined loops read the arrays

    def __call__(self, k, x, q, v, pq):
        e, u, t1 = self._e, self._u, self._t1
        np.subtract(self._qref[k + 1], q, out=e)
        np.multiply(self._kp, e, out=u)
        if self._measurement:
            np.subtract(self._vref[k + 1], v, out=t1)
            u += self._kd * t1
        else:
            # Backward difference of the error: the textbook loop K(s) E(s) (176.28), whose
            # derivative of a reference step is an impulse of area K_D (one sample of e/dt).
            prev = self._e_prev
            if prev is None:
                prev = self._qref[k] - q
                self._e_prev = store = np.empty(self._nv)
            else:
                store = prev
            np.subtract(e, prev, out=t1)
            u += self._kd_dt * t1
            store[:] = e
        if self._pid:
            self._integral += e * self._dt
            u += self._ki * self._integral
        return u


class _CTLaw(Law):
    output = "torque"

    def __init__(self, robot, model_c, mode, Kp, Kd, drives, theta0, labels):
        self.labels = labels
        self.mode = mode
        nv = robot.nv
        self._robot = robot
        self._model = model_c
        self._data = model_c.createData()
        self._B = np.array([d.reflected_friction for d in drives])
        self._has_friction = bool(np.any(self._B != 0.0))
        self._Kp, self._Kd = Kp, Kd
        self.feedback_inertia: np.ndarray | None
        if mode == "feedforward":
            # PD feedback in torque units: the effective inertia D_ii + N^2 J_m at the start
            # (from the controller's model, whose armature holds N^2 J_m) times the desired
            # error dynamics K_P, K_D.
            pq0 = robot.to_pinocchio(theta0)
            Dbar = np.diag(pin.crba(model_c, self._data, pq0)).copy()
            self.feedback_inertia = Dbar
        else:
            Dbar = np.ones(nv)
            self.feedback_inertia = None
        self._G = np.hstack([np.diag(Dbar * Kp), np.diag(Dbar * Kd)])
        self._Dbar = Dbar
        self._ff: list[np.ndarray] = []
        self._buf = np.zeros(nv)
        self._fb = np.zeros(nv)
        self._conv = robot.has_continuous

    def set_reference(self, samples: JointSamples | CartesianSamples) -> None:
        assert isinstance(samples, JointSamples)  # reference_kind "joint"
        qd, vd, ad = samples.q, samples.qd, samples.qdd
        if self.mode == "inverse_dynamics":
            # a_cmd = theta_d'' + K_D (theta_d' - v) + K_P (theta_d - q) = ff - [K_P K_D] x
            ff = ad + self._Kd * vd + self._Kp * qd
        else:
            # 176.49 on the desired trajectory: D(q_d) q_d'' + C(q_d, q_d') + G(q_d) + F(q_d')
            m, d = self._model, self._data
            tau_d = np.empty_like(qd)
            for i in range(qd.shape[0]):
                pq = self._robot.to_pinocchio(qd[i]) if self._conv else qd[i]
                tau_d[i] = pin.rnea(m, d, pq, vd[i], ad[i])
            if self._has_friction:
                tau_d += self._B * vd
            ff = tau_d + self._Dbar * (self._Kp * qd + self._Kd * vd)
        self._ff = list(ff)

    def __call__(self, k, x, q, v, pq):
        buf = self._buf
        np.dot(self._G, x, out=buf)
        np.subtract(self._ff[k + 1], buf, out=buf)
        if self.mode == "feedforward":
            return buf
        tau = pin.rnea(self._model, self._data, pq, v, buf)  # 176.50: D v + C + G
        if self._has_friction:
            tau += np.multiply(self._B, v, out=self._fb)  # + F(theta')
        return tau


class _CartesianLaw(Law):
    output = "torque"
    reference_kind = "cartesian"

    def __init__(
        self,
        robot,
        model_c,
        rows,
        Kp,
        Kd,
        inverse,
        damping,
        sr_threshold,
        warn_threshold,
        null_damping,
        printed,
        drives,
        labels,
    ):
        self.labels = labels
        self._robot = robot
        self._model = model_c
        self._data = model_c.createData()
        self._fid = robot.ee_frame_id
        self._rows = rows
        self._m = rows.size
        self._nv = robot.nv
        self._Kp, self._Kd = Kp, Kd
        self._inverse = inverse
        self._lam2 = damping * damping
        self._sr_thr = sr_threshold
        self.warn_threshold = warn_threshold
        self._null = null_damping if robot.nv > rows.size else 0.0
        self._printed = printed
        self._npos = int(np.sum(rows < 3))
        self._B = np.array([d.reflected_friction for d in drives])
        self._has_friction = bool(np.any(self._B != 0.0))
        self._zero = np.zeros(robot.nv)
        self._e6 = np.zeros(6)
        self._de6 = np.zeros(6)
        self._I = np.eye(robot.nv)
        self._diag = np.diag_indices(rows.size)
        self._tall = rows.size > robot.nv  # more task rows than joints: det(J J^T) is 0
        self.errors: list[np.ndarray] = []
        self.manip: list[float] = []
        self.first_warning: tuple[float, float] | None = None

    def set_reference(self, samples: JointSamples | CartesianSamples) -> None:
        assert isinstance(samples, CartesianSamples)  # reference_kind "cartesian"
        self._p = samples.p
        self._R = samples.R
        self._vd = samples.v
        self._ad = samples.a

    def reset(self) -> None:
        self.errors = []
        self.manip = []

    def __call__(self, k, x, q, v, pq):
        m, d, fid, rows = self._model, self._data, self._fid, self._rows
        pin.forwardKinematics(m, d, pq, v, self._zero)
        pin.computeJointJacobians(m, d)
        oMf = pin.updateFramePlacement(m, d, fid)
        J = pin.getFrameJacobian(m, d, fid, _LWA).reshape(6, self._nv)[rows]
        xdot = pin.getFrameVelocity(m, d, fid, _LWA).vector
        jdv = pin.getFrameClassicalAcceleration(m, d, fid, _LWA).vector  # J' theta'
        i = k + 1
        e6, de6 = self._e6, self._de6
        np.subtract(self._p[i], oMf.translation, out=e6[:3])  # e_p = p_d - p (errata)
        orientation_error(oMf.rotation, self._R[i], out=e6[3:])  # e_o (section 176.6)
        np.subtract(self._vd[i], xdot, out=de6)
        e = e6[rows]
        if self._printed:
            # The chapter's printed slip: the joint vector theta in place of the position p.
            e[: self._npos] = self._p[i][rows[: self._npos]] - q[: self._npos]
        self.errors.append(e)
        b = self._ad[i][rows] + self._Kd * de6[rows] + self._Kp * e - jdv[rows]  # 176.53
        JJt = J @ J.T
        # manipulability sqrt(det(J J^T)) (the per-step readout; robolab.arm.manipulability
        # uses the singular values, which stay accurate right at a singularity). For a task
        # with more rows than joints det(J J^T) is 0: the readout is then sqrt(det(J^T J)),
        # the product of the singular values too, while the SR inverse keeps w = 0 (full
        # damping: J^T (J J^T)^-1 does not exist for such a J)
        w = math.sqrt(max(np.linalg.det(JJt), 0.0))
        self.manip.append(math.sqrt(max(np.linalg.det(J.T @ J), 0.0)) if self._tall else w)
        inv = self._inverse
        Jsharp = None
        if inv == "inverse":
            acc = np.linalg.solve(J, b)
        elif inv == "pinv":
            Jsharp = np.linalg.pinv(J)
            acc = Jsharp @ b
        else:
            k_d = self._lam2
            if inv == "sr":
                thr = self._sr_thr
                k_d = self._lam2 * (1.0 - w / thr) ** 2 if w < thr else 0.0
            if k_d:
                JJt[self._diag] += k_d
            if self._null:
                Jsharp = J.T @ np.linalg.inv(JJt)
                acc = Jsharp @ b
            else:
                acc = J.T @ np.linalg.solve(JJt, b)
        if self._null and Jsharp is not None:
            # Redundant arm: damp the self-motion in the null space of J.
            acc -= self._null * ((self._I - Jsharp @ J) @ v)
        tau = pin.rnea(m, d, pq, v, acc)  # 176.52: D theta'' + C + G
        if self._has_friction:
            tau += self._B * v  # + F(theta')
        return tau


# -- configurations -------------------------------------------------------------------------


def _spec_gains(spec: Spec | None, Kp, Kd, nv: int, default: Spec) -> tuple[np.ndarray, np.ndarray]:
    if Kp is not None or Kd is not None:
        if Kp is None or Kd is None:
            raise DesignError("give both Kp and Kd, or neither (then they come from spec)")
        return (
            _gain_vector("Kp", Kp, nv, "1/s^2"),
            _gain_vector("Kd", Kd, nv, "1/s"),
        )
    s = spec if spec is not None else default
    # Desired error dynamics e'' + K_D e' + K_P e = 0 with the spec's target poles (176.17).
    return np.full(nv, s.wn**2), np.full(nv, 2.0 * s.zeta * s.wn)


@dataclass(frozen=True)
class IndependentJoint:
    """Independent-joint P / PD / PID control, one loop per motor (section 176.4).

    Each joint i is designed as the single-joint plant of the analysis core (176.8) with link
    inertia J_l = D_ii(theta) at ``design_theta`` (the run's initial configuration by
    default), its drive's rotor inertia, friction and gear ratio. The command is the motor
    voltage e_m = K(s) (theta_m,d - theta_m) with the motor angle theta_m = N theta. The
    remaining coupling (off-diagonal inertia, Coriolis, gravity) is an unmodelled
    disturbance, which hurts more at low gear ratios.
    """

    kind: ClassVar[str] = "independent_joint"

    spec: Spec = _DEFAULT_IJ_SPEC
    """Desired overshoot and settling time of each joint (176.13-176.14)."""
    controller: str = "PD"
    """"P", "PD" or "PID" (176.18, 176.28, 176.45)."""
    gains: tuple[Gains, ...] | Gains | None = None
    """Hand-set gains per joint (or one for all) [V/rad, V s/rad, V/(rad s) of motor angle];
    None = designed from ``spec``."""
    extra_pole: float | None = None
    """PID third target pole d [1/s] (176.48); None = 5 zeta_d w_nd."""
    design_theta: tuple[float, ...] | None = None
    """Configuration at which D_ii(theta) is evaluated for the design [rad or m]; None = the
    initial configuration of the run."""
    derivative: Literal["error", "measurement"] = "error"
    """D term on the error (the textbook loop, backward difference at 1 kHz) or on the
    measurement (theta_d' - theta', no kick on a step)."""

    def __post_init__(self) -> None:
        name = str(self.controller).strip().upper()
        if name not in CONTROLLERS:
            raise DesignError(
                f"controller must be one of 'P', 'PD', 'PID' (got {self.controller!r})"
            )
        object.__setattr__(self, "controller", name)
        if not isinstance(self.spec, Spec):
            raise DesignError(f"spec must be a Spec (got {type(self.spec).__name__})")
        if self.derivative not in ("error", "measurement"):
            raise DesignError(
                f"derivative must be 'error' or 'measurement' (got {self.derivative!r})"
            )
        g = self.gains
        if isinstance(g, Gains):
            pass
        elif g is not None:
            g = tuple(g)
            if not all(isinstance(x, Gains) for x in g):
                raise DesignError("gains must be a Gains or a sequence of Gains, one per joint")
            object.__setattr__(self, "gains", g)
        if self.design_theta is not None:
            object.__setattr__(self, "design_theta", tuple(float(x) for x in self.design_theta))

    def design(
        self, robot: Robot, drives: Drive | Sequence[Drive] | None, theta: np.ndarray
    ) -> tuple[Gains, ...]:
        """The per-joint gains: hand-set, or ``robolab.design`` on each joint's plant.

        The plant of joint i is ``motor_for_joint(robot, i, theta, drive_i)`` (J_l = D_ii).
        """
        ds = drives_for(robot, drives)
        if self.gains is not None:
            gs = (self.gains,) * robot.nv if isinstance(self.gains, Gains) else self.gains
            if len(gs) != robot.nv:
                raise DesignError(
                    f"gains must be one Gains or {robot.nv}, one per joint (got {len(gs)})"
                )
            return tuple(gs)
        out = []
        for i in range(robot.nv):
            motor = motor_for_joint(robot, i, theta, ds[i])
            out.append(design(motor, self.spec, self.controller, self.extra_pole))
        return tuple(out)

    def make(self, robot: Robot, drives: Sequence[Drive], dt: float, theta0: np.ndarray) -> Law:
        """Compile for ``robot``: design the gains at the design configuration."""
        theta = np.array(self.design_theta) if self.design_theta is not None else theta0
        if theta.shape != (robot.nv,):
            raise DesignError(
                f"design_theta must have {robot.nv} values, one per joint (got {theta.size})"
            )
        gains = self.design(robot, drives, theta)
        warnings = []
        for name, g in zip(robot.joint_names, gains, strict=True):
            if not g.feasible:
                raise DesignError(f"joint {name!r}: {g.reason}")
            warnings += [f"joint {name!r}: {w}" for w in g.warnings]
        N = np.array([d.gear_ratio for d in drives])
        return _IJLaw(
            robot.nv,
            N,
            np.array([g.Kp for g in gains]),
            np.array([g.Kd for g in gains]),
            np.array([g.Ki for g in gains]),
            dt,
            self.derivative,
            robot.joint_names,
            tuple(warnings),
            gains,
        )


@dataclass(frozen=True)
class ComputedTorque:
    """Computed-torque control (section 176.5), with a model-error knob.

    ``mode="inverse_dynamics"`` (176.50-176.51): tau = D(theta) v + C + G + F with
    v = theta_d'' + K_D (theta_d' - theta') + K_P (theta_d - theta); with an exact model the
    error obeys e'' + K_D e' + K_P e = 0 on every joint.

    ``mode="feedforward"`` (176.49 on the desired trajectory): tau = tau_d + D_bar (K_P e +
    K_D e'), where tau_d = D(theta_d) theta_d'' + C(theta_d, theta_d') + G(theta_d) +
    F(theta_d') is the "disturbance" computed in advance and D_bar the diagonal effective
    inertia at the start, so K_P and K_D keep their meaning of squared natural frequency and
    twice zeta w_n.

    K_P = w_nd^2, K_D = 2 zeta_d w_nd from ``spec`` (176.17), unless given.
    """

    kind: ClassVar[str] = "computed_torque"

    mode: Literal["inverse_dynamics", "feedforward"] = "inverse_dynamics"
    """"inverse_dynamics" (176.50-176.51) or "feedforward" (176.49 on the desired path)."""
    spec: Spec = _DEFAULT_SPEC
    """Desired error dynamics as overshoot and settling time (176.13-176.14)."""
    Kp: float | tuple[float, ...] | None = None
    """Position gain K_P [1/s^2], one or per joint; None = w_nd^2 from ``spec``."""
    Kd: float | tuple[float, ...] | None = None
    """Velocity gain K_D [1/s], one or per joint; None = 2 zeta_d w_nd from ``spec``."""
    model_error: ModelError = field(default_factory=ModelError)
    """How wrong the controller's model is (the plant keeps the URDF's)."""

    def __post_init__(self) -> None:
        if self.mode not in ("inverse_dynamics", "feedforward"):
            raise DesignError(
                f"mode must be 'inverse_dynamics' or 'feedforward' (got {self.mode!r})"
            )
        if not isinstance(self.spec, Spec):
            raise DesignError(f"spec must be a Spec (got {type(self.spec).__name__})")
        if not isinstance(self.model_error, ModelError):
            raise DesignError("model_error must be a ModelError")
        object.__setattr__(self, "Kp", _check_gain("Kp", self.Kp, "1/s^2"))
        object.__setattr__(self, "Kd", _check_gain("Kd", self.Kd, "1/s"))

    def gains(self, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """(K_P [1/s^2], K_D [1/s]) per joint."""
        return _spec_gains(self.spec, self.Kp, self.Kd, nv, _DEFAULT_SPEC)

    def make(self, robot: Robot, drives: Sequence[Drive], dt: float, theta0: np.ndarray) -> Law:
        """Compile: the controller's model is a perturbed copy carrying the drives' armature."""
        Kp, Kd = self.gains(robot.nv)
        model_c = _controller_model(robot, drives, self.model_error)
        return _CTLaw(robot, model_c, self.mode, Kp, Kd, drives, theta0, robot.joint_names)


def _controller_model(robot: Robot, drives: Sequence[Drive], error: ModelError) -> pin.Model:
    payload_joint = robot.model.frames[robot.ee_frame_id].parentJoint
    model_c = error.apply(robot.model, payload_joint)
    model_c.armature = np.array([d.reflected_inertia for d in drives])
    return model_c


@dataclass(frozen=True)
class Cartesian:
    """Cartesian-space control (section 176.6, 176.52-176.54), errata applied.

    theta'' = J^#(theta) [x_d'' + K_D e' + K_P e - J'(theta, theta') theta'] (176.53) and
    tau = D theta'' + C + G + F (176.52), with e = [e_p; e_o] on the selected task axes,
    e_p = p_d - p and e_o = 1/2 (n x n_d + s x s_d + a x a_d). The error then follows
    e'' + K_D e' + K_P e = 0 (176.54) while J^# is an exact inverse.
    """

    kind: ClassVar[str] = "cartesian"

    spec: Spec = _DEFAULT_SPEC
    """Desired Cartesian error dynamics as overshoot and settling time (176.13-176.14)."""
    Kp: float | tuple[float, ...] | None = None
    """Position gain K_P [1/s^2], one or per task axis; None = w_nd^2 from ``spec``."""
    Kd: float | tuple[float, ...] | None = None
    """Velocity gain K_D [1/s], one or per task axis; None = 2 zeta_d w_nd from ``spec``."""
    axes: tuple[str, ...] | None = None
    """Task axes, a subset of ("x", "y", "z", "rx", "ry", "rz"); None = the robot's default
    (("x", "z") for planar_2r, all six for the 6- and 7-joint arms)."""
    inverse: Literal["inverse", "pinv", "dls", "sr"] = "sr"
    """Jacobian inverse: exact ("inverse", square J only), pseudo-inverse, damped least
    squares, or Nakamura's SR inverse (damped only near singularities)."""
    damping: float = 0.05
    """Damping lambda of "dls" and the maximum damping of "sr" [units of J]."""
    sr_threshold: float | None = None
    """Manipulability below which "sr" starts damping; None = the robot's warning level."""
    singularity_warning: float | None = None
    """Manipulability below which a warning is issued; None = the robot's default."""
    null_space_damping: float = 1.0
    """Damping of the self-motion of a redundant arm [1/s] (0 = none)."""
    position_error: Literal["p_d - p", "theta_d - theta"] = "p_d - p"
    """"p_d - p" (errata, correct) or the chapter's printed "theta_d - theta" (the joint
    vector in place of p, to show that it does not converge)."""
    model_error: ModelError = field(default_factory=ModelError)
    """How wrong the controller's model is (the plant keeps the URDF's)."""

    def __post_init__(self) -> None:
        if not isinstance(self.spec, Spec):
            raise DesignError(f"spec must be a Spec (got {type(self.spec).__name__})")
        if self.inverse not in INVERSES:
            raise DesignError(
                f"inverse must be one of {', '.join(repr(i) for i in INVERSES)} "
                f"(got {self.inverse!r})"
            )
        if self.position_error not in ("p_d - p", "theta_d - theta"):
            raise DesignError(
                "position_error must be 'p_d - p' (errata) or 'theta_d - theta' (as printed) "
                f"(got {self.position_error!r})"
            )
        if self.axes is not None:
            task_indices(self.axes)
            object.__setattr__(self, "axes", tuple(self.axes))
        object.__setattr__(
            self, "damping", check_number("damping", self.damping, low=0, low_open=False, high=1e3)
        )
        for name in ("sr_threshold", "singularity_warning"):
            val = getattr(self, name)
            if val is not None:
                object.__setattr__(self, name, check_number(name, val, low=0, high=1e6))
        object.__setattr__(
            self,
            "null_space_damping",
            check_number(
                "null_space_damping",
                self.null_space_damping,
                unit="1/s",
                low=0,
                low_open=False,
                high=1e6,
            ),
        )
        if not isinstance(self.model_error, ModelError):
            raise DesignError("model_error must be a ModelError")
        object.__setattr__(self, "Kp", _check_gain("Kp", self.Kp, "1/s^2"))
        object.__setattr__(self, "Kd", _check_gain("Kd", self.Kd, "1/s"))

    def task_axes(self, robot: Robot) -> tuple[str, ...]:
        """The task axes used for ``robot``, in x, y, z, rx, ry, rz order.

        Without ``axes``: the robot's default; if that has more rows than the robot has
        joints (a user URDF with fewer than 6), the first nv position axes.
        """
        if self.axes is not None:
            axes = self.axes
        else:
            axes = robot.info.task_axes
            if len(axes) > robot.nv:
                axes = ("x", "y", "z")[: min(3, robot.nv)]
        return tuple(TASK_AXES[i] for i in task_indices(axes))

    def make(self, robot: Robot, drives: Sequence[Drive], dt: float, theta0: np.ndarray) -> Law:
        """Compile for ``robot`` (checks that the inverse suits the task's Jacobian)."""
        axes = self.task_axes(robot)
        rows = task_indices(axes)
        m = rows.size
        if m > robot.nv and self.inverse == "inverse":
            raise DesignError(
                f"inverse='inverse' needs a square Jacobian; the task has {m} rows and "
                f"{robot.name!r} {robot.nv} joints: choose 'pinv', 'dls' or 'sr'"
            )
        if self.inverse == "inverse" and m != robot.nv:
            raise DesignError(
                f"inverse='inverse' needs a square Jacobian; the task has {m} rows and "
                f"{robot.name!r} {robot.nv} joints: choose 'pinv', 'dls' or 'sr'"
            )
        printed = self.position_error == "theta_d - theta"
        npos = int(np.sum(rows < 3))
        if printed and npos > robot.nv:
            raise DesignError(
                f"the printed e_p = theta_d - theta needs at least {npos} joints for {npos} "
                f"position axes ({robot.name!r} has {robot.nv})"
            )
        Kp, Kd = _spec_gains(self.spec, self.Kp, self.Kd, m, _DEFAULT_SPEC)
        warn = (
            self.singularity_warning
            if self.singularity_warning is not None
            else robot.info.singularity_warning
        )
        sr = self.sr_threshold if self.sr_threshold is not None else warn
        model_c = _controller_model(robot, drives, self.model_error)
        return _CartesianLaw(
            robot,
            model_c,
            rows,
            Kp,
            Kd,
            self.inverse,
            self.damping,
            sr,
            warn,
            self.null_space_damping,
            printed,
            drives,
            axes,
        )

    def manipulability(self, robot: Robot, theta: np.ndarray) -> float:
        """Manipulability sqrt(det(J J^T)) of the task rows at theta."""
        from .kinematics import jacobian

        return manipulability(jacobian(robot, theta)[task_indices(self.task_axes(robot))])
