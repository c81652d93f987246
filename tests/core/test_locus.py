"""Root-locus engine: batched roots, branch matching, break points, crossings, asymptotes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment
from strategies import decade, manual_gains, plants

from robolab import Gains, Motor, ParameterError, Plant
from robolab.core import locus as L
from robolab.core.analysis import analyze
from robolab.core.response import loop_polys, plant_model

WORKED = Plant(K_m=2.0, T_m=0.5)
CTMS = Motor(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)


def locus_of(system, gains: Gains, full: bool = True) -> L.Locus:
    num, den, _, _ = loop_polys(plant_model(system, full), gains)
    return L.root_locus(num, den)


def match_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance after optimally pairing the roots a with b, relative to |b|."""
    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return float(np.max(cost[i, j] / np.maximum(np.abs(b[j]), 1e-300)))


# -- batched roots ---------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    deg=st.integers(1, 4),
    data=st.data(),
)
def test_poly_roots_match_numpy_on_random_coefficients(deg, data):
    """poly_roots equals np.roots (up to order) on random real coefficient rows."""
    rows = data.draw(
        st.lists(
            st.lists(
                st.floats(-10, 10).filter(lambda x: abs(x) > 1e-3),
                min_size=deg + 1,
                max_size=deg + 1,
            ),
            min_size=1,
            max_size=8,
        )
    )
    c = np.array(rows)
    r = L.poly_roots(c)
    assert r.shape == (c.shape[0], deg)
    for row, got in zip(c, r, strict=True):
        ref = np.roots(row)
        cost = np.abs(got[:, None] - ref[None, :])
        i, j = linear_sum_assignment(cost)
        # roots of nearby (nearly multiple) roots are only defined to ~sqrt(eps)
        assert np.max(cost[i, j]) <= 1e-6 * max(1.0, np.abs(ref).max())


@settings(max_examples=300, deadline=None)
@given(
    mags=st.lists(st.floats(-4, 6), min_size=3, max_size=3),
    signs=st.lists(st.sampled_from([-1.0, 1.0]), min_size=3, max_size=3),
    pair=st.booleans(),
    ratio=st.floats(0.0, 3.0),
)
def test_cubic_roots_relative_accuracy_over_ten_decades(mags, signs, pair, ratio):
    """Each root of a cubic with roots spanning 1e-4..1e6 comes out to 1e-9 relative."""
    rr = np.array([s * 10.0**m for s, m in zip(signs, mags, strict=True)], dtype=complex)
    assume(min(abs(rr[i] - rr[j]) for i in range(3) for j in range(i)) > 1e-3 * np.abs(rr).max())
    if pair:
        w = rr[0].real * ratio
        rr[1], rr[0] = rr[0] - 1j * w, rr[0] + 1j * w
        assume(abs(w) > 1e-3 * abs(rr[0].real))
    c = np.real(np.poly(rr))
    got = L.poly_roots(c[None, :])[0]
    assert match_error(got, rr) <= 1e-9


def test_cubic_structure_is_exact():
    """d <= 3: real roots have imag exactly 0 and complex roots are exact conjugates."""
    rng = np.random.default_rng(0)
    c = rng.standard_normal((500, 4))
    r = L.poly_roots(c)
    for row in r:
        real = row[row.imag == 0]
        cplx = row[row.imag != 0]
        assert real.size in (1, 3)
        assert sorted(cplx.tolist(), key=lambda z: z.imag) == sorted(
            cplx.conj().tolist(), key=lambda z: z.imag
        )


def test_roots_scalar_keeps_zero_roots_exact():
    """roots() returns exact zeros for trailing zero coefficients (an integrator's pole)."""
    r = L.roots([0.5, 1.0, 0.0, 0.0])
    assert sorted(r.tolist(), key=lambda z: z.real) == [-2.0, 0.0, 0.0]
    assert L.roots([3.0]).size == 0 and L.roots([0.0, 0.0]).size == 0


# -- branch matching -------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(plant=plants, gains=manual_gains(), seed=st.integers(0, 2**32 - 1))
def test_matching_equals_sequential_hungarian(plant, gains, seed):
    """match_branches gives the same branches as linear_sum_assignment row after row."""
    lc = locus_of(plant, gains)
    rng = np.random.default_rng(seed)
    scrambled = np.array([row[rng.permutation(row.size)] for row in lc.roots])
    ours = L.match_branches(scrambled)
    ref = scrambled.copy()
    for i in range(1, ref.shape[0]):
        cost = np.abs(scrambled[i][None, :] - ref[i - 1][:, None]) ** 2
        _, col = linear_sum_assignment(cost)
        ref[i] = scrambled[i][col]
        # exact ties (a double root) may be broken either way; follow ours from there
        if not np.allclose(ref[i], ours[i], rtol=0, atol=0):
            ci = np.abs(ours[i] - ours[i - 1]) ** 2
            cr = np.abs(ref[i] - ref[i - 1]) ** 2
            spread = np.abs(ref[i - 1] - ref[i - 1].mean()).max() ** 2
            assert ci.sum() <= cr.sum() + 1e-12 * (spread + cr.sum())
            ref[i] = ours[i]
    assert np.array_equal(ours, ref)


