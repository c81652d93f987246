"""The step-metrics rewrites give the results of the code they replaced.

References below are the previous implementations (copied unchanged, names prefixed
``ref``): the Hermite helpers building lists of pieces, peak_of / _first_reach / settling_of
on _interval and _critical. The rewrites inline those helpers with the same floating-point
operations, so the figures must agree to 1e-12 relative (they are in fact bit-identical).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import manual_gains, plants

from robolab.core import locus as L
from robolab.core import response as R


def ref_critical(c: tuple[float, float, float, float]) -> list[float]:
    """Points in (0, 1) where the cubic's derivative c1 + 2 c2 x + 3 c3 x^2 vanishes."""
    a, b, cc = 3.0 * c[3], 2.0 * c[2], c[1]
    out: list[float] = []
    if a == 0.0:
        if b != 0.0:
            out.append(-cc / b)
    else:
        disc = b * b - 4.0 * a * cc
        if disc >= 0.0:
            q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
            out.append(q / a)
            if q != 0.0:
                out.append(cc / q)
    res = [x for x in out if 0.0 < x < 1.0]
    if len(res) == 2 and res[1] < res[0]:
        res.reverse()  # sorted(), for (at most) two points
    return res


def ref_crossing(c: tuple[float, float, float, float], level: float, last: bool) -> float | None:
    """First (or last) x in [0, 1] with cubic(x) = level, or None."""
    pts = [0.0, *ref_critical(c), 1.0]
    pieces = list(itertools.pairwise(pts))
    if last:
        pieces.reverse()
    c0, c1, c2, c3 = c
    # the cubic and its derivative by Horner, inline (this runs a few times per metric)
    d2, d1 = 3.0 * c3, 2.0 * c2
    for lo, hi in pieces:
        flo = ((c3 * lo + c2) * lo + c1) * lo + c0 - level
        fhi = ((c3 * hi + c2) * hi + c1) * hi + c0 - level
        if flo == 0.0 and not last:
            return lo
        if fhi == 0.0 and last:
            return hi
        if (flo < 0.0) == (fhi < 0.0):
            continue
        # monotone piece with a sign change: safeguarded Newton / bisection
        x = lo + (hi - lo) * flo / (flo - fhi)
        for _ in range(60):
            fx = ((c3 * x + c2) * x + c1) * x + c0 - level
            if fx == 0.0:
                return x
            if (fx < 0.0) == (flo < 0.0):
                lo, flo = x, fx
            else:
                hi = x
            d = (d2 * x + d1) * x + c1
            xn = x - fx / d if d != 0.0 else 0.5 * (lo + hi)
            if not lo < xn < hi:
                xn = 0.5 * (lo + hi)
            if abs(xn - x) <= 1e-15 * max(1.0, abs(x)):
                return xn
            x = xn
        return x
    return None


def ref_interval(t: np.ndarray, y: np.ndarray, dy: np.ndarray, i: int):
    """Step h and Hermite coefficients of interval [t_i, t_(i+1)] (Python floats)."""
    item_t, item_d = t.item, dy.item
    h = item_t(i + 1) - item_t(i)
    y0, y1 = y.item(i), y.item(i + 1)
    m0, m1 = h * item_d(i), h * item_d(i + 1)
    # _hermite(y0, y1, m0, m1), inline (this runs a few times per metric)
    return h, (y0, m0, -3.0 * y0 - 2.0 * m0 + 3.0 * y1 - m1, 2.0 * y0 + m0 - 2.0 * y1 + m1)


