"""simulate() and the step-wise Simulator: chunks, state, divergence, warnings, bad inputs."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

import robolab.arm as arm
from robolab import Spec
from robolab.errors import ParameterError, SimulationError


def _ref(robot):
    return arm.JointQuintic(robot.home, robot.home + 0.2, duration=0.5)


def test_simulate_shapes_and_times(panda):
    """simulate returns round(duration/dt) + 1 samples at t = k dt with consistent shapes."""
    traj = arm.simulate(panda, arm.ComputedTorque(), _ref(panda), 0.3)
    n = 301
    assert len(traj) == n
    np.testing.assert_allclose(traj.t, np.arange(n) * 1e-3)
    for a in (traj.q, traj.qd, traj.tau, traj.command, traj.errors, traj.q_des, traj.qd_des):
        assert a.shape == (n, 7)
    assert traj.saturated.shape == (n, 7) and traj.saturated.dtype == bool
    assert traj.ee_position.shape == (n, 3) and traj.ee_rotation.shape == (n, 3, 3)
    assert traj.joint_names == panda.joint_names and traj.error_labels == panda.joint_names
    assert traj.manipulability is None and traj.ok and traj.failure is None
    np.testing.assert_allclose(traj.errors, traj.q_des - traj.q)


def test_lazy_ee_fields_are_forward_kinematics(panda):
    """ee_position / ee_position_des are the forward kinematics of q / q_des."""
    traj = arm.simulate(panda, arm.ComputedTorque(), _ref(panda), 0.2)
    for i in (0, 100, 200):
        M = arm.ee_pose(panda, traj.q[i])
        np.testing.assert_allclose(traj.ee_position[i], M.translation, atol=1e-12)
        np.testing.assert_allclose(traj.ee_rotation[i], M.rotation, atol=1e-12)
        Md = arm.ee_pose(panda, traj.q_des[i])
        np.testing.assert_allclose(traj.ee_position_des[i], Md.translation, atol=1e-12)


def test_chunks_equal_one_run(panda):
    """Stepping a Simulator in chunks gives exactly the samples of one simulate() call."""
    ctrl = arm.IndependentJoint()
    whole = arm.simulate(panda, ctrl, _ref(panda), 0.6)
    sim = arm.Simulator(panda, ctrl, _ref(panda))
    parts = [sim.step(n) for n in (1, 99, 250, 250)]
    q = np.vstack([p.q for p in parts])
    cmd = np.vstack([p.command for p in parts])
    np.testing.assert_array_equal(q, whole.q[:600])
    np.testing.assert_array_equal(cmd, whole.command[:600])
    assert sim.t == pytest.approx(0.6)
    np.testing.assert_array_equal(sim.state.q, whole.q[600])


def test_reset_starts_over(panda):
    """reset() returns to t = 0 and the same run repeats bit for bit."""
    sim = arm.Simulator(panda, arm.ComputedTorque(), _ref(panda))
    a = sim.step(200)
    sim.reset()
    assert sim.t == 0.0
    b = sim.step(200)
    np.testing.assert_array_equal(a.q, b.q)


def test_state_snapshot(panda):
    """Simulator.state carries t, q, qd, the last torque and error, and the ee pose."""
    sim = arm.Simulator(panda, arm.ComputedTorque(), _ref(panda))
    s0 = sim.state
    assert s0.t == 0.0 and not s0.tau.any()
    np.testing.assert_array_equal(s0.q, panda.home)
    chunk = sim.step(33)
    s = sim.state
    assert s.t == pytest.approx(0.033)
    np.testing.assert_array_equal(s.tau, chunk.tau[-1])
    np.testing.assert_array_equal(s.error, chunk.errors[-1])
    np.testing.assert_allclose(s.ee_position, arm.ee_pose(panda, s.q).translation)
    assert s.manipulability is None and not s.near_singular and s.failure is None


def test_set_reference_keeps_time_and_state(planar):
    """A new target from the gizmo takes over at the next step; the arm does not jump."""
    hold = arm.CartesianHold(arm.ee_pose(planar, planar.home))
    sim = arm.Simulator(planar, arm.Cartesian(), hold)
    sim.step(100)
    before = sim.state
    goal = before.ee_position + np.array([0.1, 0.0, -0.1])
    sim.set_reference(arm.CartesianLine(before.ee_position, goal, duration=1.0, t_start=sim.t))
    chunk = sim.step(3000)
    np.testing.assert_array_equal(chunk.q[0], before.q)
    assert chunk.t[0] == pytest.approx(0.1)
    assert np.linalg.norm(sim.state.ee_position - goal) < 1e-6
    assert chunk.manipulability is not None and sim.state.manipulability > 0


def test_set_controller_switches_law(planar):
    """set_controller recompiles at the current state; the command unit follows the law."""
    sim = arm.Simulator(planar, arm.ComputedTorque(), arm.JointHold(planar.home))
    assert sim.step(10).command_unit == "N m"
    sim.set_controller(arm.IndependentJoint())
    assert sim.step(10).command_unit == "V"


def test_continuous_joint_robot_simulates(kinova):
    """Kinova (continuous joints as cos, sin in pinocchio) tracks under computed torque."""
    ref = arm.JointQuintic(kinova.home, kinova.home + 0.3, duration=1.0)
    traj = arm.simulate(kinova, arm.ComputedTorque(), ref, 1.5)
    assert traj.ok and np.abs(traj.errors).max() < 1e-3


def _runaway_robot_setup(single):
    drive = arm.Drive(gear_ratio=50, rotor_inertia=5e-5, effort_limit=1e9)
    ctrl = arm.ComputedTorque(Kp=1e8, Kd=0.0)  # w_n dt = 10 >> 2: unstable at 1 kHz
    return drive, ctrl


def test_divergence_stops_with_a_message(single):
    """A diverging run stops early: the trajectory carries a SimulationError message."""
    drive, ctrl = _runaway_robot_setup(single)
    traj = arm.simulate(single, ctrl, arm.JointStep([0.0], [0.1]), 2.0, drives=drive)
    assert not traj.ok
    assert 0 < len(traj) < 2001
    assert np.all(np.isfinite(traj.q)) and np.all(np.abs(traj.qd) <= 100)
    assert isinstance(traj.failure, SimulationError)
    assert re.fullmatch(
        r"simulation diverged at t = \d+\.\d{3} s: joint 'joint1' speed \S+ rad/s exceeds 100 "
        r"rad/s \(runaway\); lower the gains, check the model or use a smaller dt",
        str(traj.failure),
    )
    with pytest.raises(SimulationError):
        traj.raise_for_failure()


def test_simulator_after_divergence_returns_empty_chunks(single):
    """After a divergence step() returns empty chunks with the failure (no crash, no hang)."""
    drive, ctrl = _runaway_robot_setup(single)
    sim = arm.Simulator(single, ctrl, arm.JointStep([0.0], [0.1]), drives=drive)
    first = sim.step(2000)
    assert first.failure is not None
    again = sim.step(33)
    assert len(again) == 0 and again.failure is first.failure
    assert sim.state.failure is first.failure
    sim.reset()
    assert sim.failure is None


def test_saturation_warning(single):
    """A command beyond the effort limit is clipped, flagged per sample and warned once."""
    traj = arm.simulate(
        single, arm.ComputedTorque(spec=Spec(0.05, 0.05)), arm.JointStep([0.0], [1.0]), 0.5
    )
    assert traj.saturated[:, 0].any()
    assert np.abs(traj.tau).max() == pytest.approx(20.0)
    i = int(np.argmax(traj.saturated[:, 0]))
    assert traj.warnings == (
        f"joint 'joint1' reached its effort limit 20 N m at t = {traj.t[i]:.3f} s: the torque "
        "is clipped, so the error dynamics no longer hold",
    )


def test_joint_limit_warning(planar):
    """Leaving the URDF limits is reported once (the simulation does not stop it)."""
    ref = arm.JointQuintic(planar.home, np.array([0.4, 2.9]), duration=0.5)
    traj = arm.simulate(planar, arm.ComputedTorque(), ref, 0.8)
    assert any(
        w.startswith("joint 'elbow' left its limits [-2.8, 2.8] rad at t = ") for w in traj.warnings
    )


def test_design_warnings_reach_the_trajectory(planar):
    """The independent-joint design's warnings (from robolab.design) are passed on."""
    traj = arm.simulate(planar, arm.IndependentJoint(), arm.JointHold(planar.home), 0.01)
    assert traj.warnings and all(w.startswith("joint '") for w in traj.warnings)


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (
            lambda r: arm.simulate(r, arm.ComputedTorque(), arm.JointHold([0.0]), 1.0),
            SimulationError,
            "the reference has 1 joints but 'planar_2r' has 2 (shoulder, elbow)",
        ),
        (
            lambda r: arm.simulate(r, arm.Cartesian(), arm.JointHold([0.0, 0.0]), 1.0),
            SimulationError,
            "Cartesian control follows a Cartesian reference (CartesianHold, CartesianLine, "
            "CartesianPath, JointToCartesian); got JointHold",
        ),
        (
            lambda r: arm.simulate(r, arm.ComputedTorque(), arm.CartesianHold([0, 0, 1]), 1.0),
            SimulationError,
            "ComputedTorque follows a joint-space reference (JointHold, JointStep, JointQuintic, "
            "JointPath, JointSine); got CartesianHold",
        ),
        (
            lambda r: arm.simulate(r, "PD", arm.JointHold([0.0, 0.0]), 1.0),
            SimulationError,
            "controller must be an IndependentJoint, ComputedTorque or Cartesian (got str)",
        ),
        (
            lambda r: arm.simulate(r, arm.ComputedTorque(), arm.JointHold([0.0, 0.0]), 1.0, dt=0.5),
            ParameterError,
            "dt must be a finite number in (0, 0.1] s (got 0.5)",
        ),
        (
            lambda r: arm.simulate(r, arm.ComputedTorque(), arm.JointHold([0.0, 0.0]), -1.0),
            ParameterError,
            "duration must be a finite number in (0, 2000] s (got -1)",
        ),
        (
            lambda r: arm.simulate(
                r, arm.ComputedTorque(), arm.JointHold([0.0, 0.0]), 1.0, theta0=[0.0]
            ),
            ParameterError,
            "theta0 must be 2 finite numbers, one per joint of 'planar_2r' (got [0.0])",
        ),
        (
            lambda r: arm.simulate(
                r, arm.ComputedTorque(), arm.JointHold([0.0, 0.0]), 1.0, integrator="rk45"
            ),
            SimulationError,
            "integrator must be 'euler' or 'rk4' (got 'rk45')",
        ),
    ],
)
def test_bad_inputs_raise_named_errors(planar, call, error, message):
    """Bad simulate() arguments raise the robolab error family with the exact message."""
    with pytest.raises(error) as exc:
        call(planar)
    assert str(exc.value) == message


