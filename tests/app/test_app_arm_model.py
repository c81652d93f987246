"""compute_arm(): arm panel values -> plan, preview and readouts; errors routed to panels."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robolab as rl
from robolab.app.arm_plan import arm_defaults, arm_key, build_reference, robot_by_name
from robolab.app.arm_preview import CHART_SCALE, compute_arm, error_labels
from robolab.app.format import live_md
from robolab.app.model import DEFAULTS, compute
from robolab.arm import (
    Cartesian,
    CartesianHold,
    CartesianLine,
    ComputedTorque,
    IndependentJoint,
    JointPath,
    JointQuintic,
    JointStep,
    JointToCartesian,
    ModelError,
    catalogue,
    ee_path,
    ee_pose,
    inverse_kinematics,
    simulate,
)
from robolab.inputs import ARM_CHOICES

ARM_CONTROLLERS = ARM_CHOICES["arm_controller"]
PATHS = ARM_CHOICES["path"]

ARMS = tuple(i.name for i in catalogue() if i.name != "single_link")
SPEC = rl.Spec(overshoot=0.05, settling_time=0.2)


@pytest.fixture(scope="module")
def p2r() -> Any:
    """The planar 2R arm, loaded once."""
    return robot_by_name("planar_2r")


def test_default_frame_plans_the_demo_move_and_previews_it(p2r: Any) -> None:
    """Defaults: independent-joint PD, quintic to (60°, 30°), preview chart of both joints."""
    f = compute_arm({}, p2r)
    assert f.ok, (f.errors, f.failure)
    plan = f.plan
    assert plan is not None and plan.kind == "independent_joint" and plan.path == "quintic"
    assert np.degrees(plan.theta_goal) == pytest.approx([60.0, 30.0])
    assert plan.p_goal == pytest.approx(ee_pose(p2r, plan.theta_goal).translation)
    assert f.labels == ("shoulder [mrad]", "elbow [mrad]")
    assert f.plot is not None and len(f.plot) == 3 and f.plot[0].size > 100
    assert f.plot[0][-1] == pytest.approx(3.0)  # 2 s move + 1 s hold
    assert "<msub><mi>D</mi><mrow><mi>i</mi><mi>i</mi></mrow></msub>" in f.inertia_md  # D_ii(θ)
    assert "Independent joint PD" in f.controller_md
    assert f.desired_path is not None and f.desired_path.shape == (60, 3)


def test_preview_is_robolab_arm_simulate_of_the_same_move(p2r: Any) -> None:
    """The preview's errors are those of simulate() with the same controller and reference."""
    values = {
        "arm_controller": "computed_torque",
        "ct_mode": "inverse_dynamics",
        "payload_error_pct": 40.0,
    }
    f = compute_arm(values, p2r)
    assert f.ok
    ctrl = ComputedTorque(spec=SPEC, model_error=ModelError(payload=40.0))
    ref = JointQuintic(p2r.home, np.radians([60.0, 30.0]), 2.0)
    traj = simulate(p2r, ctrl, ref, 3.0)
    assert f.names["max_error"] == pytest.approx(np.abs(traj.errors).max(), rel=1e-12)
    assert f.names["final_error"] == pytest.approx(np.abs(traj.errors[-1]).max(), rel=1e-12)
    idx = np.searchsorted(traj.t, f.plot[0])
    assert f.plot[1] == pytest.approx(1e3 * traj.errors[idx, 0], abs=1e-12)


@pytest.mark.parametrize("name", ARMS)
def test_every_catalogue_arm_gets_an_error_free_default_studio(name: str) -> None:
    """Each multi-joint catalogue robot: defaults plan, preview and readouts without errors."""
    robot = robot_by_name(name)
    f = compute_arm(arm_defaults(robot), robot)
    assert f.ok, (f.errors, f.failure)
    assert len(f.labels) == robot.nv and f.plot is not None
    assert f.names["max_error"] < 0.1  # independent PD tracks the small demo move


