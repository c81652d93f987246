"""``Studio``'s session bookkeeping as tests and tools use it."""

from __future__ import annotations

from robolab.app import Studio
from robolab.tools.hostile import ProtocolClient


def test_wait_new_session_finds_the_new_tab_after_an_old_one_left() -> None:
    """A tab that opens after another closed is found, although the count did not grow."""
    studio = Studio(host="127.0.0.1", port=0)
    try:
        first = ProtocolClient(studio.url)
        old = studio.wait_new_session(set(), timeout=120)
        assert old is not None
        known = set(studio.sessions)
        first.close()
        assert studio.wait_no_sessions(60)
        second = ProtocolClient(studio.url)
        try:
            new = studio.wait_new_session(known, timeout=120)
            assert new is not None and new is not old
            assert list(studio.sessions.values()) == [new]
        finally:
            second.close()
        assert studio.wait_new_session(set(studio.sessions), timeout=0.1) is None
    finally:
        studio.stop()
