"""The compiled per-frame path (estimator/_kernel.pyx) against the numpy closures it replaces.

Both are built from the same estimator's matrices; every option that changes the frame path
(likelihood, point aggregate, DIP mode, gain, smoothing, confidence scale) is run through both
on the same frames, and every figure must agree to 1e-9 (the two sum in different orders).
Bad frames must fail the same way in both, and leave the smoothing's state as it was.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gloved.estimator import Estimator, InputError, Model, core
from gloved.estimator.estimator import PlainEstimate

MODELS = sorted((pathlib.Path(__file__).parent.parent / "gloved" / "models").glob("*.npz"))
TOL = 1e-9


def test_the_compiled_path_is_built_and_used() -> None:
    """An install that could not compile the kernel falls back silently but for a warning;
    this is where CI notices."""
    assert core.kernel is not None, "gloved.estimator._kernel is not built: reinstall with gcc"
    est = Estimator.from_model(Model.load(MODELS[0]))
    assert type(est._frame.__self__) is core.kernel.FramePath  # type: ignore[attr-defined]


def pair(
    monkeypatch: pytest.MonkeyPatch, model: Model, **options: object
) -> tuple[Estimator, Estimator]:
    """(compiled, numpy) estimators of the same model and options."""
    compiled = Estimator.from_model(model, **options)  # type: ignore[arg-type]
    monkeypatch.setenv(core.KERNEL_ENV, "numpy")
    plain = Estimator.from_model(model, **options)  # type: ignore[arg-type]
    monkeypatch.delenv(core.KERNEL_ENV)
    assert type(plain._frame).__name__ == "function"  # the closure, not the kernel's method
    return compiled, plain


def frames(model: Model, est: Estimator, n: int, seed: int) -> list[tuple[float, ...]]:
    """Frames near the model's sample points, at its range's edges and in between."""
    rng = np.random.default_rng(seed)
    mu = model.mu.reshape(-1, 5)
    near = mu[rng.integers(0, len(mu), n)] + rng.normal(0.0, 40.0, (n, 5))
    S = np.clip(near, est.raw_lo, est.raw_hi)
    S[:5] = est.raw_lo  # both edges exactly: inside the range
    S[5:10] = est.raw_hi
    S[10:20] = rng.uniform(est.raw_lo, est.raw_hi, (10, 5))  # far from every pattern
    return [tuple(s) for s in S.tolist()]


def assert_same(a: PlainEstimate, b: PlainEstimate) -> None:
    assert type(a) is type(b) is PlainEstimate
    assert len(a.angles) == len(b.angles) == 15
    assert len(a.ratios) == len(b.ratios)
    np.testing.assert_allclose(a.angles, b.angles, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(a.ratios, b.ratios, rtol=TOL, atol=TOL)
    assert math.isclose(a.confidence, b.confidence, rel_tol=TOL, abs_tol=TOL)
    assert math.isclose(sum(a.ratios), 1.0, rel_tol=1e-12)


OPTIONS = [
    {},
    {"likelihood": "normalised"},
    {"point_aggregate": "logmeanexp"},
    {"likelihood": "normalised", "point_aggregate": "logmeanexp"},
    {"dip_mode": "paper"},  # 26 features, no fitted DIP powers
    {"gain": [1.1, 0.9, 1.05, 0.95, 1.2], "offset": [10.0, -5.0, 0.0, 3.0, -8.0]},
    {"hand_size_cm": 20.5},
]


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(o) or "defaults")
@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_compiled_equals_numpy(
    monkeypatch: pytest.MonkeyPatch, path: pathlib.Path, options: dict[str, object]
) -> None:
    model = Model.load(path)
    compiled, plain = pair(monkeypatch, model, **options)
    for s in frames(model, compiled, 400, seed=len(options)):
        assert_same(compiled.estimate_plain(s), plain.estimate_plain(s))


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_smoothing_and_reset_agree(monkeypatch: pytest.MonkeyPatch, path: pathlib.Path) -> None:
    model = Model.load(path)
    compiled, plain = pair(monkeypatch, model, ratio_smoothing=0.7)
    rows = frames(model, compiled, 200, seed=7)
    for i, s in enumerate(rows):
        if i in (50, 51, 120):  # a new stream: the next frame's ratios are its own
            compiled.reset()
            plain.reset()
        assert_same(compiled.estimate_plain(s), plain.estimate_plain(s))
    # smoothing really carries state: the same frame after another differs from a fresh start
    compiled.reset()
    fresh = compiled.estimate_plain(rows[30])
    compiled.estimate_plain(rows[10])  # the far end of the range: other ratios
    assert compiled.estimate_plain(rows[30]).ratios != pytest.approx(fresh.ratios, abs=1e-6)


BAD_FRAMES = [
    (),
    (1.0, 2.0, 3.0, 4.0),
    (1.0, 2.0, 3.0, 4.0, 5.0, 6.0),
    None,
    "abcde",
    ("1", 2.0, 3.0, 4.0, 5.0),
    (math.nan, 2.0, 3.0, 4.0, 5.0),
    (1.0, 2.0, math.inf, 4.0, 5.0),
    (1.0, 2.0, 3.0, 4.0, -math.inf),
    (-1e9, 2.0, 3.0, 4.0, 5.0),
    (1.0, 2.0, 3.0, 4.0, 1e9),
    (10**400, 2.0, 3.0, 4.0, 5.0),
    ([1.0], 2.0, 3.0, 4.0, 5.0),
    {"a": 1, "b": 2, "c": 3, "d": 4, "e": 5},
    12345,
]


@pytest.mark.parametrize("bad", BAD_FRAMES, ids=repr)
def test_bad_frames_fail_alike_and_keep_state(monkeypatch: pytest.MonkeyPatch, bad: object) -> None:
    model = Model.load(MODELS[0])
    compiled, plain = pair(monkeypatch, model, ratio_smoothing=0.5)
    good = frames(model, compiled, 30, seed=3)
    for est in (compiled, plain):
        est.estimate_plain(good[25])
    for est in (compiled, plain):
        with pytest.raises(InputError):
            est.estimate_plain(bad)
    # the rejected frame left the smoothing state alone: both continue identically
    assert_same(compiled.estimate_plain(good[26]), plain.estimate_plain(good[26]))


def test_frames_as_lists_arrays_and_ints(monkeypatch: pytest.MonkeyPatch) -> None:
    model = Model.load(MODELS[0])
    compiled, plain = pair(monkeypatch, model)
    s = frames(model, compiled, 30, seed=4)[25]
    want = plain.estimate_plain(s)
    for form in (list(s), np.array(s), tuple(np.float64(v) for v in s)):
        assert_same(compiled.estimate_plain(form), want)
    ints = tuple(int(v) for v in s)
    assert_same(compiled.estimate_plain(ints), plain.estimate_plain(ints))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5))
def test_anywhere_in_range_agrees(unit: list[float]) -> None:
    model = Model.load(MODELS[-1])
    compiled = Estimator.from_model(model)
    plain_path = core.frame_path(
        compiled._M_ll,
        compiled._M_th,
        n_points=model.mu.shape[2],
        shift=[float(v) for v in compiled._shift],
        gain=None,
        raw_lo=float(compiled.raw_lo),
        raw_hi=float(compiled.raw_hi),
        max_points=True,
        smoothing=0.0,
        d_min_is_top=compiled._ranks_equal,
        ranks=[int(v) for v in compiled._rank_flat],
        consts=[float(v) for v in compiled._const_flat],
        confidence_scale=compiled.confidence_scale,
        reject=lambda raw: None,
        result=PlainEstimate,
        compiled=False,
    )[1]
    lo, hi = float(compiled.raw_lo), float(compiled.raw_hi)
    s = tuple(lo + u * (hi - lo) for u in unit)
    assert_same(compiled.estimate_plain(s), plain_path(s))


@pytest.mark.parametrize(
    ("ll_shape", "th_shape", "n_points"),
    [
        ((250, 20), (75, 56), 50),  # not the 21 quadratic features
        ((250, 21), (75, 30), 50),  # neither 26 nor 56 features
        ((251, 21), (75, 56), 50),  # not whole patterns
        ((250, 21), (60, 56), 50),  # angle rows for 4 patterns, likelihood rows for 5
        ((250, 21), (75, 56), 0),
        ((0, 21), (0, 56), 50),
        ((250,), (75, 56), 50),
    ],
)
def test_kernel_refuses_matrices_that_do_not_fit(
    ll_shape: tuple[int, ...], th_shape: tuple[int, ...], n_points: int
) -> None:
    assert core.kernel is not None
    n_ll = ll_shape[0]
    with pytest.raises(ValueError):
        core.kernel.FramePath(
            np.zeros(ll_shape), np.zeros(th_shape), n_points=n_points, shift=[0.0] * 5,
            gain=None, raw_lo=0.0, raw_hi=1.0, max_points=True, smoothing=0.0,
            d_min_is_top=True, ranks=[5] * n_ll, consts=[0.0] * n_ll, confidence_scale=1.0,
            reject=lambda raw: None, result=PlainEstimate, input_error=InputError,
        )  # fmt: skip


def test_an_all_zero_angle_matrix_gives_zero_angles() -> None:
    """No nonzeros at all (the compressed rows are empty): angles 0, nothing read past the end."""
    assert core.kernel is not None
    rng = np.random.default_rng(0)
    path = core.kernel.FramePath(
        rng.normal(size=(10, 21)), np.zeros((30, 26)), n_points=5, shift=[0.0] * 5, gain=None,
        raw_lo=-1.0, raw_hi=1.0, max_points=True, smoothing=0.0, d_min_is_top=False,
        ranks=[5] * 10, consts=[0.0] * 10, confidence_scale=1.0, reject=lambda raw: None,
        result=PlainEstimate, input_error=InputError,
    )  # fmt: skip
    e = path.frame((0.1, 0.2, 0.3, 0.4, 0.5))
    assert e.angles == [0.0] * 15
    assert len(e.ratios) == 2 and math.isclose(sum(e.ratios), 1.0)
