"""A departed class's memory: cycles collected after the last close, startup warmed and frozen."""

from __future__ import annotations

import gc
import json
import subprocess
import sys
import weakref
from collections.abc import Callable, Iterator

import pytest

from robolab.app import heap


class _Node:
    """A participant in a reference cycle (a session and its callbacks, in miniature)."""

    def __init__(self) -> None:
        self.other: _Node | None = None


def _cycle() -> weakref.ref[_Node]:
    a, b = _Node(), _Node()
    a.other, b.other = b, a
    return weakref.ref(a)


@pytest.fixture
def no_automatic_gc() -> Iterator[None]:
    """The automatic collector off, so only an explicit collection can free a cycle."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


@pytest.mark.usefixtures("no_automatic_gc")
def test_a_burst_of_closes_frees_the_sessions_cycles(wait_until: Callable[..., bool]) -> None:
    """After trim_soon(), an unreachable cycle that only the cyclic collector frees is gone."""
    ref = _cycle()
    assert ref() is not None  # nothing has collected it yet
    before, found = heap.trims(), heap.collected()
    for _ in range(5):
        heap.trim_soon(0.05)
    assert wait_until(lambda: heap.trims() > before, timeout=60)
    assert ref() is None
    assert heap.collected() >= found + 2


@pytest.mark.usefixtures("no_automatic_gc")
def test_release_after_freeze_still_frees_new_cycles() -> None:
    """Objects frozen at startup are skipped; a cycle made after the freeze is still freed."""
    kept = _cycle()
    strong = kept()  # alive at the freeze (the studio's own objects)
    try:
        frozen = heap.freeze_startup()
        assert frozen == gc.get_freeze_count() > 0
        ref = _cycle()
        assert heap.release_now() >= 2
        assert ref() is None
        assert kept() is strong
    finally:
        gc.unfreeze()


def test_a_studio_is_warm_before_its_port_opens() -> None:
    """A new Studio has imported the 3D view's libraries and loaded the robot's meshes."""
    code = (
        "import json, sys\n"
        "from robolab.app.server import Studio\n"
        "cold = 'trimesh' in sys.modules\n"
        "s = Studio(host='127.0.0.1', port=0)\n"
        "try:\n"
        "    print(json.dumps({'cold': cold, 'trimesh': 'trimesh' in sys.modules,\n"
        "        'urdf_view': 'viser.extras._urdf' in sys.modules,\n"
        "        'meshes': 'urdf' in vars(s.robot), 'sessions': len(s.sessions)}))\n"
        "finally:\n"
        "    s.stop()\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    assert seen == {
        "cold": False,
        "trimesh": True,
        "urdf_view": True,
        "meshes": True,
        "sessions": 0,
    }


@pytest.mark.usefixtures("no_automatic_gc")
def test_sessions_of_closed_tabs_are_freed(wait_until: Callable[..., bool]) -> None:
    """Three tabs come and go: the release the studio schedules frees all three sessions."""
    from robolab.app import Studio
    from robolab.tools.bench_arm_studio import HeadlessClient

    studio = Studio(host="127.0.0.1", port=0)
    try:
        clients = [HeadlessClient(studio.url) for _ in range(3)]
        sessions = studio.wait_sessions(3, 120)
        assert len(sessions) == 3 and all(s.wait_settled(120) for s in sessions)
        refs = [weakref.ref(s) for s in sessions]
        del sessions
        before = heap.trims()
        for c in clients:
            c.close()
        assert studio.wait_no_sessions(60)
        assert wait_until(lambda: heap.trims() > before, timeout=60)

        def freed() -> bool:
            if not any(r() is not None for r in refs):
                return True
            # A callback still finishing on viser's thread pool may hold a session past the
            # first release: ask for another one and look again.
            heap.trim_soon(0.05)
            return False

        assert wait_until(freed, timeout=30)
    finally:
        studio.stop()