def test_semi_implicit_euler_update(panda):
    """Recorded samples obey v' = v + dt theta'' and theta' = theta + dt v' (semi-implicit)."""
    traj = arm.simulate(panda, arm.ComputedTorque(), _ref(panda), 0.2)
    dt = traj.dt
    np.testing.assert_allclose(traj.qd[1:], traj.qd[:-1] + dt * traj.qdd[:-1], atol=1e-12)
    np.testing.assert_allclose(traj.q[1:], traj.q[:-1] + dt * traj.qd[1:], atol=1e-12)


def test_computed_torque_command_is_176_50(panda):
    """The recorded command is D(theta) v + C + G + F with v = theta_d'' + K_D e' + K_P e,
    recomputed independently with pinocchio's rnea on the recorded state."""
    import pinocchio as pin

    ctrl = arm.ComputedTorque(spec=Spec(0.05, 0.5))
    ref = arm.JointSine(panda.home, 0.3, frequency=1.0)
    theta0 = panda.home + 0.02
    traj = arm.simulate(panda, ctrl, ref, 0.3, theta0=theta0)
    drives = arm.drives_for(panda)
    model = pin.Model(panda.model)
    model.armature = np.array([d.reflected_inertia for d in drives])
    data = model.createData()
    B = np.array([d.reflected_friction for d in drives])
    Kp, Kd = ctrl.gains(panda.nv)
    s = ref.sample(traj.t)
    for i in (0, 1, 150, 300):
        v_cmd = s.qdd[i] + Kd * (s.qd[i] - traj.qd[i]) + Kp * (s.q[i] - traj.q[i])
        tau = pin.rnea(model, data, traj.q[i], traj.qd[i], v_cmd) + B * traj.qd[i]
        np.testing.assert_allclose(traj.command[i], tau, rtol=1e-10, atol=1e-9)
    # and the plant's acceleration is the forward dynamics of the applied torque
    for i in (0, 150):
        a = pin.aba(model, data, traj.q[i], traj.qd[i], traj.tau[i] - B * traj.qd[i])
        np.testing.assert_allclose(traj.qdd[i], a, rtol=1e-9, atol=1e-9)


