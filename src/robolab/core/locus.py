"""Root-locus engine: batched polynomial roots, branch tracking, break points, crossings.

The locus is the set of roots of the characteristic equation 1 + k K(s) G(s) = 0 of the
unity-feedback loop of Figure 176.3 (176.9 with H = 1) as the loop-gain multiplier k grows
from 0; k = 1 is the current design. With L(s) = K(s) G(s) = N(s)/D(s) the roots are those of

    P_k(s) = D(s) + k N(s).                                               (176.20, 176.31, 176.47)

Speed: LAPACK's ``eigvals`` costs ~2 us per 3x3 companion matrix (measured: 0.6 ms for 300
gains, 1.1 ms for 300 4x4), too slow for a 1 ms budget, so :func:`roots_t` solves degrees
1-4 in closed form, vectorised over all gains (quadratic without cancellation; cubic by one
real root and a stable deflation; quartic by Ferrari polished by Newton and checked per
root); the few rows a check rejects go to ``np.linalg.eigvals``. Branches are matched
between neighbouring gains by scoring all d! permutations at once (:func:`match_t`).
"""

from __future__ import annotations

import cmath
import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import AnalysisError, ParameterError

__all__ = [
    "Asymptotes",
    "Locus",
    "asymptotes",
    "breakaway_points",
    "crossings",
    "match_branches",
    "match_t",
    "poly_roots",
    "root_locus",
    "root_locus_quiet",
    "rootlist",
    "roots",
    "roots_t",
]

K_SPAN = 10.0
"""The locus always runs to at least this multiple of the current design gain (k = 1)."""

K_PAST = 3.0
"""... and to at least this multiple of the largest break-point or crossing gain."""

JUMP_TARGET = 0.04
"""Largest step of a branch between neighbouring gains, relative to |s| + the locus scale
(the larger of |open-loop poles and zeros|), that the refinement aims at."""

JUMP_REFINE = 0.08
"""A step above this relative size triggers one refinement pass of the gain grid."""

_TWO_PI_3 = 2.0 * math.pi / 3.0


@dataclass(frozen=True)
class Asymptotes:
    """Root-locus asymptotes of L(s) = k N(s)/D(s) for k -> inf."""

    centroid: float
    """Real-axis point where the asymptotes meet, (sum poles - sum zeros)/(n - m) [1/s]."""
    angles: tuple[float, ...]
    """Asymptote angles (2q + 1) pi / (n - m) in [0, 2 pi) [rad].

    For a loop whose high-frequency gain N/D is negative (a negative controller gain) the
    locus of 1 + k L = 0 is the 0-degree locus and the angles are 2 q pi / (n - m).
    """


@dataclass(frozen=True)
class Locus:
    """Root locus of 1 + k K(s) G(s) = 0 over the loop-gain multiplier k >= 0.

    k = 1 is the current design. Branches are columns of ``roots``: row i holds the roots
    at ``gains[i]``, ordered so that each column is a continuous curve.
    """

    gains: np.ndarray
    """Loop-gain multipliers k, increasing, shape (n,) [-]; includes 0 and 1."""
    roots: np.ndarray
    """Closed-loop roots per gain, shape (n, n_branches), complex [1/s]."""
    open_loop_poles: tuple[complex, ...]
    """Poles of K(s)G(s) (branch start points) [1/s]."""
    open_loop_zeros: tuple[complex, ...]
    """Finite zeros of K(s)G(s) (branch end points) [1/s]."""
    asymptotes: Asymptotes | None
    """Asymptotes of the branches that go to infinity (None if there are none)."""
    breakaway: tuple[complex, ...]
    """Break-away / break-in points on the locus, in order of increasing gain [1/s]."""
    crossings: tuple[tuple[float, float], ...]
    """(k, w): gain multiplier and frequency [rad/s] where a branch crosses the j-axis."""
    breakaway_gains: tuple[float, ...] = ()
    """Gain multiplier k at each point of :attr:`breakaway` [-]."""
    design_index: int = 0
    """Row of :attr:`gains` / :attr:`roots` holding k = 1 (the current design)."""


# --------------------------------------------------------------------------------------------
# scalar polynomial helpers (pure Python: for 2-6 coefficients numpy's call overhead dominates)
# --------------------------------------------------------------------------------------------

Poly = tuple[float, ...]
"""Real polynomial coefficients, highest power first."""


def ptrim(p) -> Poly:
    """``p`` as a tuple of floats without exact leading zeros (highest powers)."""
    q = list(map(float, p))
    i = 0
    while i < len(q) and q[i] == 0.0:
        i += 1
    return tuple(q[i:])


def pmul(p: Poly, q: Poly) -> Poly:
    """Product of two polynomials."""
    if not p or not q:
        return ()
    out = [0.0] * (len(p) + len(q) - 1)
    for i, a in enumerate(p):
        for j, b in enumerate(q):
            out[i + j] += a * b
    return tuple(out)


def padd(p: Poly, q: Poly, beta: float = 1.0) -> Poly:
    """p + beta q, trimmed."""
    n = max(len(p), len(q))
    out = [0.0] * n
    o = n - len(p)
    for i, a in enumerate(p):
        out[o + i] = a
    o = n - len(q)
    for i, b in enumerate(q):
        out[o + i] += beta * b
    i = 0
    while i < n and out[i] == 0.0:
        i += 1
    return tuple(out[i:])


def pder(p: Poly) -> Poly:
    """Derivative."""
    n = len(p) - 1
    return tuple([c * (n - i) for i, c in enumerate(p[:-1])])


def pval(p: Poly, s: complex) -> complex:
    """p(s) by Horner."""
    v: complex = 0.0
    for c in p:
        v = v * s + c
    return v


def _roots_small(p: Poly) -> list[complex]:
    """Roots of p (degree 1-3, p[-1] may be anything), pure Python, same method as poly_roots."""
    n = len(p) - 1
    a0 = p[0]
    if n == 1:
        return [complex(-p[1] / a0)]
    if n == 2:
        b, c = p[1] / a0, p[2] / a0
        disc = b * b - 4.0 * c
        if disc >= 0.0:
            t = -0.5 * (b + math.copysign(math.sqrt(disc), b))
            return [complex(t), complex(c / t if t != 0.0 else 0.0)]
        im = 0.5 * math.sqrt(-disc)
        return [complex(-0.5 * b, im), complex(-0.5 * b, -im)]
    a, b, c = p[1] / a0, p[2] / a0, p[3] / a0
    a3 = a / 3.0
    big_p = b / 3.0 - a3 * a3
    big_q = 0.5 * c + a3 * (a3 * a3 - 0.5 * b)
    disc = big_q * big_q + big_p * big_p * big_p  # products: inf, not OverflowError
    if disc >= 0.0:
        w = -big_q - math.copysign(math.sqrt(disc), big_q)
        u = math.copysign(abs(w) ** (1.0 / 3.0), w)
        t = u - big_p / u if u != 0.0 else 0.0
    else:
        m = math.sqrt(-big_p)
        theta = math.acos(max(-1.0, min(1.0, -big_q / (m * m * m)))) / 3.0
        t0, t2 = 2.0 * m * math.cos(theta), 2.0 * m * math.cos(theta + _TWO_PI_3)
        t = t0 if abs(t0 - a3) >= abs(t2 - a3) else t2
    r = t - a3
    for _ in range(2):
        f = ((r + a) * r + b) * r + c
        df = (3.0 * r + 2.0 * a) * r + b
        if df == 0.0:
            break
        rn = r - f / df
        if abs(((rn + a) * rn + b) * rn + c) < abs(f):
            r = rn
        else:
            break
    if abs(r) * abs(r) * abs(r) > abs(c):
        q0 = -c / r
        q1 = (q0 - b) / r
    else:
        q1 = a + r
        q0 = b + r * q1
    return [complex(r), *_roots_small((1.0, q1, q0))]


