"""``robolab bench [analysis|arm|all]``: how fast the analysis engine is, against python-control.

analysis: one :func:`robolab.core.analysis.analyze` of the worked example's PID loop (errata:
K_m = 2, T_m = 0.5, M_p = 5 %, t_s = 1 s, d = 20): a ~300-gain root locus, a 500-sample step
response with its metrics, the motor voltage and the load-disturbance response. Next to it,
measured in the same run, python-control doing the same work: ``root_locus_map`` on the same
gains, ``feedback``, ``step_response`` of the step, of the voltage's regular part and of the
disturbance on the same grid, and ``step_info``. Then the same pair for the CTMS motor
(full model with L) under Gains(Kp=1) and under a PID designed on its reduced model.

Each call is timed on its own, the three measurements of a case run in interleaved blocks
(with a pause before each) so that their medians cover the same stretch of time; the
medians are printed in wall-clock and in CPU time of the calling thread, with the fastest
call. The machine is shared (other sessions run browsers and test suites on its 2 cores), so
the wall clock also counts time spent waiting for a core: the 0.3 ms budget of analyze()
(single-threaded, so its thread's CPU time is its cost on one core) is judged on CPU time.
The thread's, not the process's: python-control's BLAS worker threads keep spinning for a
while after its blocks and would be billed to analyze() by ``time.process_time``. The
speed-up is judged on wall-clock time, both paths measured in the same run under the same
load (CPU time would leave out python-control's BLAS threads). The load average is printed
too. ``--check`` makes a missed budget exit with status 1.

``analyze()`` memoises the plant's state model per (system, full) (frozen inputs, as the
studio re-analyses one motor under changing gains); the cold figure, with that memo cleared
before every call, is printed too.

Then the target-system helpers the studio evaluates on every frame, timed the same way:
``Spec(...).true_settling_time`` (memoised per (zeta_d, w_nd); also with the memo cleared
before every call) and ``ideal_step`` on a 500-sample grid.

arm: ``robolab.tools.bench_arm.run(repeats)`` (another module), imported lazily.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

__all__ = ["ANALYZE_BUDGET", "RATIO_BUDGET", "add_arguments", "run"]

ANALYZE_BUDGET = 0.3e-3
"""Median CPU time (calling thread) allowed for one analyze() of the worked PID loop [s]
(issue 11: a classroom of 30 students re-analysing on every slider event)."""

RATIO_BUDGET = 30.0
"""Required speed-up over the python-control path (medians of wall-clock time)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``robolab bench``."""
    parser.add_argument(
        "which",
        nargs="?",
        choices=("analysis", "arm", "all"),
        default="all",
        help="what to benchmark (default: all)",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=300,
        help="calls of analyze() per case (python-control gets a tenth, at least 10; the arm "
        "benchmark min(repeats, 5) runs)",
    )
    parser.add_argument(
        "--check", action="store_true", help="exit with status 1 when a budget is missed"
    )


BLOCKS = 4
"""Each measurement runs in this many blocks, interleaved with the others' blocks."""

PAUSE = 0.05
"""Seconds of sleep before each block, so BLAS threads left spinning by the previous block
(python-control's) have gone back to sleep and do not steal the other core."""


