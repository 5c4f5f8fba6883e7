"""The measured comparison on real motion (West & Hogan, through the sensor models), and the
refit's consistency with the estimator's own fit."""

from __future__ import annotations

import numpy as np
import pytest

from gloved.estimator import fit_model
from gloved.modelling import compare
from gloved.modelling import generator as g
from gloved.modelling.fitting import MODE_OF, to_estimator_trials
from gloved.modelling.robust import refit


@pytest.mark.parametrize("glove", ["5dt-ultra", "dg5-vhand"])
def test_refit_with_no_options_is_the_papers_least_squares(glove):
    trials = to_estimator_trials(g.generate(glove, ["Standard", "Tripod"], n_reps=3, rate_hz=30.0))
    model = fit_model(trials, glove, MODE_OF[glove], 20, raw_max=4095.0)
    same = refit(model, trials)
    for name in ("pip_coef", "mp_coef", "mp_reg_C", "mp_reg_I", "dip_coef"):
        a, b = getattr(model, name), getattr(same, name)
        if a is not None:
            np.testing.assert_allclose(b, a, rtol=1e-6, atol=1e-6, err_msg=name)
    median = refit(model, trials, unseen_median=True)
    if median.mp_coef is not None:
        assert np.all(median.mp_coef[:, :, 0, :3] == 0.0)
    else:
        assert np.all(median.mp_reg_C[:, :, 0] == 0.0)


@pytest.mark.realdata
def test_measured_bound_on_people_not_in_training(real_data_dir):
    folds = {}
    for mode in compare.MODES:
        subjects = compare.load_subjects(real_data_dir, mode)
        for test in compare.SUBJECTS:
            folds[mode, test] = compare.run_fold(subjects, mode, test)
    print("\n" + compare.summary_table(list(folds.values())))

    def mean(mode, what):
        return np.mean([getattr(folds[mode, k], what).overall for k in compare.SUBJECTS])

    # DG5 mode (--improved: + hold 1, CMC from all five sensors): train 1-3 / test 4 within the
    # paper's Table III average and well below the baseline; below the baseline in every fold
    dg5 = folds["dg5-vhand", 4]
    assert dg5.improved.overall <= compare.PAPER_TABLE_III_AVERAGE - 0.5
    assert dg5.improved.overall < dg5.baseline.overall - 2.5
    assert mean("dg5-vhand", "improved") <= compare.PAPER_TABLE_III_AVERAGE - 0.5
    assert all(
        folds["dg5-vhand", k].improved.overall < folds["dg5-vhand", k].baseline.overall
        for k in compare.SUBJECTS
    )
    # 5DT mode (--improved: + cross-five 3, guard 0.1, chosen by LOSO on subjects 1-4): below the
    # baseline in every fold and on average (small margins in folds 3 and 4: docs/modelling.md)
    assert all(
        folds["5dt-ultra", k].improved.overall < folds["5dt-ultra", k].baseline.overall
        for k in compare.SUBJECTS
    )
    assert mean("5dt-ultra", "improved") < mean("5dt-ultra", "baseline") - 0.2
    # the paper's path stays far behind on these recordings (eq 1 against this DIP)
    assert mean("dg5-vhand", "paper") > mean("dg5-vhand", "improved") + 4.0


@pytest.mark.realdata
def test_the_oracle_maps_of_the_model_glove_itself_change_nothing(real_data_dir):
    """heldout --oracle: a person read through the model's own glove is carried onto it by the
    identity, so the fitted line and cubic maps score what the glove's own readings score; a
    glove unlike the model is carried onto it no better by a line than by a cubic."""
    from gloved.modelling.build_models import build_model
    from gloved.modelling.convert import GLOVE_RATE_HZ, play_through, read_west_hogan, ritual_trials
    from gloved.modelling.heldout import oracle_errors
    from gloved.modelling.sensors import make_unit

    glove = "dg5-vhand"
    model = build_model(glove, real_data_dir, (1, 2, 3))
    motion = read_west_hogan(real_data_dir / "subject4.csv", GLOVE_RATE_HZ[glove])[:6]
    same = make_unit(glove, 0)
    test = play_through(motion, same, 1)
    trials = ritual_trials(same, "subject4", seed=4) + test
    e = oracle_errors(model, trials, test, test)
    assert e["line map"] == pytest.approx(e["model glove"], abs=0.05)
    assert e["cubic map"] == pytest.approx(e["model glove"], abs=0.05)
    other = make_unit(glove, 1, shape="other")
    test = play_through(motion, other, 1)
    e = oracle_errors(model, ritual_trials(other, "subject4", seed=4) + test, test,
                      play_through(motion, same, 1))  # fmt: skip
    assert e["cubic map"] <= e["line map"] + 0.05
    assert e["model glove"] < e["line map"]
