"""The paper's per-frame mathematics as small pure functions (reference forms, vectorised).

Shapes: P patterns, N sample points, 5 sensors, 15 joints, n frames.

* eq 4   ``L_pn = exp(-1/2 (S - mu_pn)^T Sigma_pn^-1 (S - mu_pn))``: kept in the log domain,
  ``log L_pn = -d_pn / 2`` with the Mahalanobis distance ``d_pn`` (:func:`mahalanobis`).
* eq 15-16: Sigma_pn^+ is the Moore-Penrose pseudo-inverse. Any rank factorisation
  Sigma = A B gives the same matrix; we compute it from the symmetric eigendecomposition
  (:func:`pinv_psd`, equal to ``scipy.linalg.pinvh``), treating eigenvalues below
  ``rtol * largest`` as zero. Directions in the null space of Sigma_pn then cost nothing, as
  in the paper.
* eq 5   ``L_p = max_n L_pn``  ->  ``log L_p = max_n log L_pn``.
* eq 6   ``r_p = L_p / sum_p L_p``  ->  a log-sum-exp softmax (:func:`ratios_from_log`): a
  frame far from every pattern has every L_p underflow to 0 in the linear domain (0/0 = NaN
  in the paper's form); in the log domain the ratios stay finite and sum to 1.
* eq 7   ``theta_ij = sum_p r_p theta_pij``.

Deviations, all optional and off in the paper's path:

* ``likelihood="normalised"`` adds the Gaussian normaliser that eq 4 omits,
  ``-1/2 log pdet(Sigma_pn) - rank/2 log 2 pi`` (pdet = pseudo-determinant), so that a pattern
  with broad covariances no longer wins the ratios by being broad.
* ``point_aggregate="logmeanexp"`` replaces eq 5's hard max with ``log mean_n L_pn``.
* confidence (not in the paper; :func:`confidence_from_distance`): take the most likely
  sample point over all (p, n) (with the paper's eq 4 that is the one at the smallest
  Mahalanobis distance), and report the chi-square survival probability of the frame's
  Mahalanobis distance d to it, with the rank of that point's covariance as degrees of
  freedom: ``P(chi2_rank >= d)``. 1 at a sample point's mean, 0.5 at the median distance of
  that point's own Gaussian (4.35 for rank 5), 0.001 at 20.5 (rank 5), 0 far away. It says how
  plausible the frame is under the point that explains it best, i.e. how close the hand is to
  any pattern; the ratios alone cannot say that (they always sum to 1).
"""

from __future__ import annotations

import functools
import logging
import math
import os
import struct
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import InputError
from .model import FloatArray

try:  # the compiled per-frame path (estimator/_kernel.pyx, built at install)
    from . import _kernel as kernel
except ImportError as err:  # pragma: no cover - a build without a C compiler
    kernel = None
    logging.getLogger(__name__).warning(
        "the compiled estimator (gloved.estimator._kernel) is missing (%s): each frame takes "
        "the numpy path, 3-4x slower after an idle interval; reinstall with a C compiler",
        err,
    )

#: Set to ``numpy`` to run the per-frame path as numpy closures even where the compiled one is
#: built (the two compute the same figures; for comparing them).
KERNEL_ENV = "GLOVED_ESTIMATOR_KERNEL"

#: Eigenvalues of Sigma below ``PINV_RTOL * largest eigenvalue`` count as zero (numerical rank).
PINV_RTOL = 1e-9
LOG_2PI = math.log(2.0 * math.pi)


