"""``robolab loadtest``: a class of simulated students against a studio, measured from outside.

Starts ``python -m robolab serve`` on a free loopback port (or attaches to ``--url``), connects
``--clients`` students at viser's websocket level (:mod:`.student`; no browsers), and has each
one drag ``--input`` at ``--rate`` edits per second for ``--seconds``. It reports what a
student feels -- for every edit, the time from sending the value to the first plot frame that
shows it (or a newer edit), read back from the plot data itself (:mod:`.probes`) -- and what
the class costs the server: bytes per push, CPU per pushed frame and memory of the server's
process tree (:mod:`.procstat`), the time until everyone sees a first plot, and error lines
in the server's log. ``--check`` compares the figures with :data:`BUDGETS` and exits 1 when
one is missed; ``--json FILE`` writes every figure.

Wired into :mod:`robolab.cli` as ``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import importlib
import json
import math
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from collections import Counter
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar
from urllib.parse import urlsplit

import numpy as np

from .probes import INPUTS, LoadTestError, Probe, make_probe
from .procstat import (
    TreeSample,
    connections_by_process,
    connections_per_pid,
    cpu_times,
    loadavg,
    sample_tree,
    steal_share,
    thread_cpu,
)
from .student import Student

T = TypeVar("T")

__all__ = [
    "BUDGETS",
    "Budget",
    "Figures",
    "StudentFigures",
    "Verdict",
    "add_arguments",
    "check_budgets",
    "format_report",
    "log_errors",
    "run",
]

SINGLE_JOINT_INPUTS = frozenset(i for i in INPUTS if not i.startswith("arm_"))
"""Inputs whose edits push the single-joint plots (spec, gain, motor constants)."""
ERROR_PATTERN = re.compile(r"Traceback|ERROR|internal error|Task exception")
"""Lines of the server log that count as errors."""
MB = 1_000_000

STEAL_WARN_PCT = 5.0
"""Above this share of the machine's CPU time stolen by the hypervisor in the window [%], the
report warns that the run measured a contended machine. On the 2-core VM of issue 11 an idle
minute loses ~2 %, and one run lost 43 % (p95 2.0 s against 40-110 ms on other runs)."""


# -- figures -------------------------------------------------------------------------------


@dataclass(frozen=True)
class StudentFigures:
    """What one student measured."""

    index: int
    """Position in the class (0-based)."""
    backend: str
    """The balancer's backend header ("" without a balancer)."""
    error: str
    """Why the student dropped out ("" when it did not)."""
    first_plot_s: float | None
    """Connect to first root locus shown [s] (None: never)."""
    edits_sent: int
    """Edits sent."""
    edits_answered: int
    """Edits shown, or overtaken by a newer edit that was shown."""
    shown_exactly: int
    """Edits whose own value a frame showed."""
    never_answered: int
    """Edits after the last one shown."""
    stale: int
    """Frames that showed an edit older than one already shown."""
    repeats: int
    """Frames that showed the edit already shown."""
    unmatched: int
    """Frames whose plot decoded to no value this student sent."""
    decode_errors: int
    """Frames that could not be decoded at all (not viser's format, or a decoder failed)."""
    last_ok: bool
    """Whether the last plot received shows the last value sent."""
    latency_p50_ms: float | None
    """Median latency [ms]."""
    latency_p95_ms: float | None
    """95th percentile latency [ms]."""
    updates_per_s: float
    """New values shown per second in the window [1/s]."""
    pushes_per_s: float
    """Frames carrying what the probe reads, per second in the window [1/s] (animation frames
    for arm_play)."""
    send_lag_p95_ms: float | None
    """How late the client sent its edits, 95th percentile [ms] (client health)."""