def test_computed_torque_with_an_exact_model_tracks_and_a_wrong_one_does_not(p2r: Any) -> None:
    """Exact model: max error < 1e-4 rad; +50 % payload: more than 100x larger."""
    exact = compute_arm({"arm_controller": "computed_torque"}, p2r).names
    wrong = compute_arm({"arm_controller": "computed_torque", "payload_error_pct": 50}, p2r).names
    assert exact["max_error"] < 1e-4
    assert wrong["max_error"] > 100 * exact["max_error"]
    assert wrong["final_ee_error"] > 1e-4


def test_cartesian_printed_position_error_misses_the_goal_the_corrected_one_reaches_it(
    p2r: Any,
) -> None:
    """Errata: with e_p = theta_d - theta the arm ends > 0.5 m off; with p_d - p < 1e-9 m."""
    base = {"arm_controller": "cartesian", "path": "line"}
    good = compute_arm({**base, "position_error": "p_d - p"}, p2r).names
    bad = compute_arm({**base, "position_error": "theta_d - theta"}, p2r).names
    assert good["final_ee_error"] < 1e-9
    assert bad["final_ee_error"] > 0.5


def test_a_stretched_target_warns_of_the_singularity(p2r: Any) -> None:
    """Elbow target 0 (stretched): the preview reports manipulability below 0.02."""
    f = compute_arm({"arm_controller": "cartesian", "target_1": 20, "target_2": 0}, p2r)
    assert f.names["near_singular"] and f.names["min_manipulability"] < 0.02
    assert "Near a singularity" in f.result_md


def test_labels_of_each_controller(p2r: Any) -> None:
    """Joint controllers chart joint errors in rad; Cartesian control the task axes."""
    for key, label in ARM_CONTROLLERS:
        f = compute_arm({"arm_controller": label}, p2r)
        want = (
            ("e_x [mm]", "e_z [mm]") if key == "cartesian" else ("shoulder [mrad]", "elbow [mrad]")
        )
        assert f.labels == want


def test_build_reference_kinds(p2r: Any) -> None:
    """Each controller family and path gives the reference kind of robolab.arm it names."""
    want = {
        ("independent_joint", "quintic"): JointQuintic,
        ("independent_joint", "step"): JointStep,
        ("independent_joint", "line"): JointPath,
        ("computed_torque", "quintic"): JointQuintic,
        ("cartesian", "line"): CartesianLine,
        ("cartesian", "quintic"): JointToCartesian,
        ("cartesian", "step"): CartesianHold,
    }
    for (kind, path), cls in want.items():
        label = dict(ARM_CONTROLLERS)[kind]
        plan = compute_arm({"arm_controller": label, "path": path}, p2r, preview=False).plan
        assert plan is not None
        ref = build_reference(plan, p2r.home, 0.0)
        assert isinstance(ref, cls), (kind, path, type(ref))


def test_straight_line_for_joint_controllers_stays_on_the_line(p2r: Any) -> None:
    """The IK-sampled joint path keeps the end effector within 2 mm of the straight line."""
    plan = compute_arm({"path": "line"}, p2r, preview=False).plan
    assert plan is not None
    ref = build_reference(plan, p2r.home, 0.0)
    pts = ee_path(p2r, ref, np.linspace(0.0, plan.move_time, 200))
    a, b = ee_pose(p2r, p2r.home).translation, plan.p_goal
    d = (b - a) / np.linalg.norm(b - a)
    off = pts - a
    dist = np.linalg.norm(off - np.outer(off @ d, d), axis=1)
    assert dist.max() < 2e-3
    assert pts[-1] == pytest.approx(b, abs=1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(-0.9, 0.9), min_size=6, max_size=6))
def test_inverse_kinematics_reaches_poses_of_random_configurations(u: list[float]) -> None:
    """UR5: from home, DLS IK reaches FK(theta) of a random theta to 1e-6 (position, e_o)."""
    robot = robot_by_name("ur5")
    theta = robot.home + np.array(u)
    M = ee_pose(robot, theta)
    got, res = inverse_kinematics(robot, M.translation, M.rotation, robot.home)
    assert res < 1e-6
    M2 = ee_pose(robot, got)
    assert M2.translation == pytest.approx(M.translation, abs=1e-6)
    assert M2.rotation == pytest.approx(M.rotation, abs=1e-5)


