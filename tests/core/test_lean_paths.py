"""The interpreter-overhead rewrites of issue 11 give the results of the code they replaced.

Each reference below is the previous implementation, kept as the oracle: the companion-matrix
roots (np.linalg.eigvals, now its LAPACK gufunc called directly), break points and crossings
(now sharing the pole scale), the modal residues, the grid amplitudes and final times, the
locus row scaling (list comprehensions, now loops), the PD/PID zeros (numpy, now Python
floats) and the design's warnings (dataclasses.replace, now written out). They must agree
bit for bit (NaN where NaN).
"""

from __future__ import annotations

import cmath
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from exact import same_bits
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import decade, manual_gains, plants

from robolab import Gains, Motor, Plant, Spec
from robolab.core import analysis as A
from robolab.core import design as D
from robolab.core import locus as L
from robolab.core import response as R
from robolab.core import specs as S

CTMS = Motor(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)


def same_values(a, b) -> bool:
    """Equal (nested) tuples / lists of numbers, bit for bit, NaN equal to NaN."""
    if isinstance(a, (tuple, list)):
        return (
            isinstance(b, (tuple, list))
            and len(a) == len(b)
            and all(same_values(x, y) for x, y in zip(a, b, strict=True))
        )
    return same_bits(np.array(a, dtype=complex), np.array(b, dtype=complex)) or (
        cmath.isnan(complex(a)) and cmath.isnan(complex(b))
    )


# -- references: the previous implementations -----------------------------------------------


def ref_companion(q) -> list[complex]:
    d = len(q) - 1
    comp = np.zeros((d, d))
    comp[0] = np.array(q[1:]) * (-1.0 / q[0])
    comp[np.arange(1, d), np.arange(d - 1)] = 1.0
    return np.linalg.eigvals(comp).astype(complex).tolist()


def ref_breakaway_points(num, den, poles=None):
    num, den = L._trimmed(num), L._trimmed(den)
    if not num:
        return []
    ol_poles, d1, _ = L._den_parts(den)
    q = L.padd(L.pmul(num, d1), L.pmul(L.pder(num), den), -1.0)
    pl = ol_poles if poles is None else [complex(p) for p in poles]
    scale = max([1.0] + [abs(p) for p in pl])
    near = [(p, 1e-7 * (abs(p) + scale)) for p in pl]
    out = []
    for s in L.rootlist(q):
        if not cmath.isfinite(s):
            continue
        for p, tol in near:
            if abs(s - p) <= tol:
                break
        else:
            k = L._gain_at(num, den, s)
            if not L._real_positive(k):
                continue
            if abs(s.imag) <= 1e-9 * abs(s):
                s = complex(s.real, 0.0)
            out.append((float(k.real), s))
    if len(out) > 1:
        out.sort(key=lambda ks: (ks[0], ks[1].real, ks[1].imag))
    return out


def ref_crossings(num, den, poles=None):
    num, den = L._trimmed(num), L._trimmed(den)
    if not num:
        return []
    ol_poles, _, (dr, di) = L._den_parts(den)
    nr, ni = L._re_im(num)
    f = L.padd(L.pmul(di, nr), L.pmul(dr, ni), -1.0)
    if not f:
        return []
    pl = ol_poles if poles is None else [complex(p) for p in poles]
    scale = max([1.0] + [abs(p) for p in pl])
    deg = len(f) - 1
    g = f[(deg + 1) % 2 :: 2]
    cands = [0.0]
    s2 = scale * scale
    for u in L.rootlist(g):
        if abs(u.imag) <= 1e-7 * (abs(u) + s2) and u.real >= -1e-12 * scale * scale:
            cands.append(math.sqrt(max(u.real, 0.0)))
    out = []
    for wr in cands:
        k = L._gain_at(num, den, complex(0.0, wr))
        if not L._real_positive(k):
            continue
        kr = float(k.real)
        if not out or all(
            abs(kr - k0) > 1e-9 * kr or abs(wr - w0) > 1e-9 * (wr + scale) for k0, w0 in out
        ):
            out.append((kr, wr))
    if len(out) > 1:
        out.sort()
    return out