@dataclass(frozen=True)
class Figures:
    """Everything one run measured (None: not measured in this run)."""

    students: int
    """Students asked for."""
    input: str
    """``--input``."""
    input_description: str
    """What the students did."""
    rate: float
    """Edits per second per student (0 for arm_play)."""
    seconds: float
    """Length of the measuring window [s]."""
    burst: bool
    """Whether everyone connected at the same instant."""
    robot: str
    """``--robot`` of the studio started ("" when attached or default)."""
    url: str
    """Address the students opened."""
    server_pid: int | None
    """Process whose tree was measured (None: CPU and memory not measured)."""
    loadavg_start: str
    """/proc/loadavg before the run."""
    loadavg_end: str
    """/proc/loadavg after the run."""
    connected: int
    """Students that connected and saw a first plot."""
    first_plot_max_s: float | None
    """Slowest student's connect-to-first-plot time [s]."""
    first_plot_median_s: float | None
    """Median connect-to-first-plot time [s]."""
    edits_sent: int
    """Edits sent by all students."""
    edits_answered: int
    """Edits answered (shown, or overtaken by a newer one that was shown)."""
    shown_exactly: int
    """Edits whose own value was shown."""
    never_answered: int
    """Edits never answered."""
    stale_frames: int
    """Frames that showed an older value than one already shown."""
    repeat_frames: int
    """Frames that showed the value already shown."""
    unmatched_frames: int
    """Frames that decoded to no value sent."""
    decode_errors: int
    """Frames that could not be decoded at all."""
    last_value_failed: tuple[int, ...]
    """Students whose last plot does not show their last value."""
    latency_p50_ms: float | None
    """Median of all edits' latencies [ms]."""
    latency_p95_ms: float | None
    """95th percentile [ms]."""
    latency_p99_ms: float | None
    """99th percentile [ms]."""
    latency_max_ms: float | None
    """Largest [ms]."""
    updates_per_s_min: float | None
    """Slowest student's new values shown per second [1/s]."""
    updates_per_s_median: float | None
    """Median student's new values shown per second [1/s]."""
    animation_fps_min: float | None
    """arm_play: slowest student's animation frames per second [1/s]."""
    animation_fps_median: float | None
    """arm_play: median animation frames per second [1/s]."""
    pushes: int
    """Frames in the window that carried what the probe reads (all students)."""
    bytes_per_push_median: float | None
    """Median size of those frames on the wire [bytes]."""
    bytes_per_push_p95: float | None
    """95th percentile size [bytes]."""
    bytes_per_s_total: float
    """Everything all students received, per second of the window [bytes/s]."""
    server_cpu_cores: float | None
    """Server tree's CPU seconds per second of the window (1.0 = one core busy)."""
    server_cpu_ms_per_push: float | None
    """Server CPU per pushed frame [ms]."""
    rss_idle_mb: float | None
    """Server tree's resident memory once listening, before any student [MB]."""
    rss_start_mb: float | None
    """After the warm-up students came and left, one in each studio process (the start of
    the budgets) [MB]."""
    warmed: tuple[int, int] | None
    """(studio processes the warm-up visited, processes); None without a warm-up."""
    rss_connected_mb: float | None
    """Largest while everyone was connected [MB]."""
    rss_after_mb: float | None
    """After everyone left, once it settled [MB]."""
    rss_per_student_mb: float | None
    """(connected - start) / students [MB]."""
    rss_after_over_start_pct: float | None
    """(after - start) / start [%]."""
    server_log: str
    """Path of the server's log ("" when attached)."""
    server_errors: tuple[str, ...] | None
    """Error lines of the server log (None: no log)."""
    server_exit_code: int | None
    """Exit status of the studio started (None when attached)."""
    client_cpu_share: float
    """The load test's own CPU seconds per second of the window (near 1: client-bound)."""
    client_lag_connect_max_ms: float | None
    """Largest lateness of the client's event loop while the class connected [ms]: frames
    waited that long unread, so first-plot times may be late by up to this."""
    client_lag_window_p99_ms: float | None
    """99th percentile of the loop's lateness during the window [ms] (latencies may be
    overstated by about this)."""
    send_lag_p95_ms: float | None
    """How late edits went out, 95th percentile over everyone [ms]."""
    backends: dict[str, int]
    """Students per backend named by the balancer's header."""
    errors: tuple[str, ...]
    """Students that dropped out, and why."""
    per_student: tuple[StudentFigures, ...] = field(default=())
    """Per-student figures."""
    split: tuple[int, ...] = ()
    """Connections held by each studio process listening on the port, largest first (read
    from /proc once the class connected; empty without the server's pid)."""
    reference_frame_ms: float | None = None
    """This machine's speed, the baseline of the same run: CPU of one overshoot-slider frame
    computed alone, in a process of its own, while the studio idled before the class
    (:func:`robolab.tools.bench_studio.frame_alone`, median) [ms]. None: not measured
    (``--no-reference``, or attached with ``--url``)."""
    reference_paced_ms: float | None = None
    """The same frame made at one student's pace, ``1/rate`` s after the previous one (median
    CPU) [ms]: between frames this far apart the caches lose the frame, so it costs more than
    one of a back-to-back series (:mod:`robolab.tools.bench_studio`). None: not measured."""
    steal_pct: float | None = None
    """Share of this machine's CPU time during the window that the hypervisor gave to other
    virtual machines (/proc/stat's ``steal``) [%]: the studio and the load test had that much
    less of their cores than they asked for. 0 on real hardware; None: /proc/stat unread."""
    server_cpu_ms_per_push_by_thread: tuple[tuple[str, float], ...] = ()
    """Server CPU per pushed frame by thread: (group, its CPU per pushed frame [ms]) for the
    studio's named threads (``compute``, ``event loop``, ``arm ticker``; the kernel's names,
    :mod:`robolab.app.threadname`) and ``other`` (everything else: viser's callback pool,
    threads that ended: the process tree's CPU less the named threads', never below 0),
    largest first."""

    @property
    def cpu_per_push_over_reference(self) -> float | None:
        """Server CPU per pushed frame / one frame alone (1.0: no cost for sharing)."""
        if self.server_cpu_ms_per_push is None or not self.reference_frame_ms:
            return None
        return self.server_cpu_ms_per_push / self.reference_frame_ms

    @property
    def edits(self) -> bool:
        """Whether the students sent edits (every input but arm_play)."""
        return self.input != "arm_play"


# -- budgets -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Budget:
    """One line of the budget table."""

    key: str
    """Identifier (in the JSON)."""
    what: str
    """The figure, as printed."""
    unit: str
    """Unit of value and limit as printed."""
    limit: float
    """The bound."""
    at_least: bool
    """True: value >= limit passes; False: value <= limit passes."""
    scope: str
    """When the budget applies, as printed."""
    applies: Callable[[Figures], bool]
    """Whether the run is one the budget covers."""
    value: Callable[[Figures], float | None]
    """The figure of the run (None: not measured)."""


def _edits_at(max_students: int, min_students: int = 1) -> Callable[[Figures], bool]:
    return lambda f: f.edits and min_students <= f.students <= max_students and f.rate <= 20.0


BUDGETS: tuple[Budget, ...] = (
    Budget(
        "latency_p95",
        "p95 latency",
        "ms",
        50.0,
        False,
        "up to 30 students at up to 20 edits/s",
        _edits_at(30),
        lambda f: f.latency_p95_ms,
    ),
    Budget(
        "latency_p95_60",
        "p95 latency",
        "ms",
        100.0,
        False,
        "31 to 60 students at up to 20 edits/s",
        _edits_at(60, 31),
        lambda f: f.latency_p95_ms,
    ),
    Budget(
        "updates_per_s",
        "plot updates/s of the slowest student",
        "/s",
        15.0,
        True,
        "up to 30 students at 20 edits/s",
        lambda f: f.edits and f.students <= 30 and f.rate >= 20.0,
        lambda f: f.updates_per_s_min,
    ),
    Budget(
        "bytes_per_push",
        "median bytes per push",
        "KB",
        8.0,
        False,
        "spec, gain or motor edits",
        lambda f: f.input in SINGLE_JOINT_INPUTS,
        lambda f: None if f.bytes_per_push_median is None else f.bytes_per_push_median / 1000,
    ),
    Budget(
        "cpu_per_push",
        "server CPU per pushed frame",
        "ms",
        1.0,
        False,
        "whenever the server's CPU is measured",
        lambda f: f.server_pid is not None,
        lambda f: f.server_cpu_ms_per_push,
    ),
    Budget(
        "rss_per_student",
        "server memory per student",
        "MB",
        3.0,
        False,
        "whenever the server's memory is measured",
        lambda f: f.server_pid is not None,
        lambda f: f.rss_per_student_mb,
    ),
    Budget(
        "rss_after",
        "server memory after everyone left, above the start",
        "%",
        10.0,
        False,
        "whenever the server's memory is measured",
        lambda f: f.server_pid is not None,
        lambda f: f.rss_after_over_start_pct,
    ),
    Budget(
        "first_plot",
        "time until every student sees a first plot",
        "s",
        5.0,
        False,
        "--burst with up to 30 students",
        lambda f: f.burst and f.students <= 30,
        lambda f: f.first_plot_max_s,
    ),
    Budget(
        "animation_fps",
        "animation frames/s of the slowest arm",
        "/s",
        25.0,
        True,
        "arm_play with up to 30 students",
        lambda f: f.input == "arm_play" and f.students <= 30,
        lambda f: f.animation_fps_min,
    ),
    Budget(
        "students_lost",
        "students without a first plot or dropped",
        "",
        0.0,
        False,
        "always",
        lambda f: True,
        lambda f: float(f.students - f.connected + len(f.errors)),
    ),
    Budget(
        "never_answered",
        "edits never answered",
        "",
        0.0,
        False,
        "runs with edits",
        lambda f: f.edits,
        lambda f: float(f.never_answered),
    ),
    Budget(
        "last_value",
        "students whose last plot does not show their last value",
        "",
        0.0,
        False,
        "runs with edits",
        lambda f: f.edits,
        lambda f: float(len(f.last_value_failed)),
    ),
    Budget(
        "server_errors",
        "error lines in the server log",
        "",
        0.0,
        False,
        "whenever the server's log is read",
        lambda f: f.server_errors is not None,
        lambda f: None if f.server_errors is None else float(len(f.server_errors)),
    ),
)
"""The budgets ``--check`` enforces (issue 11), with when each applies."""


