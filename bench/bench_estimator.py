"""Estimator benchmarks: single frame, batch, model load.

Prints Markdown rows ``| benchmark | figure | target |`` (bench/run_all.py collects them).
First the shipped models (``gloved/models/*.npz``, 5 patterns x 50 sample points, fitted
DIP): ``estimate_plain`` (the daemon's per-frame path) warm, and after 10 ms asleep before
each call, the state a reader at 100 Hz finds its caches in; the targets are on these.
Then models of 4 patterns x 50 points fitted from the synthetic generator
(gloved.estimator.synthetic), one reference person and three (hand-size interpolation).
Frames are drawn along the fitted trajectories with noise, so the likelihoods are realistic.
Run: ``.venv/bin/python bench/bench_estimator.py``.
"""

from __future__ import annotations

import os

# One BLAS thread: the figures are per core. On this 2-core machine, shared with other jobs, a
# multi-threaded OpenBLAS makes the batch figure swing by 5x with the load; set
# OPENBLAS_NUM_THREADS yourself to measure otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gc
import math
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np

from gloved.estimator import Estimator, Model, core, fit_model
from gloved.estimator.synthetic import make_truth, synthetic_trials

PERSONS = (("small", 16.5), ("mid", 18.0), ("large", 20.5))


def build(mode: str) -> Model:
    truth = make_truth(4, seed=0)
    trials = synthetic_trials(
        truth, mode, reps=10, n_samples=80, persons=PERSONS, dip="cubic", noise=4.0
    )
    return fit_model(trials, "5dt-ultra", mode, n_points=50)


