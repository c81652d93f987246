"""The figure code made faster for issue 11 draws exactly what it drew before.

The studio's per-frame figure code (:mod:`robolab.app.plots`, :mod:`robolab.app.wire`) was
rewritten with fewer numpy calls (issue 11: 30 students dragging sliders). What the student
sees must not change, so the implementations it had before are kept below as the reference
(``ref_*``, verbatim but for their names and docstrings), and the new ones must give the same
plotly JSON, the same wire arrays (dtype and bytes), the same chart data and the same axis
sizes on random designs and random inputs. Timing lives in ``python -m
robolab.tools.bench_figures``, never here.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from robolab.app import plots, wire
from robolab.app.model import DEFAULTS, compute_single, inputs_from_preset
from robolab.app.panes import plots as pane
from robolab.app.plots import (
    LOCUS_RESOLUTION,
    MAX_LOCUS_POINTS,
    MAX_PLOT_POINTS,
    NORMAL,
    PLOTLY_TICKS,
    PRESENT,
    UPLOT_TICKS,
    FigureDict,
    PlotData,
    Saturated,
    Style,
    _decimals,
    _fmt_s,
    _rgba,
    _stretch,
    label_width,
    spec_region,
    thin_indices,
    tick_label,
)
from robolab.app.presets import PRESETS
from robolab.app.wire import CHART_BUDGET, WireSeries
from robolab.core.analysis import Analysis
from robolab.core.specs import Spec, ideal_step

# -- the reference: the implementations before issue 11's rewrite ---------------------------


def ref_keep_indices(
    x: np.ndarray,
    curves: Sequence[np.ndarray] | np.ndarray,
    budget: int = CHART_BUDGET,
    forced: Sequence[int] = (),
) -> np.ndarray:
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


def ref_as_list(a: np.ndarray) -> list[float | None]:
    if np.isfinite(a).all():
        return a.tolist()
    return [v if v == v and abs(v) != np.inf else None for v in a.tolist()]


def ref_chart(
    data: Sequence[np.ndarray],
    *,
    constants: Sequence[int] = (),
    markers: Sequence[int] = (),
    shadows: dict[int, int] | None = None,
    budget: int = CHART_BUDGET,
) -> tuple[WireSeries, ...]:
    arrays = [np.asarray(a, dtype=float) for a in data]
    x = arrays[0]
    shadows = shadows or {}
    hidden = {i for i, j in shadows.items() if np.array_equal(arrays[i], arrays[j])}
    plain = set(constants) | set(markers) | hidden
    curves = [arrays[i] for i in range(1, len(arrays)) if i not in plain]
    forced: list[int] = []
    for i in markers:
        forced += np.nonzero(np.isfinite(arrays[i]))[0].tolist()
    idx = ref_keep_indices(x, curves, budget, forced)
    out: list[WireSeries] = [x[idx].astype(np.float32)]
    for i in range(1, len(arrays)):
        a = arrays[i][idx]
        if i in constants:
            out.append(ref_as_list(a))
        elif i in markers:
            out.append(np.where(np.isfinite(a), a, np.nan).tolist())
        else:
            out.append(a.astype(np.float32))
    return tuple(out)


def ref_nice_up(x: float, mantissas: tuple[float, ...]) -> float:
    k = math.floor(math.log10(x))
    for m in mantissas:
        if m * 10.0**k >= x * (1 - 1e-9):
            return m * 10.0**k
    return 10.0 ** (k + 1)


def ref_axis_labels(
    lo: float,
    hi: float,
    *,
    pad: float,
    max_ticks: int,
    mantissas: tuple[float, ...],
    max_decimals: int,
    minus: str,
    group: bool,
) -> list[str]:
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return ["0"]
    if hi < lo:
        lo, hi = hi, lo
    span = hi - lo
    if span <= 0:
        span = abs(hi) * 0.1 or 1.0
    lo, hi = lo - pad * span, hi + pad * span
    incr = ref_nice_up((hi - lo) / max(2, max_ticks), mantissas)
    d = min(max_decimals, _decimals(incr))
    # The ticks nearest the ends have the most digits.
    ends = [math.floor(lo / incr) * incr, math.ceil(hi / incr) * incr]
    return [tick_label(v, d, minus, group) for v in ends]


def ref_uplot_y_size(lo: float, hi: float, style: Style) -> int:
    labels = ref_axis_labels(lo, hi, pad=0.1, max_ticks=20, **UPLOT_TICKS)
    need = max(label_width(t, style.font_px) for t in labels) + 10 + 5 + 4
    return max(40, math.ceil(need / 4.0) * 4)


def ref_uplot_right_pad(lo: float, hi: float, style: Style) -> int:
    labels = ref_axis_labels(lo, hi, pad=0.0, max_ticks=12, **UPLOT_TICKS)
    return max(24, math.ceil(max(label_width(t, style.font_px) for t in labels) / 2 + 6))


def ref_data_range(arrays: Sequence[np.ndarray], auto: Sequence[bool]) -> tuple[float, float]:
    lo, hi = math.inf, -math.inf
    for a, use in zip(arrays, auto, strict=False):
        if not use:
            continue
        v = np.asarray(a, dtype=float)
        v = v[np.isfinite(v)]
        if v.size:
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
    return (lo, hi) if lo <= hi else (0.0, 1.0)


def ref_desired_poles(analysis: Analysis, spec: Spec | None) -> list[complex]:
    out = list(spec.poles) if spec is not None else []
    if analysis.gains.controller == "PID" or spec is None:
        for p in analysis.gains.target_poles:
            if all(abs(p - q) > 1e-9 * max(1.0, abs(q)) for q in out):
                out.append(complex(p))
    return out


def ref_locus_view(
    analysis: Analysis, spec: Spec | None
) -> tuple[tuple[float, float], tuple[float, float], list[complex]]:
    desired = ref_desired_poles(analysis, spec)
    closed = [complex(p) for p in analysis.poles]
    zeros = [complex(z) for z in analysis.locus.open_loop_zeros]
    open_ = [complex(p) for p in analysis.locus.open_loop_poles]
    core = [p for p in desired if math.isfinite(abs(p))]
    ref = max((abs(p) for p in core), default=0.0)
    if ref == 0.0:
        finite = [abs(p) for p in closed + open_ + zeros if abs(p) > 0 and math.isfinite(abs(p))]
        ref = min(finite) if finite else 1.0
    limit = 10.0 * ref
    shown = [p for p in core + closed + zeros + open_ if abs(p) <= limit]
    hidden = [p for p in closed + zeros + open_ if abs(p) > limit]
    re_min = min([p.real for p in shown] + [-ref])
    re_max = max([p.real for p in shown] + [0.0])
    im_max = max([abs(p.imag) for p in shown] + [0.5 * ref])
    span = re_max - re_min
    x_range = (re_min - 0.15 * span, re_max + 0.15 * span + 0.05 * ref)
    y_abs = 1.2 * im_max
    return x_range, (-y_abs, y_abs), hidden


def ref_xy(points: Sequence[complex]) -> tuple[list[float], list[float]]:
    return [p.real for p in points], [p.imag for p in points]


def ref_points_trace(
    points: Sequence[complex],
    name: str,
    hover: str,
    symbol: str,
    size: float,
    color: str,
    outline: float | None = None,
) -> dict[str, Any]:
    x, y = ref_xy(points)
    marker: dict[str, Any] = dict(symbol=symbol, size=size, color=color)
    if outline is not None:
        marker["line"] = dict(width=outline, color=color)
    return dict(
        type="scatter",
        x=x,
        y=y,
        mode="markers",
        marker=marker,
        name=name,
        text=[_fmt_s(p) for p in points],
        hovertemplate=f"{hover} %{{text}}<extra></extra>",
    )


def ref_branches(
    roots: np.ndarray, xr: tuple[float, float], yr: tuple[float, float]
) -> list[tuple[np.ndarray, np.ndarray]]:
    (x0, x1), (y0, y1) = xr, yr
    if roots.ndim != 2 or roots.shape[1] == 0:
        return []
    re, im = roots.real.T.copy(), roots.imag.T.copy()  # (branches, gains)
    bx0, bx1, by = x0 - 2 * (x1 - x0), x1 + 2 * (x1 - x0), 3 * y1
    with np.errstate(invalid="ignore"):
        out = (re < bx0) | (re > bx1) | (np.abs(im) > by) | ~np.isfinite(re) | ~np.isfinite(im)
    re[out] = np.nan
    im[out] = np.nan
    wx, wy = (x1 - x0) or 1.0, (y1 - y0) or 1.0
    # Gaps choose no samples (their branches count as flat there); where a branch leaves or
    # enters the view is kept, so each gap stays where it was.
    shown = ~out.all(axis=1)
    curves = np.vstack([np.where(out, 0.0, re / wx)[shown], np.where(out, 0.0, im / wy)[shown]])
    edges = np.flatnonzero(np.diff(out[shown].astype(np.int8), axis=1).any(axis=0))
    keep = ref_keep_indices(
        np.arange(re.shape[1], dtype=float),
        curves,
        MAX_LOCUS_POINTS,
        forced=[*edges.tolist(), *(edges + 1).tolist()],
    )
    q = LOCUS_RESOLUTION * max(wx, wy)
    decimals = max(0, int(-math.floor(math.log10(q)))) if q > 0 and math.isfinite(q) else 6
    re, im, out = np.round(re[:, keep], decimals), np.round(im[:, keep], decimals), out[:, keep]
    result = []
    for j in range(re.shape[0]):
        # A gap needs one NaN sample: drop the rest of each run.
        o = out[j]
        sel = ~o | np.concatenate([[True], ~o[:-1]])
        result.append((re[j][sel], im[j][sel]))
    return result


def ref_locus_margins(
    x_range: tuple[float, float], y_range: tuple[float, float], style: Style
) -> dict[str, int]:
    f = style.font_px
    ylab = ref_axis_labels(*y_range, **PLOTLY_TICKS)
    xlab = ref_axis_labels(*x_range, **PLOTLY_TICKS)
    yw = max(label_width(t, f) for t in ylab)
    xw = max(label_width(t, f) for t in xlab)
    title = 1.35 * (f + 1)
    return dict(
        l=math.ceil(yw + 8 + title + 8),
        r=math.ceil(max(10.0, xw / 2 + 4)),
        # the title, then up to three legend rows above the plot
        t=math.ceil(1.4 * (f + 2) + 10 + 3 * (f + 17)),
        # the x tick labels and the x axis's title
        b=math.ceil(f + 10 + 1.4 * (f + 1) + 14),
    )


def ref_region_trace(
    zeta: float,
    sigma: float,
    x0: float,
    y1: float,
    *,
    name: str,
    fill: str,
    line: str,
    width: float,
) -> dict[str, Any] | None:
    poly = spec_region(zeta, sigma, x0, y1)
    if not poly:
        return None
    xs, ys = zip(*poly, strict=True)
    return dict(
        type="scatter",
        x=[*xs, xs[0]],
        y=[*ys, ys[0]],
        fill="toself",
        fillcolor=fill,
        line=dict(color=line, width=width, dash="dash"),
        mode="lines",
        name=name,
        hoverinfo="skip",
    )


def ref_locus_figure(analysis: Analysis, spec: Spec | None, style: Style = NORMAL) -> FigureDict:
    (x0, x1), (y0, y1), hidden = ref_locus_view(analysis, spec)
    c = style.palette
    traces: list[dict[str, Any]] = []
    if spec is not None:
        region = ref_region_trace(
            spec.zeta,
            spec.sigma,
            x0,
            y1,
            name=f"meets specs (ζ ≥ {spec.zeta:.3g}, Re s ≤ {-spec.sigma:.3g})",
            fill=_rgba(c.spec, 0.13),
            line=_rgba(c.spec, 0.6),
            width=style.thin,
        )
        if region is not None:
            traces.append(region)
    roots = np.asarray(analysis.locus.roots)
    for j, (re, im) in enumerate(ref_branches(roots, (x0, x1), (y0, y1))):
        traces.append(
            dict(
                type="scatter",
                x=re,
                y=im,
                mode="lines",
                line=dict(color=c.response, width=style.line),
                name="locus branches",
                legendgroup="branches",
                showlegend=j == 0,
                hoverinfo="skip",
                connectgaps=False,
            )
        )
    ol_p = [complex(p) for p in analysis.locus.open_loop_poles]
    ol_z = [complex(z) for z in analysis.locus.open_loop_zeros]
    k = style.marker / NORMAL.marker  # marker scale
    ow = style.thin + 1.5  # outline width of the open markers
    traces.append(ref_points_trace(ol_p, "open-loop poles", "pole", "x-thin", 12 * k, "black", ow))
    traces.append(ref_points_trace(ol_z, "zeros", "zero", "circle-open", 11 * k, "black", ow - 0.5))
    desired = ref_desired_poles(analysis, spec)
    traces.append(
        ref_points_trace(
            desired, "desired poles", "desired", "diamond-open", 14 * k, c.spec, ow - 0.5
        )
    )
    cl = [complex(p) for p in analysis.poles]
    traces.append(
        ref_points_trace(cl, "closed-loop poles (now)", "closed-loop", "circle", 9 * k, c.limit)
    )
    annotations: list[dict[str, Any]] = []
    if hidden:
        far = ", ".join(_fmt_s(p) for p in sorted(hidden, key=lambda p: p.real)[:3])
        annotations.append(
            dict(
                xref="paper",
                yref="paper",
                x=0.0,
                y=1.0,
                xanchor="left",
                yanchor="top",
                showarrow=False,
                align="left",
                text=f"off the plot: {far}",
                font=dict(size=style.font_px - 1, color="#444"),
                bgcolor="rgba(255,255,255,0.8)",
            )
        )
    f = style.font_px
    margin = ref_locus_margins((x0, x1), (y0, y1), style)
    axis = dict(zeroline=True, zerolinecolor="#999", tickfont=dict(size=f))
    layout: dict[str, Any] = dict(
        # The title at the top of the figure, the legend between it and the plot: a legend in
        # the bottom margin makes plotly draw the x axis's title over its tick labels.
        title=dict(
            text="Root locus (loop gain × k, k = 1 now)",
            font=dict(size=f + 2),
            y=1.0,
            yref="container",
            yanchor="top",
            pad=dict(t=6),
        ),
        # Fixed margins: plotly's auto-margin schedules an extra asynchronous redraw that
        # races the next figure update (seen as a client error under fast updates). They are
        # sized for this figure's own tick labels instead (locus_margins).
        margin=dict(margin, autoexpand=False),
        font=dict(size=f),
        xaxis=dict(axis, title=dict(text="Re s  [1/s]", font=dict(size=f + 1)), range=[x0, x1]),
        yaxis=dict(axis, title=dict(text="Im s  [rad/s]", font=dict(size=f + 1)), range=[y0, y1]),
        showlegend=True,
        legend=dict(
            orientation="h",
            x=0.0,
            xanchor="left",
            y=1.0,
            yanchor="bottom",
            itemsizing="constant",  # rows as tall as the type, not the largest marker
            font=dict(size=f - 2),
        ),
        annotations=annotations,
        plot_bgcolor="white",
        paper_bgcolor="white",
    )
    return FigureDict(data=traces, layout=layout, config={"displaylogo": False})


def ref_pick(t: np.ndarray, keep: Sequence[int] = ()) -> np.ndarray:
    idx = thin_indices(t.size, MAX_PLOT_POINTS)
    for i in sorted({i for i in keep if 0 <= i < t.size}):
        k = int(np.searchsorted(idx, i))
        if k == idx.size or idx[k] != i:
            idx = np.insert(idx, k, i)
    return idx


def ref_checked(data: tuple[np.ndarray, ...], gaps: tuple[int, ...] = ()) -> PlotData:
    arrays = tuple(np.asarray(a, dtype=np.float64) for a in data)
    for i, a in enumerate(arrays):
        if i not in gaps and not np.isfinite(a).all():
            raise ValueError("the response has non-finite samples (values too extreme to draw)")
    return PlotData(arrays)


def ref_nearest(t: np.ndarray, x: float) -> int:
    if not math.isfinite(x):
        return -1
    return int(np.argmin(np.abs(t - x)))


def ref_step_plot(analysis: Analysis, spec: Spec | None, saturated: Saturated | None) -> PlotData:
    t = np.asarray(analysis.t, dtype=float)
    y = np.asarray(analysis.y, dtype=float)
    if saturated is not None and saturated.t[-1] > t[-1]:
        # A clipped motor may take longer: show both on the longer grid (the linear loop
        # has settled at the end of its own grid, so it is held at its last value).
        t, y = _stretch(t, y, float(saturated.t[-1]))
    m = analysis.metrics
    fv = m.final_value if math.isfinite(m.final_value) else 1.0
    i_peak = ref_nearest(t, m.peak_time)
    i_set = ref_nearest(t, m.settling_time)
    idx = ref_pick(t, (i_peak, i_set))
    ts = t[idx]
    n = ts.size
    if spec is not None:
        target = ideal_step(spec.zeta, spec.wn, ts)
        limit = np.full(n, fv * (1.0 + spec.overshoot))
    else:  # no valid spec: draw the references on the final value (no NaN, see above)
        target = np.full(n, fv)
        limit = np.full(n, fv)
    peak = np.full(n, np.nan)
    sett = np.full(n, np.nan)
    if i_peak >= 0:
        peak[np.searchsorted(ts, t[i_peak])] = y[i_peak]
    if i_set >= 0:
        sett[np.searchsorted(ts, t[i_set])] = y[i_set]
    ys = y[idx]
    sat = ys.copy()
    if saturated is not None:
        sat = np.interp(ts, saturated.t, saturated.theta)
    data = (
        ts,
        sat,
        ys,
        target,
        limit,
        np.full(n, fv * 1.02),
        np.full(n, fv * 0.98),
        peak,
        sett,
    )
    return ref_checked(data, gaps=(7, 8))


# -- helpers ---------------------------------------------------------------------------------


def random_inputs(rng: random.Random) -> dict[str, Any]:
    """Panel values of a random design: any preset, controller, spec, model and options."""
    return {
        **DEFAULTS,
        **inputs_from_preset(rng.randrange(len(PRESETS))),
        "overshoot_pct": rng.uniform(0.5, 45.0),
        "settling_time": 10 ** rng.uniform(-1.5, 0.7),
        "controller": rng.choice(["P", "PD", "PID"]),
        "full": rng.random() < 0.7,
        "saturation": rng.random() < 0.4,
        "anti_windup": rng.random() < 0.5,
        "voltage_plots": True,
        "pd_terms": True,
    }


def frames(seed: int, count: int) -> list[Any]:
    """``count`` analysed frames of random designs (designs that fail analysis are skipped)."""
    rng = random.Random(seed)
    out = []
    while len(out) < count:
        frame = compute_single(random_inputs(rng))
        if frame.analysis is not None:
            out.append(frame)
    return out


def outcome(fn: Any, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
    """("ok", result) or ("raises", exception type, message) of ``fn(*args, **kwargs)``."""
    try:
        return ("ok", fn(*args, **kwargs))
    except (ValueError, OverflowError) as exc:
        return ("raises", type(exc), str(exc))


def same_series(a: WireSeries, b: WireSeries) -> bool:
    """Whether two wire series are written the same: type, dtype and bytes of arrays; each
    float of lists (NaN as NaN, zeros with their sign, None as None)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if x is None or y is None:
            if x is not y:
                return False
        elif not (x == y and math.copysign(1, x) == math.copysign(1, y)) and not (
            x != x and y != y
        ):
            return False
    return True


