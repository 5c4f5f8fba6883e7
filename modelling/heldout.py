"""What a new user sees, measured: the shipped kind of model on people and glove units it was
not fitted on, with and without the calibration ritual (prints only, never writes).

Leave-one-subject-out on West & Hogan subjects 1-4: the model is built exactly as ``make
models`` builds the shipped one (:func:`gloved.modelling.build_models.build_model`) on the other
three subjects through glove unit 0; the held-out subject is played through other glove units
(``--units``: unit seeds of the type's sensor model) and through gloves unlike the sensor model
(``--others``: :func:`gloved.modelling.sensors.other_shape`), with a ritual at the poses'
targets, each joint off by N(0, ``--pose-sd``) per pose. Columns: a constant pose (the training
mean, whatever the sensors say), the model without adaptation, and with the ritual's
calibration (what the daemon does).

With ``--oracle``, three more columns bound what any per-sensor correction could do: the
held-out person's readings carried onto the model glove's by the best straight line per sensor
and by the best cubic per sensor (each fitted on that person's own readings through both gloves,
paired frame by frame: what no ritual can know), and the readings of the model glove itself
(unit 0, the same motion): the error left when the glove is exactly the model's.

    python -m gloved.modelling.heldout [--glove G] [--units 0,3] [--others 1,2] [--pose-sd 3]
                                       [--oracle]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gloved.estimator import Estimator

from .build_models import DEFAULT_DATA, SUBJECTS, UNIT_SEED, build_model, subject_files
from .convert import GLOVE_RATE_HZ, play_through, read_west_hogan, ritual_trials
from .fitting import evaluate_model, person_calibration
from .sensors import make_unit

ORACLES = ("line map", "cubic map", "model glove")


def oracle_errors(model: Any, trials: Sequence[Any], test: Sequence[Any],
                  reference: Sequence[Any]) -> dict[str, float]:  # fmt: skip
    """15-joint MAEs of the :data:`ORACLES` for one person: ``test`` through their glove,
    ``reference`` the same motion through the model's glove; hand size from the ritual."""
    cal = person_calibration(model, trials)
    user = np.concatenate([tr.sensors for tr in test])
    ref = np.concatenate([tr.sensors for tr in reference])
    truth = np.concatenate([tr.angles for tr in test])
    est = Estimator.from_model(model, hand_size_cm=cal.h_size_cm)
    out = {}
    for name, degree in (("line map", 1), ("cubic map", 3)):
        mapped = np.column_stack(
            [np.polyval(np.polyfit(user[:, i], ref[:, i], degree), user[:, i]) for i in range(5)]
        )
        lo, hi = est.raw_lo, est.raw_hi
        out[name] = float(np.abs(est.estimate_batch(np.clip(mapped, lo, hi)).angles - truth).mean())
    out["model glove"] = float(np.abs(est.estimate_batch(ref).angles - truth).mean())
    return out


def measure(glove: str, units: Sequence[int], others: Sequence[int], pose_sd: float,
            data: Path = DEFAULT_DATA, oracle: bool = False) -> list[dict[str, Any]]:  # fmt: skip
    """One row per (held-out subject, glove unit): the three 15-joint MAEs and the per-joint
    figures of the calibrated model and of the constant pose; ``oracle``: also the
    :data:`ORACLES`' MAEs."""
    rate = GLOVE_RATE_HZ[glove]
    motion = {k: read_west_hogan(data / f"subject{k}.csv", rate) for k in SUBJECTS}
    glove_units = ([make_unit(glove, s) for s in units]
                   + [make_unit(glove, s, shape="other") for s in others])  # fmt: skip
    rows: list[dict[str, Any]] = []
    for k in SUBJECTS:
        train = tuple(j for j in SUBJECTS if j != k)
        model = build_model(glove, data, train)
        const = np.mean(np.concatenate([tr.angles for j in train for tr in motion[j]]), axis=0)
        # the same motion through the model's own glove, for the oracles (once per subject)
        reference = play_through(motion[k], make_unit(glove, UNIT_SEED), 1) if oracle else []
        for unit in glove_units:
            test = play_through(motion[k], unit, 1)
            trials = ritual_trials(unit, f"subject{k}", seed=k, pose_sd_deg=pose_sd) + test
            n = sum(tr.n_samples for tr in test)
            c = np.sum([np.abs(tr.angles - const).sum(axis=0) for tr in test], axis=0) / n
            plain = evaluate_model(model, trials, adapt="none")
            cal = evaluate_model(model, trials, adapt="calibrate")
            row = {"subject": k, "unit": f"{unit.shape.name}/{unit.seed}",
                   "constant": float(c.mean()), "none": plain.overall,
                   "calibrated": cal.overall, "per_joint": cal.per_joint.tolist(),
                   "constant_per_joint": c.tolist()}  # fmt: skip
            if oracle:
                row.update(oracle_errors(model, trials, test, reference))
            rows.append(row)
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m gloved.modelling.heldout", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--glove", choices=("5dt-ultra", "dg5-vhand", "lucidgloves"), action="append"
    )
    parser.add_argument("--units", default="0,3", help="unit seeds of the type's sensor model")
    parser.add_argument("--others", default="1,2,5", help="unit seeds of gloves unlike it")
    parser.add_argument("--pose-sd", type=float, default=3.0, metavar="DEG")
    parser.add_argument(
        "--oracle",
        action="store_true",
        help="also the best per-sensor maps fitted on the person's own readings",
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if not subject_files(DEFAULT_DATA):
        print(f"heldout: the recordings are not at {DEFAULT_DATA}", file=sys.stderr)
        return 1
    seeds = [int(s) for s in args.units.split(",") if s]
    others = [int(s) for s in args.others.split(",") if s]
    out = {}
    for glove in args.glove or ("dg5-vhand", "5dt-ultra"):
        rows = measure(glove, seeds, others, args.pose_sd, oracle=args.oracle)
        out[glove] = rows
        if args.json:
            continue
        cols = ("constant", "none", "calibrated", *(ORACLES if args.oracle else ()))
        titles = ("constant pose", "no adaptation", "ritual", *(ORACLES if args.oracle else ()))
        print(
            f"\n**{glove}**, 15-joint MAE [degree], model fitted on the other three subjects "
            f"(unit 0), ritual pose sd {args.pose_sd}°\n"
        )
        print("| held-out subject | glove unit | " + " | ".join(titles) + " |")
        print("|---|---|" + "---|" * len(cols))
        for r in rows:
            print(
                f"| {r['subject']} | {r['unit']} | "
                + " | ".join(f"{r[c]:.2f}" for c in cols)
                + " |"
            )
        for shape in ("standard", "other"):
            mine = [r for r in rows if str(r["unit"]).startswith(shape)]
            if mine:
                means = " | ".join(f"{np.mean([r[c] for r in mine]):.2f}" for c in cols)
                print(f"| mean | {shape} | {means} |")
        worse = sum(r["calibrated"] >= r["none"] for r in rows)
        joints = np.mean([r["per_joint"] for r in rows], axis=0)
        consts = np.mean([r["constant_per_joint"] for r in rows], axis=0)
        print(
            f"\nritual not better than no adaptation in {worse} of {len(rows)} cases; joints "
            f"worse than the constant pose (mean over cases): "
            f"{[int(j) for j in np.flatnonzero(joints > consts + 0.01)] or 'none'}"
        )
    if args.json:
        json.dump(out, sys.stdout, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
