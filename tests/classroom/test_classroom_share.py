"""Shared designs: the JSON format's round trip, every refusal, and share codes."""

from __future__ import annotations

import contextlib
import json
import math
import re
import string
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robolab.classroom import share
from robolab.classroom.share import (
    CODE_ALPHABET,
    KEYS,
    Design,
    design_from_values,
    new_code,
    normalise_code,
)
from robolab.errors import ParameterError
from robolab.inputs import INPUTS, Input, check

# -- strategies drawn from the one table -----------------------------------------------------


def _bound(x: float | None) -> float | None:
    return None if x is None or math.isinf(x) else x


def _number(row: Input) -> st.SearchStrategy[float]:
    low, high = _bound(row.low), _bound(row.high)
    return st.floats(
        min_value=low,
        max_value=high,
        exclude_min=low is not None and row.low_open,
        exclude_max=high is not None and row.high_open,
        allow_nan=False,
        allow_infinity=False,
    )


def _typed(x: float) -> st.SearchStrategy[str]:
    """Texts a student may type for the number x: repr, decimal comma, padding."""
    return st.sampled_from([repr(x), repr(x).replace(".", ","), f"  {x!r}\t", f"{x:.17g}"])


def _value(row: Input) -> st.SearchStrategy[Any]:
    if row.kind == "flag":
        return st.booleans()
    if row.kind == "choice":
        return st.sampled_from(row.keys + row.labels)
    if row.text:
        return st.one_of(_number(row), _number(row).flatmap(_typed))
    return _number(row)


_ROWS = [row for row in INPUTS.values() if row.name != "robot"]
_plain_text = st.text(
    alphabet=st.characters(
        blacklist_categories=("Cc", "Cf", "Cs", "Co", "Zl", "Zp"), blacklist_characters="<>"
    ),
    max_size=share.MAX_TITLE,
)
_finite = st.floats(-share.GIZMO_REACH, share.GIZMO_REACH, allow_nan=False)


@st.composite
def designs(draw: st.DrawFn) -> tuple[Design, dict[str, Any]]:
    """A valid design and the raw inputs it was made from."""
    rows = draw(st.lists(st.sampled_from(_ROWS), unique_by=lambda r: r.name, max_size=len(_ROWS)))
    raw = {row.name: draw(_value(row)) for row in rows}
    wxyz = draw(st.none() | st.tuples(_finite, _finite, _finite, _finite))
    if wxyz is not None and not any(wxyz):
        wxyz = (1.0, 0.0, 0.0, 0.0)
    d = Design(
        inputs=raw,
        robot=draw(st.none() | st.from_regex(share.ROBOT_NAME, fullmatch=True)),
        lesson_id=draw(st.none() | st.from_regex(share.LESSON_ID, fullmatch=True)),
        step=draw(st.integers(0, share.MAX_STEP)),
        title=draw(st.none() | _plain_text),
        gizmo_position=draw(st.none() | st.tuples(_finite, _finite, _finite)),
        gizmo_wxyz=wxyz,
    )
    return d, raw


def _bits(v: Any) -> Any:
    """A value with every float replaced by its exact bits (so -0.0 != 0.0)."""
    if isinstance(v, float):
        return ("float", v.hex())
    if isinstance(v, (tuple, list)):
        return tuple(_bits(x) for x in v)
    return (type(v).__name__, v)


# -- round trip ------------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(designs())
def test_compact_json_is_the_same_document(case: tuple[Design, dict[str, Any]]) -> None:
    """The compact form (live snapshots) reads back as the same design, on one line."""
    d, _raw = case
    text = d.to_json(compact=True)
    assert text.count("\n") == 1 and text.endswith("}\n") and ": " not in text.split('"')[0]
    assert json.loads(text) == json.loads(d.to_json())
    assert Design.from_json(text) == d


