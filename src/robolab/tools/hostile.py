"""A hostile viser client for fuzz tests and soaks of ``robolab serve``.

It speaks viser's websocket protocol like the browser does (subprotocol ``viser-v<version>``,
a ``ViewerCameraMessage`` opens the session) and decodes what the server sends
(server -> client: two little-endian u64 sizes, zstd-compressed msgpack
``{"messages": [...]}``, then raw binary buffers; client -> server: plain msgpack of one
message dict), so it learns every widget of its studio (uuid, kind, label, options) from the
``Gui*Message`` creation messages. Then it sends what a hostile student would: values of the
wrong type for every input kind (:data:`HOSTILE_VALUES`), dropdown values that are not
options, property updates the browser never sends, button-click bursts, and, on throw-away
connections, malformed frames (:data:`MALFORMED_FRAMES`). :func:`churn` opens and closes
tabs, :class:`ServeProcess` runs ``robolab serve`` as a subprocess with its log in a file,
:func:`log_problems` finds the lines a fuzz run must not produce.

Shared by ``tests/app/test_app_fuzz.py`` and :mod:`robolab.tools.soak`. Only ever talks to
the loopback address the server was started on.
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .wsclient import camera_state

__all__ = [
    "FENCE_LABEL",
    "HOSTILE_VALUES",
    "INPUT_KINDS",
    "MALFORMED_FRAMES",
    "ProtocolClient",
    "ServeProcess",
    "Widget",
    "churn",
    "decode_frame",
    "hostile_messages",
    "log_problems",
    "process_tree",
    "rss_mb",
    "send_malformed",
    "tree_rss_mb",
]

INPUT_KINDS: dict[str, str] = {
    "GuiSliderMessage": "slider",
    "GuiNumberMessage": "number",
    "GuiDropdownMessage": "dropdown",
    "GuiCheckboxMessage": "checkbox",
    "GuiTextMessage": "text",
    "GuiButtonMessage": "button",
    "GuiButtonGroupMessage": "button_group",
    "GuiMultiSliderMessage": "multi_slider",
    "GuiVector2Message": "vector2",
    "GuiVector3Message": "vector3",
    "GuiRgbMessage": "rgb",
    "GuiRgbaMessage": "rgba",
}
"""viser creation message type -> input kind, for the widgets a client can edit."""

_LONG = "9" * 100_000

HOSTILE_VALUES: tuple[Any, ...] = (
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1e-320,
    -0.0,
    2**63 - 1,
    -(2**63),
    "",
    "1.0",
    "nan",
    "../../etc/passwd",
    "<script>alert(1)</script>",
    "'; DROP TABLE students; --",
    "\x00\n\r\u202e",
    _LONG,
    [],
    [1.0, 2.0],
    ["a"] * 50,
    {"value": 1},
    {},
    None,
    True,
    False,
)
"""Values a hostile student sends as any widget's value (NaN, inf, denormals, huge numbers,
strings, a 100,000-character string, lists, dicts, None, booleans)."""

_EXTRA_PROPS: tuple[dict[str, Any], ...] = (
    {"disabled": False},
    {"visible": "yes"},
    {"min": "a", "max": None},
    {"options": ["pwned"]},
    {"label": "<script>alert(1)</script>"},
    {"no_such_property": 1},
    {},
)
"""``updates`` dicts with properties the browser never sends (it only sends ``value``)."""


def _malformed_frames() -> tuple[tuple[str, bytes | str], ...]:
    import msgspec

    enc = msgspec.msgpack.encode
    valid = enc({"type": "GuiUpdateMessage", "uuid": "x", "updates": {"value": 1.0}})
    bad_camera = {**camera_state(), "fov": "wide", "wxyz": "abcd"}
    short_camera = {**camera_state(), "position": [1.0, 2.0]}
    return (
        ("random bytes", random.Random(1).randbytes(64)),
        ("truncated msgpack", valid[:-3]),
        ("empty frame", b""),
        ("unknown message type", enc({"type": "NoSuchMessage", "x": 1})),
        ("message without a type", enc({"uuid": "x", "updates": {}})),
        ("GuiUpdateMessage without fields", enc({"type": "GuiUpdateMessage"})),
        (
            "GuiUpdateMessage with an unknown field",
            enc({"type": "GuiUpdateMessage", "uuid": "x", "updates": {}, "evil": 1}),
        ),
        ("a text frame", "hello, is this the server?"),
        ("camera message with wrong types", enc(bad_camera)),
        ("camera message with a short position", enc(short_camera)),
        (
            "gizmo pose with a string",
            enc(
                {
                    "type": "TransformControlsUpdateMessage",
                    "name": "/goal",
                    "wxyz": ["w", 0, 0, 0],
                    "position": [0, 0, 0],
                }
            ),
        ),
        ("msgpack list", enc([1, 2, 3])),
        ("msgpack integer", enc(5)),
    )


MALFORMED_FRAMES: tuple[tuple[str, bytes | str], ...] = _malformed_frames()
"""(name, frame) of frames the browser never sends; each is sent on its own connection, as
the server may close the connection after it."""


@dataclass
class Widget:
    """An input widget of the studio, as the client learnt it from the server's messages."""

    uuid: str
    """viser's id of the widget (what a GuiUpdateMessage names)."""
    kind: str
    """Input kind: a value of :data:`INPUT_KINDS` (slider, dropdown, text, button, ...)."""
    label: str
    """The label shown in the page."""
    initial: Any
    """The value it was created with (a valid value, used to restore the studio)."""
    value: Any
    """The newest value the server sent for it."""
    options: tuple[str, ...] = ()
    """Dropdown and button-group options (empty for other kinds)."""