def ref_newton(exact: object, which: int, level: float, x: float, lo: float, hi: float) -> float:
    """Solve y^(which)(x) = level by Newton inside [lo, hi] from the Hermite estimate x.

    Newton converges quadratically from a good Hermite estimate, so once a correction is
    below 1e-7 of the interval the next one would be below rounding: stop there. When a step
    leaves the interval or six steps do not converge (a coarse interval over a fast mode, where
    the Hermite estimate is poor), the root is bracketed by the interval's ends and found by
    safeguarded Newton; without a bracket the Hermite value is kept.
    """
    tiny = 1e-7 * (hi - lo)
    x0 = x
    for _ in range(6):
        v = exact(x)
        d = v[which + 1]
        if d == 0.0:
            return x
        xn = x - (v[which] - level) / d
        if not lo <= xn <= hi:
            break
        if abs(xn - x) <= tiny:
            return xn
        x = xn
    return ref_bracketed(exact, which, level, x0, lo, hi)


def ref_bracketed(exact: object, which: int, level: float, x: float, lo: float, hi: float) -> float:
    """Safeguarded Newton (bisection when a step leaves the bracket) for y^(which) = level."""
    flo = exact(lo)[which] - level
    fhi = exact(hi)[which] - level
    if flo == 0.0:
        return lo
    if fhi == 0.0:
        return hi
    if (flo < 0.0) == (fhi < 0.0):
        return x
    neg_lo = flo < 0.0
    if not lo < x < hi:
        x = 0.5 * (lo + hi)
    for _ in range(100):
        v = exact(x)
        f = v[which] - level
        if f == 0.0:
            return x
        if (f < 0.0) == neg_lo:
            lo = x
        else:
            hi = x
        d = v[which + 1]
        xn = x - f / d if d != 0.0 else 0.5 * (lo + hi)
        if not lo < xn < hi:
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-15 * max(1.0, abs(x)) or hi - lo <= 1e-15 * max(1.0, abs(x)):
            return xn
        x = xn
    return x


def ref_flip(exact: object, sign: float) -> object:
    if exact is None or sign > 0:
        return exact

    def neg(x: float) -> tuple[float, float, float]:
        a, b, c = exact(x)
        return -a, -b, -c

    return neg


def ref_peak_of(
    t: np.ndarray, y: np.ndarray, dy: np.ndarray, sign: float = 1.0, exact: object = None
) -> tuple[float, float]:
    """(time, value) of the maximum of sign * y: the sample maximum refined by the Hermite
    interpolant of y and y' on its two intervals, then by Newton on ``exact`` if given."""
    i = int(y.argmax()) if sign > 0 else int(y.argmin())
    best_t, best_v = float(t[i]), float(y[i])
    for j in (i - 1, i):
        if 0 <= j < t.size - 1:
            h, c = ref_interval(t, y, dy, j)
            for x in ref_critical(c):
                tc, v = float(t[j]) + h * x, R._cval(c, x)
                if exact is not None:
                    # every candidate is an exact value: the interpolant can overshoot
                    tc = ref_newton(exact, 1, 0.0, tc, float(t[j]), float(t[j + 1]))
                    v = exact(tc)[0]
                if sign * v > sign * best_v:
                    best_t, best_v = tc, v
    return best_t, best_v


def ref_first_reach(t, y, dy, level: float, exact: object = None) -> float:
    """First time y(t) >= level (y rising towards a positive final value); nan if never."""
    i = int((y >= level).argmax())
    if y.item(i) < level:
        return math.nan
    if i == 0:
        return t.item(0)
    h, c = ref_interval(t, y, dy, i - 1)
    x = ref_crossing(c, level, last=False)
    tc = t.item(i - 1) + h * (x if x is not None else 1.0)
    if exact is not None:
        tc = ref_newton(exact, 0, level, tc, t.item(i - 1), t.item(i))
    return tc


