"""Recordings → models → scores: the glue between the recording format and gloved.estimator.

- :func:`fit_recordings` turns :class:`~gloved.modelling.recording.RecordedTrial` s into the
  estimator's ``Trial`` s and calls :func:`gloved.estimator.fit_model` with the glove type's mode
  (5DT Ultra and LucidGloves: "two-joint", eq 2-3; DG5 VHand: "pip-only", eq 2 + 8-14), one
  pattern per distinct label (first appearance order) and the glove's raw range.
- :func:`evaluate_model` estimates every sample of every trial and scores it
  (:mod:`gloved.modelling.evaluate`), adapting the hand size per person like the paper's
  system B (``adapt="recorded"`` or ``"calibrate"``) or not at all (system A, ``"none"``).
- Options beyond the paper, all off by default: the fitted DIP(PIP) cubic instead
  of eq 1, the normalised likelihood (eq 4 with its log-det term), a soft maximum over sample
  points instead of eq 5's max, and exponential smoothing of the ratios over time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from gloved.estimator import (
    JOINT_NAMES,
    POSE_NAMES,
    CalibrationError,
    Estimator,
    Model,
    Trial,
    calibrate,
    calibrate_poses,
    core,
    fit_model,
)
from gloved.estimator.calibration import pose_angles

from .evaluate import FloatArray, Score, score
from .progress import Progress
from .recording import RecordedTrial
from .robust import constant_joints, cross_five, refit
from .sensors import sensor_spec

#: estimation mode of each glove type (seed paper: 5DT two-joint, DG5 PIP-only)
MODE_OF: dict[str, str] = {
    "5dt-ultra": "two-joint", "dg5-vhand": "pip-only", "lucidgloves": "two-joint",
}  # fmt: skip
ADAPT = ("recorded", "calibrate", "size", "none")
PERSONS = ("pooled", "size-proxy")
#: what ``--improved`` adds per glove type, beyond the shared options: chosen by greedy forward
#: selection, leave-one-subject-out on West & Hogan subjects 1-4 (all that shared/ has; the
#: project keeps subjects 5-7 out as its held-out test), 0.05 degree threshold
#: (``python -m gloved.modelling.select``; docs/modelling.md)
IMPROVED_BY_GLOVE: dict[str, dict[str, object]] = {
    "5dt-ultra": {"cross_five": 3.0, "guard": 0.1, "constant": ("little_dip",)},
    "dg5-vhand": {"unseen_all_five": 0.3, "hold": 1.0, "constant": ("thumb_ip",)},
}


def adapt_choices() -> tuple[str, ...]:
    return ADAPT


def glove_raw_range(glove_type: str) -> tuple[float, float]:
    """The raw range a model of this glove type accepts: the sensor model's clip range
    (DG5 VHand readings exceed its nominal 1000 on large hands)."""
    spec = sensor_spec(glove_type)
    return spec.raw_min, spec.raw_max


@dataclasses.dataclass(frozen=True)
class FitOptions:
    """Options of a fit. The dataclass defaults are the seed paper's method (:meth:`paper`);
    :meth:`improved` is the measured best, which ``glovectl fit`` and :func:`fit_recordings`
    use unless told otherwise."""

    n_points: int = 50
    dip_mode: str = "paper"
    likelihood: str = "paper"
    point_aggregate: str = "max"
    covariance: str = "box"
    reg_covar: float = 0.0
    size_pattern: str | None = None
    patterns: tuple[str, ...] | None = None
    # beyond the paper (modelling.robust.refit); all off = the paper's least squares
    borrow: float = 0.0
    loss: str = "l2"
    unseen_median: bool = False
    dip_on_estimate: bool = False
    hold: float = 0.0
    unseen_all_five: float = 0.0
    guard: float = 0.0
    cross_five: float = 0.0
    constant: tuple[str, ...] = ()
    # section VII with per-person fits (modelling.persons); "pooled" = one reference person
    persons: str = "pooled"
    shrink: float = 0.0

    @property
    def refits(self) -> bool:
        return (self.borrow > 0 or self.loss != "l2" or self.unseen_median
                or self.dip_on_estimate or self.hold > 0
                or self.unseen_all_five > 0 or self.guard > 0)  # fmt: skip

    @classmethod
    def improved(cls, glove_type: str | None = None, **changes: object) -> FitOptions:
        """The measured best of the options (docs/modelling.md): fitted DIP on the estimated
        PIP, other patterns' samples borrowed at weight 2, thumb CMC by its median; for a glove
        in :data:`IMPROVED_BY_GLOVE` also its extra options (5DT: the cross-finger correction,
        the guard and the little finger's DIP held at its training mean; DG5 VHand: thumb CMC
        from all five sensors, the hold, and the thumb IP held at its training mean). Chosen
        by leave-one-subject-out on West & Hogan subjects 1-4 (:mod:`gloved.modelling.select`)."""
        base = cls(dip_mode="fitted", borrow=2.0, unseen_median=True, dip_on_estimate=True)
        extra = IMPROVED_BY_GLOVE.get(glove_type or "", {})
        return dataclasses.replace(base, **{**extra, **changes})  # type: ignore[arg-type]

    @classmethod
    def paper(cls, **changes: object) -> FitOptions:
        """The seed paper's method as written (least squares, eq 1 DIP, eq 4-5 as given)."""
        return dataclasses.replace(cls(), **changes)  # type: ignore[arg-type]

    @staticmethod
    def add_arguments(parser: argparse.ArgumentParser) -> None:
        """``glovectl fit``'s options. Without ``--paper`` every option not given takes the
        measured best (:meth:`improved` for the glove type); with it, the paper's value."""
        parser.add_argument(
            "--paper",
            action="store_true",
            help="the seed paper's method as written (eq 1-7, least squares); "
            "default: the measured best (docs/modelling.md)",
        )
        parser.add_argument(
            "--points",
            type=int,
            default=None,
            metavar="N",
            help="sample points per pattern (default 50)",
        )
        parser.add_argument(
            "--dip",
            choices=("paper", "fitted"),
            default=None,
            help="DIP rule stored as the model's default: eq 1 (2/3 PIP) or the "
            "DIP(PIP) cubic fitted from the recordings (default: fitted; "
            "--paper: paper)",
        )
        parser.add_argument(
            "--likelihood",
            choices=("paper", "normalised"),
            default=None,
            help="eq 4 as written (default), or normalised with the log-det term",
        )
        parser.add_argument(
            "--point-aggregate",
            choices=("max", "logmeanexp"),
            default=None,
            help="eq 5's max over sample points (default), or a soft maximum",
        )
        parser.add_argument(
            "--covariance",
            choices=("box", "pooled", "per-person"),
            default=None,
            help="share covariances where Box's M allows (the paper, default)",
        )
        parser.add_argument(
            "--reg-covar",
            type=float,
            default=None,
            metavar="UNITS2",
            help="added to every covariance's diagonal (raw units squared)",
        )
        parser.add_argument(
            "--size-pattern",
            default=None,
            metavar="LABEL",
            help="the closed-hand pattern for eq 19 (default: the first)",
        )
        parser.add_argument(
            "--patterns",
            default=None,
            metavar="A,B,...",
            help="only these pattern labels, in this order",
        )
        group = parser.add_argument_group(
            "beyond the paper (the defaults are the measured best per glove type; --paper "
            "turns every one off)"
        )
        group.add_argument(
            "--improved",
            action="store_true",
            help="kept for old scripts: the default now (--dip fitted --borrow 2 "
            "--unseen-median --dip-on-estimate, plus --cross-five 3 --guard 0.1 "
            "--constant little_dip (5DT), "
            "--unseen-all-five 0.3 --hold 1 --constant thumb_ip (DG5))",
        )
        group.add_argument(
            "--borrow",
            type=float,
            default=None,
            metavar="W",
            help="weight of the other patterns' samples in each pattern's curves "
            "(keeps extrapolated cubics sane; 0 = paper)",
        )
        group.add_argument(
            "--loss",
            choices=("l2", "l1"),
            default=None,
            help="least squares (paper, default) or least absolute deviations",
        )
        group.add_argument(
            "--unseen-median",
            action=argparse.BooleanOptionalAction,
            default=None,
            help="thumb CMC (seen by no sensor) = its median per pattern",
        )
        group.add_argument(
            "--unseen-all-five",
            type=float,
            default=None,
            metavar="RIDGE",
            help="thumb CMC (seen by no sensor) = a ridge-regularised additive "
            "cubic of all five sensors (RIDGE > 0, e.g. 0.3; 0 = off)",
        )
        group.add_argument(
            "--guard",
            type=float,
            default=None,
            metavar="W",
            help="weight of clamped guard points over the glove's raw range in "
            "every cubic (tames extrapolation; e.g. 0.1; 0 = off)",
        )
        group.add_argument(
            "--cross-five",
            type=float,
            default=None,
            metavar="RIDGE",
            help="add to every MCP and DIP (thumb CMC and IP) an additive cubic of all "
            "five sensors fitted on the model's residual (RIDGE > 0, e.g. 3; 0 = off)",
        )
        group.add_argument(
            "--constant",
            default=None,
            metavar="JOINT,...",
            help="joints held at their training mean whatever the sensors say (e.g. "
            "thumb_ip; '' = none): for a joint that does not carry over to new people",
        )
        group.add_argument(
            "--dip-on-estimate",
            action=argparse.BooleanOptionalAction,
            default=None,
            help="fit DIP on the estimated PIP instead of the true PIP",
        )
        group.add_argument(
            "--hold",
            type=float,
            default=None,
            metavar="W",
            help="weight of each trial's static hold (after its most-closed "
            "sample) in the curves (0 = paper: the closing part only)",
        )
        group.add_argument(
            "--persons",
            choices=PERSONS,
            default=None,
            help="pooled (default): all trials one reference person unless every "
            "trial has a hand_size_cm; size-proxy: each `person` its own "
            "reference person at a hand size proxy from its closed-hand S_total "
            "(eq 19-25; evaluate with --adapt size or calibrate)",
        )
        group.add_argument("--shrink", type=float, default=None, metavar="W",
                           help="with --persons size-proxy: each person's curves moved a "
                           "fraction W (0-1) towards the pooled person's")  # fmt: skip

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FitOptions:
        """The options of a parsed command line (see :meth:`add_arguments`)."""
        if args.paper and args.improved:
            raise ValueError("--paper and --improved contradict each other; give one")
        base = cls.paper() if args.paper else cls.improved(getattr(args, "glove", None))
        given = {
            "n_points": args.points, "dip_mode": args.dip, "likelihood": args.likelihood,
            "point_aggregate": args.point_aggregate, "covariance": args.covariance,
            "reg_covar": args.reg_covar, "size_pattern": args.size_pattern,
            "patterns": (tuple(p.strip() for p in args.patterns.split(","))
                         if args.patterns else None),
            "borrow": args.borrow, "loss": args.loss, "unseen_median": args.unseen_median,
            "dip_on_estimate": args.dip_on_estimate, "hold": args.hold,
            "unseen_all_five": args.unseen_all_five, "guard": args.guard,
            "cross_five": args.cross_five,
            "constant": (tuple(j.strip() for j in args.constant.split(",") if j.strip())
                         if args.constant is not None else None),
            "persons": args.persons, "shrink": args.shrink,
        }  # fmt: skip
        return dataclasses.replace(base, **{k: v for k, v in given.items() if v is not None})


