"""Benchmark of one studio frame: ``python -m robolab.tools.bench_studio [--repeat N]``.

Prints the median time of
- ``compute``: panel values -> Frame (design, analyze, plot data), per preset and controller;
- ``frame``: a slider event on a real session until its frame is pushed (compute + widget
  updates inside ``atomic()``; a viser server with no browser attached);
and, as the baseline measured in the same run, python-control computing only a root locus
(``root_locus_map``) and a step response of the same loop. The ratio is frame / baseline.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import statistics
import time
from collections.abc import Callable

__all__ = ["main"]


def _median_ms(fn: Callable[[], object], repeat: int) -> float:
    fn()  # warm-up (imports, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per case."""
    ap = argparse.ArgumentParser(prog="python -m robolab.tools.bench_studio", description=__doc__)
    ap.add_argument("--repeat", type=int, default=30, help="timed runs per case (default 30)")
    args = ap.parse_args(argv)

    import control
    import numpy as np
    import viser

    from ..app.model import DEFAULTS, compute, inputs_from_preset
    from ..app.presets import PRESETS
    from ..app.session import Session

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

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        s = Session(server, robot=None, name="bench")
        s.wait_settled(60)
        slider = s.panels.inputs["overshoot_pct"]
        k = [0]

        def event() -> None:
            k[0] += 1
            slider.value = 4.0 + 0.01 * (k[0] % 200)
            s.wait_settled(60)

        ms = _median_ms(event, args.repeat)
        base = statistics.median(r[3] for r in rows if r[0] == "handbook" and r[1] == "PD")
        print(
            f"frame    handbook  PD   {ms:7.2f} ms   (slider event -> pushed)   "
            f"ratio to python-control locus+step {ms / base:5.2f}"
        )
        s.close()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