@settings(max_examples=300, deadline=None)
@given(designs())
def test_round_trip_is_bit_for_bit(case: tuple[Design, dict[str, Any]]) -> None:
    """to_json then from_json gives the same design: floats to the bit, texts verbatim."""
    d, raw = case
    text = d.to_json()
    back = Design.from_json(text)
    assert back == d
    assert {k: _bits(v) for k, v in back.values().items()} == {
        k: _bits(v) for k, v in d.values().items()
    }
    assert back.to_json() == text
    assert Design.from_json(text.encode("utf-8")) == d
    for name, value in raw.items():
        if INPUTS[name].text and isinstance(value, str):
            assert back.inputs[name] == value  # the text box shows what was typed


def test_json_layout_is_the_documented_one() -> None:
    """to_json writes the format tag, version, keys in order and inputs in table order."""
    d = Design(
        inputs={"Kp": "12,5", "overshoot_pct": 5, "full": "on", "controller": " PD "},
        robot="single_link",
        lesson_id="pd-zero",
        step=2,
        title="My PD",
    )
    obj = json.loads(d.to_json())
    assert list(obj) == list(KEYS)
    assert obj == {
        "format": "robolab-design",
        "version": 1,
        "title": "My PD",
        "robot": "single_link",
        "lesson": "pd-zero",
        "step": 2,
        "inputs": {"full": True, "overshoot_pct": 5.0, "controller": "PD", "Kp": "12,5"},
        "gizmo_position": None,
        "gizmo_wxyz": None,
    }
    assert list(obj["inputs"]) == ["full", "overshoot_pct", "controller", "Kp"]
    assert d.to_json().endswith("}\n")


def test_negative_zero_and_extreme_floats_survive() -> None:
    """-0.0, the smallest subnormal and the largest double keep their exact bits."""
    d = Design(
        inputs={"target_1": -0.0, "target_2": 5e-324, "target_3": 1.7976931348623157e308},
        gizmo_position=(-0.0, 0.1, 1 / 3),
    )
    back = Design.from_json(d.to_json())
    assert math.copysign(1.0, back.inputs["target_1"]) == -1.0
    assert back.inputs["target_2"] == 5e-324
    assert back.inputs["target_3"] == 1.7976931348623157e308
    assert back.gizmo_position is not None
    assert back.gizmo_position[2].hex() == (1 / 3).hex()


def test_values_and_design_from_values_invert() -> None:
    """design_from_values(Session-like dict).values() gives the dict back, robot and gizmo
    included; the lesson state goes to its own fields."""
    values = {
        "preset": "handbook",
        "J_m": "3.5e-5",
        "overshoot_pct": 5.0,
        "settling_time": "0.2",
        "full": True,
        "arm_controller": "Computed torque",
        "target_1": 12.5,
        "robot": "planar_2r",
        "gizmo_position": (0.3, 0.0, 0.5),
        "gizmo_wxyz": (1.0, 0.0, 0.0, 0.0),
    }
    d = design_from_values(values, "pd-zero", 3, title="t")
    assert d.values() == values
    assert (d.robot, d.lesson_id, d.step, d.title) == ("planar_2r", "pd-zero", 3, "t")
    assert "robot" not in d.inputs
    assert design_from_values({}, None, 0).values() == {}


def test_from_json_checks_robot_against_the_studio() -> None:
    """With robots=..., a catalogue-like name the studio does not offer is refused."""
    text = Design(robot="panda").to_json()
    assert Design.from_json(text, robots=("panda", "ur5")).robot == "panda"
    with pytest.raises(ParameterError) as exc:
        Design.from_json(text, robots=("ur5",))
    assert str(exc.value) == "robot must be one of ur5 (got 'panda')"
    assert exc.value.field == "robot"


def test_a_design_made_directly_is_checked_too() -> None:
    """Design(...) refuses what from_json refuses (a Design is valid by construction)."""
    with pytest.raises(ParameterError) as exc:
        Design(inputs={"R": 0})
    assert str(exc.value) == _checked("R", 0)
    with pytest.raises(ParameterError) as exc:
        Design(version=2)
    assert str(exc.value) == "version must be 1 (got 2): the design was saved by a newer robolab"
    with pytest.raises(ParameterError) as exc:
        Design(title="x" * 81)
    assert str(exc.value) == (
        "title must be plain text: at most 80 characters, no control characters, '<' or '>' "
        "(got 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx…')"
    )


