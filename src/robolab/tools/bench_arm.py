"""Benchmark: the Panda (7 joints) under computed torque at 1 kHz in the pure-simulation API.

Prints microseconds per simulated step of ``robolab.arm.simulate`` (everything included:
compiling the controller, sampling the reference, the 1 kHz loop, the result arrays) and its
ratio to real time, next to a baseline measured in the same run: the raw cost of pinocchio's
``aba + rnea + crba`` per step on the same model, so the Python overhead is visible whatever
the machine's load. Passes (returns 0) at >= 100x real time.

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


def _baseline(model: pin.Model, theta: np.ndarray, steps: int) -> float:
    """Seconds per step of aba + rnea + crba alone (pinocchio's floor for the same work)."""
    data = model.createData()
    q = theta.copy()
    v = np.full(model.nv, 0.1)
    a = np.full(model.nv, 0.2)
    tau = np.full(model.nv, 1.0)
    aba, rnea, crba = pin.aba, pin.rnea, pin.crba
    t0 = time.perf_counter()
    for _ in range(steps):
        aba(model, data, q, v, tau)
        rnea(model, data, q, v, a)
        crba(model, data, q)
    return (time.perf_counter() - t0) / steps


def run(repeats: int = 5) -> int:
    """Run the benchmark ``repeats`` times (best time counts); print; 0 if >= 100x real time."""
    from ..arm import ComputedTorque, JointSine, drives_for, load_robot, simulate

    repeats = max(1, int(repeats))
    robot = load_robot("panda")
    ref = JointSine(robot.home, 0.2, frequency=0.5)
    ctrl = ComputedTorque()
    duration = _STEPS * _DT
    model = pin.Model(robot.model)
    model.armature = np.array([d.reflected_inertia for d in drives_for(robot)])

    simulate(robot, ctrl, ref, 0.05)  # warm-up: imports, first allocations
    base, sim, steps_run = [], [], 0
    traj = None
    for _ in range(repeats):
        base.append(_baseline(model, robot.home, _STEPS))
        t0 = time.perf_counter()
        traj = simulate(robot, ctrl, ref, duration, _DT)
        sim.append((time.perf_counter() - t0) / (len(traj) - 1))
        steps_run = len(traj) - 1
    assert traj is not None
    t0 = time.perf_counter()
    _ = traj.ee_position  # lazy forward kinematics, paid only when read
    fk = (time.perf_counter() - t0) / len(traj)

    b_us = min(base) * 1e6
    s_us = min(sim) * 1e6
    ratio = 1e6 * _DT / s_us
    ok = ratio >= REAL_TIME_TARGET and traj.ok
    print(
        f"robolab bench arm: Panda ({robot.nv} joints), computed torque (inverse dynamics), "
        f"dt = {_DT * 1e3:g} ms, semi-implicit Euler; best of {repeats} x {steps_run} steps"
    )
    print(f"  baseline   pinocchio aba + rnea + crba     {b_us:7.2f} us/step")
    print(
        f"  simulate   robolab.arm.simulate            {s_us:7.2f} us/step   "
        f"= {ratio:6.1f}x real time, {s_us / b_us:.2f}x the baseline"
    )
    print(f"  (lazy)     Trajectory.ee_position on read  {fk * 1e6:7.2f} us/sample")
    print(
        f"  {'PASS' if ok else 'FAIL'}: {ratio:.1f}x real time "
        f"{'>=' if ratio >= REAL_TIME_TARGET else '<'} {REAL_TIME_TARGET:g}x"
        + ("" if traj.ok else f" (run failed: {traj.failure})")
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(run(int(sys.argv[1]) if len(sys.argv) > 1 else 5))