def test_voltage_drive_model_in_the_loop(single):
    """Under voltage input the applied torque is clip(N K_t (clip(e_m) - K_b N theta')/R) and
    the acceleration is the forward dynamics of it minus friction, sample by sample."""
    import pinocchio as pin

    drive = arm.Drive(gear_ratio=50, rotor_inertia=5e-5, viscous_friction=1e-4, voltage_limit=2.0)
    traj = arm.simulate(
        single, arm.IndependentJoint(), arm.JointStep([0.0], [1.0]), 0.5, drives=drive
    )
    assert traj.command_unit == "V" and np.abs(traj.command).max() > 2.0
    e = np.clip(traj.command, -2.0, 2.0)
    expected = drive.torque_per_volt * e - drive.back_emf_damping * traj.qd
    np.testing.assert_allclose(traj.tau, np.clip(expected, -20.0, 20.0), atol=1e-12)
    model = pin.Model(single.model)
    model.armature = np.array([drive.reflected_inertia])
    data = model.createData()
    for i in (0, 10, 250):
        a = pin.aba(
            model, data, traj.q[i], traj.qd[i], traj.tau[i] - drive.reflected_friction * traj.qd[i]
        )
        np.testing.assert_allclose(traj.qdd[i], a, rtol=1e-10)


def test_state_flags_near_singular(planar):
    """SimState.near_singular turns on when the manipulability drops below the warning level."""
    theta0 = np.array([0.0, 0.8])
    sim = arm.Simulator(
        planar,
        arm.Cartesian(spec=Spec(0.05, 1.0), inverse="dls"),
        arm.CartesianHold(np.array([0.95, 0.12, 0.6])),
        theta0=theta0,
    )
    assert not sim.state.near_singular  # no step yet
    sim.step(10)
    assert not sim.state.near_singular
    sim.step(2000)
    s = sim.state
    assert s.manipulability < 0.02 and s.near_singular


