"""Catalogue, loading, joint-name mapping and error messages of robolab.arm.robots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from hypothesis import given, settings
from hypothesis import strategies as st

import robolab.arm as arm
from robolab.errors import RobotError


def _names() -> str:
    return ", ".join(i.name for i in arm.catalogue())


def test_catalogue_has_own_assets_and_example_robot_data():
    """The catalogue lists the two own assets first, then at least Panda and UR5."""
    names = [i.name for i in arm.catalogue()]
    assert names[:2] == ["single_link", "planar_2r"]
    assert {"panda", "ur5"} <= set(names)
    by = {i.name: i for i in arm.catalogue()}
    assert by["single_link"].source == "robolab"
    assert by["panda"].source == "example-robot-data"
    assert all(i.urdf.is_file() for i in arm.catalogue())


@pytest.mark.parametrize("info", arm.catalogue(), ids=lambda i: i.name)
def test_every_catalogue_robot_loads(info):
    """Every catalogue robot loads, has its ee frame, a home inside the limits, finite limits."""
    robot = arm.load_robot(info.name)
    assert robot.nv == len(robot.joint_names) == robot.home.size
    assert robot.model.frames[robot.ee_frame_id].name == info.ee_frame
    assert np.all(robot.home >= robot.lower) and np.all(robot.home <= robot.upper)
    assert np.all(robot.effort_limit > 0)
    # the home configuration is not singular for the default task
    J = arm.jacobian(robot, robot.home)[arm.task_indices(info.task_axes)]
    assert arm.manipulability(J) > info.singularity_warning


def test_panda_has_seven_joints_and_locked_fingers(panda):
    """Panda: 7 arm joints controlled, both fingers locked at 0.02 m."""
    assert panda.nv == 7
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert panda.locked_joints == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
    np.testing.assert_allclose(panda.effort_limit, [87, 87, 87, 87, 12, 12, 12])


def test_unknown_name_names_what_exists():
    """An unknown robot name raises RobotError listing the catalogue."""
    with pytest.raises(RobotError) as exc:
        arm.load_robot("r2d2")
    assert str(exc.value) == (
        f"unknown robot 'r2d2'; known robots: {_names()} (or give a path to a .urdf file)"
    )


def test_missing_urdf_path(tmp_path):
    """A path to a .urdf file that does not exist raises RobotError naming it."""
    p = tmp_path / "nothing.urdf"
    with pytest.raises(RobotError) as exc:
        arm.load_robot(p)
    assert str(exc.value) == f"robot file '{p}' does not exist; known robots by name: {_names()}"


def test_path_must_be_urdf(tmp_path):
    """A path that is not a .urdf file is refused before anything is read."""
    p = tmp_path / "robot.txt"
    p.write_text("<robot/>")
    with pytest.raises(RobotError) as exc:
        arm.load_robot(str(p))
    assert str(exc.value) == f"a robot path must name a .urdf file (got '{p}')"


def test_garbage_urdf_reports_parser_error(tmp_path):
    """A .urdf file pinocchio cannot parse raises RobotError, not a pinocchio exception."""
    p = tmp_path / "broken.urdf"
    p.write_text("this is not xml")
    with pytest.raises(RobotError) as exc:
        arm.load_robot(p)
    assert str(exc.value).startswith(f"robot file '{p.resolve()}' could not be loaded: ")


def test_unknown_ee_frame():
    """An end-effector frame that is not in the model raises RobotError listing the frames."""
    with pytest.raises(RobotError) as exc:
        arm.load_robot("planar_2r", ee_frame="gripper")
    path = arm.assets_dir() / "planar_2r.urdf"
    assert str(exc.value) == (
        f"end-effector frame 'gripper' is not in '{path}'; frames: universe, base_link, "
        "shoulder, link1, elbow, link2, ee_joint, ee"
    )


def test_user_urdf_path_with_package_meshes_and_zero_effort():
    """A user URDF path (package:// meshes, effort 0) loads; 0 effort means unlimited."""
    share = arm.example_robot_data_dir()
    path = share / "example-robot-data/robots/double_pendulum_description/urdf/double_pendulum.urdf"
    robot = arm.load_robot(path)
    assert robot.info.source == "user"
    assert robot.joint_names == ("joint1", "joint2")
    assert robot.ee_frame == "link2"
    assert np.all(np.isinf(robot.effort_limit))
    scene = robot.urdf.scene  # meshes resolved offline from the wheel
    assert len(scene.geometry) > 0
    # and it simulates: unlimited effort, default task axes cut to the position rows
    traj = arm.simulate(robot, arm.ComputedTorque(), arm.JointQuintic([0, 0], [1, 1], 1.0), 1.2)
    assert traj.ok and np.abs(traj.errors).max() < 1e-3
    assert arm.Cartesian().task_axes(robot) == ("x", "y")


def _yourdfpy_pose(urdf: yourdfpy.URDF, cfg: np.ndarray, link: str) -> np.ndarray:
    urdf.update_cfg(cfg)
    return urdf.get_transform(link, urdf.base_link)


@pytest.fixture(scope="module")
def light_urdfs():
    cache: dict[str, yourdfpy.URDF] = {}

    def get(robot: arm.Robot) -> yourdfpy.URDF:
        if robot.name not in cache:
            cache[robot.name] = yourdfpy.URDF.load(
                str(robot.urdf_path), load_meshes=False, build_scene_graph=True
            )
        return cache[robot.name]

    return get


@pytest.mark.parametrize("name", ["panda", "ur5", "kinova", "planar_2r", "z1"])
def test_display_cfg_maps_by_name(name, light_urdfs):
    """yourdfpy, fed display_cfg(q), puts the end effector where pinocchio does."""
    robot = arm.load_robot(name)
    urdf = light_urdfs(robot)
    rng = np.random.default_rng(7)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    ee_link = robot.model.frames[robot.ee_frame_id].name
    for _ in range(5):
        theta = rng.uniform(lo, hi)
        q = robot.to_pinocchio(theta)
        cfg = robot.display_cfg(q)
        assert cfg.shape == (len(robot.display_joint_names),)
        T = _yourdfpy_pose(urdf, cfg, ee_link)
        M = arm.ee_pose(robot, theta)
        np.testing.assert_allclose(T[:3, 3], M.translation, atol=1e-9)
        np.testing.assert_allclose(T[:3, :3], M.rotation, atol=1e-9)


def test_display_cfg_places_locked_fingers(panda):
    """Panda's display configuration holds the finger joint at its locked value."""
    names = panda.display_joint_names
    assert names[-1] == "panda_finger_joint1"  # the mimic joint2 is not actuated in yourdfpy
    cfg = panda.display_cfg(panda.home)
    assert cfg[-1] == 0.02
    np.testing.assert_array_equal(cfg[:7], panda.home)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-20, 20), min_size=6, max_size=6))
