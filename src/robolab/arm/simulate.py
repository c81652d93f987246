"""Forward-dynamics simulation at a fixed rate: ``simulate()`` and the step-wise ``Simulator``.

Each step (dt = 1 ms by default) the controller's law computes a command from the state at
the start of the step (zero-order hold, as a 1 kHz digital controller), the drives turn it
into joint torques (voltage -> torque with back-EMF, saturation at the effort limit,
viscous friction), pinocchio's ``aba`` gives theta'' = D^-1 (tau - C - G - F) (176.49 solved
for the acceleration, rotor inertia as armature), and the state is advanced by

- ``integrator="euler"`` (default): semi-implicit (symplectic) Euler,
  v += dt theta''; theta += dt v, one ``aba`` per step;
- ``integrator="rk4"``: classical Runge-Kutta on (theta, v) with the command held, four
  ``aba`` per step (the tests' reference integrator).

Divergence (a non-finite state or a joint speed above ``runaway_velocity``) stops the run.
Decision: it does **not** raise. ``simulate()`` and ``Simulator.step()`` return the
trajectory up to the last good sample with ``failure`` set to a
:class:`robolab.errors.SimulationError` whose message says when, which joint and what to try;
``Trajectory.raise_for_failure()`` raises it. A studio shows the message and keeps the last
good frame; a notebook can inspect the data that led to the blow-up. (Bad *arguments* still
raise the robolab error family at once.)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin

from ..errors import ParameterError, SimulationError, check_number
from .controllers import (
    Cartesian,
    ComputedTorque,
    IndependentJoint,
    Law,
    _CartesianLaw,
    _CTLaw,
    _IJLaw,
)
from .dynamics import Drive, drives_for
from .robots import Robot
from .trajectory import CartesianReference, CartesianSamples, JointReference, JointSamples

__all__ = ["SimState", "Simulator", "Trajectory", "ee_path", "simulate"]

Controller = IndependentJoint | ComputedTorque | Cartesian
Reference = JointReference | CartesianReference

_MAX_STEPS = 2_000_000
# numpy >= 2 has clip as a single ufunc (one call instead of minimum + maximum).
_umath = getattr(getattr(np, "_core", None), "umath", None)
_clip: Callable[..., np.ndarray] = getattr(_umath, "clip", None) or np.clip
_CHECK_EVERY = 16  # divergence check interval [steps]; NaN persists, so nothing is missed


@dataclass(frozen=True)
class Trajectory:
    """A simulated run (or one chunk of a :class:`Simulator`), as arrays over samples.

    Sample i is the state at time t[i] (the start of step i), the command the controller
    issued for that step, the desired values at t[i] and the tracking error at t[i].
    End-effector fields are computed on first access by forward kinematics (the 1 kHz loop
    does not pay for them).
    """

    t: np.ndarray
    """Time [s], shape (n,)."""
    q: np.ndarray
    """Joint coordinates theta [rad or m], shape (n, nv)."""
    qd: np.ndarray
    """Joint velocities theta' [rad/s or m/s], shape (n, nv)."""
    qdd: np.ndarray
    """Joint accelerations theta'' over each step [rad/s^2 or m/s^2], shape (n, nv)."""
    tau: np.ndarray
    """Joint torques applied by the drives after saturation [N m or N], shape (n, nv)."""
    command: np.ndarray
    """Controller output before the drives: motor voltage [V] or joint torque [N m]."""
    command_unit: Literal["V", "N m"]
    """Unit of :attr:`command`: "V" (independent joint) or "N m" (computed torque, Cartesian)."""
    errors: np.ndarray
    """Tracking error, shape (n, m): theta_d - theta [rad] per joint, or [e_p; e_o] [m, rad]
    on the Cartesian task axes (e_p = p_d - p, errata)."""
    error_labels: tuple[str, ...]
    """Name of each error column (joint names, or task axes "x", ..., "rz")."""
    saturated: np.ndarray
    """Whether each joint's torque was clipped at its effort limit, shape (n, nv) bool."""
    q_des: np.ndarray | None
    """Desired joint coordinates theta_d [rad or m] (joint references; else None)."""
    qd_des: np.ndarray | None
    """Desired joint velocities [rad/s or m/s] (joint references; else None)."""
    manipulability: np.ndarray | None
    """Manipulability sqrt(det(J J^T)) of the task Jacobian (Cartesian control; else None)."""
    warnings: tuple[str, ...]
    """Things to tell the student: saturation, joint limits, near singularity, design notes."""
    failure: SimulationError | None
    """Why the run stopped early (divergence), or None when it completed."""
    joint_names: tuple[str, ...]
    """Controlled joint names (columns of q, qd, tau)."""
    dt: float
    """Integration step [s]."""
    p_des: np.ndarray | None = field(default=None, repr=False)
    """Desired end-effector position [m] (Cartesian references; else None), shape (n, 3)."""
    R_des: np.ndarray | None = field(default=None, repr=False)
    """Desired end-effector rotation (Cartesian references; else None), shape (n, 3, 3)."""
    robot: Robot | None = field(default=None, repr=False, compare=False)
    """The robot simulated (used for the lazy end-effector fields)."""
    warning_steps: tuple[int, ...] = field(default=(), repr=False)
    """Step index k (at t = k dt) of each of :attr:`warnings`: the sample where its event
    first occurred; design notes carry the chunk's first step. A live animation that runs
    ahead of what it shows releases each warning when it shows that step."""

    @property
    def ok(self) -> bool:
        """True when the run completed without diverging."""
        return self.failure is None

    def raise_for_failure(self) -> None:
        """Raise :attr:`failure` if the run diverged."""
        if self.failure is not None:
            raise self.failure

    def __len__(self) -> int:
        return int(self.t.size)

    def _fk(self, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        robot = self.robot
        n = thetas.shape[0]
        P = np.empty((n, 3))
        Rs = np.empty((n, 3, 3))
        if robot is None:
            P[:], Rs[:] = np.nan, np.nan
            return P, Rs
        model = robot.model
        data = model.createData()
        fid = robot.ee_frame_id
        conv = robot.has_continuous
        for i in range(n):
            pq = robot.to_pinocchio(thetas[i]) if conv else thetas[i]
            pin.forwardKinematics(model, data, pq)
            M = pin.updateFramePlacement(model, data, fid)
            P[i] = M.translation
            Rs[i] = M.rotation
        return P, Rs

    @functools.cached_property
    def _ee(self) -> tuple[np.ndarray, np.ndarray]:
        return self._fk(self.q)

    @functools.cached_property
    def _ee_des(self) -> tuple[np.ndarray, np.ndarray]:
        if self.p_des is not None and self.R_des is not None:
            return self.p_des, self.R_des
        if self.q_des is None:  # pragma: no cover - one of the two is always set
            n = len(self)
            return np.full((n, 3), np.nan), np.full((n, 3, 3), np.nan)
        return self._fk(self.q_des)

    @property
    def ee_position(self) -> np.ndarray:
        """Actual end-effector position p [m], shape (n, 3) (forward kinematics, lazy)."""
        return self._ee[0]

    @property
    def ee_rotation(self) -> np.ndarray:
        """Actual end-effector rotation [n s a], shape (n, 3, 3) (lazy)."""
        return self._ee[1]

    @property
    def ee_position_des(self) -> np.ndarray:
        """Desired end-effector position [m], shape (n, 3): p_d, or FK(theta_d) (lazy)."""
        return self._ee_des[0]

    @property
    def ee_rotation_des(self) -> np.ndarray:
        """Desired end-effector rotation, shape (n, 3, 3) (lazy)."""
        return self._ee_des[1]


@dataclass(frozen=True)
class SimState:
    """A snapshot of a :class:`Simulator` (what the studio draws each frame)."""

    t: float
    """Time [s]."""
    q: np.ndarray
    """Joint coordinates theta [rad or m]."""
    qd: np.ndarray
    """Joint velocities [rad/s or m/s]."""
    tau: np.ndarray
    """Joint torques of the last step [N m or N] (zeros before the first step)."""
    error: np.ndarray
    """Tracking error of the last step (joint [rad] or Cartesian [m, rad]); zeros before."""
    ee_position: np.ndarray
    """End-effector position [m]."""
    ee_rotation: np.ndarray
    """End-effector rotation [n s a]."""
    manipulability: float | None
    """Task manipulability at the last step (Cartesian control; else None)."""
    near_singular: bool
    """True when the manipulability is below the controller's warning level."""
    failure: SimulationError | None
    """Set once the simulation has diverged."""


class Simulator:
    """Step-wise simulation for an interactive worker (e.g. one per student at 30 fps).

    ``step(n)`` advances n steps of ``dt`` and returns them as a :class:`Trajectory` chunk;
    ``state`` is the latest snapshot; ``set_reference`` / ``set_controller`` change the task
    without resetting the arm; ``reset`` starts over. Not thread-safe: one worker owns it.
    """

    def __init__(
        self,
        robot: Robot,
        controller: Controller,
        reference: Reference,
        *,
        drives: Drive | Sequence[Drive] | None = None,
        dt: float = 1e-3,
        integrator: Literal["euler", "rk4"] = "euler",
        theta0: np.ndarray | None = None,
        v0: np.ndarray | None = None,
        runaway_velocity: float = 100.0,
    ) -> None:
        if not isinstance(robot, Robot):
            raise SimulationError(
                f"robot must be a Robot from robolab.arm.load_robot (got {type(robot).__name__})"
            )
        self._robot = robot
        self._dt = check_number("dt", dt, unit="s", high=0.1)
        if integrator not in ("euler", "rk4"):
            raise SimulationError(f"integrator must be 'euler' or 'rk4' (got {integrator!r})")
        self._integrator = integrator
        self._runaway = check_number("runaway_velocity", runaway_velocity, unit="rad/s", high=1e9)
        self._drives = drives_for(robot, drives)
        self._check_controller(controller)
        self._check_reference(reference, controller)
        self._controller = controller
        self._reference = reference
        nv = robot.nv
        # The plant: the URDF's dynamics plus the drives' reflected rotor inertia.
        self._plant = pin.Model(robot.model)
        self._plant.armature = np.array([d.reflected_inertia for d in self._drives])
        self._pdata = self._plant.createData()
        ds = self._drives
        self._lim = np.array([d.effort_limit for d in ds], dtype=float)
        self._Bp = np.array([d.reflected_friction for d in ds])
        self._tpv = np.array([d.torque_per_volt for d in ds])
        self._bemf = np.array([d.back_emf_damping for d in ds])
        self._vlim = np.array([d.voltage_limit for d in ds])
        self._x = np.zeros(2 * nv)
        self._q = self._x[:nv]
        self._v = self._x[nv:]
        self._pq = self._q if not robot.has_continuous else np.zeros(robot.model.nq)
        self._warned: set[str] = set()
        self._buf_cache: tuple | None = None  # (law, M, buffer views, G, limits) of _buffers
        self._init_theta = theta0
        self._init_v = v0
        self.reset(theta0, v0)

    # -- checks ---------------------------------------------------------------------------

    @staticmethod
    def _check_controller(controller) -> None:
        if not isinstance(controller, IndependentJoint | ComputedTorque | Cartesian):
            raise SimulationError(
                "controller must be an IndependentJoint, ComputedTorque or Cartesian "
                f"(got {type(controller).__name__})"
            )

    def _check_reference(self, reference, controller) -> None:
        robot = self._robot
        if isinstance(controller, Cartesian):
            if not isinstance(reference, CartesianReference):
                raise SimulationError(
                    "Cartesian control follows a Cartesian reference (CartesianHold, "
                    "CartesianLine, CartesianPath, JointToCartesian); got "
                    f"{type(reference).__name__}"
                )
            return
        if not isinstance(reference, JointReference):
            raise SimulationError(
                f"{type(controller).__name__} follows a joint-space reference (JointHold, "
                f"JointStep, JointQuintic, JointPath, JointSine); got {type(reference).__name__}"
            )
        if reference.nv != robot.nv:
            raise SimulationError(
                f"the reference has {reference.nv} joints but {robot.name!r} has {robot.nv} "
                f"({', '.join(robot.joint_names)})"
            )

    # -- properties -----------------------------------------------------------------------

    @property
    def robot(self) -> Robot:
        """The robot simulated."""
        return self._robot

    @property
    def drives(self) -> tuple[Drive, ...]:
        """One drive per joint (effort limits filled in)."""
        return self._drives

    @property
    def controller(self) -> Controller:
        """The controller configuration."""
        return self._controller

    @property
    def reference(self) -> Reference:
        """The reference followed."""
        return self._reference

    @property
    def law(self) -> Law:
        """The compiled controller (gains, warnings)."""
        return self._law

    @property
    def dt(self) -> float:
        """Integration step [s]."""
        return self._dt

    @property
    def t(self) -> float:
        """Current time [s]."""
        return self._k * self._dt

    @property
    def failure(self) -> SimulationError | None:
        """Set once the simulation has diverged (cleared by :meth:`reset`)."""
        return self._failure

    @property
    def state(self) -> SimState:
        """Snapshot of the current state with the end-effector pose."""
        robot = self._robot
        q = self._q.copy()
        model = robot.model
        data = model.createData()
        pq = robot.to_pinocchio(q)
        pin.forwardKinematics(model, data, pq)
        M = pin.updateFramePlacement(model, data, robot.ee_frame_id)
        w = self._last_w
        thr = getattr(self._law, "warn_threshold", None)
        return SimState(
            t=self.t,
            q=q,
            qd=self._v.copy(),
            tau=self._last_tau.copy(),
            error=self._last_err.copy(),
            ee_position=np.array(M.translation),
            ee_rotation=np.array(M.rotation),
            manipulability=w,
            near_singular=bool(w is not None and thr is not None and w < thr),
            failure=self._failure,
        )

    # -- control --------------------------------------------------------------------------

    def reset(self, theta0: np.ndarray | None = None, v0: np.ndarray | None = None) -> None:
        """Back to t = 0 at theta0 [rad or m] with velocity v0 [rad/s or m/s].

        Defaults: the values given to the constructor, else the reference's start
        (``reference.initial()``: theta_d(0), or q_start of a JointStep) or the robot's home
        for a Cartesian reference, and zero velocity. The controller is recompiled there
        (an independent-joint design is evaluated at theta0 unless it names design_theta).
        """
        robot = self._robot
        nv = robot.nv
        if theta0 is None:
            theta0 = self._init_theta
        if v0 is None:
            v0 = self._init_v
        if theta0 is None:
            if isinstance(self._reference, JointReference):
                theta0 = self._reference.initial()
            else:
                theta0 = robot.home
        th = np.array(theta0, dtype=float).reshape(-1)
        if th.shape != (nv,) or not np.all(np.isfinite(th)):
            raise ParameterError(
                f"theta0 must be {nv} finite numbers, one per joint of {robot.name!r} "
                f"(got {np.asarray(theta0).tolist()})",
                "theta0",
            )
        vv = np.zeros(nv) if v0 is None else np.array(v0, dtype=float).reshape(-1)
        if vv.shape != (nv,) or not np.all(np.isfinite(vv)):
            raise ParameterError(
                f"v0 must be {nv} finite numbers [rad/s] (got {np.asarray(v0).tolist()})", "v0"
            )
        self._q[:] = th
        self._v[:] = vv
        self._sync_pq()
        self._k = 0
        self._failure: SimulationError | None = None
        self._warned = set()
        self._last_tau = np.zeros(nv)
        self._last_w: float | None = None
        self._law = self._controller.make(robot, self._drives, self._dt, th.copy())
        m = len(self._law.labels)
        self._last_err = np.zeros(m)
        self._pending = list(self._law.warnings) + self._stiffness_warnings(th)

    def set_reference(self, reference: Reference) -> None:
        """Follow ``reference`` from the next step on (time and state are kept)."""
        self._check_reference(reference, self._controller)
        self._reference = reference

    def set_controller(self, controller: Controller) -> None:
        """Switch controller from the next step on (recompiled at the current state)."""
        self._check_controller(controller)
        self._check_reference(self._reference, controller)
        self._controller = controller
        self._law = controller.make(self._robot, self._drives, self._dt, self._q.copy())
        self._last_err = np.zeros(len(self._law.labels))
        self._pending += list(self._law.warnings)

    def _sync_pq(self) -> None:
        robot = self._robot
        if robot.has_continuous:
            self._pq[:] = robot.to_pinocchio(self._q)

    def _stiffness_warnings(self, theta: np.ndarray) -> list[str]:
        D = np.diag(pin.crba(self._plant, self._pdata, self._robot.to_pinocchio(theta)))
        damping = self._Bp + (self._bemf if self._law.output == "voltage" else 0.0)
        out = []
        for name, b, J in zip(self._robot.joint_names, damping, D, strict=True):
            r = self._dt * b / J if J > 0 else math.inf
            if r > 0.5:
                out.append(
                    f"joint {name!r}: drive damping b/J = {b / J:.4g} 1/s is stiff for dt = "
                    f"{self._dt:g} s (dt b/J = {r:.3g} > 0.5): expect inaccuracy or divergence; "
                    "lower dt or the friction"
                )
        return out

    # -- stepping -------------------------------------------------------------------------

    def step(self, n: int = 1) -> Trajectory:
        """Advance ``n`` steps; return them (n samples, fewer if the run diverged)."""
        n = int(check_number("n", n, low=0, low_open=False, high=_MAX_STEPS))
        return self._advance(n, integrate_last=True)

    def run(self, duration: float) -> Trajectory:
        """Advance ``duration`` seconds and include the final state: round(duration/dt) + 1
        samples from the current time (what :func:`simulate` returns).

        The final sample's command is evaluated but not applied; for an open-ended run use
        :meth:`step` (chunks that join without repeating a sample), and :meth:`reset` before
        stepping after a ``run``.
        """
        d = check_number("duration", duration, unit="s", high=_MAX_STEPS * self._dt)
        n = max(1, round(d / self._dt))
        if n + 1 > _MAX_STEPS:
            raise ParameterError(
                f"duration / dt must be at most {_MAX_STEPS} steps (got {n})", "duration"
            )
        return self._advance(n + 1, integrate_last=False)

    def _advance(self, n: int, integrate_last: bool) -> Trajectory:
        robot, nv, dt = self._robot, self._robot.nv, self._dt
        if self._failure is not None or n == 0:
            return self._empty_chunk()
        k0 = self._k
        ts = (k0 - 1 + np.arange(n + 1)) * dt  # sample 0 is the step before (for differences)
        samples = self._reference.sample(ts)
        law = self._law
        law.set_reference(samples)
        is_cart = isinstance(samples, CartesianSamples)
        if is_cart:
            law.reset()
        # One record row per sample: [theta, theta', (loop terms), theta'', command, 1].
        rec = np.empty((n, 8 * nv + 1))
        rec[:, -1] = 0.0  # a finished row carries the buffer's constant 1 there
        try:
            if self._integrator == "euler":
                done, msg = self._run_euler(n, rec, integrate_last)
            else:
                done, msg = self._run_rk4(n, rec, integrate_last)
        except np.linalg.LinAlgError as exc:
            # e.g. inverse="inverse" exactly at a singular configuration: stop with a message
            # like a divergence, never an exception out of the studio's worker.
            written = rec[:, -1] == 1.0
            done = n if written.all() else int(np.argmin(written))
            msg = (
                f"simulation stopped at t = {(k0 + done) * dt:.3f} s: a linear solve failed "
                f"({exc}): the task Jacobian is singular here, so the plain inverse has no "
                "solution; use inverse='dls' or 'sr' near singular configurations"
            )
            if done:
                self._x[:] = rec[done - 1, : 2 * nv]
                self._sync_pq()
        # Trim any non-finite / runaway rows recorded between two checks.
        X = rec[:done, : 2 * nv]
        good = np.all(np.isfinite(X), axis=1) & np.all(np.abs(X[:, nv:]) <= self._runaway, axis=1)
        if not good.all():
            done = int(np.argmin(good))
        X = rec[:done, : 2 * nv]
        A = rec[:done, 6 * nv : 7 * nv]
        U = rec[:done, 7 * nv : 8 * nv]
        if (
            self._integrator == "euler"
            and isinstance(law, _CTLaw)
            and law.mode == "inverse_dynamics"
        ):
            U = U + self._Bp * X[:, nv:]  # the fused loop records D v + C + G; command adds F
        t = (k0 + np.arange(done)) * dt
        steps_taken = done if (integrate_last or msg is not None) else max(done - 1, 0)
        self._k = k0 + (steps_taken if msg is None else done)
        q, qd = X[:, :nv], X[:, nv:]
        T = self._applied_torque(U, qd)
        q_des: np.ndarray | None
        qd_des: np.ndarray | None
        p_des: np.ndarray | None
        R_des: np.ndarray | None
        manip: np.ndarray | None
        if isinstance(samples, CartesianSamples):
            assert isinstance(law, _CartesianLaw)  # a Cartesian reference needs a Cartesian law
            errors = np.array(law.errors[:done], dtype=float).reshape(done, len(law.labels))
            manip = np.array(law.manip[:done], dtype=float)
            q_des = qd_des = None
            p_des, R_des = samples.p[1 : done + 1], samples.R[1 : done + 1]
        else:
            assert isinstance(samples, JointSamples)
            q_des = samples.q[1 : done + 1]
            qd_des = samples.qd[1 : done + 1]
            errors = q_des - q
            manip = None
            p_des = R_des = None
        saturated = self._saturation(U, qd)
        new = self._pending
        self._pending = []
        steps = [k0] * len(new)
        new += self._event_warnings(t, q, saturated, manip, steps)
        if msg is not None:
            self._failure = SimulationError(msg)
        if done:
            self._last_tau = T[-1].copy()
            self._last_err = errors[-1].copy()
            self._last_w = float(manip[-1]) if manip is not None and manip.size else None
        return Trajectory(
            t=t,
            q=q,
            qd=qd,
            qdd=A,
            tau=T,
            command=U,
            command_unit="V" if law.output == "voltage" else "N m",
            errors=errors,
            error_labels=tuple(law.labels),
            saturated=saturated,
            q_des=q_des,
            qd_des=qd_des,
            manipulability=manip,
            warnings=tuple(new),
            failure=self._failure,
            joint_names=robot.joint_names,
            dt=dt,
            p_des=p_des,
            R_des=R_des,
            robot=robot,
            warning_steps=tuple(steps),
        )

    def _empty_chunk(self) -> Trajectory:
        nv = self._robot.nv
        m = len(self._law.labels)
        cart = isinstance(self._controller, Cartesian)
        z = np.empty((0, nv))
        return Trajectory(
            t=np.empty(0),
            q=z,
            qd=z.copy(),
            qdd=z.copy(),
            tau=z.copy(),
            command=z.copy(),
            command_unit="V" if self._law.output == "voltage" else "N m",
            errors=np.empty((0, m)),
            error_labels=tuple(self._law.labels),
            saturated=np.zeros((0, nv), dtype=bool),
            q_des=None if cart else z.copy(),
            qd_des=None if cart else z.copy(),
            manipulability=np.empty(0) if cart else None,
            warnings=(),
            failure=self._failure,
            joint_names=self._robot.joint_names,
            dt=self._dt,
            p_des=np.empty((0, 3)) if cart else None,
            R_des=np.empty((0, 3, 3)) if cart else None,
            robot=self._robot,
        )

    def _saturation(self, U: np.ndarray, qd: np.ndarray) -> np.ndarray:
        if self._law.output == "torque":
            raw = U
        else:
            raw = self._tpv * np.clip(U, -self._vlim, self._vlim) - self._bemf * qd
        return np.abs(raw) > self._lim

    def _warn_once(
        self, key: str, text: str, out: list[str], steps: list[int], t: np.ndarray, i: int
    ) -> None:
        if key not in self._warned:
            self._warned.add(key)
            out.append(text)
            steps.append(round(float(t[i]) / self._dt))

    def _event_warnings(self, t, q, saturated, manip, steps: list[int]) -> list[str]:
        # Appends the step index of each warning's event to ``steps``.
        robot = self._robot
        out: list[str] = []
        if t.size == 0:
            return out
        unit = {"prismatic": ("N", "m")}
        for j, name in enumerate(robot.joint_names):
            tu, lu = unit.get(robot.joint_kinds[j], ("N m", "rad"))
            col = saturated[:, j]
            if col.any():
                i = int(np.argmax(col))
                self._warn_once(
                    f"sat{j}",
                    f"joint {name!r} reached its effort limit {self._lim[j]:g} {tu} at "
                    f"t = {t[i]:.3f} s: the torque is clipped, so the error dynamics no longer "
                    "hold",
                    out,
                    steps,
                    t,
                    i,
                )
            lo, hi = robot.lower[j], robot.upper[j]
            outside = (q[:, j] < lo - 1e-9) | (q[:, j] > hi + 1e-9)
            if outside.any():
                i = int(np.argmax(outside))
                self._warn_once(
                    f"lim{j}",
                    f"joint {name!r} left its limits [{lo:.4g}, {hi:.4g}] {lu} at "
                    f"t = {t[i]:.3f} s (the simulation does not stop it)",
                    out,
                    steps,
                    t,
                    i,
                )
        if manip is not None and manip.size:
            law = self._law
            assert isinstance(law, _CartesianLaw)  # only the Cartesian law measures it
            thr = law.warn_threshold
            low = manip < thr
            if low.any():
                i = int(np.argmax(low))
                self._warn_once(
                    "sing",
                    f"t = {t[i]:.3f} s: manipulability {manip[i]:.3g} is below {thr:g}: the arm "
                    "is approaching a singular configuration (the Jacobian is losing rank)",
                    out,
                    steps,
                    t,
                    i,
                )
            elif "sing" in self._warned and manip[-1] > 2 * thr:
                self._warned.discard("sing")  # away from it again: warn on the next approach
        return out

    def _divergence(self, t: float) -> str | None:
        return self._divergence_of(self._v, self._x, t)

    def _divergence_of(self, v: np.ndarray, x: np.ndarray, t: float) -> str | None:
        vmax = float(np.abs(v).max()) if v.size else 0.0
        if vmax <= self._runaway:
            return None
        names = self._robot.joint_names
        if not np.all(np.isfinite(x)):
            bad = int(np.argmax(~np.isfinite(v))) if not np.all(np.isfinite(v)) else 0
            return (
                f"simulation diverged at t = {t:.3f} s: the state of joint {names[bad]!r} is not "
                "finite (NaN); lower the gains, check the model or use a smaller dt"
            )
        j = int(np.argmax(np.abs(v)))
        return (
            f"simulation diverged at t = {t:.3f} s: joint {names[j]!r} speed {abs(v[j]):.3g} "
            f"rad/s exceeds {self._runaway:g} rad/s (runaway); lower the gains, check the model "
            "or use a smaller dt"
        )

    def _applied_torque(self, U: np.ndarray, qd: np.ndarray) -> np.ndarray:
        # The drives are memoryless, so the applied torque is recomputed from the command and
        # the velocity after the loop (exactly what the loop applied; saves a copy per step).
        if self._law.output == "torque":
            raw = U
        else:
            raw = self._tpv * np.clip(U, -self._vlim, self._vlim) - self._bemf * qd
        return np.clip(raw, -self._lim, self._lim)

    def _buffers(self, G: np.ndarray | None = None):
        # Two buffers z = [theta; v; g; f; lo; hi; a; u; 1] used alternately. Semi-implicit
        # Euler
        #   v' = v + dt a,  theta' = theta + dt v' = theta + dt v + dt^2 a
        # is ONE matrix product that also yields the next step's linear terms: g' = G x' (the
        # computed-torque PD part, G = [K_P K_D]), f' = B v' (the drives' viscous friction)
        # and the effort limits shifted by it, lo' = -limit - f', hi' = limit - f' (so
        # clip(r + f, -limit, limit) - f = clip(r, lo, hi) is a single call). One row copy
        # records the whole sample. Fewer numpy calls per step: this loop is what the benchmark
        # measures. The matrix and buffers depend only on the law (its G), the drives and dt:
        # they are built once per law and reused by every chunk (a live arm steps ~30
        # chunks a second); only the first buffer is re-initialised from the state.
        cached = self._buf_cache
        if cached is not None and cached[0] is self._law:
            _, M, views, Gc, lim0 = cached
            self._init_buffer(views[0][0], Gc, lim0)
            return M, views
        nv = self._robot.nv
        dt = self._dt
        eye = np.eye(nv)
        zero = np.zeros((nv, nv))
        col = np.zeros((nv, 1))
        zr = [zero] * 8
        step_q = np.hstack([eye, dt * eye, *zr[:4], dt * dt * eye, zero, col])
        step_v = np.hstack([zero, eye, *zr[:4], dt * eye, zero, col])
        step = np.vstack([step_q, step_v])
        G = np.zeros((nv, 2 * nv)) if G is None else G
        B = np.hstack([zero, np.diag(self._Bp)])
        lim = np.minimum(self._lim, 1e300)[:, None]  # finite: the product must not make NaN
        Bstep = B @ step
        one = np.zeros((nv, 8 * nv + 1))
        one[:, -1:] = lim
        M = np.vstack([step, G @ step, Bstep, -one - Bstep, one - Bstep])
        zs = (np.zeros(8 * nv + 1), np.zeros(8 * nv + 1))
        for z in zs:
            z[-1] = 1.0
        lim0 = lim[:, 0]
        self._init_buffer(zs[0], G, lim0)
        conv = self._robot.has_continuous
        views = []
        for z in zs:
            q = z[:nv]
            views.append(
                (
                    z,
                    z[: 6 * nv],  # written by the product
                    z[: 2 * nv],  # x = [theta; v]
                    q,
                    z[nv : 2 * nv],  # v
                    z[2 * nv : 3 * nv],  # g = G x
                    z[3 * nv : 4 * nv],  # f = B v
                    z[4 * nv : 5 * nv],  # lo = -limit - f
                    z[5 * nv : 6 * nv],  # hi = limit - f
                    z[6 * nv : 7 * nv],  # a
                    z[7 * nv : 8 * nv],  # u
                    self._pq if conv else q,
                )
            )
        self._buf_cache = (self._law, M, views, G, lim0)
        return M, views

    def _init_buffer(self, z0: np.ndarray, G: np.ndarray, lim: np.ndarray) -> None:
        # z0 = [theta; v; G x; B v; -limit - B v; limit - B v; (a, u: written per step); 1]
        nv = self._robot.nv
        z0[: 2 * nv] = self._x
        z0[2 * nv : 3 * nv] = G @ self._x
        z0[3 * nv : 4 * nv] = self._Bp * self._v
        z0[4 * nv : 5 * nv] = -lim - self._Bp * self._v
        z0[5 * nv : 6 * nv] = lim - self._Bp * self._v

    def _finish_euler(self, views, cur, n, done, msg, integrate_last):
        if not integrate_last and msg is None:
            # The last row is the final state; drop the extra update (its buffer is intact).
            cur = 1 - cur
        elif not integrate_last and done == n:
            cur = 1 - cur
            msg = self._divergence_of(views[cur][4], views[cur][2], (self._k + n - 1) * self._dt)
        self._x[:] = views[cur][2]
        self._sync_pq()
        if msg is None:
            steps = n if integrate_last else n - 1
            msg = self._divergence((self._k + steps) * self._dt)
        return done, msg

    def _run_euler(self, n, rec, integrate_last):
        if isinstance(self._law, _CTLaw):
            return self._run_euler_ct(n, rec, integrate_last)
        if type(self._law) is _IJLaw:
            if self._robot.nv == 2 and not self._robot.has_continuous:
                return self._run_euler_ij2(n, rec, integrate_last)
            return self._run_euler_ij(n, rec, integrate_last)
        return self._run_euler_law(n, rec, integrate_last)

    def _run_euler_law(self, n, rec, integrate_last):
        # Any law, called once per step (the reference the inlined loops must equal).
        law = self._law
        robot = self._robot
        M, views = self._buffers()
        m, d = self._plant, self._pdata
        aba, dot = pin.aba, np.dot
        world = pin.Convention.WORLD  # same result as LOCAL, measurably cheaper in pin 3-4
        clip, mul = _clip, np.multiply
        nv = robot.nv
        hi = self._lim
        lo = -hi
        Bp = self._Bp
        fric = bool(np.any(Bp != 0.0))
        voltage = law.output == "voltage"
        tpv, bemf = self._tpv, self._bemf
        vhi = self._vlim
        vlo = -vhi
        vclip = bool(np.any(np.isfinite(vhi)))
        conv = robot.has_continuous
        tau = np.empty(nv)
        tmp = np.empty(nv)
        k0, dt = self._k, self._dt
        cur = 0
        msg = None
        done = n
        for b0 in range(0, n, _CHECK_EVERY):
            for i in range(b0, min(b0 + _CHECK_EVERY, n)):
                z, _, x, q, v, _, fv, _, _, acc, u_slot, pq = views[cur]
                u = law(i, x, q, v, pq)
                u_slot[:] = u
                if voltage:
                    if vclip:
                        clip(u, vlo, vhi, out=tau)
                        mul(tau, tpv, out=tau)
                    else:
                        mul(u, tpv, out=tau)
                    tau -= mul(bemf, v, out=tmp)  # N K_t (e_m - K_b N theta') / R
                    clip(tau, lo, hi, out=tau)
                else:
                    clip(u, lo, hi, out=tau)
                if fric:
                    tau -= fv  # viscous friction N^2 B_m theta'
                acc[:] = aba(m, d, pq, v, tau, world)
                rec[i] = z
                cur = 1 - cur
                dot(M, z, out=views[cur][1])
                if conv:
                    self._pq[:] = robot.to_pinocchio(views[cur][3])
            msg = self._divergence_of(views[cur][4], views[cur][2], (k0 + i + 1) * dt)
            if msg is not None:
                done = i + 1
                break
        return self._finish_euler(views, cur, n, done, msg, integrate_last)

    def _run_euler_ij(self, n, rec, integrate_last):
        # The independent-joint law inlined: the same operations, in the same order, as
        # _IJLaw.__call__ followed by the voltage drive of _run_euler_law (so the same
        # numbers, bit for bit: tests/arm/test_arm_simulate.py compares both loops on random
        # states), minus a call, two copies and a temporary per step. The command is written
        # straight into the record buffer, the previous error is swapped instead of copied;
        # the law's own state (previous error, integral) is left as its calls would leave it.
        law = self._law
        assert isinstance(law, _IJLaw)
        robot = self._robot
        M, views = self._buffers()
        m, d = self._plant, self._pdata
        aba, dot = pin.aba, np.dot
        world = pin.Convention.WORLD  # same result as LOCAL, measurably cheaper in pin 3-4
        clip, mul, sub, add = _clip, np.multiply, np.subtract, np.add
        nv = robot.nv
        hi = self._lim
        lo = -hi
        fric = bool(np.any(self._Bp != 0.0))
        tpv, bemf = self._tpv, self._bemf
        vhi = self._vlim
        vlo = -vhi
        vclip = bool(np.any(np.isfinite(vhi)))
        conv = robot.has_continuous
        qref, vref = law._qref, law._vref
        kp, kd, kd_dt, ki, ldt = law._kp, law._kd, law._kd_dt, law._ki, law._dt
        measurement, pid = law._measurement, law._pid
        integral = law._integral
        e, t1 = law._e, law._t1
        prev = law._e_prev
        tau = np.empty(nv)
        tmp = np.empty(nv)
        k0, dt = self._k, self._dt
        cur = 0
        msg = None
        done = n
        for b0 in range(0, n, _CHECK_EVERY):
            for i in range(b0, min(b0 + _CHECK_EVERY, n)):
                z, _, _, q, v, _, fv, _, _, acc, u, pq = views[cur]
                sub(qref[i + 1], q, out=e)
                mul(kp, e, out=u)
                if measurement:
                    sub(vref[i + 1], v, out=t1)
                    add(u, mul(kd, t1, out=t1), out=u)
                else:
                    # Backward difference of the error (see _IJLaw.__call__).
                    if prev is None:
                        prev = qref[i] - q
                    sub(e, prev, out=t1)
                    add(u, mul(kd_dt, t1, out=t1), out=u)
                if pid:
                    integral += e * ldt
                    u += ki * integral
                if not measurement:
                    prev, e = e, prev  # this error is the next step's previous one
                if vclip:
                    clip(u, vlo, vhi, out=tau)
                    mul(tau, tpv, out=tau)
                else:
                    mul(u, tpv, out=tau)
                tau -= mul(bemf, v, out=tmp)  # N K_t (e_m - K_b N theta') / R
                clip(tau, lo, hi, out=tau)
                if fric:
                    tau -= fv  # viscous friction N^2 B_m theta'
                acc[:] = aba(m, d, pq, v, tau, world)
                rec[i] = z
                cur = 1 - cur
                dot(M, z, out=views[cur][1])
                if conv:
                    self._pq[:] = robot.to_pinocchio(views[cur][3])
            msg = self._divergence_of(views[cur][4], views[cur][2], (k0 + i + 1) * dt)
            if msg is not None:
                done = i + 1
                break
        if not measurement and prev is not None:
            law._e_prev, law._e = prev, e
        return self._finish_euler(views, cur, n, done, msg, integrate_last)

    def _run_euler_ij2(self, n, rec, integrate_last):
        # _run_euler_ij for two joints (the planar arm every student plays) in Python floats:
        # on 2-element arrays each numpy call costs far more than its arithmetic. The same
        # IEEE operations in the same order (Python floats round like numpy's float64; each
        # clip is written as numpy's: NaN passes, ties keep the bound), so the same numbers
        # bit for bit (tests/arm/test_arm_simulate.py). Integration stays numpy's product.
        law = self._law
        assert isinstance(law, _IJLaw) and law._samples is not None
        M, views = self._buffers()
        m, d = self._plant, self._pdata
        aba, dot = pin.aba, np.dot
        world = pin.Convention.WORLD  # same result as LOCAL, measurably cheaper in pin 3-4
        hi0, hi1 = self._lim.tolist()
        lo0, lo1 = (-self._lim).tolist()
        fric = bool(np.any(self._Bp != 0.0))
        tpv0, tpv1 = self._tpv.tolist()
        bemf0, bemf1 = self._bemf.tolist()
        vhi0, vhi1 = self._vlim.tolist()
        vlo0, vlo1 = (-self._vlim).tolist()
        vclip = bool(np.any(np.isfinite(self._vlim)))
        qref = law._samples.q.tolist()
        vref = law._samples.qd.tolist()
        kp0, kp1 = law._kp.tolist()
        kd0, kd1 = law._kd.tolist()
        kdt0, kdt1 = law._kd_dt.tolist()
        ki0, ki1 = law._ki.tolist()
        ldt = law._dt
        measurement, pid = law._measurement, law._pid
        e_prev = law._e_prev
        first = e_prev is None
        p0, p1 = (0.0, 0.0) if e_prev is None else e_prev.tolist()
        s0, s1 = law._integral.tolist()
        tau = np.empty(2)
        k0, dt = self._k, self._dt
        cur = 0
        msg = None
        done = n
        for b0 in range(0, n, _CHECK_EVERY):
            for i in range(b0, min(b0 + _CHECK_EVERY, n)):
                z, _, _, pq, v, _, _, _, _, acc, _, _ = views[cur]
                q0, q1, v0, v1, _g0, _g1, f0, f1 = z[:8].tolist()
                r0, r1 = qref[i + 1]
                e0 = r0 - q0
                e1 = r1 - q1
                u0 = kp0 * e0
                u1 = kp1 * e1
                if measurement:
                    w0, w1 = vref[i + 1]
                    u0 = u0 + kd0 * (w0 - v0)
                    u1 = u1 + kd1 * (w1 - v1)
                else:
                    if first:
                        c0, c1 = qref[i]
                        p0 = c0 - q0
                        p1 = c1 - q1
                        first = False
                    u0 = u0 + kdt0 * (e0 - p0)
                    u1 = u1 + kdt1 * (e1 - p1)
                    p0, p1 = e0, e1
                if pid:
                    s0 = s0 + e0 * ldt
                    s1 = s1 + e1 * ldt
                    u0 = u0 + ki0 * s0
                    u1 = u1 + ki1 * s1
                z[14] = u0
                z[15] = u1
                if vclip:
                    c0 = u0 if (u0 > vlo0 or u0 != u0) else vlo0
                    c0 = c0 if (c0 < vhi0 or c0 != c0) else vhi0
                    c1 = u1 if (u1 > vlo1 or u1 != u1) else vlo1
                    c1 = c1 if (c1 < vhi1 or c1 != c1) else vhi1
                    t0 = c0 * tpv0
                    t1 = c1 * tpv1
                else:
                    t0 = u0 * tpv0
                    t1 = u1 * tpv1
                t0 = t0 - bemf0 * v0  # N K_t (e_m - K_b N theta') / R
                t1 = t1 - bemf1 * v1
                t0 = t0 if (t0 > lo0 or t0 != t0) else lo0
                t0 = t0 if (t0 < hi0 or t0 != t0) else hi0
                t1 = t1 if (t1 > lo1 or t1 != t1) else lo1
                t1 = t1 if (t1 < hi1 or t1 != t1) else hi1
                if fric:
                    t0 = t0 - f0  # viscous friction N^2 B_m theta'
                    t1 = t1 - f1
                tau[0] = t0
                tau[1] = t1
                acc[:] = aba(m, d, pq, v, tau, world)
                rec[i] = z
                cur = 1 - cur
                dot(M, z, out=views[cur][1])
            msg = self._divergence_of(views[cur][4], views[cur][2], (k0 + i + 1) * dt)
            if msg is not None:
                done = i + 1
                break
        if not measurement and not first:
            if law._e_prev is None:
                law._e_prev = np.empty(2)
            law._e_prev[:] = (p0, p1)
        law._integral[:] = (s0, s1)
        return self._finish_euler(views, cur, n, done, msg, integrate_last)

    def _run_euler_ct(self, n, rec, integrate_last):
        # The computed-torque law inlined (same arithmetic as _CTLaw.__call__), with its PD
        # term G x and the friction B theta' delivered by the integration product (see
        # _buffers). B theta' serves both the controller's F(theta') and the plant's friction:
        # both are N^2 B_m of the same drives (the model error only perturbs masses and
        # inertias).
        law = self._law
        assert isinstance(law, _CTLaw)
        robot = self._robot
        M, views = self._buffers(law._G)
        m, d = self._plant, self._pdata
        mc, dc = law._model, law._data
        aba, rnea, dot = pin.aba, pin.rnea, np.dot
        world = pin.Convention.WORLD  # same result as LOCAL, measurably cheaper in pin 3-4
        clip, sub = _clip, np.subtract
        nv = robot.nv
        hi = self._lim
        lo = -hi
        ff = law._ff
        inverse_dynamics = law.mode == "inverse_dynamics"
        conv = robot.has_continuous
        buf = np.empty(nv)
        tau = np.empty(nv)
        k0, dt = self._k, self._dt
        cur = 0
        msg = None
        done = n
        for b0 in range(0, n, _CHECK_EVERY):
            for i in range(b0, min(b0 + _CHECK_EVERY, n)):
                z, _, _, _, v, g, fv, lo_f, hi_f, acc, u_slot, pq = views[cur]
                if inverse_dynamics:
                    sub(ff[i + 1], g, out=buf)  # v = theta_d'' + K_D e' + K_P e
                    u_slot[:] = rnea(mc, dc, pq, v, buf)  # 176.50: D v + C + G (F added below)
                    # applied: clip(D v + C + G + F, -limit, limit) - F (plant friction)
                    clip(u_slot, lo_f, hi_f, out=tau)
                else:
                    sub(ff[i + 1], g, out=u_slot)  # 176.49 on the desired path + PD
                    clip(u_slot, lo, hi, out=tau)
                    sub(tau, fv, out=tau)  # the plant's friction
                acc[:] = aba(m, d, pq, v, tau, world)
                rec[i] = z
                cur = 1 - cur
                dot(M, z, out=views[cur][1])
                if conv:
                    self._pq[:] = robot.to_pinocchio(views[cur][3])
            msg = self._divergence_of(views[cur][4], views[cur][2], (k0 + i + 1) * dt)
            if msg is not None:
                done = i + 1
                break
        return self._finish_euler(views, cur, n, done, msg, integrate_last)

    def _run_rk4(self, n, rec, integrate_last):
        law = self._law
        robot = self._robot
        nv = robot.nv
        x, q, v, pq = self._x, self._q, self._v, self._pq
        m, d = self._plant, self._pdata
        dt = self._dt
        hi = self._lim
        Bp = self._Bp
        voltage = law.output == "voltage"
        tpv, bemf, vlim = self._tpv, self._bemf, self._vlim
        conv = robot.has_continuous
        k0 = self._k

        def drive(u, vs):
            tau = tpv * np.clip(u, -vlim, vlim) - bemf * vs if voltage else u
            return np.clip(tau, -hi, hi)

        def acc(u, qs, vs):
            pqs = robot.to_pinocchio(qs) if conv else qs
            return np.array(pin.aba(m, d, pqs, vs, drive(u, vs) - Bp * vs))

        last = n - 1
        for i in range(n):
            u = np.array(law(i, x, q, v, pq))
            q0, v0 = q.copy(), v.copy()
            a1 = acc(u, q0, v0)
            rec[i, : 2 * nv] = x
            rec[i, 6 * nv : 7 * nv] = a1
            rec[i, 7 * nv : 8 * nv] = u
            rec[i, -1] = 1.0
            if i == last and not integrate_last:
                break
            v2 = v0 + 0.5 * dt * a1
            a2 = acc(u, q0 + 0.5 * dt * v0, v2)
            v3 = v0 + 0.5 * dt * a2
            a3 = acc(u, q0 + 0.5 * dt * v2, v3)
            v4 = v0 + dt * a3
            a4 = acc(u, q0 + dt * v3, v4)
            q[:] = q0 + dt / 6.0 * (v0 + 2.0 * v2 + 2.0 * v3 + v4)
            v[:] = v0 + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            if conv:
                self._sync_pq()
            msg = self._divergence((k0 + i + 1) * dt)
            if msg is not None:
                return i + 1, msg
        return n, None


def simulate(
    robot: Robot,
    controller: Controller,
    reference: Reference,
    duration: float,
    dt: float = 1e-3,
    *,
    drives: Drive | Sequence[Drive] | None = None,
    integrator: Literal["euler", "rk4"] = "euler",
    theta0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    runaway_velocity: float = 100.0,
) -> Trajectory:
    """Run ``controller`` on ``robot`` following ``reference`` for ``duration`` seconds.

    Returns round(duration/dt) + 1 samples from t = 0 (fewer, with ``failure`` set, if the
    run diverged: see the module docstring). ``duration`` and ``dt`` are in seconds;
    ``theta0`` [rad or m] defaults to the reference's start (``reference.initial()``) or the
    robot's home (Cartesian references), ``v0`` [rad/s] to zero; ``drives`` to robolab's
    default drive per joint (:func:`robolab.arm.drives_for`); ``runaway_velocity`` [rad/s]
    is the joint speed taken as divergence.
    """
    sim = Simulator(
        robot,
        controller,
        reference,
        drives=drives,
        dt=dt,
        integrator=integrator,
        theta0=theta0,
        v0=v0,
        runaway_velocity=runaway_velocity,
    )
    return sim.run(duration)


def ee_path(robot: Robot, reference: Reference, t: np.ndarray) -> np.ndarray:
    """Desired end-effector positions [m], shape (n, 3), of ``reference`` at times ``t`` [s].

    For drawing the planned path before (or while) a run: p_d for a Cartesian reference,
    the forward kinematics of theta_d for a joint-space one.
    """
    samples = reference.sample(np.asarray(t, dtype=float))
    if isinstance(samples, CartesianSamples):
        return samples.p
    model = robot.model
    data = model.createData()
    out = np.empty((samples.q.shape[0], 3))
    for i, theta in enumerate(samples.q):
        pin.forwardKinematics(model, data, robot.to_pinocchio(theta))
        out[i] = pin.updateFramePlacement(model, data, robot.ee_frame_id).translation
    return out