def same_arrays(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> bool:
    """Whether two tuples of float arrays hold the same bytes."""
    return len(a) == len(b) and all(
        x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
        for x, y in zip(a, b, strict=True)
    )


ROLES = {
    "step": pane._STEP,
    "voltage": pane._VOLTAGE,
    "disturbance": pane._DISTURBANCE,
    "pd_terms": {},
}


# -- the tests -------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_locus_figure_json_is_the_reference_json(seed: int) -> None:
    """locus_figure writes the same JSON as before for random designs, styles, no spec."""
    for frame in frames(seed, 40):
        a = frame.analysis
        for spec in (frame.spec, None):
            for style in (NORMAL, PRESENT):
                new = plots.locus_figure(a, spec, style).to_json()
                assert new == ref_locus_figure(a, spec, style).to_json()


def test_locus_view_is_the_reference_view() -> None:
    """locus_view gives the same ranges and hidden poles as before."""
    for frame in frames(4, 60):
        for spec in (frame.spec, None):
            assert plots.locus_view(frame.analysis, spec) == ref_locus_view(frame.analysis, spec)


def root_walks(rng: np.random.Generator) -> np.ndarray:
    """Random (gains, branches) roots: random walks, sometimes with non-finite samples, a
    stiff branch far out, or a branch that leaves and re-enters the view."""
    n = int(rng.choice([0, 1, 2, 3, 5, MAX_LOCUS_POINTS, MAX_LOCUS_POINTS + 1, 150, 300]))
    nb = int(rng.integers(1, 6))
    steps = rng.normal(size=(n, nb)) + 1j * rng.normal(size=(n, nb))
    roots = np.cumsum(steps, axis=0) * rng.choice([0.1, 1.0, 10.0, 1e3])
    if n and rng.random() < 0.3:
        bad = [np.nan, np.inf, -np.inf, complex(np.nan, 1.0), complex(1.0, np.inf)]
        roots.flat[rng.integers(0, roots.size, 5)] = rng.choice(bad)
    if n and rng.random() < 0.2:
        roots[:, 0] = -1e6
    return roots


def test_branches_are_the_reference_branches() -> None:
    """_branches keeps the same samples, gaps and rounding as before on random roots."""
    rng = np.random.default_rng(11)
    for _ in range(1500):
        roots = root_walks(rng)
        x0, x1, y1 = rng.uniform(-20, -1), rng.uniform(0, 5), rng.uniform(0.5, 20)
        views = [((x0, x1), (-y1, y1)), ((x0, x1), (0.0, 0.0)), ((x0, math.inf), (-y1, y1))]
        for xr, yr in views:
            with np.errstate(all="ignore"):
                want = ref_branches(roots, xr, yr)
                got = plots._branches(roots, xr, yr)
            assert len(got) == len(want)
            for (gx, gy), (wx, wy) in zip(got, want, strict=True):
                assert same_arrays((gx, gy), (wx, wy))


def test_keep_indices_are_the_reference_indices() -> None:
    """keep_indices picks the same samples as before, gaps and forced samples included."""
    rng = np.random.default_rng(12)
    for _ in range(1500):
        n = int(rng.choice([0, 2, 3, 50, 161, 500]))
        m = int(rng.integers(0, 4))
        x = np.sort(rng.uniform(0, 10, n)) if rng.random() < 0.8 else np.zeros(n)
        curves = [np.cumsum(rng.normal(size=n)) * 10 ** rng.uniform(-3, 3) for _ in range(m)]
        if curves and n and rng.random() < 0.3:
            curves[0][rng.integers(0, n, 3)] = rng.choice([np.nan, np.inf, -np.inf])
        if curves and rng.random() < 0.1:
            curves[0][:] = 1e308
        forced = rng.integers(-5, n + 5, int(rng.integers(0, 4))).tolist()
        budget = int(rng.choice([20, CHART_BUDGET]))
        with np.errstate(all="ignore"):
            want = ref_keep_indices(x, curves, budget, forced)
            got = wire.keep_indices(x, curves, budget, forced)
        assert got.dtype == want.dtype
        assert got.tolist() == want.tolist()


@pytest.mark.parametrize("seed", [5, 6])
def test_chart_data_and_wire_form_are_the_reference_ones(seed: int) -> None:
    """step_plot's arrays and every chart's wire form (as the pane makes it) are the same."""
    for frame in frames(seed, 40):
        a, spec = frame.analysis, frame.spec
        if a.stable:
            new = plots.step_plot(a, spec, None)
            assert same_arrays(new.data, ref_step_plot(a, spec, None).data)
        charts = {
            "step": frame.step,
            "voltage": frame.voltage,
            "disturbance": frame.disturbance,
            "pd_terms": frame.pd_terms,
        }
        for name, data in charts.items():
            if data is None:
                continue
            want = ref_chart(data.data, **ROLES[name])
            got = pane._wire({}, name, data, **ROLES[name])
            assert len(got) == len(want)
            assert all(same_series(g, w) for g, w in zip(got, want, strict=True)), name


def test_step_plot_with_saturation_is_the_reference_one() -> None:
    """With a clipped simulation the step chart's arrays are the same as before."""
    sat = [f for f in frames(7, 60) if f.analysis.stable]
    for frame in sat[:20]:
        a = frame.analysis
        t = np.asarray(a.t)
        clipped = Saturated(t=t * 1.5, theta=np.asarray(a.y) * 0.9, e_m=np.asarray(a.y))
        new = plots.step_plot(a, frame.spec, clipped)
        assert same_arrays(new.data, ref_step_plot(a, frame.spec, clipped).data)
        want = ref_chart(new.data, **pane._STEP)
        got = pane._wire({}, "step", new, **pane._STEP)
        assert all(same_series(g, w) for g, w in zip(got, want, strict=True))


def test_constant_levels_are_the_samples_they_stand_for() -> None:
    """A step chart's levels repeat its constant series, and the wire form is the same with
    and without them."""
    for frame in frames(8, 30):
        data = frame.step
        if data is None:
            continue
        for array, level in zip(data.data, data.levels, strict=False):
            if level is not None:
                assert array.tolist() == [level] * array.size
        with_levels = wire.chart(data.data, levels=data.levels, **pane._STEP)
        without = wire.chart(data.data, **pane._STEP)
        assert all(same_series(g, w) for g, w in zip(with_levels, without, strict=True))


def test_wire_chart_writes_non_finite_constants_and_markers_as_before() -> None:
    """Constants holding zeros of both signs or gaps, and markers holding infinities, are
    written as before."""
    n = 400
    x = np.linspace(0.0, 1.0, n)
    curve = np.sin(7 * x)
    zeros = np.zeros(n)
    zeros[::3] = -0.0
    gappy = np.full(n, 2.0)
    gappy[10] = np.inf
    marker = np.full(n, np.nan)
    marker[[10, 200]] = (1.5, -np.inf)
    data = (x, curve, curve, zeros, gappy, np.full(n, -3.0), marker)
    roles: dict[str, Any] = dict(constants=(3, 4, 5), markers=(6,), shadows={1: 2})
    want = ref_chart(data, **roles)
    got = wire.chart(data, **roles)
    assert all(same_series(g, w) for g, w in zip(got, want, strict=True))
    kept = wire.keep_indices(x, [curve], CHART_BUDGET, [10, 200]).tolist()
    assert got[4][kept.index(10)] is None
    assert got[6][kept.index(10)] == 1.5 and math.isnan(got[6][kept.index(200)])


def test_same_array_is_equal_to_itself_unless_it_holds_nan() -> None:
    """The shadow test treats one array as np.array_equal does."""
    a = np.array([1.0, np.inf, 3.0])
    b = np.array([1.0, np.nan])
    assert wire._same(a, a) is np.array_equal(a, a) is True
    assert wire._same(b, b) is np.array_equal(b, b) is False
    assert wire._same(a, a.copy()) is True
    assert wire._same(np.zeros(0), np.zeros(0)) is True


def test_axis_sizes_are_the_reference_sizes() -> None:
    """uPlot axis widths, right paddings and the locus margins are the same as before."""
    rng = random.Random(9)
    for _ in range(4000):
        lo = rng.choice(
            [0.0, -0.0, rng.uniform(-1e4, 1e4), rng.uniform(-1, 1), 10 ** rng.uniform(-6, 6)]
        )
        lo = rng.choice([lo, lo, lo, math.nan, math.inf])
        hi = rng.choice([lo, lo + 10 ** rng.uniform(-8, 5), rng.uniform(-1e4, 1e4)])
        for style in (NORMAL, PRESENT):
            for new, old in (
                (plots.uplot_y_size, ref_uplot_y_size),
                (plots.uplot_right_pad, ref_uplot_right_pad),
            ):
                assert outcome(new, lo, hi, style) == outcome(old, lo, hi, style)
            xr, yr = (lo, hi), (-abs(hi), abs(hi))
            assert outcome(plots.locus_margins, xr, yr, style) == outcome(
                ref_locus_margins, xr, yr, style
            )
            assert outcome(plots.axis_labels, lo, hi, **PLOTLY_TICKS) == outcome(
                ref_axis_labels, lo, hi, **PLOTLY_TICKS
            )


def test_data_ranges_and_pane_sizes_are_the_reference_ones() -> None:
    """data_range reads the same (min, max) as before, the pane sizes its axes the same."""
    for frame in frames(10, 30):
        charts = {
            "step": frame.step,
            "terms": frame.pd_terms,
            "voltage": frame.voltage,
            "disturbance": frame.disturbance,
        }
        want_y, want_x = [], []
        for name, data in charts.items():
            if data is None:
                continue
            auto = pane._auto(name, NORMAL)
            assert plots.data_range(data.data[1:], auto) == ref_data_range(data.data[1:], auto)
            lo, hi = ref_data_range(data.data[1:], auto)
            want_y.append((name, ref_uplot_y_size(lo, hi, NORMAL)))
            t0, t1 = ref_data_range(data.data[:1], (True,))
            want_x.append((name, ref_uplot_right_pad(t0, t1, NORMAL)))
        assert pane._sizes(NORMAL, charts) == (tuple(want_y), tuple(want_x))
    gappy = [np.array([np.nan, 2.0, -np.inf]), np.array([5.0, np.nan]), np.array([9.0])]
    for auto in [(True, True, False), (False, True, True), (False, False, False)]:
        assert plots.data_range(gappy, auto) == ref_data_range(gappy, auto)


def test_non_finite_response_samples_are_refused_with_the_message() -> None:
    """A non-finite sample in a checked series, or a non-finite level, is refused by name."""
    message = "the response has non-finite samples (values too extreme to draw)"
    with pytest.raises(ValueError) as err:
        plots._require_finite([np.array([0.0, 1.0]), np.array([2.0, np.nan])])
    assert str(err.value) == message
    with pytest.raises(ValueError) as err:
        plots._require_finite([np.array([0.0])], [1.0, math.inf])
    assert str(err.value) == message
    plots._require_finite([np.zeros(0), np.array([1e308, -1e308])], [0.0])
    with pytest.raises(ValueError) as err:
        plots._checked((np.zeros(3), np.array([1.0, np.inf, 0.0]), np.full(3, np.nan)), gaps=(2,))
    assert str(err.value) == message
