"""The smallest honest form of plot data for the websocket (issue: a class shares one Wi-Fi).

viser sends numpy arrays as raw, uncompressed buffers (4 KB for 500 float64 samples, whatever
they hold) and everything else as zstd-compressed msgpack. So a chart is sent as:

- the curves that carry information as float32 arrays (7 significant digits: far below a
  pixel), on a subset of the samples chosen where the curves bend (:func:`keep_indices`:
  sample density grows with the square root of the curvature, which spreads the error of
  straight-line interpolation evenly; a few hundred samples become ~150);
- constant lines (limits, bands) as plain lists of floats: msgpack + zstd shrink them to a
  few bytes;
- marker series (one sample, the rest gaps) as lists of floats with NaN for the gaps
  (markers are left out of the auto range, ``auto=False``, so NaN is safe; uPlot draws no
  point for it), which zstd shrinks to a few bytes too.

Why not ``None`` for the gaps: viser's serializer walks a list item by item, and ``None``
takes its slowest path (~0.8 us an item against 0.1 us for a float): a gap series cost
130 us per frame, and the step chart's three cost 8 % of a studio process's CPU with 30
students dragging (issue 11, py-spy ``--gil``). An all-NaN series in the auto range blanks
the chart, so a series that only repeats another (the clipped-amplifier curve when no
saturation is simulated) is sent as that curve (float32, drawn under it).

Pure numpy; :mod:`robolab.app.send` puts the result on the wire.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["CHART_BUDGET", "WireSeries", "chart", "keep_indices"]

CHART_BUDGET = 160
"""Samples per chart on the wire (the charts are ~500 px wide)."""

WireSeries = Any
"""One series on the wire: a float32 array, or a list of floats."""


def keep_indices(
    x: np.ndarray,
    curves: Sequence[np.ndarray] | np.ndarray,
    budget: int = CHART_BUDGET,
    forced: Sequence[int] = (),
) -> np.ndarray:
    """About ``budget`` sorted sample indices that keep ``curves`` (over ``x``) looking the same.

    The curves are scaled by their common y range and x to [0, 1]; a sample's weight is the
    length of its segment (x step plus the largest y step) plus the square root of its
    largest second difference, and an index is kept each time the running weight passes a
    multiple of total/budget. First, last and ``forced`` indices (peaks, markers) are always
    kept, and so are non-finite samples (they break a line; dropping one would join its
    neighbours). Written with few numpy calls: it runs for every chart of every frame.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    if n <= budget or n < 3:
        return np.arange(n)
    Y = np.atleast_2d(np.asarray(curves, dtype=float)) if len(curves) else np.zeros((1, n))
    finite = np.isfinite(Y)
    ok = bool(finite.all())
    if not ok:
        Y = np.where(finite, Y, 0.0)
    span = float(Y.max() - Y.min()) or 1.0
    d = np.diff(Y, axis=1)
    w = np.empty(n)
    w[0] = 0.0
    w[1:] = np.abs(d).max(axis=0) * (1.0 / span) + np.diff(x) * (1.0 / (float(x[-1] - x[0]) or 1.0))
    w[1:-1] += np.sqrt(np.abs(np.diff(d, axis=1)).max(axis=0) * (1.0 / span))
    cum = np.cumsum(w)
    cum *= budget / cum[-1]
    idx = np.flatnonzero(np.diff(np.floor(cum), prepend=-1.0))
    extra = [i for i in forced if 0 <= i < n]
    if ok and not extra and idx[-1] == n - 1:
        return idx
    more = np.flatnonzero(~finite.all(axis=0)) if not ok else np.zeros(0, dtype=int)
    return np.unique(np.concatenate([idx, [0, n - 1], np.asarray(extra, dtype=int), more]))


def _as_list(a: np.ndarray) -> list[float | None]:
    if np.isfinite(a).all():
        return a.tolist()
    return [v if v == v and abs(v) != np.inf else None for v in a.tolist()]


def chart(
    data: Sequence[np.ndarray],
    *,
    constants: Sequence[int] = (),
    markers: Sequence[int] = (),
    shadows: dict[int, int] | None = None,
    budget: int = CHART_BUDGET,
) -> tuple[WireSeries, ...]:
    """Wire form of a uPlot chart ``data`` = (x, y_1, ...).

    ``constants``: series that hold one value (sent as lists); ``markers``: series that are
    gaps but for a few samples (their samples are kept); ``shadows``: {series: series it
    repeats when unchanged}, which then does not take part in choosing the samples. The
    series other than constants go as float32.
    """
    arrays = [np.asarray(a, dtype=float) for a in data]
    x = arrays[0]
    shadows = shadows or {}
    hidden = {i for i, j in shadows.items() if np.array_equal(arrays[i], arrays[j])}
    plain = set(constants) | set(markers) | hidden
    curves = [arrays[i] for i in range(1, len(arrays)) if i not in plain]
    forced: list[int] = []
    for i in markers:
        forced += np.nonzero(np.isfinite(arrays[i]))[0].tolist()
    idx = keep_indices(x, curves, budget, forced)
    out: list[WireSeries] = [x[idx].astype(np.float32)]
    for i in range(1, len(arrays)):
        a = arrays[i][idx]
        if i in constants:
            out.append(_as_list(a))
        elif i in markers:
            out.append(np.where(np.isfinite(a), a, np.nan).tolist())
        else:
            out.append(a.astype(np.float32))
    return tuple(out)
