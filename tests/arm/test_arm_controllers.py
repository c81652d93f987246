"""The controllers against their analytic error dynamics (176.51, 176.54) and the core."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
from arm_oracles import discrete_loop, second_order_error

import robolab.arm as arm
from robolab import Spec, design
from robolab.core.analysis import analyze
from robolab.errors import DesignError, ParameterError

SPEC = Spec(overshoot=0.05, settling_time=0.5)


# -- computed torque (176.49-176.51) ---------------------------------------------------------


def _ct_run(robot, dt=1e-3, model_error=None, mode="inverse_dynamics", duration=2.0):
    ref = arm.JointSine(robot.home, 0.2, frequency=0.5)
    e0 = np.linspace(0.05, -0.05, robot.nv)
    ctrl = arm.ComputedTorque(mode=mode, spec=SPEC, model_error=model_error or arm.ModelError())
    traj = arm.simulate(
        robot,
        ctrl,
        ref,
        duration,
        dt=dt,
        integrator="rk4",
        theta0=ref.at(0.0) - e0,
        v0=ref.sample(np.array([0.0])).qd[0],  # e'(0) = 0
    )
    return traj, second_order_error(traj.t, e0, 0.0 * e0, SPEC.zeta, SPEC.wn), e0


def test_computed_torque_error_follows_176_51(panda):
    """Exact model: each joint's error follows e'' + K_D e' + K_P e = 0 (analytic solution)."""
    traj, analytic, e0 = _ct_run(panda)
    assert traj.ok and traj.warnings == ()
    dev = np.abs(traj.errors - analytic).max()
    assert dev < 5e-3 * np.abs(e0).max()  # zero-order hold at 1 kHz: O(dt)
    # the error really is the second-order transient: 5 % overshoot of the initial error
    assert (-traj.errors[:, 0] / e0[0]).max() == pytest.approx(SPEC.overshoot, abs=2e-3)


def test_computed_torque_deviation_is_first_order_in_dt(panda):
    """Halving dt halves the deviation from 176.51: what remains is the 1 kHz hold."""
    devs = []
    for dt in (1e-3, 5e-4):
        traj, analytic, _ = _ct_run(panda, dt=dt, duration=1.0)
        devs.append(np.abs(traj.errors - analytic).max())
    assert devs[0] / devs[1] == pytest.approx(2.0, rel=0.1)


@pytest.mark.parametrize(
    "model_error", [arm.ModelError(inertia=30.0), arm.ModelError(payload=100.0)]
)
def test_model_error_degrades_tracking(panda, model_error):
    """With a wrong model the error leaves 176.51 and the tracking degrades measurably."""
    exact, analytic, _ = _ct_run(panda)
    wrong, _, _ = _ct_run(panda, model_error=model_error)
    late = exact.t > 1.0
    rms_exact = np.sqrt(np.mean(exact.errors[late] ** 2))
    rms_wrong = np.sqrt(np.mean(wrong.errors[late] ** 2))
    assert rms_wrong > 100 * rms_exact
    assert np.abs(wrong.errors - analytic).max() > 20 * np.abs(exact.errors - analytic).max()


def test_feedforward_cancels_coupling(panda):
    """176.49 fed forward on the desired path: starting on it, the arm stays on it."""
    ref = arm.JointQuintic(panda.home, panda.home + 0.5, duration=1.5)
    ff = arm.simulate(panda, arm.ComputedTorque(mode="feedforward", spec=SPEC), ref, 2.0)
    pd_only = arm.simulate(
        panda, arm.ComputedTorque(mode="feedforward", spec=SPEC), arm.JointHold(panda.home), 0.1
    )
    assert pd_only.ok
    assert ff.ok and np.abs(ff.errors).max() < 1e-4
    assert ff.command_unit == "N m"


def test_feedforward_is_needed(panda):
    """Without the 176.49 term (independent PD only) the same move is tracked far worse."""
    ref = arm.JointQuintic(panda.home, panda.home + 0.5, duration=1.5)
    ff = arm.simulate(panda, arm.ComputedTorque(mode="feedforward", spec=SPEC), ref, 2.0)
    ij = arm.simulate(panda, arm.IndependentJoint(), ref, 2.0)
    assert ij.ok
    assert np.abs(ij.errors).max() > 50 * np.abs(ff.errors).max()


def test_computed_torque_gains_from_spec():
    """K_P = w_nd^2 and K_D = 2 zeta_d w_nd (176.17), or the given numbers."""
    Kp, Kd = arm.ComputedTorque(spec=SPEC).gains(3)
    np.testing.assert_allclose(Kp, SPEC.wn**2)
    np.testing.assert_allclose(Kd, 2 * SPEC.zeta * SPEC.wn)
    Kp, Kd = arm.ComputedTorque(Kp=(1, 2, 3), Kd=4).gains(3)
    np.testing.assert_array_equal(Kp, [1, 2, 3])
    np.testing.assert_array_equal(Kd, [4, 4, 4])


# -- Cartesian control (176.52-176.54, errata e_p = p_d - p) ---------------------------------


@pytest.fixture(scope="module")
def errata_case(planar):
    """The errata's 2R example: the target 0.42 m away, 4 s of Cartesian control."""
    theta0 = planar.home
    p0 = arm.ee_pose(planar, theta0).translation
    target = p0 + np.array([0.3, 0.0, -0.3])
    return theta0, target


