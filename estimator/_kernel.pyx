# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, embedsignature=True
"""The per-frame forward path compiled: one estimate as one C loop nest.

The same arithmetic as :func:`gloved.estimator.core.frame_path` (its docstring has the
equations), written as plain loops over the estimator's two matrices. Why compiled: a reader
at 100 Hz sleeps 10 ms between frames and wakes with its caches and TLB cold, where every
interpreted step and every numpy call (dispatch, argument checks, BLAS entry) costs 10-30 times
its warm price; this loop touches a few kB of code and the matrices it needs, and nothing else.

Built by setuptools with Cython at install (pyproject.toml, ``ext-modules``); when it is
missing, :mod:`gloved.estimator.core` says so once and keeps the numpy closures, which compute
the same figures (tests hold the two to 1e-9).
"""

from libc.math cimport erfc, exp, log, sqrt

import numpy as np

cdef double SQRT_2_OVER_PI = 0.7978845608028654  # sqrt(2 / pi)


cdef inline double chi2_sf(double x, long k) noexcept nogil:
    """P(chi2_k >= x) for integer k in its closed form (core._chi2_series); k <= 0: 1."""
    cdef double poly = 0.0, c = 1.0, xp = 1.0, out
    cdef long i
    if k <= 0 or x <= 0.0:
        return 1.0
    if k % 2 == 0:
        for i in range(k // 2):  # c_i = (1/2)^i / i!
            poly += c * xp
            xp *= x
            c *= 0.5 / (i + 1)
        out = exp(-0.5 * x) * poly
        return 1.0 if out > 1.0 else out
    for i in range((k - 1) // 2):  # c_0 = 1, c_i = c_(i-1) / (2i + 1)
        poly += c * xp
        xp *= x
        c /= 2 * i + 3
    out = erfc(sqrt(0.5 * x)) + SQRT_2_OVER_PI * sqrt(x) * exp(-0.5 * x) * poly
    return 1.0 if out > 1.0 else (0.0 if out < 0.0 else out)


cdef enum:
    BLOCK = 8  # rows of a matrix a block: one pass over the features for eight sums


cdef inline void matvec_blocked(const double* MB, const double* x, double* out, Py_ssize_t n_in,
                                Py_ssize_t n_blocks) noexcept nogil:
    """out = M x for M stored as blocks of eight rows, each block feature-major (see
    :func:`blocked`): the eight sums stay in registers while the features go by (so the
    compiler vectorises them), and the matrix is read from start to end in order, which the
    hardware prefetcher follows even when the matrix is out of cache."""
    cdef Py_ssize_t blk, b, i
    cdef const double* col = MB
    cdef double acc[BLOCK]
    cdef double xb
    for blk in range(n_blocks):
        for i in range(BLOCK):
            acc[i] = 0.0
        for b in range(n_in):
            xb = x[b]
            for i in range(BLOCK):
                acc[i] += col[i] * xb
            col += BLOCK
        for i in range(BLOCK):
            out[blk * BLOCK + i] = acc[i]


cdef inline void matvec_sparse(const double* val, const int* col, const int* start,
                               const double* x, double* out, Py_ssize_t n_out) noexcept nogil:
    """out = M x for M in compressed rows (``val``/``col`` the nonzeros row by row, row a's
    from ``start[a]`` to ``start[a + 1]``): the angle rows are mostly zeros (a finger's
    angles read that finger's powers), so this reads a quarter of the dense matrix's bytes."""
    cdef Py_ssize_t a, k
    cdef double acc
    for a in range(n_out):
        acc = 0.0
        for k in range(start[a], start[a + 1]):
            acc += val[k] * x[col[k]]
        out[a] = acc


def blocked(M):
    """M (n_out, n_in) -> (ceil(n_out / 8), n_in, 8): blocks of eight rows, each block's
    columns one after another (the last block padded with zero rows)."""
    M = np.asarray(M, dtype=np.float64)
    n_out, n_in = M.shape
    n_blocks = -(-n_out // BLOCK)
    padded = np.zeros((n_blocks * BLOCK, n_in))
    padded[:n_out] = M
    return np.ascontiguousarray(padded.reshape(n_blocks, BLOCK, n_in).transpose(0, 2, 1))


cdef class FramePath:
    """One estimator's per-frame path: ``frame(raw)`` -> ``result(angles, ratios,
    confidence)``; ``reset()`` forgets the ratio smoothing's state. Arguments as
    :func:`gloved.estimator.core.frame_path`. Not for two threads at once (it keeps state)."""

    cdef object _keep  # the arrays whose memory the pointers below read
    cdef const double* M_ll
    cdef const double* th_val
    cdef const int* th_col
    cdef const int* th_start
    cdef double* ll
    cdef double* th
    cdef double* lp
    cdef double* r
    cdef double* prev
    cdef const double* consts
    cdef const long* ranks
    cdef double F[56]
    cdef double angles[15]
    cdef double shift[5]
    cdef double gain[5]
    cdef Py_ssize_t n_ll, nf_ll, nf, n_th, b_ll, P, N
    cdef double raw_lo, raw_hi, smoothing, keep, inv_scale
    cdef bint max_points, d_min_is_top, have_prev
    cdef object reject, result, input_error

    def __init__(self, M_ll, M_th, *, Py_ssize_t n_points, shift, gain, double raw_lo,
                 double raw_hi, bint max_points, double smoothing, bint d_min_is_top, ranks,
                 consts, double confidence_scale, reject, result, input_error):
        cdef double[:, :, ::1] mll
        cdef double[::1] th_val, buf, cst
        cdef int[::1] th_col, th_start
        cdef long[::1] rk
        cdef Py_ssize_t i
        M_ll, M_th = np.asarray(M_ll, dtype=np.float64), np.asarray(M_th, dtype=np.float64)
        if M_ll.ndim != 2 or M_th.ndim != 2 or M_ll.shape[1] != 21 \
                or M_th.shape[1] not in (26, 56) or n_points < 1 or M_ll.shape[0] % n_points:
            raise ValueError(
                f"matrices of shapes {M_ll.shape} / {M_th.shape} are not (P*{n_points}, 21) "
                "and (P*15, 26 or 56)"
            )
        self.n_ll, self.nf_ll = M_ll.shape[0], M_ll.shape[1]
        self.n_th, self.nf = M_th.shape[0], M_th.shape[1]
        self.N = n_points
        self.P = self.n_ll // n_points
        if self.P == 0 or self.n_th != self.P * 15 or len(ranks) != self.n_ll \
                or len(consts) != self.n_ll or len(shift) != 5 \
                or (gain is not None and len(gain) != 5):
            raise ValueError("the angle rows, ranks, constants, shift and gain must match")
        mll = blocked(M_ll)
        self.b_ll = mll.shape[0]
        nz_rows, nz_cols = np.nonzero(M_th)  # row by row, columns in order
        # one zero past the end: the arrays are never empty, whatever the matrix
        th_val = np.append(M_th[nz_rows, nz_cols], 0.0)
        th_col = np.append(nz_cols, 0).astype(np.intc)
        th_start = np.searchsorted(nz_rows, np.arange(self.n_th + 1)).astype(np.intc)
        # ll padded to whole blocks (the padding rows' sums are zeros, never read)
        buffers = np.zeros(self.b_ll * BLOCK + self.n_th + 3 * self.P)
        buf = buffers
        cst = np.ascontiguousarray(consts, dtype=np.float64)
        rk = np.ascontiguousarray(ranks, dtype=np.int_)
        self._keep = (mll, th_val, th_col, th_start, buf, cst, rk)
        self.M_ll = &mll[0, 0, 0]
        self.th_val, self.th_col, self.th_start = &th_val[0], &th_col[0], &th_start[0]
        self.ll = &buf[0]
        self.th = self.ll + self.b_ll * BLOCK
        self.lp = self.th + self.n_th
        self.r = self.lp + self.P
        self.prev = self.r + self.P
        self.consts = &cst[0]
        self.ranks = &rk[0]
        for i in range(5):
            self.shift[i] = shift[i]
            self.gain[i] = 1.0 if gain is None else gain[i]
        self.raw_lo, self.raw_hi = raw_lo, raw_hi
        self.max_points, self.d_min_is_top = max_points, d_min_is_top
        self.smoothing, self.keep = smoothing, 1.0 - smoothing
        self.inv_scale = 1.0 / confidence_scale
        self.have_prev = False
        self.reject, self.result, self.input_error = reject, result, input_error

    def reset(self):
        """Forget the ratio smoothing's state (a new stream begins)."""
        self.have_prev = False

    cdef void _features(self, double* v) noexcept nogil:
        cdef double* F = self.F
        cdef double u[5]
        cdef double p
        cdef Py_ssize_t i, j, k = 0
        for i in range(5):
            u[i] = self.gain[i] * v[i] - self.shift[i]
        for i in range(5):  # the 15 products u_i u_j, i <= j, row by row
            for j in range(i, 5):
                F[k] = u[i] * u[j]
                k += 1
        for i in range(5):
            F[15 + i] = u[i]
        F[20] = 1.0
        for i in range(5):
            F[21 + i] = u[i] * u[i] * u[i]
        if self.nf == 56:  # u^4 .. u^9, one block of five per power
            for i in range(5):
                p = F[21 + i]
                for k in range(6):
                    p = p * u[i]
                    F[26 + 5 * k + i] = p

    def frame(self, raw):
        """One estimate of the frame ``raw`` (5 numbers in glove units)."""
        cdef double v[5]
        cdef Py_ssize_t a, b, k, P = self.P, N = self.N
        cdef double acc, top, m, s, d_min
        cdef long rank
        try:
            v[0], v[1], v[2], v[3], v[4] = raw
        except (ValueError, TypeError, OverflowError) as err:
            raise self.input_error(
                f"a frame must be 5 numbers (thumb..little), got {raw!r}"
            ) from err
        for a in range(5):
            if not (self.raw_lo <= v[a] <= self.raw_hi):  # false for NaN
                self.reject(raw)
                raise self.input_error(f"frame {raw!r} is outside the glove's range")
        self._features(v)
        # eq 4: every log L_pn, one dot product of the 21 quadratic features a sample point
        matvec_blocked(self.M_ll, self.F, self.ll, self.nf_ll, self.b_ll)
        # eq 5: log L_p, the best of each pattern's points (or their log-mean-exp)
        for a in range(P):
            m = self.ll[a * N]
            for b in range(1, N):
                if self.ll[a * N + b] > m:
                    m = self.ll[a * N + b]
            if not self.max_points:
                s = 0.0
                for b in range(N):
                    s += exp(self.ll[a * N + b] - m)
                m = m + log(s / N)
            self.lp[a] = m
        # eq 6: the softmax, then the ratio smoothing
        top = self.lp[0]
        for a in range(1, P):
            if self.lp[a] > top:
                top = self.lp[a]
        s = 0.0
        for a in range(P):
            self.r[a] = exp(self.lp[a] - top)
            s += self.r[a]
        s = 1.0 / s
        for a in range(P):
            self.r[a] *= s
        if self.smoothing > 0.0:
            if self.have_prev:
                for a in range(P):
                    self.r[a] = self.keep * self.r[a] + self.smoothing * self.prev[a]
            for a in range(P):
                self.prev[a] = self.r[a]
            self.have_prev = True
        # eq 7: every pattern's angles, mixed by the ratios
        matvec_sparse(self.th_val, self.th_col, self.th_start, self.F, self.th, self.n_th)
        for b in range(15):
            acc = 0.0
            for a in range(P):
                acc += self.r[a] * self.th[a * 15 + b]
            self.angles[b] = acc
        # confidence at the most likely sample point
        if self.d_min_is_top:
            d_min, rank = -2.0 * top, self.ranks[0]
        else:
            k = 0
            for a in range(1, self.n_ll):
                if self.ll[a] > self.ll[k]:
                    k = a
            d_min, rank = -2.0 * (self.ll[k] - self.consts[k]), self.ranks[k]
        return tuple.__new__(self.result, (
            [self.angles[b] for b in range(15)],
            [self.r[a] for a in range(P)],
            chi2_sf(d_min * self.inv_scale, rank),
        ))