def pinv_psd(
    sigma: FloatArray, rtol: float = PINV_RTOL
) -> tuple[FloatArray, NDArray[np.int64], FloatArray]:
    """Moore-Penrose pseudo-inverse of symmetric PSD matrices (eq 15-16), batched.

    sigma (..., q, q) -> (pinv (..., q, q), rank (...), log pseudo-determinant (...)).
    An all-zero matrix has rank 0, pinv 0 and log pdet 0.
    """
    sigma = np.asarray(sigma, dtype=np.float64)
    w, v = np.linalg.eigh(sigma)
    top = np.max(np.abs(w), axis=-1, keepdims=True)
    keep = w > rtol * top
    keep &= top > 0
    inv_w = np.where(keep, 1.0 / np.where(keep, w, 1.0), 0.0)
    pinv = np.einsum("...ik,...k,...jk->...ij", v, inv_w, v)
    pinv = 0.5 * (pinv + np.swapaxes(pinv, -1, -2))
    rank = keep.sum(axis=-1).astype(np.int64)
    log_pdet = np.where(keep, np.log(np.where(keep, w, 1.0)), 0.0).sum(axis=-1)
    return pinv, rank, log_pdet


def mahalanobis(S: FloatArray, mu: FloatArray, sigma_pinv: FloatArray) -> FloatArray:
    """d_pn = (S - mu_pn)^T Sigma_pn^+ (S - mu_pn).

    S (..., 5) frames; mu (P, N, 5); sigma_pinv (P, N, 5, 5) -> (..., P, N).
    """
    diff = np.asarray(S, dtype=np.float64)[..., None, None, :] - mu
    return np.einsum("...pni,pnij,...pnj->...pn", diff, sigma_pinv, diff)


def log_likelihood(
    d: FloatArray,
    likelihood: str = "paper",
    rank: NDArray[np.int64] | None = None,
    log_pdet: FloatArray | None = None,
) -> FloatArray:
    """log L_pn from Mahalanobis distances d (..., P, N) (eq 4; see module docstring)."""
    ll = -0.5 * np.asarray(d, dtype=np.float64)
    if likelihood == "paper":
        return ll
    if likelihood == "normalised":
        assert rank is not None and log_pdet is not None
        return ll + normaliser(rank, log_pdet)
    raise ValueError(f"likelihood must be 'paper' or 'normalised', got {likelihood!r}")


def normaliser(rank: NDArray[np.int64], log_pdet: FloatArray) -> FloatArray:
    """The log normalising constant of a (degenerate) Gaussian, ``-(log pdet + r log 2pi)/2``."""
    return -0.5 * (np.asarray(log_pdet) + np.asarray(rank) * LOG_2PI)


def pattern_log_likelihood(ll: FloatArray, point_aggregate: str = "max") -> FloatArray:
    """log L_p from log L_pn (..., P, N): eq 5 (max over n) or the soft ``logmeanexp``."""
    if point_aggregate == "max":
        return np.max(ll, axis=-1)
    if point_aggregate == "logmeanexp":
        top = np.max(ll, axis=-1, keepdims=True)
        mean = np.mean(np.exp(ll - top), axis=-1)
        return np.log(mean) + top[..., 0]
    raise ValueError(f"point_aggregate must be 'max' or 'logmeanexp', got {point_aggregate!r}")


def ratios_from_log(log_lp: FloatArray) -> FloatArray:
    """Eq 6 in the log domain: r_p = exp(log L_p - logsumexp_p log L_p); (..., P) -> (..., P)."""
    log_lp = np.asarray(log_lp, dtype=np.float64)
    e = np.exp(log_lp - np.max(log_lp, axis=-1, keepdims=True))
    return e / np.sum(e, axis=-1, keepdims=True)


def mix_angles(ratios: FloatArray, theta_p: FloatArray) -> FloatArray:
    """Eq 7: theta_ij = sum_p r_p theta_pij; ratios (..., P), theta_p (..., P, 15) -> (..., 15)."""
    return np.einsum("...p,...pj->...j", ratios, theta_p)


def cubic(coef: FloatArray, x: FloatArray) -> FloatArray:
    """E x^3 + F x^2 + G x + H (eq 2-3) with coef (..., 4) = (E, F, G, H), broadcasting."""
    c = np.asarray(coef, dtype=np.float64)
    return ((c[..., 0] * x + c[..., 1]) * x + c[..., 2]) * x + c[..., 3]