def test_gizmo_target_is_solved_by_inverse_kinematics(p2r: Any) -> None:
    """A gizmo position in the arm's plane becomes a joint target whose FK is that point."""
    goal = ee_pose(p2r, np.radians([10.0, 80.0])).translation
    f = compute_arm({"target_mode": "gizmo", "gizmo_position": tuple(goal)}, p2r)
    assert f.ok
    assert f.plan is not None
    assert ee_pose(p2r, f.plan.theta_goal).translation == pytest.approx(goal, abs=1e-6)


def test_gizmo_out_of_reach_warns_and_goes_to_the_nearest_pose(p2r: Any) -> None:
    """A goal 1.3 m from the shoulder (reach 0.9 m): a warning naming the IK residual."""
    f = compute_arm({"target_mode": "gizmo", "gizmo_position": (1.3, 0.07, 0.6)}, p2r)
    assert f.plan is not None
    assert any(w.startswith("the gizmo pose is out of reach") for w in f.warnings)


BAD: list[tuple[dict[str, Any], str, str]] = [
    ({"gear_ratio": "0.5"}, "arm", "gear ratio N must be a finite number in [1, 100000] (got 0.5)"),
    (
        {"gear_ratio": "abc"},
        "arm",
        "gear ratio N must be a finite number in [1, 100000] (got 'abc')",
    ),
    (
        {"arm_settling_time": "-1"},
        "arm",
        "arm settling time must be a finite number in [0.001, 1000] s (got -1)",
    ),
    (
        {"arm_overshoot_pct": math.nan},
        "arm",
        "arm overshoot must be a finite number in [0.5, 40] % (got nan)",
    ),
    (
        {"damping": -0.1, "arm_controller": "cartesian"},
        "arm",
        "damping must be a finite number in [0, 0.5] (got -0.1)",
    ),
    (
        {"payload_error_pct": -150, "arm_controller": "computed_torque"},
        "arm",
        "payload error must be a finite number in [-90, 200] % (got -150)",
    ),
    (
        {"arm_controller": "fuzzy"},
        "arm",
        "arm controller must be one of: Independent joint (P/PD/PID), Computed torque, "
        "Cartesian (got 'fuzzy')",
    ),
    (
        {"target_2": 200.0},
        "target",
        "target of joint 'elbow' must be a finite number in [-160.428, 160.428] ° (got 200)",
    ),
    ({"move_time": 0.0}, "target", "move time must be a finite number in [0.2, 10] s (got 0)"),
    (
        {"speed": math.inf},
        "target",
        "playback speed must be a finite number in [0.05, 2] (got inf)",
    ),
    (
        {"target_mode": "gizmo", "gizmo_position": (math.nan, 0.0, 0.0)},
        "target",
        "gizmo position must be 3 finite numbers within 100 m (got [nan, 0.0, 0.0])",
    ),
]


@pytest.mark.parametrize(("values", "panel", "message"), BAD)
def test_bad_values_give_a_message_in_their_panel_and_no_plan(
    p2r: Any, values: dict[str, Any], panel: str, message: str
) -> None:
    """Zero, negative, NaN, inf, text, out of limits: the exact message, no plan, no raise."""
    f = compute_arm(values, p2r)
    assert f.errors == {panel: message}
    assert f.plan is None and not f.ok


def test_plain_inverse_needs_a_square_jacobian() -> None:
    """Panda (6 x 7 task Jacobian) with J^-1: the arm panel explains the choice to make."""
    panda = robot_by_name("panda")
    f = compute_arm({"arm_controller": "cartesian", "cart_inverse": "inverse"}, panda)
    assert f.errors == {
        "arm": "inverse='inverse' needs a square Jacobian; the task has 6 rows and 'panda' 7 "
        "joints: choose 'pinv', 'dls' or 'sr'"
    }


