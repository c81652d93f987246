"""The speed rewrites of issue 11 give the results of the code they replaced.

Each reference below is the previous implementation, kept here as the oracle: the batched
kernels (cubic roots, branch matching, gain grid) must agree bit for bit, the memoised and
closed-form target-system helpers (176.39) to rounding.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from exact import same_bits
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq
from strategies import decade, manual_gains, plants

from robolab import AnalysisError, Gains, Motor, ParameterError, Plant, Spec
from robolab.core import analysis as A
from robolab.core import locus as L
from robolab.core import response as R
from robolab.core import specs as S

CTMS = Motor(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)


# -- references: the previous implementations -----------------------------------------------


def ref_ideal_step(zeta, wn, t):
    """176.39 as printed: 1 - e^(-zeta wn t) [zeta/sqrt(1-zeta^2) sin(wd t) + cos(wd t)]."""
    t = np.asarray(t, dtype=float)
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    k = zeta / math.sqrt(1.0 - zeta * zeta)
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        return 1.0 - np.exp(-zeta * wn * t) * (k * np.sin(wd * t) + np.cos(wd * t))


def ref_settling_time(zeta, wn, band=0.02):
    """The previous 4001-sample scan of [0, t_env] refined by Brent."""
    t_env = -math.log(band * math.sqrt(1.0 - zeta * zeta)) / (zeta * wn)
    t = np.linspace(0.0, t_env, 4001)
    outside = np.nonzero(np.abs(ref_ideal_step(zeta, wn, t) - 1.0) >= band)[0]
    i = int(outside[-1])
    if i + 1 >= t.size:
        return float(t_env)

    def f(tt):
        return float(abs(ref_ideal_step(zeta, wn, np.array([tt]))[0] - 1.0) - band)

    return float(brentq(f, t[i], t[i + 1], xtol=1e-14, rtol=1e-12))


def ref_quadratic(b1, b2):
    disc = b1 * b1 - 4.0 * b2
    real = disc >= 0.0
    sq = np.sqrt(np.abs(disc))
    t = -0.5 * (b1 + np.copysign(sq, b1))
    half = -0.5 * b1
    re1 = np.where(real, t, half)
    re2 = np.where(real & (t != 0.0), b2 / t, half)
    im = np.where(real, 0.0, 0.5 * sq)
    return re1, re2, im


def ref_cubic(a, b, c):
    n = a.shape[0]
    a3 = a * (1.0 / 3.0)
    aa = a3 * a3
    big_p = b * (1.0 / 3.0) - aa
    big_q = 0.5 * c + a3 * (aa - 0.5 * b)
    disc = big_q * big_q + big_p * big_p * big_p
    u = np.cbrt(-big_q - np.copysign(np.sqrt(np.abs(disc)), big_q))
    t = u - big_p / u
    idx = np.flatnonzero(disc < 0.0)
    if idx.size:
        m = np.sqrt(-big_p[idx])
        theta = np.arccos(np.clip(-big_q[idx] / (m * m * m), -1.0, 1.0)) * (1.0 / 3.0)
        two_m = 2.0 * m
        sh = a3[idx]
        t0 = two_m * np.cos(theta)
        t2 = two_m * np.cos(theta + 2.0 * math.pi / 3.0)
        t[idx] = np.where(np.abs(t0 - sh) >= np.abs(t2 - sh), t0, t2)
    r = t - a3
    rr = r * r
    polish = rr * 1e4 < np.abs(b)
    if polish.any():
        idx = np.flatnonzero(polish)
        ri, ai, bi, ci = r[idx], a[idx], b[idx], c[idx]
        for _ in range(2):
            f = ((ri + ai) * ri + bi) * ri + ci
            df = (3.0 * ri + 2.0 * ai) * ri + bi
            ri = np.where(df != 0.0, ri - f / np.where(df != 0.0, df, 1.0), ri)
        r[idx] = ri
        rr = r * r
    big = rr * np.abs(r) > np.abs(c)
    q1f = a + r
    q0b = -c / r
    q1 = np.where(big, (q0b - b) / r, q1f)
    q0 = np.where(big, q0b, b + r * q1f)
    re1, re2, im = ref_quadratic(q1, q0)
    out = np.empty((3, n), dtype=complex)
    out.real[0], out.imag[0] = r, 0.0
    out.real[1], out.real[2] = re1, re2
    out.imag[1], out.imag[2] = im, -im
    return out


def ref_match_t(rt):
    d, n = rt.shape
    if n <= 1 or d <= 1:
        return rt
    perms, score, comp, ident = L._perm_tables(d)
    c = rt[:, :-1].mean(axis=0)
    g = ((rt[:, None, :-1] - c).conj() * (rt[None, :, 1:] - c)).real.reshape(d * d, n - 1)
    step = (score @ g).argmax(axis=0)
    ids = np.empty(n, dtype=np.intp)
    ids[0] = ident
    for i in range(n - 1):
        ids[i + 1] = comp[step[i], ids[i]]
    return rt[perms[ids].T, np.arange(n)]


def ref_gain_grid(n_gains, special, k_start=math.inf):
    special = sorted(k for k in special if math.isfinite(k) and k > 0.0)
    k_max = max(L.K_SPAN, L.K_PAST * max([1.0, *special]))
    k_lo = min(1e-3 * min([1.0, *special]), k_start)
    per = max(2, min(6, n_gains // (6 * (len(special) + 1))))
    deltas = np.geomspace(1e-4, 0.3, per)
    cluster = np.concatenate([1.0 - deltas, [1.0], 1.0 + deltas])
    n_base = max(8, n_gains - 2 - cluster.size * len(special))
    base = k_lo * np.exp(math.log(k_max / k_lo) * np.linspace(0.0, 1.0, n_base))
    base[-1] = k_max
    g = np.concatenate([base, np.array([0.0, 1.0])] + [ks * cluster for ks in special])
    g.sort()
    g = g[np.concatenate(([True], g[1:] > g[:-1])) & (g <= k_max)]
    return g, int(g.searchsorted(1.0))


def ref_cval(c, x):
    return ((c[3] * x + c[2]) * x + c[1]) * x + c[0]


def ref_critical(c):
    a, b, cc = 3.0 * c[3], 2.0 * c[2], c[1]
    out = []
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
    return sorted(x for x in out if 0.0 < x < 1.0)


def ref_crossing(c, level, last):
    pieces = list(itertools.pairwise([0.0, *ref_critical(c), 1.0]))
    if last:
        pieces.reverse()
    for lo, hi in pieces:
        flo, fhi = ref_cval(c, lo) - level, ref_cval(c, hi) - level
        if flo == 0.0 and not last:
            return lo
        if fhi == 0.0 and last:
            return hi
        if (flo < 0.0) == (fhi < 0.0):
            continue
        x = lo + (hi - lo) * flo / (flo - fhi)
        for _ in range(60):
            fx = ref_cval(c, x) - level
            if fx == 0.0:
                return x
            if (fx < 0.0) == (flo < 0.0):
                lo, flo = x, fx
            else:
                hi = x
            d = (3.0 * c[3] * x + 2.0 * c[2]) * x + c[1]
            xn = x - fx / d if d != 0.0 else 0.5 * (lo + hi)
            if not lo < xn < hi:
                xn = 0.5 * (lo + hi)
            if abs(xn - x) <= 1e-15 * max(1.0, abs(x)):
                return xn
            x = xn
        return x
    return None


def ref_interval(t, y, dy, i):
    h = float(t[i + 1]) - float(t[i])
    y0, y1, m0, m1 = float(y[i]), float(y[i + 1]), h * float(dy[i]), h * float(dy[i + 1])
    return h, (y0, m0, -3.0 * y0 - 2.0 * m0 + 3.0 * y1 - m1, 2.0 * y0 + m0 - 2.0 * y1 + m1)


def ref_settling_of(t, y, dy, final, band=0.02):
    """The previous settling_of (without Newton polishing), on the previous helpers."""
    tol = band * abs(final)
    outside = np.abs(y - final) >= tol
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
        x = 1.0 if abs(ref_cval(c, 1.0) - level) < abs(ref_cval(c, 0.0) - level) else 0.0
    ts = float(t[i]) + h * x
    tail_dy = dy[i + 1 :]
    sb = np.signbit(tail_dy)
    flips = np.flatnonzero(sb[:-1] != sb[1:])
    if flips.size:
        dev = np.abs(y[i + 1 :] - final)
        near = (
            np.maximum(dev[flips], dev[flips + 1])
            + 0.25 * h * np.abs(tail_dy[flips + 1] - tail_dy[flips])
            >= tol
        )
        flips = flips[near]
    for j in reversed(flips.tolist()):
        j += i + 1
        h, c = ref_interval(t, y, dy, j)
        for xc in reversed(ref_critical(c)):
            v = ref_cval(c, xc)
            if abs(v - final) >= tol:
                level = final + math.copysign(tol, v - final)
                cc = (c[0] - level, c[1], c[2], c[3])
                xe = ref_crossing(cc, 0.0, last=True)
                ts = float(t[j]) + h * (xe if xe is not None else xc)
                break
        else:
            continue
        break
    return ts


# -- target system (176.39) ------------------------------------------------------------------

zetas = st.floats(1e-3, 0.999)


@settings(max_examples=300, deadline=None)
@given(zeta=zetas, wn=decade(1e-3, 1e6), frac=st.lists(st.floats(0.0, 1.0), min_size=1))
def test_ideal_step_equals_the_printed_176_39(zeta, wn, frac):
    """The phase form of ideal_step equals the printed 176.39 to 1e-12 at any time."""
    t = np.array(frac) * (60.0 / (zeta * wn))
    assert np.max(np.abs(S.ideal_step(zeta, wn, t) - ref_ideal_step(zeta, wn, t))) <= 1e-12


def test_ideal_step_keeps_scalars_and_shapes():
    """A scalar time gives a numpy scalar and a 2-D grid a 2-D array, as before."""
    y = S.ideal_step(0.5, 2.0, 0.7)
    assert isinstance(y, np.float64)
    assert y == pytest.approx(float(ref_ideal_step(0.5, 2.0, 0.7)), abs=1e-15)
    assert S.ideal_step(0.5, 2.0, np.zeros((2, 3))).shape == (2, 3)


@settings(max_examples=300, deadline=None)
@given(zeta=zetas, wn=decade(1e-3, 1e9))
def test_settling_memo_returns_the_uncached_value(zeta, wn):
    """The memoised settling time is the uncached computation's, for a Spec too."""
    fresh = S._settling_time.__wrapped__(zeta, wn, 0.02)
    assert S.ideal_settling_time(zeta, wn) == fresh
    assert S.ideal_settling_time(zeta, wn) == fresh  # second call: from the memo
    if 4.0 / (zeta * wn) <= 1e6 and wn <= 1e8:  # a Spec's t_s <= 1e6 s, its w_n <= 1e9
        spec = Spec.from_zeta_wn(zeta, wn)
        assert spec.true_settling_time == S._settling_time.__wrapped__(spec.zeta, spec.wn, 0.02)


