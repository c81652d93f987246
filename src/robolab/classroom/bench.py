"""Cost of :meth:`ClassStore.publish` under a class's load: ``python -m robolab.classroom.bench``.

A class's sessions publish their dashboard snapshot a few times a second each, from several
server processes, while the instructor's dashboard reads every snapshot a few times a
second. This runs that load (default: 30 sessions in 2 processes at 5 Hz each, a dashboard
at 5 Hz, for 20 s) on a fresh class directory and prints the wall time per ``publish`` and
per dashboard read (median, p90, p99, max), the CPU time per publish, and, as the baseline
measured in the same run, the same ``publish`` from one thread with no other writer.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from .store import ClassStore, Snapshot

__all__ = ["main"]


def _snapshot(key: str, i: int) -> Snapshot:
    """A realistic snapshot: a PID design with three poles, changing every call."""
    return Snapshot(
        session_key=key,
        name=f"Student {key}",
        lesson_id="pd-zero",
        lesson_title="The PD zero",
        step=i % 5,
        checks_passed=i % 3,
        robot="single_link",
        controller="PID",
        gains=(12.5 + i, 0.25, 3.0),
        overshoot_met=bool(i % 2),
        settling_met=True,
        poles=((-2.0, 3.5 + i * 1e-3), (-2.0, -3.5 - i * 1e-3), (-40.0, 0.0)),
        spec_region=(0.69, 4.0),
    )


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def _line(label: str, xs: list[float]) -> str:
    us = [x * 1e6 for x in xs]
    return (
        f"{label}: n={len(us)} median={statistics.median(us):.0f} us p90={_pct(us, 0.9):.0f} us "
        f"p99={_pct(us, 0.99):.0f} us max={max(us):.0f} us"
    )


def _writer(
    directory: str, threads: int, rate: float, seconds: float, start: Any, out: Any
) -> None:
    store = ClassStore(Path(directory))
    durations: list[float] = []
    lock = threading.Lock()
    start.wait()
    t0 = time.monotonic()
    cpu0 = time.process_time()

    def session(n: int) -> None:
        key = store.session_key(n)
        mine: list[float] = []
        wake = threading.Event()
        i = 0
        while True:
            due = t0 + (i + n / threads) / rate  # sessions spread over the period
            if due > t0 + seconds:
                break
            wake.wait(max(0.0, due - time.monotonic()))
            a = time.perf_counter()
            store.publish(_snapshot(key, i))
            mine.append(time.perf_counter() - a)
            i += 1
        with lock:
            durations.extend(mine)

    ts = [threading.Thread(target=session, args=(n,)) for n in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    cpu = time.process_time() - cpu0
    store.close()
    out.put((durations, cpu))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its figures."""
    p = argparse.ArgumentParser(prog="python -m robolab.classroom.bench", description=__doc__)
    p.add_argument("--sessions", type=int, default=30, help="live sessions (default 30)")
    p.add_argument("--processes", type=int, default=2, help="server processes (default 2)")
    p.add_argument("--rate", type=float, default=5.0, help="publishes per session [Hz] (5)")
    p.add_argument("--seconds", type=float, default=20.0, help="duration [s] (default 20)")
    args = p.parse_args(argv)
    with open("/proc/loadavg", encoding="ascii") as f:
        print(f"loadavg before: {f.read().strip()}")
    with tempfile.TemporaryDirectory(prefix="robolab-bench-class-") as tmp:
        # Baseline: one thread, nobody else writing.
        base_dir = Path(tmp) / "baseline"
        store = ClassStore(base_dir)
        for i in range(50):  # warm up (first connection, page cache)
            store.publish(_snapshot("0:0", i))
        base: list[float] = []
        for i in range(500):
            a = time.perf_counter()
            store.publish(_snapshot(f"0:{i % 30}", i))
            base.append(time.perf_counter() - a)
        store.close()

        load_dir = Path(tmp) / "load"
        ClassStore(load_dir).close()
        ctx = mp.get_context("spawn")
        start = ctx.Barrier(args.processes + 1)
        out = ctx.Queue()
        per = [
            args.sessions // args.processes + (i < args.sessions % args.processes)
            for i in range(args.processes)
        ]
        procs = [
            ctx.Process(
                target=_writer,
                args=(str(load_dir), n, args.rate, args.seconds, start, out),
            )
            for n in per
        ]
        for proc in procs:
            proc.start()
        dash = ClassStore(load_dir)
        start.wait()
        reads: list[float] = []
        t0 = time.monotonic()
        wake = threading.Event()
        i = 0
        while (due := t0 + i / args.rate) < t0 + args.seconds:
            wake.wait(max(0.0, due - time.monotonic()))
            a = time.perf_counter()
            dash.snapshots()
            reads.append(time.perf_counter() - a)
            i += 1
        results = [out.get() for _ in procs]
        for proc in procs:
            proc.join()
        dash.close()
    loaded = [d for durations, _ in results for d in durations]
    cpu = sum(c for _, c in results)
    expected = int(args.sessions * args.rate * args.seconds)
    print(
        f"load: {args.sessions} sessions in {args.processes} processes at {args.rate:g} Hz "
        f"for {args.seconds:g} s, dashboard at {args.rate:g} Hz; {len(loaded)} of ~{expected} "
        f"publishes done; {os.cpu_count()} CPUs"
    )
    print(_line("baseline publish (1 thread, no other writer)", base))
    print(_line("publish under load", loaded))
    print(
        f"publish CPU under load: {cpu / max(1, len(loaded)) * 1e6:.0f} us per call "
        f"(writer processes' CPU time / calls, threads' sleeping excluded)"
    )
    print(_line("dashboard snapshots() under load", reads))
    with open("/proc/loadavg", encoding="ascii") as f:
        print(f"loadavg after: {f.read().strip()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
