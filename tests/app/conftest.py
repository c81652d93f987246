"""Fixtures shared by the studio's browser-free tests."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator

import pytest
import viser


@pytest.fixture
def server() -> Iterator[viser.ViserServer]:
    """A real viser server on a free port (no browser attached)."""
    with contextlib.redirect_stdout(io.StringIO()):
        s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield s
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            s.stop()