# -- refusals --------------------------------------------------------------------------------


def _doc(**changes: Any) -> dict[str, Any]:
    base = json.loads(Design(inputs={"Kp": "10", "overshoot_pct": 5.0}, step=1).to_json())
    for k, v in changes.items():
        if k.startswith("inputs."):
            base["inputs"][k.split(".", 1)[1]] = v
        elif v is _DELETE:
            del base[k]
        else:
            base[k] = v
    return base


_DELETE = object()
_KEYS_TEXT = "format, version, title, robot, lesson, step, inputs, gizmo_position, gizmo_wxyz"


def _checked(name: str, value: Any) -> str:
    """The message robolab.inputs.check gives for this input and value (the one table)."""
    with pytest.raises(ParameterError) as exc:
        check(name, value)
    return str(exc.value)


def _j(obj: Any) -> str:
    return json.dumps(obj, allow_nan=True)


REFUSALS: list[tuple[str, bytes | str, str]] = [
    ("too big", b" " * (64 * 1024 + 1), "a design must be at most 64 KiB (got 65537 bytes)"),
    (
        "too big as text",
        "x" * 100_000,
        "a design must be at most 64 KiB (got 100000 bytes)",
    ),
    (
        "not utf-8",
        b'{"format": "\xff"}',
        "a design must be UTF-8 text (invalid byte at position 12)",
    ),
    (
        "not json",
        "{format",
        "a design must be JSON (Expecting property name enclosed in double quotes at line 1 "
        "column 2)",
    ),
    ("empty", "", "a design must be JSON (Expecting value at line 1 column 1)"),
    ("an array", "[]", "a design must be a JSON object (got [])"),
    ("a number", "5", "a design must be a JSON object (got 5)"),
    ("no format", _j({"version": 1}), "not a robolab design: it has no 'format' key"),
    (
        "wrong format",
        _j(_doc(format="robolab-lesson")),
        "not a robolab design: format must be 'robolab-design' (got 'robolab-lesson')",
    ),
    ("no version", _j({"format": "robolab-design"}), "a design must have a 'version' key"),
    (
        "newer version",
        _j(_doc(version=2)),
        "version must be 1 (got 2): the design was saved by a newer robolab",
    ),
    ("version as text", _j(_doc(version="1")), "version must be 1 (got '1')"),
    ("version as float", _j(_doc(version=1.0)), "version must be 1 (got 1.0)"),
    ("version as bool", _j(_doc(version=True)), "version must be 1 (got True)"),
    ("missing key", _j(_doc(title=_DELETE)), "a design must have the key(s) 'title'"),
    (
        "missing keys",
        _j(_doc(title=_DELETE, gizmo_wxyz=_DELETE)),
        "a design must have the key(s) 'title', 'gizmo_wxyz'",
    ),
    (
        "extra key",
        _j(_doc(evil=1)),
        f"a design has unknown key(s) 'evil' (its keys are {_KEYS_TEXT})",
    ),
    (
        "repeated key",
        _j(_doc())[:-1] + ', "step": 2}',
        "a design must not repeat the key 'step'",
    ),
    (
        "input out of range",
        _j(_doc(**{"inputs.overshoot_pct": 75})),
        _checked("overshoot_pct", 75),
    ),
    (
        "text input not a number",
        _j(_doc(**{"inputs.Kp": "abc"})),
        _checked("Kp", "abc"),
    ),
    (
        "script in a text input",
        _j(_doc(**{"inputs.Kp": "<script>alert(1)</script>"})),
        _checked("Kp", "<script>alert(1)</script>"),
    ),
    (
        "NaN",
        _j(_doc(**{"inputs.overshoot_pct": math.nan})),
        _checked("overshoot_pct", math.nan),
    ),
    (
        "Infinity",
        _j(_doc(**{"inputs.Kp": math.inf})),
        _checked("Kp", math.inf),
    ),
    (
        "overflowing float",
        _j(_doc(inputs={})).replace('"inputs": {}', '"inputs": {"settling_time": 1e400}'),
        _checked("settling_time", math.inf),
    ),
    (
        "huge int",
        _j(_doc(**{"inputs.Kp": 10**30})),
        _checked("Kp", 1e30),
    ),
    (
        "huge literal",
        '{"format": "robolab-design", "version": ' + "9" * 5000 + "}",
        "version must be 1 (got inf)",
    ),
    (
        "unknown input",
        _j(_doc(**{"inputs.evil": 1})),
        "unknown studio input 'evil'",
    ),
    (
        "robot inside inputs",
        _j(_doc(**{"inputs.robot": "panda"})),
        "robot belongs in the design's 'robot' key, not in its inputs",
    ),
    (
        "bad choice",
        _j(_doc(**{"inputs.controller": "PIDD"})),
        _checked("controller", "PIDD"),
    ),
    (
        "flag not a flag",
        _j(_doc(**{"inputs.full": "maybe"})),
        _checked("full", "maybe"),
    ),
    (
        "list as an input",
        _j(_doc(**{"inputs.Kp": [1]})),
        _checked("Kp", [1]),
    ),
    (
        "inputs not an object",
        _j(_doc(inputs=[])),
        "inputs must be an object of studio inputs (got [])",
    ),
    (
        "robot as a path",
        _j(_doc(robot="../../etc/passwd")),
        "robot must be a catalogue name: a letter or digit, then up to 63 letters, digits, '_' "
        "or '-' (got '../../etc/passwd')",
    ),
    (
        "robot as markup",
        _j(_doc(robot="<script>")),
        "robot must be a catalogue name: a letter or digit, then up to 63 letters, digits, '_' "
        "or '-' (got '<script>')",
    ),
    (
        "robot as a number",
        _j(_doc(robot=7)),
        "robot must be a catalogue name: a letter or digit, then up to 63 letters, digits, '_' "
        "or '-' (got 7)",
    ),
    (
        "bad lesson id",
        _j(_doc(lesson="PD Zero")),
        "lesson must be a lesson id: a lowercase letter or digit, then up to 40 of a-z, 0-9 and "
        "'-' (got 'PD Zero')",
    ),
    ("negative step", _j(_doc(step=-1)), "step must be a whole number in [0, 999] (got -1)"),
    ("huge step", _j(_doc(step=1000)), "step must be a whole number in [0, 999] (got 1000)"),
    ("fractional step", _j(_doc(step=1.5)), "step must be a whole number in [0, 999] (got 1.5)"),
    ("step as bool", _j(_doc(step=True)), "step must be a whole number in [0, 999] (got True)"),
    ("step as text", _j(_doc(step="2")), "step must be a whole number in [0, 999] (got '2')"),
    (
        "tab in title",
        _j(_doc(title="a\tb")),
        "title must be plain text: at most 80 characters, no control characters, '<' or '>' "
        "(got 'a\\tb')",
    ),
    (
        "script title",
        _j(_doc(title="<script>alert(1)</script>")),
        "title must be plain text: at most 80 characters, no control characters, '<' or '>' "
        "(got '<script>alert(1)</script>')",
    ),
    (
        "title as number",
        _j(_doc(title=3)),
        "title must be plain text: at most 80 characters, no control characters, '<' or '>' "
        "(got 3)",
    ),
    (
        "bidi override in title",
        _j(_doc(title="Ana\u202egnp.exe")),
        "title must not contain control or invisible characters (got U+202E)",
    ),
    (
        "control character in a text input",
        _j(_doc(**{"inputs.Kp": "1\u0007"})),
        "Kp must not contain control or invisible characters (got U+0007)",
    ),
    (
        "NUL in a key",
        _j(_doc(**{"inputs.K\u0000p": 1})),
        "a key of inputs must not contain control or invisible characters (got U+0000)",
    ),
    (
        "lone surrogate",
        '{"format": "robolab-design", "version": 1, "title": "\\ud800"}',
        "title must not contain control or invisible characters (got U+D800)",
    ),
    (
        "long string",
        _j(_doc(**{"inputs.Kp": "1" * 300})),
        "Kp is too long: at most 256 characters (got 300)",
    ),
    (
        "long key",
        _j(_doc(**{"inputs." + "k" * 300: 1})),
        "a key of inputs is too long: at most 256 characters (got 300)",
    ),
    (
        "a 60k-character string",
        _j(_doc(title="a" * 60_000)),
        "title is too long: at most 256 characters (got 60000)",
    ),
    (
        "deep nesting",
        "[" * 60_000,
        "a design must not nest arrays and objects more than 3 deep",
    ),
    (
        "nesting inside an input",
        _j(_doc(**{"inputs.Kp": [[[1]]]})),
        "a design must not nest arrays and objects more than 3 deep",
    ),
    (
        "short gizmo position",
        _j(_doc(gizmo_position=[0, 0])),
        "gizmo_position must be 3 finite numbers within 100 m (got [0, 0])",
    ),
    (
        "far gizmo position",
        _j(_doc(gizmo_position=[1000, 0, 0])),
        "gizmo_position must be 3 finite numbers within 100 m (got [1000, 0, 0])",
    ),
    (
        "NaN gizmo position",
        _j(_doc(gizmo_position=[math.nan, 0, 0])),
        "gizmo_position must be 3 finite numbers within 100 m (got [nan, 0, 0])",
    ),
    (
        "zero quaternion",
        _j(_doc(gizmo_wxyz=[0, 0, 0, 0])),
        "gizmo_wxyz must be 4 finite numbers (w, x, y, z), not all zero (got [0, 0, 0, 0])",
    ),
    (
        "quaternion of text",
        _j(_doc(gizmo_wxyz=["1", 0, 0, 0])),
        "gizmo_wxyz must be 4 finite numbers (w, x, y, z), not all zero (got a list)",
    ),
]