@settings(max_examples=200, deadline=None)
@given(zeta=zetas, wn=decade(1e-2, 1e6), band=st.floats(1e-4, 0.5))
def test_settling_time_is_the_last_exit_from_the_band(zeta, wn, band):
    """|r_1 - 1| = band at t_s (to 1e-12) and < band for three periods after it."""
    ts = S._settling_time.__wrapped__(zeta, wn, band)
    dev = abs(float(S.ideal_step(zeta, wn, np.array([ts]))[0]) - 1.0)
    assert dev == pytest.approx(band, abs=1e-12)
    period = 2.0 * math.pi / (wn * math.sqrt(1.0 - zeta * zeta))
    after = ts + np.linspace(1e-9 * ts + 1e-12 * period, 3.0 * period, 30001)
    assert np.max(np.abs(ref_ideal_step(zeta, wn, after) - 1.0)) < band


@settings(max_examples=150, deadline=None)
@given(zeta=st.floats(0.05, 0.999), wn=decade(1e-2, 1e6))
def test_settling_time_equals_the_previous_scan(zeta, wn):
    """Where the 4001-sample scan resolved every oscillation it gives the same t_s."""
    assert S.ideal_settling_time(zeta, wn) == pytest.approx(ref_settling_time(zeta, wn), rel=1e-9)


