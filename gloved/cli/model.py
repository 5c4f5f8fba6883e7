"""``glovectl fit`` and ``glovectl evaluate``: train a model from recordings, and measure one.

    glovectl fit --glove {5dt-ultra,dg5-vhand,lucidgloves} -o MODEL FILE...
    glovectl evaluate --model MODEL FILE... [--json]

The recording format is described in :mod:`gloved.modelling.recording` and docs/modelling.md.
``fit`` makes one pattern per distinct ``pattern`` label; each trial's samples from its start to
its most-closed sample are its open→closed motion. ``evaluate`` estimates every sample and prints
the mean absolute error (degrees) per finger (mean of its 3 joints) and overall in the layout of
the seed paper's Table III, plus the mean ratio of the true pattern; ``--json`` prints the same
figures as JSON on stdout. Progress bars go to stderr, on a terminal only.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
from typing import Any

from gloved.estimator import ModelError
from gloved.estimator.joints import JOINT_NAMES
from gloved.modelling.evaluate import CubicBaseline, score_predictor, table_iii
from gloved.modelling.fitting import (
    FitOptions,
    adapt_choices,
    evaluate_model,
    fit_recordings,
)
from gloved.modelling.recording import RecordingError, read_recordings
from gloved.modelling.sensors import GLOVE_TYPES


def register(subparsers: Any) -> None:
    """Add ``fit`` and ``evaluate`` to glovectl's subcommands."""
    fit = subparsers.add_parser(
        "fit", help="fit a glove model from paired recordings",
        description="Fit the seed paper's model (patterns, cubics, MP regression, sample-point "
        "likelihoods, hand-size line) from recording CSVs, with the measured best options "
        "(--paper: the paper as written). One pattern per `pattern` label; ritual:<pose> trials "
        "give the model's calibration reference.",
    )  # fmt: skip
    fit.add_argument("--glove", required=True, choices=GLOVE_TYPES, help="glove type")
    fit.add_argument("-o", "--output", required=True, type=pathlib.Path, help="model file (.npz)")
    fit.add_argument("files", nargs="+", type=pathlib.Path, metavar="FILE", help="recording CSV")
    FitOptions.add_arguments(fit)
    fit.set_defaults(func=_fit)

    ev = subparsers.add_parser(
        "evaluate", help="measure a model's joint-angle error on recordings",
        description="Estimate every sample of the recordings and print the mean absolute error "
        "per finger and overall (seed paper Table III layout).",
    )  # fmt: skip
    ev.add_argument(
        "--model",
        required=True,
        help=f"model file (.npz), or a glove type for its shipped model ({', '.join(GLOVE_TYPES)})",
    )
    ev.add_argument(
        "--glove",
        choices=GLOVE_TYPES,
        help="the glove type the recordings are from: a model for another glove type is refused",
    )
    ev.add_argument("files", nargs="+", type=pathlib.Path, metavar="FILE", help="recording CSV")
    ev.add_argument("--json", action="store_true", help="print the figures as JSON on stdout")
    ev.add_argument("--adapt", choices=adapt_choices(), default="calibrate",
                    help="per person: 'calibrate' (default) = the daemon's ritual computation on "
                    "the person's ritual:<pose> trials (else their most open and most closed "
                    "samples): hand size by eq 19 and each sensor mapped onto the model's glove; "
                    "'recorded' = the hand_size_cm column if present (else the model's "
                    "default), no sensor map; 'size' = eq 19 alone (the paper's plain "
                    "calibration); 'none' = the model's default hand size for everyone (the "
                    "paper's system A)")  # fmt: skip
    ev.add_argument(
        "--hand-size",
        type=float,
        default=None,
        metavar="CM",
        help="use this hand size for every person (overrides --adapt)",
    )
    ev.add_argument(
        "--likelihood",
        choices=("paper", "normalised"),
        default=None,
        help="override the model's likelihood (eq 4 as written, or with log-det)",
    )
    ev.add_argument(
        "--point-aggregate",
        choices=("max", "logmeanexp"),
        default=None,
        help="override eq 5's max over sample points",
    )
    ev.add_argument(
        "--dip",
        choices=("paper", "fitted"),
        default=None,
        help="override the DIP rule (eq 1, or the model's fitted DIP(PIP) cubic)",
    )
    ev.add_argument(
        "--smooth",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="smooth the pattern ratios over time (exponential, time constant; "
        "0 = off, the paper's path)",
    )
    ev.add_argument(
        "--baseline-train",
        action="append",
        type=pathlib.Path,
        default=[],
        metavar="TRAIN",
        help="also score a per-joint cubic of each finger's own "
        "sensor fitted on this recording (repeatable; the issue's comparison)",
    )
    ev.set_defaults(func=_evaluate)