def rootlist(p: Poly) -> list[complex]:
    """Roots of a trimmed polynomial tuple as Python complex numbers (see :func:`roots`)."""
    n = len(p)
    n_zero = 0
    while n - n_zero > 1 and p[n - 1 - n_zero] == 0.0:
        n_zero += 1
    q = p[: n - n_zero]
    if len(q) <= 1:
        rest: list[complex] = []
    elif len(q) <= 4:
        rest = _roots_small(q)
    else:
        rest = _companion_eigvals(q)
    return rest + [0j] * n_zero


_SUB = {d: (np.arange(1, d), np.arange(d - 1)) for d in range(2, 16)}

# The gufunc behind np.linalg.eigvals (LAPACK dgeev). np.linalg.eigvals spends ~7 of its ~10
# us on a 4x4 in Python-level checks and an errstate; it is only taken here when the direct
# call could differ: a non-finite matrix (eigvals raises) or a non-finite result (a dgeev
# failure, which the gufunc reports as NaN; eigvals raises). A success is the same dgeev call
# on the same matrix, so the same eigenvalues.
_EIGVALS = getattr(getattr(np.linalg, "_umath_linalg", None), "eigvals", None)


def _companion_eigvals(q: Poly) -> list[complex]:
    """Roots of the trimmed q (degree >= 4, q[-1] != 0): the eigenvalues of its companion
    matrix as ``np.roots`` finds them (``np.linalg.eigvals(comp).astype(complex)``)."""
    d = len(q) - 1
    comp = np.zeros((d, d))
    comp[0] = np.array(q[1:]) * (-1.0 / q[0])
    comp[_SUB.get(d) or (np.arange(1, d), np.arange(d - 1))] = 1.0
    if _EIGVALS is not None and all(map(math.isfinite, comp[0].tolist())):
        w = _EIGVALS(comp, signature="d->D").tolist()
        if all(map(cmath.isfinite, w)):
            # eigvals returns the real parts alone when every imaginary part is 0 (+0.0 after
            # astype(complex), also for a -0.0)
            if all(z.imag == 0.0 for z in w):
                return [complex(z.real) for z in w]
            return w
    return np.linalg.eigvals(comp).astype(complex).tolist()


def roots(p) -> np.ndarray:
    """Roots of one real polynomial ``p`` (highest power first) as a complex array.

    Exact roots at 0 (trailing zero coefficients) come out exactly; degrees 1-3 use the
    closed forms of :func:`poly_roots` in pure Python, higher degrees the eigenvalues of the
    companion matrix (as ``np.roots``).
    """
    return np.array(rootlist(ptrim(p)), dtype=complex)


# --------------------------------------------------------------------------------------------
# batched roots
# --------------------------------------------------------------------------------------------


