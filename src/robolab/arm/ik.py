"""Inverse kinematics: joint coordinates that put the end effector at a pose.

Damped least squares with a damping that fades near the goal (Levenberg-Marquardt), kept
inside the joint limits, with restarts from a fixed random sequence when the seed leads into
a local minimum. The errors are those of the Cartesian controller of section 176.6 (errata:
e_p = p_d - p), with the rotation vector of R_d R^T in place of e_o beyond small angles.
"""

from __future__ import annotations

import math

import numpy as np

from .kinematics import ee_pose, jacobian, rotation_log, task_indices
from .robots import Robot

__all__ = ["IK_TOL", "inverse_kinematics", "task_rows"]

IK_TOL = 1e-6
"""Inverse-kinematics residual accepted as converged [m, rad]."""


def task_rows(robot: Robot) -> np.ndarray:
    """Rows of the 6-row task Jacobian the robot's Cartesian control uses (its task axes)."""
    from .controllers import Cartesian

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
    rows = task_rows(robot)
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