def ref_settling_of(
    t, y, dy, final: float, band: float = R.SETTLING_BAND, exact: object = None
) -> float:
    """Last time |y/final - 1| >= band, refined between samples; nan if not settled."""
    tol = band * abs(final)
    dev = np.subtract(y, final)
    np.abs(dev, out=dev)  # |y - final|, also read for the tail below
    outside = dev >= tol
    n = t.size
    i = n - 1 - int(outside[::-1].argmax())
    if not outside[i]:
        return float(t[0])
    if i >= n - 1:
        return math.nan
    h, c = ref_interval(t, y, dy, i)
    level = final + math.copysign(tol, float(y[i]) - final)
    x = ref_crossing(c, level, last=True)
    if x is None:
        # Sample i is outside and i+1 inside, so the crossing exists; the cubic shows no
        # sign change only when a sample lies on the band edge to rounding: take that end.
        x = 1.0 if abs(R._cval(c, 1.0) - level) < abs(R._cval(c, 0.0) - level) else 0.0
    ts = float(t[i]) + h * x
    lo, hi = float(t[i]), float(t[i + 1])
    # an excursion hidden between two samples inside the band needs an extremum there (a
    # sign change of y'), and can only rise above the samples' deviation by about
    # h |y''| h / 8 <= h |dy_(j+1) - dy_j| / 8: only such intervals near the band are checked
    tail_dy = dy[i + 1 :]
    sb = np.signbit(tail_dy)
    flips = (sb[:-1] != sb[1:]).nonzero()[0]
    near: list[int] = []
    if 0 < flips.size <= 16:
        # a few extrema (the usual case): the same test on Python floats, element by element
        dev_i, dy_i, hq = dev.item, dy.item, 0.25 * h
        for j in flips.tolist():
            a, b = dev_i(i + 1 + j), dev_i(i + 2 + j)
            m = a if (a >= b or a != a) else b  # np.maximum: NaN wins
            if abs(dy_i(i + 2 + j) - dy_i(i + 1 + j)) * hq + m >= tol:
                near.append(j)
    elif flips.size:
        dev = dev[i + 1 :]
        f1 = flips + 1
        ddy = tail_dy[f1] - tail_dy[flips]
        np.abs(ddy, out=ddy)
        ddy *= 0.25 * h
        ddy += np.maximum(dev[flips], dev[f1])
        near = flips[ddy >= tol].tolist()
    for j in reversed(near):
        j += i + 1
        h, c = ref_interval(t, y, dy, j)
        for xc in reversed(ref_critical(c)):
            v = R._cval(c, xc)
            if abs(v - final) >= tol:
                level = final + math.copysign(tol, v - final)
                cc = (c[0] - level, c[1], c[2], c[3])
                xe = ref_crossing(cc, 0.0, last=True)
                ts = float(t[j]) + h * (xe if xe is not None else xc)
                lo, hi = float(t[j]), float(t[j + 1])
                break
        else:
            continue
        break
    if exact is not None:
        ts = ref_newton(exact, 0, level, ts, lo, hi)
    return ts


def ref_step_metrics(
    t: np.ndarray, y: np.ndarray, dy: np.ndarray, final: float, exact: object = None
) -> R.StepMetrics:
    """Step-response figures of samples ``y`` (derivative ``dy``) with the given final value.

    Same conventions as ``control.step_info`` (peak = max |y| and its time; overshoot from
    max(sign(final) y); 2 % settling: last exit from the band; rise from the first time at
    10 % to the first at 90 %), refined between samples by Hermite interpolation and, when
    ``exact`` evaluates the response anywhere (the modal sum), by Newton steps on it.
    """
    nan = math.nan
    if not (math.isfinite(final) and final != 0.0):
        return R.StepMetrics(final, nan, nan, nan, nan, nan, 1.0 - final)
    sgn = 1.0 if final > 0 else -1.0
    ys, dys = (y, dy) if sgn > 0 else (-y, -dy)
    ex = ref_flip(exact, sgn)
    t_os, v_os = ref_peak_of(t, ys, dys, 1.0, ex)
    overshoot = max(0.0, (v_os - abs(final)) / abs(final)) if v_os > 0 else 0.0
    # peak of |y| (python-control's Peak / PeakTime): the overshoot peak unless the response
    # undershoots further than it overshoots
    t_pk, v_pk = t_os, v_os
    if float(np.minimum.reduce(ys)) < -v_os:
        t_pk, v_pk = ref_peak_of(t, ys, dys, -1.0, ex)
    t10 = ref_first_reach(t, ys, dys, R.RISE_LIMITS[0] * abs(final), ex)
    t90 = ref_first_reach(t, ys, dys, R.RISE_LIMITS[1] * abs(final), ex)
    return R.StepMetrics(
        final_value=final,
        overshoot=overshoot,
        peak=abs(v_pk),
        peak_time=t_pk,
        settling_time=ref_settling_of(t, y, dy, final, exact=exact),
        rise_time=t90 - t10,
        steady_state_error=1.0 - final,
    )


