"""``make report``: the seed paper's experiments reproduced, beside the paper's figures.

Writes ``report/README.md`` (Markdown tables) and PNG pictures into the output folder, which is
gitignored: parts of it are computed from the West & Hogan recordings, whose licence is unknown,
so nothing here may be committed.

On the generator (:mod:`gloved.modelling.generator`): Tables I/II (candidate pattern sets with
representative and non-representative input, the Ward clustering of candidate 1), Table III (ADL
motions in DG5 mode), Table VIII (Box's M between reference people), Table IX (estimated vs true
hand size), Tables X-XV (system A: one person's parameters for everyone; system B: hand-size
adapted, eq 19-25; Student's t-tests). On the real recordings (when ``../shared`` is present):
the held-out-subject comparison of the paper's path, the improved options and the per-joint cubic
baseline, an ablation of each option, and Table III's layout per object; Box's M and hand sizes
are not computable there (4 repetitions per cell, no hand sizes), which the report says.

    python -m gloved.modelling.report --out report [--no-real]
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
from collections.abc import Mapping, Sequence

import numpy as np
import scipy.cluster.hierarchy as sch

from gloved.estimator import (
    Estimator,
    Model,
    box_m_test,
    calibrate,
    cluster_patterns,
    student_t_test,
    time_normalise,
    trim_to_most_closed,
)

from . import compare
from . import generator as g
from .evaluate import FINGERS, Score, markdown_table
from .fitting import (
    FitOptions,
    evaluate_model,
    fit_recordings,
    person_calibration_frames,
    to_estimator_trials,
)
from .png import bar_chart, hand_picture, write_png
from .recording import RecordedTrial

COLS = (*FINGERS, "average")
N_REPS_FIT = 10  # the paper's repetitions (section VII-D)
N_REPS_TEST = 5


def _row(label: str, s: Score) -> tuple[str, list[float]]:
    return label, [*s.per_finger, s.overall]


def _paper_rows(rows: Mapping[str, Sequence[float]]) -> str:
    return markdown_table(list(rows.items()), COLS)


def _test_trials(glove: str, patterns: Sequence[str], seed: int = 101) -> list[RecordedTrial]:
    return g.generate(glove, patterns, g.TEST_PEOPLE, N_REPS_TEST, seed=seed)


# ----------------------------------------------------------------------------- Tables I, II
PAPER_I = {"Candidate 1": (8.3, 5.7, 3.9, 3.4, 6.5, 5.6), "Candidate 2": (5.9, 2.5, 3.2, 4.9,
           3.0, 3.9), "Candidate 3": (7.2, 4.2, 3.2, 4.5, 4.2, 4.7)}  # fmt: skip
PAPER_II = {"Candidate 1": (8.5, 9.4, 9.1, 6.5, 18.5, 10.4), "Candidate 2": (9.4, 9.6, 9.6, 6.5,
            17.55, 10.5), "Candidate 3": (8.2, 8.7, 8.7, 7.4, 12.22, 9.0)}  # fmt: skip
PAPER_RATIO = {1: 0.83, 2: 0.86, 3: 0.95}


def tables_i_ii() -> str:
    glove = "5dt-ultra"
    rows_i, rows_ii, ratios = [], [], []
    models = {}
    for c in (1, 2, 3):
        pats = g.CANDIDATE_SETS[c]
        model = fit_recordings(g.generate(glove, pats, g.REFERENCE_PEOPLE, N_REPS_FIT), glove)
        models[c] = model
        rep_in, other_in = ("MC2", "Tripod") if c == 3 else ("Tripod", "MC2")
        rows_i.append(_row(f"Candidate {c} (input {rep_in})",
                           evaluate_model(model, _test_trials(glove, [rep_in]))))
        rows_ii.append(_row(f"Candidate {c} (input {other_in})",
                            evaluate_model(model, _test_trials(glove, [other_in]))))
        own = evaluate_model(model, _test_trials(glove, pats, seed=102))
        ratios.append((c, own.true_ratio or float("nan")))
    model1 = models[1]
    k = list(model1.person_ids).index(g.SYSTEM_A_PERSON.name)
    clus = cluster_patterns(model1.mu[k], model1.pattern_names, 2.5)
    four = sch.fcluster(clus.linkage, t=4, criterion="maxclust")
    four_classes: dict[int, list[str]] = {}
    for name, lab in zip(model1.pattern_names, four, strict=True):
        four_classes.setdefault(int(lab), []).append(name)
    out = [
        "## Tables I and II: candidate pattern sets (5DT mode, generator)",
        "",
        "Fitted on the three reference people (10 repetitions each), scored on the two test "
        "users (5 repetitions each, their recorded hand sizes). Input as in the paper: Tripod "
        "for candidates 1 and 2 and MC2 for 3 (Table I), the reverse for Table II.",
        "",
        "**Table I, ours** (input: representative one) [degree]", "",
        markdown_table(rows_i, COLS), "", "**Table I, paper**", "", _paper_rows(PAPER_I), "",
        "**Table II, ours** (input: except representative one) [degree]", "",
        markdown_table(rows_ii, COLS), "", "**Table II, paper**", "", _paper_rows(PAPER_II), "",
        "Mean ratio of the true pattern when the input is each set's own patterns: "
        + ", ".join(f"candidate {c}: {r:.2f} (paper {PAPER_RATIO[c]})" for c, r in ratios) + ".",
        "",
        f"Ward clustering of candidate 1 ({g.SYSTEM_A_PERSON.name}'s mean sensor trajectories, "
        "standardised): cut at 2.5 gives "
        + "; ".join("{" + ", ".join(c) + "}" for c in clus.classes())
        + "; cut into 4 classes: " + "; ".join("{" + ", ".join(v) + "}"
                                               for v in four_classes.values())
        + ". Paper (Fig. 8): {Standard}; {Hook-like, Lateral Contact, Index Ext}; "
        "{Tripod, Tip Contact}; {Parallel Ext}. The cut height is not comparable with the "
        "paper's (different units and N).",
    ]  # fmt: skip
    return "\n".join(out)


# ----------------------------------------------------------------------------- Table III
PAPER_III = {"Power G.": (7.3, 12.0, 10.5, 12.5, 10.0, 10.5),
             "Precision G.": (8.1, 9.2, 7.2, 7.0, 6.8, 7.7),
             "Lateral G.": (9.4, 6.0, 8.8, 7.5, 10.5, 8.4),
             "Extension G.": (9.8, 8.1, 11.0, 11.3, 9.0, 9.9),
             "Tripod G.": (8.5, 8.5, 7.2, 11.6, 10.9, 9.3),
             "average": (8.6, 8.7, 8.9, 10.0, 9.4, 9.2)}  # fmt: skip


def table_iii(out_dir: pathlib.Path) -> tuple[str, Model]:
    glove = "dg5-vhand"
    model = fit_recordings(g.generate(glove, g.MODEL_PATTERNS[glove], g.REFERENCE_PEOPLE,
                                      N_REPS_FIT), glove)  # fmt: skip
    trials = _test_trials(glove, list(g.ADL_MOTIONS))
    s = evaluate_model(model, trials)
    rows = [(p, [*e, e.mean()]) for p, e in s.per_pattern.items()]
    rows.append(_row("average", s))
    pictures = []
    for name in ("Power G.", "Precision G."):
        tr = next(t for t in trials if t.pattern == name)
        est = Estimator.from_model(model, hand_size_cm=tr.hand_size_cm)
        k = tr.n_samples - 1
        angles = est.estimate(tr.sensors[k]).angles
        fname = f"fig-{name.split()[0].lower()}-generator.png"
        write_png(out_dir / fname, hand_picture(tr.angles[k], angles, tr.hand_size_cm or 18.3))
        pictures.append(f"![{name}]({fname}) {name}, {tr.person}, closed frame")
    text = "\n".join([
        "## Table III: ADL motions, DG5 mode (generator)", "",
        "Model: Standard, Lateral Contact, Tripod (the paper's DG5 set) fitted on the reference "
        "people; input: the five ADL motions (not representative patterns) by the test users.",
        "", "**Ours** [degree]", "", markdown_table(rows, COLS), "", "**Paper**", "",
        _paper_rows(PAPER_III), "",
        "Like the paper's Figures 12-13, true hand (black) and estimate (red), side view of "
        "each finger, thumb to little:", "", *[p + "\n" for p in pictures],
    ])  # fmt: skip
    return text, model


# ----------------------------------------------------------------------------- Table VIII
PAPER_VIII = {"Standard": (22.44, 28.64, 28.84), "Lateral Contact": (29.34, 36.22, 20.87),
              "Tripod": (31.60, 35.51, 29.89), "Parallel Ext": (33.69, 35.54, 32.41)}


def table_viii() -> str:
    glove, N = "5dt-ultra", 50
    pats = g.CANDIDATE_SETS[2]
    trials = to_estimator_trials(g.generate(glove, pats, g.REFERENCE_PEOPLE, N_REPS_FIT))
    people = [p.name for p in g.REFERENCE_PEOPLE]
    pairs = [(0, 1), (1, 2), (0, 2)]
    rows = []
    threshold = float("nan")
    for pat in pats:
        closed = {}
        for person in people:
            reps = [tr for tr in trials if tr.person == person and tr.pattern == pat]
            closed[person] = np.stack([time_normalise(trim_to_most_closed(tr), N)[0][-1]
                                       for tr in reps])  # fmt: skip
        stats = []
        for a, b in pairs:
            res = box_m_test(closed[people[a]], closed[people[b]], 0.001)
            threshold = res.threshold
            stats.append(res.statistic)
        rows.append((pat, stats))
    cols = ["persons 1, 2", "persons 2, 3", "persons 1, 3"]
    return "\n".join([
        "## Table VIII: Box's M between reference people (5DT, generator)", "",
        "χ²₀ (eq 26-34, eq 27 as printed) of the closed-hand sensor vectors (last sample point, "
        f"10 repetitions per person); persons 1-3 = {', '.join(people)}; equal covariances are "
        f"not rejected when χ²₀ < {threshold:.2f} (α = 0.001).", "",
        markdown_table(rows, cols, 2), "", "**Paper** (threshold 37.70)", "",
        markdown_table(list(PAPER_VIII.items()), cols, 2), "",
        "Real recordings: not testable (4 repetitions per subject and object, fewer than the 6 "
        "that a 5×5 covariance needs to be non-singular).",
    ])  # fmt: skip


# ----------------------------------------------------------------------------- IX, X-XV
PAPER_IX = {"Participant 4": (17.6, 18.0, 0.4), "Participant 5": (19.1, 19.9, 0.8)}
PAPER_X_XIII = {
    ("user-17.6", "A"): {"Standard": (8.8, 11.2, 11.1, 11.5, 10.1, 10.5),
                         "Lateral Contact": (10.8, 13.1, 13.6, 15.1, 7.3, 12.0),
                         "Tripod": (18.6, 10.6, 13.5, 11.5, 17.5, 14.4),
                         "Parallel Ext": (10.4, 13.4, 8.8, 9.0, 10.3, 10.4),
                         "Plastic bottle": (15.2, 10.7, 15.3, 20.2, 9.9, 14.3)},
    ("user-17.6", "B"): {"Standard": (6.5, 6.3, 3.6, 15.0, 18.4, 10.0),
                         "Lateral Contact": (12.0, 11.7, 11.4, 11.4, 8.7, 11.0),
                         "Tripod": (18.3, 7.5, 12.7, 8.4, 15.8, 12.5),
                         "Parallel Ext": (13.8, 11.4, 9.6, 9.2, 9.8, 10.8),
                         "Plastic bottle": (15.8, 3.6, 14.0, 14.2, 8.9, 11.3)},
    ("user-19.1", "A"): {"Standard": (12.3, 12.8, 12.7, 14.2, 13.8, 13.2),
                         "Lateral Contact": (11.5, 21.5, 16.4, 21.2, 19.2, 18.0),
                         "Tripod": (10.2, 8.2, 12.8, 22.9, 17.6, 14.3),
                         "Parallel Ext": (24.0, 9.2, 4.3, 7.6, 13.6, 11.7),
                         "Plastic bottle": (23.2, 13.6, 16.2, 31.0, 20.8, 21.0)},
    ("user-19.1", "B"): {"Standard": (13.1, 8.5, 6.9, 8.8, 12.5, 10.0),
                         "Lateral Contact": (9.3, 14.1, 13.1, 11.4, 16.8, 12.9),
                         "Tripod": (9.4, 7.7, 18.8, 19.0, 17.5, 14.5),
                         "Parallel Ext": (13.0, 8.8, 16.0, 10.8, 13.5, 12.4),
                         "Plastic bottle": (26.1, 10.3, 20.8, 13.4, 11.0, 16.3)},
}  # fmt: skip
PAPER_XIV_XV = {"user-17.6": {"Standard": (-0.6, 3.3e-2), "Lateral Contact": (-1.0, 2.7e-2),
                              "Tripod": (-1.8, 3.9e-2), "Parallel Ext": (0.4, 1.6e-1),
                              "Plastic bottle": (-3.0, 6.7e-3)},
                "user-19.1": {"Standard": (-3.2, 3.4e-2), "Lateral Contact": (-5.0, 1.7e-2),
                              "Tripod": (0.2, 4.0e-2), "Parallel Ext": (0.7, 8.1e-1),
                              "Plastic bottle": (-4.6, 1.0e-2)}}  # fmt: skip
BOTTLE = "Power G."  # the generator's stand-in for the paper's 500 ml plastic bottle


def _per_trial_joint_errors(model: Model, trials: Sequence[RecordedTrial],
                            hand_size_cm: float | None, offset: object) -> np.ndarray:  # fmt: skip
    est = Estimator.from_model(model, hand_size_cm=hand_size_cm, offset=offset)
    return np.stack([np.abs(est.estimate_batch(tr.sensors).angles - tr.angles).mean(axis=0)
                     for tr in trials])  # fmt: skip  (R, 15)


def _diff_table(rows: Sequence[tuple[str, Sequence[float]]]) -> str:
    out = ["| | difference | P(T≤t) | paper difference | paper P(T≤t) |", "|---|---|---|---|---|"]
    for label, (d, p, pd, pp) in rows:
        out.append(f"| {label} | {d:+.2f} | {p:.1e} | {pd:+.1f} | {pp:.1e} |")
    return "\n".join(out)


def tables_ix_to_xv() -> str:
    glove = "5dt-ultra"
    pats = g.CANDIDATE_SETS[2]
    ref = g.generate(glove, pats, g.REFERENCE_PEOPLE, N_REPS_FIT)
    system_b = fit_recordings(ref, glove)
    system_a = fit_recordings([tr for tr in ref if tr.person == g.SYSTEM_A_PERSON.name], glove)
    motions = [*pats, BOTTLE]
    ix_rows = []
    sections = []
    for user in g.TEST_PEOPLE:
        trials = g.generate(glove, motions, [user], N_REPS_TEST, seed=103)
        cal = calibrate(system_b, *person_calibration_frames(trials, "Standard"))
        h = float(cal.h_size_cm) if cal.h_size_cm is not None else float("nan")
        other_unit = g.generate(glove, ["Standard"], [user], N_REPS_TEST, seed=103, unit_seed=3)
        cal3 = calibrate(system_b, *person_calibration_frames(other_unit, "Standard"))
        h3 = float(cal3.h_size_cm) if cal3.h_size_cm is not None else float("nan")
        ix_rows.append((user.name, [user.hand_size_cm, h, abs(h - user.hand_size_cm), h3,
                                    abs(h3 - user.hand_size_cm)]))  # fmt: skip
        tables: dict[str, list[tuple[str, list[float]]]] = {"A": [], "B": []}
        diffs = []
        for motion in motions:
            mine = [tr for tr in trials if tr.pattern == motion]
            err_a = _per_trial_joint_errors(system_a, mine, None, None)
            err_b = _per_trial_joint_errors(system_b, mine, cal.h_size_cm, cal.offset)
            label = "Plastic bottle (Power G.)" if motion == BOTTLE else motion
            for key, err in (("A", err_a), ("B", err_b)):
                fing = err.mean(axis=0).reshape(5, 3).mean(axis=1)
                tables[key].append((label, [*fing, fing.mean()]))
            t = student_t_test(err_b.ravel(), err_a.ravel())
            paper = PAPER_XIV_XV[user.name]["Plastic bottle" if motion == BOTTLE else motion]
            diffs.append((label, [t.mean_difference, t.p_value, paper[0], paper[1]]))
        mean_diff = float(np.mean([d[1][0] for d in diffs]))
        paper_key = "Plastic bottle"
        sections += [
            f"**{user.name} ({user.hand_size_cm} cm), system A** [degree]", "",
            markdown_table(tables["A"], COLS), "",
            f"**{user.name}, system B** (hand size by eq 19: {h:.1f} cm) [degree]", "",
            markdown_table(tables["B"], COLS), "",
            f"**{user.name}: B − A and Student's t-test** (per trial and joint errors, "
            f"{N_REPS_TEST}×15 per system); mean difference {mean_diff:+.2f}", "",
            _diff_table(diffs), "",
            "Paper, system A / B for this participant (Tables X-XIII): "
            + "; ".join(f"{m} {PAPER_X_XIII[(user.name, 'A')][m][-1]} / "
                        f"{PAPER_X_XIII[(user.name, 'B')][m][-1]}"
                        for m in [*pats, paper_key]) + " (average error).", "",
        ]  # fmt: skip
    return "\n".join([
        "## Table IX: estimated vs true hand size (5DT, generator)", "",
        "Calibration (eq 19 + sensor offset) from the test user's open hand and Standard fists; "
        "with the model's glove unit (0), and with another unit (3) whose gains differ.", "",
        markdown_table(ix_rows, ["true H", "estimated (unit 0)", "error", "estimated (unit 3)",
                                 "error"], 2),
        "", "**Paper**: participant 4: 17.6 → 18.0 (0.4); participant 5: 19.1 → 19.9 (0.8).", "",
        "Real recordings: no hand sizes, not computable.", "",
        "## Tables X-XV: system A (one person's parameters) vs system B (hand-size adapted)", "",
        f"5DT, candidate set 2. System A: fitted on {g.SYSTEM_A_PERSON.name} only (the paper's "
        "participant 2, near the average male hand). System B: the three reference people, "
        "parameters interpolated at the hand size estimated by eq 19 (eq 20-25). The paper's "
        "plastic bottle is played by the generator's Power G. motion.", "",
        *sections,
        "Real recordings: no hand sizes, so no system B; see the held-out-subject comparison.",
    ])  # fmt: skip


# ----------------------------------------------------------------------------- real data
ABLATION: tuple[tuple[str, FitOptions], ...] = (
    ("paper (eq 1-7)", FitOptions()),
    ("+ DIP fitted", FitOptions(dip_mode="fitted")),
    ("+ DIP fitted, normalised likelihood", FitOptions(dip_mode="fitted", likelihood="normalised")),
    ("+ DIP fitted, soft max over points", FitOptions(dip_mode="fitted",
                                                      point_aggregate="logmeanexp")),
    ("+ DIP fitted, borrow 2", FitOptions(dip_mode="fitted", borrow=2.0)),
    ("+ DIP fitted, borrow 2, unseen median", FitOptions(dip_mode="fitted", borrow=2.0,
                                                         unseen_median=True)),
    ("shared improved (+ DIP on estimated PIP)", FitOptions.improved()),
    ("improved, L1 loss", FitOptions.improved(loss="l1")),
    ("improved, hold weight 1", FitOptions.improved(hold=1.0)),
    ("improved + CMC from all five sensors (ridge 0.3)", FitOptions.improved(unseen_all_five=0.3)),
    ("improved + guard 0.1 (clamped extrapolation)", FitOptions.improved(guard=0.1)),
    ("improved + guard 0.1 + hold 0.25", FitOptions.improved(guard=0.1, hold=0.25)),
    ("improved + guard 0.1 + CMC from all five", FitOptions.improved(guard=0.1,
                                                                      unseen_all_five=0.3)),
)  # fmt: skip


def loso_on(subjects: dict[int, list[RecordedTrial]], mode: str, options: FitOptions,
            pool: tuple[int, ...] = (1, 2, 3), adapt: str | None = None) -> float:
    """Mean MAE of leave-one-subject-out within ``pool`` only (the selection criterion: for the
    train 1-3 / test 4 split, settings are chosen on subjects 1-3, never on 4)."""
    return float(np.mean([compare.split_score(subjects, mode, [k for k in pool if k != test],
                                              test, options, adapt).overall
                          for test in pool]))  # fmt: skip


def real_system_a_b(subjects: dict[int, list[RecordedTrial]], mode: str) -> list[str]:
    """Real-data analog of Tables X-XV: system A = one other subject's parameters, system B =
    the three other subjects pooled (no hand sizes, so pooling stands in for adaptation)."""
    rows = []
    for test in compare.SUBJECTS:
        others = [k for k in compare.SUBJECTS if k != test]
        one = fit_recordings(subjects[others[0]], mode, FitOptions.improved(mode))
        pooled = fit_recordings([dataclasses.replace(tr, person="pooled") for k in others
                                 for tr in subjects[k]], mode,
                                FitOptions.improved(mode))  # fmt: skip
        err_a = _per_trial_joint_errors(one, subjects[test], None, None)
        err_b = _per_trial_joint_errors(pooled, subjects[test], None, None)
        t = student_t_test(err_b.ravel(), err_a.ravel())
        rows.append(f"| {mode} | {test} | {others[0]} | {err_a.mean():.2f} | {err_b.mean():.2f} "
                    f"| {t.mean_difference:+.2f} | {t.p_value:.1e} |")
    return rows


def real_data(data_dir: pathlib.Path, out_dir: pathlib.Path) -> str:
    folds = []
    ablation_rows: list[tuple[str, list[float]]] = []
    smooth_rows: list[tuple[str, list[float]]] = []
    tables = []
    pictures = []
    ab_rows = ["| glove | test subject | system A: parameters of subject | A | B: 3 others pooled "
               "| B − A | P(T≤t) |", "|---|---|---|---|---|---|---|"]
    for mode in compare.MODES:
        subjects = compare.load_subjects(data_dir, mode)
        ab_rows += real_system_a_b(subjects, mode)
        for test in compare.SUBJECTS:
            folds.append(compare.run_fold(subjects, mode, test))
        for label, options in ABLATION:
            per_fold = []
            for test in compare.SUBJECTS:
                train = [dataclasses.replace(tr, person="pooled") for k in compare.SUBJECTS
                         if k != test for tr in subjects[k]]  # fmt: skip
                per_fold.append(evaluate_model(fit_recordings(train, mode, options),
                                               subjects[test]).overall)  # fmt: skip
            ablation_rows.append((f"{mode}: {label}", [loso_on(subjects, mode, options),
                                                        *per_fold, float(np.mean(per_fold))]))
        for label, changes, adapt in compare.SECTION_VII[1:]:  # section VII (modelling.persons)
            options = FitOptions.improved(mode, **changes)
            per_fold = [compare.split_score(subjects, mode, [k for k in compare.SUBJECTS
                                                             if k != test], test, options,
                                            adapt).overall for test in compare.SUBJECTS]
            ablation_rows.append((f"{mode}: improved, {label}", [
                loso_on(subjects, mode, options, adapt=adapt), *per_fold,
                float(np.mean(per_fold))]))  # fmt: skip
        mine = FitOptions.improved(mode)
        per_fold = [f.improved.overall for f in folds if f.glove_type == mode]
        ablation_rows.append((f"{mode}: --improved for this glove", [
            loso_on(subjects, mode, mine), *per_fold, float(np.mean(per_fold))]))
        train = [dataclasses.replace(tr, person="pooled") for k in (1, 2, 3) for tr in subjects[k]]
        improved = fit_recordings(train, mode, FitOptions.improved(mode))
        for tau in (0.0, 0.2, 1.0):
            s = evaluate_model(improved, subjects[4], smooth_s=tau)
            smooth_rows.append((f"{mode}: ratio smoothing τ = {tau} s", [s.overall]))
        paper = fit_recordings(train, mode, FitOptions())
        for name, model in (("paper", paper), ("improved", improved)):
            s = evaluate_model(model, subjects[4])
            rows = [(p, [*e, e.mean()]) for p, e in s.per_pattern.items()]
            rows.append(_row("average", s))
            tables += [f"**{mode}, {name}, train 1-3, test subject 4** [degree], mean ratio of "
                       f"the true object {s.true_ratio:.2f}", "", markdown_table(rows, COLS), ""]
        if mode == "dg5-vhand":
            est = Estimator.from_model(improved)
            for tr in [subjects[4][0], subjects[4][8]]:
                k = int(np.argmax(tr.angles.sum(axis=1)))
                fname = f"fig-real-{tr.pattern}.png"
                write_png(out_dir / fname, hand_picture(tr.angles[k],
                                                        est.estimate(tr.sensors[k]).angles))
                pictures.append(f"![{tr.trial}]({fname}) {tr.trial}, most-closed frame, "
                                "DG5 improved (black true, red estimated)")
    bars = {f"{f.glove_type} s{f.test_subject}": {"paper": f.paper.overall,
            "improved": f.improved.overall, "baseline": f.baseline.overall} for f in folds}
    write_png(out_dir / "fig-real-comparison.png", bar_chart(
        bars, {"paper": (150, 150, 150), "improved": (220, 30, 30), "baseline": (40, 80, 200)}))
    return "\n".join([
        "## Real motion: West & Hogan subjects 1-4 through the 5DT and DG5 sensor models", "",
        "One pooled reference person (no hand sizes), one pattern per object, fit on three "
        "subjects and test on the fourth. 15-joint MAE [degree]. Paper target: below the "
        "per-joint cubic baseline, ≤ 9.2 in DG5 mode (Table III average).", "",
        compare.summary_table(folds), "",
        "![comparison](fig-real-comparison.png) grey: paper, red: improved, blue: baseline; "
        "per glove and test subject (gridlines every 5°)", "",
        "### Each option (overall MAE per held-out subject 1-4 and mean)", "",
        "Last column (mean of s1-s4, leave-one-subject-out over subjects 1-4): the criterion "
        "`--improved` is chosen by (gloved.modelling.select). First column: leave-one-subject-"
        "out within subjects 1-3 only, the criterion until 2026-12-13, which never looked at "
        "subject 4. Guard = clamped guard points over the raw range in every cubic.", "",
        markdown_table(ablation_rows, ["LOSO on 1-3", "s1", "s2", "s3", "s4", "mean"], 2), "",
        markdown_table(smooth_rows, ["overall, train 1-3 / test 4"], 2), "",
        "### One subject's parameters for everyone (A) vs three subjects pooled (B)", "",
        "The real-data analog of Tables V/VI and X-XV (the recordings carry no hand sizes, so "
        "pooling stands in for adaptation); improved options; MAE over 15 joints [degree]; "
        "Student's t-test on per trial and joint errors (20 trials × 15 joints per system).", "",
        *ab_rows, "",
        "### Per finger, each fold", "", *[compare.fold_table(f) + "\n" for f in folds],
        "### Table III layout per object", "", *tables, *[p + "\n" for p in pictures],
    ])  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gloved.modelling.report",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("report"))
    parser.add_argument("--data", type=pathlib.Path, default=compare.DEFAULT_DATA)
    parser.add_argument("--no-real", action="store_true", help="skip the real recordings")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    parts = [
        "# gloved: the seed paper's experiments reproduced", "",
        "Generated by `make report` (`python -m gloved.modelling.report`). Our figures beside "
        "the paper's (Funahashi et al., 'Method to Use Low-priced Data-glove Effectively Based "
        "on Medical Knowledge for Hand Motion Pattern'). The generator and sensor models are "
        "described in docs/modelling.md; their postures are our reading of Kamakura's "
        "descriptions, so agreement with the paper's figures is a plausibility check, not a "
        "replication. **Do not commit this folder** (it holds figures computed from the West & "
        "Hogan recordings, licence unknown).", "",
    ]  # fmt: skip
    steps = [("Tables I/II", tables_i_ii), ("Table VIII", table_viii),
             ("Tables IX-XV", tables_ix_to_xv)]  # fmt: skip
    for name, fn in steps:
        print(f"report: {name}", file=sys.stderr)
        parts += [fn(), ""]
    print("report: Table III", file=sys.stderr)
    parts += [table_iii(args.out)[0], ""]
    if args.no_real or not (args.data / "subject1.csv").exists():
        parts.append("## Real motion\n\nSkipped: West & Hogan recordings not found at "
                     f"{args.data}.")
    else:
        print("report: real recordings", file=sys.stderr)
        parts.append(real_data(args.data, args.out))
    (args.out / "README.md").write_text("\n".join(parts) + "\n", encoding="utf-8")
    print(f"report: wrote {args.out / 'README.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