@dataclass(frozen=True)
class Verdict:
    """One budget applied to one run."""

    key: str
    """Budget key."""
    applies: bool
    """Whether the budget covers this run."""
    ok: bool
    """Met (True also when it does not apply)."""
    value: float | None
    """The run's figure (None: not measured)."""
    message: str
    """One line for the report."""


def _num(x: float, unit: str) -> str:
    text = f"{x:.4g}"
    return f"{text} {unit}" if unit and unit not in ("%", "/s") else f"{text}{unit}"


def check_budgets(fig: Figures, budgets: tuple[Budget, ...] = BUDGETS) -> list[Verdict]:
    """Every budget's verdict on ``fig``."""
    out: list[Verdict] = []
    for b in budgets:
        bound = ("≥ " if b.at_least else "≤ ") + _num(b.limit, b.unit)
        if not b.applies(fig):
            out.append(Verdict(b.key, False, True, None, f"{b.what}: not covered ({b.scope})"))
            continue
        v = b.value(fig)
        if v is None or not math.isfinite(v):
            msg = f"{b.what}: not measured, budget {bound} ({b.scope})"
            out.append(Verdict(b.key, True, False, v, msg))
            continue
        ok = v >= b.limit if b.at_least else v <= b.limit
        rel = ("≥" if v >= b.limit else "<") if b.at_least else ("≤" if v <= b.limit else ">")
        msg = f"{b.what}: {_num(v, b.unit)} {rel} {_num(b.limit, b.unit)} ({b.scope})"
        out.append(Verdict(b.key, True, ok, v, msg))
    return out


# -- the studio process --------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _serving(url: str) -> bool:
    """Whether ``url`` answers an HTTP request (a bare TCP probe would make viser log a
    failed websocket handshake, which would count as a server error)."""
    try:
        with urllib.request.urlopen(url, timeout=2.0) as r:
            return bool(r.status == 200)
    except (OSError, ValueError):
        return False


class StudioProcess:
    """``python -m robolab serve`` on a free loopback port, its output in a log file."""

    def __init__(self, log_path: Path, robot: str | None, workers: int | None) -> None:
        self.log_path = log_path
        """Where the studio's stdout and stderr go."""
        self.port = _free_port()
        """Port asked for (the studio may move to the next free one; see :attr:`url`)."""
        self.command = [
            sys.executable,
            "-u",
            "-m",
            "robolab",
            "serve",
            "--host",
            "127.0.0.1",
            "--port",
            str(self.port),
        ]
        """The command line run."""
        if robot:
            self.command += ["--robot", robot]
        if workers is not None:
            self.command += ["--workers", str(workers)]
        self.proc: subprocess.Popen[bytes] | None = None
        self.url = f"http://127.0.0.1:{self.port}/"
        """Address the studio printed (or the one asked for)."""

    @property
    def port_bound(self) -> int:
        """Port the studio listens on (from :attr:`url`)."""
        return int(self.url.rstrip("/").rsplit(":", 1)[1])

    @property
    def pid(self) -> int:
        """Process id of the studio."""
        assert self.proc is not None
        return self.proc.pid

    def start(self, timeout: float) -> None:
        """Start it and wait until it accepts connections; LoadTestError when it does not."""
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "wb") as log:
            # Own session: stop() can end the studio and any worker processes it started.
            self.proc = subprocess.Popen(
                self.command,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        deadline = time.monotonic() + timeout
        printed = re.compile(r"Open (http://\S+/)")
        polls = 0
        while time.monotonic() < deadline:
            code = self.proc.poll()
            if code is not None:
                raise LoadTestError(
                    f"the studio exited with status {code} before listening; its log "
                    f"{self.log_path}:\n{self._tail()}"
                )
            m = printed.search(self.log_path.read_text(errors="replace"))
            if m:  # the studio prints its address once it is bound (it may move the port)
                self.url = m.group(1)
                return
            polls += 1
            if polls % 10 == 0 and _serving(self.url):
                return
            time.sleep(0.1)
        raise LoadTestError(
            f"the studio did not listen within {timeout:g} s; its log {self.log_path}:\n"
            f"{self._tail()}"
        )

    def _tail(self, lines: int = 20) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return "(no log)"

    def stop(self, timeout: float = 30.0) -> int | None:
        """SIGTERM (the studio's clean stop), then SIGKILL of its session; the exit status."""
        proc = self.proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(10)
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGTERM)  # leftovers of the studio's own session
        return proc.returncode


