"""Trajectory planner: the set points the controllers follow.

Joint space (for independent-joint and computed-torque control, 176.49-176.51):
point-to-point quintic, continuous path through waypoints (C2 cubic spline), a held set point
and a sinusoid. Cartesian space (for Cartesian control, 176.52-176.54): a held pose, a
straight line with quintic timing and slerped orientation, and a continuous path through
waypoint positions.

Every reference is a frozen dataclass whose ``sample(t)`` returns the desired values on a
time grid, vectorised, so the simulator samples a whole chunk at once and the 1 kHz loop only
indexes arrays. Before its start time a reference holds its first value; after its end it
holds the last.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import pinocchio as pin

from ..errors import ParameterError, check_number

if TYPE_CHECKING:
    from .robots import Robot

__all__ = [
    "CartesianHold",
    "CartesianLine",
    "CartesianPath",
    "CartesianReference",
    "CartesianSamples",
    "JointHold",
    "JointPath",
    "JointQuintic",
    "JointReference",
    "JointSamples",
    "JointSine",
    "JointStep",
    "JointToCartesian",
    "Pose",
    "quintic_scaling",
]


# -- sample containers ----------------------------------------------------------------------


@dataclass(frozen=True)
class JointSamples:
    """Desired joint trajectory on a time grid."""

    t: np.ndarray
    """Time [s], shape (n,)."""
    q: np.ndarray
    """Desired joint coordinates theta_d [rad or m], shape (n, nv)."""
    qd: np.ndarray
    """Desired joint velocities theta_d' [rad/s or m/s], shape (n, nv)."""
    qdd: np.ndarray
    """Desired joint accelerations theta_d'' [rad/s^2 or m/s^2], shape (n, nv)."""


@dataclass(frozen=True)
class CartesianSamples:
    """Desired end-effector trajectory on a time grid (176.53)."""

    t: np.ndarray
    """Time [s], shape (n,)."""
    p: np.ndarray
    """Desired position p_d [m], shape (n, 3)."""
    R: np.ndarray
    """Desired rotation R_d = [n_d s_d a_d], shape (n, 3, 3)."""
    v: np.ndarray
    """Desired velocity x_d' = [p_d'; w_d] [m/s, rad/s] (world axes), shape (n, 6)."""
    a: np.ndarray
    """Desired acceleration x_d'' = [p_d''; w_d'] [m/s^2, rad/s^2], shape (n, 6)."""


# -- helpers --------------------------------------------------------------------------------


def quintic_scaling(t: np.ndarray, t_start: float, duration: float):
    """Quintic time scaling s = 10 u^3 - 15 u^4 + 6 u^5, u = (t - t_start)/duration in [0, 1].

    Returns (s, s', s'') [-, 1/s, 1/s^2]; s' and s'' vanish at both ends, so a
    point-to-point move starts and stops at rest with zero acceleration.
    """
    t = np.asarray(t, dtype=float)
    u = np.clip((t - t_start) / duration, 0.0, 1.0)
    inside = (t > t_start) & (t < t_start + duration)
    s = u**3 * (10.0 + u * (-15.0 + 6.0 * u))
    sd = np.where(inside, 30.0 * u**2 * (1.0 - u) ** 2 / duration, 0.0)
    sdd = np.where(inside, 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / duration**2, 0.0)
    return s, sd, sdd


def _vector(name: str, value, unit: str = "") -> np.ndarray:
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a vector of numbers (got {value!r})", name) from None
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ParameterError(
            f"{name} must be a non-empty vector of finite numbers [{unit}] (got {value!r})",
            name,
        )
    arr.setflags(write=False)
    return arr


def _times(name: str, value, count: int) -> np.ndarray:
    arr = _vector(name, value, "s")
    if arr.size != count:
        raise ParameterError(
            f"{name} must have {count} entries, one per waypoint (got {arr.size})", name
        )
    if count > 1 and not np.all(np.diff(arr) > 0):
        raise ParameterError(f"{name} must be strictly increasing (got {arr.tolist()})", name)
    return arr


