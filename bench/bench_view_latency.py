"""Read → page: from the daemon's read of a frame to a page of ``glovectl view`` receiving it.

Prints Markdown rows ``| benchmark | figure | target |`` (bench/run_all.py collects them).
A fake VHand on a real pty (its own process), gloved on it, ``glovectl view`` (its own process)
and, in this process, a WebSocket client (the ``websockets`` library) standing in for the
browser page: it reads ``ws://127.0.0.1:<port>/ws?poses=latest`` as the page does (each
glove's newest pose whenever the connection can take one), then ``/ws`` (every pose), and
takes, for every
``pose`` message, the time it received it (CLOCK_MONOTONIC) minus the pose's ``t_mono_ns``
(CLOCK_MONOTONIC of the read, same host). What a browser adds on top (its own WebSocket and
JSON parse, then up to one display frame before drawing) is not in the figure. Also the split
at the view: ``t_view_ns`` (the view's receive from Zenoh) − ``t_mono_ns``.
Run: ``.venv/bin/python bench/bench_view_latency.py [--seconds 10] [--rates 100,1000]``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time
from typing import Any

from gloved.testing import percentile, serve_fake_vhand, start_fake_and_daemon, stop_process

ROOT = pathlib.Path(__file__).resolve().parents[1]


def measure(rate: float, seconds: float, tmp: pathlib.Path, query: str) -> dict[str, Any]:
    from websockets.sync.client import connect

    from gloved.testing import free_port

    ep = f"tcp/127.0.0.1:{free_port()}"
    (tmp / "gloved.toml").write_text(f"[zenoh]\nlisten = {json.dumps([ep])}\n")
    fake, daemon = start_fake_and_daemon(
        __file__, rate, tmp / "gloved.toml", tmp / "profiles", ROOT
    )
    view = subprocess.Popen(
        [sys.executable, "-m", "gloved.cli.glovectl", "view", "--port", "0", "--connect", ep],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    page: list[float] = []
    hop: list[float] = []
    seqs: list[int] = []
    try:
        assert view.stdout is not None
        line = view.stdout.readline()
        m = re.search(r"ws://127\.0\.0\.1:(\d+)/ws", line)
        if not m:
            raise RuntimeError(f"glovectl view did not start: {line!r}")
        with connect(f"ws://127.0.0.1:{m.group(1)}/ws{query}", max_size=1 << 22) as ws:
            t_end = None
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                msg = json.loads(ws.recv(timeout=30))
                now = time.monotonic_ns()
                if msg.get("type") != "pose":
                    continue
                if t_end is None:  # the first pose: a second to warm, then measure
                    t_end = time.monotonic() + 1.0 + seconds
                    t_start = time.monotonic() + 1.0
                    deadline = t_end
                    continue
                if time.monotonic() < t_start:
                    continue
                page.append((now - msg["t_mono_ns"]) / 1e6)
                hop.append((msg["t_view_ns"] - msg["t_mono_ns"]) / 1e6)
                seqs.append(msg["seq"])
    finally:
        stop_process(view)
        stop_process(daemon)
        stop_process(fake)
    if not page:
        raise RuntimeError("no pose reached the page")
    gaps = sum(b - a - 1 for a, b in itertools.pairwise(seqs) if b > a)
    return {
        "n": len(page),
        "gaps": gaps,
        "p50": percentile(page, 0.5),
        "p99": percentile(page, 0.99),
        "hop50": percentile(hop, 0.5),
        "hop99": percentile(hop, 0.99),
        "load": os.getloadavg()[0],
    }


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--fake", type=float, help=argparse.SUPPRESS)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--rates", default="100,1000")
    args = p.parse_args()
    if args.fake:
        return serve_fake_vhand(args.fake, 0x44)
    print("| benchmark | figure | target |")
    print("|---|---|---|")
    for rate in (float(r) for r in args.rates.split(",")):
        for query, what in (("?poses=latest", "the page's stream"), ("", "every pose")):
            with tempfile.TemporaryDirectory() as d:
                r = measure(rate, args.seconds, pathlib.Path(d), query)
            print(
                f"| read → page (`glovectl view` WebSocket `/ws{query}`, {what}; a "
                f"`websockets` client as the page), {rate:g} Hz, p50 / p99 (read → view's "
                f"Zenoh receive p50 / p99) | {r['p50']:.2f} / {r['p99']:.2f} ms "
                f"({r['hop50']:.2f} / {r['hop99']:.2f} ms), {r['gaps']} of "
                f"{r['n'] + r['gaps']} not delivered (load {r['load']:.1f}) "
                f"| one display frame (16.7 ms) + the WebSocket hop |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