def log_errors(path: Path) -> list[str]:
    """Lines of the log at ``path`` that show an error (see :data:`ERROR_PATTERN`)."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return []
    return [line for line in text.splitlines() if ERROR_PATTERN.search(line)]


# -- the run -------------------------------------------------------------------------------


@dataclass
class _Memory:
    """Samples of the server tree taken during the run."""

    pid: int | None
    connected_peak: int = 0
    sampling: bool = False

    def sample(self) -> TreeSample | None:
        return sample_tree(self.pid) if self.pid is not None else None

    def threads(self, sample: TreeSample | None) -> dict[str, float]:
        """CPU of the threads of ``sample``'s processes by group (none without a sample)."""
        return thread_cpu(sample.pids) if sample is not None else {}

    async def watch(self) -> None:
        while True:
            s = self.sample()
            if s is not None and self.sampling:
                self.connected_peak = max(self.connected_peak, s.rss_bytes)
            await asyncio.sleep(0.5)

    async def settled(self, timeout: float = 30.0) -> int | None:
        """RSS once five samples 0.5 s apart agree within 1 % (or the last after timeout)."""
        if self.pid is None:
            return None
        samples: list[int] = []
        deadline = time.monotonic() + timeout
        while True:
            s = self.sample()
            if s is None:
                return samples[-1] if samples else None
            samples.append(s.rss_bytes)
            last = samples[-5:]
            if len(last) == 5 and max(last) - min(last) <= 0.01 * max(last):
                return samples[-1]
            if time.monotonic() > deadline:
                return samples[-1]
            await asyncio.sleep(0.5)


class _LoopLag:
    """How late the event loop wakes a 10 ms sleep: while it is late, frames wait unread and
    their timestamps are late too (the client, not the studio, would be measured)."""

    def __init__(self) -> None:
        self.phase = ""
        self.lags: dict[str, list[float]] = {}

    async def watch(self) -> None:
        while True:
            t = time.perf_counter()
            await asyncio.sleep(0.01)
            if self.phase:
                self.lags.setdefault(self.phase, []).append(time.perf_counter() - t - 0.01)


def _pct(xs: list[float], q: float) -> float | None:
    return float(np.percentile(xs, q)) if xs else None


def _max_ms(xs: list[float] | None) -> float | None:
    return 1e3 * max(xs) if xs else None


def _median(xs: list[float]) -> float | None:
    return float(statistics.median(xs)) if xs else None


WARM_TRIES = 8
"""Warm-up visits at most, per studio process, before the start is taken anyway."""


async def _warm_up(url: str, probe: Probe, timeout: float, pid: int | None) -> tuple[int, int]:
    """Students come one at a time, see a first plot, do what the class will do before its
    window (:meth:`Probe.prepare`: Play pressed, gains switched to manual, ...) and leave,
    until every studio process of ``pid``'s tree has had one: the imports and caches of a
    process's first session (and of its first arm move) then do not count as the class's
    memory. The kernel hands each connection to a ``--workers`` process by a hash of its
    address, so a process may take a few visits. Returns (processes visited, processes);
    without ``pid`` one visit, (1, 1)."""
    port = urlsplit(url).port or 80
    pending = set(connections_per_pid(pid, port)) if pid is not None else set()
    total = max(len(pending), 1)
    for k in range(WARM_TRIES * total):
        s = Student(-1 - k, url, probe, 1)
        try:
            try:
                await s.connect(timeout)
                await s.wait_first_plot(timeout)
            except LoadTestError:
                raise LoadTestError(
                    f"the warm-up student got no first plot within {timeout:g} s"
                    + (f" ({s.error})" if s.error else "")
                ) from None
            if pid is not None:
                pending -= {p for p, n in connections_per_pid(pid, port).items() if n}
            try:
                await probe.prepare(s, timeout)
            except LoadTestError as exc:
                raise LoadTestError(f"the warm-up student's preparation failed: {exc}") from None
        finally:
            await s.close()
        if not pending:
            break
    return total - len(pending), total


async def _connect_all(
    students: list[Student], burst: bool, timeout: float, spacing: float = 0.05
) -> None:
    async def one(s: Student) -> None:
        if not burst:
            await asyncio.sleep(spacing * s.index)
        try:
            await s.connect(timeout)
            await s.wait_first_plot(timeout)
        except LoadTestError as exc:
            s.error = s.error or str(exc)

    await asyncio.gather(*(one(s) for s in students))


async def _prepare_all(students: list[Student], probe: Probe, timeout: float) -> None:
    async def one(s: Student) -> None:
        try:
            await probe.prepare(s, timeout)
            if probe.edits:
                s.make_plan()
        except LoadTestError as exc:
            s.error = s.error or str(exc)

    await asyncio.gather(*(one(s) for s in students))


async def _during(probe: Probe, s: Student, until: float, timeout: float) -> None:
    try:
        await probe.during(s, until, timeout)
    except LoadTestError as exc:
        s.error = s.error or str(exc)


async def _measure(cfg: argparse.Namespace, url: str, pid: int | None) -> dict[str, Any]:
    """Connect the class, run the window, drain, disconnect; raw results for :class:`Figures`."""
    probe = make_probe(cfg.input)
    mem = _Memory(pid)
    out: dict[str, Any] = {}
    first = mem.sample()
    out["rss_idle"] = first.rss_bytes if first else None
    timeout = float(cfg.timeout)
    if cfg.warmup:
        out["warmed"] = await _warm_up(url, probe, timeout, pid)
        out["rss_start"] = await mem.settled()
    else:
        out["rss_start"] = out["rss_idle"]
    watcher = asyncio.create_task(mem.watch())
    lag = _LoopLag()
    lag_task = asyncio.create_task(lag.watch())
    students = [Student(i, url, probe, cfg.clients) for i in range(cfg.clients)]
    try:
        lag.phase = "connect"
        await _connect_all(students, cfg.burst, timeout)
        lag.phase = ""
        live = [s for s in students if not s.error]
        if not live:
            raise LoadTestError(
                "no student got a first plot: " + (students[0].error if students else "")
            )
        await _prepare_all(live, probe, timeout)
        live = [s for s in live if not s.error]
        if pid is not None:
            out["split"] = connections_by_process(pid, urlsplit(url).port or 80)
        mem.sampling = True
        period = 1.0 / cfg.rate if probe.edits else 0.0
        count = max(1, round(cfg.seconds * cfg.rate)) if probe.edits else 0
        t0 = time.perf_counter() + 0.5
        length = count * period if probe.edits else float(cfg.seconds)
        # Students start spread over one edit period (a class is not in lockstep); each
        # one's window is its own stretch of edits.
        starts = [t0 + period * k / max(len(live), 1) for k in range(len(live))]
        for s, start in zip(live, starts, strict=True):
            s.window = (start, start + length)
        await asyncio.sleep(max(0.0, t0 - time.perf_counter()))
        lag.phase = "window"
        c0, w0 = time.process_time(), time.perf_counter()
        # The threads are read inside the tree's span (after it at the start, before it at
        # the end): their counters only grow, so theirs never exceed the tree's.
        cpu0 = mem.sample()
        threads0 = mem.threads(cpu0)
        machine0 = cpu_times()
        if probe.edits:
            await asyncio.gather(
                *(s.drag(start, count, period) for s, start in zip(live, starts, strict=True))
            )
        else:
            await asyncio.gather(*(_during(probe, s, t0 + length, timeout) for s in live))
        await asyncio.sleep(max(0.0, max(starts, default=t0) + length - time.perf_counter()))
        machine1 = cpu_times()
        threads1 = mem.threads(cpu0)
        cpu1 = mem.sample()
        c1, w1 = time.process_time(), time.perf_counter()
        out["steal"] = steal_share(machine0, machine1)
        lag.phase = ""
        out["window_s"] = length
        out["client_cpu_share"] = (c1 - c0) / max(w1 - w0, 1e-9)
        out["cpu"] = (
            (cpu1.cpu_s - cpu0.cpu_s, w1 - w0) if cpu0 is not None and cpu1 is not None else None
        )
        out["thread_cpu"] = {k: v - threads0.get(k, 0.0) for k, v in threads1.items()}
        if probe.edits:
            await asyncio.gather(*(s.wait_answered(cfg.drain) for s in live))
            await asyncio.sleep(1.0)  # a late frame of an older value would show up here
        mem.sampling = False
        out["rss_connected"] = mem.connected_peak or None
    finally:
        for task in (watcher, lag_task):
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        out["lag"] = lag.lags
        await asyncio.gather(*(s.close() for s in students))
    out["rss_after"] = await mem.settled()
    out["students"] = students
    out["probe"] = probe
    return out