#: a joint's mean error beyond this (degrees) is no estimate of a hand: a model for another
#: glove, or recordings in other units
ABSURD_ERROR_DEG = 90.0


def _fail(command: str, err: Exception) -> int:
    """One line; exit 2 for bad input (a file that is missing, malformed or of the wrong kind),
    1 for a failure at run time (a write that failed, a fit that did not converge)."""
    print(f"glovectl {command}: {err}", file=sys.stderr)
    bad_input = isinstance(err, RecordingError | FileNotFoundError | IsADirectoryError) or (
        isinstance(err, ModelError | ValueError) and not isinstance(err, OSError)
    )
    return 2 if bad_input else 1


def _check_range(model: Any, trials: list[Any], name: str) -> None:
    """Refuse recordings whose sensor values lie outside the model's glove's raw range (5 %
    margin), as ``fit`` does: they are from another glove type."""
    lo, hi = float(model.raw_min), float(model.raw_max)
    margin = 0.05 * (hi - lo)
    for tr in trials:
        if tr.sensors.min() < lo - margin or tr.sensors.max() > hi + margin:
            raise ValueError(
                f"{tr.source or '<memory>'}: trial {tr.trial!r} has sensor values "
                f"{tr.sensors.min():g}..{tr.sensors.max():g}, outside the range [{lo:g}, "
                f"{hi:g}] of {name} (a {model.glove_type} model); fix: a model for the glove "
                "these recordings are from (--glove TYPE checks it)"
            )


def _model_path(text: str) -> pathlib.Path:
    """``--model``: a file, or a glove type naming its shipped model."""
    from gloved.estimator import default_model_path

    if text in GLOVE_TYPES and not pathlib.Path(text).exists():
        return pathlib.Path(str(default_model_path(text)))
    return pathlib.Path(text)


def _fit(args: argparse.Namespace) -> int:
    try:
        trials = read_recordings(args.files)
        options = FitOptions.from_args(args)
        model = fit_recordings(trials, args.glove, options, progress_label="fit")
        args.output.parent.mkdir(parents=True, exist_ok=True)
        model.save(args.output)
    except (RecordingError, ModelError, ValueError, OSError) as err:
        return _fail("fit", err)
    print(f"wrote {args.output}: {args.glove}, mode {model.mode}, "
          f"{model.n_patterns} patterns ({', '.join(model.pattern_names)}), "
          f"{model.n_persons} reference person(s), {model.n_points} sample points",
          file=sys.stderr)  # fmt: skip
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from gloved.estimator import Model

    try:
        model = Model.load(_model_path(args.model), glove_type=args.glove)
        trials = read_recordings(args.files)
        _check_range(model, trials, args.model)
        result = evaluate_model(
            model, trials, adapt=args.adapt, hand_size_cm=args.hand_size,
            likelihood=args.likelihood, point_aggregate=args.point_aggregate,
            dip_mode=args.dip, smooth_s=args.smooth, progress_label="evaluate",
            warn=lambda msg: print(f"glovectl evaluate: warning: {msg}", file=sys.stderr),
        )  # fmt: skip
        baseline = None
        if args.baseline_train:
            fitted = CubicBaseline.fit(read_recordings(args.baseline_train))
            baseline = score_predictor(trials, fitted.predict)
    except (RecordingError, ModelError, ValueError, OSError) as err:
        return _fail("evaluate", err)
    worst = int(result.per_joint.argmax())
    if result.per_joint[worst] > ABSURD_ERROR_DEG:
        print(
            f"glovectl evaluate: warning: mean error of {JOINT_NAMES[worst]} is "
            f"{result.per_joint[worst]:.1f}°, beyond what any joint bends: is {args.model} (a "
            f"{model.glove_type} model) for the glove these recordings are from? (--glove "
            "TYPE refuses a model for another glove type)",
            file=sys.stderr,
        )
    if args.json:
        doc = result.to_json()
        if baseline is not None:
            doc["baseline"] = baseline.to_json()
        json.dump(doc, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(table_iii(result, f"mean absolute error [degree], model {args.model}"))
        if baseline is not None:
            print()
            print(
                table_iii(
                    baseline,
                    "per-joint cubic baseline (own sensor), fitted on "
                    + ", ".join(map(str, args.baseline_train)),
                )
            )
    return 0