def ref_scaled_rows(d_l, n_l, gains):
    k_end = float(gains[-1])
    amax = [max(abs(d + nn * 0.0), abs(d + nn * k_end)) for d, nn in zip(d_l, n_l, strict=True)]
    e = L._scale_exponent(amax)
    if e:
        col = [math.ldexp(1.0, -e * k) for k in range(1, len(d_l) + 1)]
        d_l = [c * f for c, f in zip(d_l, col, strict=True)]
        n_l = [c * f for c, f in zip(n_l, col, strict=True)]
    bt = np.multiply.outer(np.array(n_l), gains)
    bt += np.array(d_l)[:, None]
    return bt, e


def ref_start_gain(num, den, poles, scale):
    """The previous _start_gain's pole list (its body is unchanged otherwise)."""
    return L._start_gain(num, den, [complex(p) for p in poles], scale)


def ref_modal_coefficients(poles, char, numerators):
    ps = [complex(p) for p in poles]
    lead = char[0]
    up = [p for p in ps if p.imag > 0.0]
    below = [p for p in ps if p.imag < 0.0]
    pairs_ok = bool(up) and len(below) == len(up)
    if pairs_ok:
        mirror = set(below)
        pairs_ok = all(p.conjugate() in mirror for p in up)
    kept, dp = [], []
    sep = R.MODAL_SEPARATION
    mags = [abs(p) for p in ps]
    for i, p in enumerate(ps):
        if p == 0:
            return None
        ap = mags[i]
        prod = lead * p
        for j, q in enumerate(ps):
            if j != i:
                d = p - q
                if abs(d) <= sep * (ap + mags[j]):
                    return None
                prod *= d
        if prod == 0 or not cmath.isfinite(prod):
            return None
        if pairs_ok and p.imag < 0.0:
            continue
        kept.append(p)
        dp.append(prod * 0.5 if (pairs_ok and p.imag > 0.0) else prod)
    rows, finals, vals, ders = [], [], [], []
    for num in numerators:
        row, val, der = [], [], []
        for p, d in zip(kept, dp, strict=True):
            v = 0j
            for c in num:
                v = v * p + c
            c_m = v / d
            row.append(c_m)
            cp = c_m * p
            val += (c_m.real, -c_m.imag)
            der += (cp.real, -cp.imag)
        rows.append(row)
        final = R.dc_gain(num, char)
        finals.append(final)
        val.append(final)
        der.append(0.0)
        vals.append(val)
        ders.append(der)
    return R.Modes(
        poles=np.array(kept, dtype=complex),
        coeffs=np.array(rows, dtype=complex),
        finals=tuple(finals),
        pole_list=tuple(kept),
        coeff_lists=tuple(map(tuple, rows)),
        real_rows=np.array(vals + ders),
    )


def ref_choose_t_final(poles, amplitudes, finals, n):
    ps = poles.tolist() if isinstance(poles, np.ndarray) else [complex(p) for p in poles]
    grow, w_unst, first_unst = -1.0, 0.0, True
    for i, p in enumerate(ps):
        if i == 0 or p.real > grow:
            grow = p.real
        if p.real >= 0.0 and (first_unst or abs(p.imag) > w_unst):
            w_unst, first_unst = abs(p.imag), False
    w_sig = w_unst if grow >= 0.0 else 0.0
    out = []
    for weights, final in zip(amplitudes, finals, strict=True):
        t_best = 0.0
        returns_to_zero = not (math.isfinite(final) and final != 0.0)
        scale = max(weights, default=0.0) if returns_to_zero else abs(final)
        if scale > 0.0 and math.isfinite(scale):
            tol = R.SETTLING_BAND * scale
            for p, c_i in zip(ps, weights, strict=True):
                if c_i <= tol:
                    continue
                w_sig = max(w_sig, abs(p.imag))
                if p.real < 0.0:
                    t_best = max(t_best, math.log(c_i / tol) / -p.real)
        if grow > 0.0:
            t_final = math.log(R.GROWTH_SHOWN) / grow
        elif grow == 0.0:
            t_final = 5.0 * 2.0 * math.pi / w_unst if w_unst > 0.0 else 0.0
            t_final = max(t_final, 1.5 * t_best)
        else:
            t_final = 1.5 * t_best
        if not (t_final > 0.0 and math.isfinite(t_final)):
            nz = [abs(p) for p in ps if p != 0]
            t_final = 5.0 / min(nz) if nz else 1.0
        out.append(t_final)
    cap = (n - 1) * 2.0 * math.pi / (R.SAMPLES_PER_PERIOD * w_sig) if w_sig > 0.0 else math.inf
    return [min(t, cap) for t in out], cap


