"""viser's websocket protocol, client side, without a browser: frames in, the page's state out.

A simulated student needs what a browser tab has -- the widgets with their labels, values and
props, the plots' data and the 3D scene's node poses -- and to send what a tab sends. This
module speaks the wire format of viser 1.1 (``viser/infra/_infra.py`` ``_message_producer``,
``viser/client/src/WebsocketMessages.ts``) and nothing of robolab, so the load test measures
any studio from the outside:

- server -> client, one websocket message per window of messages: two little-endian u64
  (decompressed and compressed size), the zstd-compressed msgpack ``{"messages": [...],
  "binaryBufferLengths": [...]}``, then the raw binary buffers, each 8-byte aligned, that
  messages reference with ``{"__binary_index": i, "dtype": "<f8"}`` placeholders;
- client -> server: plain msgpack of one message dict. The first ``ViewerCameraMessage``
  makes viser open the session (as for a browser tab); an edit is ``GuiUpdateMessage(uuid,
  updates={"value": v})``, as the browser's GUI sends it (a button press sends ``True``).
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np
import zstandard
from websockets.typing import Subprotocol

__all__ = [
    "PLOT_PROPS",
    "SKIPPED",
    "Changes",
    "View",
    "Widget",
    "camera_message",
    "camera_state",
    "decode_frame",
    "gui_update",
    "subprotocol",
    "ws_url",
]

PLOT_PROPS = frozenset({"_plotly_json_str", "data"})
"""Props of GuiPlotly/GuiUplot widgets that carry plot data (a plotly JSON string, uPlot
arrays)."""

_POSE_MESSAGES = {"SetPositionMessage": "position", "SetOrientationMessage": "wxyz"}


def subprotocol() -> Subprotocol:
    """The websocket subprotocol the installed viser's server accepts (``viser-v1.1.1``)."""
    return Subprotocol(f"viser-v{importlib.metadata.version('viser')}")


def ws_url(url: str) -> str:
    """``http://host:port/`` (what a student types) as the websocket address."""
    if url.startswith("https://"):
        return "wss://" + url[len("https://") :]
    if url.startswith("http://"):
        return "ws://" + url[len("http://") :]
    if url.startswith(("ws://", "wss://")):
        return url
    return "ws://" + url


def camera_state() -> dict[str, Any]:
    """The camera message a 1280x800 browser tab reports first, as a dict."""
    return {
        "type": "ViewerCameraMessage",
        "wxyz": (1.0, 0.0, 0.0, 0.0),
        "position": (1.5, -1.5, 1.0),
        "fov": 1.0,
        "near": 0.01,
        "far": 100.0,
        "image_height": 800,
        "image_width": 1280,
        "look_at": (0.0, 0.0, 0.3),
        "up_direction": (0.0, 0.0, 1.0),
    }


def camera_message() -> bytes:
    """The camera a 1280x800 browser tab reports first (viser then opens the session)."""
    return msgspec.msgpack.encode(camera_state())


def gui_update(uuid: str, value: Any) -> bytes:
    """What the browser sends when the student sets widget ``uuid`` to ``value``."""
    return msgspec.msgpack.encode(
        {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}}
    )


SKIPPED = frozenset({"RunJavascriptMessage"})
"""Message types decoded to their ``type`` only: script text (plotly.min.js, 4.8 MB once per
tab) that no figure of the load test needs. Skipping it keeps one client process able to
take a class connecting at once."""

_ZSTD = zstandard.ZstdDecompressor()


class _Payload(msgspec.Struct):
    messages: list[msgspec.Raw] = []
    binaryBufferLengths: list[int] = []  # viser's wire name


class _Head(msgspec.Struct):
    type: str = ""


_PAYLOAD = msgspec.msgpack.Decoder(_Payload)
_HEAD = msgspec.msgpack.Decoder(_Head)
_ANY = msgspec.msgpack.Decoder()


