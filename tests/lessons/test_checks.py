"""The lesson check language: what it accepts, what it refuses, how it evaluates."""

from __future__ import annotations

import pytest

from robolab.lessons import NAMES, CheckError, compile_check

NS = {"controller": "PD", "result.overshoot": 0.1267, "spec.zeta": 0.690107, "gains.Kd": None}


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ('controller == "PD"', True),
        ('controller == "PID"', False),
        ("result.overshoot > 0.12 and result.overshoot < 0.13", True),
        ("0.12 < result.overshoot < 0.125", False),
        ("approx(spec.zeta, 0.69, rel=1e-3)", True),
        ("not approx(spec.zeta, 0.5)", True),
        ("abs(result.overshoot - 0.05) > 0.07", True),
        ("max(result.overshoot, 0.2) == 0.2", True),
        ("-result.overshoot < 0", True),
        ("result.overshoot * 100 >= 12.6", True),
    ],
)
def test_checks_evaluate_like_python(source, expected):
    """Allowed expressions give the value Python would."""
    assert compile_check(source, frozenset(NS)).passes(NS) is expected


def test_a_missing_value_makes_the_check_not_pass():
    """A name without a value now (None or absent) gives False, not an error."""
    assert compile_check("gains.Kd > 0").passes(NS) is False
    assert compile_check("result.settling_time < 1").passes(NS) is False


@pytest.mark.parametrize(
    ("source", "message"),
    [
        (
            "__import__('os').system('ls')",
            "a check may only call abs, approx, isfinite, max, min, round "
            "(got __import__('os').system)",
        ),
        (
            "open('/etc/passwd')",
            "a check may only call abs, approx, isfinite, max, min, round (got open)",
        ),
        ("result.overshoot.__class__", "unknown name 'result.overshoot.__class__' in a check"),
        ("[x for x in ()]", "ListComp is not allowed in a check"),
        ("lambda: 1", "Lambda is not allowed in a check"),
        ("2 ** 1000000", "the exponent of ** must be a number from -100 to 100 (got 1000000)"),
        ("10**10**10", "the exponent of ** must be a number from -100 to 100 (got 10 ** 10)"),
        (
            "2 ** spec.zeta > 1",
            "the exponent of ** must be a number from -100 to 100 (got spec.zeta)",
        ),
        ("result[0] > 1", "Subscript is not allowed in a check"),
        ("{1: 2}", "Dict is not allowed in a check"),
        ("(x := 1)", "NamedExpr is not allowed in a check"),
        ("f'{spec.zeta}'", "JoinedStr is not allowed in a check"),
        ("spec.zeta.real > 0", "unknown name 'spec.zeta.real' in a check"),
        ("().__class__", "() is not a name"),
        (
            "'a'.upper() == 'A'",
            "a check may only call abs, approx, isfinite, max, min, round (got 'a'.upper)",
        ),
        ("import os", "check 'import os' is not a valid expression: invalid syntax"),
        ("'ab' * 400000000 == 'x'", "arithmetic needs numbers (got 'ab')"),
        ("not " * 40 + "full", "a check must nest at most 32 levels deep"),
        ("min(1)", "min takes 2 to 8 arguments (got 1)"),
        ("approx(spec.zeta)", "approx takes 2 arguments (got 1)"),
        ("abs(spec.zeta, rel=1)", "only approx takes the keyword 'rel' (got it in abs)"),
        ("max(*[1, 2])", "Starred is not allowed in a check"),
        ("spec.zeta if True else 1", "IfExp is not allowed in a check"),
        ("controller in 'PD'", "comparison In is not allowed in a check"),
        ("(1).real", "1 is not a name"),
        ("approx(spec.zeta, 1, tol=2)", "unknown keyword 'tol' in a check call"),
        ("", "a check must not be empty"),
        ("x" * 501, "a check must be at most 500 characters (got 501)"),
        ("spec.zeta >", "check 'spec.zeta >' is not a valid expression: invalid syntax"),
        ("nosuch.name > 1", "unknown name 'nosuch.name' in a check"),
    ],
)
def test_unsafe_or_malformed_checks_are_refused(source, message):
    """Anything outside the whitelist raises CheckError with a message saying what."""
    with pytest.raises(CheckError) as info:
        compile_check(source, NAMES)
    assert str(info.value) == message


def test_evaluation_errors_name_the_check():
    """A division by zero inside a check raises CheckError quoting the check."""
    c = compile_check("spec.zeta / 0 > 1", frozenset(NS))
    with pytest.raises(CheckError) as info:
        c.passes(NS)
    assert str(info.value) == "check 'spec.zeta / 0 > 1' failed to evaluate: float division by zero"


def test_powers_are_float_powers_within_bounds():
    """``**`` with a literal exponent evaluates as a float power; an overflow is a CheckError."""
    ns = {"spec.wn": 3.0}
    assert compile_check("spec.wn ** 2 == 9", frozenset(ns)).passes(ns) is True
    assert compile_check("spec.wn ** -1 < 0.34", frozenset(ns)).passes(ns) is True
    big = compile_check("(spec.wn * 1e300) ** 100 > 1", frozenset(ns))
    with pytest.raises(CheckError) as info:
        big.passes(ns)
    assert str(info.value) == (
        "check '(spec.wn * 1e300) ** 100 > 1' failed to evaluate: math range error"
    )


def test_arithmetic_on_text_values_fails_cleanly():
    """A name holding text in arithmetic raises CheckError, never builds a huge string."""
    ns = {"controller": "PD"}
    c = compile_check("controller * 1000000000 == 'x'", frozenset(ns))
    with pytest.raises(CheckError) as info:
        c.passes(ns)
    assert str(info.value) == (
        "check \"controller * 1000000000 == 'x'\" failed to evaluate: arithmetic needs "
        "numbers (got 'PD')"
    )


def test_names_lists_what_a_check_reads():
    """Check.names() gives the dotted names, not the functions."""
    c = compile_check('approx(spec.zeta, 0.7) and controller == "PD"')
    assert c.names() == frozenset({"spec.zeta", "controller"})