def _student_figures(s: Student, window: float, probe: Probe) -> StudentFigures:
    log = s.log
    w = s.window
    answers = sum(1 for t in log.answer_times if w is not None and w[0] <= t <= w[1])
    lat = [1e3 * x for x in log.latencies]
    return StudentFigures(
        index=s.index,
        backend=s.backend,
        error=s.error,
        first_plot_s=None if s.t_first_plot is None else s.t_first_plot - s.t_connect,
        edits_sent=log.sent,
        edits_answered=log.answered_upto + 1,
        shown_exactly=log.shown_exactly,
        never_answered=log.never_answered,
        stale=log.stale,
        repeats=log.repeats,
        unmatched=log.unmatched,
        decode_errors=s.decode_errors,
        last_ok=log.last_ok,
        latency_p50_ms=_pct(lat, 50),
        latency_p95_ms=_pct(lat, 95),
        updates_per_s=answers / window if window > 0 else 0.0,
        pushes_per_s=len(s.push_sizes) / window if window > 0 else 0.0,
        send_lag_p95_ms=_pct([1e3 * x for x in s.send_lag], 95),
    )


def _figures(
    cfg: argparse.Namespace,
    raw: dict[str, Any],
    url: str,
    pid: int | None,
    load0: str,
    load1: str,
    log_path: str,
    errors: list[str] | None,
    exit_code: int | None,
) -> Figures:
    students: list[Student] = raw["students"]
    probe: Probe = raw["probe"]
    window = float(raw["window_s"])
    per = tuple(_student_figures(s, window, probe) for s in students)
    ok = [p for p in per if p.first_plot_s is not None]
    lat = [1e3 * x for s in students for x in s.log.latencies]
    sizes = [float(n) for s in students for n in s.push_sizes]
    total_bytes = sum(s.window_bytes for s in students)
    pushes = sum(len(s.push_sizes) for s in students)
    cpu = raw.get("cpu")
    rss = {k: raw.get(k) for k in ("rss_idle", "rss_start", "rss_connected", "rss_after")}

    def mb(x: int | None) -> float | None:
        return None if x is None else x / MB

    per_student = after_pct = None
    if rss["rss_start"] and rss["rss_connected"]:
        per_student = (rss["rss_connected"] - rss["rss_start"]) / MB / max(cfg.clients, 1)
    if rss["rss_start"] and rss["rss_after"]:
        after_pct = 100.0 * (rss["rss_after"] - rss["rss_start"]) / rss["rss_start"]
    live = [p for p in per if not p.error]
    edits = probe.edits
    fps = [p.pushes_per_s for p in live] if not edits else []
    lags = [1e3 * x for s in students for x in s.send_lag]
    return Figures(
        students=cfg.clients,
        input=cfg.input,
        input_description=probe.describe(),
        rate=float(cfg.rate) if edits else 0.0,
        seconds=window,
        burst=bool(cfg.burst),
        robot=cfg.robot or "",
        url=url,
        server_pid=pid,
        loadavg_start=load0,
        loadavg_end=load1,
        connected=len(ok),
        first_plot_max_s=max(
            (p.first_plot_s for p in ok if p.first_plot_s is not None), default=None
        )
        if len(ok) == len(per)
        else None,
        first_plot_median_s=_median([p.first_plot_s for p in ok if p.first_plot_s is not None]),
        edits_sent=sum(p.edits_sent for p in per),
        edits_answered=sum(p.edits_answered for p in per),
        shown_exactly=sum(p.shown_exactly for p in per),
        never_answered=sum(p.never_answered for p in per),
        stale_frames=sum(p.stale for p in per),
        repeat_frames=sum(p.repeats for p in per),
        unmatched_frames=sum(p.unmatched for p in per),
        decode_errors=sum(p.decode_errors for p in per),
        last_value_failed=tuple(p.index for p in live if edits and not p.last_ok),
        latency_p50_ms=_pct(lat, 50),
        latency_p95_ms=_pct(lat, 95),
        latency_p99_ms=_pct(lat, 99),
        latency_max_ms=max(lat) if lat else None,
        updates_per_s_min=min((p.updates_per_s for p in live), default=None) if edits else None,
        updates_per_s_median=_median([p.updates_per_s for p in live]) if edits else None,
        animation_fps_min=min(fps) if fps else None,
        animation_fps_median=_median(fps),
        pushes=pushes,
        bytes_per_push_median=_median(sizes),
        bytes_per_push_p95=_pct(sizes, 95),
        bytes_per_s_total=total_bytes / window if window > 0 else 0.0,
        server_cpu_cores=cpu[0] / cpu[1] if cpu else None,
        server_cpu_ms_per_push=1e3 * cpu[0] / pushes if cpu and pushes else None,
        server_cpu_ms_per_push_by_thread=_by_thread(raw.get("thread_cpu"), cpu, pushes),
        steal_pct=100.0 * raw["steal"] if raw.get("steal") is not None else None,
        rss_idle_mb=mb(rss["rss_idle"]),
        rss_start_mb=mb(rss["rss_start"]),
        warmed=tuple(raw["warmed"]) if raw.get("warmed") else None,
        rss_connected_mb=mb(rss["rss_connected"]),
        rss_after_mb=mb(rss["rss_after"]),
        rss_per_student_mb=per_student,
        rss_after_over_start_pct=after_pct,
        server_log=log_path,
        server_errors=tuple(errors) if errors is not None else None,
        server_exit_code=exit_code,
        client_cpu_share=float(raw.get("client_cpu_share", 0.0)),
        client_lag_connect_max_ms=_max_ms(raw.get("lag", {}).get("connect")),
        client_lag_window_p99_ms=_pct([1e3 * x for x in raw.get("lag", {}).get("window", [])], 99),
        send_lag_p95_ms=_pct(lags, 95),
        backends=dict(Counter(p.backend for p in per if p.backend)),
        split=tuple(raw.get("split", ())),
        errors=tuple(f"student {p.index}: {p.error}" for p in per if p.error),
        per_student=per,
    )


