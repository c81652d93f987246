"""The arm's preview: the plan's move simulated ahead, reduced to what the studio shows.

:func:`compute_arm` = :func:`robolab.app.arm_plan.plan_arm` then :func:`preview_arm`: the
move from home simulated with :func:`robolab.arm.simulate` (what Play shows after Reset),
reduced to the tracking-error chart, the planned end-effector path, readouts and the numbers
lesson checks read (:data:`robolab.lessons.context.ARM_NAMES`). Pure (no viser).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import RobolabError
from . import format as fm
from .arm_plan import ArmFrame, build_reference, ee_pose_of, plan_arm
from .plots import thin_indices

if TYPE_CHECKING:
    from ..arm import Robot, Trajectory

__all__ = [
    "CHART_SCALE",
    "PREVIEW_POINTS",
    "SETTLE_TIME",
    "chart_columns",
    "compute_arm",
    "error_labels",
    "manipulability_along",
    "preview_arm",
]

SETTLE_TIME = 1.0
"""Time the preview keeps running after the move ends [s]."""
PREVIEW_POINTS = 400
"""Samples per series of the tracking-error chart."""


def compute_arm(inputs: Mapping[str, Any], robot: Robot, *, preview: bool = True) -> ArmFrame:
    """One arm frame from the newest panel values: the plan (:func:`plan_arm`) and, unless
    ``preview=False``, its preview (:func:`preview_arm`). Never raises a RobolabError."""
    frame = plan_arm(inputs, robot)
    return preview_arm(frame) if preview else frame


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
    from ..arm import jacobian, manipulability, task_rows

    rows = task_rows(robot)
    return np.array([manipulability(jacobian(robot, th)[rows]) for th in thetas])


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
    fk = np.array([ee_pose_of(robot, th)[0] for th in sub]) if n else np.zeros((0, 3))
    if traj.p_des is not None:
        pd = traj.p_des[idx]
    else:
        assert traj.q_des is not None  # a joint reference records q_des, a Cartesian one p_des
        pd = (
            np.array([ee_pose_of(robot, th)[0] for th in traj.q_des[idx]])
            if n
            else np.zeros((0, 3))
        )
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
    failure = str(traj.failure) if traj.failure is not None else ""
    # NaN readouts show as "nan"
    result_md = fm.arm_result_md(
        plan.kind, robot, plan.move_time, SETTLE_TIME, names, failure, all_warn
    )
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
        failure=failure,
    )