# -- the locus -------------------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_branches_are_continuous(plant, gains):
    """No branch steps more than 10 % of |s| + the locus scale between neighbouring gains."""
    lc = locus_of(plant, gains)
    r = lc.roots
    scale = max(abs(z) for z in (*lc.open_loop_poles, *lc.open_loop_zeros) if z != 0)
    rel = np.abs(np.diff(r, axis=0)) / (np.abs(r[1:]) + scale)
    assert rel.max() <= 0.1


@settings(max_examples=60, deadline=None)
@given(
    motor=st.builds(
        Motor,
        J_m=decade(1e-6, 1e-2),
        J_l=st.just(0.0),
        r=st.just(1.0),
        B=decade(1e-6, 1e-2),
        R=decade(0.1, 10.0),
        L=decade(1e-5, 1e-1),
        K_t=decade(1e-2, 1.0),
        K_b=decade(1e-2, 1.0),
    ),
    gains=manual_gains(),
)
def test_motor_branches_are_continuous(motor, gains):
    """Full-motor loci (third and fourth order) are continuous too."""
    lc = locus_of(motor, gains, full=True)
    r = lc.roots
    scale = max(abs(z) for z in (*lc.open_loop_poles, *lc.open_loop_zeros) if z != 0)
    rel = np.abs(np.diff(r, axis=0)) / (np.abs(r[1:]) + scale)
    assert rel.max() <= 0.1