@pytest.mark.parametrize("inverse", ["inverse", "pinv", "sr"])
def test_cartesian_error_follows_176_54(planar, errata_case, inverse):
    """With e_p = p_d - p the position error follows e'' + K_D e' + K_P e = 0 (2R on x, z)."""
    theta0, target = errata_case
    spec = Spec(0.05, 1.0)
    ctrl = arm.Cartesian(spec=spec, inverse=inverse)
    traj = arm.simulate(
        planar, ctrl, arm.CartesianHold(target), 4.0, theta0=theta0, integrator="rk4"
    )
    assert traj.ok and traj.error_labels == ("x", "z")
    e0 = traj.errors[0]
    np.testing.assert_allclose(e0, (target - arm.ee_pose(planar, theta0).translation)[[0, 2]])
    analytic = second_order_error(traj.t, e0, 0 * e0, spec.zeta, spec.wn)
    assert np.abs(traj.errors - analytic).max() < 3e-3 * np.abs(e0).max()
    dist = np.linalg.norm(traj.ee_position - target, axis=1)
    assert dist[0] == pytest.approx(0.4243, abs=1e-4)
    assert dist[-1] < 1e-6  # errata: 0.44 m -> 1.7e-8 m on their arm


def test_printed_position_error_does_not_converge(planar, errata_case):
    """The chapter's printed e_p = theta_d - theta leaves the 2R far from the target."""
    theta0, target = errata_case
    spec = Spec(0.05, 1.0)
    right = arm.simulate(
        planar, arm.Cartesian(spec=spec), arm.CartesianHold(target), 4.0, theta0=theta0
    )
    printed = arm.simulate(
        planar,
        arm.Cartesian(spec=spec, position_error="theta_d - theta"),
        arm.CartesianHold(target),
        4.0,
        theta0=theta0,
    )
    d_right = np.linalg.norm(right.ee_position[-1] - target)
    d_printed = np.linalg.norm(printed.ee_position[-1] - target)
    assert d_right < 1e-6
    assert d_printed > 0.1  # measured 0.74 m on planar_2r (the errata's arm: 2.93 m)


def test_cartesian_redundant_panda_converges_in_6d(panda):
    """Panda (6 x 7 J, SR inverse): a straight-line move ends on the target pose."""
    M0 = arm.ee_pose(panda, panda.home)
    goal = (M0.translation + np.array([0.1, -0.1, 0.05]), M0.rotation)
    ref = arm.CartesianLine(M0, goal, duration=1.5)
    traj = arm.simulate(panda, arm.Cartesian(spec=SPEC), ref, 3.0)
    assert traj.ok
    assert traj.error_labels == arm.TASK_AXES
    assert np.abs(traj.errors[-1]).max() < 1e-5
    assert np.linalg.norm(traj.ee_position[-1] - goal[0]) < 1e-5
    # the straight line is followed: the actual path stays within 1 mm of the desired one
    assert np.linalg.norm(traj.ee_position - traj.ee_position_des, axis=1).max() < 1e-3


def test_cartesian_inverse_needs_square_jacobian(panda):
    """inverse='inverse' with a 6-row task on a 7-joint arm raises DesignError at setup."""
    ref = arm.CartesianHold(arm.ee_pose(panda, panda.home))
    with pytest.raises(DesignError) as exc:
        arm.simulate(panda, arm.Cartesian(inverse="inverse"), ref, 0.1)
    assert str(exc.value) == (
        "inverse='inverse' needs a square Jacobian; the task has 6 rows and 'panda' 7 joints: "
        "choose 'pinv', 'dls' or 'sr'"
    )


