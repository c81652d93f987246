"""Forward kinematics, Jacobians, the Cartesian errors of 176.53 and Jacobian inverses.

Conventions (section 176.6): the end-effector pose is a position p [m] and a rotation matrix
R = [n s a] whose columns are the normal, sliding and approach vectors. Velocities are
x' = [p'; w] (linear velocity of the frame origin and angular velocity, both in world
coordinates), so x' = J(theta) theta' with J = pinocchio's frame Jacobian in
LOCAL_WORLD_ALIGNED, and x'' = J theta'' + J' theta' with J' theta' the frame's classical
acceleration at theta'' = 0.

Errors (errata rows "e_p (text)" and "e_o (text)"):
    e_p = p_d - p                                   (the chapter prints theta_d - theta)
    e_o = 1/2 (n x n_d + s x s_d + a x a_d)         (small-angle rotation error)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pinocchio as pin

from ..errors import DesignError, ParameterError, check_number
from .robots import Robot

__all__ = [
    "INVERSES",
    "TASK_AXES",
    "R_to_quat",
    "ee_pose",
    "jacobian",
    "jacobian_dot_v",
    "manipulability",
    "orientation_error",
    "quat_to_R",
    "rotation_log",
    "solve_task",
    "task_indices",
]

TASK_AXES = ("x", "y", "z", "rx", "ry", "rz")
"""Names of the 6 Cartesian task rows: position x, y, z [m] and rotation about x, y, z [rad]."""

INVERSES = ("inverse", "pinv", "dls", "sr")
"""Jacobian inverses for 176.53: exact inverse (square J), Moore-Penrose pseudo-inverse,
damped least squares, and Nakamura's singularity-robust (SR) inverse."""

