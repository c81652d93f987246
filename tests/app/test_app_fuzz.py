"""Hostile clients against ``robolab serve`` (issue 10), and the guard that makes it calm.

The protocol-level fuzz (marked slow) runs a real ``robolab serve`` subprocess per studio
(single link and planar_2r arm), sends a few hundred hostile edits over every input kind,
malformed frames and a churn of 100 tabs with :mod:`robolab.tools.hostile`, and fails on
any Traceback or internal-error line in the server's log, on a session that no longer
answers and on RSS growth over 10 % after warm-up. The unit tests check the pieces of
:mod:`robolab.app.guard` in-process.
"""

from __future__ import annotations

import logging
import math
import random
import re
import sys
from collections import Counter
from typing import Any

import pytest
import viser
from viser import _messages as vm

from robolab.app import guard
from robolab.tools import hostile

# -- update_problem: what a GUI update may carry ---------------------------------------------


@pytest.fixture
def widgets(server: viser.ViserServer) -> dict[str, Any]:
    """One widget of every kind robolab uses, on a real viser GUI."""
    g = server.gui
    return {
        "slider": g.add_slider("S", 0.0, 10.0, 0.1, 5.0),
        "number": g.add_number("N", 1.0),
        "dropdown": g.add_dropdown("D", ("a", "b"), initial_value="a"),
        "checkbox": g.add_checkbox("C", False),
        "text": g.add_text("T", "1"),
        "button": g.add_button("B"),
        "vector3": g.add_vector3("V", (0.0, 0.0, 0.0)),
    }


@pytest.mark.parametrize(
    ("kind", "value"),
    [
        ("slider", 3),
        ("slider", 2.5),
        ("number", -1e300),
        ("dropdown", "b"),
        ("checkbox", True),
        ("text", "0.25"),
        ("text", "x" * guard.MAX_TEXT),
        ("button", True),
        ("vector3", [1, 2.5, -3]),
    ],
)
def test_values_of_the_widgets_kind_pass(widgets: dict[str, Any], kind: str, value: Any) -> None:
    """A value of the widget's kind, as the browser sends it, is let through."""
    assert guard.update_problem(widgets[kind], {"value": value}) is None


@pytest.mark.parametrize(
    ("kind", "value", "problem"),
    [
        ("slider", "../../etc/passwd", "slider 'S': value '../../etc/passwd' is not a number"),
        ("slider", math.nan, "slider 'S': value nan is not a finite number"),
        ("slider", math.inf, "slider 'S': value inf is not a finite number"),
        ("slider", True, "slider 'S': value True is not a number"),
        ("slider", None, "slider 'S': value None is not a number"),
        ("number", [1.0], "number 'N': value [1.0] is not a number"),
        ("number", {"a": 1}, "number 'N': value {'a': 1} is not a number"),
        ("dropdown", "c", "dropdown 'D': value 'c' is not an option"),
        ("dropdown", 1, "dropdown 'D': value 1 is not text"),
        ("checkbox", 1, "checkbox 'C': value 1 is not true/false"),
        ("text", None, "text 'T': value None is not text"),
        ("text", "x" * 100_000, "text 'T': text of 100000 characters (at most 2000)"),
        ("button", "x", "button 'B': value 'x' is not true/false"),
        ("vector3", [1, 2], "vector3 'V': value [1, 2] is not 3 numbers"),
        ("vector3", [1, 2, "x"], "vector3 'V': value 'x' is not a number"),
    ],
)
def test_values_of_another_kind_are_refused_with_a_reason(
    widgets: dict[str, Any], kind: str, value: Any, problem: str
) -> None:
    """A value that does not fit the widget is refused, and the reason names widget and value."""
    assert guard.update_problem(widgets[kind], {"value": value}) == problem