def test_singularity_warning_before_reaching_it(planar):
    """Driving the 2R towards the stretched-out pose warns while the arm is still bent."""
    theta0 = np.array([0.0, 0.8])
    target = np.array([0.95, 0.12, 0.6])  # beyond the 0.9 m reach, straight ahead
    ctrl = arm.Cartesian(spec=Spec(0.05, 1.0), inverse="dls", damping=0.05)
    traj = arm.simulate(planar, ctrl, arm.CartesianHold(target), 3.0, theta0=theta0)
    warn = [w for w in traj.warnings if "singular" in w]
    assert len(warn) == 1
    i = int(np.argmax(traj.manipulability < 0.02))
    assert warn[0] == (
        f"t = {traj.t[i]:.3f} s: manipulability {traj.manipulability[i]:.3g} is below 0.02: "
        "the arm is approaching a singular configuration (the Jacobian is losing rank)"
    )
    assert abs(traj.q[i, 1]) > 0.09  # warned while the elbow was still bent (> 5 degrees)
    assert traj.ok and np.all(np.isfinite(traj.tau))


def test_damped_inverse_survives_the_singularity_inverse_does_not(planar):
    """Through the singular pose dls keeps torques moderate; the plain inverse demands
    thousands of N m and rides the effort limits."""
    theta0 = np.array([0.0, 0.8])
    target = np.array([0.95, 0.12, 0.6])
    runs = {}
    for inv in ("dls", "inverse"):
        ctrl = arm.Cartesian(spec=Spec(0.05, 1.0), inverse=inv, damping=0.05)
        runs[inv] = arm.simulate(planar, ctrl, arm.CartesianHold(target), 3.0, theta0=theta0)
    dls, inv = runs["dls"], runs["inverse"]
    assert dls.ok and inv.ok
    assert np.abs(dls.command).max() < 100 and dls.saturated.mean() < 0.01
    assert np.abs(inv.command).max() > 100 * np.abs(dls.command).max()
    assert inv.saturated.mean() > 0.3


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"inverse": "magic"},
            "inverse must be one of 'inverse', 'pinv', 'dls', 'sr' (got 'magic')",
        ),
        (
            {"position_error": "theta - theta_d"},
            "position_error must be 'p_d - p' (errata) or 'theta_d - theta' (as printed) "
            "(got 'theta - theta_d')",
        ),
        (
            {"axes": ("x", "q")},
            "unknown task axis 'q'; task axes are a subset of x, y, z, rx, ry, rz",
        ),
    ],
)
def test_cartesian_validation(kwargs, message):
    """Bad Cartesian settings raise DesignError with the exact message."""
    with pytest.raises(DesignError) as exc:
        arm.Cartesian(**kwargs)
    assert str(exc.value) == message


def test_gain_validation():
    """A negative gain raises ParameterError naming it; half a gain pair is refused."""
    with pytest.raises(ParameterError) as exc:
        arm.ComputedTorque(Kp=-1.0, Kd=1.0)
    assert str(exc.value) == "Kp must be a finite number in [0, 1e+12] 1/s^2 (got -1)"
    with pytest.raises(DesignError) as exc2:
        arm.ComputedTorque(Kp=1.0).gains(2)
    assert str(exc2.value) == "give both Kp and Kd, or neither (then they come from spec)"


# -- independent joint (176.4) ---------------------------------------------------------------


def _single_setup(single):
    drive = dataclasses.replace(arm.drives_for(single)[0], effort_limit=1e6)
    spec = Spec(0.05, 0.2)
    motor = arm.motor_for_joint(single, 0, np.zeros(1), drive)
    return drive, spec, motor


@pytest.mark.parametrize("controller", ["P", "PD", "PID"])
def test_single_link_is_the_sampled_analysis_loop(single, controller):
    """Single link under independent-joint control = the core's loop sampled at 1 kHz, exactly."""
    drive, spec, motor = _single_setup(single)
    gains = design(motor, spec, controller)
    traj = arm.simulate(
        single,
        arm.IndependentJoint(spec=spec, controller=controller),
        arm.JointStep([0.0], [0.1]),
        1.0,
        drives=drive,
        theta0=[0.0],
        integrator="rk4",
    )
    assert traj.command_unit == "V"
    T, _ = discrete_loop(motor, gains, 1e-3)
    _, y = control.step_response(T, T=traj.t)
    np.testing.assert_allclose(traj.q[:, 0] / 0.1, y, atol=1e-7)


