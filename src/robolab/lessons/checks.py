"""A small, safe expression language for lesson checks.

A lesson step's check is one expression such as
``controller == "PD" and result.overshoot > 0.12 and approx(spec.zeta, 0.690107)``.
It is parsed with :mod:`ast` and only a whitelist of nodes is accepted: literals, names and
dotted names of the check namespace, comparisons, ``and``/``or``/``not``, arithmetic on
numbers, ``**`` with a literal exponent of at most :data:`MAX_EXPONENT` and calls of the
functions in :data:`FUNCTIONS` with their number of arguments. Nothing is passed to ``eval``;
attribute access is a lookup in plain dictionaries, so a check can never reach Python
objects, the file system or the network. Size is bounded too: at most :data:`MAX_LENGTH`
characters and :data:`MAX_DEPTH` levels of nesting, and arithmetic refuses text (``"a" *
10**9`` would be a gigabyte). Lesson files are authored by instructors, but the rule holds
anyway.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import RobolabError

__all__ = [
    "FUNCTIONS",
    "MAX_DEPTH",
    "MAX_EXPONENT",
    "MAX_LENGTH",
    "Check",
    "CheckError",
    "compile_check",
]

MAX_LENGTH = 500
"""Longest check expression accepted [characters]."""

MAX_DEPTH = 32
"""Deepest nesting of a check's syntax tree accepted [levels]."""

MAX_EXPONENT = 100
"""Largest absolute value of the literal exponent of ``**``."""


class CheckError(RobolabError):
    """A lesson check is malformed, uses an unknown name, or fails to evaluate."""


def _approx(a: float, b: float, rel: float = 1e-3, abs_: float = 0.0) -> bool:
    return math.isclose(float(a), float(b), rel_tol=float(rel), abs_tol=float(abs_))


FUNCTIONS: dict[str, Callable[..., Any]] = {
    "abs": abs,
    "min": min,
    "max": max,
    "round": round,
    "approx": _approx,
    "isfinite": math.isfinite,
}
"""Functions a check may call: approx(a, b, rel=1e-3) is math.isclose with a relative tolerance."""

_ARITY: dict[str, tuple[int, int]] = {
    "abs": (1, 1),
    "min": (2, 8),
    "max": (2, 8),
    "round": (1, 2),
    "approx": (2, 2),
    "isfinite": (1, 1),
}
"""(fewest, most) positional arguments of each function."""

_BINOPS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}
_CMPOPS: dict[type, Callable[[Any, Any], bool]] = {
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
}


class _Missing(Exception):
    """A name exists in the language but has no value now (e.g. no valid design yet)."""


def _literal_number(node: ast.AST) -> float | None:
    """The value of a number literal, optionally signed (``2``, ``-0.5``), else None."""
    sign = 1.0
    while isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        sign = -sign if isinstance(node.op, ast.USub) else sign
        node = node.operand
    value = node.value if isinstance(node, ast.Constant) else None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return sign * float(value)
    return None


def _validate(node: ast.AST, names: frozenset[str] | None, depth: int = 0) -> None:
    if depth > MAX_DEPTH:
        raise CheckError(f"a check must nest at most {MAX_DEPTH} levels deep")
    deeper = depth + 1
    if isinstance(node, ast.Expression):
        _validate(node.body, names, deeper)
    elif isinstance(node, ast.BoolOp):
        for v in node.values:
            _validate(v, names, deeper)
    elif isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, (ast.Not, ast.USub, ast.UAdd)):
            raise CheckError(f"operator {type(node.op).__name__} is not allowed in a check")
        _validate(node.operand, names, deeper)
    elif isinstance(node, ast.BinOp):
        if isinstance(node.op, ast.Pow):
            e = _literal_number(node.right)
            if e is None or not abs(e) <= MAX_EXPONENT:
                raise CheckError(
                    f"the exponent of ** must be a number from -{MAX_EXPONENT} to "
                    f"{MAX_EXPONENT} (got {ast.unparse(node.right)})"
                )
        elif type(node.op) not in _BINOPS:
            raise CheckError(f"operator {type(node.op).__name__} is not allowed in a check")
        for side in (node.left, node.right):
            if isinstance(side, ast.Constant) and isinstance(side.value, str):
                raise CheckError(f"arithmetic needs numbers (got {side.value!r})")
        _validate(node.left, names, deeper)
        _validate(node.right, names, deeper)
    elif isinstance(node, ast.Compare):
        for op in node.ops:
            if type(op) not in _CMPOPS:
                raise CheckError(f"comparison {type(op).__name__} is not allowed in a check")
        _validate(node.left, names, deeper)
        for c in node.comparators:
            _validate(c, names, deeper)
    elif isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            raise CheckError(
                "a check may only call "
                + ", ".join(sorted(FUNCTIONS))
                + f" (got {ast.unparse(node.func)})"
            )
        fn = node.func.id
        for a in node.args:
            _validate(a, names, deeper)
        lo, hi = _ARITY[fn]
        if not lo <= len(node.args) <= hi:
            want = str(lo) if lo == hi else f"{lo} to {hi}"
            raise CheckError(f"{fn} takes {want} arguments (got {len(node.args)})")
        for k in node.keywords:
            if k.arg not in ("rel", "abs_"):
                raise CheckError(f"unknown keyword {k.arg!r} in a check call")
            if fn != "approx":
                raise CheckError(f"only approx takes the keyword {k.arg!r} (got it in {fn})")
            _validate(k.value, names, deeper)
    elif isinstance(node, (ast.Name, ast.Attribute)):
        dotted = _dotted(node)
        if names is not None and dotted not in names:
            raise CheckError(f"unknown name {dotted!r} in a check")
    elif isinstance(node, ast.Constant):
        if not isinstance(node.value, (int, float, str, bool)) or node.value is None:
            raise CheckError(f"constant {node.value!r} is not allowed in a check")
    else:
        raise CheckError(f"{type(node).__name__} is not allowed in a check")


