"""How ``--improved`` was chosen: greedy forward selection by leave-one-subject-out on the
West & Hogan subjects in shared/ (1-4; the project keeps subjects 5-7 out as its held-out test).

Start from the shared improved options (fitted DIP on the estimated PIP, borrow 2, CMC median);
at each step try adding each candidate option, score every candidate by the mean 15-joint MAE of
leave-one-subject-out within the pool (fit on the others pooled, test on the one left out), and
keep the best one if it lowers that mean by at least ``--threshold`` degrees (0.05: smaller
differences are noise between folds); stop when none does. Nothing is written (the recordings'
licence is unknown): the path goes to stdout, and the result is typed into
:data:`gloved.modelling.fitting.IMPROVED_BY_GLOVE` by hand.

    python -m gloved.modelling.select                  # both modes, pool 1,2,3,4
    python -m gloved.modelling.select --glove 5dt-ultra --pool 1,2,3 --threshold 0.1
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from collections.abc import Sequence

import numpy as np

from .compare import DEFAULT_DATA, MODES, load_subjects, split_score, train_trials
from .convert import convert_west_hogan
from .fitting import FitOptions, evaluate_model, fit_recordings, is_ritual
from .recording import JOINT_NAMES, RecordedTrial

#: one option each, as FitOptions changes (beyond the shared improved options)
CANDIDATES: tuple[tuple[str, dict[str, object]], ...] = (
    ("CMC from all five sensors (ridge 0.3)", {"unseen_all_five": 0.3}),
    ("guard 0.1 (clamped extrapolation)", {"guard": 0.1}),
    ("hold weight 0.25", {"hold": 0.25}),
    ("hold weight 1", {"hold": 1.0}),
    ("normalised likelihood", {"likelihood": "normalised"}),
    ("soft max over sample points", {"point_aggregate": "logmeanexp"}),
    ("borrow 4", {"borrow": 4.0}),
    ("L1 loss", {"loss": "l1"}),
    ("cross-finger correction of MCP/DIP (ridge 3)", {"cross_five": 3.0}),
    # the paper's section VII on these recordings (modelling.persons; "adapt" is how the held-out
    # subject is adapted, not a fit option)
    ("calibration offset (pooled person)", {"adapt": "calibrate"}),
    ("per person at S_total proxy, eq 19-25", {"persons": "size-proxy"}),
    ("per person, shrink 0.5 to pooled", {"persons": "size-proxy", "shrink": 0.5}),
    ("per person, shrink 0.8 to pooled", {"persons": "size-proxy", "shrink": 0.8}),
)


def loso(subjects: dict[int, list[RecordedTrial]], mode: str, options: FitOptions,
         pool: Sequence[int], adapt: str | None = None) -> float:  # fmt: skip
    """Mean overall MAE of leave-one-subject-out within ``pool`` (``adapt``: how the held-out
    subject is adapted, default :func:`~gloved.modelling.compare.default_adapt`)."""
    return float(
        np.mean(
            [
                split_score(
                    subjects, mode, [k for k in pool if k != test], test, options, adapt
                ).overall
                for test in pool
            ]
        )
    )


def _score(subjects: dict[int, list[RecordedTrial]], mode: str, changes: dict[str, object],
           pool: Sequence[int]) -> float:  # fmt: skip
    """:func:`loso` of the shared improved options with ``changes`` (``adapt`` split off)."""
    fit = {k: v for k, v in changes.items() if k != "adapt"}
    adapt = changes.get("adapt")
    return loso(
        subjects,
        mode,
        FitOptions.improved(None, **fit),
        pool,
        None if adapt is None else str(adapt),
    )


def greedy(subjects: dict[int, list[RecordedTrial]], mode: str, pool: Sequence[int],
           threshold: float = 0.05) -> tuple[dict[str, object], list[str]]:  # fmt: skip
    """(chosen changes, log lines) of the forward selection described in the module docstring."""
    chosen: dict[str, object] = {}
    best = _score(subjects, mode, chosen, pool)
    log = [f"{mode}: start (shared improved options): LOSO on {list(pool)} = {best:.3f}"]
    left = list(CANDIDATES)
    while left:
        scores = [(_score(subjects, mode, {**chosen, **change}, pool), label, change)
                  for label, change in left
                  if not set(change) & set(chosen)]  # fmt: skip
        if not scores:
            break
        for value, label, _ in sorted(scores, key=lambda s: s[0]):
            log.append(f"  + {label}: {value:.3f}")
        value, label, change = min(scores, key=lambda s: s[0])
        if value > best - threshold:
            log.append(f"  none lowers it by {threshold} or more: stop")
            break
        chosen.update(change)
        best = value
        log.append(f"  keep {label} -> {best:.3f}")
        left = [c for c in left if c[0] != label]
    return chosen, log


#: the glove units of the per-joint check: another unit of the type's sensor model and three
#: gloves unlike it (``python -m gloved.modelling.heldout``'s default), each with the ritual
CHECK_UNITS: tuple[tuple[int, str], ...] = ((3, "standard"), (1, "other"), (2, "other"),
                                             (5, "other"))  # fmt: skip


def constant_rule(data: pathlib.Path, subjects: dict[int, list[RecordedTrial]], mode: str,
                  changes: dict[str, object], pool: Sequence[int]
                  ) -> tuple[tuple[str, ...], list[str]]:  # fmt: skip
    """(joints, log lines): after the selection, every joint whose leave-one-subject-out error
    with the chosen options is above that of the constant pose (the training subjects' mean
    angles) is held at that mean (``FitOptions.constant``): no joint may be worse than a hand
    that never moves, whatever that costs the mean (a joint's whole loss is a few tenths of a
    degree of the mean at most, below the selection's threshold, so the greedy rule alone would
    keep it). Measured as a new user meets the model: the held-out subject on the glove units of
    :data:`CHECK_UNITS`, adapted by the ritual (ritual poses off by N(0, 3°))."""
    fit = {k: v for k, v in changes.items() if k != "adapt"}
    options = FitOptions.improved(None, **fit)
    model_err = np.zeros(15)
    const_err = np.zeros(15)
    for test in pool:
        train_ids = [k for k in pool if k != test]
        model = fit_recordings(train_trials(subjects, train_ids, options), mode, options)
        mean = np.concatenate([tr.angles for k in train_ids for tr in subjects[k]]).mean(axis=0)
        for seed, shape in CHECK_UNITS:
            trials = convert_west_hogan([data / f"subject{test}.csv"], mode, unit_seed=seed,
                                        noise_seed=1, shape=shape, ritual=True,
                                        pose_sd_deg=3.0)  # fmt: skip
            truth = np.concatenate([tr.angles for tr in trials if not is_ritual(tr)])
            model_err += evaluate_model(model, trials, adapt="calibrate").per_joint
            const_err += np.abs(truth - mean).mean(axis=0)
    joints = tuple(JOINT_NAMES[j] for j in range(15) if model_err[j] > const_err[j])
    n = len(pool) * len(CHECK_UNITS)
    log = [f"  per joint vs the constant pose: {JOINT_NAMES[j]} {model_err[j] / n:.2f} vs "
           f"{const_err[j] / n:.2f}" for j in range(15) if model_err[j] > const_err[j]]  # fmt: skip
    log.append(f"  held at the training mean: {', '.join(joints) or 'none'}")
    return joints, log


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m gloved.modelling.select", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--data", type=pathlib.Path, default=DEFAULT_DATA)
    parser.add_argument("--glove", choices=MODES, action="append")
    parser.add_argument(
        "--pool", default="1,2,3,4", help="subjects to cross-validate on (default 1,2,3,4)"
    )
    parser.add_argument(
        "--threshold",
        type=float,
        default=0.05,
        metavar="DEG",
        help="smallest gain in mean MAE that keeps an option (default 0.05)",
    )
    args = parser.parse_args(argv)
    if not (args.data / "subject1.csv").exists():
        print(f"select: no West & Hogan recordings at {args.data}", file=sys.stderr)
        return 1
    pool = [int(k) for k in args.pool.split(",")]
    for mode in args.glove or MODES:
        subjects = load_subjects(args.data, mode, pool)
        chosen, log = greedy(subjects, mode, pool, args.threshold)
        joints, more = constant_rule(args.data, subjects, mode, chosen, pool)
        if joints:
            chosen["constant"] = joints
        print("\n".join(log + more))
        print(f"{mode}: chosen {chosen}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