@pytest.mark.parametrize(
    ("data", "message"), [r[1:] for r in REFUSALS], ids=[r[0] for r in REFUSALS]
)
def test_from_json_refuses_with_a_clear_message(data: bytes | str, message: str) -> None:
    """Every malformed or hostile document is refused with its exact message."""
    with pytest.raises(ParameterError) as exc:
        Design.from_json(data)
    assert str(exc.value) == message


@pytest.mark.parametrize("name", [r.name for r in _ROWS])
def test_input_refusals_name_the_input_and_its_range(name: str) -> None:
    """A refused input gives the table's own message (its name, range, unit) and field."""
    row = INPUTS[name]
    bad: Any = "x" if row.kind == "number" else 7
    with pytest.raises(ParameterError) as exc:
        Design.from_json(_j(_doc(**{f"inputs.{name}": bad})))
    assert str(exc.value) == _checked(name, bad)
    assert exc.value.field == name
    assert row.what in str(exc.value)
    if row.kind == "number" and row.low is not None and math.isfinite(row.low):
        assert f"{row.low:g}, " in str(exc.value)


def test_from_json_refuses_non_text() -> None:
    """Only bytes or str are read."""
    with pytest.raises(ParameterError) as exc:
        Design.from_json(5)  # type: ignore[arg-type]
    assert str(exc.value) == "a design must be JSON text (got 5)"


