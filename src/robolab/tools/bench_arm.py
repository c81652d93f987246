"""Benchmark: the Panda (7 joints) under computed torque at 1 kHz in the pure-simulation API.

Prints microseconds per simulated step of ``robolab.arm.simulate`` (everything included:
compiling the controller, sampling the reference, the 1 kHz loop, the result arrays) and its
ratio to real time, next to a baseline measured in the same run: the raw cost of pinocchio's
``aba + rnea + crba`` per step on the same model, so the Python overhead is visible whatever
the machine's load. Both CPU time of this process (the cost on one core) and wall-clock time
are shown; the pass mark (returns 0) is >= 100x real time in CPU time, since on a shared
machine the wall clock also counts time spent waiting for the core.

Wired into the command line as ``robolab bench arm`` by the CLI's owner; callable directly as
``python -m robolab.tools.bench_arm [repeats]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pinocchio as pin

__all__ = ["REAL_TIME_TARGET", "run"]

REAL_TIME_TARGET = 100.0
"""Required speed: simulated seconds per wall-clock second."""

_DT = 1e-3
_STEPS = 3000  # 3 s of simulated time per repeat


def _baseline(model: pin.Model, theta: np.ndarray, steps: int) -> tuple[float, float]:
    """(CPU, wall) seconds per step of aba + rnea + crba alone (pinocchio's floor)."""
    data = model.createData()
    q = theta.copy()
    v = np.full(model.nv, 0.1)
    a = np.full(model.nv, 0.2)
    tau = np.full(model.nv, 1.0)
    aba, rnea, crba = pin.aba, pin.rnea, pin.crba
    c0, w0 = time.process_time(), time.perf_counter()
    for _ in range(steps):
        aba(model, data, q, v, tau)
        rnea(model, data, q, v, a)
        crba(model, data, q)
    return (time.process_time() - c0) / steps, (time.perf_counter() - w0) / steps


def run(repeats: int = 5) -> int:
    """Run the benchmark ``repeats`` times (best time counts); print; 0 if >= 100x real time."""
    from ..arm import ComputedTorque, JointSine, drives_for, load_robot, simulate

    repeats = max(1, int(repeats))
    robot = load_robot("panda")
    ref = JointSine(robot.home, np.full(robot.nv, 0.2), frequency=0.5)
    ctrl = ComputedTorque()
    duration = _STEPS * _DT
    model = pin.Model(robot.model)
    model.armature = np.array([d.reflected_inertia for d in drives_for(robot)])

    simulate(robot, ctrl, ref, 0.05)  # warm-up: imports, first allocations
    base_cpu, base_wall, sim_cpu, sim_wall = [], [], [], []
    traj = None
    steps_run = 0
    for _ in range(repeats):
        c, w = _baseline(model, robot.home, _STEPS)
        base_cpu.append(c)
        base_wall.append(w)
        c0, w0 = time.process_time(), time.perf_counter()
        traj = simulate(robot, ctrl, ref, duration, _DT)
        c1, w1 = time.process_time(), time.perf_counter()
        steps_run = len(traj) - 1
        sim_cpu.append((c1 - c0) / steps_run)
        sim_wall.append((w1 - w0) / steps_run)
    assert traj is not None
    t0 = time.perf_counter()
    _ = traj.ee_position  # lazy forward kinematics, paid only when read
    fk = (time.perf_counter() - t0) / len(traj)

    b_cpu, b_wall = min(base_cpu) * 1e6, min(base_wall) * 1e6
    s_cpu, s_wall = min(sim_cpu) * 1e6, min(sim_wall) * 1e6
    ratio = 1e6 * _DT / s_cpu
    ok = ratio >= REAL_TIME_TARGET and traj.ok
    print(
        f"robolab bench arm: Panda ({robot.nv} joints), computed torque (inverse dynamics), "
        f"dt = {_DT * 1e3:g} ms, semi-implicit Euler; best of {repeats} x {steps_run} steps"
    )
    print("                                              CPU us/step   wall us/step")
    print(f"  baseline   pinocchio aba + rnea + crba     {b_cpu:9.2f}   {b_wall:12.2f}")
    print(f"  simulate   robolab.arm.simulate            {s_cpu:9.2f}   {s_wall:12.2f}")
    print(
        f"  simulate / baseline = {s_cpu / b_cpu:.2f}x (CPU), {s_wall / b_wall:.2f}x (wall); "
        f"real-time factor = {ratio:.1f}x (CPU), {1e6 * _DT / s_wall:.1f}x (wall)"
    )
    print(f"  (lazy) Trajectory.ee_position on first read: {fk * 1e6:.2f} us/sample")
    print(
        f"  {'PASS' if ok else 'FAIL'}: {ratio:.1f}x real time on one core "
        f"{'>=' if ratio >= REAL_TIME_TARGET else '<'} {REAL_TIME_TARGET:g}x"
        + ("" if traj.ok else f" (run failed: {traj.failure})")
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(run(int(sys.argv[1]) if len(sys.argv) > 1 else 5))