def to_estimator_trials(trials: Sequence[RecordedTrial]) -> list[Trial]:
    """The estimator's ``Trial`` s (one per recorded trial; trimming is the fit's job)."""
    return [Trial(pattern=tr.pattern, sensors=tr.sensors, angles=tr.angles, person=tr.person,
                  hand_size_cm=tr.hand_size_cm, t=tr.t, name=f"{tr.source}: trial {tr.trial!r}")
            for tr in trials]  # fmt: skip


def fit_recordings(trials: Sequence[RecordedTrial], glove_type: str,
                   options: FitOptions | None = None,
                   progress_label: str | None = None) -> Model:  # fmt: skip
    """Fit a model of ``glove_type`` from recorded trials (see the module docstring).

    ``options.persons == "size-proxy"``: each ``person`` becomes its own reference person at a
    hand size proxy (:func:`gloved.modelling.persons.with_size_proxy`), its curves optionally
    shrunk towards the pooled person's (``options.shrink``)."""
    options = options or FitOptions.improved(glove_type)
    if options.persons not in PERSONS:
        raise ValueError(f"persons must be one of {PERSONS}, got {options.persons!r}")
    if not 0.0 <= options.shrink <= 1.0:
        raise ValueError(f"--shrink must be in [0, 1], got {options.shrink}")
    unknown = sorted(set(options.constant) - set(JOINT_NAMES))
    if unknown:
        raise ValueError(f"--constant: unknown joint {', '.join(unknown)}; the joints are "
                         f"{', '.join(JOINT_NAMES)}")  # fmt: skip
    if options.persons == "size-proxy":
        from .persons import fit_size_proxy  # persons imports this module

        return fit_size_proxy(trials, glove_type, options, progress_label)
    return fit_as_given(trials, glove_type, options, progress_label)