def ref_zeros(gains: Gains) -> tuple[complex, ...]:
    num = gains.num
    scale = float(np.max(np.abs(num)))
    if scale == 0.0:
        return ()
    num = num / scale
    while num.size > 1 and abs(num[0]) < 1e-300:
        num = num[1:]
    if num.size <= 1:
        return ()
    return tuple(L.rootlist(tuple(float(c) for c in num)))


# -- polynomials over many decades, with exact zeros, repeated and real-only roots ------------

coefs = st.one_of(
    st.just(0.0),
    st.integers(-4, 4).map(float),
    st.tuples(st.floats(-12.0, 12.0), st.sampled_from([-1.0, 1.0])).map(
        lambda t: t[1] * 10 ** t[0]
    ),
)


@st.composite
def polys(draw, lo: int = 1, hi: int = 8):
    """Trimmed real polynomials of degree lo..hi, coefficients or real roots drawn."""
    deg = draw(st.integers(lo, hi))
    if draw(st.booleans()):
        roots = draw(st.lists(st.integers(-3, 3).map(float) | decade(1e-3, 1e3), min_size=deg))
        p = tuple(float(c) for c in np.poly(roots[:deg]))
    else:
        p = tuple(draw(st.lists(coefs, min_size=deg + 1, max_size=deg + 1)))
    return L.ptrim(p)


@settings(max_examples=400, deadline=None)
@given(p=polys(4, 9))
def test_companion_roots_equal_np_linalg_eigvals(p):
    """rootlist's direct LAPACK call gives np.linalg.eigvals' roots (real-only ones as
    complex with +0 imaginary parts), bit for bit."""
    if len(p) < 5 or p[-1] == 0.0:
        return
    assert same_values(L._companion_eigvals(p), ref_companion(p))


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_companion_roots_raise_as_eigvals_does(bad):
    """A non-finite companion matrix raises np.linalg's own error, as before."""
    p = (1.0, bad, 2.0, 3.0, 4.0)
    with pytest.raises(np.linalg.LinAlgError) as info:
        L._companion_eigvals(p)
    with pytest.raises(np.linalg.LinAlgError) as ref:
        ref_companion(p)
    assert str(info.value) == str(ref.value) == "Array must not contain infs or NaNs"


@settings(max_examples=300, deadline=None)
@given(plant=plants | st.just(CTMS), gains=manual_gains(), full=st.booleans())
def test_breakaway_crossings_and_rows_equal_the_previous_code(plant, gains, full):
    """Break points, crossings (public and root_locus_quiet's shared-scale path), the start
    gain and the scaled locus rows equal the previous code's, bit for bit."""
    num, den, _, _ = R.loop_polys(R.plant_model(plant, full), gains)
    pl = list(L._den_parts(den)[0])
    assert same_values(L.breakaway_points(num, den), ref_breakaway_points(num, den))
    assert same_values(L.crossings(num, den), ref_crossings(num, den))
    _, d1, (dr, di) = L._den_parts(den)
    scale = L._pole_scale(pl)
    assert scale == max([1.0] + [abs(p) for p in pl])
    assert same_values(L._breakaway(num, den, d1, pl, scale), ref_breakaway_points(num, den, pl))
    assert same_values(L._crossings(num, den, dr, di, pl, scale), ref_crossings(num, den, pl))
    zl = L.rootlist(num)
    s = max([abs(z) for z in (*pl, *zl) if z != 0] or [1.0])
    assert L._start_gain(num, den, tuple(pl), s) == ref_start_gain(num, den, tuple(pl), s)
    loc = L.root_locus(num, den)
    n = len(den) - 1
    inv = 1.0 / den[0]
    d_l = [c * inv for c in den[1:]]
    n_l = [0.0] * (n - len(num)) + [c * inv for c in num]
    bt, e = L._scaled_rows(d_l, n_l, loc.gains)
    bt0, e0 = ref_scaled_rows(d_l, n_l, loc.gains)
    assert same_bits(bt, bt0) and e == e0
    # the locus reports what the references find
    brk = ref_breakaway_points(num, den, pl)
    assert same_values(loc.breakaway, [s for _, s in brk])
    assert same_values(loc.breakaway_gains, [k for k, _ in brk])
    assert same_values(loc.crossings, ref_crossings(num, den, pl))


