"""Math in lesson text: where markdown-it finds it, the MathML it becomes, and bad TeX."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from robolab.lessons import render_math, tex_to_mathml
from robolab.lessons.markdown import find_math, normalize
from robolab.lessons.mathml import DISPLAY_STYLE, MathError, MathWarning, escape_text

NS = 'xmlns="http://www.w3.org/1998/Math/MathML"'


def test_tex_to_mathml_gives_one_line_of_mathml():
    """A fragment becomes a <math> element; display=True makes it a block."""
    assert tex_to_mathml("x^2") == (
        f'<math {NS} display="inline"><mrow><msup><mi>x</mi><mn>2</mn></msup></mrow></math>'
    )
    assert (
        tex_to_mathml("x", display=True)
        == f'<math {NS} display="block"><mrow><mi>x</mi></mrow></math>'
    )


def test_mathml_text_is_safe_inside_markdown():
    """ASCII punctuation in the MathML's text is an entity, so Markdown cannot see * _ |."""
    out = tex_to_mathml(r"\text{a_b*c|d}")
    assert "<mtext>a&#95;b&#42;c&#124;d</mtext>" in out
    assert escape_text("&#x003B6; <*>") == "&#x003B6; &#60;&#42;&#62;"
    ET.fromstring(out)  # still well-formed XML


@pytest.mark.parametrize(
    ("tex", "reason"),
    [
        (r"\frac{1}", "a fraction is missing a part (1 of 2)"),
        (r"\frac{a", "unbalanced braces: 1 '{' not closed"),
        ("a}", "unbalanced braces: a '}' closes nothing"),
        (r"\notacommand x", r"unknown command \notacommand"),
        ("x^", "a ^ or _ has nothing after it"),
        (r"\sqrt", "it ends too early (a command or a group is missing its argument)"),
        (r"\left( a", r"a \left has no \right (or a \right no \left)"),
        (r"\begin{matrix} a", r"a \begin has no \end"),
        ("a^b^c", "double superscript (write a^{b^c} or {a^b}^c)"),
        ("a^^b", "double superscript or subscript (write a^{b^c} or {a^b}^c)"),
        ("{" * 41 + "x" + "}" * 41, "braces nest deeper than 40"),
        ("x" * 2001, "longer than 2000 characters (got 2001)"),
        ("   ", "empty formula"),
    ],
)
def test_bad_tex_raises_math_error_saying_why(tex, reason):
    """tex_to_mathml refuses TeX it cannot typeset faithfully, with the reason."""
    with pytest.raises(MathError) as info:
        tex_to_mathml(tex)
    assert str(info.value) == reason


def test_render_math_converts_inline_and_display_math():
    """$..$ becomes inline MathML in its paragraph; a $$ block a centred div, then a blank line."""
    r = render_math("Gain $K_p$ here.\n\n$$\nx\n$$\nAfter.")
    assert r.warnings == () and r.spans == 2
    assert r.text == (
        f"Gain {tex_to_mathml('K_p')} here.\n\n"
        f'<div style="{DISPLAY_STYLE}">{tex_to_mathml("x", True)}</div>\n\nAfter.'
    )


def test_render_math_leaves_code_html_escapes_and_money_alone():
    """$ in code spans, fences, raw HTML, after a backslash or as currency is not math."""
    text = (
        "Run `echo $HOME $x$` and <span title='$y$'>t</span>; it costs $5 and $10, "
        "\\$z\\$ is literal.\n\n```\n$x$\n```\n\n    $indented$\n"
    )
    r = render_math(text)
    assert r.text == text and r.spans == 0 and r.warnings == ()


def test_a_span_with_a_backtick_is_not_math():
    """`$a `b` c$`: the code span wins over the dollars (CommonMark precedence)."""
    assert render_math("x $a `$` b$ y").spans == 0


def test_math_in_lists_quotes_tables_and_headings_is_found():
    """Math is located in every inline context, including continuation lines of a quote."""
    text = normalize(
        "- item $a$\n\n> quote $b +\n> c$ end\n\n| h |\n|---|\n| $d$ |\n\n## Head $e$ ##\n"
    )
    spans = find_math(text).spans
    assert [text[s.start : s.end] for s in spans] == ["$a$", "$b +\n> c$", "$d$", "$e$"]
    assert [s.line for s in spans] == [1, 3, 8, 10]
    r = render_math(text)
    assert r.spans == 4 and "$" not in r.text


def test_bad_math_becomes_code_and_a_warning_not_an_exception():
    """A bad fragment is shown as escaped <code> of its source, with a located warning."""
    r = render_math("ok $x$\n\nbad $\\frac{a$ and $\\nope$")
    assert r.text.endswith(
        "bad <code>&#36;&#92;frac&#123;a&#36;</code> and <code>&#36;&#92;nope&#36;</code>"
    )
    assert r.warnings == (
        MathWarning(
            3, "$\\frac{a$", "cannot typeset $\\frac{a$: unbalanced braces: 1 '{' not closed"
        ),
        MathWarning(3, "$\\nope$", "cannot typeset $\\nope$: unknown command \\nope"),
    )
    assert str(r.warnings[1]) == "cannot typeset $\\nope$: unknown command \\nope"


def test_display_math_inside_a_paragraph_and_in_a_quote():
    """$$..$$ inside a paragraph is block MathML there; a quoted block keeps its quote."""
    assert render_math("a $$x$$ b").text == f"a {tex_to_mathml('x', True)} b"
    quoted = render_math("> $$\n> x\n> $$\n> more").text
    assert quoted == f'> <div style="{DISPLAY_STYLE}">{tex_to_mathml("x", True)}</div>\n>\n> more'


def test_render_math_without_math_returns_the_text():
    """Plain Markdown comes back unchanged (line endings normalised)."""
    assert render_math("**bold**\r\n\r\ntext").text == "**bold**\n\ntext"