def fit_as_given(trials: Sequence[RecordedTrial], glove_type: str, options: FitOptions,
                 progress_label: str | None = None) -> Model:  # fmt: skip
    """:func:`fit_recordings` with the trials' persons and hand sizes as they are (no
    ``options.persons`` handling): the estimator's fit, then the refit options."""
    if glove_type not in MODE_OF:
        raise ValueError(f"unknown glove type {glove_type!r}; choose one of {', '.join(MODE_OF)}")
    ritual = [tr for tr in trials if is_ritual(tr)]
    chosen = [tr for tr in trials if not is_ritual(tr)]
    if not chosen:
        raise ValueError("the recordings hold only ritual:<pose> trials; a fit needs motions")
    if options.patterns is not None:
        missing = set(options.patterns) - {tr.pattern for tr in chosen}
        if missing:
            raise ValueError(f"--patterns: no trials of {', '.join(sorted(missing))}")
        chosen = [tr for tr in chosen if tr.pattern in options.patterns]
    lo, hi = glove_raw_range(glove_type)
    margin = 0.05 * (hi - lo)
    for tr in chosen:
        if tr.sensors.min() < lo - margin or tr.sensors.max() > hi + margin:
            raise ValueError(
                f"{tr.source or '<memory>'}: trial {tr.trial!r} has sensor values "
                f"{tr.sensors.min():g}..{tr.sensors.max():g}, outside the {glove_type} range "
                f"[{lo:g}, {hi:g}]: wrong --glove for this recording?"
            )
    steps = 2 if options.refits else 1
    with Progress(progress_label or "fit", steps,
                  enabled=None if progress_label else False) as bar:  # fmt: skip
        est_trials = to_estimator_trials(chosen)
        model = fit_model(
            est_trials, glove_type, MODE_OF[glove_type], options.n_points,
            patterns=options.patterns, raw_min=lo, raw_max=hi, covariance=options.covariance,
            reg_covar=options.reg_covar, dip_mode=options.dip_mode,
            likelihood=options.likelihood, point_aggregate=options.point_aggregate,
            size_pattern=options.size_pattern,
        )  # fmt: skip
        bar.advance(1)
        if options.refits:
            model = refit(model, est_trials, loss=options.loss, borrow=options.borrow,
                          unseen_median=options.unseen_median,
                          dip_on_estimate=options.dip_on_estimate,
                          hold=options.hold,
                          unseen_all_five=options.unseen_all_five,
                          guard=options.guard)  # fmt: skip
            info = json.loads(model.fit_info)
            info["refit"] = {"loss": options.loss, "borrow": options.borrow,
                             "unseen_median": options.unseen_median,
                             "dip_on_estimate": options.dip_on_estimate,
                             "hold": options.hold,
                             "unseen_all_five": options.unseen_all_five,
                             "guard": options.guard}  # fmt: skip
            model = model.replace(fit_info=json.dumps(info, sort_keys=True))
            bar.advance(1)
    if options.cross_five > 0:
        model = cross_five(model, est_trials, options.cross_five)
        model = _note(model, cross_five=options.cross_five)
    if options.constant:
        mean = np.concatenate([tr.angles for tr in chosen]).mean(axis=0)
        model = constant_joints(model, [JOINT_NAMES.index(j) for j in options.constant], mean)
        model = _note(model, constant=list(options.constant))
    model = model.replace(ritual_reference=ritual_reference(chosen, ritual))
    S = np.concatenate([tr.sensors for tr in chosen])
    return model.replace(confidence_scale=confidence_scale(model, S))