def _quadratic(b1: np.ndarray, b2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots of x^2 + b1 x + b2 (real 1-D arrays) without cancellation.

    Returns (re1, re2, im): the roots are re1 + j im and re2 - j im. Real roots are
    t = -(b1 + sign(b1) sqrt(disc))/2 and b2/t (im = 0); complex ones -b1/2 +/- j sqrt(-disc)/2
    (an exactly conjugate pair).
    """
    # (written in place with 0-d constants, the _K arrays: the same operations as
    # disc = b1^2 - 4 b2, t = -0.5 (b1 + sign(b1) sqrt|disc|), half = -0.5 b1)
    disc = b1 * b1
    disc -= b2 * _K4
    real = disc >= _K0
    sq = np.abs(disc)
    np.sqrt(sq, out=sq)
    t = np.copysign(sq, b1)
    t += b1
    t *= _KM_HALF
    half = b1 * _KM_HALF
    re1 = _where(real, t, half)
    # t = 0 only for b1 = b2 = 0: a double root at 0 (b2 / t would be 0/0)
    ok = t != _K0
    ok &= real
    re2 = _where(ok, b2 / t, half)
    sq *= _K_HALF
    _copyto(sq, 0.0, where=real)
    return re1, re2, sq


# 0-d float arrays as constants of the batched kernels: numpy meets a 0-d array on its
# array-array fast path, while a Python float is converted on every operation; with the
# temporaries written in place (out=, +=) this about halves the cost of a 300-column kernel
# (the root locus of analyze()), values unchanged.
_K0 = np.array(0.0)
_K_HALF = np.array(0.5)
_KM_HALF = np.array(-0.5)
_K_THIRD = np.array(1.0 / 3.0)
_K4 = np.array(4.0)
_K1E4 = np.array(1e4)
_K_INV = {d: np.array(1.0 / d) for d in range(2, 5)}
_K_JUMP = np.array(JUMP_REFINE)

# np.where and np.copyto without their __array_function__ dispatch (a Python-level call each;
# the kernels pass plain ndarrays, for which the dispatch always picks these implementations)
_where = getattr(np.where, "_implementation", np.where)
_copyto = getattr(np.copyto, "_implementation", np.copyto)


_SQRT3_2 = 0.5 * math.sqrt(3.0)


def _cubic(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Roots of x^3 + a x^2 + b x + c (real 1-D arrays), shape (3, n), real arithmetic only.

    One real root r first: depressed cubic t^3 + 3P t + 2Q (x = t - a/3), D = Q^2 + P^3;
    D >= 0: Cardano with the cancellation-free cube root u = cbrt(-Q - sign(Q) sqrt(D)),
    t = u - P/u; D < 0: Viete's 2 sqrt(-P) cos(theta - 2 pi k/3), keeping the root of largest
    magnitude. When r is much smaller than the other roots, two Newton steps on the
    undepressed cubic restore the relative accuracy the shift by a/3 costs it. Then
    (x - r)(x^2 + q1 x + q0) is deflated backward (from the constant term) when r is the
    largest root and forward when it is the smallest (Wilkinson), so the quadratic's roots
    keep their relative accuracy too (per-root relative accuracy ~1e-12 over ten decades,
    see the tests; LAPACK's normwise-stable eigenvalues of a companion matrix give ~1e-6 on
    the small roots of such rows).
    """
    n = a.shape[0]
    a3, t, idx, m, theta = _cardano(a, b, c)
    if idx.size:
        two_m = 2.0 * m
        sh = a3[idx]
        t0 = two_m * np.cos(theta)  # largest
        t2 = two_m * np.cos(theta + _TWO_PI_3)  # smallest
        t[idx] = _where(np.abs(t0 - sh) >= np.abs(t2 - sh), t0, t2)
    r = t
    r -= a3  # t is this function's own array
    rr = r * r
    polish = rr * _K1E4
    polish = polish < np.abs(b)
    idx = polish.nonzero()[0]
    if idx.size:
        ri, ai, bi, ci = r[idx], a[idx], b[idx], c[idx]
        ai2 = 2.0 * ai
        for _ in range(2):
            f = ((ri + ai) * ri + bi) * ri + ci
            df = (3.0 * ri + ai2) * ri + bi
            # a Newton step where f' != 0, none (a zero step) elsewhere
            # (np.zeros, not np.zeros_like: the same zeros without a Python-level wrapper)
            ri = ri - np.divide(f, df, out=np.zeros(f.shape), where=df != 0.0)
        r[idx] = ri
        rr = r * r
    # backward deflation (q0 = -c/r, q1 = (q0 - b)/r) where r is the largest root,
    # forward (q1 = a + r, q0 = b + r q1) elsewhere
    big = np.abs(r)
    big *= rr
    big = big > np.abs(c)
    q1 = a + r
    q0 = r * q1
    q0 += b
    q0b = c / r
    np.negative(q0b, out=q0b)
    q1b = q0b - b
    q1b /= r
    _copyto(q1, q1b, where=big)
    _copyto(q0, q0b, where=big)
    re1, re2, im = _quadratic(q1, q0)
    out = np.empty((3, n), dtype=complex)
    v = out.view(np.float64)  # (3, 2n): real and imaginary parts interleaved
    v[0, ::2] = r
    v[0, 1::2] = 0.0
    v[1, ::2] = re1
    v[2, ::2] = re2
    v[1, 1::2] = im
    np.negative(im, out=v[2, 1::2])
    return out


def _cubic_max_real(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The largest real root of x^3 + a x^2 + b x + c (real 1-D arrays, Cardano / Viete)."""
    a3, t, idx, m, theta = _cardano(a, b, c)
    if idx.size:
        t[idx] = 2.0 * m * np.cos(theta)
    return t - a3


def _cardano(
    a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The depressed form of x^3 + a x^2 + b x + c, x = t - a/3, t^3 + 3P t + 2Q = 0.

    Returns a/3; Cardano's real root t = u - P/u with the cancellation-free
    u = cbrt(-Q - sign(Q) sqrt(|D|)), D = Q^2 + P^3 (valid where D >= 0); the indices where
    D < 0 (three real roots) and there Viete's m = sqrt(-P) and theta, the roots being
    2 m cos(theta - 2 pi k/3).
    """
    # in place with 0-d constants (the _K arrays), the same operations as
    # P = b/3 - (a/3)^2, Q = c/2 + (a/3) ((a/3)^2 - b/2), D = Q^2 + P^3, t = u - P/u and
    # u = cbrt(-Q - sign(Q) sqrt|D|), the argument formed as -(Q + sign(Q) sqrt|D|)
    # (the same float: rounding is symmetric, negation exact)
    a3 = a * _K_THIRD
    aa = a3 * a3
    big_p = b * _K_THIRD
    big_p -= aa
    tmp = b * _K_HALF
    np.subtract(aa, tmp, out=tmp)
    tmp *= a3
    big_q = c * _K_HALF
    big_q += tmp
    disc = big_q * big_q
    tmp = big_p * big_p
    tmp *= big_p
    disc += tmp
    u = np.abs(disc)
    np.sqrt(u, out=u)
    np.copysign(u, big_q, out=u)
    u += big_q
    np.negative(u, out=u)
    np.cbrt(u, out=u)
    t = big_p / u
    np.subtract(u, t, out=t)
    idx = (disc < _K0).nonzero()[0]
    if idx.size:
        m = big_p[idx]
        np.negative(m, out=m)
        np.sqrt(m, out=m)
        x = big_q[idx]
        np.negative(x, out=x)
        m3 = m * m
        m3 *= m
        x /= m3
        # np.minimum(np.maximum(.)) is np.clip without its Python wrapper (same values, NaN too)
        np.maximum(x, -1.0, out=x)
        np.minimum(x, 1.0, out=x)
        theta = np.arccos(x, out=x)
        theta *= 1.0 / 3.0
    else:
        m = theta = idx.astype(float)
    return a3, t, idx, m, theta


def _quartic(bt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roots of x^4 + b1 x^3 + b2 x^2 + b3 x + b4 (rows of ``bt``), shape (4, n), and a bad-row
    mask.

    Ferrari: with y = x + b1/4, y^4 + p y^2 + q y + r = (y^2 + al y + be)(y^2 - al y + ga),
    A = al^2 the largest real root of A^3 + 2p A^2 + (p^2 - 4r) A - q^2 (>= 0), be, ga =
    (p + A -/+ q/al)/2. The shift costs small roots of badly scaled rows their relative
    accuracy, so three Newton steps on the undepressed quartic follow (two were not enough for a
    complex pair next to a real root with a large one beside them: 3e-8 relative, found by the
    random oracle test). A row is bad (for the
    eigenvalue fallback) unless every root has a componentwise backward error below 1e-10
    (|p(x)| <= 1e-10 sum |b_i| |x|^(4-i)) and the roots' product matches b4 to 1e-8, which
    catches two roots converging onto one.
    """
    b1, b2, b3, b4 = bt
    n = b1.shape[0]
    a4 = 0.25 * b1
    aa = a4 * a4
    p = b2 - 6.0 * aa
    q = b3 - 2.0 * a4 * b2 + 8.0 * aa * a4
    r = b4 - a4 * b3 + aa * b2 - 3.0 * aa * aa
    big_a = np.maximum(_cubic_max_real(2.0 * p, p * p - 4.0 * r, -q * q), 0.0)
    al = np.sqrt(big_a)
    general = al > 1e-9 * (np.abs(p) + np.sqrt(np.abs(r)) + 1e-300)
    q_al = q / np.where(general, al, 1.0)
    pa = p + big_a
    x = np.empty((4, n), dtype=complex)
    re1, re2, im = _quadratic(al, 0.5 * (pa - q_al))
    x.real[0], x.real[1], x.imag[0], x.imag[1] = re1, re2, im, -im
    re1, re2, im = _quadratic(-al, 0.5 * (pa + q_al))
    x.real[2], x.real[3], x.imag[2], x.imag[3] = re1, re2, im, -im
    if not general.all():
        # (nearly) biquadratic, q ~ 0: y^2 = z with z^2 + p z + r = 0
        idx = np.flatnonzero(~general)
        re1, re2, im = _quadratic(p[idx], r[idx])
        sz0 = np.sqrt(re1 + 1j * im)
        sz1 = np.sqrt(re2 - 1j * im)
        x[:, idx] = np.stack([sz0, -sz0, sz1, -sz1])
    x -= a4
    # Horner in place (the same operations as (((x + b1) x + b2) x + b3) x + b4 and
    # ((4 x + 3 b1) x + 2 b2) x + b3, without a temporary per step)
    b1_3 = 3.0 * b1
    b2_2 = 2.0 * b2
    for k in range(3):
        f = x + b1
        f *= x
        f += b2
        f *= x
        f += b3
        f *= x
        f += b4
        df = x * _K4
        df += b1_3
        df *= x
        df += b2_2
        df *= x
        df += b3
        # a Newton step where f' != 0, none (a zero step) elsewhere
        dx = np.divide(f, df, out=np.zeros(f.shape, dtype=f.dtype), where=df != 0.0)
        x = x - dx
        if k == 1 and not np.any(np.abs(dx) > 1e-13 * np.abs(x)):
            break  # converged everywhere: the third step would change nothing
    ax = np.abs(x)
    f = x + b1
    f *= x
    f += b2
    f *= x
    f += b3
    f *= x
    f += b4
    f = np.abs(f)
    mag = ax + np.abs(b1)
    mag *= ax
    mag += np.abs(b2)
    mag *= ax
    mag += np.abs(b3)
    mag *= ax
    mag += np.abs(b4)
    prod = x[0] * x[1] * x[2] * x[3]
    bad = ~(
        (f <= 1e-10 * mag).all(axis=0) & (np.abs(prod - b4) <= 1e-8 * (np.abs(b4) + np.abs(prod)))
    )
    return x, bad


def _companion_roots(b: np.ndarray) -> np.ndarray:
    """Roots of the monic rows x^d + b_1 x^(d-1) + ... + b_d by eigenvalues (fallback)."""
    n, d = b.shape
    comp = np.zeros((n, d, d))
    comp[:, 0, :] = -b
    if d > 1:
        comp[:, np.arange(1, d), np.arange(d - 1)] = 1.0
    # eigvals returns a real array when every root is real: keep the complex dtype
    return np.linalg.eigvals(comp).astype(complex, copy=False)


def roots_t(at: np.ndarray, per_row: bool = False) -> np.ndarray:
    """Roots of monic polynomials given column-wise: ``at`` has shape (d, n), row i holding
    the coefficient a_(i+1) of x^(d-1-i) for every polynomial x^d + a_1 x^(d-1) + ... + a_d.

    Returns shape (d, n), complex (the gain axis last, contiguous, as the locus works).
    The polynomials are scaled by powers of two, s = 2^E x (exact; it keeps powers of the
    coefficients from overflowing), one E for the batch (a locus is one family D + k N) or,
    with ``per_row``, one per polynomial (unrelated rows of very different size, where one
    E would underflow the small ones). Solved in closed form for d <= 3 (quadratic without
    cancellation; cubic by one real root, Newton where needed and a stable deflation;
    quartic by Ferrari and two Newton steps, see :func:`_quartic`). A cubic row with a
    non-finite root (0/0 in a degenerate case) and a quartic row that fails its
    backward-error check are recomputed with ``np.linalg.eigvals``, as are all rows for
    d >= 5.
    """
    d, n = at.shape
    if d == 0:
        return np.zeros((0, n), dtype=complex)
    powers = _POWERS.get(d)
    if powers is None:
        powers = _POWERS.setdefault(d, np.arange(1, d + 1))
    if per_row:
        with np.errstate(divide="ignore"):
            e = np.frexp(np.abs(at))[1].astype(float)
        e = np.where(at != 0.0, e, -np.inf) / powers[:, None]
        big_e = np.ceil(e.max(axis=0))
        big_e = np.where(np.isfinite(big_e), big_e, 0.0).astype(int)
        if np.abs(big_e).max() > 1000:
            raise AnalysisError("the characteristic polynomial's coefficients are not finite")
        bt = np.ldexp(at, -powers[:, None] * big_e[None, :])
        scale_out = np.ldexp(1.0, big_e)
    else:
        bt, scale_out = _scaled(at, np.maximum.reduce(np.abs(at), axis=1).tolist())
    return _roots_scaled(bt, scale_out)


_POWERS: dict[int, np.ndarray] = {}


def _scale_exponent(amax: list[float]) -> int:
    """E of the scaling s = 2^E x for monic rows whose coefficient i (of x^(d-1-i)) is at most
    ``amax[i]`` in magnitude: the exponent of max_i amax_i^(1/(i+1)), a bound on the roots."""
    rs = 1.0
    first = True
    for i, m in enumerate(amax):
        if m > 0:
            r = m ** (1.0 / (i + 1))
            if first or r > rs:
                rs, first = r, False
    if not math.isfinite(rs):
        raise AnalysisError("the characteristic polynomial's coefficients are not finite")
    return math.frexp(rs)[1] if rs > 0 else 0


def _scaled(at: np.ndarray, amax: list[float]) -> tuple[np.ndarray, float | None]:
    """``at`` scaled by one power of two, s = 2^E x, for the row maxima ``amax``; and 2^E."""
    e = _scale_exponent(amax)
    if e == 0:
        return at, None
    col = np.array([[math.ldexp(1.0, -e * k)] for k in range(1, len(amax) + 1)])
    return at * col, math.ldexp(1.0, e)


def _scaled_rows(d_l: list[float], n_l: list[float], gains: np.ndarray) -> tuple[np.ndarray, int]:
    """The rows d_i + k n_i of the increasing ``gains`` scaled as :func:`roots_t` scales them
    (one E for the batch), and E.

    The row maxima are taken from the end columns (k = 0 and k_max, the same float
    operations as the array's): each row is monotone in k, and so is its rounding. roots_t
    multiplies row i by 2^(-E i) after forming it; a power of two scales exactly, so scaling
    d_i and n_i first gives the same floats (short of subnormals) without a pass over the
    (d, n_gains) array.
    """
    k_end = gains.item(-1)
    amax = []
    for d, nn in zip(d_l, n_l, strict=True):
        amax.append(max(abs(d + nn * 0.0), abs(d + nn * k_end)))
    e = _scale_exponent(amax)
    if e:
        ldexp = math.ldexp
        d_s: list[float] = []
        n_s: list[float] = []
        for k, (c, cn) in enumerate(zip(d_l, n_l, strict=True), 1):
            f = ldexp(1.0, -e * k)
            d_s.append(c * f)
            n_s.append(cn * f)
        d_l, n_l = d_s, n_s
    bt = np.multiply.outer(np.array(n_l), gains)
    bt += np.array(d_l)[:, None]
    return bt, e


def _roots_scaled(bt: np.ndarray, scale_out: float | None) -> np.ndarray:
    """The roots of the scaled monic rows ``bt`` (see :func:`roots_t`), times ``scale_out``."""
    with np.errstate(all="ignore"):
        x = _roots_solve(bt)
    return x if scale_out is None else x * scale_out


def _roots_solve(bt: np.ndarray) -> np.ndarray:
    """The roots of the scaled monic rows ``bt``; numpy's warnings must be off (the closed
    forms divide by zero in degenerate rows, which are then redone by eigenvalues)."""
    d, n = bt.shape
    if d == 1:
        x = (-bt).astype(complex)
    elif d == 2:
        re1, re2, im = _quadratic(bt[0], bt[1])
        x = np.empty((2, n), dtype=complex)
        x.real[0], x.real[1], x.imag[0], x.imag[1] = re1, re2, im, -im
    elif d == 3:
        x = _cubic(bt[0], bt[1], bt[2])
        # one sum says whether every root is finite (if it is not, as when it overflows,
        # the columns are checked one by one)
        if not math.isfinite(float(np.add.reduce(x.view(np.float64), axis=None))):
            bad = ~np.isfinite(x).all(axis=0)
            if bad.any():
                x[:, bad] = _companion_roots(bt[:, bad].T).T
    elif d == 4:
        x, bad = _quartic(bt)
        if bad.any():
            x[:, bad] = _companion_roots(bt[:, bad].T).T
    else:
        x = _companion_roots(bt.T).T
    return x


def poly_roots(coeffs: np.ndarray) -> np.ndarray:
    """Roots of every row of ``coeffs`` (shape (n, d+1), real, highest power first).

    Returns shape (n, d), complex; the leading coefficient of every row must be nonzero.
    Real roots come out with an exactly zero imaginary part and complex ones as exact
    conjugate pairs for d <= 3. Each row is scaled on its own; see :func:`roots_t`.
    """
    c = np.asarray(coeffs, dtype=float)
    if c.shape[1] <= 1:
        return np.zeros((c.shape[0], 0), dtype=complex)
    return roots_t((c[:, 1:] / c[:, :1]).T, per_row=True).T


# --------------------------------------------------------------------------------------------
# branch tracking
# --------------------------------------------------------------------------------------------

_PERM_TABLES: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, int]] = {}
_ARANGE: dict[int, np.ndarray] = {}


def _arange(n: int) -> np.ndarray:
    a = _ARANGE.get(n)
    if a is None:
        a = _ARANGE.setdefault(n, np.arange(n))
    return a


def _perm_tables(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Permutations of d items, their score matrix, composition table and identity id.

    score[p, j*d + l] = 1 when permutation p sends branch j to root l.
    """
    tab = _PERM_TABLES.get(d)
    if tab is None:
        perms = np.array(list(itertools.permutations(range(d))), dtype=np.intp)
        n_p = perms.shape[0]
        score = np.zeros((n_p, d * d))
        for k, pm in enumerate(perms):
            score[k, np.arange(d) * d + pm] = 1.0
        index = {tuple(pm): k for k, pm in enumerate(perms)}
        # comp[f, g] = id of f o g (apply g, then f)
        comp = np.array([[index[tuple(f[g])] for g in perms] for f in perms], dtype=np.intp)
        # itertools.permutations lists the identity first: match_t relies on its id being 0
        tab = (perms, score, comp, index[tuple(range(d))])
        _PERM_TABLES[d] = tab
    return tab


def match_t(rt: np.ndarray) -> np.ndarray:
    """Reorder the roots ``rt`` (shape (d, n): column i holds the roots at gain i) so that
    every row is a continuous branch; see :func:`match_branches`."""
    d, n = rt.shape
    if n <= 1 or d <= 1:
        return rt
    if d > 4:
        return np.ascontiguousarray(match_branches(rt.T).T)
    perms, score, comp, ident = _perm_tables(d)
    # g[j*d + m, i] = Re(conj(r_j(i) - c_i) (r_m(i+1) - c_i)) with c_i the centroid of the
    # roots at gain i (the squared distances do not change under a common shift, and their
    # rounding error shrinks from eps |s|^2 to eps spread^2); the gain axis is last, so
    # this is one contiguous vectorised product
    # (the mean as numpy's mean computes it, a sum times 1/d, without its Python wrapper)
    c = np.add.reduce(rt[:, :-1], axis=0)
    c *= _K_INV[d]
    lo = rt[:, :-1] - c
    np.conjugate(lo, out=lo)
    hi = rt[:, 1:] - c
    g = np.multiply(lo[:, None, :], hi[None, :, :]).real.reshape(d * d, n - 1)
    sc = score @ g
    # step_i = argmax of column i: root perms[step[i]][j] at i+1 continues root j at i. The
    # identity is permutation 0, the first, so argmax is it wherever it scores the maximum;
    # argmax runs only on the other columns (and on NaN ones, where it picks the first NaN)
    cand = (~(sc[ident] >= np.maximum.reduce(sc, axis=0))).nonzero()[0]
    if not cand.size:
        return rt
    step = np.empty(n - 1, dtype=np.intp)  # np.full without its Python-level wrapper
    step.fill(ident)
    step[cand] = sc[:, cand].argmax(axis=0)
    moves = cand[step[cand] != ident].tolist()
    if not moves:
        return rt
    ids = np.empty(n, dtype=np.intp)
    if len(moves) <= 64:
        # sigma_(i+1) = step_i o sigma_i, constant between the moves
        cum = ident
        ids[: moves[0] + 1] = ident
        for a, b in zip(moves, [*moves[1:], n - 1], strict=True):
            cum = comp[step[a], cum]
            ids[a + 1 : b + 1] = cum
    else:
        ids[0] = ident
        ids[1:] = step
        off = 1
        while off < n:
            ids[off:] = comp[ids[off:], ids[:-off]]
            off *= 2
    return rt[perms[ids].T, _arange(n)]


def match_branches(r: np.ndarray) -> np.ndarray:
    """Reorder each row of ``r`` (shape (n, d)) so that every column is a continuous curve.

    Row i+1 is matched to row i by the assignment that minimises the sum of squared
    distances (the optimum ``scipy.optimize.linear_sum_assignment`` finds). For d <= 4 the
    squared distance of a permutation pi is const - 2 sum_j Re(conj(r_ij) r_(i+1),pi(j)), so
    the d^2 products and one small matrix product score all d! permutations of all
    consecutive pairs at once. The per-pair matches are then composed in order; they are
    the identity except where branches come close (break points), so only those steps are
    composed in Python (a vectorised prefix scan takes over if there are many). Row 0 keeps
    its order.
    """
    n, d = r.shape
    if n <= 1 or d <= 1:
        return r.copy()
    if d <= 4:
        return np.ascontiguousarray(match_t(np.ascontiguousarray(r.T)).T)
    from scipy.optimize import linear_sum_assignment

    out = r.copy()
    for i in range(1, n):
        cost = np.abs(r[i][None, :] - out[i - 1][:, None]) ** 2
        _, col = linear_sum_assignment(cost)
        out[i] = r[i][col]
    return out


# --------------------------------------------------------------------------------------------
# break points, crossings, asymptotes
# --------------------------------------------------------------------------------------------


def _trimmed(p) -> Poly:
    """``p`` unchanged if it is already a trimmed tuple of floats, else :func:`ptrim` of it."""
    if type(p) is tuple and (not p or p[0] != 0.0):
        return p
    return ptrim(p)


def _gain_at(num: Poly, den: Poly, s: complex) -> complex:
    """k such that D(s) + k N(s) = 0."""
    nv: complex = 0.0
    for c in num:  # Horner, as pval (inlined: this runs for every candidate point)
        nv = nv * s + c
    if nv == 0:
        return complex(math.inf)
    dv: complex = 0.0
    for c in den:
        dv = dv * s + c
    return -dv / nv


@lru_cache(maxsize=128)
def _den_parts(den: Poly) -> tuple[tuple[complex, ...], Poly, tuple[Poly, Poly]]:
    """What the locus reads of D(s) alone, memoised per D (the open-loop poles are the
    plant's and the controller's, and the studio re-analyses one plant under changing gains):
    the roots of D sorted by (Re, Im) (:func:`rootlist`), D' and the real polynomials
    R, I with D(jw) = R(w) + j I(w) (:func:`_re_im`)."""
    pl = rootlist(den)
    pl.sort(key=lambda z: (z.real, z.imag))
    return tuple(pl), pder(den), _re_im(den)


def _real_positive(k: complex) -> bool:
    return math.isfinite(k.real) and k.real > 0.0 and abs(k.imag) <= 1e-6 * abs(k)


def breakaway_points(num, den, poles=None) -> list[tuple[float, complex]]:
    """Break-away / break-in points of 1 + k N/D = 0 for k > 0, as (k, s), by increasing k.

    A multiple root of D + k N satisfies N D' - N' D = 0 (dk/ds = 0 on the locus); the
    candidates with a real positive k = -D(s)/N(s) are kept: the double pole -1/(2 T_m) at
    K_p = 1/(4 K_m T_m) of P control (176.26-176.27), the PD circle's -z +/- sqrt(z (z -
    1/T_m)) (errata, PD locus row). A candidate on a multiple open-loop pole (k = 0) is a
    branch start, not a break point.
    """
    num, den = _trimmed(num), _trimmed(den)
    if not num:
        return []
    ol_poles, d1, _ = _den_parts(den)
    pl = ol_poles if poles is None else [complex(p) for p in poles]
    return _breakaway(num, den, d1, pl, _pole_scale(pl))


def _pole_scale(pl) -> float:
    """max([1.0] + [abs(p) for p in pl]) (the same comparisons, without the lists)."""
    scale = 1.0
    for p in pl:
        a = abs(p)
        if a > scale:
            scale = a
    return scale


def _breakaway(num: Poly, den: Poly, d1: Poly, pl, scale: float) -> list[tuple[float, complex]]:
    """:func:`breakaway_points` of trimmed, nonzero ``num`` and ``den`` given D' (``d1``), the
    poles (Python complex) and their :func:`_pole_scale` (root_locus_quiet has them)."""
    q = padd(pmul(num, d1), pmul(pder(num), den), -1.0)
    near = []
    for p in pl:
        near.append((p, 1e-7 * (abs(p) + scale)))
    out: list[tuple[float, complex]] = []
    isfinite = math.isfinite
    for s in rootlist(q):
        if not cmath.isfinite(s):
            continue
        for p, tol in near:
            if abs(s - p) <= tol:
                break
        else:
            k = _gain_at(num, den, s)
            # _real_positive(k), inline
            kr = k.real
            if not (isfinite(kr) and kr > 0.0 and abs(k.imag) <= 1e-6 * abs(k)):
                continue
            if abs(s.imag) <= 1e-9 * abs(s):
                s = complex(s.real, 0.0)
            out.append((float(kr), s))
    if len(out) > 1:
        out.sort(key=lambda ks: (ks[0], ks[1].real, ks[1].imag))
    return out


def _re_im(p: Poly) -> tuple[Poly, Poly]:
    """Real polynomials R, I in w with p(jw) = R(w) + j I(w) (j^m cycles 1, j, -1, -j)."""
    deg = len(p) - 1
    re = [0.0] * len(p)
    im = [0.0] * len(p)
    for i, c in enumerate(p):
        ph = (deg - i) % 4
        if ph == 0:
            re[i] = c
        elif ph == 1:
            im[i] = c
        elif ph == 2:
            re[i] = -c
        else:
            im[i] = -c
    return tuple(re), tuple(im)


def crossings(num, den, poles=None) -> list[tuple[float, float]]:
    """Gains k > 0 and frequencies w >= 0 [rad/s] where a root of D + k N is on the j-axis.

    With s = j w, D(jw) + k N(jw) = 0 needs Im(D(jw) conj N(jw)) = 0: a real polynomial F(w)
    which is odd (real parts of p(jw) are even in w, imaginary parts odd), so F = w G(w^2)
    and the candidates are w = 0 and w = sqrt(u) for the real roots u >= 0 of G. Each with
    a real positive k = -D(jw)/N(jw) is a crossing (the Routh-Hurwitz stability boundary).
    """
    num, den = _trimmed(num), _trimmed(den)
    if not num:
        return []
    ol_poles, _, (dr, di) = _den_parts(den)
    pl = ol_poles if poles is None else [complex(p) for p in poles]
    return _crossings(num, den, dr, di, pl)


def _crossings(
    num: Poly, den: Poly, dr: Poly, di: Poly, pl, scale: float | None = None
) -> list[tuple[float, float]]:
    """:func:`crossings` of trimmed, nonzero ``num`` and ``den`` given D(jw) = dr + j di, the
    poles (Python complex) and their :func:`_pole_scale` (computed if None)."""
    nr, ni = _re_im(num)
    f = padd(pmul(di, nr), pmul(dr, ni), -1.0)
    if not f:
        return []
    if scale is None:
        scale = _pole_scale(pl)
    # F is odd: F(w) = w G(w^2); G's coefficients are every other one of F / w
    deg = len(f) - 1
    g = f[(deg + 1) % 2 :: 2]  # the coefficients of w^odd: (deg - i) % 2 == 1
    cands = [0.0]
    s2 = scale * scale
    for u in rootlist(g):
        if abs(u.imag) <= 1e-7 * (abs(u) + s2) and u.real >= -1e-12 * scale * scale:
            cands.append(math.sqrt(max(u.real, 0.0)))
    out: list[tuple[float, float]] = []
    isfinite = math.isfinite
    for wr in cands:
        k = _gain_at(num, den, complex(0.0, wr))
        # _real_positive(k), inline
        kr = k.real
        if not (isfinite(kr) and kr > 0.0 and abs(k.imag) <= 1e-6 * abs(k)):
            continue
        kr = float(kr)
        if not out or all(
            abs(kr - k0) > 1e-9 * kr or abs(wr - w0) > 1e-9 * (wr + scale) for k0, w0 in out
        ):
            out.append((kr, wr))
    if len(out) > 1:
        out.sort()
    return out


def asymptotes(num, den) -> Asymptotes | None:
    """Centroid (sum p - sum z)/(n - m) and angles (2q+1) pi/(n - m) of the far branches."""
    return _asymptotes(_trimmed(num), _trimmed(den))


def _asymptotes(num: Poly, den: Poly) -> Asymptotes | None:
    """:func:`asymptotes` of trimmed ``num`` and ``den``."""
    n, m = len(den) - 1, len(num) - 1
    if not num or n <= m:
        return None
    sum_p = -den[1] / den[0]
    sum_z = -num[1] / num[0] if m >= 1 else 0.0
    centroid = (sum_p - sum_z) / (n - m)
    return Asymptotes(centroid=float(centroid), angles=_angles(n - m, num[0] / den[0] > 0))


@lru_cache(maxsize=64)
def _angles(excess: int, positive: bool) -> tuple[float, ...]:
    """Asymptote angles (2q + 1) pi / excess (0-degree locus: 2 q pi / excess), memoised (a
    table per pole excess and sign)."""
    if positive:
        return tuple((2 * q + 1) * math.pi / excess for q in range(excess))
    return tuple(2 * q * math.pi / excess for q in range(excess))


# --------------------------------------------------------------------------------------------
# the locus
# --------------------------------------------------------------------------------------------

_UNIT: dict[int, np.ndarray] = {}
_CLUSTER: dict[int, np.ndarray] = {}
_ZERO_ONE = np.array([0.0, 1.0])


def _gain_grid(
    n_gains: int, special: list[float], k_start: float = math.inf
) -> tuple[np.ndarray, int]:
    """Gain multipliers: 0, 1, a geometric grid to k_max and clusters at the special gains.

    Near a break point the roots move like sqrt(|k - k_b|), so each special gain k_b gets
    points k_b (1 +/- delta) with geometric delta from 1e-4 to 0.3; the rest is spread
    geometrically from the smaller of 1e-3 of the smallest special gain and ``k_start``
    (where the roots have just left the open-loop poles, see :func:`_start_gain`) to k_max,
    which covers the start (roots ~ k or k^(1/m) off the poles) and the far branches
    (~ k^(1/(n - m))) with even relative steps. Returns the gains and the index of k = 1.
    """
    ks_ok: list[float] = []
    isfinite = math.isfinite
    for k in special:
        if isfinite(k) and k > 0.0:
            ks_ok.append(k)
    ks_ok.sort()
    special = ks_ok
    k_max = max(K_SPAN, K_PAST * max([1.0, *special]))
    k_lo = min(1e-3 * min([1.0, *special]), k_start)
    per = max(2, min(6, n_gains // (6 * (len(special) + 1))))
    cluster = _CLUSTER.get(per)
    if cluster is None:
        deltas = np.geomspace(1e-4, 0.3, per)
        cluster = _CLUSTER.setdefault(per, np.concatenate([1.0 - deltas, [1.0], 1.0 + deltas]))
    n_base = max(8, n_gains - 2 - cluster.size * len(special))
    unit = _UNIT.get(n_base)
    if unit is None:
        unit = _UNIT.setdefault(n_base, np.linspace(0.0, 1.0, n_base))
    # k_lo exp(ln(k_max / k_lo) unit), 0, 1 and the clusters, written into one array
    nc = cluster.size
    g = np.empty(n_base + 2 + nc * len(special))
    base = g[:n_base]
    np.multiply(unit, math.log(k_max / k_lo), out=base)
    np.exp(base, out=base)
    base *= k_lo
    base[-1] = k_max
    g[n_base : n_base + 2] = _ZERO_ONE
    o = n_base + 2
    for ks in special:
        np.multiply(cluster, ks, out=g[o : o + nc])
        o += nc
    g.sort()
    # drop the cluster points beyond k_max (a tail, g being sorted; there is none unless a
    # gain overflows, k_max being 3 times the largest special gain) and duplicates (k = 1
    # can be a special gain: P with K_p = 1/(4 K_m T_m))
    if not g.item(-1) <= k_max:
        g = g[: int(g.searchsorted(k_max, "right"))]
    dup = g[1:] <= g[:-1]
    if np.logical_or.reduce(dup):
        g = g[np.concatenate(([True], ~dup))]
    return g, int(g.searchsorted(1.0))


def _start_gain(num: Poly, den: Poly, poles, scale: float) -> float:
    """Gain at which the roots have moved about 1e-3 ``scale`` off the open-loop poles.

    Near a pole p of multiplicity m, D(s) ~ D_m (s - p)^m with D_m = D^(m)(p)/m!, so the
    roots of D + k N leave it as |s - p| ~ (k |N(p)| / |D_m|)^(1/m). At p = 0, D_m is the
    lowest nonzero coefficient of D (an integrator's pole needs no derivative).
    """
    delta = 1e-3 * scale
    k_best = math.inf
    pl = list(map(complex, poles))
    n_zero = pl.count(0j)
    if n_zero:
        d_m = abs(den[len(den) - 1 - n_zero])
        n_0 = abs(num[-1])
        if n_0 > 0.0 and d_m > 0.0:
            k_best = delta**n_zero * d_m / n_0
    d1: Poly | None = None
    done: list[complex] = []
    tol_same, tol_mult = 1e-9 * scale, 1e-6 * scale
    for p in pl:
        if p == 0:
            continue
        seen = False
        for q in done:
            if abs(p - q) <= tol_same:
                seen = True
                break
        if seen:
            continue
        done.append(p)
        m = 0
        for q in pl:
            if abs(q - p) <= tol_mult:
                m += 1
        if m == 1:
            if d1 is None:
                d1 = _den_parts(den)[1]
            d_m = abs(pval(d1, p))
        else:
            deriv = den
            fact = 1.0
            for i in range(1, m + 1):
                deriv = pder(deriv)
                fact *= i
            d_m = abs(pval(deriv, p)) / fact
        n_p = abs(pval(num, p))
        if n_p > 0.0 and d_m > 0.0:
            try:
                k = delta**m * d_m / n_p
            except OverflowError:  # a gain beyond float range cannot be the smallest
                continue
            if k < k_best:
                k_best = k
    return k_best


N_GAINS_RANGE = (20, 100_000)
"""Allowed number of locus gains (:func:`check_n_gains`)."""


def check_n_gains(n_gains: object) -> int:
    """``n_gains`` as an int in [20, 100000] (:data:`N_GAINS_RANGE`), else
    :class:`ParameterError`."""
    if isinstance(n_gains, bool) or not isinstance(n_gains, int | np.integer):
        raise ParameterError(
            f"n_gains must be an integer in [20, 100000] (got {n_gains!r})", "n_gains"
        )
    if not N_GAINS_RANGE[0] <= int(n_gains) <= N_GAINS_RANGE[1]:
        raise ParameterError(
            f"n_gains must be an integer in [20, 100000] (got {int(n_gains)})", "n_gains"
        )
    return int(n_gains)


def root_locus(
    num,
    den,
    *,
    n_gains: int = 300,
    design_roots=None,
    open_loop_poles=None,
    open_loop_zeros=None,
) -> Locus:
    """Root locus of 1 + k N(s)/D(s) = 0 (``num``, ``den``: the loop K G, highest power first).

    ``design_roots`` (the closed-loop poles at k = 1, if already known) and the open-loop
    poles / zeros are put in their rows before the branches are matched, so the k = 0 and
    k = 1 rows agree exactly with the values reported elsewhere.
    """
    n_gains = check_n_gains(n_gains)
    # the closed forms divide by zero in degenerate rows (redone by eigenvalues): quiet
    with np.errstate(all="ignore"):
        return root_locus_quiet(
            num,
            den,
            n_gains=n_gains,
            design_roots=design_roots,
            open_loop_poles=open_loop_poles,
            open_loop_zeros=open_loop_zeros,
        )


def root_locus_quiet(
    num,
    den,
    *,
    n_gains: int,
    design_roots=None,
    open_loop_poles=None,
    open_loop_zeros=None,
) -> Locus:
    """:func:`root_locus` for a caller that has checked ``n_gains`` and silenced numpy's
    floating-point warnings (``analyze()`` does both, once for the whole analysis)."""
    num, den = _trimmed(num), _trimmed(den)
    if len(den) < 2:
        raise AnalysisError("the loop K(s) G(s) has no poles: there is no root locus to draw")
    n = len(den) - 1
    if len(num) - 1 >= n:
        raise AnalysisError(
            "the loop K(s) G(s) must have more poles than zeros for a root locus "
            f"(got {n} poles and {len(num) - 1} zeros)"
        )
    ol_poles, d1, (dr, di) = _den_parts(den)
    if open_loop_poles is None:
        pl = list(ol_poles)  # sorted by (Re, Im)
    else:
        pl = [complex(p) for p in open_loop_poles]
        pl.sort(key=lambda z: (z.real, z.imag))
    zl = rootlist(num) if open_loop_zeros is None else [complex(z) for z in open_loop_zeros]
    poles = np.array(pl, dtype=complex)
    if not num:
        # no feedback at all: every gain leaves the poles where they are
        return Locus(
            gains=np.array([0.0, 1.0]),
            roots=np.tile(poles, (2, 1)),
            open_loop_poles=tuple(pl),
            open_loop_zeros=(),
            asymptotes=None,
            breakaway=(),
            crossings=(),
            breakaway_gains=(),
            design_index=1,
        )
    # (breakaway_points and crossings with what is at hand; plain loops, not comprehensions:
    # a comprehension is a function call of its own in Python 3.11)
    pscale = _pole_scale(pl)
    brk = _breakaway(num, den, d1, pl, pscale)
    crs = _crossings(num, den, dr, di, pl, pscale)
    special: list[float] = []
    brk_k: list[float] = []
    brk_s: list[complex] = []
    for k, s in brk:
        brk_k.append(k)
        brk_s.append(s)
    special += brk_k
    for k, _ in crs:
        special.append(k)
    # max([abs(z) for z in (*pl, *zl) if z != 0] or [1.0]), the same comparisons
    scale = -1.0
    for z in (*pl, *zl):
        if z != 0:
            a = abs(z)
            if scale < 0.0 or a > scale:
                scale = a
    if scale < 0.0:
        scale = 1.0
    gains, i1 = _gain_grid(n_gains, special, _start_gain(num, den, pl, scale))
    # monic coefficient rows of D + k N, gain axis last: a_i(k) = (d_i + k n_i) / d_0, and
    # their roots as roots_t finds them (see _scaled_rows)
    mul = (1.0 / den[0]).__mul__  # c * inv (a product commutes exactly)
    d_l = list(map(mul, den[1:]))
    n_l = [0.0] * (n - len(num)) + list(map(mul, num))
    bt, e = _scaled_rows(d_l, n_l, gains)
    rt = _roots_solve(bt)
    if e:
        rt *= math.ldexp(1.0, e)
    rt[:, 0] = poles
    if design_roots is not None and len(design_roots) == n:
        rt[:, i1] = design_roots
    rt = match_t(rt)
    # one refinement pass where a branch still jumps: geometric points inside the interval
    step = rt[:, 1:] - rt[:, :-1]
    step = np.abs(step)
    size = np.abs(rt[:, 1:])
    size += scale
    if np.logical_or.reduce(step > size * _K_JUMP, axis=None):
        jump = (step / size).max(axis=0)
        extra = np.ceil(jump / JUMP_TARGET) - 1.0
        budget = n_gains // 2
        if extra.sum() > budget:
            extra = np.floor(extra * (budget / extra.sum()))
        new_k = []
        for i in np.flatnonzero(extra > 0).tolist():
            c = int(extra[i])
            lo, hi = float(gains[i]), float(gains[i + 1])
            frac = np.arange(1, c + 1) / (c + 1)
            new_k.append(lo + (hi - lo) * frac if lo == 0.0 else lo * (hi / lo) ** frac)
        if new_k:
            k_new = np.concatenate(new_k)
            rt_new = roots_t(np.array(d_l)[:, None] + np.array(n_l)[:, None] * k_new[None, :])
            gains = np.concatenate([gains, k_new])
            order = np.argsort(gains, kind="stable")
            gains = gains[order]
            rt = match_t(np.concatenate([rt, rt_new], axis=1)[:, order])
            i1 = int(np.searchsorted(gains, 1.0))
    rts = np.ascontiguousarray(rt.T)
    return Locus(
        gains=gains,
        roots=rts,
        open_loop_poles=tuple(pl),
        open_loop_zeros=tuple(zl),
        asymptotes=_asymptotes(num, den),
        breakaway=tuple(brk_s),
        crossings=tuple(crs),
        breakaway_gains=tuple(brk_k),
        design_index=i1,
    )
