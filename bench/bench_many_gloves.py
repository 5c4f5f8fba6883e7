"""Several gloves at 1 kHz through one gloved: frames lost, CPU, memory.

``--gloves`` fake DG5 VHand gloves (each its own process, real-time above the daemon, links
unpaced so that each sends 1000 frames/s), one ``gloved`` reading all of them, and this
script subscribing to every pose on loopback Zenoh. Per glove: poses received, lost (gaps in
the glove's own frame counter, ``device_seq``) and out of order; for the daemon: CPU as % of
one core (all its threads) and resident memory. The machine's 1-minute load average is
printed beside every figure.

    python bench/bench_many_gloves.py [--gloves 4] [--rate 1000] [--seconds 10] [--repeats 2]

Prints Markdown rows ``| benchmark | figure | target |`` (collected by bench/run_all.py).
Target (issue: "4 gloves × 1 kHz on this 2-core machine with no loss"): 0 lost, 0 out of order.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import bench_end_to_end as e2e  # noqa: E402  (cpu_seconds, thread_cpu, rss_mb)


def run_fake(rate: float, glove_id: int) -> int:
    """Child mode: one fake VHand, unpaced; prints its pty path, runs until SIGTERM."""
    from gloved.drivers.fake import FakeGlove
    from gloved.drivers.vhand import VHandFake

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    with contextlib.suppress(OSError, AttributeError):
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(e2e.FAKE_RT_PRIORITY))
    with FakeGlove(VHandFake(glove_id=glove_id), rate_hz=rate, baud=0) as fake:
        fake.start()
        print(fake.path, flush=True)
        stop.wait()
    return 0


def measure(n_gloves: int, rate: float, seconds: float, tmp: pathlib.Path) -> dict[str, Any]:
    import msgpack
    import zenoh

    from gloved.testing import free_port

    fakes = [
        subprocess.Popen(
            [sys.executable, __file__, "--fake", str(rate), str(0x100 + i)],
            stdout=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        for i in range(n_gloves)
    ]
    paths = [f.stdout.readline().strip() for f in fakes if f.stdout is not None]
    ep = f"tcp/127.0.0.1:{free_port()}"
    config = tmp / "gloved.toml"
    config.write_text(f"[zenoh]\nlisten = {json.dumps([ep])}\n")
    argv = [sys.executable, "-m", "gloved.daemon.main", "--config", str(config)]
    for p in paths:
        argv += ["--port", f"vhand:{p}"]
    argv += ["--no-calibrate", "--profile-dir", str(tmp / "profiles"), "--log-level", "warning"]
    daemon = subprocess.Popen(argv, cwd=ROOT, text=True)
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([ep]))
    received: list[tuple[str, bytes]] = []
    session = zenoh.open(conf)
    sub = session.declare_subscriber(
        "gloved/*/pose", lambda s: received.append((str(s.key_expr), s.payload.to_bytes()))
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if len({k for k, _ in received[-4 * n_gloves :]}) >= n_gloves:
                break
            time.sleep(0.1)
        else:
            raise RuntimeError(f"not every glove streamed: {sorted({k for k, _ in received})}")
        time.sleep(1.0)  # warm-up
        start_n = len(received)
        cpu0, th0, t0 = e2e.cpu_seconds(daemon.pid), e2e.thread_cpu(daemon.pid), time.monotonic()
        time.sleep(seconds)
        cpu1, th1, t1 = e2e.cpu_seconds(daemon.pid), e2e.thread_cpu(daemon.pid), time.monotonic()
        end_n = len(received)
        rss = e2e.rss_mb(daemon.pid)
        load = os.getloadavg()[0]
    finally:
        for f in fakes:
            f.send_signal(signal.SIGTERM)
        daemon.send_signal(signal.SIGTERM)
        daemon.wait(10)
        for f in fakes:
            f.wait(30)
        sub.undeclare()
        session.close()
    per: dict[str, list[int]] = {}
    for key, payload in received[start_n:end_n]:
        per.setdefault(key, []).append(msgpack.unpackb(payload)["device_seq"])
    lost = out_of_order = 0
    for seqs in per.values():
        lost += seqs[-1] - seqs[0] + 1 - len(set(seqs))
        out_of_order += sum(1 for a, b in itertools.pairwise(seqs) if b <= a)
    return {
        "gloves": len(per),
        "frames": end_n - start_n,
        "rate_hz": (end_n - start_n) / (t1 - t0) / max(1, len(per)),
        "lost": lost,
        "out_of_order": out_of_order,
        "cpu_pct": 100 * (cpu1 - cpu0) / (t1 - t0),
        "threads_pct": {k: 100 * (th1[k] - th0[k]) / (t1 - t0) for k in th0},
        "rss_mb": rss,
        "load": load,
    }


def main() -> int:
    if len(sys.argv) == 4 and sys.argv[1] == "--fake":
        return run_fake(float(sys.argv[2]), int(sys.argv[3]))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gloves", type=int, default=4)
    ap.add_argument("--rate", type=float, default=1000.0, help="frames/s per glove")
    ap.add_argument("--seconds", type=float, default=10.0, help="measurement window per run")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    print("| benchmark | figure | target |")
    print("|---|---|---|")
    what = f"{args.gloves} gloves × {args.rate:g} Hz, one gloved"
    with tempfile.TemporaryDirectory() as d:
        for i in range(args.repeats):
            r = measure(args.gloves, args.rate, args.seconds, pathlib.Path(d))
            print(f"run {i + 1}: {r}", file=sys.stderr)
            split = ", ".join(f"{k} {v:.1f} %" for k, v in r["threads_pct"].items())
            print(
                f"| {what}, run {i + 1}: lost / out of order of poses received, rate per glove "
                f"(load {r['load']:.1f}) | {r['lost']} / {r['out_of_order']} of {r['frames']}, "
                f"{r['rate_hz']:.0f} frames/s ({r['gloves']} gloves) | 0 / 0 |"
            )
            print(
                f"| {what}, run {i + 1}: gloved CPU, resident memory (load {r['load']:.1f}) | "
                f"{r['cpu_pct']:.0f} % of a core ({split}), {r['rss_mb']:.0f} MB | - |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
