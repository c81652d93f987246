"""The studio's pure step for multi-joint robots: arm panel values in, one :class:`ArmFrame` out.

Sections 176.4-176.6 of the chapter on a URDF robot from :mod:`robolab.arm`. From the newest
panel values :func:`compute_arm` builds

- the **plan** the session's live simulation follows (:class:`ArmPlan`: drives, the controller
  -- independent joint 176.4, computed torque 176.49-176.51, Cartesian 176.52-176.54 -- the
  joint target and the end-effector goal, the path kind and its duration);
- the **preview**: the same move simulated ahead from the home configuration with
  :func:`robolab.arm.simulate` (what Play shows after Reset), reduced to the tracking-error
  chart, readouts and the numbers lesson checks read (:data:`ARM_NAMES`);
- the readouts: gains, the effective joint inertia D_ii(theta) + N^2 J_m and how it varies
  with the configuration, manipulability along the plan, warnings.

It never touches viser, so it is tested directly; invalid values become messages in
``ArmFrame.errors`` (never exceptions), like :func:`robolab.app.model.compute`.
:func:`build_reference` turns a plan into the reference that starts from wherever the arm
is now (the live run re-plans from its current state when a target moves).
"""

from __future__ import annotations

import functools
import html
import logging
import math
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.design import CONTROLLERS
from ..core.specs import Spec
from ..errors import ParameterError, RobolabError, check_number
from ..lessons.context import ARM_NAMES
from .plots import thin_indices

if TYPE_CHECKING:
    from ..arm import Drive, Robot, Trajectory

__all__ = [
    "ARM_CONTROLLERS",
    "ARM_DEFAULTS",
    "ARM_INPUTS",
    "ARM_NAMES",
    "CHOICES",
    "CT_MODES",
    "INVERSE_CHOICES",
    "PATHS",
    "POSITION_ERRORS",
    "TARGET_MODES",
    "ArmFrame",
    "ArmPlan",
    "arm_defaults",
    "arm_key",
    "build_reference",
    "canonical",
    "compute_arm",
    "inverse_kinematics",
    "is_arm",
    "is_gizmo_mode",
    "robot_by_name",
    "target_key",
    "target_unit",
]

_log = logging.getLogger("robolab.app")

# Every choice is (key, label): dropdowns show labels, lessons may write either.
ARM_CONTROLLERS: tuple[tuple[str, str], ...] = (
    ("independent_joint", "Independent joint (P/PD/PID)"),
    ("computed_torque", "Computed torque"),
    ("cartesian", "Cartesian"),
)
"""Arm controller families: sections 176.4, 176.5 and 176.6."""
CT_MODES: tuple[tuple[str, str], ...] = (
    ("inverse_dynamics", "inverse dynamics (176.50-176.51)"),
    ("feedforward", "feedforward (176.49)"),
)
"""Computed-torque forms."""
INVERSE_CHOICES: tuple[tuple[str, str], ...] = (
    ("sr", "SR inverse (damped near singularities)"),
    ("dls", "damped least squares"),
    ("pinv", "pseudo-inverse"),
    ("inverse", "inverse J⁻¹ (square J only)"),
)
"""Jacobian inverses of 176.53."""
POSITION_ERRORS: tuple[tuple[str, str], ...] = (
    ("p_d - p", "e_p = p_d − p (errata)"),
    ("theta_d - theta", "e_p = θ_d − θ (as printed)"),
)
"""Cartesian position error: the corrected form, or the chapter's printed slip."""
TARGET_MODES: tuple[tuple[str, str], ...] = (
    ("joints", "joint sliders"),
    ("gizmo", "3D gizmo (end effector)"),
)
"""How the target is set."""
PATHS: tuple[tuple[str, str], ...] = (
    ("quintic", "point to point, quintic in joint space"),
    ("line", "straight line in Cartesian space"),
    ("step", "step (set point jumps)"),
)
"""Trajectory planners."""

CHOICES: dict[str, tuple[tuple[str, str], ...]] = {
    "arm_controller": ARM_CONTROLLERS,
    "ct_mode": CT_MODES,
    "cart_inverse": INVERSE_CHOICES,
    "position_error": POSITION_ERRORS,
    "target_mode": TARGET_MODES,
    "path": PATHS,
}
"""The arm dropdowns by input key, each a tuple of (key, label) choices."""

MAX_JOINTS = 12
"""Joint-target inputs target_1 .. target_12 exist (robots with more joints hold the rest)."""

ARM_INPUTS: tuple[str, ...] = (
    "arm_controller",
    "ij_structure",
    "ct_mode",
    "payload_error_pct",
    "inertia_error_pct",
    "cart_inverse",
    "damping",
    "position_error",
    "arm_overshoot_pct",
    "arm_settling_time",
    "gear_ratio",
    "saturate",
    "target_mode",
    "path",
    "move_time",
    "speed",
    *(f"target_{i}" for i in range(1, MAX_JOINTS + 1)),
)
"""Session inputs of the arm panels (besides ``robot`` and the gizmo pose)."""

