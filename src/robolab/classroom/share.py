"""A shared design: one student's studio inputs as a small, versioned JSON document.

A student presses "Share" and gets a short code (``K7F-29Q``); a classmate or the instructor
types the code and the studio shows the same design. The document is also what "Download
design" saves and "Open design" reads, so :meth:`Design.from_json` treats it as hostile: it
refuses anything but a well-formed document of this format, naming the offending key or
input and, for inputs, their accepted range from :mod:`robolab.inputs` (the one table of every
studio input). Nothing in it is evaluated and nothing reaches the file system.

The format (``version`` 1; keys in this order, all of them present)::

    {
      "format": "robolab-design",
      "version": 1,
      "title": "PD, 5 % overshoot" | null,
      "robot": "single_link" | null,
      "lesson": "pd-zero" | null,
      "step": 0,
      "inputs": {"preset": "handbook", "J_m": "3.5e-5", "overshoot_pct": 5.0, ...},
      "gizmo_position": [0.3, 0.0, 0.5] | null,
      "gizmo_wxyz": [1.0, 0.0, 0.0, 0.0] | null
    }

``inputs`` holds studio inputs by their :data:`robolab.inputs.INPUTS` name, in table order:
text-box inputs (:attr:`robolab.inputs.Input.text`) as the exact text the student typed
(a JSON number is accepted too), sliders as numbers, flags as ``true``/``false``, choices as
their key or label. Numbers are written as Python's shortest round-trip repr, so a design
read back is bit for bit the one written.
"""

from __future__ import annotations

import json
import math
import re
import secrets
import unicodedata
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from ..errors import ParameterError
from ..inputs import INPUTS, TEXT_LIMIT, check

__all__ = [
    "CODE_ALPHABET",
    "FORMAT",
    "GIZMO_REACH",
    "KEYS",
    "LESSON_ID",
    "MAX_BYTES",
    "MAX_STEP",
    "MAX_TITLE",
    "ROBOT_NAME",
    "VERSION",
    "Design",
    "check_lesson_id",
    "check_step",
    "design_from_values",
    "new_code",
    "normalise_code",
]

FORMAT = "robolab-design"
"""The ``format`` tag of every design document."""
VERSION = 1
"""The format version this robolab writes and reads (newer ones are refused)."""
KEYS = (
    "format",
    "version",
    "title",
    "robot",
    "lesson",
    "step",
    "inputs",
    "gizmo_position",
    "gizmo_wxyz",
)
"""Keys of a design document, in the order :meth:`Design.to_json` writes them."""
MAX_BYTES = 64 * 1024
"""Largest design document read [bytes] (a full design is about 2 KiB)."""
MAX_TITLE = 80
"""Longest title [characters]."""
MAX_STEP = 999
"""Largest lesson step index (steps count from 0)."""
MAX_DEPTH = 3
"""Deepest nesting of JSON arrays and objects a document may have (document > inputs > value)."""
MAX_STRING = 4 * TEXT_LIMIT
"""Longest string anywhere in a document [characters] (the longest choice label is ~50)."""
GIZMO_REACH = 100.0
"""Largest gizmo coordinate [m], as :func:`robolab.app.arm_model.compute_arm` accepts it."""
ROBOT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
"""A catalogue-like robot name: no path separators, dots or spaces."""
LESSON_ID = re.compile(r"^[a-z0-9][a-z0-9-]{0,40}$")
"""A lesson id, as :mod:`robolab.lessons.loader` accepts it (a test keeps the two equal)."""
CODE_ALPHABET = "0123456789ABCDEFGHJKMNPQRSTVWXYZ"
"""Crockford's base 32: digits and capitals without I, L, O and U."""
_CODE_LENGTH = 6
_CODE_FIXES = str.maketrans({"O": "0", "I": "1", "L": "1"})
_BAD_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Co", "Zl", "Zp"})
"""Unicode categories no string of a design may contain (controls, bidi overrides, line
separators, lone surrogates, private use)."""


# -- small checks shared with the class store ------------------------------------------------


