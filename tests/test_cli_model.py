"""``glovectl fit`` / ``glovectl evaluate`` driven as a user would: the real commands."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gloved.cli import glovectl
from gloved.modelling import generator as g
from gloved.modelling.evaluate import CubicBaseline, score_predictor
from gloved.modelling.recording import JOINT_NAMES, write_recording


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Generated 5DT recordings: 3 reference people (fit) and 1 test user (evaluate)."""
    d = tmp_path_factory.mktemp("rec")
    pats = ["Standard", "Lateral Contact", "Tripod"]
    train = g.generate("5dt-ultra", pats, g.REFERENCE_PEOPLE, n_reps=6, rate_hz=40.0)
    test = g.generate("5dt-ultra", pats, g.TEST_PEOPLE[:1], n_reps=3, rate_hz=40.0, seed=9)
    write_recording(d / "train.csv", train)
    write_recording(d / "test.csv", test)
    return d, train, test


def test_fit_then_evaluate_prints_table_iii(recordings, tmp_path, capsys):
    d, train, test = recordings
    model = tmp_path / "m.npz"
    assert (
        glovectl.main(
            ["fit", "--glove", "5dt-ultra", "--paper", "-o", str(model), str(d / "train.csv")]
        )
        == 0
    )
    assert "3 reference person(s)" in capsys.readouterr().err
    assert glovectl.main(["evaluate", "--model", str(model), str(d / "test.csv")]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[1].split() == ["thumb", "index", "middle", "ring", "little", "average"]
    assert [ln.split()[0] for ln in lines[2:5]] == ["Standard", "Lateral", "Tripod"]
    assert lines[5].startswith("average")
    assert "mean ratio of the true pattern" in out

    assert glovectl.main(["evaluate", "--model", str(model), "--json", str(d / "test.csv")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["per_finger"]) == {"thumb", "index", "middle", "ring", "little"}
    assert list(doc["per_joint"]) == list(JOINT_NAMES)
    assert doc["frames"] == sum(tr.n_samples for tr in test)
    np.testing.assert_allclose(doc["overall"], np.mean(list(doc["per_joint"].values())), atol=1e-3)
    np.testing.assert_allclose(
        [doc["per_finger"]["index"]],
        [np.mean([doc["per_joint"][f"index_{j}"] for j in ("mcp", "pip", "dip")])],
        atol=1e-3,
    )
    # the paper's method on its own kind of data: well below the naive baseline
    base = score_predictor(test, CubicBaseline.fit(train).predict)
    assert doc["overall"] < base.overall
    assert (
        glovectl.main(
            [
                "evaluate",
                "--model",
                str(model),
                "--json",
                "--baseline-train",
                str(d / "train.csv"),
                str(d / "test.csv"),
            ]
        )
        == 0
    )
    with_base = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(with_base["baseline"]["overall"], base.overall, atol=1e-3)
    assert doc["overall"] < 6.0
    assert doc["true_pattern_ratio"] > 0.5


def test_system_b_beats_system_a(recordings, tmp_path, capsys):
    d, _, _ = recordings
    model = tmp_path / "m.npz"
    assert (
        glovectl.main(["fit", "--glove", "5dt-ultra", "-o", str(model), str(d / "train.csv")]) == 0
    )
    figures = {}
    for adapt in ("none", "recorded", "calibrate"):
        assert (
            glovectl.main(
                ["evaluate", "--model", str(model), "--json", "--adapt", adapt, str(d / "test.csv")]
            )
            == 0
        )
        figures[adapt] = json.loads(capsys.readouterr().out)["overall"]
    assert figures["recorded"] <= figures["none"] + 0.05
    assert figures["calibrate"] < figures["none"] + 1.0


def test_fit_improved_records_its_options(recordings, tmp_path):
    import json as _json

    from gloved.estimator import Model

    d, _, _ = recordings
    model = tmp_path / "m.npz"
    assert (
        glovectl.main(
            [
                "fit",
                "--glove",
                "5dt-ultra",
                "--improved",
                "--patterns",
                "Standard,Tripod",
                "-o",
                str(model),
                str(d / "train.csv"),
            ]
        )
        == 0
    )
    loaded = Model.load(model, "5dt-ultra")
    assert loaded.mode == "two-joint" and loaded.pattern_names == ("Standard", "Tripod")
    assert loaded.dip_mode == "fitted"
    refit = _json.loads(loaded.fit_info)["refit"]
    assert refit["borrow"] == 2.0 and refit["unseen_median"] and refit["dip_on_estimate"]
    assert (refit["guard"], refit["hold"]) == (0.1, 0.0)  # 5DT's own additions
    assert _json.loads(loaded.fit_info)["cross_five"] == 3.0


def test_bad_input_gives_one_clear_line(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("trial,pattern\n1,x\n")
    assert (
        glovectl.main(["fit", "--glove", "dg5-vhand", "-o", str(tmp_path / "m.npz"), str(bad)]) == 2
    )
    err = capsys.readouterr().err
    assert err.startswith("glovectl fit: ") and "bad.csv" in err and "missing column" in err
    assert glovectl.main(["evaluate", "--model", str(tmp_path / "absent.npz"), str(bad)]) == 2
    assert "glovectl evaluate: " in capsys.readouterr().err


def test_fit_refuses_a_recording_of_another_glove(recordings, tmp_path, capsys):
    d, _, _ = recordings  # 5DT counts up to ~4000
    assert (
        glovectl.main(
            ["fit", "--glove", "dg5-vhand", "-o", str(tmp_path / "m.npz"), str(d / "train.csv")]
        )
        == 2
    )
    assert "wrong --glove" in capsys.readouterr().err


def test_evaluate_refuses_a_model_of_another_glove(recordings, capsys):
    """A model for another glove type is refused by name (exit 2): given --glove, by the
    model's own glove type; without it, by the recordings' sensor range."""
    d, _, _ = recordings  # 5DT counts
    test = str(d / "test.csv")
    assert glovectl.main(["evaluate", "--model", "5dt-ultra", "--glove", "dg5-vhand", test]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'5dt-ultra'" in err and "dg5-vhand" in err
    assert glovectl.main(["evaluate", "--model", "dg5-vhand", test]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a dg5-vhand model" in err and "outside the range" in err


def test_subprocess_without_tty_draws_no_progress_bar(recordings, tmp_path):
    d, _, _ = recordings
    model = tmp_path / "m.npz"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "gloved.cli",
            "fit",
            "--glove",
            "5dt-ultra",
            "-o",
            str(model),
            str(d / "train.csv"),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert "[#" not in run.stderr and "\r" not in run.stderr
    assert model.exists()


def test_progress_bar_draws_only_on_a_terminal():
    import io

    from gloved.modelling.progress import Progress

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    quiet, tty = io.StringIO(), Tty()
    for stream in (quiet, tty):
        with Progress("evaluate", 10, stream=stream) as bar:
            for _ in range(10):
                bar.advance()
    assert quiet.getvalue() == ""
    assert "evaluate [" in tty.getvalue() and "100.0%" in tty.getvalue()


def test_evaluate_calibrates_from_one_sample_ritual_poses(tmp_path, capsys):
    """Ritual poses may be one held sample each; they calibrate and are never scored."""
    from gloved.estimator import RITUAL_POSES, default_model_path
    from gloved.modelling.recording import RecordedTrial
    from gloved.modelling.sensors import make_unit

    unit = make_unit("dg5-vhand", 3, shape="other")
    motion = g.generate("dg5-vhand", ["Standard"], g.TEST_PEOPLE[:1], n_reps=2, rate_hz=30.0)
    person = motion[0].person
    poses = [
        RecordedTrial(
            trial=f"pose-{p.name}",
            pattern=f"ritual:{p.name}",
            t=np.zeros(1),
            sensors=unit.ideal(np.array([p.angles])),
            angles=np.array([p.angles]),
            person=person,
            hand_size_cm=None,
            source="<test>",
        )
        for p in RITUAL_POSES
    ]
    played = [
        RecordedTrial(
            tr.trial, tr.pattern, tr.t, unit.read(tr.angles), tr.angles, person, None, "<test>"
        )
        for tr in motion
    ]
    rec = tmp_path / "with_ritual.csv"
    write_recording(rec, poses + played)
    model = str(default_model_path("dg5-vhand"))
    assert glovectl.main(["evaluate", "--model", model, "--json", str(rec)]) == 0
    out = capsys.readouterr()
    assert "warning" not in out.err
    doc = json.loads(out.out)
    assert doc["frames"] == sum(tr.n_samples for tr in played)
    assert glovectl.main(["evaluate", "--model", model, "--json", "--adapt", "none", str(rec)]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert doc["overall"] < plain["overall"]  # a glove unlike the model: the ritual helps
