"""Benchmark of one studio frame: ``python -m robolab.tools.bench_studio [--repeat N]``.

Prints the median time of
- ``compute``: panel values -> Frame (design, analyze, plot data), per preset and controller;
- ``frame``: a slider event on a real session until its frame is pushed (compute + widget
  updates inside ``atomic()``; a viser server with no browser attached);
and, as the baseline measured in the same run, python-control computing only a root locus
(``root_locus_map``) and a step response of the same loop. The ratio is frame / baseline.

``--frame-only`` prints only the frame's CPU and wall medians, as one JSON line: ``robolab
loadtest`` runs it before the class connects, as this machine's speed (one frame alone).
With ``--gap S`` the line also holds the medians of frames made ``S`` seconds apart (a
student dragging at 1/S edits/s): between frames this far apart, the caches lose the frame's
code and data, and on the 2-core VM of issue 11 such a frame costs about twice one of a
back-to-back series (3.3-3.6 against 1.7-2.0 ms of thread CPU with 50 ms gaps; 2 ms gaps
already add ~0.4 ms). A class's frames come back to back, one student's do not.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import json
import math
import statistics
import time
from collections.abc import Callable, Sequence

__all__ = ["frame_alone", "main"]


def _median_ms(fn: Callable[[], object], repeat: int) -> float:
    fn()  # warm-up (imports, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def frame_alone(repeat: int, gaps: Sequence[float] = (0.0,)) -> list[tuple[float, float]]:
    """Medians of one overshoot-slider event on a real session until its frame is pushed
    (a viser server with no browser attached): (CPU of this process, wall) [ms], one pair
    per entry of ``gaps``.

    The CPU is the whole process's (the session's compute thread does the work), so run it
    where nothing else computes: it is this machine's cost of a frame alone. Each entry of
    ``gaps`` is a series of ``repeat`` timed events on the same session, with that many
    seconds slept after each frame (outside the timed span): 0 back to back, 1/rate the
    pace of one student's drag.
    """
    import viser

    from ..app.session import Session

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    out: list[tuple[float, float]] = []
    try:
        s = Session(server, robot=None, name="bench")
        s.wait_settled(60)
        slider = s.panels.inputs["overshoot_pct"]
        step = 0  # across the series: every event moves the slider to a new value
        for gap in gaps:
            cpu: list[float] = []
            wall: list[float] = []
            for k in range(repeat + 1):
                n = s.frames
                c0, t0 = time.process_time(), time.perf_counter()
                slider.value = 4.0 + 0.01 * (step % 200)
                step += 1
                s.wait_settled(60)
                if s.frames != n + 1:  # the event must have made exactly one frame
                    raise RuntimeError(f"bench_studio: {s.frames - n} frames for one slider event")
                if k:  # the first one of a series warms the caches
                    cpu.append(time.process_time() - c0)
                    wall.append(time.perf_counter() - t0)
                if gap > 0:
                    time.sleep(gap)
            out.append((1e3 * statistics.median(cpu), 1e3 * statistics.median(wall)))
        s.close()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per case."""
    ap = argparse.ArgumentParser(prog="python -m robolab.tools.bench_studio", description=__doc__)
    ap.add_argument("--repeat", type=int, default=30, help="timed runs per case (default 30)")
    ap.add_argument(
        "--frame-only",
        action="store_true",
        help='print only {"cpu_ms": ..., "wall_ms": ...} of the slider event, as JSON',
    )
    ap.add_argument(
        "--gap",
        type=float,
        default=0.0,
        help="with --frame-only: also time frames this many seconds apart (one student's "
        'pace; 0.05 for 20 edits/s) as "paced_cpu_ms" and "paced_wall_ms"',
    )
    args = ap.parse_args(argv)
    if args.gap < 0 or not math.isfinite(args.gap):
        ap.error(f"--gap must be a finite number >= 0 (got {args.gap})")
    if args.frame_only:
        series = frame_alone(args.repeat, (0.0, args.gap) if args.gap > 0 else (0.0,))
        doc = {"cpu_ms": series[0][0], "wall_ms": series[0][1]}
        if args.gap > 0:
            doc.update(paced_cpu_ms=series[1][0], paced_wall_ms=series[1][1], gap_s=args.gap)
        print(json.dumps(doc))
        return 0

    import control
    import numpy as np

    from ..app.model import DEFAULTS, compute, inputs_from_preset
    from ..app.presets import PRESETS

    print(f"robolab studio frame benchmark, median of {args.repeat} runs")
    rows = []
    for i, preset in enumerate(PRESETS):
        for ctrl in ("PD", "PID"):
            values = {**DEFAULTS, **inputs_from_preset(i), "preset": preset.key, "controller": ctrl}
            frame = compute(values)
            assert frame.ok, frame.errors
            ms = _median_ms(functools.partial(compute, values), args.repeat)
            # Baseline: python-control on the same loop (reduced plant), locus + step only.
            g = frame.gains
            assert g is not None and frame.motor is not None and frame.analysis is not None
            loop = g.tf() * frame.motor.plant().tf()
            closed = control.feedback(loop, 1)
            t = np.asarray(frame.analysis.t)

            def baseline(loop=loop, closed=closed, t=t) -> None:
                control.root_locus_map(loop)
                control.step_response(closed, T=t)

            base = _median_ms(baseline, args.repeat)
            rows.append((preset.key, ctrl, ms, base))
            print(
                f"compute  {preset.key:9s} {ctrl:3s}  {ms:7.2f} ms   python-control locus+step "
                f"{base:7.2f} ms   ratio {ms / base:5.2f}"
            )

    [(cpu_ms, ms)] = frame_alone(args.repeat)
    base = statistics.median(r[3] for r in rows if r[0] == "handbook" and r[1] == "PD")
    print(
        f"frame    handbook  PD   {ms:7.2f} ms   (slider event -> pushed; {cpu_ms:.2f} ms CPU)   "
        f"ratio to python-control locus+step {ms / base:5.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