def _note(model: Model, **items: Any) -> Model:
    info = json.loads(model.fit_info)
    info.update(items)
    return model.replace(fit_info=json.dumps(info, sort_keys=True))


def confidence_scale(model: Model, S: FloatArray, max_frames: int = 4000) -> float:
    """The model's ``confidence_scale``: the median, over training frames S (n, 5), of the
    Mahalanobis distance to the most likely sample point, over the median of the chi-square
    distribution with that point's rank, so that a typical training frame has confidence 0.5
    (the plain chi-square gives nearly 0 on real motion: the sample points' covariances are
    tighter than the spread of the motions between them)."""
    from scipy.stats import chi2

    est = Estimator.from_model(model)
    step = max(1, S.shape[0] // max_frames)
    X = np.asarray(S[::step], dtype=np.float64)
    best = np.full(X.shape[0], np.inf)
    rank = np.zeros(X.shape[0], dtype=np.int64)
    for start in range(0, X.shape[0], 500):
        d = core.mahalanobis(X[start : start + 500], est.params.mu, est.sigma_pinv)
        flat = d.reshape(d.shape[0], -1)
        k = flat.argmin(axis=1)
        best[start : start + 500] = flat[np.arange(flat.shape[0]), k]
        rank[start : start + 500] = est.rank.reshape(-1)[k]
    scale = float(np.median(best) / chi2.ppf(0.5, max(1, int(np.median(rank)))))
    return max(scale, 1e-9) if np.isfinite(scale) else 1.0


RITUAL_PREFIX = "ritual:"


def is_ritual(trial: RecordedTrial) -> bool:
    """A calibration ritual's held pose (``pattern`` = ``ritual:<pose>``), not a motion."""
    return trial.pattern.startswith(RITUAL_PREFIX)


def pose_readings(trials: Sequence[RecordedTrial]) -> dict[str, FloatArray]:
    """{pose: reading (5,)} of one person's ``ritual:<pose>`` trials: the median over each
    trial's samples, averaged over the trials of a pose."""
    out: dict[str, list[FloatArray]] = {}
    for tr in trials:
        if is_ritual(tr):
            out.setdefault(tr.pattern[len(RITUAL_PREFIX) :], []).append(
                np.median(tr.sensors, axis=0)
            )
    return {k: np.mean(np.stack(v), axis=0) for k, v in out.items()}


def motion_extremes(trials: Sequence[RecordedTrial], share: float = 0.01
                    ) -> dict[str, FloatArray]:  # fmt: skip
    """A ritual's open hand and fist taken from motions where a recording has no ritual: the
    mean reading of the ``share`` of samples with the smallest and with the largest sensor
    total (the most open and the most closed hand of that person)."""
    S = np.concatenate([tr.sensors for tr in trials if not is_ritual(tr)])
    order = np.argsort(S.sum(axis=1))
    k = max(1, round(share * S.shape[0]))
    return {"open": S[order[:k]].mean(axis=0), "fist": S[order[-k:]].mean(axis=0)}


def ritual_reference(motions: Sequence[RecordedTrial], ritual: Sequence[RecordedTrial]
                     ) -> FloatArray:  # fmt: skip
    """The training glove's reading of each ritual pose (R, 5), what a user's ritual is mapped
    onto: the recorded ``ritual:<pose>`` trials where there are some (averaged over people),
    else a per-sensor straight line of the reading on the 15 angles, fitted on every sample of
    the motions (ridge-regularised) and evaluated at the poses' target angles."""
    A = np.concatenate([tr.angles for tr in motions])
    S = np.concatenate([tr.sensors for tr in motions])
    X = np.column_stack([A, np.ones(A.shape[0])])
    ridge = 1e-3 * float(np.trace(X.T @ X)) / X.shape[1] * np.eye(X.shape[1])
    ridge[-1, -1] = 0.0
    W = np.linalg.solve(X.T @ X + ridge, X.T @ S)  # (16, 5)
    targets = pose_angles()
    ref = np.column_stack([targets, np.ones(targets.shape[0])]) @ W
    groups: dict[str, list[RecordedTrial]] = {}
    for tr in ritual:
        groups.setdefault(tr.person, []).append(tr)
    held: dict[str, list[FloatArray]] = {}
    for mine in groups.values():
        for name, v in pose_readings(mine).items():
            held.setdefault(name, []).append(v)
    for i, name in enumerate(POSE_NAMES):
        if name in held:
            ref[i] = np.mean(np.stack(held[name]), axis=0)
    return np.asarray(ref, dtype=np.float64)


def size_pattern_of(model: Model) -> str:
    """The pattern whose closed hand gives S_total for eq 19 (the fit's ``size_pattern``)."""
    name = json.loads(model.fit_info).get("size_pattern")
    return str(name) if name in model.pattern_names else model.pattern_names[0]


def person_calibration_frames(trials: Sequence[RecordedTrial], closed_pattern: str | None = None
                              ) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """(neutral (5,), closed (5,)) readings of one person, the ritual's two poses: the median
    first (open) sample of all trials, and the mean over the ``closed_pattern`` trials (all trials
    when None or absent) of each trial's most-closed sample (largest raw total)."""
    neutral = np.median(np.stack([tr.sensors[0] for tr in trials]), axis=0)
    fists = [tr for tr in trials if tr.pattern == closed_pattern] or list(trials)
    closed = np.mean(np.stack([tr.sensors[int(np.argmax(tr.sensors.sum(axis=1)))]
                               for tr in fists]), axis=0)  # fmt: skip
    return neutral, closed


def estimate_trials(
    est: Estimator, trials: Sequence[RecordedTrial], smooth_s: float = 0.0,
    bar: Progress | None = None,
) -> tuple[list[FloatArray], list[FloatArray]]:  # fmt: skip
    """Estimated angles (n_k, 15) and ratios (n_k, P) for each trial; ``smooth_s`` > 0: the
    ratios smoothed exponentially over the trial's time stamps with that time constant (s),
    by the estimator's own ratio smoothing (each frame blends with the one before it by
    ``exp(-dt / smooth_s)``)."""
    angles, ratios = [], []
    for tr in trials:
        smoothing = None
        if smooth_s > 0:
            smoothing = np.exp(-np.diff(tr.t, prepend=tr.t[0]) / smooth_s)
            smoothing[0] = 0.0  # the trial's first frame starts the stream
        b = est.estimate_batch(tr.sensors, smoothing)
        angles.append(b.angles)
        ratios.append(b.ratios)
        if bar is not None:
            bar.advance(tr.n_samples)
    return angles, ratios


def person_calibration(model: Model, trials: Sequence[RecordedTrial], warn: Any = None) -> Any:
    """One person's calibration as the daemon's ritual computes it
    (:func:`gloved.estimator.calibrate_poses`, the same function): from their ``ritual:<pose>``
    trials, or where they have none (or no fist and open hand among them), or where the ritual
    refuses their poses (``warn(message)`` is told why: a user would have been asked again), from
    the most open and most closed samples of their motions (:func:`motion_extremes`; for a model
    of several reference people, the paper's first samples and the size pattern's fist)."""
    readings = pose_readings(trials)
    unknown = sorted(set(readings) - set(POSE_NAMES))
    if unknown:
        if warn is not None:
            warn(
                f"{trials[0].person}: ritual pose(s) {', '.join(unknown)} are not the ritual's "
                f"({', '.join(POSE_NAMES)}); ignored"
            )
        readings = {k: v for k, v in readings.items() if k in POSE_NAMES}
    if "open" in readings and "fist" in readings:
        try:
            return calibrate_poses(model, readings)
        except CalibrationError as err:
            if warn is not None:
                warn(
                    f"{trials[0].person}: the ritual's poses were refused ({err}); calibrating "
                    "from the most open and most closed samples of the motions instead"
                )
        readings = {}
    if model.n_persons > 1:  # the paper's ritual: first samples, the size pattern's fist
        motions = [tr for tr in trials if not is_ritual(tr)]
        neutral, closed = person_calibration_frames(motions, size_pattern_of(model))
        extremes = {"open": neutral, "fist": closed}
    else:
        extremes = motion_extremes(trials)
    # motions need not bend every finger fully: only the whole-hand checks apply
    return calibrate_poses(model, {**readings, **extremes}, check_sensors=False)


def evaluate_model(model: Model, trials: Sequence[RecordedTrial], *, adapt: str = "recorded",
                   hand_size_cm: float | None = None, likelihood: str | None = None,
                   point_aggregate: str | None = None, dip_mode: str | None = None,
                   smooth_s: float = 0.0, progress_label: str | None = None,
                   warn: Any = None) -> Score:  # fmt: skip
    """Estimate every sample of ``trials`` with ``model`` and score it (Table III figures).

    ``ritual:<pose>`` trials are calibration input only, never scored. Hand size and glove
    correction per person: ``hand_size_cm`` if given; else ``adapt="calibrate"`` (what the
    daemon does, and ``glovectl evaluate``'s default) runs the ritual's computation on the
    person's ritual poses (:func:`person_calibration`); ``"recorded"`` (this function's default,
    for comparisons on one glove unit) uses the trials' ``hand_size_cm`` (the model's default
    when absent); ``"size"`` the paper's plain eq 19 from the person's first and
    most-closed samples; ``"none"`` the model's default for everyone (system A). A person whose
    ritual is refused is scored unadapted, with ``warn(message)`` told why.
    """
    if adapt not in ADAPT:
        raise ValueError(f"adapt must be one of {ADAPT}, got {adapt!r}")
    groups: dict[str, list[RecordedTrial]] = {}
    for tr in trials:
        groups.setdefault(tr.person, []).append(tr)
    ordered: list[RecordedTrial] = []
    angles: list[FloatArray] = []
    ratios: list[FloatArray] = []
    total = sum(tr.n_samples for tr in trials if not is_ritual(tr))
    label = progress_label or "evaluate"
    with Progress(label, total, enabled=None if progress_label else False) as bar:
        for person, everything in groups.items():
            mine = [tr for tr in everything if not is_ritual(tr)]
            if not mine:
                continue
            h: float | None = hand_size_cm
            offset = gain = None
            if h is None and adapt == "recorded":
                h = mine[0].hand_size_cm
            elif h is None and adapt == "size":
                cal = calibrate(model, *person_calibration_frames(mine, size_pattern_of(model)),
                                use_offset=False)  # fmt: skip
                h = cal.h_size_cm
            elif h is None and adapt == "calibrate":
                try:
                    cal = person_calibration(model, everything, warn)
                    h, gain, offset = cal.h_size_cm, cal.gain, cal.offset
                except CalibrationError as err:
                    if warn is not None:
                        warn(f"person {person}: calibration refused ({err}); scored unadapted")
            est = Estimator.from_model(model, hand_size_cm=h, offset=offset, gain=gain,
                                       likelihood=likelihood, point_aggregate=point_aggregate,
                                       dip_mode=dip_mode)  # fmt: skip
            a, r = estimate_trials(est, mine, smooth_s, bar)
            ordered.extend(mine)
            angles.extend(a)
            ratios.extend(r)
    return score(ordered, angles, ratios, model.pattern_names)
