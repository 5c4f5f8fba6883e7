"""Per-frame cost of the fit options beyond the paper: ``--improved`` models, whose
thumb CMC comes from all five sensors (the model's ``extra_coef``), against the shared improved
options (no ``extra_coef``). The options only rewrite coefficients, so the estimator's matrix keeps
its shape and a frame should cost the same.

``estimate_plain`` (the daemon's per-frame path, the target) and ``estimate`` (the same, as
numpy arrays, for library users). Models: 4 patterns x 50 points, one pooled person, fitted
on the generator (never real data).
Prints Markdown rows ``| benchmark | figure | target |``; run
``.venv/bin/python bench/bench_modelling_options.py``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # per-core figures, as bench_estimator

import dataclasses
import pathlib
import sys

import numpy as np

from gloved.estimator import Estimator
from gloved.modelling import generator as g
from gloved.modelling.fitting import FitOptions, fit_recordings

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from bench_estimator import single_frame  # the best-of-5 median of one call

PATTERNS = ["Standard", "Tripod", "Lateral Contact", "Parallel Ext"]
TARGET_US = 15.0


def main() -> None:
    for glove in ("5dt-ultra", "dg5-vhand"):
        recs = [dataclasses.replace(tr, person="pooled", hand_size_cm=None)
                for tr in g.generate(glove, PATTERNS, n_reps=3, rate_hz=30.0)]  # fmt: skip
        S = np.concatenate([tr.sensors for tr in recs])[:3000]
        for label, options in (
            ("shared improved", FitOptions.improved()),
            ("--improved (CMC from all five)", FitOptions.improved(glove)),
        ):
            model = fit_recordings(recs, glove, options)
            est = Estimator.from_model(model)
            load = os.getloadavg()[0]
            print(
                f"| estimate_plain() (the daemon's per-frame path) {glove} {label}, P=4 N=50 | "
                f"{single_frame(est, S, len(S), plain=True)[0]:.1f} µs median (load {load:.1f}) | "
                f"≤ {TARGET_US:g} µs |"
            )
            print(
                f"| estimate() (the same as numpy arrays) {glove} {label}, P=4 N=50 | "
                f"{single_frame(est, S, len(S))[0]:.1f} µs median | - |",
                flush=True,
            )


if __name__ == "__main__":
    main()