Inverse = Literal["inverse", "pinv", "dls", "sr"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def task_indices(axes: Sequence[str]) -> np.ndarray:
    """Row indices into [p; o] (0..5) of task axis names, e.g. ("x", "z") -> [0, 2].

    Raises :class:`DesignError` for an unknown, repeated or empty selection.
    """
    axes = tuple(axes)
    if not axes:
        raise DesignError("task axes must name at least one of x, y, z, rx, ry, rz")
    bad = [a for a in axes if a not in TASK_AXES]
    if bad:
        raise DesignError(
            f"unknown task axis {bad[0]!r}; task axes are a subset of x, y, z, rx, ry, rz"
        )
    if len(set(axes)) != len(axes):
        raise DesignError(f"task axes must not repeat (got {', '.join(axes)})")
    return np.array(sorted(TASK_AXES.index(a) for a in axes), dtype=int)


def ee_pose(robot: Robot, theta: np.ndarray, frame: str | None = None) -> pin.SE3:
    """World pose of the end-effector frame (or ``frame``) at configuration theta."""
    fid = robot.ee_frame_id if frame is None else robot.model.getFrameId(frame)
    q = robot.to_pinocchio(theta)
    data = robot.work_data()
    pin.forwardKinematics(robot.model, data, q)
    return pin.updateFramePlacement(robot.model, data, fid).copy()


def jacobian(robot: Robot, theta: np.ndarray) -> np.ndarray:
    """End-effector Jacobian J(theta), shape (6, nv): rows [p'; w] in world axes (176.53).

    Column j is d[p; o]/d theta_j for joint coordinates theta (for a continuous joint, the
    derivative with respect to its angle).
    """
    q = robot.to_pinocchio(theta)
    J = pin.computeFrameJacobian(robot.model, robot.work_data(), q, robot.ee_frame_id, _LWA)
    # eigenpy hands a 6 x 1 matrix back as shape (6,): keep it two-dimensional.
    return np.array(J).reshape(6, robot.nv)


def jacobian_dot_v(robot: Robot, theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """J'(theta, theta') theta' of 176.53, shape (6,): [p''; w'] when theta'' = 0."""
    q = robot.to_pinocchio(theta)
    v = np.asarray(v, dtype=float)
    data = robot.work_data()
    pin.forwardKinematics(robot.model, data, q, v, np.zeros(robot.nv))
    acc = pin.getFrameClassicalAcceleration(robot.model, data, robot.ee_frame_id, _LWA)
    return np.asarray(acc.vector).copy()


def manipulability(J: np.ndarray) -> float:
    """Yoshikawa's manipulability w = sqrt(det(J J^T)) of a task Jacobian (m x n, m <= n).

    w = 0 exactly at a singular configuration; e.g. for the planar 2R arm on (x, z),
    w = l1 l2 |sin theta_2|.
    """
    J = np.asarray(J, dtype=float)
    # The product of the singular values: equal to sqrt(det(J J^T)) but without the square
    # root amplifying rounding near a singularity.
    return float(np.prod(np.linalg.svd(J, compute_uv=False)))


def orientation_error(R: np.ndarray, R_d: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """e_o = 1/2 (n x n_d + s x s_d + a x a_d) [rad] (section 176.6, errata: correct).

    ``R = [n s a]`` is the actual and ``R_d`` the desired rotation. For R_d = exp([d]x) R and
    small d, e_o ~ d (world axes); in general |e_o| = sin(angle) along the rotation axis.
    ``out`` (3 floats) receives the result without allocating (the 1 kHz Cartesian law).
    """
    # sum_i r_i x d_i = vee(R_d R^T - R R_d^T), since a x b = vee(b a^T - a b^T)
    S = np.asarray(R_d, dtype=float) @ np.asarray(R, dtype=float).T
    if out is None:
        out = np.empty(3)
    out[0] = 0.5 * (S[2, 1] - S[1, 2])
    out[1] = 0.5 * (S[0, 2] - S[2, 0])
    out[2] = 0.5 * (S[1, 0] - S[0, 1])
    return out


def rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector phi with exp([phi]x) = R [rad] (pinocchio's log3)."""
    return np.asarray(pin.log3(np.asarray(R, dtype=float))).copy()


def solve_task(
    J: np.ndarray,
    b: np.ndarray,
    method: Inverse = "dls",
    damping: float = 0.05,
    threshold: float = 1e-3,
) -> np.ndarray:
    """theta'' = J^# b with the chosen inverse J^# of 176.53.

    - ``"inverse"``: J^-1 (J must be square; singular J raises numpy's LinAlgError);
    - ``"pinv"``: Moore-Penrose J^+ (minimum-norm, exact away from singularities);
    - ``"dls"``: damped least squares J^T (J J^T + lambda^2 I)^-1, lambda = ``damping``;
    - ``"sr"``: singularity-robust inverse (Nakamura 1991) J^T (J J^T + k I)^-1 with
      k = damping^2 (1 - w/threshold)^2 when the manipulability w < ``threshold``, else 0:
      exact away from singularities, damped only near them.
    """
    J = np.asarray(J, dtype=float)
    b = np.asarray(b, dtype=float)
    if method == "inverse":
        if J.shape[0] != J.shape[1]:
            raise DesignError(
                f"inverse='inverse' needs a square Jacobian; the task has {J.shape[0]} rows "
                f"and the robot {J.shape[1]} joints: choose 'pinv', 'dls' or 'sr'"
            )
        return np.linalg.solve(J, b)
    if method == "pinv":
        return np.linalg.pinv(J) @ b
    lam = check_number("damping", damping, low=0, low_open=False, high=1e6)
    if method == "dls":
        k = lam * lam
    elif method == "sr":
        thr = check_number("threshold", threshold, low=0, high=1e9)
        w = manipulability(J)
        k = lam * lam * (1.0 - w / thr) ** 2 if w < thr else 0.0
    else:
        raise DesignError(f"inverse must be one of {', '.join(INVERSES)} (got {method!r})")
    JJt = J @ J.T
    JJt[np.diag_indices_from(JJt)] += k
    return J.T @ np.linalg.solve(JJt, b)


def quat_to_R(wxyz: Sequence[float], field: str = "quaternion") -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z), normalised first.

    Raises :class:`~robolab.errors.ParameterError` naming ``field`` for anything that is not
    four finite numbers with a non-zero norm (the gizmo's orientation comes from a browser).
    """
    try:
        w, x, y, z = (float(v) for v in wxyz)
    except (TypeError, ValueError):
        w = x = y = z = math.nan
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (n > 0 and math.isfinite(n)):
        raise ParameterError(f"{field} must be a finite non-zero quaternion", field)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def R_to_quat(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method).

    Scalar code: ``viser.transforms.SO3.from_matrix`` costs ~0.2 ms per call in numpy
    overhead, and the studio converts every moving joint of every animation frame.
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(R, dtype=float).tolist()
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