@settings(max_examples=300, deadline=None)
@given(
    poles=st.lists(
        st.tuples(decade(1e-3, 1e4), decade(1e-3, 1e4), st.booleans(), st.booleans()),
        min_size=1,
        max_size=4,
    ),
    nums=st.lists(st.lists(coefs, min_size=0, max_size=4), min_size=1, max_size=3),
    lead=decade(1e-3, 1e3),
    shuffle=st.randoms(use_true_random=False),
)
def test_modal_coefficients_equal_the_previous_code(poles, nums, lead, shuffle):
    """Residues, finals and real rows (pairs folded or not) equal the previous code's; so do
    the grid amplitudes and final times read from them."""
    ps: list[complex] = []
    for re, im, pair, stable in poles:
        re = -re if stable else re
        ps += [complex(re, im), complex(re, -im)] if pair else [complex(re, 0.0)]
    shuffle.shuffle(ps)
    char = tuple(float(c) * lead for c in np.poly(ps).real)
    numerators = [L.ptrim(tuple(n)) for n in nums]
    new = R.modal_coefficients(ps, char, numerators)
    old = ref_modal_coefficients(ps, char, numerators)
    assert (new is None) == (old is None)
    if new is None:
        return
    assert same_bits(new.poles, old.poles) and same_bits(new.coeffs, old.coeffs)
    assert same_values(new.finals, old.finals) and same_bits(new.real_rows, old.real_rows)
    assert new.pole_list == old.pole_list and same_values(new.coeff_lists, old.coeff_lists)
    rows = list(range(len(numerators)))
    gp, amps = R.grid_modes(new, ps, char, rows, numerators)
    amps0 = [[abs(c) for c in old.coeff_lists[r]] for r in rows]  # the previous grid_modes
    assert same_bits(gp, old.poles) and same_values(amps, amps0)
    finals = [new.finals[r] for r in rows]
    for n in (10, 500):
        t, cap = R.choose_t_final(gp, amps, finals, n)
        t0, cap0 = ref_choose_t_final(old.poles, amps0, finals, n)
        assert same_values(t, t0) and same_values(cap, cap0)


