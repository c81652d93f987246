"""Soak of ``robolab serve`` under hostile students: ``python -m robolab.tools.soak``.

Also ``robolab loadtest --soak`` (that command calls :func:`run` with the options of
:func:`add_arguments`). Starts ``robolab serve`` as a subprocess on a free loopback port and,
with the hostile client of :mod:`robolab.tools.hostile`:

1. opens ``--tabs`` tabs and sends ``--edits`` hostile messages over every input of their
   studios at about ``--rate`` messages per second (wrong types, NaN, inf, huge strings,
   lists, dicts, None, dropdown values that are not options, property updates the browser
   never sends, button-click bursts);
2. sends every malformed frame of :data:`~robolab.tools.hostile.MALFORMED_FRAMES` on its own
   connection and records the close codes;
3. checks that no session is wedged: each tab restores valid values and must get a fresh
   plot;
4. opens and closes ``--churns`` tabs, ``--at-once`` at a time, each waiting for its studio's
   first plot, and prints the server's RSS every ``--every`` churns (the curve);
5. prints the counts of the server log's problem lines (Tracebacks, internal errors, asyncio's
   unretrieved task exceptions, uncondensed websocket handler failures, queued messages on
   closed connections) and of robolab's condensed guard lines.

Exit status 0 when the log has no problem line, no session was wedged, every churned tab got
its studio, the server stopped cleanly on SIGTERM and, with ``--max-growth PCT``, the RSS
grew by at most PCT % from the sample after the warm-up (``--warmup`` churns) to the last; 1
otherwise. RSS is summed over the server's processes (``robolab serve`` may run several
studio workers). Traffic goes only to 127.0.0.1, and every loop is bounded in count and time.
"""

from __future__ import annotations

import argparse
import os
import random
import time
from typing import Any