@settings(max_examples=80, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_gain_grid_and_end_rows(plant, gains):
    """Gains increase from 0 past 10, row 0 is the open-loop poles, row k=1 the design poles."""
    a = analyze(plant, gains)
    lc = a.locus
    g = lc.gains
    assert g[0] == 0.0 and (np.diff(g) > 0).all() and g[-1] >= L.K_SPAN
    assert g[lc.design_index] == 1.0
    assert match_error(lc.roots[lc.design_index], np.array(a.poles)) == 0.0
    assert match_error(lc.roots[0], np.array(lc.open_loop_poles)) == 0.0
    for k in (*lc.breakaway_gains, *(k for k, _ in lc.crossings)):
        assert g[-1] >= L.K_PAST * k * (1 - 1e-12)


@settings(max_examples=80, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_asymptotes_formula(plant, gains):
    """Centroid = (sum poles - sum zeros)/(n - m), angles (2q+1) pi/(n - m)."""
    lc = locus_of(plant, gains)
    n, m = len(lc.open_loop_poles), len(lc.open_loop_zeros)
    asy = lc.asymptotes
    assert asy is not None
    centroid = (sum(lc.open_loop_poles) - sum(lc.open_loop_zeros)).real / (n - m)
    assert asy.centroid == pytest.approx(centroid, rel=1e-9, abs=1e-9 * max(1.0, abs(centroid)))
    assert asy.angles == pytest.approx([(2 * q + 1) * math.pi / (n - m) for q in range(n - m)])


def test_far_branches_follow_asymptotes():
    """As k -> inf the full-motor P loop's roots head off along the asymptotes."""
    num, den, _, _ = loop_polys(plant_model(CTMS), Gains(Kp=1.0))
    asy = L.asymptotes(num, den)
    assert asy is not None and len(asy.angles) == 3
    k = 1e12 * L.crossings(num, den)[0][0]
    far = L.roots(L.padd(den, num, k))
    angles = sorted(math.atan2(z.imag, z.real - asy.centroid) % (2 * math.pi) for z in far)
    assert angles == pytest.approx(sorted(asy.angles), abs=1e-3)


@settings(max_examples=100, deadline=None)
@given(plant=plants, kp=decade(1e-3, 1e3))
def test_p_break_point_176_26_27(plant, kp):
    """P locus: double pole at -1/(2 T_m) when k K_p = 1/(4 K_m T_m) (176.26-176.27)."""
    lc = locus_of(plant, Gains(Kp=kp))
    assert len(lc.breakaway) == 1
    (s,), (k,) = lc.breakaway, lc.breakaway_gains
    assert s.real == pytest.approx(-1.0 / (2 * plant.T_m), rel=1e-9)
    assert s.imag == 0.0
    assert k == pytest.approx(1.0 / (4 * plant.K_m * plant.T_m) / kp, rel=1e-9)
    # beyond the break point the real part stays at -1/(2 T_m)
    beyond = lc.roots[lc.gains > 1.01 * k]
    assert np.allclose(beyond.real, -1.0 / (2 * plant.T_m), rtol=1e-8)


@settings(max_examples=100, deadline=None)
@given(plant=plants, z_ratio=st.floats(1.05, 50.0), kd=decade(1e-3, 10.0))
def test_pd_circle_errata_row(plant, z_ratio, kd):
    """PD locus: circle centre -z, radius sqrt(z (z - 1/T_m)), break points -z +/- radius."""
    z = z_ratio / plant.T_m
    lc = locus_of(plant, Gains(Kp=z * kd, Kd=kd))
    radius = math.sqrt(z * (z - 1.0 / plant.T_m))
    cplx = lc.roots[np.abs(lc.roots.imag) > 1e-6 * radius]
    assert cplx.size > 0
    assert np.allclose(np.abs(cplx + z), radius, rtol=1e-7)
    assert sorted(s.real for s in lc.breakaway) == pytest.approx(
        [-z - radius, -z + radius], rel=1e-9
    )


@settings(max_examples=100, deadline=None)
@given(
    motor=st.builds(
        Motor,
        J_m=decade(1e-6, 1e-2),
        J_l=st.just(0.0),
        r=st.just(1.0),
        B=decade(1e-6, 1e-2),
        R=decade(0.1, 10.0),
        L=decade(1e-5, 1e-1),
        K_t=decade(1e-2, 1.0),
        K_b=decade(1e-2, 1.0),
    ),
    kp=decade(1e-2, 1e3),
)
def test_crossing_of_third_order_loop_is_routh_hurwitz(motor, kp):
    """Full motor, P: j-axis crossing at k = a2 a1/(a3 K_p K_t), w = sqrt(a1/a3) (Routh)."""
    a3, a2, a1 = motor.velocity_den
    lc = locus_of(motor, Gains(Kp=kp))
    assert len(lc.crossings) == 1
    k, w = lc.crossings[0]
    assert k == pytest.approx(a2 * a1 / (a3 * kp * motor.K_t), rel=1e-7)
    assert w == pytest.approx(math.sqrt(a1 / a3), rel=1e-7)


def test_pid_worked_example_crossing():
    """The worked PID locus crosses the j-axis at k < 1, where P_k(jw) = 0."""
    g = Gains(48.398997755288578, 6.5, 167.97995510577155)
    num, den, _, _ = loop_polys(plant_model(WORKED), g)
    ((k, w),) = L.crossings(num, den)
    val = L.pval(L.padd(den, num, k), complex(0.0, w))
    assert abs(val) <= 1e-9 * max(abs(c) for c in L.padd(den, num, k)) * max(1.0, w) ** 3
    a = analyze(WORKED, g)
    assert a.stable and k < 1.0  # stable at the design, unstable below k = 0.0566
    below = a.locus.roots[(a.locus.gains > 0) & (a.locus.gains < 0.9 * k)]
    assert (below.real > 0).any()


def test_n_gains_validation():
    """n_gains outside [20, 100000] or not an integer raises ParameterError naming it."""
    num, den = (2.0,), (0.5, 1.0, 0.0)
    with pytest.raises(
        ParameterError,
        match=r"^n_gains must be an integer in \[20, 100000\] "
        r"\(got 10\)$",
    ):
        L.root_locus(num, den, n_gains=10)
    with pytest.raises(ParameterError, match=r"\(got 3\.5\)$"):
        L.root_locus(num, den, n_gains=3.5)
    with pytest.raises(ParameterError, match=r"\(got True\)$"):
        L.root_locus(num, den, n_gains=True)


def test_no_feedback_locus():
    """All gains zero: the locus is the open-loop poles, with no asymptotes or break points."""
    lc = L.root_locus((), (0.5, 1.0, 0.0))
    assert lc.asymptotes is None and lc.breakaway == () and lc.crossings == ()
    assert np.array_equal(lc.roots[0], lc.roots[-1])


def test_improper_loop_is_refused():
    """A loop with as many zeros as poles has no root locus here: AnalysisError."""
    from robolab import AnalysisError

    with pytest.raises(AnalysisError, match="more poles than zeros"):
        L.root_locus((1.0, 1.0), (1.0, 2.0))


@settings(max_examples=300, deadline=None)
@given(
    mags=st.lists(st.floats(-3, 5), min_size=4, max_size=4),
    signs=st.lists(st.sampled_from([-1.0, 1.0]), min_size=4, max_size=4),
    pairs=st.integers(0, 2),
    ratios=st.lists(st.floats(0.05, 3.0), min_size=2, max_size=2),
)
def test_quartic_roots_relative_accuracy_over_eight_decades(mags, signs, pairs, ratios):
    """Each root of a quartic with roots over 1e-3..1e5 comes out to 1e-8 relative."""
    rr = np.array([s * 10.0**m for s, m in zip(signs, mags, strict=True)], dtype=complex)
    for k in range(pairs):
        w = rr[2 * k].real * ratios[k]
        rr[2 * k], rr[2 * k + 1] = rr[2 * k] + 1j * w, rr[2 * k] - 1j * w
    sep = min(abs(rr[i] - rr[j]) / max(abs(rr[i]), abs(rr[j])) for i in range(4) for j in range(i))
    assume(sep > 1e-2)
    c = np.real(np.poly(rr))
    got = L.poly_roots(c[None, :])[0]
    assert match_error(got, rr) <= 1e-8