ARM_DEFAULTS: dict[str, Any] = {
    "arm_controller": ARM_CONTROLLERS[0][1],
    "ij_structure": "PD",
    "ct_mode": CT_MODES[0][1],
    "payload_error_pct": 0.0,
    "inertia_error_pct": 0.0,
    "cart_inverse": INVERSE_CHOICES[0][1],
    "damping": 0.05,
    "position_error": POSITION_ERRORS[0][1],
    "arm_overshoot_pct": 5.0,
    "arm_settling_time": "0.2",
    "gear_ratio": "100",
    "saturate": True,
    "target_mode": TARGET_MODES[0][1],
    "path": PATHS[0][1],
    "move_time": 2.0,
    "speed": 1.0,
}
"""Arm inputs of a new session (targets come from :func:`arm_defaults`)."""

SETTLE_TIME = 1.0
"""Time the preview keeps running after the move ends [s]."""
PREVIEW_POINTS = 400
"""Samples per series of the tracking-error chart."""
IK_TOL = 1e-6
"""Inverse-kinematics residual accepted as converged [m, rad]."""
_DEG = math.pi / 180.0


def canonical(key: str, value: object) -> str:
    """The internal key of a dropdown choice given its key or its label (KeyError if none)."""
    text = str(value).strip()
    for k, label in CHOICES[key]:
        if text in (k, label):
            return k
    raise KeyError(text)


def is_gizmo_mode(value: object) -> bool:
    """Whether a ``target_mode`` value (key or label) is the 3D gizmo; False if unknown."""
    try:
        return canonical("target_mode", value) == "gizmo"
    except KeyError:
        return False


def label_of(key: str, value: object) -> str:
    """The dropdown label of a choice given its key or its label (KeyError if none)."""
    k = canonical(key, value)
    return dict(CHOICES[key])[k]


def is_arm(robot: Robot | None) -> bool:
    """Whether ``robot`` gets the multi-joint studio (two or more joints)."""
    return robot is not None and robot.nv >= 2


def target_unit(robot: Robot, j: int) -> tuple[str, float]:
    """(unit shown, factor to SI) of joint j's target slider: degrees, or metres."""
    return ("m", 1.0) if robot.joint_kinds[j] == "prismatic" else ("°", _DEG)


def target_key(j: int) -> str:
    """Input name of joint j's target slider (j from 0)."""
    return f"target_{j + 1}"


def target_range(robot: Robot, j: int) -> tuple[float, float]:
    """Slider range of joint j's target in slider units (its limits, or +/-180 degrees)."""
    _unit, f = target_unit(robot, j)
    lo, hi = float(robot.lower[j]), float(robot.upper[j])
    if not math.isfinite(lo) or not math.isfinite(hi):
        lo, hi = -math.pi, math.pi
    return lo / f, hi / f


def default_targets(robot: Robot) -> np.ndarray:
    """A demonstration target: home + 0.3 rad on every joint, kept inside the limits [rad]."""
    lo, hi = robot.sample_limits
    margin = 0.05 * (hi - lo)
    goal = robot.home + np.where(np.array(robot.joint_kinds) == "prismatic", 0.02, 0.3)
    out = np.clip(goal, lo + margin, hi - margin)
    if robot.name == "planar_2r" and robot.info.source == "robolab":
        out = np.array([60.0, 30.0]) * _DEG  # elbow opens towards the singular stretch
    return out


def arm_defaults(robot: Robot) -> dict[str, Any]:
    """Arm inputs of a new session for ``robot``: :data:`ARM_DEFAULTS` and its targets."""
    out = dict(ARM_DEFAULTS)
    goal = default_targets(robot)
    for j in range(min(robot.nv, MAX_JOINTS)):
        _unit, f = target_unit(robot, j)
        out[target_key(j)] = round(float(goal[j]) / f, 2)
    return out


_ROBOTS: dict[str, Robot] = {}
_ROBOTS_LOCK = threading.Lock()


def robot_by_name(name: str) -> Robot:
    """A catalogue robot loaded once per process (sessions share it; it is thread-safe).

    Only catalogue *names* are accepted: nothing a browser sends reaches the file system.
    Raises :class:`~robolab.errors.RobotError` for an unknown name.
    """
    from ..arm import catalogue, load_robot
    from ..errors import RobotError

    name = str(name).strip()
    if name not in {i.name for i in catalogue()}:
        known = ", ".join(i.name for i in catalogue())
        raise RobotError(f"unknown robot {name!r}; known robots: {known}")
    with _ROBOTS_LOCK:
        robot = _ROBOTS.get(name)
        if robot is None:
            robot = _ROBOTS[name] = load_robot(name)
        return robot


def remember_robot(robot: Robot) -> None:
    """Register an already loaded catalogue robot (the studio's ``--robot``) for sharing."""
    from ..arm import catalogue

    if robot.info.source != "user" and robot.name in {i.name for i in catalogue()}:
        with _ROBOTS_LOCK:
            _ROBOTS.setdefault(robot.name, robot)


