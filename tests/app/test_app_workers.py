"""``robolab serve --workers N``: several studio processes on one port, each student in one.

Real processes and real websocket clients; which process holds a connection is read from
/proc (each worker's sockets, ``robolab.tools.procstat``), not from anything the studio
reports.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from robolab.app.workers import cpus_for, reuse_port_supported
from robolab.tools.procstat import connections_by_process, descendants

pytestmark = pytest.mark.skipif(not reuse_port_supported(), reason="needs Linux SO_REUSEPORT")


def serve(*args: str) -> subprocess.Popen[str]:
    """Start ``python -m robolab serve ARGS`` with line-buffered text output."""
    return subprocess.Popen(
        [sys.executable, "-u", "-m", "robolab", "serve", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def read_until(proc: subprocess.Popen[str], marker: str) -> list[str]:
    """Lines printed until one contains ``marker``."""
    lines: list[str] = []
    assert proc.stdout is not None
    for line in proc.stdout:
        lines.append(line.rstrip("\n"))
        if marker in line:
            return lines
    raise AssertionError(f"{marker!r} never printed; output: {lines}")


def workers_of(pid: int) -> list[int]:
    """The studio workers of a ``robolab serve`` process (its spawned children)."""
    found = []
    for c in descendants(pid)[1:]:
        try:
            cmd = Path(f"/proc/{c}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            found.append(c)
    return found


def test_cpus_for_gives_each_worker_a_core_of_its_own_or_none() -> None:
    """Enough cores: one each, in order; too few: no worker is pinned."""
    assert cpus_for(2, [0, 1]) == [0, 1]
    assert cpus_for(1, [5, 7]) == [5]
    assert cpus_for(3, [0, 1]) == [None, None, None]
    assert cpus_for(2, []) == [None, None]


def test_two_workers_share_the_port_and_the_class(wait_until: Callable[..., bool]) -> None:
    """Both workers listen on the printed port, hold half the students each (a busier one
    hands new connections over) and each runs on a core of its own (with two cores)."""
    from robolab.tools.bench_arm_studio import HeadlessClient

    proc = serve("--port", "0", "--workers", "2")
    clients = []
    try:
        text = "\n".join(read_until(proc, "Press Ctrl-C"))
        assert "Serving with 2 studio processes" in text
        (port,) = (int(p) for p in re.findall(r"Open http://127\.0\.0\.1:(\d+)/", text))
        pids = workers_of(proc.pid)
        assert len(pids) == 2
        expected = cpus_for(2)
        if None in expected:
            assert "sharing the cores" in text
            assert all(os.sched_getaffinity(p) == os.sched_getaffinity(0) for p in pids)
        else:
            assert "each on a core of its own" in text
            assert sorted(c for p in pids for c in os.sched_getaffinity(p)) == sorted(expected)
        # 16 students: the kernel spreads them; all on one of two workers would be 2^-15.
        clients = [HeadlessClient(f"http://127.0.0.1:{port}/") for _ in range(16)]
        assert wait_until(lambda: all(c.counts()[0] > 0 for c in clients))
        per_worker = connections_by_process(proc.pid, port)
        # The kernel's split alone is 8/8 in 20 % of runs; the hand-over makes it even.
        assert len(per_worker) == 2 and sum(per_worker) == 16, per_worker
        assert max(per_worker) - min(per_worker) <= 1, per_worker
    finally:
        for c in clients:
            c.close()
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0
    assert "stopped" in rest and "Traceback" not in rest


def test_ctrl_c_leaves_no_worker_behind_and_a_dead_worker_is_replaced(
    wait_until: Callable[..., bool],
) -> None:
    """A killed worker comes back; after Ctrl-C no worker process is left. With --no-pin
    every worker, the new one too, may run on every core the server may use."""
    proc = serve("--port", "0", "--workers", "2", "--no-pin")
    try:
        text = "\n".join(read_until(proc, "Press Ctrl-C"))
        assert "Serving with 2 studio processes (sharing the cores)" in text
        first = workers_of(proc.pid)
        assert len(first) == 2
        assert all(os.sched_getaffinity(p) == os.sched_getaffinity(0) for p in first)
        os.kill(first[0], signal.SIGKILL)
        assert wait_until(
            lambda: len(workers_of(proc.pid)) == 2 and first[0] not in workers_of(proc.pid)
        )
        now = workers_of(proc.pid)
        assert all(os.sched_getaffinity(p) == os.sched_getaffinity(0) for p in now)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    assert proc.returncode == 0
    assert wait_until(lambda: not any(Path(f"/proc/{p}").exists() for p in now), 30)


def test_bad_worker_counts_are_refused() -> None:
    """--workers 0 exits 2 with the range."""
    out = subprocess.run(
        [sys.executable, "-m", "robolab", "serve", "--workers", "0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert out.stderr.strip() == "robolab serve: --workers must be in 1..64 (got 0)"


def test_a_worker_hands_a_connection_over_only_when_it_is_ahead() -> None:
    """A worker keeps a new connection unless it holds MARGIN more than the least busy one,
    never picks a worker still starting, keeps a connection handed to it, and on starting
    keeps the count of what it kept meanwhile."""
    import multiprocessing as mp

    from robolab.app.handoff import MARGIN, NOT_READY, make_handoffs

    hs = make_handoffs(mp.get_context("spawn"), 3)
    try:
        counts = hs[0].counts
        counts[:] = [5, 5 - MARGIN, NOT_READY]
        assert hs[0].target() == 1
        assert hs[1].target() is None
        counts[:] = [5, 5 - MARGIN + 1, NOT_READY]
        assert hs[0].target() is None
        counts[:] = [5, NOT_READY, NOT_READY]
        assert hs[0].target() is None
        # a connection handed to worker 1 is never passed on, however busy worker 1 is
        counts[:] = [0, 9, NOT_READY]
        hs[1]._adopting.add(77)
        assert hs[1].adopt_or_keep(77) is False
        assert list(counts) == [0, 9, NOT_READY]
        # a worker that starts keeps counting what it kept while starting
        counts[2] = NOT_READY + 2
        hs[2].bind(object())
        hs[2].start()
        assert list(counts) == [0, 9, 2]
    finally:
        for h in hs:
            h.inbox.close()
            for box in h.outboxes:
                if box is not None:
                    box.close()
