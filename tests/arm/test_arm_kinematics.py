"""Jacobians against finite differences, the Cartesian errors, and the Jacobian inverses."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robolab.arm as arm
from robolab.errors import DesignError


def _fd_jacobian(robot: arm.Robot, theta: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences of [p; rotation vector] in world axes, per joint coordinate."""
    J = np.zeros((6, robot.nv))
    M0 = arm.ee_pose(robot, theta)
    for j in range(robot.nv):
        dth = np.zeros(robot.nv)
        dth[j] = h
        Mp = arm.ee_pose(robot, theta + dth)
        Mm = arm.ee_pose(robot, theta - dth)
        J[:3, j] = (Mp.translation - Mm.translation) / (2 * h)
        # world-frame rotation increment: R(theta + h) = exp([w h]x) R(theta)
        wp = pin.log3(Mp.rotation @ M0.rotation.T)
        wm = pin.log3(Mm.rotation @ M0.rotation.T)
        J[3:, j] = (wp - wm) / (2 * h)
    return J


def _random_theta(robot: arm.Robot, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return rng.uniform(lo, hi)


@pytest.mark.parametrize("name", ["single_link", "planar_2r", "panda", "ur5", "kinova", "z1"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_matches_finite_differences(name, seed):
    """J(theta) equals central differences of the forward kinematics (176.53's J)."""
    robot = arm.load_robot(name)
    theta = _random_theta(robot, seed)
    J = arm.jacobian(robot, theta)
    assert J.shape == (6, robot.nv)
    np.testing.assert_allclose(J, _fd_jacobian(robot, theta), atol=2e-7)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.floats(-2.5, 2.5), min_size=7, max_size=7),
    st.lists(st.floats(-2.0, 2.0), min_size=7, max_size=7),
)
def test_jacobian_dot_v_matches_finite_differences(th, v):
    """J'(theta, theta') theta' equals d/dt [J(theta + t theta') theta'] at t = 0 (Panda)."""
    robot = arm.load_robot("panda")
    theta, v = np.array(th), np.array(v)
    h = 1e-6
    fd = (arm.jacobian(robot, theta + h * v) - arm.jacobian(robot, theta - h * v)) @ v / (2 * h)
    np.testing.assert_allclose(arm.jacobian_dot_v(robot, theta, v), fd, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-2.8, 2.8))
def test_planar_manipulability_is_l1_l2_sin_q2(q1, q2):
    """For the planar 2R on (x, z), w = l1 l2 |sin q2| with l1 = 0.5 m, l2 = 0.4 m."""
    robot = arm.load_robot("planar_2r")
    J = arm.jacobian(robot, np.array([q1, q2]))[[0, 2]]
    assert arm.manipulability(J) == pytest.approx(0.2 * abs(np.sin(q2)), abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.floats(1e-4, 1e-2))
def test_orientation_error_small_rotation(axis, angle):
    """e_o = 1/2 (n x n_d + s x s_d + a x a_d) recovers a small world rotation R_d = exp(d) R."""
    a = np.array(axis)
    if np.linalg.norm(a) < 1e-3:
        a = np.array([0.0, 0.0, 1.0])
    d = angle * a / np.linalg.norm(a)
    R = pin.exp3(np.array([0.3, -0.2, 0.5]))
    R_d = pin.exp3(d) @ R
    e = arm.orientation_error(R, R_d)
    # exact: |e_o| = sin(angle) along the axis, so the relative error is O(angle^2)
    np.testing.assert_allclose(e, np.sin(angle) * d / angle, atol=1e-12)
    np.testing.assert_allclose(e, d, atol=angle**3)


def test_task_indices():
    """Task axis names map to rows of [p; o] in canonical order."""
    np.testing.assert_array_equal(arm.task_indices(("z", "x")), [0, 2])
    np.testing.assert_array_equal(arm.task_indices(arm.TASK_AXES), range(6))