# -- report --------------------------------------------------------------------------------


THREAD_GROUPS = {
    "rl-compute": "compute",
    "rl-viser-loop": "event loop",
    "rl-arm-ticker": "arm ticker",
}
"""Kernel thread group (:func:`robolab.tools.procstat.thread_cpu`) -> its name in the report.
The keys are :func:`robolab.app.threadname.native_name` of the compute pool's and the arm
ticker's thread names and ``threadname.EVENT_LOOP``, written out: importing the app would
load a whole studio into the load test's client (tests/app/test_app_threadname.py checks
that they agree)."""


def _by_thread(
    threads: dict[str, float] | None, cpu: tuple[float, float] | None, pushes: int
) -> tuple[tuple[str, float], ...]:
    """(group, CPU per pushed frame [ms]) of the named thread groups and ``other`` (the
    process tree's CPU less theirs), largest first; () without the figures."""
    if not threads or not cpu or not pushes:
        return ()
    named = {THREAD_GROUPS[k]: max(v, 0.0) for k, v in threads.items() if k in THREAD_GROUPS}
    named["other"] = max(cpu[0] - sum(named.values()), 0.0)
    rows = sorted(named.items(), key=lambda kv: -kv[1])
    return tuple((k, 1e3 * v / pushes) for k, v in rows)


def _f(x: float | None, fmt: str = ".1f", unit: str = "") -> str:
    return "–" if x is None else f"{x:{fmt}}{unit}"


def format_report(fig: Figures, verdicts: list[Verdict]) -> str:
    """The readable table."""
    mode = "all at once (--burst)" if fig.burst else "50 ms apart"
    if fig.edits:
        doing = f"{fig.input_description}, {fig.rate:g} edits/s each for {fig.seconds:g} s"
    else:
        doing = f"{fig.input_description}, for {fig.seconds:g} s"
    lines = [
        f"robolab loadtest: {fig.students} students ({mode}) at {fig.url}",
        f"  each: {doing}",
        f"  load average at start: {fig.loadavg_start}",
        "",
    ]
    rows: list[tuple[str, str]] = [
        ("students with a first plot", f"{fig.connected} of {fig.students}"),
        (
            "first plot after connecting",
            f"median {_f(fig.first_plot_median_s, '.2f', ' s')}, "
            f"slowest {_f(fig.first_plot_max_s, '.2f', ' s')}",
        ),
    ]
    if fig.edits:
        rows += [
            (
                "latency edit -> plot showing it",
                f"p50 {_f(fig.latency_p50_ms, '.1f')} / p95 {_f(fig.latency_p95_ms, '.1f')} / "
                f"p99 {_f(fig.latency_p99_ms, '.1f')} / max {_f(fig.latency_max_ms, '.1f')} ms",
            ),
            (
                "plot updates/s per student",
                f"min {_f(fig.updates_per_s_min, '.1f')}, median "
                f"{_f(fig.updates_per_s_median, '.1f')} (new values shown)",
            ),
            (
                "edits",
                f"{fig.edits_sent} sent, {fig.edits_answered} answered ({fig.shown_exactly} "
                f"shown exactly, the rest overtaken), {fig.never_answered} never answered",
            ),
            (
                "frames",
                f"{fig.stale_frames} stale, {fig.repeat_frames} repeats, "
                f"{fig.unmatched_frames} unmatched, {fig.decode_errors} undecodable",
            ),
            (
                "last plot shows last value",
                "every student"
                if not fig.last_value_failed
                else f"NOT for students {', '.join(map(str, fig.last_value_failed))}",
            ),
        ]
    else:
        rows.append(
            (
                "animation frames/s per arm",
                f"min {_f(fig.animation_fps_min, '.1f')}, median "
                f"{_f(fig.animation_fps_median, '.1f')}",
            )
        )
    rows += [
        (
            "bytes per push",
            f"median {_f(None if fig.bytes_per_push_median is None else fig.bytes_per_push_median / 1000, '.1f', ' KB')}"  # noqa: E501
            f", p95 {_f(None if fig.bytes_per_push_p95 is None else fig.bytes_per_push_p95 / 1000, '.1f', ' KB')}"  # noqa: E501
            f" ({fig.pushes} pushes)",
        ),
        ("received, all students", f"{fig.bytes_per_s_total / 1e6:.2f} MB/s"),
    ]
    if fig.server_pid is not None:
        rows += [
            (
                "server CPU",
                f"{_f(fig.server_cpu_cores, '.2f')} cores, "
                f"{_f(fig.server_cpu_ms_per_push, '.2f', ' ms')} per pushed frame"
                + (
                    f" = {fig.cpu_per_push_over_reference:.2f}x one frame alone"
                    if fig.cpu_per_push_over_reference is not None
                    else ""
                )
                + (
                    f" ({fig.server_cpu_ms_per_push / fig.reference_paced_ms:.2f}x one at a "
                    "student's pace)"
                    if fig.server_cpu_ms_per_push is not None and fig.reference_paced_ms
                    else ""
                ),
            ),
            (
                "server CPU by thread",
                ", ".join(f"{k} {v:.2f}" for k, v in fig.server_cpu_ms_per_push_by_thread)
                + " ms per pushed frame"
                if fig.server_cpu_ms_per_push_by_thread
                else "not measured",
            ),
            (
                "server memory (RSS)",
                f"idle {_f(fig.rss_idle_mb)} / start {_f(fig.rss_start_mb)} / connected "
                f"{_f(fig.rss_connected_mb)} / after {_f(fig.rss_after_mb)} MB; "
                f"{_f(fig.rss_per_student_mb, '.2f')} MB per student, after-start "
                f"{_f(fig.rss_after_over_start_pct, '+.1f', ' %')}"
                + (
                    f" (start: after warming {fig.warmed[0]} of {fig.warmed[1]} studio processes)"
                    if fig.warmed
                    else ""
                ),
            ),
        ]
    else:
        rows.append(("server CPU and memory", "not measured (attached without --server-pid)"))
    if fig.server_errors is not None:
        rows.append(("server log errors", f"{len(fig.server_errors)} lines ({fig.server_log})"))
    if fig.reference_frame_ms is not None:
        paced = ""
        if fig.reference_paced_ms is not None and fig.rate > 0:
            paced = (
                f", {fig.reference_paced_ms:.2f} ms one every {1e3 / fig.rate:.0f} ms "
                "(one student's pace)"
            )
        rows.append(
            (
                "this machine (baseline)",
                f"one overshoot frame alone {fig.reference_frame_ms:.2f} ms CPU back to back"
                f"{paced} (measured before the class, studio idle)",
            )
        )
    if len(fig.split) > 1:
        rows.append(("students per studio process", " / ".join(str(n) for n in fig.split)))
    if fig.backends:
        rows.append(
            (
                "students per backend",
                ", ".join(f"{k}: {v}" for k, v in sorted(fig.backends.items())),
            )
        )
    rows.append(
        (
            "load test client",
            f"{100 * fig.client_cpu_share:.0f} % of a core; edits sent late by p95 "
            f"{_f(fig.send_lag_p95_ms, '.1f', ' ms')}; event loop late by max "
            f"{_f(fig.client_lag_connect_max_ms, '.0f', ' ms')} while connecting, p99 "
            f"{_f(fig.client_lag_window_p99_ms, '.1f', ' ms')} in the window",
        )
    )
    if fig.steal_pct is not None:
        rows.append(
            (
                "CPU stolen by the hypervisor",
                f"{fig.steal_pct:.1f} % of this machine's CPU time in the window (other "
                "virtual machines ran instead)",
            )
        )
    width = max(len(k) for k, _ in rows)
    lines += [f"  {k:<{width}}  {v}" for k, v in rows]
    if fig.server_errors:
        lines += ["", "  first server log errors:"] + [f"    {e}" for e in fig.server_errors[:5]]
    if fig.errors:
        lines += ["", "  students that dropped out:"] + [f"    {e}" for e in fig.errors[:5]]
    late = fig.client_lag_window_p99_ms
    if fig.client_cpu_share > 0.85 or (late is not None and late > 10.0):
        lines += [
            "",
            "  warning: the load test itself was busy (or starved of CPU): its timings may be "
            "late by the event-loop lateness above",
        ]
    if fig.steal_pct is not None and fig.steal_pct > STEAL_WARN_PCT:
        lines += [
            "",
            f"  warning: the hypervisor gave {fig.steal_pct:.0f} % of this machine's CPU time to "
            "other virtual machines during the window: the studio ran on less than its cores "
            "(compare runs of similar steal, or a machine of your own)",
        ]
    lines += ["", f"  load average at end:   {fig.loadavg_end}", "", "budgets:"]
    for v in verdicts:
        mark = "ok  " if v.ok and v.applies else ("MISS" if v.applies else "  - ")
        lines.append(f"  {mark} {v.message}")
    return "\n".join(lines)


