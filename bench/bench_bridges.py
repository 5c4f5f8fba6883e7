"""ROS 2 through ``gloved-bridge`` at 1 kHz: JointStates lost, read → ROS subscriber latency.

Prints Markdown rows ``| benchmark | figure | target |`` (bench/run_all.py collects them).
A fake VHand at 1 kHz on a real pty (its own process), gloved on it, ``gloved-bridge --ros2``
(its own process, skeleton on ``/tf`` on as by default, then off) and, in this process, a Zenoh
session standing in for the ROS 2 system's router: the bridge connects to it (``[ros2]
connect``), as it would to rmw_zenohd, and it subscribes to the domain's keys. A JointState is
lost when a pose the daemon published (a second subscriber, on the daemon) has no JointState
with its read time, or when the attachments' sequence numbers skip. Latency: the receive time
(CLOCK_REALTIME) minus the JointState's header stamp (the read time, same host).
Run: ``.venv/bin/python bench/bench_bridges.py [--seconds 10] [--rate 1000]``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any

from gloved.testing import percentile, serve_fake_vhand, start_fake_and_daemon, stop_process

ROOT = pathlib.Path(__file__).resolve().parents[1]


def measure(rate: float, seconds: float, tf: bool, tmp: pathlib.Path) -> dict[str, Any]:
    import msgpack
    import zenoh

    from gloved.bridges import ros2
    from gloved.testing import free_port

    ep = f"tcp/127.0.0.1:{free_port()}"
    ros_ep = f"tcp/127.0.0.1:{free_port()}"
    (tmp / "gloved.toml").write_text(f"[zenoh]\nlisten = {json.dumps([ep])}\n")
    (tmp / "bridge.toml").write_text(
        f"[zenoh]\nlisten = {json.dumps([ep])}\n"
        f"[ros2]\nenabled = true\ntf = {str(tf).lower()}\nconnect = {json.dumps([ros_ep])}\n"
    )

    def session(listen: list[str], connect: list[str]) -> Any:
        conf = zenoh.Config()
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints", json.dumps(listen))
        conf.insert_json5("connect/endpoints", json.dumps(connect))
        return zenoh.open(conf)

    ros_side = session([ros_ep], [])
    lock = threading.Lock()
    js: list[tuple[int, bytes, bytes]] = []  # (recv realtime ns, payload, attachment)
    poses: list[int] = []

    def on_ros(s: Any) -> None:
        t = time.time_ns()
        if "JointState" in str(s.key_expr):
            with lock:
                js.append((t, s.payload.to_bytes(), s.attachment.to_bytes()))

    def on_pose(s: Any) -> None:
        with lock:
            poses.append(msgpack.unpackb(s.payload.to_bytes())["t_ns"])

    sub_ros = ros_side.declare_subscriber("0/**", on_ros)
    fake, daemon = start_fake_and_daemon(
        __file__, rate, tmp / "gloved.toml", tmp / "profiles", ROOT
    )
    bridge = None
    pose_side = None
    try:
        pose_side = session([], [ep])
        sub_pose = pose_side.declare_subscriber("gloved/*/pose", on_pose)
        end = time.monotonic() + 60
        while not poses and time.monotonic() < end:
            time.sleep(0.05)
        if not poses:
            raise RuntimeError("the daemon streams no poses")
        bridge = subprocess.Popen(
            [sys.executable, "-m", "gloved.bridges.main", "--config", str(tmp / "bridge.toml")],
            cwd=ROOT,
            stderr=subprocess.PIPE,
            text=True,
        )
        end = time.monotonic() + 60
        while not js and time.monotonic() < end:
            time.sleep(0.05)
        if not js:
            raise RuntimeError("no JointState arrived")
        time.sleep(1.0)  # warm: the first second is not measured
        with lock:
            first = len(js)
        t0_cpu = _cpu(bridge.pid)
        time.sleep(seconds)
        cpu = (_cpu(bridge.pid) - t0_cpu) / seconds
        with lock:
            window = js[first:]
            all_poses = list(poses)
        sub_pose.undeclare()
    finally:
        if bridge is not None:
            stop_process(bridge)
        stop_process(daemon)
        stop_process(fake)
        if pose_side is not None:
            pose_side.close()
        sub_ros.undeclare()
        ros_side.close()
    seqs = [ros2.parse_attachment(a)[0] for _, _, a in window]
    gaps = sum(b - a - 1 for a, b in itertools.pairwise(seqs) if b > a)
    stamps = []
    lat = []
    for t, payload, _ in window:
        # header.stamp: int32 sec, uint32 nanosec right after the encapsulation header
        sec = int.from_bytes(payload[4:8], "little", signed=True)
        nsec = int.from_bytes(payload[8:12], "little")
        stamp = sec * 1_000_000_000 + nsec
        stamps.append(stamp)
        lat.append((t - stamp) / 1e6)
    lo, hi = stamps[0], stamps[-1]
    expected = sorted(t for t in set(all_poses) if lo <= t <= hi)
    missing = len(set(expected) - set(stamps))
    return {
        "n": len(window),
        "expected": len(expected),
        "lost": max(missing, gaps),
        "p50": percentile(lat, 0.5),
        "p99": percentile(lat, 0.99),
        "cpu": cpu,
        "load": os.getloadavg()[0],
    }


def _cpu(pid: int) -> float:
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--fake", type=float, help=argparse.SUPPRESS)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--rate", type=float, default=1000.0)
    args = p.parse_args()
    if args.fake:
        return serve_fake_vhand(args.fake, 0x43)
    print("| benchmark | figure | target |")
    print("|---|---|---|")
    for tf in (True, False):
        with tempfile.TemporaryDirectory() as d:
            r = measure(args.rate, args.seconds, tf, pathlib.Path(d))
        what = "with the skeleton on /tf" if tf else "JointState only"
        print(
            f"| ROS 2 bridge, {args.rate:g} Hz, {what}: JointStates lost, read → ROS subscriber "
            f"p50 / p99, bridge CPU | {r['lost']} of {r['expected']}, {r['p50']:.2f} / "
            f"{r['p99']:.2f} ms, {100 * r['cpu']:.0f} % of a core (load {r['load']:.1f}) "
            f"| 0 lost |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
