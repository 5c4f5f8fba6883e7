"""Beyond the paper: refits of a model's angle relations that measurably help on real motion.

:func:`refit` recomputes the same coefficient arrays the estimator's fit made — same shapes, same
file format (plus, for ``unseen_all_five``, the optional ``extra_coef`` field), same estimator fast
path and per-frame cost, so the daemon runs such a model unchanged — from the same trials, with
these changes, each off by default (``glovectl fit --borrow/--loss/--unseen-median/
--unseen-all-five/--guard/--dip-on-estimate/--hold``, or ``--improved`` for the choice made by
:mod:`gloved.modelling.select`):

- **borrow**: each pattern's curves (eq 2-3, eq 8 and the DIP cubic) are fitted on its own samples
  plus, at a small total weight, the other patterns' samples. The paper fits each pattern's
  cubic on that pattern's sensor range only, but eq 7 mixes every pattern's angles at every frame;
  when the ratios are not sharp (real recordings) a cubic extrapolated far outside its
  range leaks into every estimate.
- **loss "l1"**: least absolute deviations (IRLS) instead of least squares; real CyberGlove data
  have heavy tails (MCP −85° to 142°, West & Hogan README) and the reported figure is an
  absolute error.
- **unseen_median**: thumb CMC is seen by no sensor of any supported glove; its curve becomes the
  constant median.
- **unseen_all_five**: thumb CMC instead becomes one ridge-regularised additive cubic of *all
  five* sensors (``Σ_f a_f x_f + b_f x_f² + c_f x_f³``), fitted on every sample of every trial
  (the hold included, each trial weighing the same) and shared by every pattern; stored in the
  model's optional ``extra_coef`` rows, which the estimator folds into its matrix, so a frame
  costs the same. The issue's "using all five sensors for every joint", applied to the unseen
  joint, which the other fingers' bend can predict better than a constant (for the seen joints a
  regression on all five sensors did not beat the finger's own cubic on held-out people).
- **guard**: every cubic is refitted with "guard" points spread over the glove's whole raw
  range, valued at the first fit clamped to its data's range: the clamp of each pattern's cubic
  input to its fitted range, folded into the coefficients (a per-frame clamp would cost time).
- **dip_on_estimate**: the DIP cubic is fitted on the PIP the estimator will *estimate*, not the
  true PIP (E[DIP | estimated PIP]); this also serves the thumb IP, which is no function of the
  thumb MCP.

After the refit, two more (``--cross-five``, ``--constant``; :func:`cross_five`,
:func:`constant_joints`):

- **cross_five**: each MCP and DIP slot (thumb CMC and IP) gets one additive cubic of all five
  sensors fitted on the pattern model's residual (``extra_coef``), what the other fingers' bend
  says of a joint its own sensor sees mixed or not at all.
- **constant**: named joints held at their training mean, for a joint whose relation to the
  sensors does not carry over to new people.

The likelihood side (mu, Sigma, Box's M, eq 19) is untouched.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from gloved.estimator import Model, Trial, time_normalise, trim_to_most_closed

from .evaluate import FloatArray

_GUARD_POINTS = 64  # guard abscissae over the glove's raw range (guarded_cubic_fit)
_DELTA = 0.5  # degrees: residuals below this weigh as if they were δ (IRLS floor)


def solve(
    X: FloatArray, y: FloatArray, w: FloatArray, loss: str = "l2", iterations: int = 30
) -> FloatArray:
    """Weighted regression ``argmin_b Σ w |y − X b|^q`` (q = 2 for "l2", 1 for "l1" by IRLS);
    X (n, m), y (n,), w (n,) -> b (m,)."""
    sw = np.sqrt(w)
    b: FloatArray = np.asarray(np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0],
                               dtype=np.float64)  # fmt: skip
    if loss == "l2":
        return b
    for _ in range(iterations):
        v = w / np.maximum(np.abs(y - X @ b), _DELTA)
        sv = np.sqrt(v)
        b_new: FloatArray = np.asarray(np.linalg.lstsq(X * sv[:, None], y * sv, rcond=None)[0],
                                       dtype=np.float64)  # fmt: skip
        if np.allclose(b_new, b, rtol=1e-7, atol=1e-9):
            return b_new
        b = b_new
    return b


def cubic_fit(x: FloatArray, y: FloatArray, w: FloatArray, loss: str = "l2") -> FloatArray:
    """(E, F, G, H) of the weighted cubic y ≈ E x³ + F x² + G x + H, in raw units of x."""
    xm, xs = float(np.average(x, weights=w)), float(x.std())
    if not xs > 0:
        return np.array([0.0, 0.0, 0.0, float(np.median(y))])
    z = (x - xm) / xs
    a = solve(np.vander(z, 4, increasing=True), y, w, loss)
    poly = np.polynomial.Polynomial(a)(np.polynomial.Polynomial([-xm / xs, 1.0 / xs]))
    c = np.zeros(4)
    c[: len(poly.coef)] = poly.coef
    return c[::-1].copy()


def linear_fit(S: FloatArray, y: FloatArray, w: FloatArray, loss: str = "l2"
               ) -> tuple[FloatArray, float]:  # fmt: skip
    """Eq 8, weighted: y ≈ Σ_f C_f S_f + I; S (n, 5) -> (C (5,), I)."""
    m = S.mean(axis=0)
    s = np.where(S.std(axis=0) > 0, S.std(axis=0), 1.0)
    beta = solve(np.column_stack([(S - m) / s, np.ones(S.shape[0])]), y, w, loss)
    C = beta[:5] / s
    return C, float(beta[5] - C @ m)


def guarded_cubic_fit(x: FloatArray, y: FloatArray, w: FloatArray, loss: str,
                      grid: FloatArray, guard: float) -> FloatArray:  # fmt: skip
    """:func:`cubic_fit`, then, with ``guard`` > 0, refitted with extra "guard" points: the
    abscissae ``grid`` (m,) (e.g. the glove's whole raw range), each valued at the first fit
    *clamped* to the samples' range [min x, max x] and weighing ``guard / m`` of the samples'
    total weight. A cubic extrapolated beyond its samples explodes (a person whose sensor reads
    beyond every training person's range gets a wild angle); the guarded one stays near the value
    at the edge of its data, the clamp the estimator cannot afford per frame, at no cost."""
    c0 = cubic_fit(x, y, w, loss)
    if guard <= 0:
        return c0
    y_grid = np.polyval(c0, np.clip(grid, float(x.min()), float(x.max())))
    w_grid = np.full(len(grid), guard * float(w.sum()) / len(grid))
    return cubic_fit(
        np.concatenate([x, grid]), np.concatenate([y, y_grid]), np.concatenate([w, w_grid]), loss
    )


def additive_cubic_fit(S: FloatArray, y: FloatArray, w: FloatArray, ridge: float
                       ) -> tuple[FloatArray, float]:  # fmt: skip
    """Weighted ridge regression ``y ≈ I + Σ_f (a_f x_f + b_f x_f² + c_f x_f³)``.

    S (n, 5) raw readings, y (n,), w (n,) -> (coef (5, 3) as (a, b, c) per sensor in raw units,
    intercept I). The penalty ``ridge · Σ w · ‖β‖²`` acts on the coefficients of the standardised
    powers ``z_f^k`` (z = (x − mean) / sd), so ``ridge`` is unit-free; the intercept is free."""
    m = np.average(S, axis=0, weights=w)
    sd = np.where(S.std(axis=0) > 0, S.std(axis=0), 1.0)
    Z = (S - m) / sd
    X = np.column_stack([np.ones(len(Z)), *(Z[:, f] ** k for f in range(5) for k in (1, 2, 3))])
    R = ridge * float(w.sum()) * np.eye(X.shape[1])
    R[0, 0] = 0.0
    beta = np.linalg.solve((X * w[:, None]).T @ X + R, (X * w[:, None]).T @ y)
    coef = np.zeros((5, 3))
    intercept = float(beta[0])
    for f in range(5):
        # Σ_k β_fk ((x − m)/sd)^k as a polynomial in x
        poly = np.polynomial.Polynomial([0.0, *beta[1 + 3 * f : 4 + 3 * f]])(
            np.polynomial.Polynomial([-m[f] / sd[f], 1.0 / sd[f]])
        )
        c = np.zeros(4)
        c[: len(poly.coef)] = poly.coef
        intercept += float(c[0])
        coef[f] = c[1:]
    return coef, intercept


def _whole_trials(trials: Sequence[Trial]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(S (m, 5), A (m, 15), w (m,)): every sample of every trial, each trial weighing 1."""
    S = np.concatenate([np.asarray(tr.sensors) for tr in trials])
    A = np.concatenate([np.asarray(tr.angles) for tr in trials])
    w = np.concatenate([np.full(len(tr.sensors), 1.0 / len(tr.sensors)) for tr in trials])
    return S, A, w / w.mean()


def _samples(trials: Sequence[Trial], N: int, trim: str, hold: float = 0.0
             ) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """(S (m, 5), A (m, 15), w (m,)) of a pattern's trials: each closing part time-normalised to
    N points (weight 1 each), plus, with ``hold`` > 0, the rest of the trial after its
    most-closed sample, also as N points, at weight ``hold`` each; trim "none": raw samples."""
    if trim != "most-closed":
        S = np.concatenate([np.asarray(tr.sensors) for tr in trials])
        A = np.concatenate([np.asarray(tr.angles) for tr in trials])
        return S, A, np.ones(len(S))
    parts = []
    for tr in trials:
        closing = trim_to_most_closed(tr)
        parts.append((*time_normalise(closing, N), np.ones(N)))
        end = closing.sensors.shape[0] - 1
        if hold > 0 and tr.sensors.shape[0] - end >= 2:
            rest = Trial(
                tr.pattern,
                tr.sensors[end:],
                tr.angles[end:],
                tr.person,
                tr.hand_size_cm,
                None if tr.t is None else tr.t[end:],
                tr.name,
            )
            parts.append((*time_normalise(rest, N), np.full(N, hold)))
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            np.concatenate([p[2] for p in parts]))  # fmt: skip


def _hold_mp(mp: FloatArray | None, C: FloatArray | None, intercept: FloatArray | None,
             where: tuple[Any, Any, Any], value: float) -> None:  # fmt: skip
    """Make the MP slot (each finger's MCP, the thumb's CMC) at ``where`` (person, pattern,
    finger; indices or slices) the constant ``value``, in whichever form the model has: the
    two-joint mode's cubic ``mp_coef`` or the PIP-only mode's regression ``mp_reg_C`` and
    ``mp_reg_I``."""
    if mp is not None:
        mp[where] = [0.0, 0.0, 0.0, value]
    if C is not None and intercept is not None:
        C[where] = 0.0
        intercept[where] = value


def refit(
    model: Model,
    trials: Sequence[Trial],
    *,
    trim: str = "most-closed",
    loss: str = "l2",
    borrow: float = 0.0,
    unseen_median: bool = False,
    dip_on_estimate: bool = False,
    hold: float = 0.0,
    unseen_all_five: float = 0.0,
    guard: float = 0.0,
) -> Model:
    """``model`` with its angle relations refitted on the same trials it was fitted on.

    loss: "l2" (the paper's least squares) or "l1" (least absolute deviations).
    borrow: weight (relative to the pattern's own samples, which weigh 1 in total) of the same
    person's samples of the *other* patterns in each pattern's fit. A pattern's cubic is fitted
    on its own sensor range only, and eq 7 mixes every pattern's angles at every frame, so a
    cubic evaluated outside its range (extrapolated) leaks into every estimate; borrowing a
    little of the other patterns' samples pins each curve to the pooled relation outside its own
    range while its own samples still rule inside it. 0 = the paper.
    unseen_median: thumb CMC (the thumb's "MP" in the paper's numbering) is covered by no
    sensor of any supported glove; its curve becomes the constant median of the
    pattern's samples (whole trials, the hold included), the estimate that minimises the
    absolute error of an unseen angle.
    dip_on_estimate: fit the DIP cubic on the PIP angle the pattern's own PIP curve *estimates*
    from the sensor (what the estimator will feed it) instead of the true PIP, i.e.
    E[DIP | estimated PIP]; this also serves the thumb, whose IP is not a function of its MCP.
    unseen_all_five: ridge (> 0 turns it on) of thumb CMC as an additive cubic of all five
    sensors, shared by every pattern (``extra_coef``); overrides ``unseen_median`` for the CMC.
    guard: weight (relative to the samples) of clamped guard points over the glove's whole raw
    range in every cubic (:func:`guarded_cubic_fit`): extrapolated curves stay near their edge
    values. 0 = the paper.
    hold: weight per sample point of each trial's static hold (after its most-closed sample,
    time-normalised to N points like the closing part) in the curves; the paper fits the closing
    part only, but a glove spends most of its time holding a grasp. 0 = the paper.
    trials: the estimator ``Trial`` s given to ``fit_model``; people are matched by
    ``person_ids`` (all trials belong to the one pooled person when the model has one).
    """
    N = model.n_points
    pip = model.pip_coef.copy()
    mp = None if model.mp_coef is None else model.mp_coef.copy()
    C = None if model.mp_reg_C is None else model.mp_reg_C.copy()
    intercept = None if model.mp_reg_I is None else model.mp_reg_I.copy()
    dip = None if model.dip_coef is None else model.dip_coef.copy()
    extra = None
    if unseen_all_five > 0:
        extra = np.zeros((model.n_persons, model.n_patterns, 15, 5, 3))
    for k, pid in enumerate(model.person_ids):
        mine = list(trials) if model.n_persons == 1 else [tr for tr in trials if tr.person == pid]
        data = {p: _samples([tr for tr in mine if tr.pattern == p], N, trim, hold)
                for p in model.pattern_names}  # fmt: skip
        for p, pname in enumerate(model.pattern_names):
            own_S, own_A, own_w = data[pname]
            parts = [(own_S, own_A, own_w / own_w.sum())]
            others = [data[q] for q in model.pattern_names if q != pname]
            if borrow > 0 and others:
                w_other = sum(float(w.sum()) for _, _, w in others)
                parts += [(s, a, borrow * w / w_other) for s, a, w in others]
            S = np.concatenate([x for x, _, _ in parts])
            A = np.concatenate([x for _, x, _ in parts])
            w = np.concatenate([x for _, _, x in parts])
            w = w / w.mean()
            grid = np.linspace(model.raw_min, model.raw_max, _GUARD_POINTS)
            for i in range(5):
                pip[k, p, i] = guarded_cubic_fit(S[:, i], A[:, 3 * i + 1], w, loss, grid, guard)
                if mp is not None:
                    mp[k, p, i] = guarded_cubic_fit(S[:, i], A[:, 3 * i], w, loss, grid, guard)
                if C is not None and intercept is not None:
                    C[k, p, i], intercept[k, p, i] = linear_fit(S, A[:, 3 * i], w, loss)
                if dip is not None:
                    x = np.polyval(pip[k, p, i], S[:, i]) if dip_on_estimate else A[:, 3 * i + 1]
                    dip[k, p, i] = guarded_cubic_fit(
                        x, A[:, 3 * i + 2], w, loss, np.polyval(pip[k, p, i], grid), guard
                    )
            if unseen_median:
                whole = np.concatenate([np.asarray(tr.angles)[:, 0] for tr in mine
                                        if tr.pattern == pname])  # fmt: skip
                _hold_mp(mp, C, intercept, (k, p, 0), float(np.median(whole)))
        if extra is not None:
            S_all, A_all, w_all = _whole_trials(mine)
            grid_all = np.linspace(model.raw_min, model.raw_max, _GUARD_POINTS)
            coef, const = additive_cubic_fit(S_all, A_all[:, 0], w_all, unseen_all_five)
            coef, const = _guard_components(coef, const, S_all, w_all, grid_all)
            extra[k, :, 0] = coef
            _hold_mp(mp, C, intercept, (k, slice(None), 0), const)
    return model.replace(pip_coef=pip, mp_coef=mp, mp_reg_C=C, mp_reg_I=intercept, dip_coef=dip,
                         extra_coef=extra)  # fmt: skip


#: joints a cross-finger correction may adjust: each finger's MCP (the thumb's CMC) and DIP (the
#: thumb's IP) slots. The PIP slots (the thumb's MCP) are what each finger's own sensor measures
#: most directly, and a DIP is composed on its finger's PIP cubic, so they stay as fitted.
CROSS_JOINTS = (0, 2, 3, 5, 6, 8, 9, 11, 12, 14)
#: guard weight of the correction's components (:func:`_guard_components`)
CROSS_GUARD = 0.1


def cross_five(model: Model, trials: Sequence[Trial], ridge: float) -> Model:
    """``model`` plus a cross-finger correction: for each joint of :data:`CROSS_JOINTS`, one
    ridge-regularised additive cubic of all five sensors (:func:`additive_cubic_fit`) fitted on
    what the model gets wrong on every sample of every training trial (each trial weighing the
    same), shared by every pattern and added to ``extra_coef``; its intercept joins the joint's
    own constant. The pattern model answers "which grasp, how far closed"; the correction adds
    what the other fingers' bend says about a joint that its own sensor sees only mixed with
    its neighbour (5DT: MCP and PIP in one reading) or not at all (thumb CMC, DG5's MCP), the
    way hand synergies couple them. The per-frame cost is unchanged (the same matrix).

    With several reference people each gets its own correction, fitted on its own trials
    (matched by ``person_ids``) against its own curves (the estimator at its hand size)."""
    from gloved.estimator import Estimator  # the estimator's own forward path gives the residual

    K = model.n_persons
    extra = (np.zeros((K, model.n_patterns, 15, 5, 3)) if model.extra_coef is None
             else model.extra_coef.copy())  # fmt: skip
    mp = None if model.mp_coef is None else model.mp_coef.copy()
    intercept = None if model.mp_reg_I is None else model.mp_reg_I.copy()
    dip = None if model.dip_coef is None else model.dip_coef.copy()
    grid = np.linspace(model.raw_min, model.raw_max, _GUARD_POINTS)
    for k, pid in enumerate(model.person_ids):
        mine = list(trials) if K == 1 else [tr for tr in trials if tr.person == pid]
        if not mine:
            continue
        S, A, w = _whole_trials(mine)
        size = None if K == 1 else float(model.hand_size_cm[k])
        residual = A - Estimator.from_model(model, hand_size_cm=size).estimate_batch(S).angles
        for j in CROSS_JOINTS:
            finger, part = divmod(j, 3)
            if part == 2 and dip is None:
                continue  # eq 1's DIP = 2/3 PIP has no constant of its own for the intercept
            coef, const = additive_cubic_fit(S, residual[:, j], w, ridge)
            coef, const = _guard_components(coef, const, S, w, grid)
            extra[k, :, j] += coef
            if part == 2:
                assert dip is not None
                dip[k, :, finger, 3] += const
            elif mp is not None:
                mp[k, :, finger, 3] += const
            else:
                assert intercept is not None
                intercept[k, :, finger] += const
    return model.replace(extra_coef=extra, mp_coef=mp, mp_reg_I=intercept, dip_coef=dip)


def _guard_components(coef: FloatArray, const: float, S: FloatArray, w: FloatArray,
                      grid: FloatArray) -> tuple[FloatArray, float]:  # fmt: skip
    """An additive cubic's components (coef (5, 3), as :func:`additive_cubic_fit` returns them;
    the cross-finger correction's and thumb CMC from all five sensors)
    each refitted with guard points over the glove's raw range valued at the component clamped
    to its data's range (:func:`guarded_cubic_fit`, weight :data:`CROSS_GUARD`): a sensor that
    reads beyond every training reading (another glove, a badly held ritual) moves the
    correction no further than the edge of what it was fitted on, instead of a cubic running
    away (seen: hundreds of degrees at the thumb sensor's full scale)."""
    out = np.zeros_like(coef)
    for f in range(coef.shape[0]):
        x = S[:, f]
        poly = [*coef[f, ::-1], 0.0]  # highest power first, no constant
        c = guarded_cubic_fit(x, np.polyval(poly, x), w, "l2", grid, CROSS_GUARD)
        out[f] = c[2::-1]  # (a, b, c) of x, x², x³
        const += float(c[3])
    return out, const


def constant_joints(model: Model, joints: Sequence[int], values: FloatArray) -> Model:
    """``model`` with each joint of ``joints`` estimated as the constant ``values[j]`` for every
    pattern and frame (its curve's coefficients zeroed, its ``extra_coef`` rows too)."""
    mp = None if model.mp_coef is None else model.mp_coef.copy()
    C = None if model.mp_reg_C is None else model.mp_reg_C.copy()
    intercept = None if model.mp_reg_I is None else model.mp_reg_I.copy()
    pip = model.pip_coef.copy()
    dip = None if model.dip_coef is None else model.dip_coef.copy()
    extra = None if model.extra_coef is None else model.extra_coef.copy()
    for j in joints:
        finger, part = divmod(int(j), 3)
        c = float(values[j])
        if extra is not None:
            extra[:, :, j] = 0.0
        if part == 0:
            _hold_mp(mp, C, intercept, (slice(None), slice(None), finger), c)
        elif part == 1:
            pip[:, :, finger] = [0.0, 0.0, 0.0, c]
        elif dip is not None:
            dip[:, :, finger] = [0.0, 0.0, 0.0, c]
        else:
            raise ValueError(f"joint {j}: eq 1's DIP (2/3 PIP) cannot be made constant alone")
    return model.replace(mp_coef=mp, mp_reg_C=C, mp_reg_I=intercept, pip_coef=pip,
                         dip_coef=dip, extra_coef=extra)  # fmt: skip
