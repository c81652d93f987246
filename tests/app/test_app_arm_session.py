"""The multi-joint studio in a session: real widgets and handlers, real live simulation.

A real ``viser.ViserServer`` on a free port hosts the widgets (no browser): assigning a
handle's ``value`` runs its callbacks as a browser event does, and the session's arm runner
simulates and pushes frames to the server's scene exactly as it does for a student.
"""

from __future__ import annotations

import contextlib
import io
import math
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import viser

from robolab.app.arm_plan import build_reference, robot_by_name
from robolab.app.scene import ArmScene, RobotView, _JointPoser
from robolab.app.session import Session
from robolab.arm import ee_pose, simulate
from robolab.inputs import ARM_CHOICES

PATHS = ARM_CHOICES["path"]


def make(server: viser.ViserServer, robot: str = "planar_2r", name: str = "arm") -> Session:
    """A settled session showing ``robot``."""
    s = Session(server, robot=robot_by_name(robot), name=name)
    assert s.wait_settled(120), "the first frame took too long"
    return s


@pytest.fixture
def session(server: viser.ViserServer) -> Iterator[Session]:
    """A planar 2R session, settled on its first frame."""
    s = make(server)
    try:
        yield s
    finally:
        s.close()


def test_first_frame_shows_arm_panels_preview_and_status(session: Session) -> None:
    """Arm folders visible, single-joint Play hidden, chart holds the preview, status ready."""
    p, ap = session.panels, session.pane("arm").widgets
    assert session.arm and ap is not None and session.pane("arm").runner is not None
    assert p.arm_folder.visible and p.motion_folder.visible and not p.play.visible
    f = session.last_frame
    assert f is not None and f.ok and f.arm is not None and f.arm.ok
    assert ap.chart_labels == ("shoulder [mrad]", "elbow [mrad]")
    got = ap.chart.data
    assert len(got) == 3 and np.array_equal(got[0], f.arm.plot[0])
    assert np.array_equal(got[1], f.arm.plot[1])
    assert "Independent joint PD" in ap.controller_readout.content
    assert "<msub><mi>D</mi><mrow><mi>i</mi><mi>i</mi></mrow></msub>" in ap.inertia_readout.content
    assert "largest tracking error" in ap.result.content
    assert 'data-state="ready"' in p.status.content and 'data-robot="1"' in p.status.content
    assert not any(m.visible for m in p.messages.values())
    assert session.internal_errors == []


def test_play_animates_the_arm_and_pause_stops_it(session: Session, wait_until) -> None:
    """Play: frames are pushed and the joint frames move; Pause: the pose stays."""
    r, view = session.pane("arm").runner, session.pane("scene").robot
    assert r is not None and view is not None and view.fast
    before = view.frame_poses()
    session.pane("arm").on_play()
    assert r.playing and session.pane("arm").widgets.play.label == "Pause"
    assert r.wait_frames(20, 60)
    assert r.wait_time(0.5, 60)
    moved = view.frame_poses()
    assert not np.allclose(moved, before)
    live = session.pane("arm").widgets.live
    assert wait_until(lambda: " mrad (" in live.content, 60)  # the chart's unit, named
    assert "largest |e| = " in live.content
    assert (
        session.pane("arm").widgets.chart.data[0][0] == 0.0
    )  # the live chart replaced the preview
    session.pane("arm").on_play()
    assert not r.playing and session.pane("arm").widgets.play.label == "Play"
    t = r.t
    n = r.frames
    r.submit(r.plan)  # wake the thread once more: a paused arm does not advance
    assert r.idle(30) and r.wait_frames(n + 1, 30)
    assert r.t == t
    assert r.internal_errors == [] and session.internal_errors == []