def close(a: float, b: float, rel: float = 1e-12) -> bool:
    """a and b within rel of each other (NaN matching NaN)."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= rel * max(abs(a), abs(b)) or a == b


def responses(plant, gains, n: int, stretch: float):
    """(modes, t, rows) of analyze()'s three responses on a grid of n samples."""
    model = R.plant_model(plant)
    num, _, char, dnum = R.loop_polys(model, gains)
    pl = L.rootlist(L._trimmed(char))
    vnum = L.pmul(R.controller_polys(gains)[0], model.den)
    modes = R.modal_coefficients(pl, char, [num, vnum, dnum])
    if modes is None or not all(p.real < 0.0 for p in pl):
        return None
    finals = [R.dc_gain(num, char), R.dc_gain(dnum, char)]
    amps = R.grid_modes(modes, np.array(pl), char, [0, 2], [num, dnum])[1]
    (tf, _), _ = R.choose_t_final(modes.poles, amps, finals, n)
    t = np.linspace(0.0, stretch * tf, n)
    with np.errstate(all="ignore"):
        rows = R.modal_eval_quiet(modes, slice(0, 3), t)
    if not np.isfinite(rows).all():
        return None
    return modes, t, rows


@settings(max_examples=300, deadline=None)
@given(
    plant=plants,
    gains=manual_gains(),
    n=st.integers(10, 2000),
    stretch=st.floats(0.2, 3.0),
    polish=st.booleans(),
)
def test_step_metrics_and_peaks_equal_the_previous_code(plant, gains, n, stretch, polish):
    """step_metrics and peak_of (step, voltage, disturbance; with and without Newton on the
    exact modal sum) agree with the previous implementation to 1e-12 relative."""
    got = responses(plant, gains, n, stretch)
    if got is None:
        return
    modes, t, rows = got
    for k, sign in ((0, 1.0), (1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0)):
        ex = R.modal_exact(modes, k) if polish else None
        y, dy = rows[k], rows[3 + k]
        new, old = R.peak_of(t, y, dy, sign, ex), ref_peak_of(t, y, dy, sign, ex)
        assert close(new[0], old[0]) and close(new[1], old[1])
    ex = R.modal_exact(modes, 0) if polish else None
    for final in (modes.finals[0], -modes.finals[0]):
        y, dy = (rows[0], rows[3]) if final == modes.finals[0] else (-rows[0], -rows[3])
        new_m = R.step_metrics(t, y, dy, final, R._flip(ex, math.copysign(1.0, final)))
        old_m = ref_step_metrics(t, y, dy, final, R._flip(ex, math.copysign(1.0, final)))
        for field in new_m.__dataclass_fields__:
            assert close(getattr(new_m, field), getattr(old_m, field)), field


@settings(max_examples=300, deadline=None)
@given(
    y=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=40),
    level=st.floats(-1.0, 1.5),
)
def test_first_reach_equals_the_previous_code_on_rough_samples(y, level):
    """_first_reach on arbitrary samples (unreached levels, reached at t = 0) agrees with
    the previous implementation bit for bit."""
    ya = np.array(y)
    t = np.linspace(0.0, 1.0, ya.size)
    dy = np.gradient(ya, t)
    new, old = R._first_reach(t, ya, dy, level), ref_first_reach(t, ya, dy, level)
    assert (math.isnan(new) and math.isnan(old)) or new == old