def test_hand_set_independent_joint_gains(single):
    """IndependentJoint(gains=...) uses the given gains instead of designing them."""
    from robolab import Gains

    g = Gains(Kp=2.0, Kd=0.1)
    traj = arm.simulate(
        single, arm.IndependentJoint(gains=g), arm.JointStep([0.0], [0.1]), 0.01, theta0=[0.0]
    )
    drive = arm.drives_for(single)[0]
    # first command: K_p N e + K_D N (e - e_prev)/dt with e_prev = 0 (the step's kick)
    kick = drive.gear_ratio * (2.0 * 0.1 + 0.1 * 0.1 / 1e-3)
    assert traj.command[0, 0] == pytest.approx(kick)
    assert not any("zero" in w for w in traj.warnings)  # no design, so no design warnings


def test_bench_arm_reports(capsys):
    """The benchmark prints the simulation and its same-run baseline, and returns 0 or 1."""
    from robolab.tools import bench_arm

    rc = bench_arm.run(1)
    out = capsys.readouterr().out
    assert rc in (0, 1)
    assert "baseline   pinocchio aba + rnea + crba" in out
    assert "simulate   robolab.arm.simulate" in out
    assert ("PASS" in out) == (rc == 0)


def test_exactly_singular_jacobian_stops_with_a_message(planar):
    """inverse='inverse' started exactly at the stretched-out pose stops with a message."""
    ctrl = arm.Cartesian(inverse="inverse")
    traj = arm.simulate(planar, ctrl, arm.CartesianHold([0.8, 0.12, 0.7]), 0.5, theta0=[0.0, 0.0])
    assert not traj.ok and len(traj) == 0
    assert str(traj.failure) == (
        "simulation stopped at t = 0.000 s: a linear solve failed (Singular matrix): the task "
        "Jacobian is singular here, so the plain inverse has no solution; use inverse='dls' or "
        "'sr' near singular configurations"
    )
    # the damped inverse starts from there without trouble
    ok = arm.simulate(
        planar,
        arm.Cartesian(inverse="dls"),
        arm.CartesianHold([0.8, 0.12, 0.7]),
        0.5,
        theta0=[0.0, 0.0],
    )
    assert ok.ok


