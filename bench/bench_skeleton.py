"""The OpenXR hand skeleton (gloved.estimator.skeleton): time per frame.

Prints Markdown rows ``| benchmark | figure | target |`` (bench/run_all.py collects them).
Frames: 15 angles between an open hand and a fist, five pattern ratios named like the shipped
models' patterns, passed as a pose message carries them (a list of floats and a name -> ratio
map), through ``hand_skeleton`` (the cached model lookup included), one right and one left
hand. The 1-minute load average is printed with the figure: on this shared 2-core machine the
figure grows with it. Run: ``.venv/bin/python bench/bench_skeleton.py``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gc
import statistics
import sys
import time

import numpy as np

from gloved.estimator.skeleton import hand_skeleton

PATTERNS = ("scissors", "zip_tie", "screwdriver", "harness_tied", "harness_untied")
FIST = np.array([30, 40, 30, 90, 90, 60, 90, 90, 60, 90, 90, 60, 90, 90, 60], dtype=float)


def frames(n: int, seed: int = 0) -> list[tuple[list[float], dict[str, float]]]:
    rng = np.random.default_rng(seed)
    out = []
    for c in rng.uniform(0, 1, n):
        angles = (FIST * c + rng.normal(0, 3, 15)).tolist()
        w = rng.dirichlet(np.ones(len(PATTERNS)))
        out.append((angles, dict(zip(PATTERNS, w.tolist(), strict=True))))
    return out


def per_frame_us(hand: str, n: int = 20000, repeats: int = 5) -> tuple[float, float]:
    """Median and p99 of one call, microseconds (the best of ``repeats`` runs)."""
    data = frames(n)
    for a, r in data[:2000]:
        hand_skeleton(a, r, 18.0, hand)
    clock = time.perf_counter_ns
    best = (float("inf"), float("inf"))
    for _ in range(repeats):
        gc.disable()
        times = []
        for a, r in data:
            t0 = clock()
            hand_skeleton(a, r, 18.0, hand)
            times.append(clock() - t0)
        gc.enable()
        times.sort()
        med, p99 = statistics.median(times) / 1e3, times[int(0.99 * len(times))] / 1e3
        best = min(best, (med, p99))
    return best


def main() -> int:
    print("| benchmark | figure | target |")
    print("|---|---|---|")
    for hand in ("right", "left"):
        med, p99 = per_frame_us(hand)
        load = os.getloadavg()[0]
        print(
            f"| OpenXR skeleton, 26 joints, {hand} hand, median / p99 | {med:.1f} / "
            f"{p99:.1f} µs (load {load:.1f}) | ≤ 20 µs |",
            flush=True,
        )
    return 0  # a missed target is a figure in the table, not a failed run (run_all.py)


if __name__ == "__main__":
    sys.exit(main())
