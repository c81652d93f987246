"""robolab.app.heap: glibc's allocator capped and trimmed after tabs close."""

from __future__ import annotations

import ctypes.util
import time

import pytest

from robolab.app import heap

glibc = pytest.mark.skipif(
    not (ctypes.util.find_library("c") or "").startswith("libc.so"), reason="needs glibc"
)


@glibc
def test_arena_cap_and_trim_apply_on_glibc() -> None:
    """mallopt(M_ARENA_MAX) is accepted and malloc_trim runs (glibc is this platform's libc)."""
    assert heap.limit_arenas(2) is True
    assert isinstance(heap.trim_now(), bool)


@glibc
def test_a_burst_of_closes_trims_once() -> None:
    """Thirty trim_soon() calls in a row run one trim, after the delay."""
    before = heap.trims()
    for _ in range(30):
        heap.trim_soon(0.2)
    deadline = time.monotonic() + 30
    while heap.trims() == before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert heap.trims() == before + 1
    time.sleep(0.5)  # a second trim would have fired by now (0.2 s timers)
    assert heap.trims() == before + 1
