"""Trajectory planner: boundary conditions and derivatives against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robolab.arm as arm
from robolab.errors import ParameterError

vec3 = st.lists(st.floats(-1, 1), min_size=3, max_size=3)


def _fd(f, t, h=1e-6):
    return (f(t + h) - f(t - h)) / (2 * h)


@settings(max_examples=30, deadline=None)
@given(vec3, vec3, st.floats(0.2, 5.0), st.floats(-1.0, 1.0))
def test_quintic_rest_to_rest_and_derivatives(a, b, T, t0):
    """JointQuintic starts and ends at rest; qd, qdd are the derivatives of q."""
    ref = arm.JointQuintic(a, b, duration=T, t_start=t0)
    s = ref.sample(np.array([t0 - 1.0, t0, t0 + T, t0 + T + 1.0]))
    np.testing.assert_allclose(s.q[[0, 1]], [a, a], atol=1e-12)
    np.testing.assert_allclose(s.q[[2, 3]], [b, b], atol=1e-12)
    np.testing.assert_allclose(s.qd, 0.0, atol=1e-12)
    np.testing.assert_allclose(s.qdd, 0.0, atol=1e-12)
    t = t0 + np.linspace(0.05, 0.95, 7) * T
    np.testing.assert_allclose(ref.sample(t).qd, _fd(lambda x: ref.sample(x).q, t), atol=1e-6)
    np.testing.assert_allclose(ref.sample(t).qdd, _fd(lambda x: ref.sample(x).qd, t), atol=1e-5)


def test_quintic_peak_speed():
    """The quintic's peak speed is 15/8 of the mean speed, at mid-move."""
    ref = arm.JointQuintic([0.0], [1.0], duration=2.0)
    s = ref.sample(np.linspace(0, 2, 2001))
    assert s.qd.max() == pytest.approx(15 / 8 * 0.5, rel=1e-9)
    assert s.t[np.argmax(s.qd)] == pytest.approx(1.0)


def test_joint_path_through_waypoints_c2():
    """JointPath passes through its waypoints, at rest at both ends, with continuous qdd."""
    w = np.array([[0.0, 0.0], [0.5, -0.3], [1.0, 0.2], [0.2, 0.4]])
    times = [0.0, 1.0, 1.5, 3.0]
    ref = arm.JointPath(w, times)
    np.testing.assert_allclose(ref.sample(np.array(times)).q, w, atol=1e-12)
    ends = ref.sample(np.array([0.0, 3.0]))
    np.testing.assert_allclose(ends.qd, 0.0, atol=1e-12)
    t = np.array([1.0, 1.5])
    eps = 1e-7
    np.testing.assert_allclose(ref.sample(t - eps).qdd, ref.sample(t + eps).qdd, atol=1e-5)
    tt = np.linspace(0.1, 2.9, 9)
    np.testing.assert_allclose(ref.sample(tt).qd, _fd(lambda x: ref.sample(x).q, tt), atol=1e-6)


def test_joint_step_jumps_at_t_step():
    """JointStep holds q_start before t_step and q_goal from t_step on."""
    ref = arm.JointStep([0.0, 1.0], [0.5, -1.0], t_step=0.2)
    s = ref.sample(np.array([0.0, 0.199, 0.2, 1.0]))
    np.testing.assert_array_equal(s.q, [[0, 1], [0, 1], [0.5, -1], [0.5, -1]])
    assert not s.qd.any() and not s.qdd.any()


@settings(max_examples=25, deadline=None)
@given(vec3, vec3, vec3, st.floats(0.3, 3.0))
def test_cartesian_line_is_straight_with_slerp(p0, p1, rv, T):
    """CartesianLine stays on the segment; R slerps to the goal; v, w are the derivatives."""
    R0 = pin.exp3(np.array([0.1, 0.2, -0.3]))
    R1 = pin.exp3(np.array(rv)) @ R0
    ref = arm.CartesianLine((np.array(p0), R0), (np.array(p1), R1), duration=T)
    t = np.linspace(0, T, 11)
    s = ref.sample(t)
    d = np.array(p1) - np.array(p0)
    # every point is p0 + lambda d with lambda in [0, 1]
    if np.linalg.norm(d) > 1e-6:
        lam = (s.p - p0) @ d / (d @ d)
        np.testing.assert_allclose(s.p, np.array(p0) + lam[:, None] * d, atol=1e-9)
        assert lam.min() >= -1e-12 and lam.max() <= 1 + 1e-12
    np.testing.assert_allclose(s.R[0], R0, atol=1e-9)
    np.testing.assert_allclose(s.R[-1], R1, atol=1e-9)
    for Rk in s.R:
        np.testing.assert_allclose(Rk.T @ Rk, np.eye(3), atol=1e-9)
    # linear velocity and world angular velocity against finite differences
    tm = np.linspace(0.1, 0.9, 5) * T
    h = 1e-6
    sp, sm, s0 = ref.sample(tm + h), ref.sample(tm - h), ref.sample(tm)
    np.testing.assert_allclose(s0.v[:, :3], (sp.p - sm.p) / (2 * h), atol=1e-6)
    w_fd = np.array([pin.log3(a @ b.T) / (2 * h) for a, b in zip(sp.R, sm.R, strict=True)])
    np.testing.assert_allclose(s0.v[:, 3:], w_fd, atol=1e-5)
    np.testing.assert_allclose(s0.a, (sp.v - sm.v) / (2 * h), atol=1e-4)