def test_lightly_damped_settling_is_no_longer_cut_short():
    """zeta = 1e-4 oscillates ~6000 times before settling: t_s ~ ln(1/0.02)/(zeta w_n)."""
    ts = S.ideal_settling_time(1e-4, 1.0)
    assert ts == pytest.approx(-math.log(0.02 * math.sqrt(1 - 1e-8)) / 1e-4, rel=1e-3)
    assert ref_settling_time(1e-4, 1.0) < ts - 10.0  # the scan missed the last exits


@pytest.mark.parametrize(
    ("band", "message"),
    [
        (0.0, "band must be a finite number in (0, 1) (got 0)"),
        (1.0, "band must be a finite number in (0, 1) (got 1)"),
        (math.nan, "band must be a finite number in (0, 1) (got nan)"),
    ],
)
def test_bad_band_raises(band, message):
    """ideal_settling_time names the band and its range."""
    with pytest.raises(ParameterError) as info:
        S.ideal_settling_time(0.5, 1.0, band)
    assert str(info.value) == message


# -- locus kernels ---------------------------------------------------------------------------

coefficients = st.lists(
    st.tuples(
        st.floats(-12.0, 12.0), st.sampled_from([-1.0, 1.0]), st.floats(-12.0, 12.0), st.booleans()
    ),
    min_size=3,
    max_size=3,
)


