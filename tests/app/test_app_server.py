"""``Studio``'s session bookkeeping as tests and tools use it."""

from __future__ import annotations

from typing import Any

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


def test_a_zero_window_wait_returns_without_a_turn_of_the_loop() -> None:
    """viser's buffers see an asyncio whose zero-timeout wait reports the futures as they are
    without yielding to the event loop; a wait with a window still yields; the rest is asyncio."""
    import asyncio

    from viser.infra import _async_message_buffer as amb

    from robolab.app.send import _skip_zero_waits

    assert _skip_zero_waits() and _skip_zero_waits()  # in place, once
    shim = amb.asyncio
    assert shim is not asyncio and shim.Event is asyncio.Event
    assert shim.CancelledError is asyncio.CancelledError

    async def main() -> tuple[list[str], Any, Any, list[str]]:
        turns: list[str] = []
        loop = asyncio.get_running_loop()
        pending_fut, done_fut = loop.create_future(), loop.create_future()
        done_fut.set_result(None)
        loop.call_soon(turns.append, "turn")
        zero = await shim.wait([pending_fut, done_fut], timeout=0.0)
        after_zero = list(turns)
        windowed = await shim.wait([pending_fut], timeout=0.001)
        pending_fut.cancel()
        return after_zero, zero, windowed, turns

    after_zero, (done, pending), (w_done, w_pending), turns = asyncio.run(main())
    assert after_zero == []  # the zero wait did not let the scheduled callback run
    assert len(done) == 1 and len(pending) == 1 and next(iter(done)).done()
    assert w_done == set() and len(w_pending) == 1
    assert turns == ["turn"]  # the windowed wait gave the loop its turn
