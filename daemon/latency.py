"""Per-frame stage timings and the once-a-second latency report of one glove.

The reader calls :meth:`LatencyMonitor.record` with three ``CLOCK_MONOTONIC`` stamps per frame
(read, estimate done, put returned) — one tuple appended, nothing else on the frame path — and
:meth:`LatencyMonitor.due` / :meth:`LatencyMonitor.report` once per window; the stage durations
are computed in the report.
"""

from __future__ import annotations

import math
import time
from typing import Any

STAGES = ("estimate", "put", "total")


def percentile_nearest_rank(sorted_values: list[int], q: float) -> int:
    """The nearest-rank ``q``-quantile (0 < q ≤ 1) of an ascending list; 0 for an empty one."""
    if not sorted_values:
        return 0
    rank = max(1, math.ceil(q * len(sorted_values) - 1e-9))
    return sorted_values[min(rank, len(sorted_values)) - 1]


def stage_summary(values: list[int]) -> dict[str, int]:
    """``{"p50", "p99", "max"}`` of a list of nanosecond durations."""
    s = sorted(values)
    return {
        "p50": percentile_nearest_rank(s, 0.50),
        "p99": percentile_nearest_rank(s, 0.99),
        "max": s[-1] if s else 0,
    }


class LatencyMonitor:
    """Collects stage durations for one window and builds the ``/latency`` payload."""

    def __init__(self, window_s: float = 1.0, p99_bound_ns: int = 1_000_000) -> None:
        self.window_ns = int(window_s * 1e9)
        self.p99_bound_ns = int(p99_bound_ns)
        #: ``(t_read_ns, t_est_ns, t_put_ns)`` of each frame of the window
        self.stamps: list[tuple[int, int, int]] = []
        self.window_start_ns = time.monotonic_ns()
        self.last_warning: str | None = None

    def record(self, t_read_ns: int, t_est_ns: int, t_put_ns: int) -> None:
        self.stamps.append((t_read_ns, t_est_ns, t_put_ns))

    def due(self, now_ns: int) -> bool:
        return now_ns - self.window_start_ns >= self.window_ns

    def report(self, now_ns: int, nominal_hz: float | None) -> dict[str, Any]:
        """Summarise and reset the window. Keys: window_s, frames, rate_hz, nominal_hz, stages,
        p99_bound_ns, warning (the wire fields of docs/wire-contract.md § Latency)."""
        window_s = max(1e-9, (now_ns - self.window_start_ns) / 1e9)
        stamps = self.stamps
        frames = len(stamps)
        stages = {
            "estimate": stage_summary([e - r for r, e, _ in stamps]),
            "put": stage_summary([p - e for _, e, p in stamps]),
            "total": stage_summary([p - r for r, _, p in stamps]),
        }
        stamps.clear()
        self.window_start_ns = now_ns
        p99 = stages["total"]["p99"]
        warning = None
        if p99 > self.p99_bound_ns:
            warning = (
                f"latency p99 {p99 / 1e6:.3f} ms (read to put) is above the bound "
                f"{self.p99_bound_ns / 1e6:.3f} ms ([latency] p99_warn_ms)"
            )
        self.last_warning = warning
        return {
            "window_s": window_s,
            "frames": frames,
            "rate_hz": frames / window_s,
            "nominal_hz": None if nominal_hz is None else float(nominal_hz),
            "stages": stages,
            "p99_bound_ns": self.p99_bound_ns,
            "warning": warning,
        }