def test_updates_other_than_the_value_are_refused(widgets: dict[str, Any]) -> None:
    """Only {"value": v} passes: other properties and non-mappings are refused."""
    s = widgets["slider"]
    assert guard.update_problem(s, {"value": 1.0, "disabled": False}) == (
        "updates 'disabled', 'value' instead of the value"
    )
    assert guard.update_problem(s, {}) == "updates nothing instead of the value"
    assert guard.update_problem(s, "value") == "updates 'value' is not a mapping"
    assert guard.update_problem(s, None) == "updates None is not a mapping"


def test_long_values_are_cut_in_the_reason(widgets: dict[str, Any]) -> None:
    """A 100,000-character value appears in the reason as 40 characters at most."""
    problem = guard.update_problem(widgets["slider"], {"value": "y" * 100_000})
    assert problem == f"slider 'S': value '{'y' * 36}... is not a number"


def _gizmo(wxyz: Any, position: Any) -> vm.TransformControlsUpdateMessage:
    return vm.TransformControlsUpdateMessage(name="/arm/gizmo", wxyz=wxyz, position=position)


def _camera(**change: Any) -> vm.ViewerCameraMessage:
    fields: dict[str, Any] = {
        "wxyz": (1.0, 0.0, 0.0, 0.0),
        "position": (1.0, 1.0, 1.0),
        "fov": 1.0,
        "near": 0.01,
        "far": 100.0,
        "image_height": 800,
        "image_width": 1280,
        "look_at": (0.0, 0.0, 0.0),
        "up_direction": (0.0, 0.0, 1.0),
    }
    return vm.ViewerCameraMessage(**{**fields, **change})


@pytest.mark.parametrize(
    ("message", "problem"),
    [
        (_gizmo((1.0, 0.0, 0.0, 0.0), (0.1, 0.2, 0.3)), None),
        (_gizmo((1, 0, 0, 0), (0, 0, 0)), None),
        (
            _gizmo((math.nan,) * 50, (0.0, 0.0, 0.0)),
            "TransformControlsUpdateMessage: wxyz (nan, nan, nan, nan, nan, nan, nan, n... "
            "is not 4 numbers",
        ),
        (
            _gizmo((1.0, 0.0, 0.0, 0.0), (0.0, math.inf, 0.0)),
            "TransformControlsUpdateMessage: position (0.0, inf, 0.0) is not 3 finite numbers",
        ),
        (
            _gizmo((1.0, 0.0, 0.0, 0.0), [0.0, 0.0]),
            "TransformControlsUpdateMessage: position [0.0, 0.0] is not 3 numbers",
        ),
        (_camera(), None),
        (_camera(fov=math.nan, position=(math.nan, 0.0, 0.0)), None),
        (
            _camera(position=[1.0, 2.0]),
            "ViewerCameraMessage: position [1.0, 2.0] is not 3 numbers",
        ),
        (vm.GuiUpdateMessage(uuid="x", updates={"value": "anything"}), None),
    ],
)
def test_gizmo_and_camera_poses_must_have_their_shape(message: Any, problem: str | None) -> None:
    """Gizmo poses must be 4 + 3 finite numbers, camera poses of the right lengths."""
    assert guard.message_problem(message) == problem


# -- the log lines -----------------------------------------------------------------------------