# -- command line --------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``robolab loadtest``."""
    parser.description = (
        "Simulate a class of students against a studio at the websocket level (no browsers) "
        "and measure what they feel: latency from an edit to the plot showing it, plot "
        "updates per second, bytes per push, server CPU and memory. Starts its own studio "
        "on a free loopback port unless --url is given."
    )
    parser.add_argument("--clients", type=int, default=30, help="students (default 30)")
    parser.add_argument(
        "--input",
        default="overshoot",
        choices=INPUTS,
        help="what every student drags: overshoot (the spec slider 'Overshoot M_p [%%]', "
        "default), Kp (gains switched to manual, then the K_p box), a motor constant (its "
        "text box, e.g. R), arm_target (the first joint target of a multi-joint robot) or "
        "arm_play (press the arm's Play and count animation frames)",
    )
    parser.add_argument(
        "--rate", type=float, default=20.0, help="edits per second per student (default 20)"
    )
    parser.add_argument(
        "--seconds", type=float, default=15.0, help="length of the measuring window (default 15)"
    )
    parser.add_argument(
        "--burst", action="store_true", help="connect everyone at once (default: 50 ms apart)"
    )
    parser.add_argument(
        "--robot",
        default=None,
        help="robot of the studio started (default: the studio's; planar_2r for arm inputs)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="passed to robolab serve --workers (only when given)",
    )
    parser.add_argument(
        "--url", default=None, help="attach to this running studio instead of starting one"
    )
    parser.add_argument(
        "--server-pid",
        type=int,
        default=None,
        help="with --url: the studio's process id, to measure its CPU and memory",
    )
    parser.add_argument(
        "--log",
        default=None,
        help="where the started studio's output goes (default: a temporary file, printed)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        help="seconds a student waits to connect and to see its first plot (default 60)",
    )
    parser.add_argument(
        "--drain",
        type=float,
        default=10.0,
        help="seconds to wait for the answers to the last edits (default 10)",
    )
    parser.add_argument(
        "--no-warmup",
        dest="warmup",
        action="store_false",
        help="skip the warm-up students (one in each studio process, doing what the class "
        "will do before its window) whose visits set the memory baseline",
    )
    parser.add_argument(
        "--no-reference",
        dest="reference",
        action="store_false",
        help="skip the baseline (one frame computed alone on this machine, ~10 s, before the "
        "class; only measured for a studio started here)",
    )
    parser.add_argument("--check", action="store_true", help="exit 1 when a budget is missed")
    parser.add_argument("--json", default=None, metavar="FILE", help="write every figure here")
    parser.add_argument(
        "--soak",
        nargs=argparse.REMAINDER,
        default=None,
        metavar="SOAK_OPTION",
        help="run the soak test (robolab.tools.soak) instead, with the options that follow "
        "(robolab loadtest --soak --help lists them)",
    )


