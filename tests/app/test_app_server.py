"""``Studio``'s session bookkeeping as tests and tools use it."""

from __future__ import annotations

from typing import Any

from robolab.app import Studio
from robolab.app.send import _LoopSafeEvent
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
            assert isinstance(own.message_event, _LoopSafeEvent)
            shared = studio.server._websock_server._broadcast_buffer
            assert shared.window_duration_sec == 1.0 / 60.0
        finally:
            tab.close()
    finally:
        studio.stop()


def test_a_zero_window_wait_takes_one_bare_turn_of_the_loop() -> None:
    """viser's buffers see an asyncio whose zero-timeout wait gives the loop one turn (callbacks
    already due run, nothing is scheduled for later) and reports the futures as they are; a
    wait with a window still waits for it; the rest is asyncio."""
    import asyncio

    from viser.infra import _async_message_buffer as amb

    from robolab.app.send import _skip_zero_waits

    assert _skip_zero_waits() and _skip_zero_waits()  # in place, once
    shim = amb.asyncio
    assert shim is not asyncio and shim.Event is asyncio.Event
    assert shim.CancelledError is asyncio.CancelledError

    async def main() -> tuple[list[str], int, Any, Any]:
        turns: list[str] = []
        loop = asyncio.get_running_loop()
        pending_fut, done_fut = loop.create_future(), loop.create_future()
        done_fut.set_result(None)
        loop.call_soon(turns.append, "turn")
        timers = len(loop._scheduled)  # type: ignore[attr-defined]
        zero = await shim.wait([pending_fut, done_fut], timeout=0.0)
        timers_after = len(loop._scheduled) - timers  # type: ignore[attr-defined]
        after_zero = list(turns)
        t0 = loop.time()
        windowed = await shim.wait([pending_fut], timeout=0.05)
        waited = loop.time() - t0
        pending_fut.cancel()
        return after_zero, timers_after, zero, (windowed, waited)

    after_zero, timers, (done, pending), ((w_done, w_pending), waited) = asyncio.run(main())
    assert after_zero == ["turn"]  # the loop had its turn: other tabs' work runs in between
    assert timers == 0  # and no timer was made for it
    assert len(done) == 1 and len(pending) == 1 and next(iter(done)).done()
    assert w_done == set() and len(w_pending) == 1 and waited >= 0.04


def test_a_set_from_another_thread_is_not_lost() -> None:
    """A waiter that found the flag clear just before another thread raised it is woken by the
    loop's set that follows (viser's push); asyncio's own Event loses that wake-up. A set from
    another thread wakes no one by itself."""
    import asyncio
    import threading

    async def race(event_type: Any) -> bool:
        loop = asyncio.get_running_loop()
        ev = _LoopSafeEvent(loop) if event_type is _LoopSafeEvent else asyncio.Event()
        t = threading.Thread(target=ev.set)  # the pushing thread's direct set ...
        t.start()
        t.join()
        waiter = loop.create_future()  # ... landed after this waiter found the flag clear
        ev._waiters.append(waiter)
        loop.call_soon_threadsafe(ev.set)  # the set viser schedules on the loop
        try:
            await asyncio.wait_for(asyncio.shield(waiter), 2.0)
            return True
        except TimeoutError:
            return False

    async def quiet() -> bool:
        loop = asyncio.get_running_loop()
        ev = _LoopSafeEvent(loop)
        waiter = loop.create_future()
        ev._waiters.append(waiter)
        t = threading.Thread(target=ev.set)
        t.start()
        t.join()
        await asyncio.sleep(0)
        return not waiter.done() and ev.is_set()

    assert asyncio.run(race(_LoopSafeEvent))
    assert not asyncio.run(race(asyncio.Event))  # the lost wake-up this class prevents
    assert asyncio.run(quiet())