def test_a_byte_order_mark_is_accepted() -> None:
    """A file saved with a UTF-8 BOM (Windows editors) still reads."""
    d = Design(inputs={"Kp": "2"})
    assert Design.from_json(b"\xef\xbb\xbf" + d.to_json().encode()) == d
    assert Design.from_json("\ufeff" + d.to_json()) == d


def test_every_table_label_is_a_valid_choice_in_a_file() -> None:
    """No choice key or label of the table contains a character the format refuses."""
    for row in INPUTS.values():
        for k, label in row.choices:
            for value in (k, label):
                d = Design(inputs={row.name: value})
                assert Design.from_json(d.to_json()).inputs[row.name] == value


def test_constants_match_their_sources() -> None:
    """The lesson-id pattern and the gizmo reach are the lessons' and the arm studio's."""
    from robolab.lessons import parser

    assert share.LESSON_ID.pattern == parser.ID_PATTERN.pattern
    import robolab

    # Read, not imported: the arm studio's modules need viser, this package must not.
    app = Path(robolab.__file__).parent / "app"
    sources = "".join(f.read_text("utf-8") for f in sorted(app.rglob("*.py")))
    assert f"gizmo position must be 3 finite numbers within {share.GIZMO_REACH:g} m" in sources
    assert f"np.abs(pos).max() > {share.GIZMO_REACH:g}" in sources