def test_continuous_joint_round_trip(values):
    """theta -> pinocchio q ((cos, sin) for continuous joints) -> theta round-trips mod 2 pi."""
    robot = arm.load_robot("kinova")
    theta = np.array(values)
    q = robot.to_pinocchio(theta)
    assert q.shape == (robot.model.nq,) == (9,)
    back = robot.from_pinocchio(q)
    wrapped = np.angle(np.exp(1j * (back - theta)))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-9)
    cont = np.array([k == "continuous" for k in robot.joint_kinds])
    np.testing.assert_allclose(back[~cont], theta[~cont])
    # pinocchio agrees that the two configurations are the same point
    diff = pin.difference(robot.model, q, robot.to_pinocchio(back))
    np.testing.assert_allclose(diff, 0, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-2.5, 2.5), min_size=7, max_size=7))
def test_display_cfg_round_trip(values):
    """display_cfg and theta_from_display_cfg are inverse by joint name (Panda)."""
    robot = arm.load_robot("panda")
    theta = np.array(values)
    np.testing.assert_array_equal(robot.theta_from_display_cfg(robot.display_cfg(theta)), theta)


def test_theta_shape_is_checked(panda):
    """A configuration of the wrong length raises RobotError naming the joints."""
    with pytest.raises(RobotError) as exc:
        panda.to_pinocchio(np.zeros(3))
    assert str(exc.value) == (
        "theta must have shape (7,) for 'panda', one value per joint panda_joint1, "
        "panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7 "
        "(got (3,))"
    )


def test_own_assets_load_in_yourdfpy_with_colours():
    """single_link and planar_2r build a yourdfpy scene of primitives, each coloured by its
    named <material>."""
    for name in ("single_link.urdf", "planar_2r.urdf"):
        urdf = yourdfpy.URDF.load(str(Path(arm.assets_dir()) / name), load_meshes=True)
        colours = {m.name: m.color.rgba for m in urdf.robot.materials}
        visuals = [v for link in urdf.robot.links for v in link.visuals]
        assert len(visuals) == len(urdf.scene.geometry) >= 5
        for v in visuals:
            assert v.geometry.mesh is None  # primitives only: nothing to fetch
            assert v.material.name in colours
        for geom in urdf.scene.geometry.values():
            rgba = np.asarray(geom.visual.main_color) / 255.0
            assert min(np.abs(np.asarray(c) - rgba).max() for c in colours.values()) < 0.01


def test_single_link_inertia_about_joint(single):
    """The single link's inertia about its vertical joint is the documented 0.18725 kg m^2."""
    M = pin.crba(single.model, single.data, np.zeros(1))
    assert M[0, 0] == pytest.approx(0.18725458, rel=1e-6)
    # vertical axis: gravity exerts no torque in any configuration
    for th in (0.0, 1.0, 2.5):
        g = pin.computeGeneralizedGravity(single.model, single.data, np.array([th]))
        assert abs(g[0]) < 1e-12


def test_planar_2r_stretched_out_is_singular(planar):
    """planar_2r at q2 = 0 has a singular (x, z) Jacobian; its reach is 0.9 m."""
    J = arm.jacobian(planar, np.array([0.3, 0.0]))[[0, 2]]
    assert abs(np.linalg.det(J)) < 1e-12
    p = arm.ee_pose(planar, np.array([0.0, 0.0])).translation
    np.testing.assert_allclose(p, [0.9, 0.12, 0.6], atol=1e-12)


@pytest.mark.parametrize("name", ["single_link", "planar_2r"])
def test_own_assets_draw_with_viser_urdf(name):
    """ViserUrdf builds the own assets (one mesh per visual) and poses them by display_cfg."""
    viser = pytest.importorskip("viser")
    from viser.extras import ViserUrdf

    robot = arm.load_robot(name)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = ViserUrdf(server, robot.urdf, root_node_name=f"/{name}")
        assert tuple(view.get_actuated_joint_names()) == robot.display_joint_names
        view.update_cfg(robot.display_cfg(robot.home))
        visuals = sum(len(link.visuals) for link in robot.urdf.robot.links)
        assert len(view._meshes) == visuals
    finally:
        server.stop()