@pytest.mark.parametrize(
    ("axes", "message"),
    [
        ((), "task axes must name at least one of x, y, z, rx, ry, rz"),
        (("x", "w"), "unknown task axis 'w'; task axes are a subset of x, y, z, rx, ry, rz"),
        (("x", "x"), "task axes must not repeat (got x, x)"),
    ],
)
def test_task_indices_errors(axes, message):
    """Bad task axes raise DesignError with the exact message."""
    with pytest.raises(DesignError) as exc:
        arm.task_indices(axes)
    assert str(exc.value) == message


def test_inverses_agree_away_from_singularity():
    """inverse, pinv and sr coincide for a well-conditioned square J; dls is damped."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(6, 6)) + 3 * np.eye(6)
    b = rng.normal(size=6)
    x = np.linalg.solve(J, b)
    for method in ("inverse", "pinv", "sr"):
        np.testing.assert_allclose(arm.solve_task(J, b, method, threshold=1e-6), x, rtol=1e-9)
    lam = 0.1
    dls = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), b)
    np.testing.assert_allclose(arm.solve_task(J, b, "dls", damping=lam), dls)
    assert np.linalg.norm(arm.solve_task(J, b, "dls", damping=lam)) < np.linalg.norm(x)


def test_redundant_pinv_is_minimum_norm(panda):
    """On the 6 x 7 Panda Jacobian, pinv solves J x = b with the least-norm x."""
    J = arm.jacobian(panda, panda.home)
    b = np.array([0.1, -0.2, 0.05, 0.3, 0.0, -0.1])
    x = arm.solve_task(J, b, "pinv")
    np.testing.assert_allclose(J @ x, b, atol=1e-12)
    null = np.linalg.svd(J)[2][-1]  # J null = 0
    assert abs(x @ null) < 1e-12


def test_damped_inverses_bounded_at_singularity(planar):
    """At the stretched-out 2R (singular), dls and sr stay bounded; inverse fails."""
    J = arm.jacobian(planar, np.array([0.2, 0.0]))[[0, 2]]
    b = np.array([0.0, 1.0])
    for method in ("dls", "sr"):
        x = arm.solve_task(J, b, method, damping=0.05, threshold=0.02)
        assert np.all(np.isfinite(x)) and np.linalg.norm(x) < 100
    try:
        x = arm.solve_task(J, b, "inverse")
    except np.linalg.LinAlgError:
        return
    assert np.linalg.norm(x) > 1e8


def test_inverse_needs_square_jacobian(panda):
    """The plain inverse on a 6 x 7 Jacobian raises DesignError naming the alternatives."""
    J = arm.jacobian(panda, panda.home)
    with pytest.raises(DesignError) as exc:
        arm.solve_task(J, np.zeros(6), "inverse")
    assert str(exc.value) == (
        "inverse='inverse' needs a square Jacobian; the task has 6 rows and the robot 7 "
        "joints: choose 'pinv', 'dls' or 'sr'"
    )


def test_kinematics_thread_safe_on_a_shared_robot(panda):
    """Threads sharing one Robot get the same Jacobians as a serial loop (per-thread Data)."""
    from concurrent.futures import ThreadPoolExecutor

    thetas = [_random_theta(panda, s) for s in range(64)]
    serial = [arm.jacobian(panda, th) for th in thetas]
    with ThreadPoolExecutor(max_workers=8) as pool:
        threaded = list(pool.map(lambda th: arm.jacobian(panda, th), thetas * 4))
    for i, J in enumerate(threaded):
        np.testing.assert_array_equal(J, serial[i % 64])


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-3, 3), min_size=3, max_size=3),
    st.lists(st.floats(-3, 3), min_size=3, max_size=3),
)
def test_orientation_error_is_the_chapter_sum(a, b):
    """orientation_error equals 1/2 (n x n_d + s x s_d + a x a_d) column by column."""
    R, R_d = pin.exp3(np.array(a)), pin.exp3(np.array(b))
    direct = 0.5 * sum(np.cross(R[:, i], R_d[:, i]) for i in range(3))
    np.testing.assert_allclose(arm.orientation_error(R, R_d), direct, atol=1e-12)