def decode_frame(data: bytes) -> list[dict[str, Any]]:
    """The messages of one server -> client websocket frame (binary buffers left out)."""
    import msgspec
    import zstandard

    if len(data) < 16:
        raise ValueError(f"frame of {len(data)} bytes is shorter than its 16-byte header")
    inner_size = int.from_bytes(data[0:8], "little")
    compressed_size = int.from_bytes(data[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        data[16 : 16 + compressed_size], max_output_size=inner_size
    )
    payload = msgspec.msgpack.decode(inner)
    return list(payload["messages"])


class ProtocolClient:
    """One browser tab at protocol level: connects, opens a session, tracks its widgets.

    A daemon thread reads every frame the server sends, records the input widgets
    (:attr:`widgets`) and counts plot updates (:attr:`plot_updates`: a new figure or new
    chart data, what "a fresh plot" means). Sending never raises: a closed connection makes
    :meth:`send` return False and :attr:`close_code` tells why it closed.
    """

    def __init__(self, url: str, *, open_session: bool = True, timeout: float = 60.0) -> None:
        import viser
        from websockets.sync.client import connect
        from websockets.typing import Subprotocol

        self._ws = connect(
            url.replace("http://", "ws://"),
            subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
            max_size=None,
            open_timeout=timeout,
            close_timeout=5,
        )
        self._cond = threading.Condition()
        self.widgets: dict[str, Widget] = {}
        """Input widgets now in the page, by uuid."""
        self.plot_updates = 0
        """Plot updates received (plotly figures and uPlot data)."""
        self.data_updates = 0
        """uPlot data updates received: the studio's worker pushed a computed frame."""
        self.frames = 0
        """Websocket frames received."""
        self.closed = False
        """Whether the connection is closed (by either side)."""
        self.close_code: int | None = None
        """The close code, once closed (1000 normal, 1011 server error, ...)."""
        self.gizmos: dict[str, str] = {}
        """3D gizmos (transform controls) now in the scene: name -> owner (viser's scope)."""
        self._plot_uuids: set[str] = set()
        self._thread = threading.Thread(target=self._drain, daemon=True, name="hostile-drain")
        self._thread.start()
        if open_session:
            self.send(camera_state())

    # -- receiving -------------------------------------------------------------------------

    def _drain(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            while True:
                data = self._ws.recv()
                if isinstance(data, bytes):
                    self._record(decode_frame(data))
        except ConnectionClosed:
            pass
        except Exception:  # a frame we cannot decode: the test sees no more updates
            pass
        finally:
            with self._cond:
                self.closed = True
                self.close_code = self._ws.close_code
                self._cond.notify_all()

    def _record(self, messages: list[dict[str, Any]]) -> None:
        with self._cond:
            self.frames += 1
            for m in messages:
                typ = m.get("type", "")
                if typ in INPUT_KINDS:
                    props = m.get("props") or {}
                    self.widgets[m["uuid"]] = Widget(
                        uuid=m["uuid"],
                        kind=INPUT_KINDS[typ],
                        label=str(props.get("label", "")),
                        initial=m.get("value"),
                        value=m.get("value"),
                        options=tuple(props.get("options") or ()),
                    )
                elif typ == "TransformControlsMessage":
                    self.gizmos[str(m.get("name", ""))] = str(m.get("owner", ""))
                elif typ == "RemoveSceneNodeMessage":
                    self.gizmos.pop(str(m.get("name", "")), None)
                elif typ in ("GuiPlotlyMessage", "GuiUplotMessage"):
                    self._plot_uuids.add(m["uuid"])
                elif typ == "GuiRemoveMessage":
                    self.widgets.pop(m.get("uuid", ""), None)
                    self._plot_uuids.discard(m.get("uuid", ""))
                elif typ == "GuiUpdateMessage":
                    uuid, updates = m.get("uuid", ""), m.get("updates") or {}
                    w = self.widgets.get(uuid)
                    if w is not None and "value" in updates:
                        w.value = updates["value"]
                    if w is not None and "options" in updates:
                        w.options = tuple(updates["options"])
                    if uuid in self._plot_uuids and (
                        "data" in updates or "_plotly_json_str" in updates
                    ):
                        self.plot_updates += 1
                        self.data_updates += "data" in updates
            self._cond.notify_all()

    def wait(self, predicate: Callable[[ProtocolClient], bool], timeout: float) -> bool:
        """Block until ``predicate(self)`` holds (checked on every frame); False on timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: predicate(self), timeout)

    def wait_built(self, timeout: float = 120.0) -> bool:
        """Block until the studio is built and pushed its first computed plot; False otherwise.

        A uPlot data update comes only from the session's worker, which starts when the
        studio is complete (the figures set while it is built do not count).
        """
        return self.wait(lambda c: c.closed or c.data_updates > 0, timeout)

    def inputs(self, kind: str | None = None) -> list[Widget]:
        """The input widgets now in the page (of one kind, or all)."""
        with self._cond:
            return [w for w in self.widgets.values() if kind is None or w.kind == kind]

    def find(self, label: str) -> Widget | None:
        """The first input widget whose label starts with ``label``."""
        with self._cond:
            for w in self.widgets.values():
                if w.label.startswith(label):
                    return w
        return None

    # -- sending ---------------------------------------------------------------------------

    def send_raw(self, frame: bytes | str) -> bool:
        """Send one websocket frame as is; False when the connection is closed."""
        try:
            self._ws.send(frame)
        except Exception:
            return False
        return True

    def send(self, message: dict[str, Any]) -> bool:
        """Send one message dict (msgpack, as the browser does); False when closed."""
        import msgspec

        return self.send_raw(msgspec.msgpack.encode(message))

    def edit(self, uuid: Any, value: Any) -> bool:
        """Send a new value for widget ``uuid``, as the browser does on an edit."""
        return self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    def click(self, uuid: str) -> bool:
        """Click button ``uuid`` (the browser sends value True)."""
        return self.edit(uuid, True)

    def restore(self) -> int:
        """Send every input's initial (valid) value again, buttons excepted; returns the count.

        Dropdowns and checkboxes first: a restored choice may show or hide other inputs.
        """
        order = {"dropdown": 0, "checkbox": 1}
        ws = sorted(
            (w for w in self.inputs() if w.kind not in ("button", "button_group")),
            key=lambda w: order.get(w.kind, 2),
        )
        for w in ws:
            self.edit(w.uuid, w.initial)
        return len(ws)

    def close(self) -> None:
        """Close the connection (the tab closes) and stop the reading thread."""
        with contextlib.suppress(Exception):
            self._ws.close()
        self._thread.join(10.0)


_GIZMO_NUMBERS: tuple[float, ...] = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320, 0.0)


def _gizmo_pose(rng: random.Random, n: int) -> list[float]:
    """A pose tuple of hostile numbers, sometimes of the wrong length (never a string: the
    server cannot decode that frame, see MALFORMED_FRAMES)."""
    size = rng.choice((n, n, n, 0, n - 1, n + 1, 50))
    return [rng.choice(_GIZMO_NUMBERS) for _ in range(size)]


def hostile_messages(
    widgets: Sequence[Widget],
    rng: random.Random,
    count: int,
    gizmos: dict[str, str] | None = None,
) -> Iterator[dict[str, Any]]:
    """``count`` hostile client -> server messages over ``widgets`` (every kind in turn).

    Mostly values that do not fit the widget (:data:`HOSTILE_VALUES`, dropdown values that
    are not options, over-long text), then properties the browser never sends, unknown or
    unhashable uuids, ``updates`` that are not a dict, and bursts of 20 button clicks. A
    button click burst counts as its 20 messages. With ``gizmos`` (name -> owner, see
    :attr:`ProtocolClient.gizmos`) the 3D gizmo is one more kind: poses of NaN, inf, huge
    and denormal numbers, of the wrong length.
    """
    if not widgets:
        return
    gizmos = dict(gizmos or {})  # a snapshot: the client's reading thread updates its own
    by_kind: dict[str, list[Widget]] = {}
    for w in widgets:
        by_kind.setdefault(w.kind, []).append(w)
    kinds = sorted(by_kind)
    if gizmos:
        kinds.append("gizmo")
    sent = 0
    i = 0
    while sent < count:
        kind = kinds[i % len(kinds)]
        i += 1
        if kind == "gizmo":
            assert gizmos
            name = rng.choice(sorted(gizmos))
            yield {
                "type": "TransformControlsUpdateMessage",
                "name": name,
                "owner": gizmos[name],
                "wxyz": _gizmo_pose(rng, 4),
                "position": _gizmo_pose(rng, 3),
            }
            sent += 1
            continue
        w = rng.choice(by_kind[kind])
        roll = rng.random()
        if kind == "button" and roll < 0.3:
            for _ in range(min(20, count - sent)):
                yield _update(w.uuid, {"value": True})
                sent += 1
            continue
        if roll < 0.70:
            value = rng.choice(HOSTILE_VALUES)
        elif roll < 0.80 and w.options:
            opt = rng.choice(w.options)
            value = rng.choice((opt + " ", opt.upper() + "!", "not an option", opt * 3))
        elif roll < 0.85:
            value = "x" * rng.choice((2_001, 10_000, 100_000))
        elif roll < 0.92:
            yield _update(w.uuid, {"value": rng.choice(HOSTILE_VALUES), **rng.choice(_EXTRA_PROPS)})
            sent += 1
            continue
        else:
            yield rng.choice(
                (
                    _update(rng.choice(("no-such-uuid", "", "💥" * 10)), {"value": 1.0}),
                    _update([w.uuid], {"value": 1.0}),
                    _update({"uuid": w.uuid}, {"value": 1.0}),
                    _update(w.uuid, [("value", 1.0)]),
                    _update(w.uuid, None),
                    _update(w.uuid, "value"),
                    {"type": "GuiButtonHoldMessage", "uuid": [w.uuid], "frequency": 10.0},
                    {"type": "GuiButtonHoldMessage", "uuid": w.uuid, "frequency": -1.0},
                )
            )
            sent += 1
            continue
        yield _update(w.uuid, {"value": value})
        sent += 1


def _update(uuid: Any, updates: Any) -> dict[str, Any]:
    return {"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates}


FENCE_LABEL = "Overshoot"
"""Label of the slider whose edit every studio answers with a new plot (both studios)."""


def send_malformed(url: str, frame: bytes | str, timeout: float = 120.0) -> int | None:
    """Open a tab, let its studio build, send ``frame``; the close code, or None if kept open.

    After the frame the tab moves the :data:`FENCE_LABEL` slider: the server handles a
    connection's messages in order, so either the connection closes (the frame was
    refused; its close code is returned) or the studio answers the edit with a new plot
    (the frame was accepted: None). No waiting on a guessed time-out.
    """
    c = ProtocolClient(url)
    try:
        if not c.wait_built(timeout):
            raise RuntimeError(f"no studio within {timeout:g} s")
        fence = c.find(FENCE_LABEL)
        if fence is None:
            raise RuntimeError(f"no {FENCE_LABEL!r} slider in the studio")
        before = c.data_updates
        c.send_raw(frame)
        c.edit(fence.uuid, 6.5 if fence.value == 7.5 else 7.5)
        if not c.wait(lambda cl: cl.closed or cl.data_updates > before, timeout):
            raise RuntimeError(f"neither closed nor answered within {timeout:g} s")
        # A close can race the answer only if the frame was refused: wait for it briefly.
        if not c.closed:
            c.wait(lambda cl: cl.closed, 0.5)
        return c.close_code if c.closed else None
    finally:
        c.close()


def churn(
    url: str,
    cycles: int,
    *,
    at_once: int = 10,
    wait: bool = True,
    timeout: float = 180.0,
    on_round: Callable[[int], None] | None = None,
) -> int:
    """Open and close ``cycles`` tabs, ``at_once`` at a time; returns the tabs that got a studio.

    Each round opens ``at_once`` tabs, waits until every one showed its first computed plot
    (``wait``; without it the tabs close right after opening, as in a reload storm, and
    their studios may still be being built) and closes them all. ``on_round(done)`` runs
    after each round with the number of tabs closed so far.
    """
    built = 0
    done = 0
    while done < cycles:
        n = min(at_once, cycles - done)
        clients = [ProtocolClient(url) for _ in range(n)]
        try:
            for c in clients:
                if wait and c.wait_built(timeout) and not c.closed:
                    built += 1
        finally:
            for c in clients:
                c.close()
        done += n
        if on_round is not None:
            on_round(done)
    return built


def rss_mb(pid: int) -> float:
    """Resident set size of process ``pid`` [MB], from /proc (Linux)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for process {pid}")


def process_tree(pid: int) -> list[int]:
    """``pid`` and all its descendants (``robolab serve`` may run studio worker processes)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            # The command name (2nd field) is in parentheses and may hold spaces.
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue  # the process ended while we looked
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo.extend(children.get(p, ()))
    return out


def tree_rss_mb(pid: int) -> float:
    """Resident set size of ``pid`` and its descendants together [MB]."""
    total = 0.0
    for p in process_tree(pid):
        with contextlib.suppress(OSError, RuntimeError):
            total += rss_mb(p)
    return total


_PROBLEMS = re.compile(
    r"Traceback|internal error|Task exception was never retrieved|Exception in callback"
    r"|connection handler failed\s*$|Queued a \w+ on a closed connection|could not build"
    r"|was never awaited|does not match annotation"
)


def log_problems(text: str) -> list[str]:
    """The lines of a server log a hostile run must not produce.

    Tracebacks, robolab's internal-error lines, asyncio's unretrieved task exceptions,
    websockets' bare "connection handler failed" (the uncondensed one, followed by a
    Traceback), viser's "Queued a ... on a closed connection" warning, a studio that could
    not be built, a coroutine that was never awaited, viser's warning about a received tuple
    of the wrong length (it prints the whole value).
    """
    return [line for line in text.splitlines() if _PROBLEMS.search(line)]


@dataclass
class ServeProcess:
    """``robolab serve`` in a subprocess on a free loopback port, its output in a log file.

    Use as a context manager: it waits for the printed URL, and on exit stops the server
    with SIGTERM (then kills it after ``stop_timeout``).
    """

    robot: str = "single_link"
    """``--robot`` of the server."""
    env: dict[str, str] = field(default_factory=dict)
    """Extra environment variables (e.g. MALLOC_ settings for a comparison)."""
    extra_args: tuple[str, ...] = ()
    """More command-line arguments of ``robolab serve``."""
    start_timeout: float = 120.0
    """Seconds to wait for the server's URL."""
    stop_timeout: float = 60.0
    """Seconds to wait for a clean stop."""
    proc: subprocess.Popen[bytes] | None = None
    """The running process."""
    url: str = ""
    """The studio's address (http://127.0.0.1:PORT/)."""
    log_path: Path = field(default_factory=lambda: Path())
    """File holding the server's stdout and stderr."""

    def __enter__(self) -> ServeProcess:
        fd, name = tempfile.mkstemp(prefix="robolab-serve-", suffix=".log")
        os.close(fd)
        self.log_path = Path(name)
        env = {**os.environ, **self.env, "PYTHONUNBUFFERED": "1"}
        with open(self.log_path, "wb") as log:
            self.proc = subprocess.Popen(
                [
                    sys.executable,
                    "-u",
                    "-m",
                    "robolab",
                    "serve",
                    "--port",
                    "0",
                    "--robot",
                    self.robot,
                    *self.extra_args,
                ],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
            )
        deadline = time.monotonic() + self.start_timeout
        while time.monotonic() < deadline:
            m = re.search(r"Open (http://127\.0\.0\.1:\d+/)", self.log())
            if m:
                self.url = m.group(1)
                return self
            if self.proc.poll() is not None:
                break
            time.sleep(0.2)
        self.__exit__(None, None, None)
        raise RuntimeError(f"robolab serve did not start; its output:\n{self.log()}")

    @property
    def pid(self) -> int:
        """The server's process id."""
        assert self.proc is not None
        return self.proc.pid

    def rss_mb(self) -> float:
        """The server's resident set size now, its worker processes included [MB]."""
        return tree_rss_mb(self.pid)

    def log(self) -> str:
        """Everything the server printed so far."""
        return self.log_path.read_text(errors="replace") if self.log_path.is_file() else ""

    def stop(self) -> int | None:
        """Stop the server (SIGTERM, then kill); returns its exit status.

        SIGTERM, not SIGINT: a command started in the background of a non-interactive shell
        ignores SIGINT, and so does every process it starts (``robolab serve`` stops cleanly
        on either).
        """
        import signal

        p = self.proc
        if p is None:
            return None
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(self.stop_timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(10)
        return p.returncode

    def __exit__(self, *exc: Any) -> None:
        self.stop()
