"""The arm's plan: arm panel values in, what the live simulation runs out (pure data).

Sections 176.4-176.6 of the chapter on a URDF robot from :mod:`robolab.arm`. From the newest
inputs :func:`plan_arm` checks every arm input against the table (:mod:`robolab.inputs`),
builds the drives, the controller -- independent joint 176.4, computed torque 176.49-176.51,
Cartesian 176.52-176.54 -- the joint target (sliders, or the inverse kinematics of the gizmo
pose) and the end-effector goal, and returns them as an :class:`ArmPlan` inside an
:class:`ArmFrame` with the controller and inertia readouts. :func:`build_reference` turns a
plan into the reference that starts from wherever the arm is now (the live run re-plans from
its current state when a target moves). :mod:`robolab.app.arm_preview` simulates the plan
ahead. Nothing here touches viser; invalid values become messages in ``ArmFrame.errors``.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.specs import Spec
from ..errors import ParameterError, RobolabError
from ..inputs import (
    ARM_INPUTS,
    INPUTS,
    MAX_JOINTS,
    canonical,
    check,
    joint_of,
    target_key,
    target_unit,
)
from ..lessons.context import ARM_NAMES
from . import format as fm

if TYPE_CHECKING:
    from ..arm import Drive, Robot

__all__ = [
    "ARM_DEFAULTS",
    "ArmFrame",
    "ArmPlan",
    "arm_defaults",
    "arm_key",
    "build_reference",
    "default_targets",
    "ee_pose_of",
    "is_arm",
    "is_gizmo_mode",
    "plan_arm",
    "remember_robot",
    "robot_by_name",
]

ARM_DEFAULTS: dict[str, Any] = {k: INPUTS[k].default for k in ARM_INPUTS if joint_of(k) is None}
"""Arm inputs of a new session (targets come from :func:`arm_defaults`)."""

_DEG = math.pi / 180.0


def is_gizmo_mode(value: object) -> bool:
    """Whether a ``target_mode`` value (key or label) is the 3D gizmo; False if unknown."""
    try:
        return canonical("target_mode", value) == "gizmo"
    except KeyError:
        return False


def is_arm(robot: Robot | None) -> bool:
    """Whether ``robot`` gets the multi-joint studio (two or more joints)."""
    return robot is not None and robot.nv >= 2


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


def ee_pose_of(robot: Robot, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position [m], rotation) of the end effector at ``theta``."""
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
        inverse_kinematics,
    )

    robot = plan.robot
    theta_now = np.asarray(theta_now, dtype=float)
    T = plan.move_time
    if plan.kind == "cartesian":
        if plan.path == "line":
            p0, R0 = ee_pose_of(robot, theta_now)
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
    p0, R0 = ee_pose_of(robot, theta_now)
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


def arm_key(inputs: Mapping[str, Any], robot: Robot | None) -> tuple[Any, ...]:
    """Hashable identity of everything :func:`plan_arm` and the preview read (for caching)."""
    vals = tuple((k, repr(inputs.get(k))) for k in ARM_INPUTS)
    giz = (repr(inputs.get("gizmo_position")), repr(inputs.get("gizmo_wxyz")))
    return (id(robot), vals, giz)


def _drives(robot: Robot, gear_ratio: float, saturate: bool) -> tuple[Drive, ...]:
    from ..arm import Drive, drives_for

    base = Drive(gear_ratio=gear_ratio, effort_limit=None if saturate else math.inf)
    return drives_for(robot, base)


def _joint_goal(inputs: Mapping[str, Any], robot: Robot) -> np.ndarray:
    goal = robot.home.copy()
    for j in range(min(robot.nv, MAX_JOINTS)):
        raw = inputs.get(target_key(j))
        if raw is None:
            continue
        goal[j] = check(target_key(j), raw, robot=robot) * target_unit(robot, j)[1]
    return goal


@functools.lru_cache(maxsize=64)
def _inertia_range(robot: Robot, drives: tuple[Drive, ...]) -> tuple[np.ndarray, np.ndarray]:
    from ..arm import inertia_range

    return inertia_range(robot, drives, samples=96)


def _inertia(
    robot: Robot, drives: tuple[Drive, ...], start: np.ndarray, goal: np.ndarray
) -> tuple[str, float]:
    from ..arm import effective_inertia

    lo, hi = _inertia_range(robot, drives)
    md = fm.inertia_table_md(
        robot,
        drives,
        effective_inertia(robot, start, drives),
        effective_inertia(robot, goal, drives),
        lo,
        hi,
    )
    return md, float(np.max(hi / np.maximum(lo, 1e-300)))