def _soak(args: argparse.Namespace) -> int:
    try:
        mod = importlib.import_module("robolab.tools.soak")
    except ModuleNotFoundError as exc:
        if exc.name not in ("robolab.tools.soak", None):
            raise
        print(
            "robolab loadtest --soak: the soak test (robolab.tools.soak) is not installed "
            "in this version of robolab",
            file=sys.stderr,
        )
        return 2
    if hasattr(mod, "add_arguments"):  # the soak has options of its own: those after --soak
        parser = argparse.ArgumentParser(prog="robolab loadtest --soak")
        mod.add_arguments(parser)
        return int(mod.run(parser.parse_args(args.soak)) or 0)
    return int(mod.run(args) or 0)


def _validate(args: argparse.Namespace) -> str:
    if args.clients < 1:
        return f"--clients must be at least 1 (got {args.clients})"
    if not (args.rate > 0 and math.isfinite(args.rate)):
        return f"--rate must be a positive number of edits per second (got {args.rate:g})"
    if not (args.seconds > 0 and math.isfinite(args.seconds)):
        return f"--seconds must be a positive number (got {args.seconds:g})"
    if args.server_pid is not None and args.url is None:
        return "--server-pid needs --url (the started studio is measured anyway)"
    if args.url is not None and (args.robot or args.workers is not None):
        return "--robot and --workers apply to the studio started here, not to --url"
    return ""


def run_coroutine(coro: Coroutine[Any, Any, T]) -> T:
    """``asyncio.run(coro)``, also from a thread whose event loop is already running.

    Why: a caller may hold a running loop in this thread (a notebook, or Playwright's sync API,
    which keeps its loop marked running between calls, as the browser tests' session-wide
    Chromium does), and ``asyncio.run`` refuses to nest. Then the coroutine gets a fresh loop
    on a thread of its own and this thread waits for it.
    """
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        return asyncio.run(coro)
    result: list[T] = []
    error: list[BaseException] = []

    def target() -> None:
        try:
            result.append(asyncio.run(coro))
        except BaseException as exc:  # handed back to the caller's thread below
            error.append(exc)

    thread = threading.Thread(target=target, name="robolab-loadtest-loop")
    thread.start()
    thread.join()
    if error:
        raise error[0]
    return result[0]


def reference_frame_ms(rate: float, timeout: float = 300.0) -> tuple[float, float]:
    """CPU of one frame computed alone on this machine [ms], (back to back, ``1/rate`` s
    apart): ``python -m robolab.tools.bench_studio --frame-only --gap 1/rate`` in a process
    of its own (the load test's client keeps no studio in its own memory)."""
    cmd = [
        sys.executable, "-m", "robolab.tools.bench_studio", "--frame-only", "--repeat", "40",
        "--gap", repr(1.0 / rate),
    ]  # fmt: skip
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=True)
        doc = json.loads(done.stdout.strip().splitlines()[-1])
        return float(doc["cpu_ms"]), float(doc["paced_cpu_ms"])
    except (subprocess.SubprocessError, OSError, ValueError, KeyError, IndexError) as exc:
        raise LoadTestError(f"the baseline frame (bench_studio --frame-only): {exc}") from exc


def _execute(args: argparse.Namespace) -> tuple[Figures | None, list[str] | None]:
    """Start (or attach to) the studio and measure; (figures, the studio's command line), or
    (None, None) after printing why it could not run."""
    if args.input.startswith("arm_") and args.url is None and not args.robot:
        args.robot = "planar_2r"
    load0 = loadavg()
    studio: StudioProcess | None = None
    if args.url is None:
        if args.log:
            log_path = Path(args.log)
        else:
            log_path = Path(tempfile.mkdtemp(prefix="robolab-loadtest-")) / "serve.log"
        studio = StudioProcess(log_path, args.robot, args.workers)
    old_interval = sys.getswitchinterval()
    reference: tuple[float, float] | None = None
    failure = ""
    raw: dict[str, Any] = {}
    try:
        if studio is not None:
            studio.start(max(args.timeout, 120.0))
            url, pid = studio.url, studio.pid
        else:
            url, pid = args.url, args.server_pid
        if studio is not None and args.reference:
            reference = reference_frame_ms(args.rate)
        # Timestamps are taken on the event loop's thread: keep other threads' slices short.
        sys.setswitchinterval(0.001)
        raw = run_coroutine(_measure(args, url, pid))
    except LoadTestError as exc:
        failure = str(exc)
    finally:
        sys.setswitchinterval(old_interval)
        exit_code = studio.stop() if studio is not None else None
    errors = log_errors(studio.log_path) if studio is not None else None
    if failure:
        print(f"robolab loadtest: {failure}", file=sys.stderr)
        if studio is not None and errors:
            print(f"the studio's log {studio.log_path} says:", file=sys.stderr)
            for line in errors[:5]:
                print(f"  {line}", file=sys.stderr)
        return None, None
    fig = _figures(
        args,
        raw,
        url,
        pid,
        load0,
        loadavg(),
        str(studio.log_path) if studio is not None else "",
        errors,
        exit_code,
    )
    if reference is not None:
        fig = dataclasses.replace(
            fig, reference_frame_ms=reference[0], reference_paced_ms=reference[1]
        )
    return fig, studio.command if studio is not None else None


def run(args: argparse.Namespace) -> int:
    """Run the load test; 0, 1 with --check when a budget is missed, 2 when it cannot run."""
    if getattr(args, "soak", None) is not None:
        return _soak(args)
    problem = _validate(args)
    if problem:
        print(f"robolab loadtest: {problem}", file=sys.stderr)
        return 2
    fig, server_command = _execute(args)
    if fig is None:
        return 2
    verdicts = check_budgets(fig)
    print(format_report(fig, verdicts))
    if args.json:
        doc = {
            "figures": dataclasses.asdict(fig),
            "cpu_per_push_over_reference": fig.cpu_per_push_over_reference,
            "budgets": [dataclasses.asdict(v) for v in verdicts],
            "command": sys.argv,
            "server_command": server_command,
        }
        Path(args.json).write_text(json.dumps(doc, indent=2, default=str) + "\n")
    missed = [v for v in verdicts if v.applies and not v.ok]
    if args.check and missed:
        print(f"robolab loadtest --check: {len(missed)} budget(s) missed", file=sys.stderr)
        for v in missed:
            print(f"  {v.message}", file=sys.stderr)
        return 1
    return 0
