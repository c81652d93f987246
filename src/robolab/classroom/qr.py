"""QR codes of the studio's address, so students join from a phone or laptop camera.

``robolab serve`` prints :func:`qr_terminal` under the address; the instructor's dashboard
shows :func:`qr_svg`. Both are drawn locally by :mod:`segno` (no network).
"""

from __future__ import annotations

import io

import segno

from ..errors import ParameterError

__all__ = ["BORDER", "MAX_URL", "qr_matrix", "qr_svg", "qr_terminal"]

BORDER = 4
"""Quiet zone around the code [modules], as the QR standard asks."""
MAX_URL = 1024
"""Longest address encoded [characters] (a studio address is ~30)."""

# (top module dark, bottom module dark) -> character, for a terminal whose text is light on
# a dark background: the light modules are drawn, the dark ones are the background.
_LIGHT_DRAWN = {(False, False): "█", (True, False): "▄", (False, True): "▀", (True, True): " "}
# ... and for dark text on a light background: the dark modules are drawn.
_DARK_DRAWN = {(True, True): "█", (False, True): "▄", (True, False): "▀", (False, False): " "}


def _make(url: object) -> segno.QRCode:
    if not isinstance(url, str) or not url or len(url) > MAX_URL or not url.isprintable():
        raise ParameterError(
            f"url must be 1 to {MAX_URL} printable characters (got {url!r:.60})", "url"
        )
    # Medium error correction: a phone reads it off a projector or a dusty screen.
    return segno.make(url, error="m", micro=False)


def qr_matrix(url: str, border: int = BORDER) -> list[list[bool]]:
    """The code's modules row by row, quiet zone included (True: dark)."""
    return [[bool(m) for m in row] for row in _make(url).matrix_iter(scale=1, border=border)]


def qr_terminal(url: str, *, light_background: bool = False) -> str:
    """The code as text, two module rows per line with half blocks (``▀ ▄ █``).

    By default drawn for the usual terminal (light text on dark): the light modules and the
    quiet zone are printed, so the code reads dark-on-light as phones expect. Pass
    ``light_background=True`` for a terminal with dark text on a light background.
    """
    rows = qr_matrix(url)
    if len(rows) % 2:
        rows.append([not light_background] * len(rows[0]))  # the terminal's background
    table = _DARK_DRAWN if light_background else _LIGHT_DRAWN
    lines = [
        "".join(table[(top, bottom)] for top, bottom in zip(rows[i], rows[i + 1], strict=True))
        for i in range(0, len(rows), 2)
    ]
    return "\n".join(lines) + "\n"


def qr_svg(url: str, *, scale: int = 4) -> str:
    """The code as an inline ``<svg>`` element (black on white, ``scale`` px per module).

    It has the SVG namespace, so it works inline in HTML and as a standalone file, and a
    ``<title>`` (escaped) naming the address for screen readers.
    """
    if isinstance(scale, bool) or not isinstance(scale, int) or not 1 <= scale <= 32:
        raise ParameterError(
            f"scale must be a whole number in [1, 32] (got {scale!r:.20})", "scale"
        )
    qr = _make(url)
    buf = io.BytesIO()
    qr.save(
        buf,
        kind="svg",
        xmldecl=False,
        svgns=True,
        nl=False,
        scale=scale,
        border=BORDER,
        dark="#000",
        light="#fff",
        title=f"QR code for {url}",
    )
    return buf.getvalue().decode("utf-8")