def test_divergence_is_a_preview_failure_not_an_exception(p2r: Any) -> None:
    """A 5 ms error dynamics without torque limits blows up: failure text, names say so."""
    f = compute_arm(
        {
            "arm_controller": "computed_torque",
            "path": "step",
            "saturate": False,
            "arm_settling_time": "0.005",
        },
        p2r,
    )
    assert f.plan is not None and not f.errors
    assert f.failure.startswith("simulation diverged at t = ")
    assert f.names["diverged"] is True and f.names["ok"] is False
    assert f.plot is None or all(np.all(np.isfinite(c)) for c in f.plot)
    assert "simulation diverged" in f.result_md


def test_compute_runs_the_arm_for_a_robot_named_in_the_inputs() -> None:
    """compute() with robot = planar_2r adds Frame.arm; unknown names are a robot message."""
    f = compute({**DEFAULTS, "robot": "planar_2r"})
    assert f.ok and f.arm is not None and f.arm.ok
    single = compute({**DEFAULTS, "robot": "single_link"})
    assert single.arm is None
    bad = compute({**DEFAULTS, "robot": "/etc/passwd"})
    assert bad.errors["robot"].startswith("unknown robot '/etc/passwd'; known robots: ")


def test_arm_key_follows_every_arm_input(p2r: Any) -> None:
    """The cache key changes with each arm input and the gizmo pose, not with other inputs."""
    base = arm_defaults(p2r)
    k0 = arm_key(base, p2r)
    assert arm_key({**base, "overshoot_pct": 9.0}, p2r) == k0
    for key, value in (("gear_ratio", "50"), ("target_1", 10.0), ("gizmo_position", (1, 2, 3))):
        assert arm_key({**base, key: value}, p2r) != k0, key


@pytest.mark.parametrize("path", [k for k, _ in PATHS])
def test_independent_joint_design_is_the_single_joint_design_at_the_start(
    p2r: Any, path: str
) -> None:
    """IJ gains in the readout are robolab.design of each joint's plant at home (176.4)."""
    f = compute_arm({"path": path}, p2r, preview=False)
    assert f.plan is not None
    law = IndependentJoint(spec=SPEC).make(p2r, f.plan.drives, 1e-3, p2r.home)
    for g in law.gains:
        assert f"{g.Kp:.4g}" in f.controller_md


def test_cartesian_gains_are_the_spec_poles(p2r: Any) -> None:
    """K_P = w_nd^2 and K_D = 2 zeta_d w_nd of the error-dynamics spec (176.17, 176.54)."""
    f = compute_arm({"arm_controller": "cartesian"}, p2r)
    assert f.names["Kp"] == pytest.approx(SPEC.wn**2)
    assert f.names["Kd"] == pytest.approx(2 * SPEC.zeta * SPEC.wn)
    law = Cartesian(spec=SPEC).make(p2r, f.plan.drives, 1e-3, p2r.home)
    assert law._Kp == pytest.approx(np.full(2, SPEC.wn**2))


def test_live_readout_shows_the_largest_error_in_the_charts_unit() -> None:
    """The live readout names the largest error component in the chart's mrad or mm."""
    joint = error_labels("independent_joint", ("shoulder", "elbow"))
    md = live_md(2.0, np.array([0.00759, -0.012]), 0.1, False, 0.01, [], joint, CHART_SCALE)
    assert md == "t = 2.00 s · largest |e| = 12 mrad (elbow) · manipulability w = 0.1"
    cart = error_labels("cartesian", ("x", "y"))
    md = live_md(0.5, np.array([-0.0031, 0.0002]), 0.2, False, 0.01, [], cart, CHART_SCALE)
    assert md.startswith("t = 0.50 s · largest |e| = 3.1 mm (e_x) ·")


def test_live_readout_without_labels_shows_the_bare_number() -> None:
    """Labels that do not match the error's components leave the number as given."""
    md = live_md(1.0, np.array([0.5, -0.25]), None, False, 0.01, [], ("shoulder [mrad]",))
    assert md == "t = 1.00 s · largest |e| = 0.5 · manipulability w = –"
    assert "largest |e| = – ·" in live_md(0.0, None, None, False, 0.01, [])