@pytest.mark.parametrize(
    "settings",
    [
        {"arm_controller": "computed_torque", "payload_error_pct": 30.0},
        {"arm_controller": "independent_joint", "path": "line"},
        {"arm_controller": "cartesian", "path": "line"},
    ],
    ids=["computed_torque", "independent_joint_line", "cartesian"],
)
def test_reset_then_play_runs_exactly_the_preview(session: Session, settings: dict) -> None:
    """The live 1 kHz run after Reset reproduces simulate() of the plan, sample for sample."""
    session.apply({**settings, "speed": 2.0})
    assert session.wait_settled(120)
    r = session.pane("arm").runner
    plan = r.plan
    session.pane("arm").on_reset()
    assert r.idle(30)
    session.pane("arm").on_play()
    assert r.wait_time(1.2, 120)
    session.pane("arm").on_play()
    assert r.idle(30)  # the frame after Pause shows the whole chart
    t, *cols = session.pane("arm").widgets.chart.data
    traj = simulate(
        plan.robot,
        plan.controller,
        build_reference(plan, plan.start, 0.0),
        2.0,
        drives=plan.drives,
        theta0=plan.start,
    )
    k = np.round(np.asarray(t) / 1e-3).astype(int)
    assert t.size > 50 and t[0] == 0.0
    for c, col in enumerate(cols):
        assert col == pytest.approx(1e3 * traj.errors[k, c], rel=1e-9, abs=1e-9)
    assert session.internal_errors == [] and r.internal_errors == []


def test_controller_switch_while_playing_changes_the_chart_series(session: Session) -> None:
    """Joint errors -> Cartesian errors e_x, e_z while the arm runs; no internal error."""
    r = session.pane("arm").runner
    session.pane("arm").on_play()
    assert r.wait_frames(5, 60)
    session.panels.inputs["arm_controller"].value = "Cartesian"
    assert session.wait_settled(120)
    assert session.pane("arm").widgets.inputs["cart_inverse"].visible
    assert not session.pane("arm").widgets.inputs["ij_structure"].visible
    n = r.frames
    assert r.wait_frames(n + 10, 60)
    assert session.pane("arm").widgets.chart_labels == ("e_x [mm]", "e_z [mm]")
    assert len(session.pane("arm").widgets.chart.data) == 3
    assert r.plan.kind == "cartesian"
    session.pane("arm").on_play()
    assert session.internal_errors == [] and r.internal_errors == []


def test_joint_sliders_set_the_goal(session: Session) -> None:
    """Moving the elbow slider to 45 degrees gives that joint target and its FK goal."""
    session.pane("arm").widgets.inputs["target_2"].value = 45.0
    assert session.wait_settled(120)
    plan = session.pane("arm").runner.plan
    assert np.degrees(plan.theta_goal) == pytest.approx([60.0, 45.0])
    assert plan.p_goal == pytest.approx(ee_pose(plan.robot, plan.theta_goal).translation)
    assert session.pane("arm").scene.goal.position == pytest.approx(plan.p_goal)


def test_gizmo_target_goes_through_inverse_kinematics(session: Session) -> None:
    """Gizmo mode: a dragged point becomes a joint goal whose FK is that point (sliders too)."""
    session.panels.inputs["target_mode"].value = "3D gizmo (end effector)"
    assert session.wait_settled(120)
    assert session.pane("arm").scene.gizmo.visible
    assert session.pane("arm").widgets.inputs["target_1"].disabled
    robot = session.robot_model
    goal = ee_pose(robot, np.radians([0.0, 90.0])).translation
    session.pane("arm").on_gizmo(goal, (1.0, 0.0, 0.0, 0.0))  # what the gizmo's on_update calls
    assert session.wait_settled(120)
    plan = session.pane("arm").runner.plan
    assert plan.p_goal == pytest.approx(goal)
    assert ee_pose(robot, plan.theta_goal).translation == pytest.approx(goal, abs=1e-6)
    shown = [session.pane("arm").widgets.inputs[f"target_{j}"].value for j in (1, 2)]
    assert shown == pytest.approx(np.degrees(plan.theta_goal), abs=1e-3)
    # Back to sliders: they keep the inverse kinematics' joint target.
    session.panels.inputs["target_mode"].value = "joint sliders"
    assert session.wait_settled(120)
    assert np.degrees(session.pane("arm").runner.plan.theta_goal) == pytest.approx(shown, abs=1e-3)
    assert session.internal_errors == []


