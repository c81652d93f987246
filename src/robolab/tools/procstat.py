"""What a server process tree costs, read from Linux's /proc: CPU time, resident memory, load.

A studio may be one process or several (``robolab serve --workers N``), so every figure is
summed over the process and all its descendants, found by walking the parent ids of
/proc/*/stat. Nothing here needs privileges beyond reading /proc of one's own processes.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "CpuTimes",
    "TreeSample",
    "connections_by_process",
    "connections_per_pid",
    "cpu_times",
    "descendants",
    "loadavg",
    "sample_tree",
    "steal_share",
    "thread_cpu",
]

_PROC = Path("/proc")
_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


@dataclass(frozen=True)
class TreeSample:
    """One reading of a process tree."""

    pids: tuple[int, ...]
    """The root pid and every live descendant, root first."""
    cpu_s: float
    """utime + stime of those processes, summed [s] (a process that exited is not counted)."""
    rss_bytes: int
    """Resident set size (VmRSS), summed [bytes]."""


def _stat(path: Path) -> tuple[str, list[str]] | None:
    """(command name, the fields after it) of a process's or thread's ``stat`` file; None
    when it is gone."""
    try:
        text = path.read_text()
    except OSError:
        return None
    # The command name (field 2) is in parentheses and may hold spaces and parentheses:
    # it ends at the last ")", and the other fields are split after it.
    close = text.rfind(")")
    return text[text.find("(") + 1 : close], text[close + 2 :].split()


def _stat_fields(pid: int) -> list[str] | None:
    stat = _stat(_PROC / str(pid) / "stat")
    return stat[1] if stat is not None else None


def _cpu_ticks(fields: list[str]) -> int:
    # After the ")" split, utime and stime (fields 14, 15 of stat) are at 11 and 12.
    return int(fields[11]) + int(fields[12])


def descendants(root: int) -> list[int]:
    """``root`` and every process whose parent chain reaches it (root first)."""
    children: dict[int, list[int]] = {}
    for entry in _PROC.iterdir():
        if not entry.name.isdigit():
            continue
        fields = _stat_fields(int(entry.name))
        if fields is None:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry.name))  # field 4: ppid
    out: list[int] = []
    todo = [root]
    while todo:
        pid = todo.pop()
        if pid in out:
            continue
        out.append(pid)
        todo.extend(children.get(pid, ()))
    return out


def _rss(pid: int) -> int:
    try:
        for line in (_PROC / str(pid) / "status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def sample_tree(root: int) -> TreeSample | None:
    """CPU and memory of ``root`` and its descendants now; None when ``root`` is gone."""
    if _stat_fields(root) is None:
        return None
    pids = descendants(root)
    cpu = 0
    rss = 0
    live: list[int] = []
    for pid in pids:
        fields = _stat_fields(pid)
        if fields is None:
            continue
        live.append(pid)
        cpu += _cpu_ticks(fields)
        rss += _rss(pid)
    return TreeSample(pids=tuple(live), cpu_s=cpu / _TICKS, rss_bytes=rss)


def thread_cpu(pids: Iterable[int]) -> dict[str, float]:
    """CPU seconds (utime + stime) of the threads of processes ``pids`` (e.g. a
    :class:`TreeSample`'s) by thread group: the kernel's thread name (``comm``, what
    :mod:`robolab.app.threadname` sets) without a trailing "-N", so ``rl-compute-0`` and
    ``rl-compute-1`` add up as ``rl-compute``. Threads that have exited are not counted
    (their time is in the process's total only)."""
    out: dict[str, float] = {}
    for pid in pids:
        try:
            tasks = list((_PROC / str(pid) / "task").iterdir())
        except OSError:
            continue
        for task in tasks:
            stat = _stat(task / "stat")
            if stat is None:
                continue
            name, fields = stat
            group = re.sub(r"-\d+$", "", name) or name
            out[group] = out.get(group, 0.0) + _cpu_ticks(fields) / _TICKS
    return out


@dataclass(frozen=True)
class CpuTimes:
    """The machine's CPU time so far, from the ``cpu`` line of /proc/stat [clock ticks]."""

    total: int
    """Every state of every CPU: user, nice, system, idle, iowait, irq, softirq, steal."""
    steal: int
    """Time a CPU of this virtual machine wanted to run while the hypervisor ran something
    else (another virtual machine); 0 on real hardware."""


def cpu_times(text: str | None = None) -> CpuTimes | None:
    """The machine's :class:`CpuTimes` (``text``: the contents of /proc/stat, for tests), or
    None when /proc/stat cannot be read or has no ``cpu`` line."""
    if text is None:
        try:
            text = (_PROC / "stat").read_text()
        except OSError:
            return None
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "cpu":
            try:
                ticks = [int(x) for x in parts[1:9]]  # guest time is inside user already
            except ValueError:
                return None
            ticks += [0] * (8 - len(ticks))
            return CpuTimes(total=sum(ticks), steal=ticks[7])
    return None


def steal_share(before: CpuTimes | None, after: CpuTimes | None) -> float | None:
    """Share of the machine's CPU time between two readings that the hypervisor gave to
    others (0..1), or None without both readings or without time between them."""
    if before is None or after is None or after.total <= before.total:
        return None
    return max(0, after.steal - before.steal) / (after.total - before.total)


def loadavg() -> str:
    """/proc/loadavg as one line ("1.94 1.72 1.10 5/171 13369"), or "" when unreadable."""
    try:
        return (_PROC / "loadavg").read_text().strip()
    except OSError:
        return ""


def _socket_inodes(pid: int) -> set[str]:
    out: set[str] = set()
    try:
        fds = list((_PROC / str(pid) / "fd").iterdir())
    except OSError:
        return out
    for fd in fds:
        try:
            m = re.fullmatch(r"socket:\[(\d+)\]", os.readlink(fd))
        except OSError:
            continue
        if m:
            out.add(m.group(1))
    return out


def connections_by_process(root: int, port: int) -> list[int]:
    """Established TCP connections on local ``port`` held by each process of ``root``'s
    tree that listens on it (the studio, or each ``--workers`` process), largest first."""
    return sorted(connections_per_pid(root, port).values(), reverse=True)


def connections_per_pid(root: int, port: int) -> dict[int, int]:
    """Established TCP connections on local ``port`` by process id, for each process of
    ``root``'s tree that listens on it."""
    listening: dict[str, str] = {}  # socket inode -> state, for local port ``port``
    for name in ("tcp", "tcp6"):
        try:
            lines = (_PROC / "net" / name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if len(f) > 9 and int(f[1].rsplit(":", 1)[1], 16) == port:
                listening[f[9]] = f[3]  # 0A: LISTEN, 01: ESTABLISHED
    counts: dict[int, int] = {}
    for pid in descendants(root):
        states = [listening[i] for i in _socket_inodes(pid) if i in listening]
        if "0A" in states:
            counts[pid] = states.count("01")
    return counts