def _time_interleaved(
    fns: list[Callable[[], object]], counts: list[int]
) -> list[tuple[float, float, float]]:
    """(median wall, median CPU, min wall) seconds per call of each function.

    Function i runs counts[i] times in ``BLOCKS`` blocks, the blocks of all the functions
    interleaved, so every median covers the same stretch of time (on a shared machine the
    speed drifts by tens of percent from one minute to the next).
    """
    perf, proc = time.perf_counter, time.thread_time
    walls: list[list[float]] = [[] for _ in fns]
    cpus: list[list[float]] = [[] for _ in fns]
    for b in range(BLOCKS):
        for i, (fn, c) in enumerate(zip(fns, counts, strict=True)):
            time.sleep(PAUSE)
            for _ in range((b + 1) * c // BLOCKS - b * c // BLOCKS):
                c0, w0 = proc(), perf()
                fn()
                w1, c1 = perf(), proc()
                walls[i].append(w1 - w0)
                cpus[i].append(c1 - c0)
    return [
        (statistics.median(w), statistics.median(c), min(w))
        for w, c in zip(walls, cpus, strict=True)
    ]


def _control_path(system, gains, analysis, full: bool) -> Callable[[], object]:
    """python-control doing what analyze() does, on the same gains and time grid."""
    import control

    plant = system.tf(full) if hasattr(system, "velocity_tf") else system.tf()
    from ..core.response import plant_model

    model = plant_model(system, full)
    dist = control.tf(list(model.dist_num), list(model.den))
    k_tf = gains.tf()
    s = control.tf("s")
    k_gains = analysis.locus.gains
    t = analysis.t

    def work() -> None:
        loop = k_tf * plant
        control.root_locus_map(loop, gains=k_gains)
        closed = control.feedback(loop, 1)
        closed.poles()
        y = control.step_response(closed, T=t).outputs
        control.step_info(y, T=t, yfinal=closed.dcgain())
        # the voltage's regular part K/(1 + K G) - K_D s, and the disturbance G_d/(1 + K G)
        voltage = control.feedback(k_tf, plant) - gains.Kd * s
        control.step_response(voltage, T=t)
        control.step_response(dist * control.feedback(1, loop), T=t)

    return work


def _case(name: str, system, gains, repeats: int, full: bool = True) -> tuple[float, float]:
    """Time analyze() and the python-control path for one loop; print; (CPU median of
    analyze(), wall-clock ratio)."""
    from ..core import response
    from ..core.analysis import analyze

    analysis = analyze(system, gains, full=full)  # warm-up
    ctl = _control_path(system, gains, analysis, full)
    ctl()  # warm-up (imports, first allocations)

    def cold() -> None:
        response.plant_model.cache_clear()
        analyze(system, gains, full=full)

    c_reps = max(10, repeats // 10)
    (wall, cpu, best), (wall_c, cpu_c, best_c), (c_wall, c_cpu, c_best) = _time_interleaved(
        [lambda: analyze(system, gains, full=full), cold, ctl],
        [repeats, max(10, repeats // 3), c_reps],
    )
    ratio = c_wall / wall
    print(f"{name}")
    print(
        f"  analyze()         median {wall * 1e3:8.3f} ms wall  {cpu * 1e3:8.3f} ms CPU"
        f"   min {best * 1e3:7.3f} ms   ({repeats} calls; {len(analysis.locus.gains)} gains,"
        f" {analysis.t.size} samples)"
    )
    print(
        f"  analyze() cold    median {wall_c * 1e3:8.3f} ms wall  {cpu_c * 1e3:8.3f} ms CPU"
        f"   min {best_c * 1e3:7.3f} ms   (state-model memo cleared each call)"
    )
    print(
        f"  python-control    median {c_wall * 1e3:8.3f} ms wall  {c_cpu * 1e3:8.3f} ms CPU"
        f"   min {c_best * 1e3:7.3f} ms   ({c_reps} calls)"
    )
    print(
        f"  ratio             {ratio:8.1f}x wall   {c_cpu / cpu:8.1f}x CPU"
        f"   {c_best / best:6.1f}x min"
    )
    return cpu, ratio


def _analysis(repeats: int) -> bool:
    from ..core.design import Gains, design
    from ..core.motor import Motor, Plant
    from ..core.specs import Spec

    print(f"load average (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("(CPU = CPU time of the calling thread; wall = elapsed time)")
    worked = Plant(K_m=2.0, T_m=0.5)
    pid = design(worked, Spec(0.05, 1.0), "PID", extra_pole=20.0)
    cpu, ratio = _case("worked example, PID d = 20 (budget case)", worked, pid, repeats)
    ctms = Motor(
        J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274
    )
    _case("CTMS motor, full model, Gains(Kp=1)", ctms, Gains(Kp=1.0), repeats)
    _case(
        "CTMS motor, full model, PID designed for 5 %, 0.1 s",
        ctms,
        design(ctms, Spec(0.05, 0.1), "PID"),
        repeats,
    )
    _spec_helpers(repeats)
    ok_time = cpu <= ANALYZE_BUDGET
    ok_ratio = ratio >= RATIO_BUDGET
    print(
        f"budget: analyze() <= {ANALYZE_BUDGET * 1e3:g} ms CPU: "
        f"{'met' if ok_time else 'MISSED'} ({cpu * 1e3:.3f} ms); "
        f">= {RATIO_BUDGET:g}x python-control (wall): {'met' if ok_ratio else 'MISSED'} "
        f"({ratio:.1f}x)"
    )
    return ok_time and ok_ratio


def _spec_helpers(repeats: int) -> None:
    """Time the per-frame target-system helpers (thread CPU medians) and print them."""
    import numpy as np

    from ..core import specs
    from ..core.specs import Spec, ideal_step

    spec = Spec(0.05, 1.0)
    t = np.linspace(0.0, 3.0, 500)

    def cold() -> float:
        specs._spec_settling_time.cache_clear()
        specs._settling_time.cache_clear()
        return Spec(0.05, 1.0).true_settling_time

    (_, warm_cpu, _), (_, cold_cpu, _), (_, step_cpu, _) = _time_interleaved(
        [
            lambda: Spec(0.05, 1.0).true_settling_time,
            cold,
            lambda: ideal_step(spec.zeta, spec.wn, t),
        ],
        [repeats, repeats, repeats],
    )
    print("target system (176.39), per call")
    print(
        f"  Spec(0.05, 1.0).true_settling_time  {warm_cpu * 1e6:8.2f} us CPU"
        f"   (memo cleared each call: {cold_cpu * 1e6:.2f} us)"
    )
    print(f"  ideal_step, 500 samples             {step_cpu * 1e6:8.2f} us CPU")


def _arm(repeats: int) -> bool:
    from . import bench_arm

    return int(bench_arm.run(repeats)) == 0


def run(args: argparse.Namespace) -> int:
    """Run the benchmarks chosen by ``args.which``; 1 if ``--check`` and a budget is missed."""
    repeats = max(1, int(args.repeats))
    ok = True
    if args.which in ("analysis", "all"):
        ok = _analysis(repeats) and ok
    if args.which in ("arm", "all"):
        if args.which == "all":
            print()
        ok = _arm(max(1, min(repeats, 5))) and ok
    return 1 if (args.check and not ok) else 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m robolab.tools.bench")
    add_arguments(parser)
    raise SystemExit(run(parser.parse_args()))