# -- share codes -----------------------------------------------------------------------------


def test_new_code_shape_and_alphabet() -> None:
    """Codes are XXX-XXX over Crockford's alphabet, every symbol used in every position."""
    codes = [new_code() for _ in range(2000)]
    assert all(re.fullmatch(r"[0-9A-HJKMNP-TV-Z]{3}-[0-9A-HJKMNP-TV-Z]{3}", c) for c in codes)
    assert set(CODE_ALPHABET).isdisjoint("ILOU")
    for pos in (0, 1, 2, 4, 5, 6):
        assert {c[pos] for c in codes} == set(CODE_ALPHABET)


@pytest.mark.parametrize(
    ("typed", "code"),
    [
        ("K7F-29Q", "K7F-29Q"),
        ("k7f29q", "K7F-29Q"),
        ("  k7f 29q\n", "K7F-29Q"),
        ("KO1-ILZ", "K01-11Z"),
        ("ko1il z", "K01-11Z"),
        ("000-000", "000-000"),
    ],
)
def test_normalise_code_accepts_what_people_type(typed: str, code: str) -> None:
    """Case, a missing dash, spaces and O/0, I/1, L/1 confusions are forgiven."""
    assert normalise_code(typed) == code


@pytest.mark.parametrize(
    ("typed", "shown"),
    [
        ("K7F-29", "'K7F-29'"),
        ("K7F-29QQ", "'K7F-29QQ'"),
        ("K7U-29Q", "'K7U-29Q'"),
        ("", "''"),
        ("<script>", "'<script>'"),
        ("K7F_29Q", "'K7F_29Q'"),
        ("x" * 100_000, repr("x" * 40 + "…")),
        (None, "None"),
        (729, "729"),
    ],
)
def test_normalise_code_refuses_anything_else(typed: object, shown: str) -> None:
    """Wrong length, U, punctuation, markup, huge input and non-text are refused."""
    with pytest.raises(ParameterError) as exc:
        normalise_code(typed)
    assert str(exc.value) == f"a share code is 6 letters and digits like K7F-29Q (got {shown})"
    assert exc.value.field == "code"


@given(st.text(alphabet=string.printable, max_size=12))
def test_normalise_code_is_idempotent(text: str) -> None:
    """A normalised code normalises to itself; anything else is refused, never mangled."""
    try:
        code = normalise_code(text)
    except ParameterError:
        return
    assert normalise_code(code) == code
    assert re.fullmatch(r"[0-9A-HJKMNP-TV-Z]{3}-[0-9A-HJKMNP-TV-Z]{3}", code)


# -- fuzzing ---------------------------------------------------------------------------------

_json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=20)
    | st.sampled_from(["robolab-design", "Kp", "inputs", "<script>", "\u202e", "1e999"]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_arbitrary_bytes_are_refused_cleanly(data: bytes) -> None:
    """Random bytes give a Design or a ParameterError, never another exception."""
    with contextlib.suppress(ParameterError):
        Design.from_json(data)


@settings(max_examples=500, deadline=None)
@given(
    st.sampled_from([*KEYS, "inputs.Kp", "inputs.controller", "inputs.full", "inputs.x"]),
    _json_values,
)
def test_one_mutated_value_is_refused_cleanly(key: str, value: Any) -> None:
    """A valid document with any one value replaced by any JSON value gives a Design or a
    ParameterError, never another exception; what it accepts round-trips."""
    text = json.dumps(_doc(**{key: value}), allow_nan=True)
    try:
        d = Design.from_json(text)
    except ParameterError:
        return
    assert Design.from_json(d.to_json()) == d
