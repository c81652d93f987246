"""Robot catalogue and loading: own assets, example-robot-data robots, user URDF files.

A :class:`Robot` carries a pinocchio model of the *controlled* joints (locked joints such as
the Panda's fingers are removed with ``pinocchio.buildReducedModel``) and the mapping from
pinocchio's configuration to the URDF joints **by joint name** (viser-notes, "URDF and
robots"): pinocchio orders its q along the joint tree and stores a continuous joint as
(cos, sin) (nq = 2, nv = 1), while yourdfpy / ``viser.extras.ViserUrdf`` expect one value per
actuated URDF joint in URDF order.

Everywhere else in :mod:`robolab.arm` a configuration is ``theta``: one number per controlled
joint (angle [rad] or displacement [m]), in pinocchio's joint order, so controllers can use
plain vector arithmetic. :meth:`Robot.to_pinocchio` / :meth:`Robot.from_pinocchio` convert.

Nothing here touches the network: meshes are resolved from ``package://`` URIs against the
installed example-robot-data wheel (``site-packages/cmeel.prefix/share``) and the URDF's own
directory.
"""

from __future__ import annotations

import functools
import os
import sys
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from ..errors import RobotError

__all__ = [
    "Robot",
    "RobotInfo",
    "assets_dir",
    "catalogue",
    "example_robot_data_dir",
    "load_robot",
]

JointKind = Literal["revolute", "continuous", "prismatic"]

_TASK_AXES_6 = ("x", "y", "z", "rx", "ry", "rz")


@dataclass(frozen=True)
class RobotInfo:
    """One catalogue entry: where a robot's URDF is and how robolab uses it."""

    name: str
    """Catalogue name passed to :func:`load_robot`, e.g. ``"panda"``."""
    title: str
    """Human-readable name for menus."""
    urdf: Path
    """Absolute path of the URDF file."""
    source: Literal["robolab", "example-robot-data", "user"]
    """Where the model comes from: robolab's own ``assets/``, the example-robot-data wheel, or
    a path the user gave."""
    ee_frame: str
    """Name of the pinocchio frame used as end effector (Cartesian control, plots)."""
    home: tuple[float, ...] = ()
    """Home configuration theta, one value per controlled joint [rad or m]; empty = the
    neutral configuration clipped into the joint limits."""
    locked_joints: tuple[tuple[str, float], ...] = ()
    """Joints held fixed and removed from the dynamics, as (URDF joint name, value [rad or m])
    (e.g. the Panda's fingers)."""
    task_axes: tuple[str, ...] = _TASK_AXES_6
    """Default Cartesian task axes, a subset of ("x", "y", "z", "rx", "ry", "rz") in that order
    (e.g. ("x", "z") for the planar 2R arm, whose Jacobian is then square)."""
    singularity_warning: float = 1e-3
    """Default manipulability below which Cartesian control warns of a near singularity
    [m^k rad^(m-k) for k position and m-k orientation task rows]."""
    description: str = ""
    """One or two sentences for the studio's robot menu."""
    package_dirs: tuple[Path, ...] = field(default=(), repr=False)
    """Directories searched for ``package://NAME/...`` mesh URIs (each holds NAME/)."""


def assets_dir() -> Path:
    """robolab's own ``assets/`` directory (``$ROBOLAB_ASSETS`` overrides it)."""
    env = os.environ.get("ROBOLAB_ASSETS")
    if env:
        return Path(env)
    # src/robolab/arm/robots.py -> repository root (the package is installed editable).
    return Path(__file__).resolve().parents[3] / "assets"


@functools.cache
def example_robot_data_dir() -> Path | None:
    """``.../cmeel.prefix/share`` holding ``example-robot-data/robots`` (None if not installed).

    example-robot-data 6 wheels carry only model files, no Python module (viser-notes), so the
    directory is found on ``sys.path``.
    """
    for entry in sys.path:
        share = Path(entry or ".") / "cmeel.prefix" / "share"
        if (share / "example-robot-data" / "robots").is_dir():
            return share.resolve()
    return None


