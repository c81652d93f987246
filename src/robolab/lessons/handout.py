"""A lesson as a printable handout: each step's title and text beside its picture.

:func:`handout_html` writes one self-contained HTML page (``robolab shot --lesson ID
--all-steps`` saves it as ``index.html`` beside the pictures): the step text is the lesson's
Markdown with its math already MathML (:mod:`robolab.lessons.mathml`), turned into HTML by
markdown-it; the pictures are referenced by relative file names; the style sheet is inline.
Nothing is fetched from the network, so the folder can be copied, zipped or printed as is.
"""

from __future__ import annotations

import html
from collections.abc import Sequence

from .markdown import to_html, to_html_inline
from .model import Lesson

__all__ = ["STYLE", "handout_html"]

STYLE = """
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 2em auto; max-width: 72em;
  padding: 0 1.5em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
.summary { color: #555; margin-top: 0; }
.step { display: flex; gap: 1.5em; align-items: flex-start; border-top: 1px solid #ccc;
  padding: 1em 0; break-inside: avoid; page-break-inside: avoid; }
.step .text { flex: 1 1 0; min-width: 18em; }
.step figure { flex: 1.4 1 0; margin: 0; }
.step img { width: 100%; height: auto; border: 1px solid #ddd; }
.step h2 { font-size: 1.2em; margin-top: 0; }
.hint { color: #555; font-size: 0.95em; }
code { background: #f3f3f3; padding: 0 0.2em; }
math[display="block"] { margin: 0.5em 0; }
footer { border-top: 1px solid #ccc; color: #555; font-size: 0.9em; padding-top: 0.5em; }
@media print { body { margin: 0; max-width: none; } }
"""
"""The page's inline style sheet (flex rows: text left, picture right; one step per row)."""


def handout_html(lesson: Lesson, pictures: Sequence[str]) -> str:
    """The handout page of ``lesson``; ``pictures[i]`` is step i's image (a relative URL)."""
    if len(pictures) != len(lesson.steps):
        raise ValueError(f"{len(lesson.steps)} steps but {len(pictures)} pictures")
    title = html.escape(lesson.title)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        f"<title>{title}</title>",
        f"<style>{STYLE}</style>",
        "</head>",
        "<body>",
        f"<h1>{title}</h1>",
        f'<p class="summary">{html.escape(lesson.summary)}</p>',
    ]
    if lesson.intro:
        parts.append(f'<div class="intro">{to_html(lesson.intro)}</div>')
    for n, (step, picture) in enumerate(zip(lesson.steps, pictures, strict=True), start=1):
        step_title = html.escape(step.title)
        text = [f"<h2>Step {n}: {step_title}</h2>", to_html(step.body)]
        if step.hint:
            text.append(
                f'<p class="hint"><strong>Hint:</strong> {to_html_inline(step.hint_markdown)}</p>'
            )
        alt = html.escape(f"The studio at step {n} ({step.title}), solved", quote=True)
        parts += [
            f'<section class="step" id="step-{n}">',
            f'<div class="text">{"".join(text)}</div>',
            f'<figure><img src="{html.escape(picture, quote=True)}" alt="{alt}"></figure>',
            "</section>",
        ]
    eqs = ", ".join(lesson.equations)
    footer = f"Handbook chapter 176, equations {html.escape(eqs)}." if eqs else ""
    parts += [f"<footer>{footer} Made with robolab.</footer>", "</body>", "</html>", ""]
    return "\n".join(parts)