# -- plan -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ArmPlan:
    """What the live simulation runs: drives, controller, target and path (pure data)."""

    robot: Robot
    """The robot."""
    drives: tuple[Drive, ...]
    """One drive per joint (gear ratio N, rotor inertia, friction, effort limit)."""
    controller: Any
    """An ``IndependentJoint``, ``ComputedTorque`` or ``Cartesian`` of :mod:`robolab.arm`."""
    kind: str
    """"independent_joint", "computed_torque" or "cartesian"."""
    theta_goal: np.ndarray
    """Joint target theta_d [rad or m] (from the sliders, or the IK of the gizmo pose)."""
    p_goal: np.ndarray
    """End-effector goal position [m]."""
    R_goal: np.ndarray
    """End-effector goal rotation [n s a]."""
    path: str
    """"quintic", "line" or "step"."""
    move_time: float
    """Duration of a move [s]."""
    speed: float
    """Playback speed: simulated seconds per wall-clock second [-]."""
    start: np.ndarray
    """Where Reset puts the arm: the home configuration [rad or m]."""

    @property
    def goal_pose(self) -> Any:
        """The goal as a :class:`robolab.arm.Pose`."""
        from ..arm import Pose

        return Pose(self.p_goal, self.R_goal)


def _ee(robot: Robot, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from ..arm import ee_pose

    M = ee_pose(robot, theta)
    return np.array(M.translation), np.array(M.rotation)


def _line_times(move_time: float, t0: float, n: int) -> np.ndarray:
    # Times at which a quintic-timed straight line reaches n + 1 equally spaced points: the
    # inverse of s(u) = 10 u^3 - 15 u^4 + 6 u^5 (monotonic on [0, 1]).
    from ..arm import quintic_scaling

    u = np.linspace(0.0, 1.0, 2001)
    s = quintic_scaling(u, 0.0, 1.0)[0]
    return t0 + move_time * np.interp(np.linspace(0.0, 1.0, n + 1), s, u)


def build_reference(plan: ArmPlan, theta_now: np.ndarray, t_now: float = 0.0) -> Any:
    """The reference of one move from ``theta_now`` at time ``t_now`` [s] to the plan's goal.

    Joint-space controllers: quintic ``JointQuintic``, step ``JointStep``, or the straight
    line as a ``JointPath`` through inverse-kinematics points of the line. Cartesian control:
    ``CartesianLine``, the quintic as ``JointToCartesian`` (176.53 follows FK of the joint
    plan), or the step as ``CartesianHold``.
    """
    from ..arm import (
        CartesianHold,
        CartesianLine,
        JointPath,
        JointQuintic,
        JointStep,
        JointToCartesian,
        Pose,
    )

    robot = plan.robot
    theta_now = np.asarray(theta_now, dtype=float)
    T = plan.move_time
    if plan.kind == "cartesian":
        if plan.path == "line":
            p0, R0 = _ee(robot, theta_now)
            return CartesianLine(Pose(p0, R0), plan.goal_pose, T, t_start=t_now)
        if plan.path == "quintic":
            return JointToCartesian(robot, JointQuintic(theta_now, plan.theta_goal, T, t_now))
        return CartesianHold(plan.goal_pose)
    if plan.path == "quintic":
        return JointQuintic(theta_now, plan.theta_goal, T, t_start=t_now)
    if plan.path == "step":
        return JointStep(theta_now, plan.theta_goal, t_step=t_now)
    # Straight line for a joint-space controller: IK at points of the line (warm-started
    # along it), timed so the end effector moves with the quintic profile.
    n = 24
    p0, R0 = _ee(robot, theta_now)
    line = CartesianLine(Pose(p0, R0), plan.goal_pose, 1.0)
    samples = line.sample(np.linspace(0.0, 1.0, n + 1))
    pts = [theta_now]
    seed = theta_now
    for k in range(1, n + 1):
        seed, _res = inverse_kinematics(
            robot, samples.p[k], samples.R[k], seed, iterations=50, restarts=0
        )
        pts.append(seed)
    pts[-1] = plan.theta_goal  # the move ends exactly on the joint target
    return JointPath(np.array(pts), _line_times(T, t_now, n))


def _task_rows(robot: Robot) -> np.ndarray:
    from ..arm import Cartesian, task_indices

    return task_indices(Cartesian().task_axes(robot))


def inverse_kinematics(
    robot: Robot,
    p: np.ndarray,
    R: np.ndarray | None,
    seed: np.ndarray,
    *,
    iterations: int = 200,
    damping: float = 0.02,
    restarts: int = 8,
) -> tuple[np.ndarray, float]:
    """Joint coordinates reaching position ``p`` [m] (and rotation ``R`` on the robot's task
    axes) by damped least squares from ``seed``; returns (theta, residual norm).

    The errors are e_p = p_d - p (errata) and the rotation vector of R_d R^T, which equals
    the chapter's e_o = 1/2 (n x n_d + s x s_d + a x a_d) to first order. Steps are
    J^T (J J^T + k I)^-1 e with k = lambda^2 min(1, |e|/0.05)^2 (damped far from the goal,
    Gauss-Newton near it), kept inside the joint limits. When the seed leads into a local
    minimum, up to ``restarts`` seeds drawn within the limits (fixed random sequence) are
    tried. A residual above :data:`IK_TOL` means the goal is out of reach (the nearest pose
    found).
    """
    p = np.asarray(p, dtype=float)
    R_d = np.eye(3) if R is None else np.asarray(R, dtype=float)
    best, best_res = _ik_from(robot, p, R_d, np.array(seed, dtype=float), iterations, damping)
    if best_res <= IK_TOL or restarts <= 0:
        return best, best_res
    rng = np.random.default_rng(0)
    lo, hi = robot.sample_limits
    for _ in range(restarts):
        theta, res = _ik_from(robot, p, R_d, rng.uniform(lo, hi), iterations, damping)
        if res < 0.5 * best_res:  # clearly better: do not flip branches for rounding
            best, best_res = theta, res
        if best_res <= IK_TOL:
            break
    return best, best_res


def _ik_from(
    robot: Robot, p: np.ndarray, R_d: np.ndarray, theta: np.ndarray, iterations: int, damping: float
) -> tuple[np.ndarray, float]:
    from ..arm import ee_pose, jacobian
    from ..arm.kinematics import rotation_log

    rows = _task_rows(robot)
    lo, hi = robot.lower, robot.upper
    lam2 = damping * damping
    res = math.inf
    for _ in range(iterations):
        M = ee_pose(robot, theta)
        # Rotation vector of R_d R^T (world axes): equal to e_o for small errors, but it keeps
        # pointing the right way beyond 90 degrees, where |e_o| = sin(angle) turns back.
        e6 = np.concatenate([p - M.translation, rotation_log(R_d @ M.rotation.T)])
        e = e6[rows]
        res = float(np.linalg.norm(e))
        if res < IK_TOL:
            break
        J = jacobian(robot, theta)[rows]
        # Levenberg-Marquardt: the damping fades with the residual, so the last steps are
        # Gauss-Newton (fast convergence) while far steps stay bounded near singularities.
        k = lam2 * min(1.0, res / 0.05) ** 2 + 1e-12
        step = J.T @ np.linalg.solve(J @ J.T + k * np.eye(rows.size), e)
        n = float(np.linalg.norm(step))
        if n > 0.5:  # keep each step within the region where the linearisation holds
            step *= 0.5 / n
        theta = np.clip(theta + step, lo, hi)
    return theta, res


# -- frame ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ArmFrame:
    """Everything one arm recomputation produced, ready to push to a session's arm panels."""

    errors: dict[str, str] = field(default_factory=dict)
    """Panel name ("arm", "target") -> message; empty when every input is valid."""
    plan: ArmPlan | None = None
    """The plan the live simulation follows (None when an input is invalid)."""
    controller_md: str = ""
    """Controller readout: law, gains, model error (markdown)."""
    inertia_md: str = ""
    """Effective joint inertia D_ii(theta) + N^2 J_m at home and target, range over
    configurations, share of the rotor (markdown)."""
    result_md: str = ""
    """Preview results: tracking errors, manipulability, warnings (markdown)."""
    warnings: tuple[str, ...] = ()
    """Warnings of the design and the preview run."""
    plot: tuple[np.ndarray, ...] | None = None
    """Preview tracking-error chart data (t [s], e_1, ..., e_m [mrad or mm]); None when not
    computed."""
    labels: tuple[str, ...] = ()
    """Label of each error series (joint names or task axes with units)."""
    desired_path: np.ndarray | None = None
    """Planned end-effector path from home [m], shape (n, 3)."""
    names: dict[str, Any] = field(default_factory=dict)
    """Values for lesson checks (:data:`ARM_NAMES`)."""
    failure: str = ""
    """Why the preview run stopped early (divergence), or empty."""

    @property
    def ok(self) -> bool:
        """True when every input is valid and the preview ran to its end."""
        return not self.errors and self.plan is not None and not self.failure


def _esc(text: str) -> str:
    return html.escape(text, quote=False)


def _number(name: str, raw: object, **kw: Any) -> float:
    from .model import parse_number

    return check_number(name, parse_number(raw), **kw)


def _choice(key: str, raw: object, what: str) -> str:
    try:
        return canonical(key, raw)
    except KeyError:
        allowed = ", ".join(label for _k, label in CHOICES[key])
        raise ParameterError(f"{what} must be one of: {allowed} (got {raw!r})", key) from None


def arm_key(inputs: Mapping[str, Any], robot: Robot | None) -> tuple[Any, ...]:
    """Hashable identity of everything :func:`compute_arm` reads (for caching)."""
    vals = tuple((k, repr(inputs.get(k))) for k in ARM_INPUTS)
    giz = (repr(inputs.get("gizmo_position")), repr(inputs.get("gizmo_wxyz")))
    return (id(robot), vals, giz)


def _drives(robot: Robot, gear_ratio: float, saturate: bool) -> tuple[Drive, ...]:
    from ..arm import Drive, drives_for

    base = Drive(gear_ratio=gear_ratio, effort_limit=None if saturate else math.inf)
    return drives_for(robot, base)


def _quat_to_R(wxyz: Sequence[float]) -> np.ndarray:
    try:
        w, x, y, z = (float(v) for v in wxyz)
    except (TypeError, ValueError):
        w = x = y = z = math.nan
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (n > 0 and math.isfinite(n)):
        raise ParameterError("gizmo orientation must be a finite non-zero quaternion", "gizmo")
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def R_to_quat(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix, for the gizmo and the animation
    (Shepperd's method, scalar code: viser.transforms.SO3.from_matrix costs ~0.2 ms per call
    in numpy overhead)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = R.tolist()
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _joint_goal(inputs: Mapping[str, Any], robot: Robot) -> np.ndarray:
    goal = robot.home.copy()
    for j in range(min(robot.nv, MAX_JOINTS)):
        unit, f = target_unit(robot, j)
        lo, hi = target_range(robot, j)
        raw = inputs.get(target_key(j))
        if raw is None:
            continue
        name = f"target of joint {robot.joint_names[j]!r}"
        x = _number(name, raw, unit=unit, low=round(lo, 4), high=round(hi, 4), low_open=False)
        goal[j] = x * f
    return goal


@functools.lru_cache(maxsize=64)
def _inertia_range(robot: Robot, drives: tuple[Drive, ...]) -> tuple[np.ndarray, np.ndarray]:
    from ..arm import inertia_range

    return inertia_range(robot, drives, samples=96)


def _inertia_md(robot: Robot, drives: tuple[Drive, ...], start: np.ndarray, goal: np.ndarray):
    from ..arm import effective_inertia

    Js = effective_inertia(robot, start, drives)
    Jg = effective_inertia(robot, goal, drives)
    lo, hi = _inertia_range(robot, drives)
    rows = [
        "Effective joint inertia D_ii(θ) + N² J_m (176.1 at the joint) [kg m²]:",
        "",
        "| joint | home | target | range over θ | max/min | rotor N² J_m |",
        "|---|---|---|---|---|---|",
    ]
    for j, name in enumerate(robot.joint_names):
        rot = drives[j].reflected_inertia
        ratio = hi[j] / lo[j] if lo[j] > 0 else math.inf
        rows.append(
            f"| {_esc(name)} | {Js[j]:.4g} | {Jg[j]:.4g} | {lo[j]:.4g} … {hi[j]:.4g} | "
            f"{ratio:.3g} | {100 * rot / hi[j]:.3g} % |"
        )
    worst = float(np.max(hi / np.maximum(lo, 1e-300)))
    rows.append("")
    rows.append(
        f"<small>The independent-joint design treats each D_ii as constant; the largest "
        f"variation here is {worst:.3g}x. A high gear ratio N hides it behind the rotor's "
        "N² J_m; a low one lets the coupling act as a large disturbance.</small>"
    )
    return "\n".join(rows), worst


def _controller(inputs: Mapping[str, Any], kind: str, spec: Spec) -> tuple[Any, dict[str, Any]]:
    from ..arm import Cartesian, ComputedTorque, IndependentJoint, ModelError

    info: dict[str, Any] = {}
    if kind == "independent_joint":
        structure = str(inputs.get("ij_structure", "PD")).strip().upper()
        if structure not in CONTROLLERS:
            raise ParameterError(
                f"independent-joint structure must be one of {', '.join(CONTROLLERS)} "
                f"(got {structure!r})",
                "ij_structure",
            )
        info["structure"] = structure
        return IndependentJoint(spec=spec, controller=structure), info
    payload = _number(
        "payload error", inputs.get("payload_error_pct", 0.0), unit="%", low=-100, high=1000
    )
    inertia = _number(
        "inertia error", inputs.get("inertia_error_pct", 0.0), unit="%", low=-100, high=1000
    )
    err = ModelError(inertia=inertia, payload=payload)
    info["payload_error"] = payload
    info["inertia_error"] = inertia
    if kind == "computed_torque":
        mode = _choice("ct_mode", inputs.get("ct_mode"), "computed-torque form")
        info["ct_mode"] = mode
        return ComputedTorque(mode=mode, spec=spec, model_error=err), info  # type: ignore[arg-type]
    inverse = _choice("cart_inverse", inputs.get("cart_inverse"), "Jacobian inverse")
    damping = _number("damping", inputs.get("damping", 0.05), low=0, low_open=False, high=10)
    pe = _choice("position_error", inputs.get("position_error"), "position error")
    info.update(inverse=inverse, position_error=pe, damping=damping)
    ctrl = Cartesian(
        spec=spec,
        inverse=inverse,  # type: ignore[arg-type]
        damping=damping,
        position_error=pe,  # type: ignore[arg-type]
        model_error=err,
    )
    return ctrl, info


def _controller_md(plan: ArmPlan, law: Any, info: dict[str, Any], spec: Spec) -> str:
    robot = plan.robot
    lines: list[str] = []
    if plan.kind == "independent_joint":
        lines.append(
            f"**Independent joint {info['structure']}** (176.4): each joint designed as the "
            "single-joint plant of the Design tab with J_l = D_ii(θ) at the start, "
            "e_m = N K(s) (θ_d − θ); coupling acts as a disturbance."
        )
        lines += [
            "",
            "| joint | K_p [V/rad] | K_D [V s/rad] | K_I [V/(rad s)] |",
            "|---|---|---|---|",
        ]
        for name, g in zip(robot.joint_names, law.gains, strict=True):
            lines.append(f"| {_esc(name)} | {g.Kp:.4g} | {g.Kd:.4g} | {g.Ki:.4g} |")
        lines.append("")
        lines.append("<small>Gains act on the motor angle θ_m = N θ (176.1).</small>")
        return "\n".join(lines)
    kp, kd = spec.wn**2, 2.0 * spec.zeta * spec.wn
    if plan.kind == "computed_torque":
        if info["ct_mode"] == "inverse_dynamics":
            lines.append(
                "**Computed torque, inverse dynamics** (176.50): τ = D(θ) v + C + G + F with "
                "v = θ_d'' + K_D ė + K_P e, so ë + K_D ė + K_P e = 0 (176.51) if the model is "
                "exact."
            )
        else:
            lines.append(
                "**Computed torque, feedforward** (176.49 on the desired path): "
                "τ = D(θ_d) θ_d'' + C(θ_d, θ_d') + G(θ_d) + F(θ_d') + D̄ (K_P e + K_D ė)."
            )
    else:
        inv = dict(INVERSE_CHOICES)[info["inverse"]]
        pe = dict(POSITION_ERRORS)[info["position_error"]]
        lines.append(
            "**Cartesian control** (176.52-176.53): θ'' = J# [ẍ_d + K_D ė + K_P e − J̇ θ̇], "
            f"τ = D θ'' + C + G + F, with {_esc(pe)} and e_o = ½(n×n_d + s×s_d + a×a_d); "
            f"J# = {_esc(inv)}."
        )
        if info["position_error"] == "theta_d - theta":
            lines.append(
                "\n⚠ The printed e_p = θ_d − θ subtracts joint angles from a position: the "
                "arm does not converge to the goal (errata)."
            )
    lines += [
        "",
        "| | |",
        "|---|---|",
        f"| K_P = ω_nd² | {kp:.5g} 1/s² |",
        f"| K_D = 2 ζ_d ω_nd | {kd:.5g} 1/s |",
        f"| model error: payload / all links | {info['payload_error']:+.3g} % / "
        f"{info['inertia_error']:+.3g} % |",
    ]
    return "\n".join(lines)


CHART_SCALE = 1000.0
"""The tracking-error chart shows mrad and mm (errors of a good controller are far below 1 rad
or 1 m, and uPlot's axis prints two decimals)."""


def error_labels(kind: str, labels: Sequence[str]) -> tuple[str, ...]:
    """Chart labels of the tracking-error columns with their units (mrad, mm)."""
    if kind != "cartesian":
        return tuple(f"{name} [mrad]" for name in labels)
    return tuple(f"e_{a} [{'mm' if a in ('x', 'y', 'z') else 'mrad'}]" for a in labels)


def chart_columns(t: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, ...]:
    """Chart data (t [s], e_1, ... in mrad or mm) from errors E [rad or m], NaN-free."""
    E = np.asarray(E, dtype=float) * CHART_SCALE
    cols = [np.asarray(t, dtype=float)]
    cols += [np.where(np.isfinite(E[:, c]), E[:, c], 0.0) for c in range(E.shape[1])]
    return tuple(cols)


def manipulability_along(robot: Robot, thetas: np.ndarray) -> np.ndarray:
    """Manipulability of the robot's task Jacobian at each configuration (rows of thetas)."""
    from ..arm import jacobian, manipulability

    rows = _task_rows(robot)
    return np.array([manipulability(jacobian(robot, th)[rows]) for th in thetas])


def _result_md(
    plan: ArmPlan, traj: Trajectory, names: dict[str, Any], warnings: Sequence[str]
) -> str:
    unit = "m or rad" if plan.kind == "cartesian" else "rad"
    lines = [
        f"Preview: Reset then Play runs this move from home ({plan.move_time:g} s + "
        f"{SETTLE_TIME:g} s hold).",
        "",
        "| | |",
        "|---|---|",
        f"| largest tracking error | {names['max_error']:.3g} {unit} |",
        f"| final tracking error | {names['final_error']:.3g} {unit} |",
        f"| end-effector error (largest / final) | {names['max_ee_error']:.3g} m / "
        f"{names['final_ee_error']:.3g} m |",
        f"| smallest manipulability on the way | {names['min_manipulability']:.3g} |",
    ]
    if traj.failure is not None:
        lines.append(f"\n⚠ **{_esc(str(traj.failure))}**")
    if names["near_singular"]:
        lines.append(
            "\n⚠ **Near a singularity**: the manipulability falls below "
            f"{plan.robot.info.singularity_warning:g} on this move; the Jacobian is losing "
            "rank (use the SR inverse or damped least squares)."
        )
    if warnings:
        lines.append("")
        lines += [f"- ⚠ {_esc(w)}" for w in warnings[:8]]
        if len(warnings) > 8:
            lines.append(f"- … and {len(warnings) - 8} more")
    return "\n".join(lines)


def compute_arm(inputs: Mapping[str, Any], robot: Robot, *, preview: bool = True) -> ArmFrame:
    """One arm frame from the newest panel values (keys :data:`ARM_INPUTS`, defaults
    :func:`arm_defaults`), for ``robot``.

    Never raises a :class:`~robolab.errors.RobolabError`: each one becomes a message in
    ``ArmFrame.errors`` ("arm" for controller and drive inputs, "target" for targets and the
    path) and no plan is made. ``preview=False`` skips the preview simulation (readouts and
    the plan only); :func:`preview_arm` adds it to such a frame later.
    """

    errors: dict[str, str] = {}
    values = {**arm_defaults(robot), **{k: v for k, v in inputs.items() if v is not None}}
    names: dict[str, Any] = dict.fromkeys(ARM_NAMES)
    names["robot"] = robot.name
    names["ok"] = False
    spec = drives = ctrl = None
    info: dict[str, Any] = {}
    kind = ""
    try:
        kind = _choice("arm_controller", values.get("arm_controller"), "arm controller")
        names["controller"] = kind
        pct = _number(
            "arm overshoot", values.get("arm_overshoot_pct"), unit="%", high=100, high_open=True
        )
        ts = _number("arm settling time", values.get("arm_settling_time"), unit="s", high=1e3)
        spec = Spec(overshoot=pct / 100.0, settling_time=ts)
        N = _number("gear ratio N", values.get("gear_ratio"), low=1, low_open=False, high=1e5)
        names["gear_ratio"] = N
        drives = _drives(robot, N, bool(values.get("saturate", True)))
        ctrl, info = _controller(values, kind, spec)
        names.update({k: info.get(k) for k in ("structure", "ct_mode", "payload_error")})
        names["inertia_error"] = info.get("inertia_error")
        names["inverse"] = info.get("inverse")
        names["position_error"] = info.get("position_error")
        if kind != "independent_joint":
            names["Kp"], names["Kd"] = spec.wn**2, 2.0 * spec.zeta * spec.wn
    except RobolabError as exc:
        errors["arm"] = str(exc)
    theta_goal = p_goal = R_goal = None
    path = ""
    move_time = speed = math.nan
    warnings: list[str] = []
    try:
        mode = _choice("target_mode", values.get("target_mode"), "target mode")
        path = _choice("path", values.get("path"), "path")
        names["target_mode"], names["path"] = mode, path
        move_time = _number("move time", values.get("move_time"), unit="s", high=60)
        speed = _number("playback speed", values.get("speed", 1.0), high=10)
        theta_goal = _joint_goal(values, robot)
        if mode == "gizmo" and values.get("gizmo_position") is not None:
            try:
                pos = np.array(values["gizmo_position"], dtype=float).reshape(-1)
            except (TypeError, ValueError):
                pos = np.full(1, np.nan)
            if pos.shape != (3,) or not np.all(np.isfinite(pos)) or np.abs(pos).max() > 100:
                raise ParameterError(
                    f"gizmo position must be 3 finite numbers within 100 m (got {pos.tolist()})",
                    "gizmo",
                )
            R_g = _quat_to_R(values.get("gizmo_wxyz") or (1.0, 0.0, 0.0, 0.0))
            theta_goal, res = inverse_kinematics(robot, pos, R_g, theta_goal)
            if res > 1e-4:
                warnings.append(
                    f"the gizmo pose is out of reach (inverse kinematics residual {res:.3g}); "
                    "the joint target is the nearest configuration found"
                )
            p_goal, R_goal = pos, R_g
        else:
            p_goal, R_goal = _ee(robot, theta_goal)
    except RobolabError as exc:
        errors["target"] = str(exc)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        errors["target"] = f"cannot reach this target ({type(exc).__name__}: {exc})"
    if errors or drives is None or ctrl is None or theta_goal is None:
        return ArmFrame(errors=errors, names=names)
    plan = ArmPlan(
        robot=robot,
        drives=drives,
        controller=ctrl,
        kind=kind,
        theta_goal=theta_goal,
        p_goal=np.asarray(p_goal, dtype=float),
        R_goal=np.asarray(R_goal, dtype=float),
        path=path,
        move_time=move_time,
        speed=speed,
        start=robot.home.copy(),
    )
    try:
        law = ctrl.make(robot, drives, 1e-3, plan.start.copy())
        warnings = [*law.warnings, *warnings]
        controller_md = _controller_md(plan, law, info, spec)  # type: ignore[arg-type]
        inertia_md, worst = _inertia_md(robot, drives, plan.start, theta_goal)
        names["inertia_ratio"] = worst
    except RobolabError as exc:
        return ArmFrame(errors={"arm": str(exc)}, names=names)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        msg = f"cannot design this controller ({type(exc).__name__}: {exc})"
        return ArmFrame(errors={"arm": msg}, names=names)
    frame = ArmFrame(
        plan=plan,
        controller_md=controller_md,
        inertia_md=inertia_md,
        warnings=tuple(warnings),
        names=names,
    )
    return preview_arm(frame) if preview else frame


def preview_arm(frame: ArmFrame) -> ArmFrame:
    """The preview stage of :func:`compute_arm` on a frame it made with ``preview=False``
    (its plan, readouts and warnings): simulate the plan's move once and add the results.
    A frame without a plan comes back as it is."""
    from ..arm import simulate

    plan = frame.plan
    if plan is None:
        return frame
    names = dict(frame.names)
    try:
        ref = build_reference(plan, plan.start, 0.0)
        duration = (0.0 if plan.path == "step" else plan.move_time) + SETTLE_TIME
        traj = simulate(
            plan.robot, plan.controller, ref, duration, drives=plan.drives, theta0=plan.start
        )
    except RobolabError as exc:
        return ArmFrame(errors={"target": str(exc)}, names=names)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        msg = f"cannot simulate this move ({type(exc).__name__}: {exc})"
        return ArmFrame(errors={"target": msg}, names=names)
    return _preview_frame(frame, ref, traj, names)


def _preview_frame(frame: ArmFrame, ref: Any, traj: Trajectory, names: dict[str, Any]) -> ArmFrame:
    from ..arm import ee_path

    plan = frame.plan
    assert plan is not None
    warnings = frame.warnings
    robot = plan.robot
    n = len(traj)
    idx = thin_indices(n, PREVIEW_POINTS)
    E = np.asarray(traj.errors, dtype=float)
    if n == 0:
        E = np.zeros((0, len(traj.error_labels)))
    finite = E[np.all(np.isfinite(E), axis=1)] if n else E
    absE = np.abs(finite)
    names["max_error"] = float(absE.max()) if absE.size else math.nan
    names["final_error"] = float(absE[-1].max()) if absE.size else math.nan
    names["rms_error"] = float(np.sqrt(np.mean(finite**2))) if absE.size else math.nan
    # End-effector error on the chart's samples (forward kinematics is lazy per sample).
    sub = traj.q[idx]
    fk = np.array([_ee(robot, th)[0] for th in sub]) if n else np.zeros((0, 3))
    if traj.p_des is not None:
        pd = traj.p_des[idx]
    else:
        pd = np.array([_ee(robot, th)[0] for th in traj.q_des[idx]]) if n else np.zeros((0, 3))
    ee_err = np.linalg.norm(pd - fk, axis=1) if n else np.zeros(0)
    ok_rows = np.isfinite(ee_err)
    names["max_ee_error"] = float(ee_err[ok_rows].max()) if ok_rows.any() else math.nan
    names["final_ee_error"] = float(ee_err[ok_rows][-1]) if ok_rows.any() else math.nan
    names["diverged"] = traj.failure is not None
    names["saturated"] = bool(np.any(traj.saturated))
    w = manipulability_along(robot, sub[np.all(np.isfinite(sub), axis=1)]) if n else np.zeros(0)
    names["min_manipulability"] = float(w.min()) if w.size else math.nan
    names["near_singular"] = bool(w.size and w.min() < robot.info.singularity_warning)
    all_warn = [*warnings, *(x for x in traj.warnings if x not in warnings)]
    names["n_warnings"] = len(all_warn)
    names["ok"] = traj.failure is None
    result_md = _result_md(plan, traj, names, all_warn)  # NaN readouts show as "nan"
    for k in ("max_error", "final_error", "rms_error", "max_ee_error", "final_ee_error"):
        if not math.isfinite(names[k]):
            names[k] = None
    if names["min_manipulability"] is not None and not math.isfinite(names["min_manipulability"]):
        names["min_manipulability"] = None
    plot = None
    labels = error_labels(plan.kind, traj.error_labels)
    if idx.size > 2:
        plot = chart_columns(traj.t[idx], E[idx])
    desired = ee_path(robot, ref, np.linspace(0, plan.move_time, 60))
    return ArmFrame(
        plan=plan,
        controller_md=frame.controller_md,
        inertia_md=frame.inertia_md,
        result_md=result_md,
        warnings=tuple(all_warn),
        plot=plot,
        labels=labels,
        desired_path=desired,
        names=names,
        failure=str(traj.failure) if traj.failure is not None else "",
    )
