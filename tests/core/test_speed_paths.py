"""The analyze-speed rewrites give the results of the code they replaced.

References below are the previous implementations: the locus rows scaled after they are
formed (now the coefficients are scaled first), the modal sums as a complex matrix product
(now a real one with the final value as a constant mode), the open-loop helpers without the
per-denominator memo.
"""

from __future__ import annotations

import math

import numpy as np
from exact import same_bits
from hypothesis import given, settings
from strategies import manual_gains, plants

from robolab import Gains, Motor
from robolab.core import locus as L
from robolab.core import response as R

CTMS = Motor(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)


def ref_rows(num, den, gains: np.ndarray) -> tuple[np.ndarray, float | None]:
    """The locus rows as root_locus formed them before: the rows, then _scaled of them."""
    n = len(den) - 1
    inv = 1.0 / den[0]
    d_l = [c * inv for c in den[1:]]
    n_l = [0.0] * (n - len(num)) + [c * inv for c in num]
    at = np.multiply.outer(np.array(n_l), gains)
    at += np.array(d_l)[:, None]
    k_end = float(gains[-1])
    amax = [max(abs(d + nn * 0.0), abs(d + nn * k_end)) for d, nn in zip(d_l, n_l, strict=True)]
    return L._scaled(at, amax)


def rows_of(num, den, gains: np.ndarray) -> tuple[np.ndarray, int]:
    """_scaled_rows of the loop's monic coefficient lists, as root_locus_quiet calls it."""
    n = len(den) - 1
    inv = 1.0 / den[0]
    d_l = [c * inv for c in den[1:]]
    n_l = [0.0] * (n - len(num)) + [c * inv for c in num]
    return L._scaled_rows(d_l, n_l, gains)


def ref_modal_eval(modes: R.Modes, rows: slice, t: np.ndarray) -> np.ndarray:
    """The previous modal_eval: complex residues times the cumulative powers, real part."""
    p = modes.poles
    c = modes.coeffs[rows]
    n = t.size
    z = np.empty((p.size, n), dtype=complex)
    z[:, 0] = 1.0
    z[:, 1:] = np.exp(p * (t[-1] / (n - 1)))[:, None]
    z = np.cumprod(z, axis=1)
    cc = np.concatenate([c, c * p])
    out = (cc @ z).real
    out[: c.shape[0]] += np.array(modes.finals[rows])[:, None]
    return out


@settings(max_examples=300, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_locus_rows_scaled_first_are_bit_identical(plant, gains):
    """Scaling the coefficients by 2^(-E i) before forming the rows gives the rows (and so
    the roots) the previous row-scaling gave, bit for bit, and the same 2^E."""
    num, den, _, _ = R.loop_polys(R.plant_model(plant), gains)
    g = L.root_locus(num, den).gains
    bt, e = rows_of(num, den, g)
    ref, scale = ref_rows(num, den, g)
    assert same_bits(bt, ref)
    assert (scale is None) == (e == 0)
    assert scale is None or scale == math.ldexp(1.0, e)


@settings(max_examples=200, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_real_modal_sum_equals_the_complex_one(plant, gains):
    """The real product with the constant mode gives the complex sums to 1e-12 of their
    scale, for every row selection, and the fallback rows equal modal_coefficients' own."""
    num, _, char, dnum = R.loop_polys(R.plant_model(plant), gains)
    vnum = L.pmul(R.controller_polys(gains)[0], R.plant_model(plant).den)
    modes = R.modal_coefficients(L.roots(char), char, [num, vnum, dnum])
    if modes is None:
        return
    # (the fallback multiplies c p in numpy, which may fuse: equal to rounding of each row)
    rows_scale = np.abs(modes.real_rows).max(axis=1, keepdims=True)
    assert np.all(np.abs(R._real_rows(modes) - modes.real_rows) <= 1e-15 * rows_scale)
    t = np.linspace(0.0, 5.0 / min(abs(p) for p in modes.pole_list), 200)
    # a sum's rounding scale: its terms' size, sum |c_m| + |final| (|e^(p t)| <= 1 here
    # unless a mode grows)
    term_scale = np.abs(modes.real_rows).sum(axis=1)
    for rows in (slice(0, 3), slice(0, 2), slice(2, 3), slice(1, 2)):
        with np.errstate(all="ignore"):
            mine = R.modal_eval(modes, rows, t)
            ref = ref_modal_eval(modes, rows, t)
        if not np.all(np.isfinite(ref)):
            continue
        sel = list(range(3))[rows]
        scale = term_scale[[*sel, *(3 + i for i in sel)]][:, None]
        scale = scale * np.maximum(1.0, np.abs(ref).max(axis=1, keepdims=True))
        assert np.all(np.abs(mine - ref) <= 1e-12 * scale)


def test_modal_rows_without_the_real_matrix_fall_back():
    """A Modes built without real_rows is evaluated from its complex residues alike."""
    modes = R.modal_coefficients(
        [-1.0, -3.0 + 2.0j, -3.0 - 2.0j], (1.0, 7.0, 19.0, 13.0), [(13.0,)]
    )
    bare = R.Modes(poles=modes.poles, coeffs=modes.coeffs, finals=modes.finals)
    t = np.linspace(0.0, 4.0, 50)
    full = R.modal_eval(modes, slice(0, 1), t)
    assert np.all(np.abs(R.modal_eval(bare, slice(0, 1), t) - full) <= 1e-15 * np.abs(full).max())
    # 13/((s + 1)(s^2 + 6 s + 13)) starts at rest, as the complex sums say
    assert abs(full[0, 0]) < 1e-14
    assert np.all(np.abs(full - ref_modal_eval(modes, slice(0, 1), t)) <= 1e-14)


@settings(max_examples=100, deadline=None)
@given(plant=plants, gains=manual_gains())
def test_open_loop_memo_equals_the_direct_helpers(plant, gains):
    """The per-denominator memo gives rootlist / pder / _re_im of D, and break points and
    crossings equal those computed from explicitly given poles."""
    num, den, _, _ = R.loop_polys(R.plant_model(plant), gains)
    pl, d1, re_im = L._den_parts(den)
    direct = L.rootlist(den)
    direct.sort(key=lambda z: (z.real, z.imag))
    assert list(pl) == direct
    assert d1 == L.pder(den)
    assert re_im == L._re_im(den)
    assert L.breakaway_points(num, den) == L.breakaway_points(num, den, direct)
    assert L.crossings(num, den) == L.crossings(num, den, direct)


def test_ctms_locus_rows_scaled_first_are_bit_identical():
    """The stiff CTMS motor (coefficients over 12 decades, E = 21) keeps its rows and roots."""
    for gains in (Gains(Kp=1.0), Gains(Kp=0.3, Kd=1e-3, Ki=2.0)):
        num, den, _, _ = R.loop_polys(R.plant_model(CTMS, True), gains)
        g = L.root_locus(num, den).gains
        bt, e = rows_of(num, den, g)
        ref, scale = ref_rows(num, den, g)
        assert e > 0 and scale == math.ldexp(1.0, e)
        assert same_bits(bt, ref)