def shift_cubic(coef: FloatArray, c: FloatArray) -> FloatArray:
    """Re-express cubics in x as cubics in u = x - c: coef (..., 4) highest power first.

    ``cubic(shift_cubic(k, c), x - c) == cubic(k, x)``.
    """
    k = np.asarray(coef, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    E, F, G, H, c = np.broadcast_arrays(k[..., 0], k[..., 1], k[..., 2], k[..., 3], c)
    return np.stack(
        [
            E,
            3 * E * c + F,
            3 * E * c**2 + 2 * F * c + G,
            E * c**3 + F * c**2 + G * c + H,
        ],
        axis=-1,
    )


def compose_cubics(outer: FloatArray, inner: FloatArray) -> FloatArray:
    """Coefficients (..., 10), highest power first, of ``cubic(outer, cubic(inner, x))``.

    Used for the fitted DIP: DIP = cubic of the PIP angle, PIP = cubic of the sensor (eq 2).
    """
    outer = np.asarray(outer, dtype=np.float64)
    inner = np.asarray(inner, dtype=np.float64)
    shape = np.broadcast_shapes(outer.shape[:-1], inner.shape[:-1])
    o = np.broadcast_to(outer, (*shape, 4)).reshape(-1, 4)
    q = np.broadcast_to(inner, (*shape, 4)).reshape(-1, 4)
    # Horner in polynomials, ((E q + F) q + G) q + H, with np.convolve as the product: no
    # numpy.polynomial (0.8 MB in every process that builds an estimator)
    out = np.zeros((o.shape[0], 10))
    for row in range(o.shape[0]):
        E, F, G, H = o[row]
        acc = np.convolve([E], q[row])
        acc[-1] += F
        acc = np.convolve(acc, q[row])
        acc[-1] += G
        acc = np.convolve(acc, q[row])
        acc[-1] += H
        out[row, 10 - len(acc) :] = acc
    return out.reshape(*shape, 10)


def _chi2_series(k: int) -> tuple[float, ...]:
    """The polynomial (coefficients of x^0, x^1, ...) in chi2.sf's closed form for integer
    k >= 1: even k, ``exp(-x/2) * poly(x)`` with ``c_i = (1/2)^i / i!`` for ``i < k/2``; odd k,
    ``erfc(sqrt(x/2)) + sqrt(2x/pi) exp(-x/2) * poly(x)`` with ``c_0 = 1, c_i = c_(i-1) /
    (2i + 1)`` for ``i < (k-1)/2`` (k = 1: no polynomial, erfc alone)."""
    if k % 2 == 0:
        return tuple(0.5**i / math.factorial(i) for i in range(k // 2))
    out, c = [], 1.0
    for i in range((k - 1) // 2):
        out.append(c)
        c /= 2 * i + 3
    return tuple(out)


@functools.lru_cache(maxsize=32)
def chi2_sf_of(k: int) -> Callable[[float], float]:
    """Chi-square survival function for one integer ``k`` as a closure over its closed form
    (:func:`_chi2_series`; k = 0 gives 1): the per-frame path's confidence, its polynomial
    unrolled for k <= 7 (a glove's five sensors give k <= 5)."""
    if k <= 0:
        return lambda x: 1.0
    c = _chi2_series(k)
    if len(c) > 3:
        return functools.partial(_chi2_sf_horner, c=c, even=k % 2 == 0)
    exp, erfc, sqrt = math.exp, math.erfc, math.sqrt
    root = math.sqrt(2.0 / math.pi)
    c0, c1, c2 = (*c, 0.0, 0.0, 0.0)[:3]
    if k % 2 == 0:

        def sf_even(x: float) -> float:
            return 1.0 if x <= 0.0 else min(1.0, exp(-0.5 * x) * (c0 + x * (c1 + x * c2)))

        return sf_even

    def sf_odd(x: float) -> float:
        if x <= 0.0:
            return 1.0
        tail = root * sqrt(x) * exp(-0.5 * x) * (c0 + x * (c1 + x * c2))
        return min(1.0, max(0.0, erfc(sqrt(0.5 * x)) + tail))

    return sf_odd


def _chi2_sf_horner(x: float, c: tuple[float, ...], even: bool) -> float:
    """The closed form of :func:`chi2_sf_of` for any length of polynomial (k >= 8)."""
    if x <= 0.0:
        return 1.0
    poly = 0.0
    for ci in reversed(c):
        poly = poly * x + ci
    if even:
        return min(1.0, math.exp(-0.5 * x) * poly)
    tail = math.sqrt(2.0 * x / math.pi) * math.exp(-0.5 * x) * poly
    return min(1.0, max(0.0, math.erfc(math.sqrt(0.5 * x)) + tail))


def chi2_sf(x: float, k: int) -> float:
    """Chi-square survival function for integer k >= 1 in closed form (scalar); k = 0 gives 1."""
    return chi2_sf_of(k)(x)


def confidence_from_distance(d_min: FloatArray, rank: NDArray[np.int64] | int) -> FloatArray:
    """Vectorised chi2.sf(d_min, rank) in [0, 1] (see module docstring)."""
    import scipy.special  # here, not at import: it costs a process 23 MB, and the daemon's
    # per-frame path (chi2_sf) never needs it

    d = np.maximum(np.asarray(d_min, dtype=np.float64), 0.0)
    k = np.asarray(rank)
    out = np.where(k > 0, scipy.special.chdtrc(np.maximum(k, 1), d), 1.0)
    return np.asarray(out, dtype=np.float64)


def confidence(d_min: Any, rank: Any, scale: float = 1.0) -> Any:
    """The one confidence: ``P(chi2_rank >= d_min / scale)``; a float for a float ``d_min``
    (closed form, the per-frame path), an array for an array (the batch path)."""
    if isinstance(d_min, float):
        return chi2_sf(d_min / scale, int(rank))
    return confidence_from_distance(np.asarray(d_min) / scale, rank)


def smooth_ratios(r: FloatArray, s: Any, prev: FloatArray | None = None) -> FloatArray:
    """``r_t = (1 - s_t) r̂_t + s_t r_{t-1}`` over the frames of r (P, n) in order, from
    ``prev`` (P,) (None: the first frame starts the stream); ``s`` one factor for every frame
    or one per frame (n,); rows stay on the simplex."""
    st = np.broadcast_to(np.asarray(s, dtype=np.float64), (r.shape[1],))
    out = np.empty_like(r)
    state = r[:, 0] if prev is None else (1.0 - st[0]) * r[:, 0] + st[0] * prev
    out[:, 0] = state
    for t in range(1, r.shape[1]):
        state = (1.0 - st[t]) * r[:, t] + st[t] * state
        out[:, t] = state
    return out


def frame_path(
    M_ll: FloatArray,
    M_th: FloatArray,
    *,
    n_points: int,
    shift: list[float],
    gain: list[float] | None,
    raw_lo: float,
    raw_hi: float,
    max_points: bool,
    smoothing: float,
    d_min_is_top: bool,
    ranks: list[int],
    consts: list[float],
    confidence_scale: float,
    reject: Callable[[Any], None],
    result: Callable[[list[float], list[float], float], Any],
    compiled: bool | None = None,
) -> tuple[Callable[[Any], None], Callable[[Any], Any], Callable[[], None], FloatArray]:
    """The per-frame forward path of one estimator, as closures over its arrays.

    ``M_ll`` (P*N, 21): the log-likelihood rows; ``M_th`` (P*15, 26 or 56): the pattern-angle
    rows (56 columns: the fitted DIP's powers u^4 .. u^9 are features too). ``shift``/``gain``
    map a raw frame to ``u = gain * raw - shift`` (``gain`` None: ones). ``reject(raw)``
    raises the InputError that names a frame outside ``[raw_lo, raw_hi]``; ``result(angles,
    ratios, confidence)`` builds the returned value.

    Returns ``(features, frame, reset, F)``: ``features(raw)`` writes F(u) into the buffer
    ``F`` (nf,); ``reset()`` forgets the ratio smoothing's state; ``frame(raw)`` is one
    estimate: features -> one matvec for every log L_pn (eq 4)
    -> max over each pattern's points (eq 5, one reduction) -> softmax of P floats (eq 6) and
    the ratio smoothing -> one matvec for every pattern's angles and one P-vector product that
    mixes them (eq 7) -> confidence.

    ``compiled`` (None: unless the environment sets ``GLOVED_ESTIMATOR_KERNEL=numpy``) takes
    ``frame`` and ``reset`` from the compiled :class:`gloved.estimator._kernel.FramePath` when
    it is built; ``result`` must then be a tuple subclass (it is built with ``tuple.__new__``).
    Measured (``bench/bench_estimator.py``): 16 -> 7 µs warm, 104-177 -> about 45 µs after
    10 ms asleep; the compiled path reads its angle matrix as nonzeros only and its
    likelihood matrix in blocks laid out in reading order (see its module).

    Why closures: a reader at glove rate sleeps between frames and wakes with its caches cold,
    where every Python step costs several times its warm price; here every constant is a
    closure cell (no attribute or global lookups), the powers and the softmax are unrolled,
    and the numpy calls write into buffers that stay put (struct writes the features at a
    third of the price of ``ndarray[:] = list``). ``frame`` keeps the smoothing's state; one
    pair of closures must not be called by two threads at once.
    """
    n_ll, nf = M_ll.shape[0], M_th.shape[1]
    P, N = n_ll // n_points, n_points
    dip_powers = nf > 26
    F = np.zeros(nf)
    F_ll = F[: M_ll.shape[1]]
    F_buf = F.data
    pack_F = struct.Struct(f"{nf}d").pack_into
    ll = np.zeros(n_ll)
    ll_pn = ll.reshape(P, N)
    lp_buf = np.zeros(P)
    th = np.zeros(M_th.shape[0])
    th_pj = th.reshape(P, -1)
    r_arr = np.zeros(P)
    r_buf = r_arr.data
    pack_r = struct.Struct(f"{P}d").pack_into
    angles = np.zeros(th_pj.shape[1])
    dot, exp, log = np.dot, math.exp, math.log
    max_reduce: Any = np.maximum.reduce  # positional out: half the price of ndarray.max
    s0, s1, s2, s3, s4 = shift
    g0, g1, g2, g3, g4 = gain if gain is not None else (1.0,) * 5
    scaled = gain is not None
    keep = 1.0 - smoothing
    sf_at = [chi2_sf_of(r) for r in ranks]  # each sample point's confidence of a distance
    inv_scale = 1.0 / confidence_scale
    state: list[list[float] | None] = [None]  # the smoothing's previous ratios

    def features(raw: Any) -> None:
        try:
            v0, v1, v2, v3, v4 = raw
            ok = (
                raw_lo <= v0 <= raw_hi
                and raw_lo <= v1 <= raw_hi
                and raw_lo <= v2 <= raw_hi
                and raw_lo <= v3 <= raw_hi
                and raw_lo <= v4 <= raw_hi
            )  # false for NaN
        except (ValueError, TypeError, OverflowError) as err:
            raise InputError(f"a frame must be 5 numbers (thumb..little), got {raw!r}") from err
        if not ok:
            reject(raw)
        if scaled:
            u0, u1, u2 = g0 * v0 - s0, g1 * v1 - s1, g2 * v2 - s2
            u3, u4 = g3 * v3 - s3, g4 * v4 - s4
        else:
            u0, u1, u2, u3, u4 = v0 - s0, v1 - s1, v2 - s2, v3 - s3, v4 - s4
        q0, q1, q2, q3, q4 = u0 * u0, u1 * u1, u2 * u2, u3 * u3, u4 * u4
        c0, c1, c2, c3, c4 = q0 * u0, q1 * u1, q2 * u2, q3 * u3, q4 * u4
        if not dip_powers:
            pack_F(F_buf, 0, q0, u0 * u1, u0 * u2, u0 * u3, u0 * u4, q1, u1 * u2, u1 * u3,
                   u1 * u4, q2, u2 * u3, u2 * u4, q3, u3 * u4, q4, u0, u1, u2, u3, u4, 1.0,
                   c0, c1, c2, c3, c4)  # fmt: skip
            return
        d0, d1, d2, d3, d4 = c0 * u0, c1 * u1, c2 * u2, c3 * u3, c4 * u4  # u^4
        e0, e1, e2, e3, e4 = d0 * u0, d1 * u1, d2 * u2, d3 * u3, d4 * u4
        f0, f1, f2, f3, f4 = e0 * u0, e1 * u1, e2 * u2, e3 * u3, e4 * u4
        h0, h1, h2, h3, h4 = f0 * u0, f1 * u1, f2 * u2, f3 * u3, f4 * u4
        i0, i1, i2, i3, i4 = h0 * u0, h1 * u1, h2 * u2, h3 * u3, h4 * u4
        j0, j1, j2, j3, j4 = i0 * u0, i1 * u1, i2 * u2, i3 * u3, i4 * u4  # u^9
        pack_F(F_buf, 0, q0, u0 * u1, u0 * u2, u0 * u3, u0 * u4, q1, u1 * u2, u1 * u3,
               u1 * u4, q2, u2 * u3, u2 * u4, q3, u3 * u4, q4, u0, u1, u2, u3, u4, 1.0,
               c0, c1, c2, c3, c4, d0, d1, d2, d3, d4, e0, e1, e2, e3, e4,
               f0, f1, f2, f3, f4, h0, h1, h2, h3, h4, i0, i1, i2, i3, i4,
               j0, j1, j2, j3, j4)  # fmt: skip

    def frame(raw: Any) -> Any:
        features(raw)
        dot(M_ll, F_ll, ll)  # eq 4, (P*N,)
        if max_points:
            max_reduce(ll_pn, 1, None, lp_buf)  # eq 5
            lp = lp_buf.tolist()
        else:  # logmeanexp
            lp = []
            for row in ll_pn.tolist():
                m = max(row)
                lp.append(m + log(sum(exp(v - m) for v in row) / N))
        top = max(lp)
        r = [exp(v - top) for v in lp]
        inv = 1.0 / sum(r)
        prev = state[0]
        if smoothing <= 0.0:
            r = [v * inv for v in r]  # eq 6
        elif prev is None:
            r = state[0] = [v * inv for v in r]
        else:
            r = state[0] = [keep * (v * inv) + smoothing * b for v, b in zip(r, prev, strict=True)]
        pack_r(r_buf, 0, *r)
        dot(M_th, F, th)  # every pattern's angles, (P*15,)
        dot(r_arr, th_pj, angles)  # eq 7
        if d_min_is_top:
            return result(angles.tolist(), r, sf_at[0](-2.0 * top * inv_scale))
        k = int(ll.argmax())
        d_min = -2.0 * (float(ll[k]) - consts[k])
        return result(angles.tolist(), r, sf_at[k](d_min * inv_scale))

    def reset() -> None:
        state[0] = None

    if compiled is None:
        compiled = os.environ.get(KERNEL_ENV, "compiled") != "numpy"
    if compiled and kernel is not None:
        path = kernel.FramePath(
            M_ll, M_th, n_points=n_points, shift=shift, gain=gain, raw_lo=raw_lo,
            raw_hi=raw_hi, max_points=max_points, smoothing=smoothing,
            d_min_is_top=d_min_is_top, ranks=ranks, consts=consts,
            confidence_scale=confidence_scale, reject=reject, result=result,
            input_error=InputError,
        )  # fmt: skip
        return features, path.frame, path.reset, F
    return features, frame, reset, F