def _rotation(name: str, value) -> np.ndarray:
    try:
        R = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} must be a 3 x 3 rotation matrix (got {value!r})", name
        ) from None
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ParameterError(f"{name} must be a 3 x 3 rotation matrix (got shape {R.shape})", name)
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ParameterError(f"{name} must be a rotation matrix (orthonormal, det = +1)", name)
    # Re-orthonormalise so tiny input errors do not accumulate in the slerp.
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    R.setflags(write=False)
    return R


def _exp_batch(phi: np.ndarray) -> np.ndarray:
    """Rodrigues' formula exp([phi]x) for a batch of rotation vectors, shape (n, 3) -> (n, 3, 3)."""
    theta = np.linalg.norm(phi, axis=1)
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    k = phi / safe[:, None]
    K = np.zeros((phi.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -k[:, 2], k[:, 1]
    K[:, 1, 0], K[:, 1, 2] = k[:, 2], -k[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -k[:, 1], k[:, 0]
    s = np.where(small, 0.0, np.sin(theta))[:, None, None]
    c = np.where(small, 0.0, 1.0 - np.cos(theta))[:, None, None]
    return np.eye(3)[None] + s * K + c * (K @ K)


@dataclass(frozen=True)
class Pose:
    """An end-effector pose: position [m] and rotation matrix [n s a]."""

    position: np.ndarray
    """Position p [m], shape (3,)."""
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    """Rotation R = [n s a], shape (3, 3)."""

    def __post_init__(self) -> None:
        p = _vector("position", self.position, "m")
        if p.shape != (3,):
            raise ParameterError(f"position must have 3 entries [m] (got {p.size})", "position")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", _rotation("rotation", self.rotation))

    @classmethod
    def of(cls, pose) -> Pose:
        """A Pose from a Pose, a pinocchio.SE3, a (position, rotation) pair or a position."""
        if isinstance(pose, Pose):
            return pose
        if isinstance(pose, pin.SE3):
            return cls(np.array(pose.translation), np.array(pose.rotation))
        if isinstance(pose, tuple) and len(pose) == 2:
            return cls(pose[0], pose[1])
        return cls(pose)

    def se3(self) -> pin.SE3:
        """This pose as a pinocchio.SE3."""
        return pin.SE3(np.array(self.rotation), np.array(self.position))


# -- joint references -----------------------------------------------------------------------


class JointReference:
    """Base of joint-space references: ``sample(t) -> JointSamples``."""

    kind: ClassVar[str] = "joint"

    @property
    def nv(self) -> int:  # pragma: no cover - overridden
        """Number of joints the reference is for."""
        raise NotImplementedError

    def sample(self, t: np.ndarray) -> JointSamples:  # pragma: no cover - overridden
        """Desired theta, theta', theta'' at times ``t`` [s]."""
        raise NotImplementedError

    def at(self, t: float) -> np.ndarray:
        """Desired configuration theta_d(t) [rad or m]."""
        return self.sample(np.array([float(t)])).q[0]

    def initial(self) -> np.ndarray:
        """Where a run following this reference starts by default: theta_d(0) [rad or m]."""
        return self.at(0.0)


@dataclass(frozen=True)
class JointHold(JointReference):
    """A constant set point theta_d (a step when the arm starts elsewhere)."""

    q: np.ndarray
    """Set point theta_d [rad or m], one per joint."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "q", _vector("q", self.q, "rad or m"))

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.q.size

    def sample(self, t: np.ndarray) -> JointSamples:
        """theta_d constant, zero velocity and acceleration."""
        t = np.asarray(t, dtype=float)
        q = np.broadcast_to(self.q, (t.size, self.nv)).copy()
        z = np.zeros_like(q)
        return JointSamples(t, q, z, z.copy())


@dataclass(frozen=True)
class JointStep(JointReference):
    """A set-point step from ``q_start`` to ``q_goal`` at ``t_step``: the analysis core's step.

    The velocity and acceleration are reported as zero (the step's impulse is not sampled);
    a controller differentiating its error (IndependentJoint, derivative="error") still sees
    the jump, like the unity-feedback loop K(s) E(s) of Figure 176.3.
    """

    q_start: np.ndarray
    """Set point before the step [rad or m]."""
    q_goal: np.ndarray
    """Set point from ``t_step`` on [rad or m]."""
    t_step: float = 0.0
    """Time of the step [s]."""

    def __post_init__(self) -> None:
        a = _vector("q_start", self.q_start, "rad or m")
        b = _vector("q_goal", self.q_goal, "rad or m")
        if a.shape != b.shape:
            raise ParameterError(
                f"q_goal must have {a.size} entries like q_start (got {b.size})", "q_goal"
            )
        object.__setattr__(self, "q_start", a)
        object.__setattr__(self, "q_goal", b)
        object.__setattr__(
            self, "t_step", check_number("t_step", self.t_step, unit="s", low=-1e9, high=1e9)
        )

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.q_start.size

    def initial(self) -> np.ndarray:
        """A step starts from q_start (even when t_step = 0), like the analysis step input."""
        return self.q_start.copy()

    def sample(self, t: np.ndarray) -> JointSamples:
        """q_start before t_step, q_goal from t_step on; zero velocity and acceleration."""
        t = np.asarray(t, dtype=float)
        after = (t >= self.t_step - 1e-12)[:, None]
        q = np.where(after, self.q_goal, self.q_start)
        z = np.zeros_like(q)
        return JointSamples(t, q, z, z.copy())


@dataclass(frozen=True)
class JointQuintic(JointReference):
    """Point-to-point move in joint space with quintic timing (rest to rest)."""

    q_start: np.ndarray
    """Start configuration [rad or m]."""
    q_goal: np.ndarray
    """Goal configuration [rad or m]."""
    duration: float
    """Duration of the move [s]."""
    t_start: float = 0.0
    """Time the move begins [s]."""

    def __post_init__(self) -> None:
        a = _vector("q_start", self.q_start, "rad or m")
        b = _vector("q_goal", self.q_goal, "rad or m")
        if a.shape != b.shape:
            raise ParameterError(
                f"q_goal must have {a.size} entries like q_start (got {b.size})", "q_goal"
            )
        object.__setattr__(self, "q_start", a)
        object.__setattr__(self, "q_goal", b)
        object.__setattr__(
            self, "duration", check_number("duration", self.duration, unit="s", high=1e6)
        )
        object.__setattr__(
            self, "t_start", check_number("t_start", self.t_start, unit="s", low=-1e9, high=1e9)
        )

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.q_start.size

    def sample(self, t: np.ndarray) -> JointSamples:
        """theta_d = q_start + s(t) (q_goal - q_start) with the quintic s of quintic_scaling."""
        t = np.asarray(t, dtype=float)
        s, sd, sdd = quintic_scaling(t, self.t_start, self.duration)
        dq = self.q_goal - self.q_start
        return JointSamples(
            t,
            self.q_start + s[:, None] * dq,
            sd[:, None] * dq,
            sdd[:, None] * dq,
        )


@dataclass(frozen=True)
class JointPath(JointReference):
    """Continuous path through joint-space waypoints: C2 cubic spline, at rest at both ends."""

    waypoints: np.ndarray
    """Waypoints theta [rad or m], shape (m, nv), m >= 2."""
    times: np.ndarray
    """Time of each waypoint [s], strictly increasing, shape (m,)."""

    def __post_init__(self) -> None:
        try:
            w = np.array(self.waypoints, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(
                "waypoints must be an (m, nv) array of numbers", "waypoints"
            ) from None
        if w.ndim != 2 or w.shape[0] < 2 or not np.all(np.isfinite(w)):
            raise ParameterError(
                f"waypoints must be an (m, nv) array of finite numbers with m >= 2 (got shape "
                f"{w.shape})",
                "waypoints",
            )
        w.setflags(write=False)
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "times", _times("times", self.times, w.shape[0]))

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.waypoints.shape[1]

    def sample(self, t: np.ndarray) -> JointSamples:
        """Clamped cubic spline (zero end velocities) through the waypoints."""
        from scipy.interpolate import CubicSpline

        t = np.asarray(t, dtype=float)
        sp = CubicSpline(self.times, self.waypoints, axis=0, bc_type="clamped")
        tc = np.clip(t, self.times[0], self.times[-1])
        inside = ((t > self.times[0]) & (t < self.times[-1]))[:, None]
        return JointSamples(
            t, sp(tc), np.where(inside, sp(tc, 1), 0.0), np.where(inside, sp(tc, 2), 0.0)
        )


@dataclass(frozen=True)
class JointSine(JointReference):
    """theta_d = center + amplitude sin(2 pi f t + phase): a rich test trajectory."""

    center: np.ndarray
    """Centre configuration [rad or m]."""
    amplitude: np.ndarray
    """Amplitude per joint [rad or m]."""
    frequency: float = 0.5
    """Frequency f [Hz]."""
    phase: float = 0.0
    """Phase at t = 0 [rad]."""

    def __post_init__(self) -> None:
        c = _vector("center", self.center, "rad or m")
        a = np.broadcast_to(_vector("amplitude", self.amplitude, "rad or m"), c.shape).copy()
        a.setflags(write=False)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(
            self, "frequency", check_number("frequency", self.frequency, unit="Hz", high=1e4)
        )
        object.__setattr__(
            self, "phase", check_number("phase", self.phase, unit="rad", low=-1e3, high=1e3)
        )

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.center.size

    def sample(self, t: np.ndarray) -> JointSamples:
        """Exact derivatives of the sinusoid."""
        t = np.asarray(t, dtype=float)
        w = 2.0 * np.pi * self.frequency
        ph = w * t[:, None] + self.phase
        return JointSamples(
            t,
            self.center + self.amplitude * np.sin(ph),
            self.amplitude * w * np.cos(ph),
            -self.amplitude * w * w * np.sin(ph),
        )


# -- Cartesian references -------------------------------------------------------------------


class CartesianReference:
    """Base of Cartesian references: ``sample(t) -> CartesianSamples``."""

    kind: ClassVar[str] = "cartesian"

    def sample(self, t: np.ndarray) -> CartesianSamples:  # pragma: no cover - overridden
        """Desired pose, velocity and acceleration at times ``t`` [s]."""
        raise NotImplementedError


@dataclass(frozen=True)
class CartesianHold(CartesianReference):
    """A constant end-effector target (e.g. where the 3D gizmo was dropped)."""

    pose: Pose
    """Target pose (a Pose, pinocchio.SE3, (position, rotation) or a position [m])."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "pose", Pose.of(self.pose))

    def sample(self, t: np.ndarray) -> CartesianSamples:
        """Constant pose, zero velocity and acceleration."""
        t = np.asarray(t, dtype=float)
        n = t.size
        return CartesianSamples(
            t,
            np.broadcast_to(self.pose.position, (n, 3)).copy(),
            np.broadcast_to(self.pose.rotation, (n, 3, 3)).copy(),
            np.zeros((n, 6)),
            np.zeros((n, 6)),
        )


@dataclass(frozen=True)
class CartesianLine(CartesianReference):
    """Straight line in Cartesian space with quintic timing; orientation by slerp.

    p_d(t) = p0 + s (p1 - p0) and R_d(t) = R0 exp(s phi) with phi = log(R0^T R1), so the
    angular velocity w_d = R0 phi s' (world axes) keeps one direction.
    """

    start: Pose
    """Start pose (Pose, pinocchio.SE3, (position, rotation) or a position [m])."""
    goal: Pose
    """Goal pose (same forms); a bare position keeps the start orientation."""
    duration: float
    """Duration of the move [s]."""
    t_start: float = 0.0
    """Time the move begins [s]."""

    def __post_init__(self) -> None:
        start = Pose.of(self.start)
        goal_in = self.goal
        if not isinstance(goal_in, Pose | pin.SE3 | tuple):
            goal = Pose(goal_in, start.rotation)
        else:
            goal = Pose.of(goal_in)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal", goal)
        object.__setattr__(
            self, "duration", check_number("duration", self.duration, unit="s", high=1e6)
        )
        object.__setattr__(
            self, "t_start", check_number("t_start", self.t_start, unit="s", low=-1e9, high=1e9)
        )

    def sample(self, t: np.ndarray) -> CartesianSamples:
        """Position along the line, slerped rotation, and their exact derivatives."""
        t = np.asarray(t, dtype=float)
        s, sd, sdd = quintic_scaling(t, self.t_start, self.duration)
        p0, p1 = self.start.position, self.goal.position
        R0 = self.start.rotation
        phi_local = np.asarray(pin.log3(R0.T @ self.goal.rotation))
        phi_world = R0 @ phi_local
        R = R0[None] @ _exp_batch(s[:, None] * phi_local[None])
        dp = p1 - p0
        v = np.hstack([sd[:, None] * dp, sd[:, None] * phi_world])
        a = np.hstack([sdd[:, None] * dp, sdd[:, None] * phi_world])
        return CartesianSamples(t, p0 + s[:, None] * dp, R, v, a)


@dataclass(frozen=True)
class CartesianPath(CartesianReference):
    """Continuous path through waypoint positions (C2 cubic spline, at rest at both ends).

    The orientation is held at ``rotation`` (default identity) along the path.
    """

    positions: np.ndarray
    """Waypoint positions [m], shape (m, 3), m >= 2."""
    times: np.ndarray
    """Time of each waypoint [s], strictly increasing, shape (m,)."""
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    """Orientation held along the path, R = [n s a]."""

    def __post_init__(self) -> None:
        try:
            P = np.array(self.positions, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(
                "positions must be an (m, 3) array of numbers [m]", "positions"
            ) from None
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2 or not np.all(np.isfinite(P)):
            raise ParameterError(
                f"positions must be an (m, 3) array of finite numbers [m] with m >= 2 (got "
                f"shape {P.shape})",
                "positions",
            )
        P.setflags(write=False)
        object.__setattr__(self, "positions", P)
        object.__setattr__(self, "times", _times("times", self.times, P.shape[0]))
        object.__setattr__(self, "rotation", _rotation("rotation", self.rotation))

    def sample(self, t: np.ndarray) -> CartesianSamples:
        """Clamped spline position and its derivatives; constant orientation."""
        from scipy.interpolate import CubicSpline

        t = np.asarray(t, dtype=float)
        sp = CubicSpline(self.times, self.positions, axis=0, bc_type="clamped")
        tc = np.clip(t, self.times[0], self.times[-1])
        inside = ((t > self.times[0]) & (t < self.times[-1]))[:, None]
        n = t.size
        zeros = np.zeros((n, 3))
        return CartesianSamples(
            t,
            sp(tc),
            np.broadcast_to(self.rotation, (n, 3, 3)).copy(),
            np.hstack([np.where(inside, sp(tc, 1), 0.0), zeros]),
            np.hstack([np.where(inside, sp(tc, 2), 0.0), zeros]),
        )


@dataclass(frozen=True)
class JointToCartesian(CartesianReference):
    """A joint-space plan (e.g. a JointQuintic) as a Cartesian reference for 176.53.

    x_d = FK(theta_d), x_d' = J(theta_d) theta_d', x_d'' = J theta_d'' + J'(theta_d,
    theta_d') theta_d': the end effector follows the path the joint-space interpolation
    gives (curved in Cartesian space), under Cartesian control.
    """

    robot: Robot
    """The robolab.arm.Robot whose forward kinematics maps the plan."""
    reference: JointReference
    """The joint-space plan."""

    def __post_init__(self) -> None:
        from .robots import Robot

        if not isinstance(self.robot, Robot):
            raise ParameterError("robot must be a robolab.arm.Robot", "robot")
        if not isinstance(self.reference, JointReference):
            raise ParameterError("reference must be a joint-space reference", "reference")
        if self.reference.nv != self.robot.nv:
            raise ParameterError(
                f"the reference has {self.reference.nv} joints but {self.robot.name!r} has "
                f"{self.robot.nv}",
                "reference",
            )

    def sample(self, t: np.ndarray) -> CartesianSamples:
        """Forward kinematics of the joint plan and its first two derivatives."""
        robot = self.robot
        s = self.reference.sample(t)
        n = s.t.size
        model = robot.model
        data = model.createData()
        fid = robot.ee_frame_id
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        P, R = np.empty((n, 3)), np.empty((n, 3, 3))
        V, A = np.empty((n, 6)), np.empty((n, 6))
        for i in range(n):
            q = robot.to_pinocchio(s.q[i])
            pin.forwardKinematics(model, data, q, s.qd[i], s.qdd[i])
            M = pin.updateFramePlacement(model, data, fid)
            P[i], R[i] = M.translation, M.rotation
            V[i] = pin.getFrameVelocity(model, data, fid, lwa).vector
            A[i] = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector
        return CartesianSamples(s.t, P, R, V, A)