__all__ = ["add_arguments", "main", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the soak."""
    parser.add_argument("--robot", default="single_link", help="--robot of the server")
    parser.add_argument("--edits", type=int, default=10_000, help="hostile messages (10,000)")
    parser.add_argument("--churns", type=int, default=1_000, help="tabs opened/closed (1,000)")
    parser.add_argument("--tabs", type=int, default=3, help="tabs sending the edits (3)")
    parser.add_argument("--rate", type=float, default=100.0, help="edits per second (100)")
    parser.add_argument("--at-once", type=int, default=10, help="tabs per churn round (10)")
    parser.add_argument("--every", type=int, default=50, help="churns per RSS sample (50)")
    parser.add_argument(
        "--warmup", type=int, default=100, help="churns before the RSS baseline sample (100)"
    )
    parser.add_argument(
        "--max-growth",
        type=float,
        default=None,
        metavar="PCT",
        help="fail when RSS grows more than PCT %% after the warm-up (default: only report)",
    )
    parser.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="environment variable for the server (repeatable), e.g. MALLOC_ARENA_MAX=2",
    )
    parser.add_argument(
        "--serve-arg",
        action="append",
        default=[],
        metavar="ARG",
        help="extra argument of `robolab serve` (repeatable), e.g. --serve-arg=--workers "
        "--serve-arg=1",
    )
    parser.add_argument("--seed", type=int, default=1, help="random seed of the edits (1)")
    parser.add_argument(
        "--keep-log", action="store_true", help="keep the server's log file and print its path"
    )


def _fuzz(url: str, args: argparse.Namespace) -> tuple[int, bool, list[str]]:
    """Phase 1-3: (messages sent, every tab still gets fresh plots, malformed-frame notes)."""
    from . import hostile as h

    rng = random.Random(args.seed)
    tabs = [h.ProtocolClient(url) for _ in range(max(1, args.tabs))]
    notes: list[str] = []
    try:
        for t in tabs:
            if not t.wait_built(180):
                raise RuntimeError("a tab did not get its studio within 180 s")
        target = tabs[0].find("Target")
        gizmo = [o for o in target.options if "gizmo" in o] if target is not None else []
        if target is not None and gizmo:  # the arm: gizmo mode, so gizmo poses reach it
            tabs[0].edit(target.uuid, gizmo[0])
        n = args.edits // len(tabs) + 1
        streams = [h.hostile_messages(t.inputs(), rng, n, gizmos=t.gizmos) for t in tabs]
        sent = 0
        t0 = time.monotonic()
        while sent < args.edits:
            k = sent % len(tabs)
            msg = next(streams[k], None)
            if msg is None:
                break
            tabs[k].send(msg)
            sent += 1
            ahead = sent / args.rate - (time.monotonic() - t0)
            if ahead > 0:
                time.sleep(ahead)
        for name, frame in h.MALFORMED_FRAMES:
            code = h.send_malformed(url, frame)
            notes.append(f"{name}: {'kept open' if code is None else f'closed {code}'}")
        fresh = all(_fresh_plot(t) for t in tabs)
        return sent, fresh, notes
    finally:
        for t in tabs:
            t.close()


def _fresh_plot(tab: Any, timeout: float = 120.0) -> bool:
    """Restore the tab's valid values, move the overshoot slider; a new plot must follow."""
    from . import hostile as h

    if tab.closed:
        return False
    tab.restore()
    slider = tab.find(h.FENCE_LABEL)
    before = tab.data_updates
    if slider is None or not tab.edit(slider.uuid, 7.5):
        return False
    return bool(tab.wait(lambda c: c.closed or c.data_updates > before, timeout)) and not tab.closed


def run(args: argparse.Namespace) -> int:
    """Run the soak; print the RSS curve and the log's problem count."""
    from . import hostile as h

    env = dict(e.split("=", 1) for e in args.env)
    load0 = _loadavg()
    print(
        f"robolab soak: robot {args.robot}, {args.edits} hostile messages from {args.tabs} "
        f"tab(s) at ~{args.rate:g}/s, {len(h.MALFORMED_FRAMES)} malformed frames, "
        f"{args.churns} churns ({args.at_once} at a time)"
        + (f", server env {env}" if env else "")
        + (f", serve arguments {' '.join(args.serve_arg)}" if args.serve_arg else "")
    )
    print(f"load average at start: {load0}")
    with h.ServeProcess(robot=args.robot, env=env, extra_args=tuple(args.serve_arg)) as sp:
        rss0 = sp.rss_mb()
        print(f"server: {len(h.process_tree(sp.pid))} process(es), RSS summed over them")
        t0 = time.monotonic()
        sent, fresh, notes = _fuzz(sp.url, args)
        print(
            f"fuzz: {sent} messages in {time.monotonic() - t0:.1f} s; every tab got a fresh "
            f"plot afterwards: {'yes' if fresh else 'NO'}"
        )
        for n in notes:
            print(f"  malformed frame, {n}")
        curve: list[tuple[int, float]] = [(0, sp.rss_mb())]
        print(f"RSS at start {rss0:.1f} MB, after the fuzz {curve[0][1]:.1f} MB")
        print(" churns   RSS [MB]")
        print(f"{0:7d}  {curve[0][1]:9.1f}", flush=True)
        next_sample = [args.every]

        def on_round(done: int) -> None:
            if done >= next_sample[0] or done >= args.churns:
                rss = sp.rss_mb()
                curve.append((done, rss))
                print(f"{done:7d}  {rss:9.1f}", flush=True)
                while next_sample[0] <= done:
                    next_sample[0] += args.every

        t1 = time.monotonic()
        built = h.churn(sp.url, args.churns, at_once=args.at_once, on_round=on_round)
        dt = time.monotonic() - t1
        print(f"churn: {built} of {args.churns} tabs got their studio, {dt:.1f} s")
        status = sp.stop()
        log = sp.log()
    problems = h.log_problems(log)
    tracebacks = sum(1 for line in log.splitlines() if line.startswith("Traceback"))
    guard_lines = sum(1 for line in log.splitlines() if "robolab guard:" in line)
    print(
        f"server log: {len(log.splitlines())} lines, {len(problems)} problem lines "
        f"({tracebacks} Tracebacks), {guard_lines} condensed guard lines; exit status {status}"
    )
    for line in problems[:10]:
        print(f"  {line[:200]}")
    growth = _growth(curve, args.warmup)
    if growth is not None:
        print(f"RSS growth after {args.warmup} churns of warm-up: {growth:+.1f} %")
    print(f"load average at end: {_loadavg()}")
    if args.keep_log:
        print(f"server log kept: {sp.log_path}")
    else:
        sp.log_path.unlink(missing_ok=True)
    failed = bool(problems) or not fresh or built < args.churns or status != 0
    if args.max_growth is not None and growth is not None and growth > args.max_growth:
        failed = True
    return 1 if failed else 0


def _growth(curve: list[tuple[int, float]], warmup: int) -> float | None:
    """RSS growth [%] from the first sample at or after ``warmup`` churns to the last."""
    base = next((rss for n, rss in curve if n >= warmup), None)
    if base is None or curve[-1][0] <= warmup:
        return None
    return 100.0 * (curve[-1][1] - base) / base


def _loadavg() -> str:
    try:
        return " ".join(open("/proc/loadavg").read().split()[:3])
    except OSError:
        return "n/a"


def main(argv: list[str] | None = None) -> int:
    """``python -m robolab.tools.soak``."""
    parser = argparse.ArgumentParser(
        prog="python -m robolab.tools.soak",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    raise SystemExit(main())