def _dotted(node: ast.AST) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return _dotted(node.value) + "." + node.attr
    raise CheckError(f"{ast.unparse(node)} is not a name")


def _eval(node: ast.AST, ns: Mapping[str, Any]) -> Any:
    if isinstance(node, ast.Expression):
        return _eval(node.body, ns)
    if isinstance(node, ast.BoolOp):
        if isinstance(node.op, ast.And):
            return all(bool(_eval(v, ns)) for v in node.values)
        return any(bool(_eval(v, ns)) for v in node.values)
    if isinstance(node, ast.UnaryOp):
        v = _eval(node.operand, ns)
        if isinstance(node.op, ast.Not):
            return not v
        return -v if isinstance(node.op, ast.USub) else +v
    if isinstance(node, ast.BinOp):
        a, b = _eval(node.left, ns), _eval(node.right, ns)
        for v in (a, b):
            if not isinstance(v, (int, float)):
                raise TypeError(f"arithmetic needs numbers (got {v!r})")
        if isinstance(node.op, ast.Pow):
            # float pow: 10**10**10 cannot build a huge integer; overflow raises.
            return math.pow(float(a), float(b))
        return _BINOPS[type(node.op)](a, b)
    if isinstance(node, ast.Compare):
        left = _eval(node.left, ns)
        for op, comp in zip(node.ops, node.comparators, strict=True):
            right = _eval(comp, ns)
            if not _CMPOPS[type(op)](left, right):
                return False
            left = right
        return True
    if isinstance(node, ast.Call):
        func = node.func
        assert isinstance(func, ast.Name)  # _validate admits calls of FUNCTIONS by name only
        fn = FUNCTIONS[func.id]
        args = [_eval(a, ns) for a in node.args]
        kwargs = {str(k.arg): _eval(k.value, ns) for k in node.keywords}
        return fn(*args, **kwargs)
    if isinstance(node, (ast.Name, ast.Attribute)):
        key = _dotted(node)
        if key not in ns:
            raise _Missing(key)
        value = ns[key]
        if value is None:
            raise _Missing(key)
        return value
    if isinstance(node, ast.Constant):
        return node.value
    raise CheckError(f"{type(node).__name__} is not allowed in a check")  # pragma: no cover


@dataclass(frozen=True)
class Check:
    """A validated check expression; call :meth:`passes` with a namespace."""

    source: str
    """The expression as written in the lesson file."""
    tree: ast.Expression
    """Its validated syntax tree."""

    def names(self) -> frozenset[str]:
        """Dotted names the check reads."""
        out = set()
        for node in ast.walk(self.tree):
            if isinstance(node, (ast.Name, ast.Attribute)):
                try:
                    d = _dotted(node)
                except CheckError:
                    continue
                if isinstance(node, ast.Name) and node.id in FUNCTIONS:
                    continue
                out.add(d)
        # keep only maximal dotted names (drop "result" when "result.overshoot" is present)
        return frozenset(n for n in out if not any(o.startswith(n + ".") for o in out))

    def passes(self, namespace: Mapping[str, Any]) -> bool:
        """True when the check holds; False when it fails or a value it needs is missing."""
        try:
            return bool(_eval(self.tree, namespace))
        except _Missing:
            return False
        except (ArithmeticError, TypeError, ValueError) as exc:
            raise CheckError(f"check {self.source!r} failed to evaluate: {exc}") from None


def compile_check(source: str, names: frozenset[str] | None = None) -> Check:
    """Parse and validate a check; ``names`` (if given) is the set of dotted names allowed."""
    text = source.strip()
    if not text:
        raise CheckError("a check must not be empty")
    if len(text) > MAX_LENGTH:
        raise CheckError(f"a check must be at most {MAX_LENGTH} characters (got {len(text)})")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise CheckError(f"check {text!r} is not a valid expression: {exc.msg}") from None
    except (RecursionError, MemoryError):
        raise CheckError(f"a check must nest at most {MAX_DEPTH} levels deep") from None
    _validate(tree, names)
    return Check(text, tree)