@pytest.mark.parametrize("controller", ["P", "PD", "PID"])
def test_single_link_step_response_matches_the_analysis(single, controller):
    """Independent-joint control of the single link reproduces robolab.analyze's step response
    of the core's loop K(s) G(s) / (1 + K(s) G(s)) (176.8, 176.30, 176.46)."""
    drive, spec, motor = _single_setup(single)
    gains = design(motor, spec, controller)
    analysis = analyze(motor, gains, full=False, t_final=0.6, n_samples=601)
    traj = arm.simulate(
        single,
        arm.IndependentJoint(spec=spec, controller=controller),
        arm.JointStep([0.0], [0.1]),
        0.6,
        drives=drive,
        theta0=[0.0],
        dt=1e-4,  # the sampled loop approaches the continuous one as dt -> 0
        integrator="rk4",
    )
    ys = np.interp(analysis.t, traj.t, traj.q[:, 0] / 0.1)
    np.testing.assert_allclose(ys, analysis.y, atol=5e-3)
    # overshoot (type-1 loop: final value 1) within 0.2 percentage points
    assert (ys.max() - 1.0) * 100 == pytest.approx(analysis.metrics.overshoot * 100, abs=0.2)


def test_independent_joint_gains_use_effective_inertia(planar):
    """The design at theta uses J_l = D_ii(theta): different configurations, different gains."""
    ij = arm.IndependentJoint(spec=Spec(0.05, 0.2))
    drives = arm.drives_for(planar)
    bent = ij.design(planar, drives, np.array([0.0, 2.5]))
    straight = ij.design(planar, drives, np.array([0.0, 0.0]))
    assert straight[0].Kp > bent[0].Kp  # the stretched arm is heavier about the shoulder
    assert straight[1].Kp == pytest.approx(bent[1].Kp)  # D22 is constant


def test_low_gear_ratio_lets_coupling_hurt(planar):
    """The error's departure from the decoupled single-joint prediction (coupling, gravity as a
    disturbance) shrinks as the gear ratio grows."""
    ref = arm.JointQuintic(planar.home, planar.home + np.array([0.8, -0.8]), duration=1.0)
    spec = Spec(0.05, 0.1)
    dev = {}
    for N in (10.0, 300.0):
        drive = arm.Drive(gear_ratio=N, effort_limit=1e4)
        traj = arm.simulate(
            planar, arm.IndependentJoint(spec=spec), ref, 2.0, drives=drive, integrator="rk4"
        )
        d = []
        for j in range(2):
            motor = arm.motor_for_joint(planar, j, planar.home, drive)
            _, S = discrete_loop(motor, design(motor, spec, "PD"), 1e-3)
            _, e_lin = control.forced_response(S, T=traj.t, U=traj.q_des[:, j] - planar.home[j])
            d.append(np.abs(traj.errors[:, j] - e_lin).max())
        dev[N] = np.array(d)
    assert np.all(dev[300.0] < dev[10.0] / 3)


def test_infeasible_design_is_reported(panda):
    """A spec slower than a joint's own damping cannot be met by PD: DesignError names it."""
    with pytest.raises(DesignError) as exc:
        arm.simulate(
            panda, arm.IndependentJoint(spec=Spec(0.05, 2.0)), arm.JointHold(panda.home), 0.1
        )
    assert str(exc.value).startswith("joint 'panda_joint1': K_D = ")
    assert str(exc.value).endswith("relax the spec or use P control")


@pytest.mark.parametrize("inverse", ["pinv", "dls", "sr"])
def test_manipulability_readout_of_a_task_taller_than_the_arm(inverse: str) -> None:
    """Three task rows on a 2-joint arm: the readout is sqrt(det(J^T J)), not det(J J^T) = 0."""
    robot = arm.load_robot("planar_2r")
    theta = robot.home + np.array([0.3, 0.8])
    axes = ("x", "z", "ry")
    ctrl = arm.Cartesian(axes=axes, inverse=inverse)
    hold = arm.CartesianHold(arm.ee_pose(robot, theta))
    traj = arm.simulate(robot, ctrl, hold, 0.01, theta0=theta)
    expected = arm.manipulability(arm.jacobian(robot, theta)[arm.task_indices(axes)])
    assert expected > 0.1
    assert traj.manipulability[0] == pytest.approx(expected, rel=1e-9)
    assert not any("singular" in w for w in traj.warnings)
