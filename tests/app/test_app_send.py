"""What robolab puts on viser's wire itself (``robolab.app.send``) and how tab callbacks run."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import msgspec
import numpy as np
import pytest
from viser._messages import GuiUpdateMessage

from robolab.app import callbacks
from robolab.app.model import DEFAULTS, compute_single
from robolab.app.panes.plots import _STEP
from robolab.app.send import packed
from robolab.app.wire import chart


def _wire_bytes(data: tuple) -> tuple[bytes, list[bytes]]:
    buffers: list = []
    message = GuiUpdateMessage("u", {"data": data})
    body = msgspec.msgpack.encode(message.as_serializable_dict(buffers))
    return body, [bytes(b) for b in buffers]


def test_packed_chart_data_is_the_same_bytes_on_the_wire() -> None:
    """The step chart with its list series pre-packed serialises to exactly the same bytes."""
    frame = compute_single(DEFAULTS, lean=True)
    assert frame.step is not None
    data = chart(frame.step.data, **_STEP)
    assert any(isinstance(s, list) for s in data) and any(isinstance(s, np.ndarray) for s in data)
    assert _wire_bytes(packed(data)) == _wire_bytes(data)


def test_packed_keeps_nan_gaps_and_arrays() -> None:
    """NaN gaps in marker lists and float32 arrays come through packing unchanged."""
    data = (np.arange(3, dtype=np.float32), [float("nan"), 2.0, float("nan")], [1.0, 1.0, 1.0])
    out = packed(data)
    assert out[0] is data[0]
    assert all(isinstance(s, msgspec.Raw) for s in out[1:])
    assert _wire_bytes(out) == _wire_bytes(data)


def test_inline_callback_runs_at_once_on_the_calling_thread() -> None:
    """A callback marked inline runs inside submit, on the thread that submits it."""
    pool = ThreadPoolExecutor(max_workers=1)
    try:
        ex = callbacks.InlineCallbacks(pool)
        seen: list[threading.Thread] = []
        fut = ex.submit(callbacks.inline(lambda x: seen.append(threading.current_thread()) or x), 7)
        assert fut.done() and fut.result() == 7
        assert seen == [threading.current_thread()]
    finally:
        pool.shutdown()


def test_unmarked_callback_goes_to_the_pool() -> None:
    """A callback that is not marked inline runs on the wrapped pool's thread."""
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="viser-pool")
    try:
        ex = callbacks.InlineCallbacks(pool)
        name = ex.submit(lambda: threading.current_thread().name).result(timeout=30)
        assert name.startswith("viser-pool")
    finally:
        pool.shutdown()


def test_inline_callback_error_is_kept_in_its_future() -> None:
    """An exception of an inline callback is in the future viser reports from, not raised."""
    ex = callbacks.InlineCallbacks(ThreadPoolExecutor(max_workers=1))

    def boom() -> None:
        raise RuntimeError("bug in a handler")

    fut = ex.submit(callbacks.inline(boom))
    with pytest.raises(RuntimeError, match="bug in a handler"):
        fut.result()
    ex.pool.shutdown()


def test_install_wraps_once_and_refuses_a_gui_without_an_executor() -> None:
    """install() wraps a GUI's executor once; an object without one is left alone."""

    class Gui:
        _thread_executor = ThreadPoolExecutor(max_workers=1)

    gui = Gui()
    assert callbacks.install(gui) and callbacks.install(gui)
    assert isinstance(gui._thread_executor, callbacks.InlineCallbacks)
    assert not isinstance(gui._thread_executor.pool, callbacks.InlineCallbacks)
    assert not callbacks.install(object())
    gui._thread_executor.pool.shutdown()


def test_set_wxyz_sends_what_the_setter_sends() -> None:
    """set_wxyz leaves the node and the queued message as viser's wxyz setter does."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        a = server.scene.add_frame("/a")
        b = server.scene.add_frame("/b")
        sent: list = []
        real = server.scene._queue_scene_message
        server.scene._queue_scene_message = lambda m: (sent.append(m), real(m))  # type: ignore[method-assign]
        q = (0.5, 0.5, -0.5, 0.5)
        a.wxyz = q
        from robolab.app.send import set_wxyz

        set_wxyz(b, np.array(q))
        assert np.array_equal(a.wxyz, b.wxyz)
        assert [type(m).__name__ for m in sent] == ["SetOrientationMessage"] * 2
        assert sent[0].wxyz == sent[1].wxyz == q and sent[1].name == "/b"
        with pytest.raises(ValueError, match="Expected vector of length 4, but got 3"):
            set_wxyz(b, (1.0, 0.0, 0.0))
    finally:
        server.stop()


def test_local_only_drops_the_echo_of_a_tab_input_and_keeps_a_shared_one() -> None:
    """A tab's own slider edit reaches its callback without viser queueing an echo for it;
    a slider of the shared server GUI keeps its echo to the other tabs."""
    import contextlib
    import io
    import time

    import viser

    from robolab.tools.hostile import ProtocolClient

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    client = ProtocolClient(f"http://127.0.0.1:{server.get_port()}")
    try:
        deadline = time.monotonic() + 60
        while not server.get_clients():
            assert time.monotonic() < deadline, "the tab never connected"
            time.sleep(0.02)
        tab = next(iter(server.get_clients().values()))
        echoes: list = []
        real = tab._websock_connection.queue_message

        def spy(message: object) -> None:
            if getattr(message, "excluded_self_client", None) is not None:
                echoes.append(message)
            real(message)

        tab._websock_connection.queue_message = spy  # type: ignore[method-assign]
        shared = server.gui.add_slider("shared", 0.0, 10.0, 0.1, 1.0)
        before = tab.gui.add_slider("before", 0.0, 10.0, 0.1, 1.0)
        after = tab.gui.add_slider("after", 0.0, 10.0, 0.1, 1.0)
        assert callbacks.local_only(after)
        assert not callbacks.local_only(shared)
        assert shared._impl.sync_cb is not None
        seen: list[str] = []
        done = threading.Event()
        for h in (before, after):
            h.on_update(lambda e: (seen.append(e.target.label), done.set()))
        for h in (before, after):
            done.clear()
            client.edit(h._impl.uuid, 2.5)
            assert done.wait(30), f"the edit of {h.label!r} never reached its callback"
        assert seen == ["before", "after"]
        assert before.value == after.value == 2.5
        assert [m.uuid for m in echoes] == [before._impl.uuid]
    finally:
        client.close()
        server.stop()
