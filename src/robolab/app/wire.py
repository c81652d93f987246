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

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["CHART_BUDGET", "WireSeries", "bend_mask", "chart", "keep_indices"]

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
    Y = np.asarray(curves, dtype=float) if len(curves) else np.zeros((1, n))
    if Y.ndim == 1:
        Y = Y[None, :]
    span = float(Y.max() - Y.min())
    gaps = None
    if not math.isfinite(span):  # max and min propagate NaN: some sample is not finite
        finite = np.isfinite(Y)
        if not finite.all():
            Y = np.where(finite, Y, 0.0)
            gaps = ~finite.all(axis=0)
        span = float(Y.max() - Y.min())
    dx = x[1:] - x[:-1]
    dx *= 1.0 / (float(x[-1] - x[0]) or 1.0)
    mark = bend_mask(Y, dx, budget, span)
    mark[n - 1] = True
    extra = [int(i) for i in forced if 0 <= i < n]
    if extra:
        mark[extra] = True
    if gaps is not None:
        mark |= gaps
    return mark.nonzero()[0]


def bend_mask(
    Y: np.ndarray, dx: np.ndarray | float, budget: float, span: float | None = None
) -> np.ndarray:
    """The samples :func:`keep_indices` chooses where the curves bend, as a writable boolean
    mask over the n samples of the finite curves ``Y`` (shape (curves, n), n >= 3), with
    ``dx`` the x steps scaled to [0, 1] (n - 1 of them, or one step for an even grid) and
    ``span`` ``Y.max() - Y.min()`` when the caller has it.

    First and not necessarily last sample included. Plain array methods on slices (no
    ``np.diff``, whose Python-level checks cost more than its arithmetic here).
    """
    n = Y.shape[-1]
    if span is None:
        span = float(Y.max() - Y.min())
    inv = 1.0 / (span or 1.0)
    d = Y[:, 1:] - Y[:, :-1]
    dd = d[:, 1:] - d[:, :-1]
    w = np.empty(n)
    w[0] = 0.0
    step = w[1:]
    np.abs(d, out=d)
    np.multiply(d.max(axis=0), inv, out=step)
    step += dx
    np.abs(dd, out=dd)
    bend = dd.max(axis=0)
    bend *= inv
    np.sqrt(bend, out=bend)
    w[1:-1] += bend
    cum = w.cumsum()
    total = float(cum[-1])
    cum *= budget / total if total else budget / cum[-1]  # (numpy's inf for a zero total)
    np.floor(cum, out=cum)
    mark = np.empty(n, dtype=bool)
    mark[0] = True
    if total >= 1e-290:  # finite floors: a step is where they differ
        np.not_equal(cum[1:], cum[:-1], out=mark[1:])
    else:  # a degenerate total (inf or NaN floors): a step is a nonzero difference
        np.not_equal(cum[1:] - cum[:-1], 0.0, out=mark[1:])
    return mark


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
    levels: Sequence[float | None] = (),
) -> tuple[WireSeries, ...]:
    """Wire form of a uPlot chart ``data`` = (x, y_1, ...).

    ``constants``: series that hold one value (sent as lists); ``markers``: series that are
    gaps but for a few samples (their samples are kept); ``shadows``: {series: series it
    repeats when unchanged}, which then does not take part in choosing the samples. The
    series other than constants go as float32. ``levels``: for each series, the number it
    repeats when the caller knows it is constant (:attr:`robolab.app.plots.PlotData.levels`),
    else None.

    Runs for every chart of every frame (issue 11), where numpy costs per call, not per
    sample: a constant is written as n copies of its value, a marker as NaN but for the
    few samples it has (all of them kept), the float32 series are converted together.
    """
    arrays = [np.asarray(a, dtype=float) for a in data]
    x = arrays[0]
    shadows = shadows or {}
    hidden = {i for i, j in shadows.items() if _same(arrays[i], arrays[j])}
    plain = {*constants, *markers, *hidden}
    curves = [arrays[i] for i in range(1, len(arrays)) if i not in plain]
    points: dict[int, list[int]] = {}  # marker -> its finite samples
    forced: list[int] = []
    for i in markers:
        points[i] = np.isfinite(arrays[i]).nonzero()[0].tolist()
        forced += points[i]
    idx = keep_indices(x, curves, budget, forced)
    k = idx.size
    same_shape = x.ndim == 1 and len({a.shape for a in arrays}) == 1
    out: list[WireSeries] = []
    for i, a in enumerate(arrays):
        if i in constants:
            level = levels[i] if i < len(levels) else None
            if level is not None and same_shape:
                lo = hi = float(level)
            else:
                lo, hi = (float(a.min()), float(a.max())) if a.size and same_shape else (0.0, 0.0)
            # -0.0 == 0.0, but the two are written apart: zeros take the general path
            if lo == hi and lo != 0.0 and math.isfinite(lo):
                out.append([lo] * k)
            else:
                out.append(_as_list(a[idx]))
        elif i in points and same_shape:
            # NaN everywhere but at the marker's own samples, which ``idx`` holds
            row = [math.nan] * k
            at = idx.searchsorted(points[i]).tolist()
            for j, v in zip(at, a[points[i]].tolist(), strict=True):
                row[j] = v
            out.append(row)
        elif i in markers:
            b = a[idx]
            out.append(np.where(np.isfinite(b), b, np.nan).tolist())
        else:
            out.append(a[idx].astype(np.float32))
    return tuple(out)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.array_equal(a, b)`` of two float arrays, without its Python-level checks (and
    at once for the same array without NaN)."""
    if a is b:  # equal unless it holds NaN (min propagates NaN)
        return not a.size or not math.isnan(a.min())
    return a.shape == b.shape and bool((a == b).all())
