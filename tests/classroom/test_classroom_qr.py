"""QR codes of the studio's address: the terminal text and the SVG encode the address."""

from __future__ import annotations

import re

import pytest

from robolab.classroom.qr import BORDER, qr_matrix, qr_svg, qr_terminal
from robolab.errors import ParameterError

URLS = ["http://192.168.1.23:8080/", "https://studio.example.org:8443/?class=ctrl-101&x=<1>"]

_DECODE_LIGHT = {"█": (False, False), "▄": (True, False), "▀": (False, True), " ": (True, True)}
"""(top dark, bottom dark) of each character of the default (dark terminal) drawing."""


def _modules(text: str, light_background: bool) -> list[list[bool]]:
    """The module matrix a terminal drawing shows (the inverse of qr_terminal)."""
    rows: list[list[bool]] = []
    for line in text.splitlines():
        pairs = [_DECODE_LIGHT[ch] for ch in line]
        if light_background:
            pairs = [(not a, not b) for a, b in pairs]
        rows.append([a for a, _ in pairs])
        rows.append([b for _, b in pairs])
    return rows


@pytest.mark.parametrize("url", URLS)
@pytest.mark.parametrize("light_background", [False, True])
def test_terminal_drawing_is_the_code(url: str, light_background: bool) -> None:
    """Every module of the code (quiet zone included) is drawn, two rows per line."""
    text = qr_terminal(url, light_background=light_background)
    matrix = qr_matrix(url)
    assert set(text) <= {"█", "▀", "▄", " ", "\n"}
    lines = text.splitlines()
    assert len(lines) == (len(matrix) + 1) // 2
    assert {len(line) for line in lines} == {len(matrix[0])}
    shown = _modules(text, light_background)
    assert shown[: len(matrix)] == matrix
    if len(shown) > len(matrix):  # the padding row is the terminal's own background
        assert shown[-1] == [not light_background] * len(matrix[0])


@pytest.mark.parametrize("url", URLS)
def test_a_decoder_reads_the_terminal_drawing(url: str) -> None:
    """A QR decoder (zxing-cpp) reads the address back from the drawing, as a phone would."""
    zxingcpp = pytest.importorskip("zxingcpp")
    from PIL import Image

    modules = _modules(qr_terminal(url), light_background=False)
    scale = 6
    img = Image.new("L", (len(modules[0]) * scale, len(modules) * scale), 255)
    for y, row in enumerate(modules):
        for x, dark in enumerate(row):
            if dark:
                img.paste(0, (x * scale, y * scale, (x + 1) * scale, (y + 1) * scale))
    # The padding row is dark (the terminal background): frame the picture in light.
    framed = Image.new("L", (img.width + 8 * scale, img.height + 8 * scale), 255)
    framed.paste(img, (4 * scale, 4 * scale))
    found = zxingcpp.read_barcodes(framed)
    assert [r.text for r in found] == [url]


@pytest.mark.parametrize("url", URLS)
def test_svg_is_inline_self_contained_and_sized(url: str) -> None:
    """The SVG is one <svg> element with its namespace, an escaped title, no external
    reference, and (modules + quiet zone) x scale pixels wide."""
    svg = qr_svg(url, scale=5)
    n = len(qr_matrix(url, border=0))
    assert svg.startswith('<svg xmlns="http://www.w3.org/2000/svg" ')
    assert svg.endswith("</svg>")
    size = (n + 2 * BORDER) * 5
    assert f'width="{size}" height="{size}"' in svg
    escaped = url.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    assert f"<title>QR code for {escaped}</title>" in svg
    assert not re.search(r"href|src=|url\(|<script|<image|@import", svg)
    assert "<?xml" not in svg


def test_svg_modules_are_the_code() -> None:
    """The SVG's path draws exactly the dark modules of the code."""
    url = URLS[0]
    svg = qr_svg(url, scale=1)
    (d,) = re.findall(r'class="qrline" stroke="#000" d="([^"]+)"', svg)
    drawn: set[tuple[int, int]] = set()
    x = y = 0.0
    for op, a, b in re.findall(r"([Mmh])(-?[\d.]+)(?:[ ,]?(-?[\d.]+))?", d):
        if op == "M":
            x, y = float(a), float(b)
        elif op == "m":
            x, y = x + float(a), y + float(b)
        else:  # h: a horizontal run of dark modules on row y - 0.5
            run = float(a)
            drawn |= {(int(y - 0.5), int(x + i)) for i in range(int(run))}
            x += run
    matrix = qr_matrix(url)
    dark = {(r, c) for r, row in enumerate(matrix) for c, m in enumerate(row) if m}
    assert drawn == dark


@pytest.mark.parametrize(
    ("url", "shown"),
    [("", "''"), ("http://x/\n", "'http://x/\\n'"), (None, "None"), ("x" * 2000, "'" + "x" * 59)],
)
def test_bad_urls_are_refused(url: object, shown: str) -> None:
    """Only 1 to 1024 printable characters are encoded."""
    with pytest.raises(ParameterError) as exc:
        qr_terminal(url)  # type: ignore[arg-type]
    assert str(exc.value) == f"url must be 1 to 1024 printable characters (got {shown})"


def test_bad_scale_is_refused() -> None:
    """The SVG's scale is 1 to 32 pixels per module."""
    with pytest.raises(ParameterError) as exc:
        qr_svg(URLS[0], scale=0)
    assert str(exc.value) == "scale must be a whole number in [1, 32] (got 0)"