# name, title, path under example-robot-data/robots, ee frame, home, locked, description
_ERD_ROBOTS: tuple[
    tuple[str, str, str, str, tuple[float, ...], tuple[tuple[str, float], ...], str], ...
] = (
    (
        "panda",
        "Franka Emika Panda",
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        (0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398),
        (("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)),
        "7-joint redundant arm (fingers locked open): the Jacobian is 6 x 7.",
    ),
    (
        "ur5",
        "Universal Robots UR5",
        "ur_description/urdf/ur5_robot.urdf",
        "tool0",
        (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0),
        (),
        "6-joint industrial arm: square Jacobian, wrist and elbow singularities.",
    ),
    (
        "ur3",
        "Universal Robots UR3",
        "ur_description/urdf/ur3_robot.urdf",
        "tool0",
        (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0),
        (),
        "Small 6-joint industrial arm.",
    ),
    (
        "ur10",
        "Universal Robots UR10",
        "ur_description/urdf/ur10_robot.urdf",
        "tool0",
        (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0),
        (),
        "Large 6-joint industrial arm: heavy links, strong coupling.",
    ),
    (
        "kinova",
        "Kinova Jaco2 (6 joints)",
        "kinova_description/robots/kinova.urdf",
        "j2s6s200_end_effector",
        (1.5707, 2.618, 4.7124, 3.1415, 2.618, 0.0),  # SRDF "arm_up", joint 3 in its limits
        (),
        "Light 6-joint arm with continuous joints (pinocchio stores them as cos, sin).",
    ),
    (
        "xarm7",
        "UFACTORY xArm7",
        "xarm_description/urdf/xarm7.urdf",
        "link_eef",
        (0.0, -0.5, 0.0, 1.0, 0.0, 1.5, 0.0),
        (),
        "7-joint redundant arm.",
    ),
    (
        "z1",
        "Unitree Z1",
        "z1_description/urdf/z1.urdf",
        "gripperStator",
        (0.0, 1.0, -1.0, 0.0, 0.0, 0.0),
        (("jointGripper", 0.0),),
        "Light 6-joint arm (gripper locked).",
    ),
)


def _own_robots() -> list[RobotInfo]:
    root = assets_dir()
    out = []
    single = root / "single_link.urdf"
    if single.is_file():
        out.append(
            RobotInfo(
                name="single_link",
                title="Single link (motor + gearbox)",
                urdf=single,
                source="robolab",
                ee_frame="tip",
                home=(0.0,),
                task_axes=("y",),
                singularity_warning=1e-3,
                description=(
                    "One link on a vertical axis driven through a gearbox: the single-joint "
                    "model of sections 176.3-176.4, gravity-free."
                ),
                package_dirs=(root,),
            )
        )
    planar = root / "planar_2r.urdf"
    if planar.is_file():
        out.append(
            RobotInfo(
                name="planar_2r",
                title="Planar 2R arm",
                urdf=planar,
                source="robolab",
                ee_frame="ee",
                home=(0.4, 1.2),
                task_axes=("x", "z"),
                # w = l1 l2 |sin q2| = 0.2 |sin q2| m^2: warn below about 6 degrees of elbow.
                singularity_warning=0.02,
                description=(
                    "Two links in a vertical plane under gravity; stretched out (elbow = 0) "
                    "it is singular: the classic demo of the Jacobian losing rank."
                ),
                package_dirs=(root,),
            )
        )
    return out


def _erd_robots() -> list[RobotInfo]:
    share = example_robot_data_dir()
    if share is None:
        return []
    robots = share / "example-robot-data" / "robots"
    out = []
    for name, title, rel, ee, home, locked, desc in _ERD_ROBOTS:
        path = robots / rel
        if path.is_file():
            out.append(
                RobotInfo(
                    name=name,
                    title=title,
                    urdf=path,
                    source="example-robot-data",
                    ee_frame=ee,
                    home=home,
                    locked_joints=locked,
                    task_axes=_TASK_AXES_6,
                    singularity_warning=1e-3,
                    description=desc,
                    package_dirs=(share,),
                )
            )
    return out


@functools.cache
def catalogue() -> tuple[RobotInfo, ...]:
    """Every robot :func:`load_robot` knows by name: robolab's own assets first (single_link,
    planar_2r), then the example-robot-data robots found in the installed wheel (panda, ur5,
    ur3, ur10, kinova, xarm7, z1 when present)."""
    return tuple(_own_robots() + _erd_robots())


def _names() -> str:
    return ", ".join(info.name for info in catalogue())


# -- loading ------------------------------------------------------------------------------


def _is_path_like(name_or_path: str | os.PathLike[str]) -> bool:
    if isinstance(name_or_path, os.PathLike):
        return True
    s = str(name_or_path)
    return s.lower().endswith(".urdf") or "/" in s or os.sep in s


def _user_info(path_like: str | os.PathLike[str], ee_frame: str | None) -> RobotInfo:
    path = Path(path_like).expanduser()
    if path.suffix.lower() != ".urdf":
        raise RobotError(f"a robot path must name a .urdf file (got '{path}')")
    if not path.is_file():
        raise RobotError(f"robot file '{path}' does not exist; known robots by name: {_names()}")
    path = path.resolve()
    dirs = [path.parent, *list(path.parents)[:3]]
    share = example_robot_data_dir()
    if share is not None:
        dirs.append(share)
    return RobotInfo(
        name=path.stem,
        title=path.name,
        urdf=path,
        source="user",
        ee_frame=ee_frame or "",
        description=f"User robot from {path}",
        package_dirs=tuple(dirs),
    )


def _joint_kind(jm) -> JointKind | None:
    short = jm.shortname()
    if jm.nq == 2 and jm.nv == 1 and short.startswith("JointModelRUB"):
        return "continuous"
    if jm.nq == 1 and jm.nv == 1:
        if short.startswith("JointModelR"):
            return "revolute"
        if short.startswith("JointModelP"):
            return "prismatic"
    return None


def _default_ee_frame(model: pin.Model) -> str:
    # The last frame attached to the last joint of the tree: for a serial arm, its tip.
    last = model.njoints - 1
    name = model.names[last]
    for frame in model.frames:
        if frame.parentJoint == last:
            name = frame.name
    return name


def load_robot(
    name_or_path: str | os.PathLike[str],
    *,
    ee_frame: str | None = None,
) -> Robot:
    """Load a catalogue robot by name (``"panda"``) or a user URDF by path (``"arm.urdf"``).

    A string ending in ``.urdf`` or containing a path separator is a path; anything else is a
    catalogue name. ``ee_frame`` overrides the end-effector frame (default: the catalogue's,
    or for a user URDF the last frame of the last joint).

    Raises :class:`robolab.errors.RobotError` naming what was asked and what exists: an
    unknown name, a path that is not an existing ``.urdf`` file, a file pinocchio cannot
    parse, an unsupported joint type (only revolute, continuous and prismatic joints of a
    fixed-base arm), an unknown frame.
    """
    if _is_path_like(name_or_path):
        info = _user_info(name_or_path, ee_frame)
    else:
        name = str(name_or_path).strip()
        found = [i for i in catalogue() if i.name == name]
        if not found:
            raise RobotError(
                f"unknown robot {name!r}; known robots: {_names()} (or give a path to a .urdf file)"
            )
        info = found[0]
        if ee_frame is not None:
            info = replace(info, ee_frame=ee_frame)
    return Robot._build(info)


class Robot:
    """A loaded robot: pinocchio model of the controlled joints, limits, URDF for display.

    Build with :func:`load_robot`. Attributes are read-only by convention. One Robot may be
    shared by several threads (e.g. the studio's per-student workers): the functions of
    :mod:`robolab.arm` compute in :meth:`work_data`, a pinocchio workspace per thread, and
    simulators copy the model.
    """

    info: RobotInfo
    """The catalogue entry (or the user-path entry) this robot was built from."""
    model: pin.Model
    """pinocchio model of the controlled joints (locked joints removed)."""
    data: pin.Data
    """A pinocchio workspace for :attr:`model` (for the caller's own use; robolab.arm's
    functions use :meth:`work_data` instead)."""
    joint_names: tuple[str, ...]
    """Controlled joint names, in pinocchio (= theta) order."""
    joint_kinds: tuple[JointKind, ...]
    """"revolute", "continuous" or "prismatic" per controlled joint."""
    nv: int
    """Number of controlled joints (length of theta and of the velocity) [-]."""
    lower: np.ndarray
    """Lower position limit per joint [rad or m] (-inf for continuous joints)."""
    upper: np.ndarray
    """Upper position limit per joint [rad or m] (+inf for continuous joints)."""
    effort_limit: np.ndarray
    """Effort limit per joint from the URDF [N m or N]; inf where the URDF gives 0 or none."""
    velocity_limit: np.ndarray
    """Velocity limit per joint from the URDF [rad/s or m/s]; inf where it gives 0 or none."""
    ee_frame: str
    """End-effector frame name."""
    ee_frame_id: int
    """pinocchio index of :attr:`ee_frame` in :attr:`model`."""
    home: np.ndarray
    """Home configuration theta [rad or m]."""
    _tls: threading.local
    """Per-thread pinocchio workspaces (:meth:`work_data`)."""
    _locked: dict[str, float]
    """Locked URDF joint name -> its fixed value [rad or m]."""
    _idx_q: np.ndarray
    """Index in q of each controlled joint's first coordinate (int array, length nv)."""
    _cont: np.ndarray
    """Which controlled joints are continuous (bool array, length nv)."""
    _identity_q: bool
    """Whether q equals theta (no continuous joint)."""

    @classmethod
    def _build(cls, info: RobotInfo) -> Robot:
        try:
            full = pin.buildModelFromUrdf(str(info.urdf))
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError with the reason
            raise RobotError(f"robot file '{info.urdf}' could not be loaded: {exc}") from None
        if full.njoints <= 1:
            raise RobotError(f"robot file '{info.urdf}' has no movable joint")
        names_full = [full.names[i] for i in range(1, full.njoints)]
        locked_values: dict[str, float] = {}
        lock_ids = []
        q_lock = pin.neutral(full)
        for jname, value in info.locked_joints:
            if not full.existJointName(jname):
                raise RobotError(
                    f"locked joint {jname!r} is not in '{info.urdf}'; joints: "
                    + ", ".join(names_full)
                )
            jid = full.getJointId(jname)
            lock_ids.append(jid)
            q_lock[full.joints[jid].idx_q] = value
            locked_values[jname] = float(value)
        model = pin.buildReducedModel(full, lock_ids, q_lock) if lock_ids else full
        kinds: list[JointKind] = []
        for i in range(1, model.njoints):
            kind = _joint_kind(model.joints[i])
            if kind is None:
                raise RobotError(
                    f"joint {model.names[i]!r} of '{info.urdf}' has type "
                    f"{model.joints[i].shortname()}; robolab.arm supports fixed-base arms with "
                    "revolute, continuous and prismatic joints"
                )
            kinds.append(kind)
        self = cls.__new__(cls)
        self.info = info
        self.model = model
        self.data = model.createData()
        self._tls = threading.local()
        self.joint_names = tuple(model.names[i] for i in range(1, model.njoints))
        self.joint_kinds = tuple(kinds)
        self.nv = int(model.nv)
        self._locked = locked_values
        idx_q = np.array([model.joints[i].idx_q for i in range(1, model.njoints)])
        self._idx_q = idx_q
        cont = np.array([k == "continuous" for k in kinds])
        self._cont = cont
        self._identity_q = not bool(cont.any())
        lo = model.lowerPositionLimit[idx_q].astype(float)
        hi = model.upperPositionLimit[idx_q].astype(float)
        lo[cont], hi[cont] = -np.inf, np.inf
        bad = ~(lo < hi)  # URDFs that state (0, 0) or nothing: no usable limit
        lo[bad], hi[bad] = -np.inf, np.inf
        self.lower, self.upper = lo, hi
        eff = np.asarray(model.effortLimit, dtype=float).copy()
        eff[~(eff > 0)] = np.inf
        vel = np.asarray(model.velocityLimit, dtype=float).copy()
        vel[~(vel > 0)] = np.inf
        self.effort_limit, self.velocity_limit = eff, vel
        for arr in (lo, hi, eff, vel):
            arr.setflags(write=False)
        ee = info.ee_frame or _default_ee_frame(model)
        if not model.existFrame(ee):
            frames = ", ".join(f.name for f in model.frames)
            raise RobotError(f"end-effector frame {ee!r} is not in '{info.urdf}'; frames: {frames}")
        self.ee_frame = ee
        # A URDF link and the fixed joint leading to it may share a name (z1): take the body.
        ids = [i for i, f in enumerate(model.frames) if f.name == ee]
        bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
        self.ee_frame_id = int((bodies or ids)[0])
        if info.home:
            if len(info.home) != self.nv:
                raise RobotError(
                    f"home configuration of {info.name!r} has {len(info.home)} values for "
                    f"{self.nv} joints"
                )
            home = np.array(info.home, dtype=float)
        else:
            home = np.zeros(self.nv)
        home = np.clip(home, lo, hi)
        home.setflags(write=False)
        self.home = home
        return self

    def work_data(self) -> pin.Data:
        """A pinocchio Data for :attr:`model` private to the calling thread."""
        data = getattr(self._tls, "data", None)
        if data is None:
            data = self._tls.data = self.model.createData()
        return data

    # -- identity -------------------------------------------------------------------------

    @property
    def name(self) -> str:
        """Catalogue name (or the URDF file's stem for a user path)."""
        return self.info.name

    @property
    def urdf_path(self) -> Path:
        """Absolute path of the URDF file."""
        return self.info.urdf

    @property
    def locked_joints(self) -> dict[str, float]:
        """Locked joints and their fixed values [rad or m]."""
        return dict(self._locked)

    @property
    def sample_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) per joint with +/-pi where a limit is infinite (continuous joints):
        the range random or default configurations are drawn from [rad or m]."""
        return (
            np.where(np.isfinite(self.lower), self.lower, -np.pi),
            np.where(np.isfinite(self.upper), self.upper, np.pi),
        )

    @property
    def has_continuous(self) -> bool:
        """Whether some joint is continuous (pinocchio q differs from theta)."""
        return not self._identity_q

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, ee_frame={self.ee_frame!r})"

    # -- configuration mapping -------------------------------------------------------------

    def to_pinocchio(self, theta: np.ndarray) -> np.ndarray:
        """pinocchio configuration q (length nq) for joint coordinates theta (length nv).

        Continuous joints become (cos theta, sin theta); other joints are copied.
        """
        theta = self._check_theta(theta)
        if self._identity_q:
            return theta.copy()
        q = np.empty(self.model.nq)
        q[self._idx_q] = theta
        c = self._cont
        q[self._idx_q[c]] = np.cos(theta[c])
        q[self._idx_q[c] + 1] = np.sin(theta[c])
        return q

    def from_pinocchio(self, q: np.ndarray) -> np.ndarray:
        """Joint coordinates theta (length nv) of a pinocchio configuration q (length nq).

        A continuous joint's angle is atan2(sin, cos), in (-pi, pi].
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,):
            raise RobotError(
                f"q must have shape ({self.model.nq},) for {self.name!r} (got {q.shape})"
            )
        theta = q[self._idx_q].copy()
        c = self._cont
        theta[c] = np.arctan2(q[self._idx_q[c] + 1], q[self._idx_q[c]])
        return theta

    def _check_theta(self, theta: np.ndarray) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.nv,):
            raise RobotError(
                f"theta must have shape ({self.nv},) for {self.name!r}, one value per joint "
                f"{', '.join(self.joint_names)} (got {theta.shape})"
            )
        return theta

    @functools.cached_property
    def display_joint_names(self) -> tuple[str, ...]:
        """Actuated URDF joints in yourdfpy / ViserUrdf order (mimic joints excluded)."""
        import yourdfpy

        light = yourdfpy.URDF.load(str(self.urdf_path), load_meshes=False, build_scene_graph=False)
        return tuple(light.actuated_joint_names)

    @functools.cached_property
    def _display_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        names = self.display_joint_names
        index = {n: i for i, n in enumerate(self.joint_names)}
        src = np.array([index.get(n, -1) for n in names], dtype=int)
        fixed = np.array([self._locked.get(n, 0.0) for n in names], dtype=float)
        return src, fixed, src >= 0

    def display_cfg(self, q: np.ndarray) -> np.ndarray:
        """yourdfpy actuated-joint configuration for ``ViserUrdf.update_cfg``, mapped BY NAME.

        ``q`` is either pinocchio's configuration (length nq, continuous joints as cos, sin) or
        theta (length nv); for robots without continuous joints the two coincide. Locked joints
        get their locked value; URDF joints unknown to the model get 0.
        """
        q = np.asarray(q, dtype=float)
        if q.shape == (self.model.nq,) and not self._identity_q:
            theta = self.from_pinocchio(q)
        else:
            theta = self._check_theta(q)
        src, fixed, have = self._display_map
        out = fixed.copy()
        out[have] = theta[src[have]]
        return out

    def theta_from_display_cfg(self, cfg: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`display_cfg`: theta from a yourdfpy configuration (by name)."""
        cfg = np.asarray(cfg, dtype=float)
        names = self.display_joint_names
        if cfg.shape != (len(names),):
            raise RobotError(
                f"cfg must have shape ({len(names)},) for {self.name!r} (got {cfg.shape})"
            )
        pos = {n: i for i, n in enumerate(names)}
        theta = self.home.copy()
        for j, n in enumerate(self.joint_names):
            if n in pos:
                theta[j] = cfg[pos[n]]
        return theta

    def _filename_handler(self, fname: str) -> str:
        # yourdfpy calls this with keyword "fname" (viser-notes); resolve package:// offline.
        if fname.startswith("package://"):
            rel = fname[len("package://") :]
            for d in self.info.package_dirs:
                cand = Path(d) / rel
                if cand.is_file():
                    return str(cand)
            # Try without the package name, relative to the URDF's directory.
            tail = rel.split("/", 1)[-1]
            cand = self.urdf_path.parent / tail
            if cand.is_file():
                return str(cand)
            return str(Path(self.info.package_dirs[0]) / rel) if self.info.package_dirs else rel
        if fname.startswith("file://"):
            fname = fname[len("file://") :]
        p = Path(fname)
        if not p.is_absolute():
            p = self.urdf_path.parent / p
        return str(p)

    @functools.cached_property
    def urdf(self):  # -> yourdfpy.URDF
        """yourdfpy.URDF with meshes loaded offline, for ``viser.extras.ViserUrdf`` (lazy)."""
        import yourdfpy

        def handler(fname: str) -> str:
            return self._filename_handler(fname)

        try:
            return yourdfpy.URDF.load(
                str(self.urdf_path),
                filename_handler=handler,
                load_meshes=True,
                build_scene_graph=True,
            )
        except Exception as exc:
            raise RobotError(
                f"robot file '{self.urdf_path}' could not be displayed: {exc}"
            ) from None