BAD = [
    ("gear_ratio", "0", "arm", "gear ratio N must be a finite number in [1, 100000] (got 0)"),
    ("gear_ratio", "nan", "arm", "gear ratio N must be a finite number in [1, 100000] (got nan)"),
    (
        "arm_settling_time",
        "-2",
        "arm",
        "arm settling time must be a finite number in [0.001, 1000] s (got -2)",
    ),
    (
        "arm_settling_time",
        "<b>x</b>",
        "arm",
        "arm settling time must be a finite number in [0.001, 1000] s (got '&lt;b&gt;x&lt;/b&gt;')",
    ),
]


@pytest.mark.parametrize(("key", "text", "panel", "message"), BAD)
def test_bad_text_shows_a_message_and_keeps_the_plan(
    session: Session, key: str, text: str, panel: str, message: str
) -> None:
    """A bad arm text: the exact message in its panel, the live arm keeps its last plan."""
    plan = session.pane("arm").runner.plan
    session.panels.fields[key].text.value = text
    assert session.wait_settled(120)
    msg = session.panels.messages[panel]
    assert msg.visible and msg.content == f"⚠ {message}"
    assert session.pane("arm").runner.plan is plan
    assert 'data-state="error"' in session.panels.status.content
    session.panels.fields[key].text.value = "0.3" if key == "arm_settling_time" else "50"
    assert session.wait_settled(120)
    assert not msg.visible and session.pane("arm").runner.plan is not plan
    assert session.internal_errors == []


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1e308, 1e308])
def test_sliders_fed_bad_numbers_never_break(session: Session, bad: float) -> None:
    """Every arm slider and joint target fed NaN, inf or huge: messages only, no bug."""
    session.apply({"arm_controller": "cartesian", "cart_inverse": "dls"})  # reads them all
    ap = session.pane("arm").widgets
    for key in ("damping", "payload_error_pct", "move_time", "speed", "target_1", "target_2"):
        ap.inputs[key].value = bad
        assert session.wait_settled(120)
        assert session.internal_errors == [], key
        assert any(m.visible for m in session.panels.messages.values()), key
        ap.inputs[key].value = {"target_1": 60.0, "target_2": 30.0, "move_time": 2.0}.get(
            key, 1.0 if key == "speed" else 0.0
        )
    assert session.wait_settled(120)
    assert not session.panels.messages["target"].visible
    assert session.internal_errors == []


def test_divergence_stops_the_animation_with_a_message_and_reset_recovers(
    session: Session,
) -> None:
    """A diverging run stops with its message, Play is refused until Reset, then it runs."""
    session.apply(
        {
            "arm_controller": "computed_torque",
            "path": "step",
            "saturate": False,
            "arm_settling_time": 0.005,
        }
    )
    assert session.wait_settled(120)
    assert 'data-state="error"' in session.panels.status.content  # the preview diverged
    r = session.pane("arm").runner
    session.pane("arm").on_reset()
    assert r.idle(30)
    session.pane("arm").on_play()
    assert r.wait_time(5.0, 60)  # returns when the run stopped
    assert not r.playing
    assert r.failure.startswith("simulation diverged at t = ")
    n = r.frames
    assert r.wait_frames(n, 5)
    msg = session.panels.messages["target"]
    assert msg.visible and "simulation diverged" in msg.content
    assert session.pane("arm").widgets.play.disabled
    assert not r.play()  # refused until Reset
    session.apply({"arm_settling_time": 0.2, "saturate": True})
    assert session.wait_settled(120)
    session.pane("arm").on_reset()
    assert r.idle(30) and r.failure == ""
    assert not session.pane("arm").widgets.play.disabled
    assert r.play() and r.wait_time(0.2, 60)
    r.pause()
    assert session.internal_errors == [] and r.internal_errors == []