@settings(max_examples=200, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_peaks_from_the_sample_extremes_equal_peak_of(plant, gains):
    """analyze()'s sign from argmax / argmin and peak_at give the max/min rule's sign and
    peak_of's (time, value), on the voltage and the disturbance samples."""
    a = A.analyze(plant, gains)
    for t, y in ((a.voltage.t, a.voltage.e), (a.disturbance.t, a.disturbance.y)):
        dy = np.gradient(y, t)
        sign = 1.0 if y.max() >= -y.min() else -1.0
        i_hi, i_lo = int(y.argmax()), int(y.argmin())
        assert sign == (1.0 if y.item(i_hi) >= -y.item(i_lo) else -1.0)
        i = i_hi if sign > 0 else i_lo
        assert R.peak_at(t, y, dy, i, sign) == R.peak_of(t, y, dy, sign)


@settings(max_examples=300, deadline=None)
@given(
    kind=st.sampled_from(["P", "PD", "PID"]),
    kp=st.one_of(st.just(0.0), decade(1e-310, 1e12), decade(1e-310, 1e12).map(lambda x: -x)),
    kd=st.one_of(st.just(0.0), decade(1e-320, 1e12), decade(1e-320, 1e12).map(lambda x: -x)),
    ki=st.one_of(st.just(0.0), decade(1e-310, 1e12)),
    as_int=st.booleans(),
)
def test_gains_and_their_zeros_equal_the_previous_code(kind, kp, kd, ki, as_int):
    """Gains' float fast path keeps the checked values and the zeros in Python floats equal
    the numpy ones (denormal K_D dropped alike)."""
    kd = 0.0 if kind == "P" else kd
    ki = ki if kind == "PID" else 0.0
    if as_int:
        kp = float(int(kp)) if abs(kp) < 1e12 else kp
        g = Gains(int(kp), kd, ki, controller=kind)
    else:
        g = Gains(kp, kd, ki, controller=kind)
    assert type(g.Kp) is float and g.Kp == kp and g.Kd == kd and g.Ki == ki
    assert same_values(g.zeros, ref_zeros(g))


def test_gains_fast_path_still_rejects_what_check_number_rejects():
    """Out-of-range and non-finite floats still raise the checked message."""
    with pytest.raises(Exception) as info:
        Gains(2e12)
    assert str(info.value) == "Kp must be a finite number in [-1e+12, 1e+12] (got 2e+12)"
    with pytest.raises(Exception) as info:
        Gains(1.0, math.nan)
    assert str(info.value) == "Kd must be a finite number in [-1e+12, 1e+12] (got nan)"


@settings(max_examples=200, deadline=None)
@given(
    plant=plants,
    ov=st.floats(0.01, 0.4),
    ts=decade(0.01, 10.0),
    kind=st.sampled_from(["PD", "PID"]),
    ratio=decade(0.5, 50.0),
)
def test_design_warnings_equal_replace(plant, ov, ts, kind, ratio):
    """The design's written-out replace() equals dataclasses.replace and keeps the zeros."""
    spec = Spec(ov, ts)
    g = D.design(plant, spec, kind, **({"extra_pole": ratio * spec.sigma} if kind == "PID" else {}))
    if not g.warnings:
        return
    ref = replace(g, warnings=g.warnings)
    assert ref == g and ref.zeros == g.zeros and g.__dict__["zeros"] == ref_zeros(g)


@settings(max_examples=200, deadline=None)
@given(zeta=st.floats(1e-3, 0.999), wn=decade(1e-3, 1e9), band=st.floats(1e-3, 0.5))
def test_ideal_settling_fast_path_equals_the_checked_path(zeta, wn, band):
    """Floats in range skip check_number and give its path's settling time."""
    assert S.ideal_settling_time(zeta, wn, band) == S._settling_time(
        S.check_number("zeta", zeta, low=0, high=1, high_open=True),
        S.check_number("wn", wn, unit="rad/s", high=1e9),
        S.check_number("band", band, high=1, high_open=True),
    )


def test_analyze_silences_numpy_and_restores_the_error_state():
    """analyze() hides numpy's warnings (an overflowing unstable loop) and leaves the
    caller's error state as it was, nested errstate included."""
    before = np.geterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = A.analyze(Plant(K_m=1e3, T_m=1e-3), Gains(Kp=-1e6), n_samples=100_000)
    assert not a.stable
    assert np.geterr() == before
    with np.errstate(over="raise", divide="warn"):
        A.analyze(Plant(K_m=2.0, T_m=0.5), Gains(Kp=10.0))
        assert np.geterr()["over"] == "raise" and np.geterr()["divide"] == "warn"
    assert np.geterr() == before


@settings(max_examples=100, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_loop_polys_with_the_controller_polys_given(plant, gains):
    """loop_polys given controller_polys' result is loop_polys without it."""
    model = R.plant_model(plant)
    kn, kd = R.controller_polys(gains)
    assert R.loop_polys(model, gains, kn, kd) == R.loop_polys(model, gains)