def _shown(value: object) -> str:
    """A short, safe rendering of a refused value for a message."""
    if isinstance(value, str):
        return repr(value[:40] + "…") if len(value) > 40 else repr(value)
    if value is None or isinstance(value, (bool, int, float)):
        return repr(value)
    scalars = (type(None), bool, int, float)
    if (
        isinstance(value, (list, tuple))
        and len(value) <= 4
        and all(isinstance(v, scalars) for v in value)
    ):
        return repr(list(value))
    return f"a {type(value).__name__}"


def _bad_char(text: str, allowed: str = "") -> str | None:
    """The first character of ``text`` a design refuses (not in ``allowed``), as ``U+XXXX``."""
    for ch in text:
        if ch not in allowed and unicodedata.category(ch) in _BAD_CATEGORIES:
            return f"U+{ord(ch):04X}"
    return None


_SPACES = "\t\n\r"
"""Controls a number's text may hold around it (a paste; :func:`robolab.inputs.parse_number`
strips them). Titles may not."""


def _plain(where: str, text: str) -> str:
    bad = _bad_char(text, _SPACES)
    if bad is not None:
        field_ = where if where.isidentifier() else None
        raise ParameterError(
            f"{where} must not contain control or invisible characters (got {bad})", field_
        )
    return text


def check_lesson_id(value: object) -> str | None:
    """``value`` as a lesson id (or None), else :class:`ParameterError` naming ``lesson``."""
    if value is None or (isinstance(value, str) and LESSON_ID.fullmatch(value)):
        return value
    raise ParameterError(
        "lesson must be a lesson id: a lowercase letter or digit, then up to 40 of a-z, 0-9 "
        f"and '-' (got {_shown(value)})",
        "lesson",
    )


def check_step(value: object) -> int:
    """``value`` as a lesson step index, else :class:`ParameterError` naming ``step``."""
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_STEP:
        return value
    raise ParameterError(
        f"step must be a whole number in [0, {MAX_STEP}] (got {_shown(value)})", "step"
    )


def _check_robot(value: object, robots: Sequence[str] | None) -> str | None:
    if value is None:
        return None
    if not (isinstance(value, str) and ROBOT_NAME.fullmatch(value)):
        raise ParameterError(
            "robot must be a catalogue name: a letter or digit, then up to 63 letters, digits, "
            f"'_' or '-' (got {_shown(value)})",
            "robot",
        )
    if robots is not None:
        check("robot", value, choices=tuple(robots))
    return value


def _check_title(value: object) -> str | None:
    if value is None:
        return None
    if (
        isinstance(value, str)
        and len(value) <= MAX_TITLE
        and "<" not in value
        and ">" not in value
        and _bad_char(value) is None
    ):
        return value
    raise ParameterError(
        f"title must be plain text: at most {MAX_TITLE} characters, no control characters, "
        f"'<' or '>' (got {_shown(value)})",
        "title",
    )