def test_robot_dropdown_switches_robots_and_modes(session: Session) -> None:
    """planar_2r -> panda (7 joint sliders, 7 series) -> single_link (single-joint studio)."""
    p = session.panels
    assert p.robot_choice.options[:3] == ("single_link", "planar_2r", "panda")
    p.robot_choice.value = "panda"
    assert session.wait_settled(120)
    ap = session.pane("arm").widgets
    assert session.robot_model.name == "panda" and ap.robot.name == "panda"
    assert [k for k in ap.inputs if k.startswith("target_") and k[7:].isdigit()] == [
        f"target_{j}" for j in range(1, 8)
    ]
    assert len(ap.chart_labels) == 7 and session.last_frame.arm.ok
    assert "target_8" not in session.values()
    p.robot_choice.value = "single_link"
    assert session.wait_settled(120)
    assert (
        not session.arm
        and session.pane("arm").widgets is None
        and session.pane("arm").runner is None
    )
    assert session.pane("scene").player is not None and p.play.visible and not p.arm_folder.visible
    assert "target_1" not in p.inputs
    session.pane("scene").on_play()
    assert session.pane("scene").player.playing
    session.pane("scene").on_play()
    assert session.internal_errors == []


def test_a_name_outside_the_dropdown_is_refused(session: Session) -> None:
    """Only catalogue names load: a path typed into the robot value is a message."""
    session.panels.robot_choice.value = "/etc/passwd"
    msg = session.panels.messages["robot"]
    assert msg.visible and "robot must be one of single_link, planar_2r" in msg.content
    assert session.robot_model.name == "planar_2r"
    assert session.internal_errors == []


def test_two_sessions_are_independent(server: viser.ViserServer) -> None:
    """Playing one student's arm moves nothing in another's; each has its own threads."""
    # Two servers: sessions on one server (not on two clients) would share scene node names.
    with contextlib.redirect_stdout(io.StringIO()):
        other = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    a = make(server, name="a")
    b = make(other, name="b")
    try:
        assert a.pane("arm").runner is not b.pane("arm").runner and a.worker is not b.worker
        b_poses = b.pane("scene").robot.frame_poses()
        a.pane("arm").on_play()
        assert a.pane("arm").runner.wait_frames(15, 60)
        a.pane("arm").widgets.inputs["target_1"].value = 10.0
        assert a.wait_settled(120)
        assert b.pane("arm").runner.frames < 3 and not b.pane("arm").runner.playing
        assert np.array_equal(b.pane("scene").robot.frame_poses(), b_poses)
        assert b.pane("arm").runner.plan.theta_goal[0] == pytest.approx(math.radians(60.0))
        a.pane("arm").on_play()
    finally:
        a.close()
        b.close()
        with contextlib.redirect_stdout(io.StringIO()):
            other.stop()


