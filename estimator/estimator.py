"""The estimator: one sensor frame (or a batch) -> 15 joint angles, pattern ratios, confidence.

Everything that does not depend on the frame is computed once in :meth:`Estimator.from_model`:
the parameters for the user's hand size (eq 20-25), the pseudo-inverses of every Sigma_pn
(eq 15-16), and one stacked coefficient matrix ``M`` so that a frame costs one small matvec.

One feature layout serves every path. With ``x = gain * raw - offset`` (the user's calibration
into the model's units) and ``u = x - c`` (c: the mean of all mu_pn, so that the polynomial
features stay well conditioned) the feature vector is::

    F(u) = [u_a u_b for a <= b (15), u (5), 1, u^3 (5)]              (26,)
           (+ u^4 .. u^9 (30) when the fitted DIP relation is used)   (56,)

* Each Mahalanobis distance is a quadratic polynomial in u,
  ``d_pn = u^T A u - 2 (A m)^T u + m^T A m`` with ``A = Sigma_pn^+`` and ``m = mu_pn - c``,
  so the row ``-d_pn / 2 (+ normaliser)`` of M gives ``log L_pn`` (eq 4) as ``M_pn . F``
  (its first 21 features).
* Each per-pattern angle is a cubic of one sensor (eq 2-3; the squares are the products
  u_a u_a) or linear in all five (eq 8), so ``theta_pij = M_pij . F`` too; eq 1 (DIP = 2/3 PIP)
  is 2/3 of the PIP row; the fitted DIP (a cubic of the PIP cubic) is one degree-9 polynomial
  of the finger's sensor, hence the extra powers. A model's optional ``extra_coef`` (additive
  cubics of all five sensors added to any angle) lands on the same u, u^2, u^3 features.

``M @ F`` therefore yields all P*N log-likelihoods and all P*15 pattern angles (M is kept as
its two blocks: the log-likelihood rows' 21 columns, (P*N, 21), and the angle rows); then eq 5
(max over n), eq 6 (softmax in the log domain) and eq 7 (the ratio-weighted sum of the pattern
angles) follow. :meth:`Estimator.estimate_plain` is the per-frame path (features in plain
Python, then a fixed handful of numpy calls into preallocated buffers: a reader thread that
sleeps between frames finds numpy and the interpreter out of cache, and every distinct step
then costs several times its warm price); :meth:`Estimator.estimate` is the same numbers as
arrays; :meth:`Estimator.estimate_batch` builds the same features frame-last, (features, n),
and runs the same arithmetic as GEMMs over 2048-frame chunks. The reference forms of each
equation are in :mod:`gloved.estimator.core`; the tests hold every path to them (1e-9 in
ratios, 1e-7 degrees in angles).

Confidence (:func:`gloved.estimator.core.confidence`): the chi-square survival probability of
the frame's Mahalanobis distance to its most likely sample point, the distance divided by the
model's ``confidence_scale`` (fitted so that a training frame's median confidence is 0.5; 1,
the plain chi-square, for a model without one). It says how typical the frame is of the
training data: near 1 inside it, near 0 for a frame unlike anything the model saw (a broken or
misplaced sensor, another glove type).

Ratio smoothing (``ratio_smoothing`` s in [0, 1), not in the paper): the published ratios are
``r_t = (1 - s) r̂_t + s r_{t-1}`` and eq 7 mixes the pattern angles with them, which keeps
them from flickering between patterns frame to frame at a mean delay of ``s / (1 - s)``
frames. The per-frame path keeps that one state (:meth:`Estimator.reset` clears it); the
batch path runs the same recurrence over its rows in order.

Thread safety: ``estimate_plain`` writes into a per-estimator buffer and keeps the smoothing
state, so one Estimator must not be used by two threads at once (the daemon has one per glove
reader thread); what it returns is fresh and safe to keep.

Input checking: a frame must be 5 finite numbers within
``[raw_min - margin, raw_max + margin]`` (``margin`` = ``input_margin`` x range, default 5 %),
else :class:`InputError` — never angles from garbage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from . import core
from .errors import InputError, ModelError
from .handsize import PersonParams, interpolate_params
from .joints import DIP_COLS, FINGERS, JOINT_NAMES, MP_COLS, N_JOINTS, N_SENSORS, PIP_COLS
from .model import DIP_MODES, LIKELIHOODS, POINT_AGGREGATES, FloatArray, Model

# The one feature layout (see the module docstring): F[0:15] = u_a u_b (a <= b, row-major),
# F[15:20] = u, F[20] = 1, F[21:26] = u^3, and with the fitted DIP F[26:56] = u^4 .. u^9.
PAIRS: tuple[tuple[int, int], ...] = tuple(
    (a, b) for a in range(N_SENSORS) for b in range(a, N_SENSORS)
)
N_FEATURES = 26
N_FEATURES_DIP = 56
N_QUADRATIC = 21  # the log-likelihood rows use F[0:21] only
_SQUARE = tuple(PAIRS.index((i, i)) for i in range(N_SENSORS))  # u_i^2 in F
_LIN = 15
_ONE = 20
_CUBE = 21
_HIGH = 26
BATCH_CHUNK = 2048  # frames per chunk: the (P*N, chunk) log-likelihoods stay cache-sized


def feature_index(i: int, k: int) -> int:
    """Index in F of u_i^k (k = 0 .. 9)."""
    if k == 0:
        return _ONE
    if k == 1:
        return _LIN + i
    if k == 2:
        return _SQUARE[i]
    if k == 3:
        return _CUBE + i
    return _HIGH + 5 * (k - 4) + i


class Estimate(NamedTuple):
    """One frame's result as arrays: angles (15,) degrees in JOINT_NAMES order, ratios (P,)
    summing to 1 in ``pattern_names`` order, confidence in [0, 1]."""

    angles: FloatArray
    ratios: FloatArray
    confidence: float


class PlainEstimate(NamedTuple):
    """One frame's result as plain Python: angles (15 floats, degrees, JOINT_NAMES order),
    ratios (P floats summing to 1, ``pattern_names`` order), confidence in [0, 1].

    What :meth:`Estimator.estimate_plain` returns: the daemon packs these lists as they are."""

    angles: list[float]
    ratios: list[float]
    confidence: float


@dataclass(frozen=True)
class BatchEstimate:
    """Batch result: angles (n, 15), ratios (n, P), confidence (n,)."""

    angles: FloatArray
    ratios: FloatArray
    confidence: FloatArray


class Estimator:
    """Turns raw 5-sensor frames into hands with one model and one user's calibration.

    Build with :meth:`from_model`. :meth:`estimate_plain` is the per-frame path (the daemon's),
    :meth:`estimate` the same as arrays, :meth:`estimate_batch` vectorised for evaluation.
    """

    def __init__(self, model: Model, params: PersonParams, offset: FloatArray, *,
                 likelihood: str, point_aggregate: str, dip_mode: str, input_margin: float,
                 pinv_rtol: float, gain: FloatArray | None = None,
                 ratio_smoothing: float = 0.0) -> None:  # fmt: skip
        self.model = model
        self.params = params
        self.pattern_names: tuple[str, ...] = model.pattern_names
        self.joint_names: tuple[str, ...] = JOINT_NAMES
        self.likelihood = likelihood
        self.point_aggregate = point_aggregate
        self.dip_mode = dip_mode
        self.offset = np.array(offset, dtype=np.float64)
        self.gain = np.ones(N_SENSORS) if gain is None else np.array(gain, dtype=np.float64)
        self._scaled = bool(np.any(self.gain != 1.0))  # x = gain * raw - offset
        self.hand_size_cm = params.hand_size_cm
        self.ratio_smoothing = float(ratio_smoothing)
        self.confidence_scale = float(model.confidence_scale or 1.0)
        P, N = params.mu.shape[:2]
        self.P, self.N = P, N
        span = model.raw_max - model.raw_min
        self.raw_lo = model.raw_min - input_margin * span
        self.raw_hi = model.raw_max + input_margin * span

        # centre for conditioning: mean of all sample-point means
        centre = params.mu.reshape(-1, N_SENSORS).mean(axis=0)
        self._shift = self.offset + centre  # u = gain * raw - shift

        pinv, rank, log_pdet = core.pinv_psd(params.sigma, pinv_rtol)
        self.sigma_pinv = pinv  # (P, N, 5, 5)
        self.rank = rank  # (P, N)
        self.log_pdet = log_pdet  # (P, N)
        self._rank_flat = rank.reshape(-1)
        const = core.normaliser(rank, log_pdet) if likelihood == "normalised" else np.zeros((P, N))
        self._const_flat = const.reshape(-1)

        self._dip_fitted = dip_mode == "fitted"
        nf = N_FEATURES_DIP if self._dip_fitted else N_FEATURES
        m = params.mu - centre  # (P, N, 5)
        am = np.einsum("pnij,pnj->pni", pinv, m)
        rows_ll = np.zeros((P, N, nf))
        for f, (a, b) in enumerate(PAIRS):  # -u^T A u / 2 over the products a <= b
            rows_ll[:, :, f] = -0.5 * pinv[:, :, a, a] if a == b else -pinv[:, :, a, b]
        rows_ll[:, :, _LIN : _LIN + 5] = am
        rows_ll[:, :, _ONE] = -0.5 * np.einsum("pni,pni->pn", m, am) + const

        rows_th = np.zeros((P, N_JOINTS, nf))
        pip_u = core.shift_cubic(params.pip_coef, centre[None, :])  # (P, 5, 4) in u
        self._put_poly(rows_th, pip_u, PIP_COLS)
        if model.mode == "two-joint":
            assert params.mp_coef is not None
            self._put_poly(rows_th, core.shift_cubic(params.mp_coef, centre[None, :]), MP_COLS)
        else:
            assert params.mp_reg_C is not None and params.mp_reg_I is not None
            C, intercept = params.mp_reg_C, params.mp_reg_I  # (P, 5, 5), (P, 5)
            for i, col in enumerate(MP_COLS):
                rows_th[:, col, _LIN : _LIN + 5] = C[:, i, :]
                rows_th[:, col, _ONE] = intercept[:, i] + C[:, i, :] @ centre
        if self._dip_fitted:
            # DIP = dip_cubic(PIP) with PIP a cubic of u_i: one degree-9 polynomial of u_i
            assert params.dip_coef is not None
            self._put_poly(rows_th, core.compose_cubics(params.dip_coef, pip_u), DIP_COLS)
        else:
            for pip, dip in zip(PIP_COLS, DIP_COLS, strict=True):
                rows_th[:, dip, :] = (2.0 / 3.0) * rows_th[:, pip, :]  # eq 1

        if params.extra_coef is not None:
            # additive cubics of all five sensors (model.extra_coef), re-expressed in u
            E = np.concatenate(
                [params.extra_coef[..., ::-1], np.zeros((P, N_JOINTS, 5, 1))], axis=-1
            )  # (P, 15, 5, 4) highest power first, no constant
            E = core.shift_cubic(E, centre[None, None, :])
            for f in range(N_SENSORS):
                for k in range(4):
                    rows_th[:, :, feature_index(f, k)] += E[:, :, f, 3 - k]
        self._PN = P * N
        self._n_features = nf
        self._M_ll = np.ascontiguousarray(rows_ll.reshape(P * N, nf)[:, :N_QUADRATIC])
        self._M_th = np.ascontiguousarray(rows_th.reshape(P * N_JOINTS, nf))
        self._ranks_equal = bool(np.all(rank == rank.flat[0]))
        self._rank0 = int(rank.flat[0])
        # the per-frame path (core.frame_path): closures over buffers that stay put, so each
        # frame is the same few numpy calls writing into memory written the frame before
        self._frame_features, self._frame, self._frame_reset, self._F = core.frame_path(
            self._M_ll,
            self._M_th,
            n_points=N,
            shift=[float(v) for v in self._shift],
            gain=[float(v) for v in self.gain] if self._scaled else None,
            raw_lo=float(self.raw_lo),
            raw_hi=float(self.raw_hi),
            max_points=point_aggregate == "max",
            smoothing=self.ratio_smoothing,
            d_min_is_top=likelihood == "paper" and point_aggregate == "max" and self._ranks_equal,
            ranks=[int(v) for v in self._rank_flat],
            consts=[float(v) for v in self._const_flat],
            confidence_scale=self.confidence_scale,
            reject=self._reject_raw,
            result=PlainEstimate,
        )

    @staticmethod
    def _put_poly(rows: FloatArray, coef: FloatArray, cols: tuple[int, ...]) -> None:
        """Write polynomials of each finger's own u_i (coef (P, 5, deg+1), highest power
        first) into the angle rows ``cols`` (one per finger)."""
        deg = coef.shape[-1] - 1
        for i, col in enumerate(cols):
            for k in range(deg + 1):
                rows[:, col, feature_index(i, k)] = coef[:, i, deg - k]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_model(cls, model: Model, hand_size_cm: float | None = None,
                   offset: Any = None, *, gain: Any = None, likelihood: str | None = None,
                   point_aggregate: str | None = None, dip_mode: str | None = None,
                   input_margin: float = 0.05, pinv_rtol: float = core.PINV_RTOL,
                   ratio_smoothing: float = 0.0) -> Estimator:  # fmt: skip
        """An estimator for a user of ``hand_size_cm`` (None: the model's default) whose glove's
        frames become ``gain * raw - offset`` in the model's units (``gain`` (5,), None: ones;
        ``offset`` (5,), None: zeros; both from the user's calibration). The keyword options
        override the model's own choices (``likelihood``, ``point_aggregate``, ``dip_mode``);
        ``ratio_smoothing`` in [0, 1) smooths the ratios over frames (module docstring)."""
        likelihood = likelihood or model.likelihood
        point_aggregate = point_aggregate or model.point_aggregate
        dip_mode = dip_mode or model.dip_mode
        for name, value, allowed in (
            ("likelihood", likelihood, LIKELIHOODS),
            ("point_aggregate", point_aggregate, POINT_AGGREGATES),
            ("dip_mode", dip_mode, DIP_MODES),
        ):
            if value not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
        if dip_mode == "fitted" and model.dip_coef is None:
            raise ModelError(
                f"{model.source}: field dip_coef is missing, so dip_mode='fitted' is "
                "impossible; refit from recordings with DIP angles, or use "
                "dip_mode='paper'"
            )
        if hand_size_cm is not None and not math.isfinite(hand_size_cm):
            raise ValueError(f"hand_size_cm must be finite, got {hand_size_cm}")
        off = np.zeros(N_SENSORS) if offset is None else np.asarray(offset, dtype=np.float64)
        if off.shape != (N_SENSORS,) or not np.all(np.isfinite(off)):
            raise ValueError(f"offset must be 5 finite numbers, got {off.tolist()}")
        g = np.ones(N_SENSORS) if gain is None else np.asarray(gain, dtype=np.float64)
        if g.shape != (N_SENSORS,) or not np.all(np.isfinite(g)) or not np.all(g > 0):
            raise ValueError(f"gain must be 5 finite positive numbers, got {g.tolist()}")
        if not 0.0 <= input_margin <= 1.0:
            raise ValueError(f"input_margin must be in [0, 1], got {input_margin}")
        if not 0.0 <= ratio_smoothing < 1.0:
            raise ValueError(f"ratio_smoothing must be in [0, 1), got {ratio_smoothing}")
        params = interpolate_params(model, hand_size_cm)
        return cls(model, params, off, likelihood=likelihood, point_aggregate=point_aggregate,
                   dip_mode=dip_mode, input_margin=input_margin, pinv_rtol=pinv_rtol, gain=g,
                   ratio_smoothing=ratio_smoothing)  # fmt: skip

    # ------------------------------------------------------------------ one frame
    def reset(self) -> None:
        """Forget the ratio smoothing's state (a new stream begins)."""
        self._frame_reset()

    def estimate_plain(self, raw: Any) -> PlainEstimate:
        """Angles, ratios and confidence of one frame ``raw`` (5,) in glove units, as plain
        Python lists: the per-frame path (the daemon packs these lists as they are).

        A reader at glove rate sleeps between frames and wakes with its caches cold, where
        every interpreted step and every numpy call costs 10-30 times its warm price (``make
        bench`` measures both). So the path is compiled (:mod:`gloved.estimator._kernel`, one C
        loop nest over the two matrices, laid out to be read in order) where the install
        built it, else the numpy closures of :func:`gloved.estimator.core.frame_path`; both
        compute features -> every log L_pn (eq 4) -> max over each pattern's points (eq 5) ->
        softmax (eq 6) -> every pattern's angles mixed by the ratios (eq 7) -> confidence, and
        agree to 1e-9."""
        e: PlainEstimate = self._frame(raw)
        return e

    def estimate(self, raw: Any) -> Estimate:
        """:meth:`estimate_plain` as arrays."""
        e = self.estimate_plain(raw)
        return Estimate(np.array(e.angles), np.array(e.ratios), e.confidence)

    def pattern_angles(self, raw: Any) -> NDArray[np.float64]:
        """theta_pij (P, 15) of one frame: every pattern's own angles before eq 7 (diagnostic)."""
        self._frame_features(raw)
        return (self._M_th @ self._F).reshape(self.P, N_JOINTS)

    def _reject_raw(self, raw: Any) -> None:
        """Raise the InputError that names what is wrong with the frame ``raw``."""
        try:
            u = np.array(raw, dtype=np.float64)
        except (ValueError, TypeError, OverflowError) as err:  # 10**400 compares, never converts
            raise InputError(
                f"a frame must be 5 finite numbers (thumb..little), got {raw!r}"
            ) from err
        self._reject(u)

    def _reject(self, u: FloatArray) -> None:
        if not np.all(np.isfinite(u)):
            bad = [FINGERS[i] for i in np.flatnonzero(~np.isfinite(u))]
            raise InputError(f"frame {u.tolist()} has NaN/inf in sensor(s) {bad}; not estimated")
        bad = [FINGERS[i] for i in np.flatnonzero((u < self.raw_lo) | (u > self.raw_hi))]
        raise InputError(
            f"frame {u.tolist()} has sensor(s) {bad} outside the glove's range "
            f"[{self.model.raw_min:g}, {self.model.raw_max:g}] (+ margin): wrong glove type for "
            "this model, or a broken sensor"
        )

    # ------------------------------------------------------------------ batch
    def estimate_batch(self, S: Any, smoothing: Any = None) -> BatchEstimate:
        """:meth:`estimate_plain` over frames S (n, 5), vectorised. With ratio smoothing the
        rows are one stream in time order, starting afresh (the per-frame state is not
        touched); ``smoothing`` overrides ``ratio_smoothing`` for this call: one factor, or one
        per frame (n,) for frames at uneven times (each blends with the frame before it)."""
        S = np.asarray(S, dtype=np.float64)
        if S.ndim != 2 or S.shape[1] != N_SENSORS:
            raise InputError(f"a batch must have shape (n, 5), got {S.shape}")
        n = S.shape[0]
        angles = np.empty((n, N_JOINTS))
        ratios = np.empty((n, self.P))
        conf = np.empty(n)
        if n == 0:
            return BatchEstimate(angles, ratios, conf)
        ok = (self.raw_lo <= S) & (self.raw_hi >= S)
        if not ok.all():
            row = int(np.flatnonzero(~ok.all(axis=1))[0])
            try:
                self._reject(S[row].copy())
            except InputError as err:
                raise InputError(f"batch row {row}: {err}") from None
        s = np.broadcast_to(
            np.asarray(self.ratio_smoothing if smoothing is None else smoothing, dtype=float),
            (n,),
        )
        if not np.all((s >= 0.0) & (s < 1.0)):
            raise ValueError("smoothing factors must be in [0, 1)")
        smooth = bool(s.any())
        prev = None
        for start in range(0, n, BATCH_CHUNK):
            sl = slice(start, min(n, start + BATCH_CHUNK))
            prev = self._batch_chunk(
                S[sl], angles[sl], ratios[sl], conf[sl], s[sl] if smooth else None, prev
            )
        return BatchEstimate(angles, ratios, conf)

    def _batch_chunk(
        self,
        S: FloatArray,
        angles: FloatArray,
        ratios: FloatArray,
        conf: FloatArray,
        smoothing: FloatArray | None,
        prev: FloatArray | None,
    ) -> FloatArray:
        """One chunk, frame-last ((features, n) layout) so reductions are SIMD-wide;
        ``smoothing``: the chunk's per-frame factors (None: none). Returns the chunk's last
        ratios (the smoothing's state for the next chunk)."""
        n = S.shape[0]
        P, N = self.P, self.N
        U = ((S * self.gain if self._scaled else S) - self._shift).T  # (5, n)
        F = np.empty((self._n_features, n))
        a_idx = [a for a, _ in PAIRS]
        b_idx = [b for _, b in PAIRS]
        np.multiply(U[a_idx], U[b_idx], out=F[:_LIN])
        F[_LIN:_ONE] = U
        F[_ONE] = 1.0
        np.multiply(F[list(_SQUARE)], U, out=F[_CUBE:_HIGH])
        if self._dip_fitted:
            for j in range(_HIGH, N_FEATURES_DIP, 5):  # u^4 .. u^9
                np.multiply(F[j - 5 : j] if j > _HIGH else F[_CUBE:_HIGH], U, out=F[j : j + 5])
        ll = self._M_ll @ F[:N_QUADRATIC]  # (P*N, n)
        ll3 = ll.reshape(P, N, n)
        if self.point_aggregate == "max":
            lp = ll3.max(axis=1)  # eq 5, (P, n)
        else:
            lp = core.pattern_log_likelihood(np.moveaxis(ll3, 1, 2), self.point_aggregate)
        top = lp.max(axis=0)
        e = np.exp(lp - top)
        r = e / e.sum(axis=0)  # eq 6, (P, n)
        if smoothing is not None:
            r = core.smooth_ratios(r, smoothing, prev)
        theta = (self._M_th @ F).reshape(P, N_JOINTS, n)
        angles[:] = np.einsum("pn,pjn->nj", r, theta)  # eq 7
        ratios[:] = r.T
        if self.likelihood == "paper" and self._ranks_equal and self.point_aggregate == "max":
            conf[:] = core.confidence(-2.0 * top, self._rank0, self.confidence_scale)
        else:
            k = ll.argmax(axis=0)
            d_min = -2.0 * (ll[k, np.arange(n)] - self._const_flat[k])
            conf[:] = core.confidence(d_min, self._rank_flat[k], self.confidence_scale)
        return np.asarray(r[:, -1], dtype=np.float64)

    # ------------------------------------------------------------------ helpers
    def ratios_by_name(self, est: Estimate | PlainEstimate) -> dict[str, float]:
        """{pattern name: ratio} of one estimate."""
        return {name: float(v) for name, v in zip(self.pattern_names, est.ratios, strict=True)}
