"""Section VII on recordings without hand sizes (modelling.persons): each person their own
reference person at a hand-size proxy from the closed-hand S_total, shrinkage towards the pooled
person, and adaptation of a new person by eq 19 (generator data only)."""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pytest

from gloved.modelling import generator as g
from gloved.modelling.fitting import FitOptions, evaluate_model, fit_recordings
from gloved.modelling.persons import H_REF_CM, closed_s_total, with_size_proxy

PATTERNS = ["Standard", "Tripod"]


@pytest.fixture(scope="module")
def unsized():
    """The generator's three reference people (17.0, 18.1, 20.5 cm) with their sizes removed."""
    trials = g.generate("5dt-ultra", PATTERNS, n_reps=3, rate_hz=30.0)
    return [dataclasses.replace(tr, hand_size_cm=None) for tr in trials]


def test_proxy_follows_the_closed_hand_total_and_makes_eq19_exact(unsized):
    sized = with_size_proxy(unsized)
    proxy = {tr.person: tr.hand_size_cm for tr in sized}
    assert len(proxy) == 3
    assert np.mean(list(proxy.values())) == pytest.approx(H_REF_CM)
    s = {p: closed_s_total([tr for tr in unsized if tr.person == p], "Standard") for p in proxy}
    assert sorted(proxy, key=proxy.__getitem__) == sorted(s, key=s.__getitem__)
    # a one-size glove reads a larger hand larger (sensors.py, κ): the proxy ranks the true sizes
    true = {p.name: p.hand_size_cm for p in g.REFERENCE_PEOPLE}
    assert sorted(proxy, key=proxy.__getitem__) == sorted(true, key=true.__getitem__)
    model = fit_recordings(unsized, "5dt-ultra", FitOptions(n_points=20, persons="size-proxy"))
    assert model.n_persons == 3
    a, b = model.hand_size_line
    assert b == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(a * model.s_total_closed, model.hand_size_cm, rtol=1e-9)


def test_shrink_one_gives_the_pooled_curves_and_zero_the_own(unsized):
    base = FitOptions.improved("5dt-ultra", n_points=20, unseen_all_five=0.3)  # + extra_coef
    own = fit_recordings(unsized, "5dt-ultra", dataclasses.replace(base, persons="size-proxy"))
    full = fit_recordings(
        unsized, "5dt-ultra", dataclasses.replace(base, persons="size-proxy", shrink=1.0)
    )
    pooled = fit_recordings(
        [dataclasses.replace(tr, person="pooled") for tr in unsized], "5dt-ultra", base
    )
    for name in ("pip_coef", "mp_coef", "dip_coef", "extra_coef"):
        for k in range(3):
            np.testing.assert_allclose(
                getattr(full, name)[k], getattr(pooled, name)[0], rtol=1e-9, atol=1e-12
            )
        assert not np.allclose(getattr(own, name), getattr(full, name))
    np.testing.assert_array_equal(own.mu, full.mu)  # the likelihood side stays per person
    assert json.loads(full.fit_info)["persons"] == {
        "mode": "size-proxy",
        "h_ref_cm": H_REF_CM,
        "shrink": 1.0,
    }


def test_new_person_is_adapted_by_eq19_without_and_with_the_offset(unsized):
    train = [tr for tr in unsized if tr.person != "ref-18.1"]
    test = [tr for tr in unsized if tr.person == "ref-18.1"]
    model = fit_recordings(
        train,
        "5dt-ultra",
        FitOptions.improved("5dt-ultra", n_points=20, persons="size-proxy", shrink=0.5),
    )
    for adapt in ("size", "calibrate"):
        s = evaluate_model(model, test, adapt=adapt)
        assert np.isfinite(s.overall) and s.overall < 40.0


def test_size_proxy_refuses_one_person_and_a_bad_shrink(unsized):
    one = [tr for tr in unsized if tr.person == "ref-17.0"]
    with pytest.raises(ValueError, match="at least two persons"):
        fit_recordings(one, "5dt-ultra", FitOptions(n_points=20, persons="size-proxy"))
    with pytest.raises(ValueError, match="shrink"):
        fit_recordings(unsized, "5dt-ultra", FitOptions(persons="size-proxy", shrink=1.5))


def test_fit_arguments_carry_the_persons_options():
    parser = argparse.ArgumentParser()
    parser.add_argument("--glove", default="5dt-ultra")
    FitOptions.add_arguments(parser)
    opts = FitOptions.from_args(
        parser.parse_args(["--improved", "--persons", "size-proxy", "--shrink", "0.5"])
    )
    assert (opts.persons, opts.shrink, opts.guard, opts.cross_five) == ("size-proxy", 0.5, 0.1, 3.0)
    assert opts == FitOptions.improved("5dt-ultra", persons="size-proxy", shrink=0.5)
    dg5 = FitOptions.from_args(parser.parse_args(["--improved", "--glove", "dg5-vhand"]))
    assert dg5 == FitOptions.improved("dg5-vhand")
    assert (dg5.unseen_all_five, dg5.hold, dg5.guard) == (0.3, 1.0, 0.0)
    assert dg5.constant == ("thumb_ip",)
    assert FitOptions.from_args(parser.parse_args([])).persons == "pooled"


@pytest.mark.realdata
def test_section_vii_on_real_motion_runs_and_is_not_chosen(real_data_dir):
    """West & Hogan through the 5DT model: each of subjects 1-3 its own reference person at
    the S_total proxy, subject 4 adapted by eq 19; and the documented finding that, on the
    selection criterion (LOSO within 1-3), it does not beat the pooled person."""
    from gloved.modelling import compare
    from gloved.modelling.select import loso

    mode = "5dt-ultra"
    subjects = compare.load_subjects(real_data_dir, mode)
    options = FitOptions.improved(mode, persons="size-proxy", shrink=0.5)
    model = fit_recordings(compare.train_trials(subjects, (1, 2, 3), options), mode, options)
    assert model.n_persons == 3 and len(set(model.hand_size_cm)) == 3
    held = compare.split_score(subjects, mode, (1, 2, 3), 4, options)
    assert np.isfinite(held.overall) and held.overall < 16.0
    pooled = FitOptions.improved(mode)
    assert loso(subjects, mode, options, (1, 2, 3)) > loso(subjects, mode, pooled, (1, 2, 3))