def _same(a, b) -> bool:
    a = np.asarray(a)
    return np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


def _ij_cases():
    # (controller, derivative, gains scale, voltage limit [V], friction B_m, effort limit):
    # P / PD / PID, both derivatives, with and without voltage clipping and friction, and a
    # runaway (no effort limit, gains x 100).
    return [
        ("P", "error", 1.0, math.inf, 1e-5, None),
        ("PD", "error", 1.0, math.inf, 1e-5, None),
        ("PD", "error", 1.0, 3.0, 0.0, None),
        ("PD", "measurement", 1.0, 5.0, 1e-5, None),
        ("PID", "error", 1.0, math.inf, 1e-5, None),
        ("PID", "measurement", 1.0, math.inf, 0.0, None),
        ("PD", "error", 100.0, math.inf, 1e-5, math.inf),
    ]


@pytest.mark.parametrize("robot_name", ["planar", "panda", "single"])
@pytest.mark.parametrize(("ctl", "derivative", "scale", "vlim", "bm", "limit"), _ij_cases())
def test_inlined_independent_joint_loop_equals_the_law_loop(
    request, robot_name, ctl, derivative, scale, vlim, bm, limit
):
    """The inlined independent-joint Euler loop gives exactly the per-step law's numbers."""
    robot = request.getfixturevalue(robot_name)
    rng = np.random.default_rng(abs(hash((robot_name, ctl, derivative, scale, vlim, bm))))
    drives = [
        arm.Drive(
            gear_ratio=50.0 + 50.0 * j, viscous_friction=bm, voltage_limit=vlim, effort_limit=limit
        )
        for j in range(robot.nv)
    ]
    base = arm.IndependentJoint(controller=ctl, derivative=derivative)
    gains = base.design(robot, drives, robot.home)
    controller = arm.IndependentJoint(
        controller=ctl,
        derivative=derivative,
        gains=tuple(
            dataclasses.replace(g, Kp=g.Kp * scale, Kd=g.Kd * scale, Ki=g.Ki * scale) for g in gains
        ),
    )
    for _ in range(3):
        theta0 = robot.home + rng.uniform(-0.3, 0.3, robot.nv)
        v0 = rng.uniform(-1.0, 1.0, robot.nv)
        ref = arm.JointQuintic(theta0, theta0 + rng.uniform(-0.5, 0.5, robot.nv), duration=0.3)
        sims = [
            arm.Simulator(robot, controller, ref, drives=drives, theta0=theta0, v0=v0)
            for _ in range(2)
        ]
        sims[1]._run_euler = sims[1]._run_euler_law  # the reference: one law call per step
        for n in (1, 37, 150, 150):
            a, b = (s.step(n) for s in sims)
            for f in ("t", "q", "qd", "qdd", "tau", "command", "errors", "saturated"):
                assert _same(getattr(a, f), getattr(b, f)), f
            assert a.warnings == b.warnings
            assert str(a.failure) == str(b.failure)
            sa, sb = (s.state for s in sims)
            assert _same(sa.q, sb.q) and _same(sa.qd, sb.qd) and _same(sa.tau, sb.tau)
        assert (sims[0].failure is not None) == (limit is not None)  # the runaway diverged
        final = [s.run(0.05) for s in sims]
        assert _same(final[0].q, final[1].q) and _same(final[0].command, final[1].command)
