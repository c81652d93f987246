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


def test_a_tabs_frames_leave_without_viser_s_window_wait() -> None:
    """A tab's own buffer sends at once; the broadcast buffer shared by all keeps its window."""
    studio = Studio(host="127.0.0.1", port=0)
    try:
        tab = ProtocolClient(studio.url)
        try:
            session = studio.wait_new_session(set(), timeout=120)
            assert session is not None
            own = session.target._websock_connection.get_message_buffer()
            assert own.window_duration_sec == 0.0
            shared = studio.server._websock_server._broadcast_buffer
            assert shared.window_duration_sec == 1.0 / 60.0
        finally:
            tab.close()
    finally:
        studio.stop()