_INDEX_KEY = "__binary_index"
"""The key of viser's binary placeholder dicts (``{"__binary_index": i, "dtype": ...}``)."""
_PLACEHOLDER_KEY = msgspec.msgpack.encode(_INDEX_KEY)
"""That key as msgpack writes it: a message whose bytes lack it holds no placeholder."""


def decode_frame(data: bytes) -> list[dict[str, Any]]:
    """The messages of one server -> client websocket message, binary arrays as numpy views
    (the types of :data:`SKIPPED` as ``{"type": ...}`` only).

    Raises ``ValueError`` for bytes that are not such a frame.
    """
    if len(data) < 16:
        raise ValueError(f"a viser frame has a 16-byte header (got {len(data)} bytes)")
    n_inner = int.from_bytes(data[0:8], "little")
    n_comp = int.from_bytes(data[8:16], "little")
    end = 16 + n_comp
    if end > len(data):
        raise ValueError(f"frame of {len(data)} bytes announces {n_comp} compressed bytes")
    view = memoryview(data)
    messages: list[dict[str, Any]] = []
    try:
        inner = _ZSTD.decompress(view[16:end], max_output_size=n_inner)
        payload = _PAYLOAD.decode(inner)
        # Only a message whose bytes hold the placeholder's key can hold a placeholder (msgpack
        # writes a key's text as it is): the others are not walked (_resolve).
        holders: list[int] = []
        for raw in payload.messages:
            head = _HEAD.decode(raw)  # msgpack skips the other fields by their length
            if head.type in SKIPPED:
                messages.append({"type": head.type})
                continue
            if _PLACEHOLDER_KEY in bytes(raw):
                holders.append(len(messages))
            messages.append(_ANY.decode(raw))
    except (zstandard.ZstdError, msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise ValueError(f"undecodable viser frame: {exc}") from exc
    buffers: list[memoryview] = []
    offset = end
    for n in payload.binaryBufferLengths:
        offset += (8 - offset % 8) % 8
        buffers.append(view[offset : offset + n])
        offset += n
    if buffers:
        for i in holders:
            messages[i] = _resolve(messages[i], buffers)
    return messages


_NESTED = (dict, list)
_SCALARS = frozenset({float, int, str, bool, bytes, type(None)})


def _resolve(obj: Any, buffers: list[memoryview]) -> Any:
    # Only containers can hold a placeholder: a list of scalars is passed over in C (the set
    # test runs no Python per item). A chart's constant lines and markers arrive as lists of
    # ~160 floats (robolab.app.wire), and a call per item made this walk a third of the load
    # test's own CPU with 30 students: CPU taken from the studio it measures.
    if isinstance(obj, dict):
        if _INDEX_KEY in obj and "dtype" in obj:
            return np.frombuffer(buffers[obj[_INDEX_KEY]], dtype=np.dtype(obj["dtype"]))
        return {k: _resolve(v, buffers) if isinstance(v, _NESTED) else v for k, v in obj.items()}
    if isinstance(obj, list):
        if _SCALARS.issuperset(map(type, obj)):
            return obj
        return [_resolve(v, buffers) if isinstance(v, _NESTED) else v for v in obj]
    return obj


@dataclass
class Widget:
    """One GUI element as the page holds it."""

    type: str
    """viser message type that created it (``GuiSliderMessage``, ``GuiTextMessage``, ...)."""
    uuid: str
    """viser's id of the element."""
    container: str
    """uuid of the folder, tab or panel holding it."""
    value: Any
    """Current value (inputs), or None."""
    props: dict[str, Any]
    """Current props (``label``, ``disabled``, ``min``, ``_plotly_json_str``, ...)."""

    @property
    def label(self) -> str:
        """The element's label ("" when it has none)."""
        return str(self.props.get("label") or "")


@dataclass
class Changes:
    """What one frame changed in a :class:`View`."""

    gui: dict[str, set[str]] = field(default_factory=dict)
    """uuid -> names of the props (and ``value``) set; ``{"*"}`` for a new element."""
    nodes: dict[str, set[str]] = field(default_factory=dict)
    """Scene node name -> properties set (``position``, ``wxyz``, ``props``, ``*`` new)."""
    plot_uuids: set[str] = field(default_factory=set)
    """Plot widgets (plotly or uPlot) whose data this frame carried."""

    def poses(self, prefix: str) -> int:
        """Scene nodes under ``prefix`` whose position or orientation this frame set."""
        return sum(
            1
            for name, what in self.nodes.items()
            if name.startswith(prefix) and ("position" in what or "wxyz" in what)
        )


@dataclass
class View:
    """The page of one tab: widgets by uuid and scene nodes by name, kept up to date."""

    widgets: dict[str, Widget] = field(default_factory=dict)
    """Live GUI elements by uuid."""
    nodes: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Scene nodes by name: ``type``, ``position``, ``wxyz``, ``props``."""

    def apply(self, messages: Iterable[dict[str, Any]]) -> Changes:
        """Apply a frame's messages in order; return what changed."""
        ch = Changes()
        for m in messages:
            t = m.get("type", "")
            if t == "GuiUpdateMessage":
                w = self.widgets.get(m.get("uuid", ""))
                if w is None:
                    continue
                updates = m.get("updates") or {}
                for k, v in updates.items():
                    if k == "value":
                        w.value = v
                    else:
                        w.props[k] = v
                ch.gui.setdefault(w.uuid, set()).update(updates)
                if PLOT_PROPS.intersection(updates) and w.type in (
                    "GuiPlotlyMessage",
                    "GuiUplotMessage",
                ):
                    ch.plot_uuids.add(w.uuid)
            elif t == "GuiRemoveMessage":
                self.widgets.pop(m.get("uuid", ""), None)
            elif t.startswith("Gui") and t.endswith("Message") and "uuid" in m and "props" in m:
                w = Widget(
                    type=t,
                    uuid=m["uuid"],
                    container=str(m.get("container_uuid", "")),
                    value=m.get("value"),
                    props=dict(m.get("props") or {}),
                )
                self.widgets[w.uuid] = w
                ch.gui[w.uuid] = {"*"}
                if t == "GuiUplotMessage" or (
                    t == "GuiPlotlyMessage" and w.props.get("_plotly_json_str")
                ):
                    ch.plot_uuids.add(w.uuid)
            elif t in _POSE_MESSAGES:
                key = _POSE_MESSAGES[t]
                node = self.nodes.setdefault(m.get("name", ""), {"type": ""})
                node[key] = tuple(float(x) for x in m.get(key, ()))
                ch.nodes.setdefault(m.get("name", ""), set()).add(key)
            elif t == "SceneNodeUpdateMessage":
                node = self.nodes.setdefault(m.get("name", ""), {"type": ""})
                updates = m.get("updates") or {}
                for k, v in updates.items():
                    node[k] = v
                ch.nodes.setdefault(m.get("name", ""), set()).update(updates)
            elif t == "RemoveSceneNodeMessage":
                self.nodes.pop(m.get("name", ""), None)
            elif "name" in m and "props" in m:  # a scene node created (FrameMessage, ...)
                self.nodes[m["name"]] = {"type": t, "props": m["props"]}
                ch.nodes[m["name"]] = {"*"}
        return ch

    def find(self, label: str, types: Iterable[str] | None = None) -> Widget | None:
        """The first widget labelled exactly ``label`` (of one of ``types``), or None."""
        allowed = set(types) if types is not None else None
        for w in self.widgets.values():
            if w.label == label and (allowed is None or w.type in allowed):
                return w
        return None

    def find_all(self, types: Iterable[str]) -> Iterator[Widget]:
        """Widgets of the given message types, in creation order."""
        allowed = set(types)
        return (w for w in self.widgets.values() if w.type in allowed)

    def text_value(self, label: str) -> str:
        """The value of the text box labelled ``label``; KeyError when there is none."""
        w = self.find(label, ("GuiTextMessage",))
        if w is None:
            raise KeyError(label)
        return str(w.value)