def _floats(name: str, value: object, n: int, what: str) -> tuple[float, ...]:
    xs: tuple[float, ...] = ()
    if (
        isinstance(value, (list, tuple))
        and len(value) == n
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        xs = tuple(float(v) for v in value)
    if len(xs) != n or not all(math.isfinite(x) for x in xs):
        raise ParameterError(f"{name} must be {what} (got {_shown(value)})", name)
    return xs


def _check_position(value: object) -> tuple[float, float, float] | None:
    if value is None:
        return None
    what = f"3 finite numbers within {GIZMO_REACH:g} m"
    xs = _floats("gizmo_position", value, 3, what)
    if max(abs(x) for x in xs) > GIZMO_REACH:
        raise ParameterError(
            f"gizmo_position must be {what} (got {_shown(value)})", "gizmo_position"
        )
    return (xs[0], xs[1], xs[2])


def _check_wxyz(value: object) -> tuple[float, float, float, float] | None:
    if value is None:
        return None
    what = "4 finite numbers (w, x, y, z), not all zero"
    xs = _floats("gizmo_wxyz", value, 4, what)
    if not any(xs):
        raise ParameterError(f"gizmo_wxyz must be {what} (got {_shown(value)})", "gizmo_wxyz")
    return (xs[0], xs[1], xs[2], xs[3])


def _check_inputs(inputs: object) -> Mapping[str, Any]:
    """The inputs as a design stores them, in table order (see the module docstring)."""
    if not isinstance(inputs, Mapping):
        raise ParameterError(
            f"inputs must be an object of studio inputs (got {_shown(inputs)})", "inputs"
        )
    out: dict[str, Any] = {}
    for name, value in inputs.items():
        if not isinstance(name, str) or len(name) > TEXT_LIMIT or _bad_char(name):
            raise ParameterError(f"unknown studio input {_shown(name)}", "inputs")
        if name == "robot":
            raise ParameterError(
                "robot belongs in the design's 'robot' key, not in its inputs", "robot"
            )
        if isinstance(value, str):
            _plain(name, value)
        checked = check(name, value)  # the one table: refusals name the input and its range
        row = INPUTS[name]
        if row.kind == "flag":
            out[name] = checked
        elif row.kind == "choice":
            out[name] = value.strip()  # check() accepted a str
        elif row.text and isinstance(value, str):
            out[name] = value  # verbatim: the text box shows what was typed
        else:
            out[name] = float(checked)
    order = {name: i for i, name in enumerate(INPUTS)}
    return MappingProxyType(dict(sorted(out.items(), key=lambda kv: order[kv[0]])))


# -- the design ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Design:
    """One student's design, valid by construction (every field is checked on creation).

    Equal designs compare equal; a design is not hashable (its inputs are a mapping).
    """

    inputs: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    """Studio inputs by :data:`robolab.inputs.INPUTS` name, in table order: text-box inputs
    as typed (str) or as a float, sliders as floats, flags as bools, choices as the key or
    label given (stripped)."""
    robot: str | None = None
    """Catalogue name of the robot (None: the studio's default)."""
    lesson_id: str | None = None
    """Id of the open lesson (None: no lesson)."""
    step: int = 0
    """Index of the open lesson step, from 0."""
    title: str | None = None
    """What the student called the design (plain text, at most :data:`MAX_TITLE` chars)."""
    gizmo_position: tuple[float, float, float] | None = None
    """Gizmo target position [m] (arm studio in gizmo mode), or None."""
    gizmo_wxyz: tuple[float, float, float, float] | None = None
    """Gizmo target orientation as a quaternion (w, x, y, z) [-], or None."""
    version: int = VERSION
    """Format version (only :data:`VERSION` exists)."""

    def __post_init__(self) -> None:
        if type(self.version) is not int or self.version != VERSION:
            raise ParameterError(_version_message(self.version), "version")
        set_ = object.__setattr__  # frozen: normalise once, here
        set_(self, "inputs", _check_inputs(self.inputs))
        set_(self, "robot", _check_robot(self.robot, None))
        set_(self, "lesson_id", check_lesson_id(self.lesson_id))
        set_(self, "step", check_step(self.step))
        set_(self, "title", _check_title(self.title))
        set_(self, "gizmo_position", _check_position(self.gizmo_position))
        set_(self, "gizmo_wxyz", _check_wxyz(self.gizmo_wxyz))

    def values(self) -> dict[str, Any]:
        """The session's input dict of this design: the inputs, plus ``robot``,
        ``gizmo_position`` and ``gizmo_wxyz`` when the design has them."""
        out = dict(self.inputs)
        if self.robot is not None:
            out["robot"] = self.robot
        if self.gizmo_position is not None:
            out["gizmo_position"] = self.gizmo_position
        if self.gizmo_wxyz is not None:
            out["gizmo_wxyz"] = self.gizmo_wxyz
        return out

    def to_dict(self) -> dict[str, Any]:
        """The design as the JSON object of the format (keys in :data:`KEYS` order)."""
        return {
            "format": FORMAT,
            "version": self.version,
            "title": self.title,
            "robot": self.robot,
            "lesson": self.lesson_id,
            "step": self.step,
            "inputs": dict(self.inputs),
            "gizmo_position": None if self.gizmo_position is None else list(self.gizmo_position),
            "gizmo_wxyz": None if self.gizmo_wxyz is None else list(self.gizmo_wxyz),
        }

    def to_json(self, *, compact: bool = False) -> str:
        """The design as a JSON document (UTF-8 text, 2-space indent, trailing newline);
        ``compact``: on one line without spaces (the same document for :meth:`from_json`),
        what the class's live snapshots store: the indented form goes through the standard
        library's pure-Python encoder, ~10x slower, twice a second for every student."""
        if compact:
            text = json.dumps(
                self.to_dict(), separators=(",", ":"), ensure_ascii=False, allow_nan=False
            )
            return text + "\n"
        return json.dumps(self.to_dict(), indent=2, ensure_ascii=False, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, data: bytes | str, *, robots: Sequence[str] | None = None) -> Design:
        """Read a design document, or raise :class:`ParameterError` saying what is wrong.

        ``robots``, when given, are the robot names the studio offers (the robot must be one
        of them); otherwise any catalogue-like name is accepted. Pure: reading never
        changes anything, whatever the data.
        """
        return cls._from_obj(_parse(data), robots)

    @classmethod
    def _from_obj(cls, obj: Any, robots: Sequence[str] | None) -> Design:
        if not isinstance(obj, dict):
            raise ParameterError(f"a design must be a JSON object (got {_shown(obj)})")
        if "format" not in obj:
            raise ParameterError("not a robolab design: it has no 'format' key", "format")
        if obj["format"] != FORMAT:
            raise ParameterError(
                f"not a robolab design: format must be {FORMAT!r} (got {_shown(obj['format'])})",
                "format",
            )
        if "version" not in obj:
            raise ParameterError("a design must have a 'version' key", "version")
        version = obj["version"]
        if type(version) is not int or version != VERSION:
            raise ParameterError(_version_message(version), "version")
        missing = [k for k in KEYS if k not in obj]
        if missing:
            raise ParameterError(
                f"a design must have the key(s) {', '.join(map(repr, missing))}", missing[0]
            )
        extra = [k for k in obj if k not in KEYS]
        if extra:
            raise ParameterError(
                f"a design has unknown key(s) {', '.join(_shown(k) for k in extra[:5])} "
                f"(its keys are {', '.join(KEYS)})"
            )
        design = cls(
            inputs=obj["inputs"],
            robot=obj["robot"],
            lesson_id=obj["lesson"],
            step=obj["step"],
            title=obj["title"],
            gizmo_position=obj["gizmo_position"],
            gizmo_wxyz=obj["gizmo_wxyz"],
            version=version,
        )
        if robots is not None:
            _check_robot(design.robot, robots)
        return design


def _version_message(version: object) -> str:
    if type(version) is int and version > VERSION:
        return f"version must be {VERSION} (got {version}): the design was saved by a newer robolab"
    return f"version must be {VERSION} (got {_shown(version)})"


def design_from_values(
    values: Mapping[str, Any],
    lesson_id: str | None = None,
    step: int = 0,
    *,
    title: str | None = None,
) -> Design:
    """The design of a session's input dict (``Session.values()``) and its lesson state.

    ``robot``, ``gizmo_position`` and ``gizmo_wxyz`` go to their own fields; every other key
    must be a studio input that :func:`robolab.inputs.check` accepts.
    """
    inputs = {k: v for k, v in values.items() if k not in ("robot", "gizmo_position", "gizmo_wxyz")}
    pos = values.get("gizmo_position")
    wxyz = values.get("gizmo_wxyz")
    return Design(
        inputs=inputs,
        robot=values.get("robot"),
        lesson_id=lesson_id,
        step=step,
        title=title,
        gizmo_position=None if pos is None else tuple(pos),
        gizmo_wxyz=None if wxyz is None else tuple(wxyz),
    )


# -- parsing ---------------------------------------------------------------------------------


def _int(text: str) -> int | float:
    # Beyond 20 digits an int is no studio value; as a float it is refused with its field's
    # range (and Python's 4300-digit limit on int() is never reached).
    return int(text) if len(text) <= 20 else float(text)


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ParameterError(f"a design must not repeat the key {_shown(k)}")
        out[k] = v
    return out


def _parse(data: object) -> Any:
    """The JSON value of a document, after the size, encoding and shape limits."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        raw = bytes(data)
        if len(raw) > MAX_BYTES:
            raise ParameterError(
                f"a design must be at most {MAX_BYTES // 1024} KiB (got {len(raw)} bytes)"
            )
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ParameterError(
                f"a design must be UTF-8 text (invalid byte at position {exc.start})"
            ) from None
    elif isinstance(data, str):
        size = len(data.encode("utf-8", "surrogatepass"))
        if size > MAX_BYTES:
            raise ParameterError(
                f"a design must be at most {MAX_BYTES // 1024} KiB (got {size} bytes)"
            )
        text = data.removeprefix("\ufeff")
    else:
        raise ParameterError(f"a design must be JSON text (got {_shown(data)})")
    try:
        obj = json.loads(
            text,
            object_pairs_hook=_pairs,
            parse_int=_int,
            # NaN and Infinity become floats; the input's own check then refuses them
            # with its name and range.
            parse_constant=float,
        )
    except json.JSONDecodeError as exc:
        raise ParameterError(
            f"a design must be JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None
    except RecursionError:
        raise ParameterError(_DEPTH_MESSAGE) from None
    _scan(obj)
    return obj


_DEPTH_MESSAGE = f"a design must not nest arrays and objects more than {MAX_DEPTH} deep"


def _scan(obj: Any) -> None:
    """Refuse deep nesting and over-long or control-laden strings anywhere (iteratively)."""
    stack: list[tuple[Any, int, str]] = [(obj, 0, "the design")]
    while stack:
        value, depth, where = stack.pop()
        if isinstance(value, str):
            if len(value) > MAX_STRING:
                raise ParameterError(
                    f"{where} is too long: at most {MAX_STRING} characters (got {len(value)})"
                )
            _plain(where, value)
        elif isinstance(value, list):
            if depth >= MAX_DEPTH:
                raise ParameterError(_DEPTH_MESSAGE)
            stack.extend((v, depth + 1, f"{where}[{i}]") for i, v in enumerate(value))
        elif isinstance(value, dict):
            if depth >= MAX_DEPTH:
                raise ParameterError(_DEPTH_MESSAGE)
            for k, v in value.items():
                if len(k) > MAX_STRING:
                    raise ParameterError(
                        f"a key of {where} is too long: at most {MAX_STRING} characters "
                        f"(got {len(k)})"
                    )
                _plain(f"a key of {where}", k)
                # Top-level keys and inputs are named as they are: "title", "Kp".
                child = k if depth == 0 or where == "inputs" else f"{where}.{k}"
                stack.append((v, depth + 1, child))


# -- share codes -----------------------------------------------------------------------------


def new_code() -> str:
    """A fresh random share code like ``K7F-29Q`` (30 bits from :mod:`secrets`)."""
    s = "".join(secrets.choice(CODE_ALPHABET) for _ in range(_CODE_LENGTH))
    return f"{s[:3]}-{s[3:]}"


def normalise_code(text: object) -> str:
    """A share code as typed (any case, dash or space optional, O for 0, I or L for 1) in
    its canonical form ``K7F-29Q``; :class:`ParameterError` (field ``code``) otherwise."""
    if isinstance(text, str) and len(text) <= 32:
        s = "".join(text.split()).replace("-", "").upper().translate(_CODE_FIXES)
        if len(s) == _CODE_LENGTH and all(c in CODE_ALPHABET for c in s):
            return f"{s[:3]}-{s[3:]}"
    raise ParameterError(
        f"a share code is 6 letters and digits like K7F-29Q (got {_shown(text)})", "code"
    )
