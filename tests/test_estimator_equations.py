"""Each of the seed paper's per-frame equations on small cases computed by hand."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st

from gloved.estimator import JOINT_NAMES, Estimator, InputError, core
from gloved.estimator.synthetic import make_model

I5 = np.eye(5)


def const_cubic(value: float) -> np.ndarray:
    """(E, F, G, H) of the constant ``value``."""
    return np.array([0.0, 0.0, 0.0, value])


def two_pattern_model(**options):
    """Pattern p0 at 0 (angles: MP 5, PIP 10), p1 at (2,0,0,0,0) (MP 20, PIP 40); Sigma = I."""
    mu = np.zeros((2, 1, 5))
    mu[1, 0, 0] = 2.0
    sigma = np.broadcast_to(I5, (2, 1, 5, 5)).copy()
    pip = np.zeros((2, 5, 4))
    pip[0, :] = const_cubic(10.0)
    pip[1, :] = const_cubic(40.0)
    mp = np.zeros((2, 5, 4))
    mp[0, :] = const_cubic(5.0)
    mp[1, :] = const_cubic(20.0)
    return make_model(mu, sigma, pip, mp_coef=mp, raw_min=-100.0, raw_max=100.0, **options)


def test_eq4_mahalanobis_and_likelihood_by_hand():
    # mu = 0, Sigma = diag(1, 4, 1, 1, 1), S = (1, 2, 0, 0, 0): d = 1 + 4/4 = 2, L = e^-1
    sigma = np.diag([1.0, 4.0, 1.0, 1.0, 1.0])[None, None]
    pinv, rank, _ = core.pinv_psd(sigma)
    d = core.mahalanobis(np.array([1.0, 2.0, 0, 0, 0]), np.zeros((1, 1, 5)), pinv)
    assert d[0, 0] == pytest.approx(2.0)
    assert np.exp(core.log_likelihood(d))[0, 0] == pytest.approx(math.exp(-1.0))
    assert rank[0, 0] == 5


def test_eq15_16_pseudo_inverse_of_singular_covariance():
    # by hand: Sigma = diag(4, 0, 1, 1, 1) -> Sigma+ = diag(1/4, 0, 1, 1, 1)
    sigma = np.diag([4.0, 0.0, 1.0, 1.0, 1.0])
    pinv, rank, log_pdet = core.pinv_psd(sigma)
    np.testing.assert_allclose(pinv, np.diag([0.25, 0, 1, 1, 1]), atol=1e-15)
    assert rank == 4
    assert log_pdet == pytest.approx(math.log(4.0))
    # S - mu = (2, 5, 0, 0, 0): the null-space component (5) costs nothing, d = 4/4 = 1
    d = core.mahalanobis(np.array([2.0, 5.0, 0, 0, 0]), np.zeros((1, 1, 5)), pinv[None, None])
    assert d[0, 0] == pytest.approx(1.0)
    # eq 16 with a rank factorisation Sigma = A B (A = X, B = X^T), for a random rank-3 Sigma
    rng = np.random.default_rng(3)
    X = rng.normal(size=(5, 3))
    sig = X @ X.T
    A, B = X, X.T
    eq16 = B.T @ np.linalg.inv(B @ B.T) @ np.linalg.inv(A.T @ A) @ A.T
    mine, r, _ = core.pinv_psd(sig)
    assert r == 3
    np.testing.assert_allclose(mine, eq16, atol=1e-10)
    np.testing.assert_allclose(mine, scipy.linalg.pinvh(sig), atol=1e-10)


def test_singular_covariance_end_to_end_gives_finite_estimates():
    mu = np.zeros((2, 1, 5))
    mu[1, 0, :] = 50.0
    sigma = np.zeros((2, 1, 5, 5))
    sigma[:, 0] = np.diag([4.0, 0.0, 1.0, 1.0, 0.0])  # rank 3
    model = make_model(mu, sigma, np.zeros((2, 5, 4)), raw_min=-200, raw_max=200)
    est = Estimator.from_model(model)
    assert est.rank.tolist() == [[3], [3]]
    e = est.estimate([1.0, 30.0, 0.0, 0.0, -70.0])
    assert np.all(np.isfinite(e.ratios)) and e.ratios.sum() == pytest.approx(1.0)
    assert e.ratios[0] > 0.999  # only sensors 0, 2, 3 count, and those are at p0


def test_eq5_max_over_sample_points():
    ll = np.array([[-3.0, -1.0, -7.0], [-0.5, -9.0, -2.0]])
    np.testing.assert_array_equal(core.pattern_log_likelihood(ll, "max"), [-1.0, -0.5])
    soft = core.pattern_log_likelihood(ll, "logmeanexp")
    np.testing.assert_allclose(soft, np.log(np.exp(ll).mean(axis=1)))


def test_eq6_ratios_and_eq7_mixed_angles_by_hand():
    model = two_pattern_model()
    est = Estimator.from_model(model)
    S = [0.5, 0.0, 0.0, 0.0, 0.0]
    # d0 = 0.25, d1 = 2.25 -> L0/L1 = e^{(2.25 - 0.25)/2} = e -> r0 = e / (1 + e)
    r0 = math.e / (1.0 + math.e)
    e = est.estimate(S)
    np.testing.assert_allclose(e.ratios, [r0, 1 - r0], rtol=1e-12)
    pip = r0 * 10 + (1 - r0) * 40
    mp = r0 * 5 + (1 - r0) * 20
    want = np.tile([mp, pip, 2.0 / 3.0 * pip], 5)  # eq 1: DIP = 2/3 PIP
    np.testing.assert_allclose(e.angles, want, rtol=1e-12)
    assert len(e.angles) == len(JOINT_NAMES)
    assert est.ratios_by_name(e) == pytest.approx({"p0": r0, "p1": 1 - r0})


def test_eq2_3_cubics_of_the_finger_sensor():
    coef = np.array([1e-6, -2e-3, 0.5, 3.0])
    x = np.array([0.0, 100.0, 1234.0])
    np.testing.assert_allclose(core.cubic(coef, x), 1e-6 * x**3 - 2e-3 * x**2 + 0.5 * x + 3.0)
    c = np.array([700.0])
    np.testing.assert_allclose(core.cubic(core.shift_cubic(coef, c), x - c), core.cubic(coef, x))
    # one pattern, finger i's PIP and MP follow its own sensor only
    pip = np.zeros((1, 5, 4))
    mp = np.zeros((1, 5, 4))
    pip[0, :] = coef
    mp[0, :] = [0.0, 1e-4, 0.1, -2.0]
    sig = np.broadcast_to(I5 * 100.0, (1, 1, 5, 5)).copy()
    model = make_model(np.full((1, 1, 5), 500.0), sig, pip, mp_coef=mp)
    S = np.array([100.0, 400.0, 900.0, 1600.0, 2500.0])
    a = Estimator.from_model(model).estimate(S).angles.reshape(5, 3)
    np.testing.assert_allclose(a[:, 1], core.cubic(coef, S), rtol=1e-9)
    np.testing.assert_allclose(a[:, 0], 1e-4 * S**2 + 0.1 * S - 2.0, rtol=1e-9)
    np.testing.assert_allclose(a[:, 2], 2.0 / 3.0 * core.cubic(coef, S), rtol=1e-9)


def test_eq8_mp_by_regression_on_all_sensors():
    C = np.arange(25, dtype=float).reshape(1, 5, 5) * 1e-3
    intercept = np.array([[1.0, 2.0, 3.0, 4.0, 5.0]])
    sig = np.broadcast_to(I5 * 100.0, (1, 1, 5, 5)).copy()
    model = make_model(
        np.full((1, 1, 5), 500.0),
        sig,
        np.zeros((1, 5, 4)),
        mode="pip-only",
        mp_reg_C=C,
        mp_reg_I=intercept,
        glove_type="dg5-vhand",
        raw_max=1000.0,
    )
    S = np.array([100.0, 200.0, 300.0, 400.0, 500.0])
    a = Estimator.from_model(model).estimate(S).angles
    np.testing.assert_allclose(a[0::3], C[0] @ S + intercept[0], rtol=1e-12)


def test_far_from_every_pattern_gives_finite_ratios():
    mu = np.zeros((3, 2, 5))
    mu[1] += 10.0
    mu[2] += 20.0
    sigma = np.broadcast_to(I5 * 1e-2, (3, 2, 5, 5)).copy()
    model = make_model(mu, sigma, np.zeros((3, 5, 4)))
    est = Estimator.from_model(model)
    S = np.full(5, 4000.0)
    with np.errstate(all="ignore"):  # the paper's linear form: every L_p underflows to 0
        L = np.exp(core.log_likelihood(core.mahalanobis(S, est.params.mu, est.sigma_pinv)))
        naive = L.max(axis=1) / L.max(axis=1).sum()
    assert np.all(np.isnan(naive))
    e = est.estimate(S)
    assert np.all(np.isfinite(e.ratios)) and e.ratios.sum() == pytest.approx(1.0)
    assert e.ratios[2] == pytest.approx(1.0)  # the least far pattern
    assert e.confidence == 0.0
    b = est.estimate_batch(np.array([S, np.zeros(5)]))
    assert np.all(np.isfinite(b.ratios)) and np.allclose(b.ratios.sum(axis=1), 1.0)


def test_confidence_is_chi2_survival_of_best_distance():
    model = two_pattern_model()
    est = Estimator.from_model(model)
    e = est.estimate([0.0, 1.0, 1.0, 0.0, 0.0])  # d to p0 = 2
    assert e.confidence == pytest.approx(scipy.stats.chi2.sf(2.0, 5))
    assert est.estimate([0.0] * 5).confidence == pytest.approx(1.0)
    for k, x in itertools.product(range(1, 8), [0.01, 0.7, 4.35, 20.5, 150.0]):
        assert core.chi2_sf(x, k) == pytest.approx(scipy.stats.chi2.sf(x, k), rel=1e-10, abs=1e-300)


@pytest.mark.parametrize("k", range(1, 9))
def test_the_unrolled_confidence_is_the_chi2_survival(k: int) -> None:
    sf = core.chi2_sf_of(k)
    for x in (-3.0, 0.0, 1e-12, 0.01, 0.7, 4.35, 20.5, 150.0, 1e4):
        want = 1.0 if x <= 0 else scipy.stats.chi2.sf(x, k)
        assert sf(x) == pytest.approx(want, rel=1e-10, abs=1e-300), (k, x)


def test_normalised_likelihood_adds_the_gaussian_normaliser():
    # two patterns at the same place, one broad: the paper's eq 4 prefers the broad one,
    # a true density prefers the narrow one near the mean
    mu = np.zeros((2, 1, 5))
    sigma = np.stack([I5, I5 * 100.0])[:, None]
    model = make_model(mu, sigma, np.zeros((2, 5, 4)), raw_min=-100, raw_max=100)
    S = [0.5, 0.0, 0.0, 0.0, 0.0]
    paper = Estimator.from_model(model).estimate(S)
    normal = Estimator.from_model(model, likelihood="normalised").estimate(S)
    assert paper.ratios[1] > paper.ratios[0]
    assert normal.ratios[0] > normal.ratios[1]
    # by hand: log L = -d/2 - (log det + 5 log 2pi)/2
    l0 = -0.125 - 0.5 * (0.0 + 5 * math.log(2 * math.pi))
    l1 = -0.00125 - 0.5 * (5 * math.log(100.0) + 5 * math.log(2 * math.pi))
    r0 = 1.0 / (1.0 + math.exp(l1 - l0))
    assert normal.ratios[0] == pytest.approx(r0, rel=1e-12)
    # confidence: the distance to the most likely point (here the narrow pattern, d = 0.25)
    assert normal.confidence == pytest.approx(scipy.stats.chi2.sf(0.25, 5))
    assert paper.confidence == pytest.approx(scipy.stats.chi2.sf(0.0025, 5))


def _reference(est: Estimator, S: np.ndarray):
    """The equations composed from the reference functions of core (no precomputed matrix)."""
    p = est.params
    x = S - est.offset
    d = core.mahalanobis(x, p.mu, est.sigma_pinv)
    ll = core.log_likelihood(d, est.likelihood, est.rank, est.log_pdet)
    r = core.ratios_from_log(core.pattern_log_likelihood(ll, est.point_aggregate))
    theta = np.zeros((*S.shape[:-1], est.P, 15))
    theta[..., 1::3] = core.cubic(p.pip_coef, x[..., None, :])
    if est.model.mode == "two-joint":
        theta[..., 0::3] = core.cubic(p.mp_coef, x[..., None, :])
    else:
        theta[..., 0::3] = np.einsum("pif,...f->...pi", p.mp_reg_C, x) + p.mp_reg_I
    if est.dip_mode == "fitted":
        theta[..., 2::3] = core.cubic(p.dip_coef, theta[..., 1::3])
    else:
        theta[..., 2::3] = 2.0 / 3.0 * theta[..., 1::3]
    return core.mix_angles(r, theta), r


@pytest.mark.parametrize("mode", ["two-joint", "pip-only"])
@pytest.mark.parametrize(
    "dip_mode,likelihood,agg",
    [
        ("paper", "paper", "max"),
        ("fitted", "normalised", "logmeanexp"),
        ("fitted", "paper", "max"),
        ("paper", "normalised", "max"),
    ],
)
def test_fast_path_equals_reference_equations(mode, dip_mode, likelihood, agg):
    from gloved.estimator import fit_model
    from gloved.estimator.synthetic import make_truth, synthetic_trials

    truth = make_truth(3, seed=5)
    trials = synthetic_trials(truth, mode, reps=6, dip="cubic", noise=5.0)
    model = fit_model(trials, "5dt-ultra", mode, n_points=20)
    offset = np.array([10.0, -5.0, 3.0, 0.0, 7.0])
    est = Estimator.from_model(
        model, offset=offset, dip_mode=dip_mode, likelihood=likelihood, point_aggregate=agg
    )
    rng = np.random.default_rng(0)
    S = rng.uniform(800, 3200, (64, 5))
    want_angles, want_r = _reference(est, S)
    batch = est.estimate_batch(S)
    np.testing.assert_allclose(batch.ratios, want_r, atol=1e-9)
    np.testing.assert_allclose(batch.angles, want_angles, atol=1e-7)
    for i in range(0, 64, 9):
        one = est.estimate(S[i])
        np.testing.assert_allclose(one.ratios, want_r[i], atol=1e-9)
        np.testing.assert_allclose(one.angles, want_angles[i], atol=1e-7)
        assert one.confidence == pytest.approx(batch.confidence[i], abs=1e-9)
        assert 0.0 <= one.confidence <= 1.0
        plain = est.estimate_plain(tuple(float(v) for v in S[i]))  # the daemon's path
        assert type(plain.angles) is list and type(plain.ratios) is list
        np.testing.assert_allclose(plain.ratios, want_r[i], atol=1e-9)
        np.testing.assert_allclose(plain.angles, want_angles[i], atol=1e-7)
        assert plain.confidence == pytest.approx(one.confidence, abs=1e-12)


@pytest.mark.parametrize(
    "bad",
    [
        [np.nan, 1, 1, 1, 1],
        [1, 1, np.inf, 1, 1],
        [1, 2, 3, 4],
        [1, 2, 3, 4, 5, 6],
        [1, 1, 1, 1, 99999.0],
        [-5000.0, 1, 1, 1, 1],
        "abcde",
        3.0,
        [[1, 2, 3, 4, 5]],
    ],
)
def test_bad_frames_raise_input_error(bad):
    est = Estimator.from_model(two_pattern_model())
    with pytest.raises(InputError):
        est.estimate(bad)
    with pytest.raises(InputError):
        est.estimate_plain(bad)


def test_bad_batches_raise_input_error_naming_the_row():
    est = Estimator.from_model(two_pattern_model())
    S = np.zeros((4, 5))
    S[2, 3] = np.nan
    with pytest.raises(InputError, match=r"row 2.*NaN"):
        est.estimate_batch(S)
    with pytest.raises(InputError, match=r"\(n, 5\)"):
        est.estimate_batch(np.zeros((3, 4)))
    assert est.estimate_batch(np.zeros((0, 5))).angles.shape == (0, 15)


def test_input_margin_accepts_slightly_out_of_range():
    est = Estimator.from_model(two_pattern_model())  # range -100..100, margin 5 % = 10
    est.estimate([105.0, 0, 0, 0, 0])
    with pytest.raises(InputError, match="outside"):
        est.estimate([111.0, 0, 0, 0, 0])


def _fitted_estimators():
    from gloved.estimator import fit_model
    from gloved.estimator.synthetic import make_truth, synthetic_trials

    truth = make_truth(4, seed=7)
    trials = synthetic_trials(
        truth,
        "two-joint",
        reps=5,
        n_samples=30,
        dip="cubic",
        noise=2.0,
        persons=(("a", 17.0), ("b", 19.0)),
    )
    model = fit_model(trials, "5dt-ultra", "two-joint", n_points=20)
    return [
        Estimator.from_model(model, hand_size_cm=18.2),
        Estimator.from_model(model, hand_size_cm=25.0, dip_mode="fitted", likelihood="normalised"),
    ]


_ESTIMATORS: list[Estimator] = []


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(min_value=-204.0, max_value=4299.0), min_size=5, max_size=5))
def test_any_in_range_frame_gives_a_finite_hand(raw):
    if not _ESTIMATORS:
        _ESTIMATORS.extend(_fitted_estimators())
    for est in _ESTIMATORS:
        e = est.estimate(raw)
        assert np.all(np.isfinite(e.angles)) and np.all(np.isfinite(e.ratios))
        assert e.ratios.sum() == pytest.approx(1.0) and np.all(e.ratios >= 0)
        assert 0.0 <= e.confidence <= 1.0
        b = est.estimate_batch(np.array([raw]))
        np.testing.assert_allclose(b.angles[0], e.angles, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(b.ratios[0], e.ratios, atol=1e-9)
        plain = est.estimate_plain(raw)
        np.testing.assert_allclose(plain.angles, e.angles, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(plain.ratios, e.ratios, atol=1e-9)


def test_extra_coef_adds_its_cubic_of_all_five_sensors_in_both_paths():
    # model.extra_coef (K, P, 15, 5, 3): theta_pj += sum_f a x_f + b x_f^2 + c x_f^3 with
    # x = raw - offset; the ratios do not change, so eq 7 mixes the added terms with them
    rng = np.random.default_rng(5)
    P = 2
    mu = rng.uniform(400.0, 600.0, (P, 3, 5))
    sigma = np.broadcast_to(I5 * 400.0, (P, 3, 5, 5)).copy()
    model = make_model(mu, sigma, rng.normal(0.0, 1e-3, (P, 5, 4)))
    extra = np.zeros((1, P, 15, 5, 3))
    extra[0, :, 0] = rng.normal(0.0, 1.0, (P, 5, 3)) * [1e-2, 1e-5, 1e-8]  # thumb CMC rows
    extra[0, :, 7] = rng.normal(0.0, 1.0, (P, 5, 3)) * [1e-2, 1e-5, 1e-8]  # middle PIP rows
    offset = np.array([5.0, -3.0, 0.0, 2.0, 1.0])
    base = Estimator.from_model(model, offset=offset)
    est = Estimator.from_model(model.replace(extra_coef=extra), offset=offset)
    S = rng.uniform(300.0, 700.0, (20, 5))
    x = S - offset
    powers = np.stack([x, x**2, x**3], axis=-1)  # (n, 5, 3)
    added = np.einsum("pjfk,nfk->npj", extra[0], powers)  # (n, P, 15)
    b0, b1 = base.estimate_batch(S), est.estimate_batch(S)
    np.testing.assert_allclose(b1.ratios, b0.ratios, rtol=1e-12)
    want = b0.angles + np.einsum("np,npj->nj", b0.ratios, added)
    np.testing.assert_allclose(b1.angles, want, rtol=1e-9, atol=1e-7)
    for k in range(3):
        np.testing.assert_allclose(est.estimate(tuple(S[k])).angles, want[k], rtol=1e-9, atol=1e-7)
        np.testing.assert_allclose(
            est.estimate_plain(tuple(S[k])).angles, want[k], rtol=1e-9, atol=1e-7
        )
    assert np.abs(want - b0.angles)[:, [0, 7]].min() > 0  # the case is not vacuous
