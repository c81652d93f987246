"""Benchmark of the figure side of a studio frame: ``python -m robolab.tools.bench_figures``.

Issue 11 (a class dragging sliders) needs the server's CPU per pushed frame cut. Besides the
analysis, each frame of the single-joint studio builds its root locus
(:func:`robolab.app.plots.locus_figure`) and step chart (:func:`robolab.app.plots.step_plot`),
and the plots pane's ``view`` turns the step chart into its wire form
(:func:`robolab.app.wire.chart`, through the pane's ``_wire`` with an empty memo) and sizes
the chart axes (``panes.plots._sizes``).

Prints the median CPU time (``time.process_time``) per call of each of these four and of
their sum, over sweeps of the overshoot slider from 2 % to 30 % on the worked example
(:data:`robolab.app.model.DEFAULTS`), one call each per value, in a frame's order. Every timed
call gets objects it has not seen (a new analysis and spec per overshoot value, a new
PlotData per call, and the module caches of the plot code emptied before each sweep), so no
memo hits that a real drag would not get. As the baseline, in the
same run: python-control's ``root_locus_map`` of the same loop per overshoot value (the plain
reference computation of a root locus, as :mod:`robolab.tools.bench_studio` uses); the ratio
is the sum over the baseline.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["main"]


def _clear_caches(modules: Iterable[Any]) -> None:
    """Empty every functools cache of ``modules`` (what the frames made warmed up)."""
    for mod in modules:
        for value in vars(mod).values():
            clear = getattr(value, "cache_clear", None)
            if callable(clear) and getattr(value, "__module__", None) == mod.__name__:
                clear()


def _cpu_us(fn: Callable[[], object]) -> float:
    t0 = time.process_time()
    fn()
    return 1e6 * (time.process_time() - t0)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per function."""
    ap = argparse.ArgumentParser(prog="python -m robolab.tools.bench_figures", description=__doc__)
    ap.add_argument(
        "--points", type=int, default=400, help="overshoot values from 2 %% to 30 %% (default 400)"
    )
    ap.add_argument(
        "--rounds", type=int, default=3, help="sweeps, the caches emptied before each (default 3)"
    )
    ap.add_argument(
        "--baseline-every",
        type=int,
        default=4,
        help="time the python-control baseline on every n-th value (default 4)",
    )
    args = ap.parse_args(argv)
    if args.points < 2 or args.rounds < 1:
        ap.error("--points must be at least 2 and --rounds at least 1")

    import control
    import numpy as np

    from ..app import plots, wire
    from ..app.model import DEFAULTS, compute_single
    from ..app.panes import plots as pane

    style = plots.NORMAL
    frames = []
    for pct in np.linspace(2.0, 30.0, args.points):
        frame = compute_single({**DEFAULTS, "overshoot_pct": float(pct)}, lean=True)
        assert frame.ok and frame.analysis is not None and frame.step is not None, frame.errors
        frames.append(frame)
    cases: dict[str, list[float]] = {name: [] for name in ("locus_figure", "step_plot", "chart")}
    cases["_sizes"] = []
    total: list[float] = []
    for frame in frames * args.rounds:
        if frame is frames[0]:
            # The frames (or the round before) ran these on the same values already.
            _clear_caches([plots, wire, pane])
        a, spec = frame.analysis, frame.spec
        assert a is not None
        # A new PlotData per call, as a new frame brings (memos keyed on the object miss).
        step = plots.step_plot(a, spec, None)
        row = (
            _cpu_us(functools.partial(plots.locus_figure, a, spec)),
            _cpu_us(functools.partial(plots.step_plot, a, spec, None)),
            # as the pane's view makes it (a new memo: no hit)
            _cpu_us(functools.partial(pane._wire, {}, "step", step, **pane._STEP)),
            _cpu_us(functools.partial(pane._sizes, style, {"step": step})),
        )
        for name, us in zip(cases, row, strict=True):
            cases[name].append(us)
        total.append(sum(row))

    base: list[float] = []
    for frame in frames[:: max(1, args.baseline_every)]:
        g, motor = frame.gains, frame.motor
        assert g is not None and motor is not None
        loop = g.tf() * motor.plant().tf()
        base.append(_cpu_us(functools.partial(control.root_locus_map, loop)))

    print(
        f"robolab figure benchmark: median CPU per call [us], {args.rounds} x {args.points} "
        "overshoot values 2..30 % (worked example, PD from specs)"
    )
    for name, times in cases.items():
        print(f"  {name:24s} {statistics.median(times):9.1f}")
    med_total = statistics.median(total)
    med_base = statistics.median(base)
    print(f"  {'sum of the four':24s} {med_total:9.1f}")
    print(
        f"  {'python-control root_locus_map':24s} {med_base:9.1f}   (baseline, {len(base)} loops)"
    )
    print(f"  ratio sum / baseline      {med_total / med_base:9.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