def test_drops_log_one_line_then_count_until_the_tab_closes(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """The first drop logs a line; later ones within the interval only count; flush logs them."""
    d = guard._DropLog("client-7", every=math.inf)
    with caplog.at_level(logging.WARNING, logger="robolab.app"):
        for i in range(50):
            d.drop(f"reason {i}")
        assert len(caplog.records) == 1
        d.flush()
        d.flush()  # nothing new: no line
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2
    assert lines[0].startswith(
        "robolab guard: client-7: dropped 1 input message(s) that do not fit their widget in "
        "the last 0 s (1 in all; last: reason 0)"
    )
    assert re.fullmatch(
        r"robolab guard: client-7: dropped 49 input message\(s\) that do not fit their widget "
        r"in the last \d+ s \(50 in all; last: reason 49\)",
        lines[1],
    )
    assert d.total == 50


def _consumer_failure() -> BaseException:
    def _message_consumer() -> None:  # named like viser's receive loop
        raise ValueError("bad frame")

    try:
        _message_consumer()
    except ValueError as exc:
        return exc
    raise AssertionError("unreachable")


def _record(exc: BaseException) -> logging.LogRecord:
    return logging.LogRecord(
        "websockets.server",
        logging.ERROR,
        __file__,
        1,
        "connection handler failed",
        None,
        (type(exc), exc, exc.__traceback__),
    )


def test_a_malformed_frame_failure_becomes_one_short_line() -> None:
    """A receive-loop failure becomes one short line; more within the interval only count."""
    f = guard._FrameFailureCondenser(every=math.inf)
    first = _record(_consumer_failure())
    assert f.filter(first) is True
    assert first.getMessage() == (
        "robolab guard: closed 1 connection(s) that sent a frame viser cannot decode "
        "(1 in all; last: ValueError: 'bad frame')"
    )
    assert first.exc_info is None and first.levelno == logging.WARNING
    assert f.filter(_record(_consumer_failure())) is False
    assert f.total == 2


def test_a_failure_elsewhere_keeps_its_traceback() -> None:
    """A handler failure that did not come from decoding a frame (a bug) passes unchanged."""
    try:
        raise RuntimeError("a bug in sending")
    except RuntimeError as exc:
        record = _record(exc)
    assert guard._FrameFailureCondenser().filter(record) is True
    assert record.getMessage() == "connection handler failed"
    assert record.exc_info is not None


# -- fail safe, plotly.js, allocator ---------------------------------------------------------


class _NotViser:
    """A client whose internals are not viser's."""


def test_unexpected_internals_log_once_and_change_nothing(
    caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With internals that are not viser's the guard logs once per kind and raises nothing."""
    monkeypatch.setattr(guard, "_warned", set())
    client = _NotViser()
    with caplog.at_level(logging.WARNING, logger="robolab.app"):
        g = guard.guard_client(client, "client-x")
        guard.guard_client(_NotViser(), "client-y")
    assert g.name == "client-x"
    assert g.alive() is True  # unknown: assumed connected, as viser would
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == len(set(lines)) == 4
    v = viser.__version__
    assert lines == [
        f"robolab guard: a client without a websocket connection (viser {v}; checked against "
        "1.1.1): left to viser's own handling",
        f"robolab guard: viser's message handlers are not where expected (viser {v}; checked "
        "against 1.1.1): left to viser's own handling",
        f"robolab guard: viser's _handle_incoming_message is not a coroutine (viser {v}; "
        "checked against 1.1.1): left to viser's own handling",
        f"robolab guard: viser's per-client message buffer is not as expected (viser {v}; "
        "checked against 1.1.1): left to viser's own handling",
    ]


def test_plotly_js_is_sent_once_per_gui_from_one_copy(
    server: viser.ViserServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two plots on a guarded GUI queue plotly.js once, the same string object every time."""
    import plotly.graph_objects as go  # type: ignore[import-untyped]

    sent: list[Any] = []
    iface = server.gui._websock_interface
    original = iface.queue_message

    def record(message: Any) -> None:
        sent.append(message)
        original(message)

    monkeypatch.setattr(iface, "queue_message", record)
    assert guard.share_plotly_js(server.gui) is True
    assert guard.share_plotly_js(server.gui) is True  # idempotent
    server.gui.add_plotly(go.Figure())
    server.gui.add_plotly(go.Figure())
    scripts = [m for m in sent if isinstance(m, vm.RunJavascriptMessage)]
    assert len(scripts) == 1
    assert scripts[0].source is guard.plotly_js()
    assert "plotly" in scripts[0].source[:2000].lower()
    assert server.gui._setup_plotly_js is True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_the_allocator_threshold_is_pinned_on_glibc() -> None:
    """On Linux (glibc) mallopt accepts the mmap threshold (1 means success)."""
    assert guard.tune_allocator() is True


# -- the protocol-level fuzz -----------------------------------------------------------------

EDITS = 300
"""Hostile messages per studio (two tabs)."""
CHURN = 100
"""Tabs opened and closed after the warm-up, 10 at a time."""
WARMUP = 30
"""Tabs opened and closed before the RSS baseline."""
STORM = 20
"""Tabs closed right after opening (a reload storm), before the warm-up."""
MAX_GROWTH = 0.10
"""Largest RSS growth allowed from the baseline to the end of the churn."""

_EXPECTED_CLOSE: dict[str, int | None] = {name: 1011 for name, _ in hostile.MALFORMED_FRAMES}
# The guard drops that message (a pose of the wrong length); the connection stays open.
_EXPECTED_CLOSE["camera message with a short position"] = None


def _kinds(tab: hostile.ProtocolClient) -> set[str]:
    return {w.kind for w in tab.inputs()}


def _updated_since(count: int) -> Any:
    return lambda c: c.data_updates > count


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["single_link", "planar_2r"])
def test_hostile_clients_leave_a_calm_log_and_a_working_studio(robot: str) -> None:
    """Hostile edits, bad frames, 100 reloads: calm log, no wedged tab, RSS flat within 10 %."""
    with hostile.ServeProcess(robot=robot) as sp:
        tabs = [hostile.ProtocolClient(sp.url) for _ in range(2)]
        try:
            for t in tabs:
                assert t.wait_built(180), "a tab got no studio"
            assert {"slider", "dropdown", "checkbox", "text", "button"} <= _kinds(tabs[0])
            target = tabs[0].find("Target")
            if target is not None:  # the arm: gizmo mode, so gizmo poses reach the session
                assert tabs[0].gizmos
                tabs[0].edit(target.uuid, next(o for o in target.options if "gizmo" in o))
            rng = random.Random(f"fuzz-{robot}")
            kinds_hit: Counter[str] = Counter()
            for k, t in enumerate(tabs):
                by_uuid = {w.uuid: w.kind for w in t.inputs()}
                stream = hostile.hostile_messages(t.inputs(), rng, EDITS // 2, gizmos=t.gizmos)
                for msg in stream:
                    uuid = msg.get("uuid")
                    kinds_hit[by_uuid.get(uuid, "other") if isinstance(uuid, str) else "other"] += 1
                    assert t.send(msg), f"tab {k} was disconnected by a hostile edit"
            assert set(kinds_hit) >= _kinds(tabs[0])
            codes = {
                name: hostile.send_malformed(sp.url, f) for name, f in hostile.MALFORMED_FRAMES
            }
            assert codes == _EXPECTED_CLOSE
            for k, t in enumerate(tabs):
                assert not t.closed, f"tab {k} was closed"
                t.restore()
                overshoot = t.find(hostile.FENCE_LABEL)
                assert overshoot is not None
                before = t.data_updates
                t.edit(overshoot.uuid, 7.5)
                assert t.wait(_updated_since(before), 120), f"tab {k} is wedged"
        finally:
            for t in tabs:
                t.close()

        hostile.churn(sp.url, STORM, wait=False)  # reloads while studios are being built
        assert hostile.churn(sp.url, WARMUP) == WARMUP
        rss: list[float] = []
        built = hostile.churn(sp.url, CHURN, on_round=lambda _done: rss.append(sp.rss_mb()))
        assert built == CHURN
        status = sp.stop()
        log = sp.log()
    assert hostile.log_problems(log) == []
    assert status == 0
    assert "robolab guard: closed " in log  # malformed frames: one short line, not a Traceback
    assert re.search(r"robolab guard: client-\d+: dropped \d+ input message", log)
    base, end = min(rss[:3]), min(rss[-3:])
    assert end <= (1 + MAX_GROWTH) * base, f"RSS grew from {base:.0f} to {end:.0f} MB: {rss}"