def test_cartesian_line_goal_position_keeps_orientation():
    """A bare goal position keeps the start orientation."""
    R0 = pin.exp3(np.array([0.0, 0.4, 0.0]))
    ref = arm.CartesianLine(arm.Pose([0, 0, 0], R0), [0.1, 0.0, 0.2], duration=1.0)
    s = ref.sample(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(s.R, np.broadcast_to(R0, (3, 3, 3)), atol=1e-12)
    np.testing.assert_allclose(s.v[:, 3:], 0.0, atol=1e-12)


def test_cartesian_path_through_positions():
    """CartesianPath passes through its waypoint positions and is at rest at the ends."""
    P = np.array([[0.5, 0.0, 0.5], [0.6, 0.1, 0.4], [0.5, 0.2, 0.5]])
    ref = arm.CartesianPath(P, [0.0, 1.0, 2.0])
    s = ref.sample(np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(s.p, P, atol=1e-12)
    np.testing.assert_allclose(s.v[[0, 2]], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (
            lambda: arm.JointQuintic([0, 0], [1, 1, 1], duration=1.0),
            "q_goal must have 2 entries like q_start (got 3)",
        ),
        (
            lambda: arm.JointQuintic([0], [1], duration=0.0),
            "duration must be a finite number in (0, 1e+06] s (got 0)",
        ),
        (
            lambda: arm.JointHold([0.0, float("nan")]),
            "q must be a non-empty vector of finite numbers [rad or m] (got [0.0, nan])",
        ),
        (
            lambda: arm.JointPath([[0.0], [1.0]], [0.0, 0.0]),
            "times must be strictly increasing (got [0.0, 0.0])",
        ),
        (
            lambda: arm.JointPath([[0.0], [1.0]], [0.0]),
            "times must have 2 entries, one per waypoint (got 1)",
        ),
        (
            lambda: arm.CartesianHold(arm.Pose([0, 0, 0], np.diag([1.0, 1.0, -1.0]))),
            "rotation must be a rotation matrix (orthonormal, det = +1)",
        ),
        (
            lambda: arm.CartesianHold([0.0, 1.0]),
            "position must have 3 entries [m] (got 2)",
        ),
    ],
)
def test_reference_validation_messages(build, message):
    """Bad reference inputs raise ParameterError with the exact message."""
    with pytest.raises(ParameterError) as exc:
        build()
    assert str(exc.value) == message


def test_joint_to_cartesian_derivatives(panda):
    """JointToCartesian gives FK(theta_d), J theta_d' and the derivative of that velocity."""
    plan = arm.JointQuintic(panda.home, panda.home + 0.4, duration=1.0)
    ref = arm.JointToCartesian(panda, plan)
    t = np.array([0.2, 0.5, 0.8])
    s = ref.sample(t)
    js = plan.sample(t)
    for i in range(t.size):
        M = arm.ee_pose(panda, js.q[i])
        np.testing.assert_allclose(s.p[i], M.translation, atol=1e-12)
        np.testing.assert_allclose(s.v[i], arm.jacobian(panda, js.q[i]) @ js.qd[i], atol=1e-12)
    h = 1e-6
    fd = (ref.sample(t + h).v - ref.sample(t - h).v) / (2 * h)
    np.testing.assert_allclose(s.a, fd, atol=1e-5)
    np.testing.assert_allclose(arm.ee_path(panda, plan, t), s.p, atol=1e-12)
    np.testing.assert_allclose(arm.ee_path(panda, ref, t), s.p)


def test_cartesian_control_follows_a_joint_space_plan(panda):
    """Cartesian control on a joint-interpolated plan keeps the hand on the planned path."""
    plan = arm.JointQuintic(panda.home, panda.home + 0.4, duration=1.0)
    traj = arm.simulate(panda, arm.Cartesian(), arm.JointToCartesian(panda, plan), 1.5)
    assert traj.ok
    planned = arm.ee_path(panda, plan, traj.t)
    assert np.linalg.norm(traj.ee_position - planned, axis=1).max() < 1e-3