def _controller(inputs: Mapping[str, Any], kind: str, spec: Spec) -> tuple[Any, dict[str, Any]]:
    from ..arm import Cartesian, ComputedTorque, IndependentJoint, ModelError

    info: dict[str, Any] = {}
    if kind == "independent_joint":
        raw = inputs.get("ij_structure", "PD")
        structure = check("ij_structure", raw.strip().upper() if isinstance(raw, str) else raw)
        info["structure"] = structure
        return IndependentJoint(spec=spec, controller=structure), info
    payload = check("payload_error_pct", inputs.get("payload_error_pct", 0.0))
    inertia = check("inertia_error_pct", inputs.get("inertia_error_pct", 0.0))
    err = ModelError(inertia=inertia, payload=payload)
    info["payload_error"] = payload
    info["inertia_error"] = inertia
    if kind == "computed_torque":
        mode = check("ct_mode", inputs.get("ct_mode"))
        info["ct_mode"] = mode
        return ComputedTorque(mode=mode, spec=spec, model_error=err), info
    inverse = check("cart_inverse", inputs.get("cart_inverse"))
    damping = check("damping", inputs.get("damping", 0.05))
    pe = check("position_error", inputs.get("position_error"))
    info.update(inverse=inverse, position_error=pe, damping=damping)
    ctrl = Cartesian(
        spec=spec,
        inverse=inverse,
        damping=damping,
        position_error=pe,
        model_error=err,
    )
    return ctrl, info


def _gizmo_goal(
    values: Mapping[str, Any], robot: Robot, seed: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """(theta_goal, p_goal, R_goal, warnings) of the gizmo pose: its inverse kinematics."""
    from ..arm import inverse_kinematics, quat_to_R

    try:
        pos = np.array(values["gizmo_position"], dtype=float).reshape(-1)
    except (TypeError, ValueError):
        pos = np.full(1, np.nan)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)) or np.abs(pos).max() > 100:
        raise ParameterError(
            f"gizmo position must be 3 finite numbers within 100 m (got {pos.tolist()})",
            "gizmo",
        )
    R_g = quat_to_R(values.get("gizmo_wxyz") or (1.0, 0.0, 0.0, 0.0), "gizmo orientation")
    theta_goal, res = inverse_kinematics(robot, pos, R_g, seed)
    warnings = []
    if res > 1e-4:
        warnings.append(
            f"the gizmo pose is out of reach (inverse kinematics residual {res:.3g}); "
            "the joint target is the nearest configuration found"
        )
    return theta_goal, pos, R_g, warnings


def plan_arm(inputs: Mapping[str, Any], robot: Robot) -> ArmFrame:
    """The plan and readouts of one arm frame from the newest inputs (keys
    :data:`robolab.inputs.ARM_INPUTS`, defaults :func:`arm_defaults`), for ``robot``; no
    preview (:func:`robolab.app.arm_preview.preview_arm` adds it).

    Never raises a :class:`~robolab.errors.RobolabError`: each one becomes a message in
    ``ArmFrame.errors`` ("arm" for controller and drive inputs, "target" for targets and the
    path) and no plan is made.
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
        kind = check("arm_controller", values.get("arm_controller"))
        names["controller"] = kind
        pct = check("arm_overshoot_pct", values.get("arm_overshoot_pct"))
        ts = check("arm_settling_time", values.get("arm_settling_time"))
        spec = Spec(overshoot=pct / 100.0, settling_time=ts)
        N = check("gear_ratio", values.get("gear_ratio"))
        names["gear_ratio"] = N
        drives = _drives(robot, N, bool(values.get("saturate", True)))
        ctrl, info = _controller(values, kind, spec)
        for k in ("structure", "ct_mode", "payload_error", "inertia_error", "inverse"):
            names[k] = info.get(k)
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
        mode = check("target_mode", values.get("target_mode"))
        path = check("path", values.get("path"))
        names["target_mode"], names["path"] = mode, path
        move_time = check("move_time", values.get("move_time"))
        speed = check("speed", values.get("speed", 1.0))
        theta_goal = _joint_goal(values, robot)
        if mode == "gizmo" and values.get("gizmo_position") is not None:
            theta_goal, p_goal, R_goal, warnings = _gizmo_goal(values, robot, theta_goal)
        else:
            p_goal, R_goal = ee_pose_of(robot, theta_goal)
    except RobolabError as exc:
        errors["target"] = str(exc)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        errors["target"] = f"cannot reach this target ({type(exc).__name__}: {exc})"
    if errors or drives is None or ctrl is None or theta_goal is None or spec is None:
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
        controller_md = fm.controller_md(kind, robot, law, info, spec)
        inertia_md, worst = _inertia(robot, drives, plan.start, theta_goal)
        names["inertia_ratio"] = worst
    except RobolabError as exc:
        return ArmFrame(errors={"arm": str(exc)}, names=names)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        msg = f"cannot design this controller ({type(exc).__name__}: {exc})"
        return ArmFrame(errors={"arm": msg}, names=names)
    return ArmFrame(
        plan=plan,
        controller_md=controller_md,
        inertia_md=inertia_md,
        warnings=tuple(warnings),
        names=names,
    )