def test_a_burst_of_target_events_ends_on_the_final_value(session: Session) -> None:
    """60 shoulder values from 6 threads: the plan in force has the slider's final value."""
    handle = session.pane("arm").widgets.inputs["target_1"]
    barrier = threading.Barrier(6)

    def drag(k: int) -> None:
        barrier.wait()
        for i in range(10):
            handle.value = 10.0 + 5 * k + 0.5 * i

    threads = [threading.Thread(target=drag, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert session.wait_settled(120)
    final = handle.value
    assert session.values()["target_1"] == final
    assert math.degrees(session.pane("arm").runner.plan.theta_goal[0]) == pytest.approx(final)
    assert session.internal_errors == []


@pytest.mark.parametrize("path", [label for _k, label in PATHS])
def test_every_path_draws_a_desired_path(session: Session, path: str) -> None:
    """Each trajectory kind draws the planned end-effector path in the scene."""
    session.panels.inputs["path"].value = path
    assert session.wait_settled(120)
    d = session.pane("arm").scene.desired
    assert d.visible and d.points.shape[1:] == (2, 3) and d.points.shape[0] >= 1
    assert session.internal_errors == []


def test_close_stops_both_threads(session: Session) -> None:
    """close() ends the worker and the arm runner; later events are ignored."""
    r = session.pane("arm").runner
    session.pane("arm").on_play()
    assert r.wait_frames(3, 60)
    session.close()
    assert not session.worker.alive and not r.alive
    session.pane("arm").widgets.inputs["target_1"].value = 0.0
    assert session.values()["target_1"] != 0.0
    assert session.internal_errors == []


@pytest.mark.parametrize("name", ["planar_2r", "panda", "ur5", "kinova", "z1"])
def test_fast_posing_matches_viser_urdf_update_cfg(server: viser.ViserServer, name: str) -> None:
    """The per-frame poser sets every joint frame to what ViserUrdf.update_cfg computes."""
    from viser.extras import ViserUrdf

    robot = robot_by_name(name)
    ref = ViserUrdf(server, robot.urdf, root_node_name=f"/ref_{name}")
    view = RobotView(server, robot)
    rng = np.random.default_rng(1)
    for _ in range(4):
        theta = robot.home + rng.uniform(-1.0, 1.0, robot.nv)
        theta = np.clip(theta, robot.lower, robot.upper)
        ref.update_cfg(robot.display_cfg(theta))
        view.set_theta(theta)
        want = np.array([[*f.wxyz, *f.position] for f in ref._joint_frames])
        got = view.frame_poses()
        same_sign = np.sign(want[:, :1] * got[:, :1] + 1e-300)  # q and -q: one rotation
        assert got[:, :4] * same_sign == pytest.approx(want[:, :4], abs=1e-9)
        assert got[:, 4:] == pytest.approx(want[:, 4:], abs=1e-12)
    assert isinstance(_JointPoser(ref, robot.urdf).ok, bool)
    view.remove()
    ArmScene(server, robot).remove()


def test_single_link_keeps_the_single_joint_studio(server: viser.ViserServer) -> None:
    """single_link: no arm folders, the step-response Player, the chart-free 3D arm panel."""
    s = Session(server, robot=robot_by_name("single_link"), name="one")
    try:
        assert s.wait_settled(120)
        assert not s.arm and s.pane("arm").widgets is None and s.pane("arm").runner is None
        assert not s.panels.arm_folder.visible and s.panels.play.visible
        assert s.last_frame.arm is None and s.pane("scene").player is not None
        assert s.internal_errors == []
    finally:
        s.close()


def test_apply_refuses_arm_inputs_for_a_single_joint(server: viser.ViserServer) -> None:
    """Arm inputs without a multi-joint robot: a message naming them, nothing changes."""
    s = Session(server, robot=robot_by_name("single_link"), name="one")
    try:
        with pytest.raises(Exception, match="need a robot with two or more joints"):
            s.apply({"arm_controller": "computed_torque"})
    finally:
        s.close()


def test_design_tab_shows_a_joints_single_joint_design(session: Session) -> None:
    """Choosing a joint loads its plant: the Design tab's gains are that joint's arm gains."""
    from robolab.arm import IndependentJoint, motor_for_joint

    plan = session.pane("arm").runner.plan
    session.pane("arm").widgets.design_joint.value = "elbow"
    assert session.wait_settled(120)
    f = session.last_frame
    assert f.ok and f.motor is not None and f.gains is not None
    want = motor_for_joint(plan.robot, 1, plan.start, plan.drives[1])
    assert f.motor.J_l == pytest.approx(want.J_l, rel=1e-5)
    assert f.motor.r == pytest.approx(1 / 100) and f.motor.L == 0.0
    assert f.spec.settling_time == pytest.approx(0.2)
    law = IndependentJoint(spec=f.spec, controller="PD").make(
        plan.robot, plan.drives, 1e-3, plan.start
    )
    assert f.gains.Kp == pytest.approx(law.gains[1].Kp, rel=1e-5)
    assert f.gains.Kd == pytest.approx(law.gains[1].Kd, rel=1e-5)
    assert "Joint elbow of planar_2r" in session.panels.preset_note.content
    assert session.internal_errors == []


def test_a_user_urdf_robot_gets_the_arm_studio(server: viser.ViserServer, tmp_path: Any) -> None:
    """--robot PATH.urdf (2 joints): arm studio, listed in the robot menu, back after a switch."""
    import shutil

    from robolab.arm import assets_dir, load_robot

    path = tmp_path / "myarm.urdf"
    shutil.copy(assets_dir() / "planar_2r.urdf", path)
    robot = load_robot(path)
    s = Session(server, robot=robot, name="user")
    try:
        assert s.wait_settled(120)
        assert s.arm and s.robot_names[-1] == "myarm"
        assert s.last_frame.arm.ok
        s.panels.robot_choice.value = "single_link"
        assert s.wait_settled(120) and not s.arm
        s.panels.robot_choice.value = "myarm"
        assert s.wait_settled(120)
        assert s.robot_model is robot and s.arm
        assert s.internal_errors == []
    finally:
        s.close()


@pytest.mark.parametrize(
    ("position", "wxyz"),
    [
        ((math.nan, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0)),
        ((1e9, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0)),
        (("a", "b", "c"), (1.0, 0.0, 0.0, 0.0)),
        ((0.3, 0.07, 0.9), (0.0, 0.0, 0.0, 0.0)),
        ((0.3, 0.07), (1.0, 0.0, 0.0, 0.0)),
    ],
    ids=["nan", "huge", "text", "zero-quaternion", "two-numbers"],
)
def test_gizmo_fed_bad_poses_gives_a_message(session: Session, position: Any, wxyz: Any) -> None:
    """A gizmo pose with NaN, 1e9 m, text, a zero quaternion or 2 numbers: target message."""
    session.panels.inputs["target_mode"].value = "3D gizmo (end effector)"
    assert session.wait_settled(120)
    plan = session.pane("arm").runner.plan
    session.pane("arm").on_gizmo(position, wxyz)
    assert session.wait_settled(120)
    msg = session.panels.messages["target"]
    assert msg.visible and msg.content.startswith("⚠ gizmo ")
    assert session.pane("arm").runner.plan is plan
    assert session.internal_errors == []


def test_a_real_websocket_client_gets_its_own_live_arm() -> None:
    """A real viser websocket client gets a session, receives its arm's frames, frees it."""
    from robolab.app import Studio
    from robolab.tools.bench_arm_studio import HeadlessClient

    studio = Studio(host="127.0.0.1", port=0, robot="planar_2r")
    try:
        client = HeadlessClient(studio.url)
        (s,) = studio.wait_sessions(1, 120)
        assert s.wait_settled(120) and s.arm
        m0, b0 = client.counts()
        s.pane("arm").on_play()
        assert s.pane("arm").runner.wait_frames(30, 60)
        s.pane("arm").runner.pause()
        assert s.pane("arm").runner.idle(30)
        m1, b1 = client.counts()
        assert m1 > m0 and b1 > b0
        client.close()
        assert studio.wait_no_sessions(60)
        runner = s.pane("arm").runner
        runner._thread.join(30)  # the studio closes the session right after removing it
        assert s.closed and not runner.alive
        assert s.internal_errors == []
    finally:
        studio.stop()


def test_benchmark_prints_its_figures(capsys: pytest.CaptureFixture[str]) -> None:
    """The live-arm benchmark runs and prints the baseline and one session line."""
    from robolab.tools.bench_arm_studio import main

    assert main(["--robot", "planar_2r", "--sessions", "1", "--seconds", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "baseline pose update: ViserUrdf.update_cfg" in out
    assert " 1 session(s): " in out and "frames/s per session" in out
