"""The refit options beyond the paper (modelling.robust) on generator data: the additive cubic of
all five sensors for thumb CMC (the model's optional ``extra_coef`` rows), and guarded cubics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gloved.estimator import Estimator, Model, fit_model
from gloved.modelling import generator as g
from gloved.modelling.fitting import MODE_OF, FitOptions, fit_recordings, to_estimator_trials
from gloved.modelling.robust import additive_cubic_fit, cubic_fit, guarded_cubic_fit, refit


def test_additive_cubic_fit_recovers_an_additive_cubic():
    rng = np.random.default_rng(1)
    S = rng.uniform(200.0, 3000.0, (400, 5))
    coef = rng.normal(0.0, 1.0, (5, 3)) * np.array([1e-2, 1e-5, 1e-9])
    y = 7.0 + sum(np.polyval([*coef[f, ::-1], 0.0], S[:, f]) for f in range(5))
    got, const = additive_cubic_fit(S, y, np.ones(len(S)), ridge=0.0)
    fitted = const + sum(np.polyval([*got[f, ::-1], 0.0], S[:, f]) for f in range(5))
    np.testing.assert_allclose(fitted, y, atol=1e-6)
    # a ridge shrinks towards the weighted mean, never away from the data
    _, c_big = additive_cubic_fit(S, y, np.ones(len(S)), ridge=1e6)
    assert c_big == pytest.approx(float(np.mean(y)), abs=0.1)


def test_guarded_cubic_stays_near_its_edge_values_outside_its_data():
    x = np.linspace(1000.0, 2000.0, 200)
    y = 1e-7 * (x - 1000.0) ** 3 + 0.05 * (x - 1500.0)  # steep cubic: explodes outside
    w = np.ones_like(x)
    grid = np.linspace(0.0, 4095.0, 64)
    np.testing.assert_array_equal(guarded_cubic_fit(x, y, w, "l2", grid, 0.0), cubic_fit(x, y, w))
    c0, c1 = cubic_fit(x, y, w), guarded_cubic_fit(x, y, w, "l2", grid, 0.1)
    far = np.array([0.0, 4095.0])
    edge = np.polyval(c0, np.clip(far, 1000.0, 2000.0))
    assert np.all(np.abs(np.polyval(c1, far) - edge) < 0.2 * np.abs(np.polyval(c0, far) - edge))
    inside = np.abs(np.polyval(c1, x) - y).mean()
    assert inside < 0.1 * np.ptp(y)  # the price inside: a few % of the curve's span


@pytest.fixture(scope="module")
def dg5_trials():
    return g.generate(
        "dg5-vhand", ["Standard", "Tripod", "Lateral Contact"], n_reps=3, rate_hz=30.0
    )


@pytest.mark.parametrize("glove", ["5dt-ultra", "dg5-vhand"])
def test_cmc_from_all_five_sensors_runs_through_the_estimators_matrix(glove, tmp_path):
    recs = [
        dataclasses.replace(tr, person="pooled", hand_size_cm=None)
        for tr in g.generate(glove, ["Standard", "Tripod"], n_reps=3, rate_hz=30.0)
    ]
    trials = to_estimator_trials(recs)
    model = fit_model(trials, glove, MODE_OF[glove], 20, raw_max=4095.0, dip_mode="fitted")
    new = refit(model, trials, unseen_all_five=0.3, dip_on_estimate=True)
    assert new.extra_coef is not None and new.extra_coef.shape == (1, 2, 15, 5, 3)
    assert np.all(new.extra_coef[:, :, 1:] == 0.0)
    path = tmp_path / "m.npz"
    new.save(path)
    loaded = Model.load(path)
    assert loaded == new
    est = Estimator.from_model(loaded)
    S = np.concatenate([tr.sensors for tr in recs])[::7]
    batch = est.estimate_batch(S)
    coef, const = new.extra_coef[0, 0, 0], (new.mp_coef[0, 0, 0, 3] if new.mp_coef is not None
                                            else new.mp_reg_I[0, 0, 0])  # fmt: skip
    cmc = const + sum(np.polyval([*coef[f, ::-1], 0.0], S[:, f]) for f in range(5))
    np.testing.assert_allclose(batch.angles[:, 0], cmc, atol=1e-6)  # the same in every pattern
    for k in range(0, len(S), 13):
        one = est.estimate(S[k])
        np.testing.assert_allclose(one.angles, batch.angles[k], atol=1e-7)
        theta = est.pattern_angles(S[k])
        np.testing.assert_allclose(one.ratios @ theta, one.angles, atol=1e-7)
    # without the option, the file has no extra_coef and the estimate is unchanged
    plain = refit(model, trials, dip_on_estimate=True)
    assert plain.extra_coef is None


def test_fit_options_carry_the_new_options(dg5_trials):
    model = fit_recordings(dg5_trials, "dg5-vhand", FitOptions.improved("dg5-vhand", guard=0.1))
    assert model.extra_coef is not None
    assert '"guard": 0.1' in model.fit_info and '"unseen_all_five": 0.3' in model.fit_info
    five = fit_recordings(dg5_trials, "dg5-vhand", FitOptions.improved())
    assert five.extra_coef is None


def test_greedy_selection_keeps_only_what_lowers_the_loso_mean(monkeypatch):
    from gloved.modelling import select

    recs = g.generate("dg5-vhand", ["Standard", "Tripod"], n_reps=2, rate_hz=20.0)
    people = sorted({tr.person for tr in recs})
    subjects = {
        k + 1: [dataclasses.replace(tr, hand_size_cm=None) for tr in recs if tr.person == p]
        for k, p in enumerate(people)
    }  # no sizes, as real data
    monkeypatch.setattr(
        select, "CANDIDATES", (("CMC all five", {"unseen_all_five": 0.3}), ("L1", {"loss": "l1"}))
    )
    chosen, log = select.greedy(subjects, "dg5-vhand", (1, 2, 3), threshold=1e6)
    assert chosen == {} and log[-1].endswith("stop")
    chosen, log = select.greedy(subjects, "dg5-vhand", (1, 2, 3), threshold=-1e6)
    assert set(chosen) == {"unseen_all_five", "loss"}  # everything kept when any change counts


def _pooled(recs):
    return [dataclasses.replace(tr, hand_size_cm=None) for tr in recs]


def test_cross_five_lowers_the_training_residual_and_keeps_the_forward_path(dg5_trials):
    from gloved.modelling.robust import CROSS_JOINTS

    recs = [dataclasses.replace(tr, person="pooled") for tr in _pooled(dg5_trials)]
    base = fit_recordings(recs, "dg5-vhand", FitOptions.improved("dg5-vhand"))
    crossed = fit_recordings(recs, "dg5-vhand", FitOptions.improved("dg5-vhand", cross_five=3.0))
    S = np.concatenate([tr.sensors for tr in recs])
    A = np.concatenate([tr.angles for tr in recs])
    e0 = np.abs(Estimator.from_model(base).estimate_batch(S).angles - A).mean(axis=0)
    e1 = np.abs(Estimator.from_model(crossed).estimate_batch(S).angles - A).mean(axis=0)
    assert e1[list(CROSS_JOINTS)].sum() < e0[list(CROSS_JOINTS)].sum()  # what it was fitted for
    pip_slots = [j for j in range(15) if j not in CROSS_JOINTS]
    np.testing.assert_allclose(e1[pip_slots], e0[pip_slots], atol=1e-9)  # untouched
    assert '"cross_five": 3.0' in crossed.fit_info
    # one forward path: the per-frame estimate equals the batch one
    est = Estimator.from_model(crossed)
    batch = est.estimate_batch(S[::17])
    for k in range(0, len(batch.angles), 5):
        np.testing.assert_allclose(est.estimate(S[::17][k]).angles, batch.angles[k], atol=1e-7)


def test_cross_five_corrects_each_reference_person_on_its_own_trials(dg5_trials):
    from gloved.modelling.robust import cross_five

    model = fit_recordings(dg5_trials, "dg5-vhand", FitOptions.paper())  # 3 sized people
    assert model.n_persons > 1
    crossed = cross_five(model, to_estimator_trials(dg5_trials), 3.0)
    assert crossed.extra_coef is not None and crossed.extra_coef.shape[0] == model.n_persons
    for k, pid in enumerate(model.person_ids):
        mine = [tr for tr in dg5_trials if tr.person == pid]
        S = np.concatenate([tr.sensors for tr in mine])
        A = np.concatenate([tr.angles for tr in mine])
        h = float(model.hand_size_cm[k])
        e0 = np.abs(Estimator.from_model(model, hand_size_cm=h).estimate_batch(S).angles - A)
        e1 = np.abs(Estimator.from_model(crossed, hand_size_cm=h).estimate_batch(S).angles - A)
        assert e1[:, [0, 3, 6, 9, 12]].mean() < e0[:, [0, 3, 6, 9, 12]].mean(), pid


def test_constant_joints_hold_the_training_mean_and_refuse_an_unknown_name(dg5_trials):
    recs = _pooled(dg5_trials)
    options = FitOptions.improved("dg5-vhand", constant=("thumb_ip",))
    model = fit_recordings(recs, "dg5-vhand", options)
    assert '"constant": ["thumb_ip"]' in model.fit_info
    S = np.concatenate([tr.sensors for tr in recs])
    mean = np.concatenate([tr.angles for tr in recs]).mean(axis=0)
    got = Estimator.from_model(model).estimate_batch(S).angles
    np.testing.assert_allclose(got[:, 2], mean[2], atol=1e-6)  # the training mean, every frame
    assert np.ptp(got[:, 1]) > 5.0 and np.ptp(got[:, 4]) > 10.0  # the sensed joints still move
    none = fit_recordings(recs, "dg5-vhand", FitOptions.improved("dg5-vhand", constant=()))
    assert np.ptp(Estimator.from_model(none).estimate_batch(S).angles[:, 2]) > 1.0
    with pytest.raises(ValueError, match=r"unknown joint thumb_dip.*thumb_cmc"):
        fit_recordings(recs, "dg5-vhand", FitOptions.improved("dg5-vhand", constant=("thumb_dip",)))