@settings(max_examples=300, deadline=None)
@given(rows=st.lists(coefficients, min_size=1, max_size=40))
def test_cubic_kernel_is_bit_identical(rows):
    """The in-place cubic gives the previous kernel's roots bit for bit (Viete, Newton
    polish and both deflations included)."""
    at = np.array(
        [[(s * 10.0**e if keep else 0.0) for e, s, _, keep in row] for row in rows]
    ).T.copy()
    with np.errstate(all="ignore"):
        new = L._cubic(at[0].copy(), at[1].copy(), at[2].copy())
        old = ref_cubic(at[0].copy(), at[1].copy(), at[2].copy())
    assert same_bits(new, old)


@settings(max_examples=200, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_locus_roots_are_roots_t_of_its_rows(plant, gains):
    """The row maxima taken from the end gains scale the rows exactly as roots_t does."""
    num, den, _, _ = R.loop_polys(R.plant_model(plant), gains)
    loc = L.root_locus(num, den)
    n = len(den) - 1
    inv = 1.0 / den[0]  # the rows as the previous root_locus built them
    d_t = np.array(den[1:]) * inv
    n_t = np.zeros(n)
    n_t[n - len(num) :] = np.array(num) * inv
    at = d_t[:, None] + n_t[:, None] * loc.gains[None, :]
    amax = [max(abs(x), abs(y)) for x, y in zip(at[:, 0], at[:, -1], strict=True)]
    with np.errstate(all="ignore"):
        bt, scale = L._scaled(at, amax)
        mine = L._roots_solve(bt)
        if scale is not None:
            mine = mine * scale
    assert same_bits(mine, L.roots_t(at))


@settings(max_examples=200, deadline=None)
@given(
    d=st.integers(2, 4),
    n=st.integers(2, 60),
    seed=st.integers(0, 2**32 - 1),
    ties=st.booleans(),
    nan_col=st.booleans(),
)
def test_match_t_is_bit_identical(d, n, seed, ties, nan_col):
    """Branch matching picks the previous argmax permutations (ties and NaN included)."""
    rng = np.random.default_rng(seed)
    rt = rng.standard_normal((d, n)) + 1j * rng.standard_normal((d, n))
    if ties:  # every column the same set of roots: many exact ties between permutations
        rt[:] = rt[:, :1]
        rt[:, ::2] = rt[::-1, ::2]
    if nan_col:
        rt[rng.integers(0, d), rng.integers(0, n)] = complex(math.nan, 0.0)
    for _ in range(3):  # shuffled columns force moves
        j = int(rng.integers(0, n))
        rt[:, j] = rt[rng.permutation(d), j]
    with np.errstate(invalid="ignore"):
        assert same_bits(L.match_t(rt.copy()), ref_match_t(rt.copy()))


@settings(max_examples=300, deadline=None)
@given(
    n_gains=st.integers(20, 2000),
    special=st.lists(
        st.one_of(decade(1e-6, 1e6), st.just(1.0), st.just(math.inf), st.just(-1.0)), max_size=4
    ),
    k_start=st.one_of(decade(1e-12, 1.0), st.just(math.inf)),
    repeat=st.booleans(),
)
def test_gain_grid_is_bit_identical(n_gains, special, k_start, repeat):
    """The gain grid written in place equals the previous one (duplicates dropped alike)."""
    if repeat and special:
        special = special + special[:1]
    g, i1 = L._gain_grid(n_gains, special, k_start)
    g0, i0 = ref_gain_grid(n_gains, special, k_start)
    assert same_bits(g, g0)
    assert i1 == i0


# -- step metrics helpers -------------------------------------------------------------------

cubics = st.tuples(*[st.floats(-1e3, 1e3, allow_subnormal=False)] * 4)


@settings(max_examples=500, deadline=None)
@given(c=cubics, level=st.floats(-1e3, 1e3), last=st.booleans())
def test_hermite_helpers_are_bit_identical(c, level, last):
    """The inlined Horner of _crossing and the two-point sort of _critical change nothing."""
    assert R._critical(c) == ref_critical(c)
    assert R._crossing(c, level, last) == ref_crossing(c, level, last)


@settings(max_examples=200, deadline=None)
@given(
    zeta=st.floats(0.005, 0.95),
    wn=decade(1e-1, 1e3),
    n=st.integers(12, 3000),
    span=st.floats(0.3, 40.0),
    ripple=st.one_of(st.just(0.0), st.floats(0.0, 0.03)),
)
def test_settling_of_is_bit_identical(zeta, wn, n, span, ripple):
    """settling_of (few extrema tested in Python, many in numpy) equals the previous code
    (without ripple the tail has a few extrema, with it hundreds)."""
    t = np.linspace(0.0, span * 4.0 / (zeta * wn), n)
    y = S.ideal_step(zeta, wn, t) + ripple * np.sin(7.0 * wn * t) * np.exp(-0.1 * zeta * wn * t)
    dy = np.gradient(y, t)
    assert same_bits(R.settling_of(t, y, dy, 1.0), ref_settling_of(t, y, dy, 1.0))
    _, c = R._interval(t, y, dy, n // 2)
    assert c == ref_interval(t, y, dy, n // 2)[1]


# -- quiet variants and small helpers --------------------------------------------------------


@settings(max_examples=100, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_quiet_variants_equal_the_public_functions(plant, gains):
    """root_locus_quiet and modal_eval_quiet give what root_locus and modal_eval give."""
    num, den, char, dnum = R.loop_polys(R.plant_model(plant), gains)
    a = L.root_locus(num, den)
    with np.errstate(all="ignore"):  # the caller's part of root_locus_quiet's contract
        b = L.root_locus_quiet(num, den, n_gains=300)
    assert same_bits(a.gains, b.gains) and same_bits(a.roots, b.roots)
    assert (a.breakaway, a.crossings, a.design_index) == (b.breakaway, b.crossings, b.design_index)
    modes = R.modal_coefficients(L.roots(char), char, [num, dnum])
    if modes is not None:
        t = np.linspace(0.0, 2.0, 200)
        with np.errstate(all="ignore"):
            quiet = R.modal_eval_quiet(modes, slice(0, 2), t)
        assert same_bits(R.modal_eval(modes, slice(0, 2), t), quiet)


@settings(max_examples=200, deadline=None)
@given(gains=manual_gains())
def test_controller_polys_are_the_trimmed_num_and_den(gains):
    """controller_polys reads ptrim(K.num), ptrim(K.den) (176.18, 176.28, 176.45)."""
    assert R.controller_polys(gains) == (L.ptrim(gains.num), L.ptrim(gains.den))
    zero = Gains(0.0)
    assert R.controller_polys(zero) == (L.ptrim(zero.num), L.ptrim(zero.den)) == ((), (1.0,))


def test_finite_check_accepts_samples_whose_sum_overflows():
    """Large finite samples pass the one-sum check; a NaN still raises the same message."""
    with np.errstate(over="ignore"):  # as inside analyze()
        A._finite("step response", np.array([[1e308, 1e308], [1e308, -0.0]]))
    with pytest.raises(AnalysisError) as info:
        A._finite("step response", np.array([1.0, math.nan]))
    assert str(info.value) == (
        "the step response is not finite (overflow): the loop's numbers are too extreme "
        "to simulate; check the motor constants and gains"
    )


def test_worked_example_analysis_is_unchanged_by_repetition():
    """Memos and cached grids do not leak between calls: two analyses are bit-identical."""
    plant = Plant(K_m=2.0, T_m=0.5)
    gains = Gains(Kp=40.0, Kd=5.0, Ki=60.0)
    a, b = A.analyze(plant, gains), A.analyze(plant, gains)
    for x, y in itertools.chain(
        zip(
            (a.t, a.y, a.voltage.e, a.disturbance.y),
            (b.t, b.y, b.voltage.e, b.disturbance.y),
            strict=True,
        ),
        [(a.locus.gains, b.locus.gains), (a.locus.roots, b.locus.roots)],
    ):
        assert same_bits(x, y)
    assert a.metrics == b.metrics
    assert a.t is not b.t and a.locus.gains is not b.locus.gains
    c = A.analyze(CTMS, Gains(Kp=1.0))
    assert c.poles == A.analyze(CTMS, Gains(Kp=1.0)).poles