def frames(model: Model, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    mu = model.mu[1].reshape(-1, 5)
    return np.clip(mu[rng.integers(0, len(mu), n)] + rng.normal(0, 30.0, (n, 5)), 0, 4095)


def single_frame(
    est: Estimator, S: np.ndarray, calls: int = 40000, plain: bool = False
) -> tuple[float, float]:
    """Median and p99 in microseconds of est.estimate (``plain``: est.estimate_plain, the
    daemon's path) over ``calls`` frames (5 repeats' best)."""
    fn = est.estimate_plain if plain else est.estimate
    for s in S[:2000]:
        fn(s)
    rows = [tuple(s) for s in S[:calls].tolist()]  # drivers give Frame.raw as a float tuple
    best_med, best_p99 = float("inf"), float("inf")
    clock = time.perf_counter_ns
    for _ in range(5):
        gc.disable()
        times = []
        for s in rows:
            t0 = clock()
            fn(s)
            times.append(clock() - t0)
        gc.enable()
        times.sort()
        best_med = min(best_med, times[len(times) // 2] / 1e3)
        best_p99 = min(best_p99, times[int(len(times) * 0.99)] / 1e3)
    return best_med, best_p99


def after_idle(
    est: Estimator, S: np.ndarray, calls: int = 500, idle_s: float = 0.01, plain: bool = True
) -> tuple[float, float]:
    """Median and p99 in microseconds of est.estimate_plain (else est.estimate and its lists,
    what the daemon did before) when each call follows ``idle_s`` asleep, as a reader thread's
    does between frames at 100 Hz (its caches gone cold)."""

    def fn(s: tuple[float, ...]) -> object:
        if plain:
            return est.estimate_plain(s)
        e = est.estimate(s)
        return e.angles.tolist(), e.ratios.tolist()

    rows = [tuple(s) for s in S[:calls].tolist()]
    clock = time.perf_counter_ns
    times = []
    for s in rows:
        time.sleep(idle_s)
        t0 = clock()
        fn(s)
        times.append(clock() - t0)
    times.sort()
    return times[len(times) // 2] / 1e3, times[int(len(times) * 0.99)] / 1e3


def batch(est: Estimator, S: np.ndarray) -> float:
    est.estimate_batch(S[:1000])
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        est.estimate_batch(S)
        best = min(best, time.perf_counter() - t0)
    return len(S) / best


def load_ms(model: Model) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "m.npz"
        model.save(path)
        Model.load(path)
        times = []
        for _ in range(20):
            t0 = time.perf_counter()
            Model.load(path)
            times.append(time.perf_counter() - t0)
        return statistics.median(times) * 1e3


def from_model_ms(model: Model) -> float:
    times = []
    for _ in range(10):
        t0 = time.perf_counter()
        Estimator.from_model(model, hand_size_cm=19.0)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def shipped() -> None:
    """Rows for the shipped models: estimate_plain warm and after 10 ms asleep, the compiled
    path (the default) and, for comparison, the numpy closures it replaced
    (``GLOVED_ESTIMATOR_KERNEL=numpy``)."""
    root = pathlib.Path(__file__).resolve().parents[1] / "gloved" / "models"
    for path in sorted(root.glob("*.npz")):
        model = Model.load(path)
        span = model.raw_max - model.raw_min
        for kernel in ("compiled", "numpy"):
            os.environ[core.KERNEL_ENV] = kernel
            est = Estimator.from_model(model)
            del os.environ[core.KERNEL_ENV]
            if kernel == "compiled" and core.kernel is None:
                print(f"| estimator: compiled path, shipped {path.stem} | not built | - |")
                continue
            mu = est.params.mu.reshape(-1, 5)
            rng = np.random.default_rng(0)
            near = mu[rng.integers(0, len(mu), 40_000)] + rng.normal(0, 0.03 * span, (40_000, 5))
            S = np.clip(near, model.raw_min, model.raw_max)
            shape = f"{est.P}x{est.N}, {est.dip_mode} DIP, {kernel}"
            med, p99 = single_frame(est, S, plain=True)
            load = os.getloadavg()[0]
            target = "≤ 15 µs median" if kernel == "compiled" else "-"
            print(
                f"| estimator: estimate_plain() warm, shipped {path.stem} ({shape}), median / "
                f"p99 (load {load:.1f}) | {med:.1f} / {p99:.1f} µs | {target} |",
                flush=True,
            )
            med, p99 = after_idle(est, S, calls=1000)
            load = os.getloadavg()[0]
            target = "≤ 50 µs median" if kernel == "compiled" else "-"
            print(
                f"| estimator: estimate_plain() after 10 ms asleep, shipped {path.stem} "
                f"({kernel}), median / p99 (load {load:.1f}) | {med:.1f} / {p99:.1f} µs | "
                f"{target} |",
                flush=True,
            )


def wake_floor(calls: int = 400, idle_s: float = 0.01) -> None:
    """Rows for what any code pays on this machine after ``idle_s`` asleep, the estimate's
    floor: the same few steps warm and right after the sleep (the CPU's caches, TLB and branch
    history gone to other work or to the idle state), median of ``calls`` each."""
    ll = np.zeros(250)
    M = np.random.default_rng(0).normal(size=(250, 21))
    F = np.ones(21)
    exp = math.exp
    clock = time.perf_counter_ns
    steps = {
        "two clock reads": lambda: None,
        "five math.exp": lambda: (exp(0.1), exp(0.2), exp(0.3), exp(0.4), exp(0.5)),
        "one np.dot (250x21 matrix, vector, out=)": lambda: np.dot(M, F, ll),
    }
    for name, fn in steps.items():
        warm, cold = [], []
        for _ in range(calls):
            t0 = clock()
            fn()
            warm.append(clock() - t0)
        for _ in range(calls):
            time.sleep(idle_s)
            t0 = clock()
            fn()
            cold.append(clock() - t0)
        load = os.getloadavg()[0]
        print(
            f"| wake penalty of this machine: {name}, warm / after {idle_s * 1e3:g} ms asleep, "
            f"median (load {load:.1f}) | {statistics.median(warm) / 1e3:.2f} / "
            f"{statistics.median(cold) / 1e3:.1f} µs | - |",
            flush=True,
        )


def main() -> int:
    print("| benchmark | figure | target |")
    print("|---|---|---|")
    wake_floor()
    shipped()
    rows = []
    for mode in ("two-joint", "pip-only"):
        model = build(mode)
        S = frames(model, 200_000)
        est = Estimator.from_model(model, hand_size_cm=19.0)
        med, p99 = single_frame(est, S)
        rows.append(
            (f"estimator: estimate() one frame, {mode}, 4x50, median", f"{med:.1f} µs", "<= 15 µs")
        )
        rows.append(
            (f"estimator: estimate() one frame, {mode}, 4x50, p99", f"{p99:.1f} µs", "<= 50 µs")
        )
        med, p99 = single_frame(est, S, plain=True)
        rows.append(
            (
                f"estimator: estimate_plain() one frame (the daemon's), {mode}, 4x50, median / p99",
                f"{med:.1f} / {p99:.1f} µs",
                "-",
            )
        )
        for plain, name in ((True, "estimate_plain()"), (False, "estimate() + tolist()")):
            med, p99 = after_idle(est, S, plain=plain)
            rows.append(
                (
                    f"estimator: {name} after 10 ms asleep (as at 100 Hz), {mode}, median / p99",
                    f"{med:.1f} / {p99:.1f} µs",
                    "-",
                )
            )
        fps = batch(est, S)
        threads = os.environ.get("OPENBLAS_NUM_THREADS", "?")
        rows.append(
            (
                f"estimator: estimate_batch(), {mode}, 4x50, {threads} BLAS thread(s)",
                f"{fps:,.0f} frames/s",
                ">= 500,000 frames/s",
            )
        )
        if mode == "two-joint":
            est_fit = Estimator.from_model(
                model, hand_size_cm=19.0, dip_mode="fitted", likelihood="normalised"
            )
            med, p99 = single_frame(est_fit, S)
            rows.append(
                (
                    "estimator: estimate() one frame, two-joint, fitted DIP + normalised, "
                    "median / p99",
                    f"{med:.1f} / {p99:.1f} µs",
                    "-",
                )
            )
            rows.append(
                ("estimator: Model.load (4x50, 3 people)", f"{load_ms(model):.1f} ms", "<= 50 ms")
            )
            rows.append(
                (
                    "estimator: Estimator.from_model (precompute)",
                    f"{from_model_ms(model):.1f} ms",
                    "-",
                )
            )
        for r in rows:
            print(f"| {r[0]} | {r[1]} | {r[2]} |", flush=True)
        rows.clear()
    return 0


if __name__ == "__main__":
    sys.exit(main())
