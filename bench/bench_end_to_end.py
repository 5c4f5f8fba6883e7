"""End-to-end benchmark: fake glove byte → gloved → Zenoh → subscriber in another process.

Fair by construction: every setting runs quiet and loaded (a load generator keeps every core
busy with ``os.cpu_count()`` busy-loop processes at normal priority, as a game would), and
each is run also through a minimal reference reader on the same fake in the same run (pyserial
read → msgpack → Zenoh put, :func:`run_reference`), so the daemon's figures come as ratios
to it. The machine's 1-minute load average is printed beside every figure. The fake paces
its frames to the link (115200 baud: a 40-byte VHand frame every 0.35 ms at most), so the
1 kHz runs lift that limit (``baud=0``) and say so.

Three processes: a fake VHand on a pty (its own process, logging when each frame's last byte
was written), ``gloved`` on that pty, and this script as the subscriber on loopback Zenoh. The
latency of a frame is ``time.monotonic_ns()`` in the subscriber's callback minus the fake's
write time of the same frame (matched by the glove's frame counter, ``device_seq``);
CLOCK_MONOTONIC is system-wide, so the two are comparable. Also measured: CPU of the gloved
process (all its threads, Zenoh's included) as % of one core, and its resident memory.

    python bench/bench_end_to_end.py [--seconds 10] [--fast-seconds 5] [--repeats 2]
                                     [--only LABEL ...] [--protocol dg5-vhand]

``--protocol`` runs the same settings on another protocol's fake (``lucidgloves``,
``5dt-serial``), the reference reader reading that protocol's frames (a line, answered with
``\n`` as the LucidGloves firmware needs; 9 bytes after the 5DT's start command). Their frames
carry no counter, so those runs give CPU, rate and memory, not latency (the rows say "n/a").

Every setting runs ``--repeats`` times, the settings alternated so that all see the same
drift of the machine's speed, and each figure pools its runs: gloved and the reference reader,
quiet and loaded, at 100 Hz (link-paced) and 1 kHz (unpaced); gloved with
``[zenoh] lowlatency = true`` (daemon and subscriber); gloved listening on a Unix socket
(``unixsock-stream/<path>``) with the subscriber connected to it; and, loaded, with the subscriber's
threads real-time, which shows what the daemon holds when the subscriber is not the one
waiting for a CPU. gloved runs as its systemd unit starts it, ``SCHED_FIFO`` (it raises
itself when run as root; the fake, standing for the glove's hardware, runs above it).

Also, in this process: the frame path's wire step alone, ``wire.pose(...)`` built from an
estimate's plain lists and packed by a reader's packer (``wire.packer()``), per frame.

Prints Markdown rows ``| benchmark | figure | target |`` (collected by bench/run_all.py).
Targets (printed beside the figures): quiet 100 Hz p50 ≤ 0.30 ms, p99 ≤ 0.8 ms (fake byte →
subscriber); loaded p99 ≤ 1.0 ms (read → subscriber, as the issue states it: the driver's read
to the subscriber's callback, without the kernel's tty delivery before the read); 1 kHz no
loss; the daemon within 1.1× of the reference reader's latency and 1.5× of its CPU; ≤ 2 % of
one core per glove at 100 Hz, ≤ 10 % at 1 kHz; ≤ 50 MB resident.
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
import threading
import time
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
CLK_TCK = os.sysconf("SC_CLK_TCK")
FAKE_RT_PRIORITY = 20  # above gloved.daemon.sched.RT_PRIORITY


def run_fake(
    rate: float, log_path: str, baud: int | None = None, protocol: str = "dg5-vhand"
) -> int:
    """Child mode: a fake glove (a VHand unless ``protocol`` names another); prints its pty
    path; on SIGTERM writes counter,t_ns lines."""
    from gloved.drivers import registry
    from gloved.drivers.fake import FakeGlove
    from gloved.drivers.vhand import VHandFake

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    # The fake stands for the glove's hardware, which no CPU load delays: real-time above the
    # daemon's readers, else a reader woken by the write preempts the fake before it takes the
    # write's timestamp (and every latency looks shorter than it is) or the load delays it.
    with contextlib.suppress(OSError, AttributeError):
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FAKE_RT_PRIORITY))
    proto = (
        VHandFake(glove_id=0x42)
        if registry.canonical(protocol) == "dg5-vhand"
        else registry.fake_protocol_class(protocol)()
    )
    with FakeGlove(proto, rate_hz=rate, log_limit=2_000_000, baud=baud) as fake:
        fake.start()
        print(fake.path, flush=True)
        stop.wait()
        frames = fake.sent_frames()
    with open(log_path, "w") as fh:
        for s in frames:
            fh.write(f"{s.counter} {s.t_ns}\n")
    return 0


def run_reference(path: str, endpoint: str, protocol: str = "dg5-vhand") -> int:
    """Child mode: the minimal reference reader, what any glove-to-Zenoh bridge must do at
    least: read a VHand frame with pyserial, pack it with msgpack, put it on Zenoh. No
    estimate, no checks; the subscriber takes the frame counter from the bytes. Another
    ``protocol``: a LucidGloves line (answered, as the firmware waits for it) or a 5DT Data
    Glove 5 frame (9 bytes, after ``D`` starts the stream)."""
    import msgpack
    import serial
    import zenoh

    from gloved.drivers import registry
    from gloved.drivers.vhand import encode_start

    protocol = registry.canonical(protocol)

    signal.signal(signal.SIGTERM, lambda *a: os._exit(0))
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    mono = time.monotonic_ns
    with zenoh.open(conf) as session:
        pub = session.declare_publisher("gloved/reference/pose", express=True)
        port = serial.Serial(path, registry.spec(protocol).baudrate)
        if protocol == "lucidgloves":
            # whatever is waiting, split at "\n" (pyserial's readline reads byte by byte)
            rest = b""
            while True:
                rest += port.read(max(1, port.in_waiting))
                while b"\n" in rest:
                    frame, rest = rest.split(b"\n", 1)
                    t_read = mono()
                    port.write(b"\n")
                    pub.put(
                        msgpack.packb({"frame": frame, "t_mono_ns": t_read, "t_pub_ns": mono()})
                    )
        if protocol == "5dt-serial":
            port.write(b"D")
            while True:
                frame = port.read(9)
                t_read = mono()
                pub.put(msgpack.packb({"frame": frame, "t_mono_ns": t_read, "t_pub_ns": mono()}))
        port.write(encode_start(1))
        while True:
            head = port.read(3)  # $ CMD LEN, then LEN bytes
            frame = head + port.read(head[2])
            t_read = mono()
            pub.put(msgpack.packb({"frame": frame, "t_mono_ns": t_read, "t_pub_ns": mono()}))


class BusyLoad:
    """``n`` busy-loop processes at normal priority while the block runs (a game's load)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.procs: list[subprocess.Popen[bytes]] = []

    def __enter__(self) -> BusyLoad:
        self.procs = [
            subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(self.n)
        ]
        return self

    def __exit__(self, *exc: object) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait(10)


def cpu_seconds(pid: int) -> float:
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime


def thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds per thread group: the glove reader ("rd ..."), Zenoh's transmit ("tx-..."),
    everything else."""
    out = {"reader": 0.0, "zenoh tx": 0.0, "other": 0.0}
    for task in pathlib.Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
        except OSError:
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat.rsplit(")", 1)[1].split()
        secs = (int(fields[11]) + int(fields[12])) / CLK_TCK
        key = (
            "reader"
            if name.startswith("rd ")
            else "zenoh tx"
            if name.startswith("tx-")
            else "other"
        )
        out[key] += secs
    return out


def rss_mb(pid: int) -> float:
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def pct(sorted_ns: list[int], q: float) -> float:
    if not sorted_ns:
        return float("nan")
    i = min(len(sorted_ns) - 1, max(0, int(q * len(sorted_ns) + 0.999999) - 1))
    return sorted_ns[i] / 1e6


def measure(
    rate: float,
    seconds: float,
    tmp: pathlib.Path,
    transport: str = "tcp",
    *,
    server: str = "gloved",
    baud: int | None = None,
    load: int = 0,
    rt_subscriber: bool = False,
    protocol: str = "dg5-vhand",
) -> dict[str, Any]:
    """One run: a fake at ``rate`` (``baud``: its link, None the protocol's, 0 unpaced),
    the subscriber's link to the server ``transport`` ("tcp", "lowlatency" or "unix"),
    ``server`` ("gloved" or "reference") on it, this process subscribing (``rt_subscriber``:
    with every thread SCHED_FIFO, as a VR runtime's would be); ``load`` busy processes
    meanwhile."""
    with BusyLoad(load):
        if rt_subscriber:
            _all_threads(os.SCHED_FIFO, 10)
        try:
            return _measure(rate, seconds, tmp, transport, server, baud, protocol)
        finally:
            if rt_subscriber:
                _all_threads(os.SCHED_OTHER, 0)


def _all_threads(policy: int, priority: int) -> None:
    """Every thread of this process (Zenoh's included) to ``policy``, best effort."""
    for task in pathlib.Path("/proc/self/task").iterdir():
        with contextlib.suppress(OSError):
            os.sched_setscheduler(int(task.name), policy, os.sched_param(priority))


def _measure(
    rate: float,
    seconds: float,
    tmp: pathlib.Path,
    transport: str,
    server: str,
    baud: int | None,
    protocol: str = "dg5-vhand",
) -> dict[str, Any]:
    import zenoh

    from gloved.daemon.config import enable_lowlatency
    from gloved.drivers import registry
    from gloved.drivers.vhand import decode_sampling
    from gloved.testing import free_port

    log_path = tmp / f"fake-{rate:g}.log"
    config = tmp / "gloved.toml"
    lowlatency = transport == "lowlatency"
    ep = f"tcp/127.0.0.1:{free_port()}"
    if transport == "unix":
        ep = f"unixsock-stream/{tmp / f'zenoh-{free_port()}.sock'}"
    config.write_text(
        f"[zenoh]\nlowlatency = {str(lowlatency).lower()}\nlisten = {json.dumps([ep])}\n"
    )
    fake = subprocess.Popen(
        [
            sys.executable,
            __file__,
            "--fake",
            str(rate),
            str(log_path),
            "" if baud is None else str(baud),
            protocol,
        ],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert fake.stdout is not None
    path = fake.stdout.readline().strip()
    if server == "reference":
        daemon = subprocess.Popen(
            [sys.executable, __file__, "--reference", path, ep, protocol], cwd=ROOT, text=True
        )
    else:
        daemon = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "gloved.daemon.main",
                "--config",
                str(config),
                "--port",
                f"{protocol}:{path}",
                "--no-calibrate",
                "--profile-dir",
                str(tmp / "profiles"),
                "--log-level",
                "warning",
            ],
            cwd=ROOT,
            stderr=subprocess.PIPE,
            text=True,
        )
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([ep]))
    if lowlatency:
        enable_lowlatency(conf)
    received: list[tuple[int, bytes]] = []
    latency_reports: list[bytes] = []
    mono = time.monotonic_ns

    def on_pose(sample: Any) -> None:
        received.append((mono(), sample.payload.to_bytes()))

    session = zenoh.open(conf)
    sub = session.declare_subscriber("gloved/*/pose", on_pose)
    sub_lat = session.declare_subscriber(
        "gloved/*/latency", lambda s: latency_reports.append(s.payload.to_bytes())
    )
    try:
        deadline = time.monotonic() + 20
        while not received and time.monotonic() < deadline:
            time.sleep(0.05)
        if not received:
            raise RuntimeError("no pose arrived from gloved")
        time.sleep(1.0)  # warm-up
        start_n = len(received)
        cpu0, th0, t0 = cpu_seconds(daemon.pid), thread_cpu(daemon.pid), time.monotonic()
        time.sleep(seconds)
        cpu1, th1, t1 = cpu_seconds(daemon.pid), thread_cpu(daemon.pid), time.monotonic()
        end_n = len(received)
        rss = rss_mb(daemon.pid)
        load_avg = os.getloadavg()[0]
        lat_n = len(latency_reports)
    finally:
        fake.send_signal(signal.SIGTERM)
        fake.wait(30)
        daemon.send_signal(signal.SIGTERM)
        daemon.wait(10)
        sub.undeclare()
        sub_lat.undeclare()
        session.close()
    import msgpack

    # the daemon's own per-frame estimate timing, as it runs (p50 of each 1 s window)
    est_p50 = sorted(
        msgpack.unpackb(b)["stages"]["estimate"]["p50"] for b in latency_reports[2:lat_n]
    )

    sent = {}
    for line in log_path.read_text().split("\n"):
        if line:
            c, t = line.split()
            sent[int(c)] = int(t)
    window = [(t, msgpack.unpackb(b)) for t, b in received[start_n:end_n]]
    counted = registry.canonical(protocol) == "dg5-vhand"  # frames carry the fake's counter
    if server == "reference" and counted:  # the counter is in the frame's clock field
        window = [(t, p) for t, p in window if len(p["frame"]) > 20]  # not the start's reply
        for _, p in window:
            p["device_seq"] = decode_sampling(p["frame"])["clock"]
    if not counted:  # no counter to match a pose to the fake's write: CPU and rate only
        for _, p in window:
            p["device_seq"] = None
    matched = [(t, p) for t, p in window if p["device_seq"] in sent]
    lat = sorted(t - sent[p["device_seq"]] for t, p in matched)
    # where the time goes (p50 of each segment): pty write -> driver read -> put -> callback
    seg_read = sorted(p["t_mono_ns"] - sent[p["device_seq"]] for _, p in matched)
    seg_daemon = sorted(p["t_pub_ns"] - p["t_mono_ns"] for _, p in matched)
    seg_zenoh = sorted(t - p["t_pub_ns"] for t, p in matched)
    read_sub = sorted(t - p["t_mono_ns"] for t, p in matched)  # the loaded figure
    dev = [p["device_seq"] for _, p in window if p["device_seq"] is not None]
    missing = (dev[-1] - dev[0] + 1 - len(set(dev))) if dev else 0
    out_of_order = sum(1 for a, b in itertools.pairwise(dev) if b <= a)
    return {
        "rate": rate,
        "frames": len(window),
        "lat": lat,
        "segs": (seg_read, seg_daemon, seg_zenoh),
        "read_sub": read_sub,
        "missing": missing,
        "out_of_order": out_of_order,
        "cpu_pct": 100 * (cpu1 - cpu0) / (t1 - t0),
        "rss_mb": rss,
        "load": load_avg,
        "threads_pct": {k: 100 * (th1[k] - th0[k]) / (t1 - t0) for k in th0},
        "estimate_p50_us": est_p50[len(est_p50) // 2] / 1e3 if est_p50 else float("nan"),
        "rate_hz": len(window) / (t1 - t0),
    }


def pose_message_us(calls: int = 100_000) -> tuple[float, int]:
    """Median over 7 runs of ``calls`` poses: µs to build one with ``wire.pose`` from plain
    lists (as ``estimate_plain`` returns them) and pack it as the reader does; its size."""
    import gc
    import statistics

    from gloved.daemon import wire

    pack, pose = wire.packer(), wire.pose
    angles = [10.0 + 3.25 * i for i in range(15)]
    patterns, ratios = ["standard", "lateral", "tripod", "parallel_ext"], [0.5, 0.3, 0.15, 0.05]
    raw = (812.0, 1530.0, 1602.5, 1490.0, 1388.0)
    mono, clock = time.monotonic_ns, time.perf_counter_ns
    runs = []
    for _ in range(7):
        gc.disable()
        t0 = clock()
        for seq in range(calls):
            data = pack(
                pose(
                    glove="dg5-vhand-vh0042-left",
                    seq=seq,
                    t_ns=1_781_000_000_123_456_789,
                    t_mono_ns=98_765_432_100,
                    t_est_ns=98_765_482_100,
                    t_pub_ns=mono(),
                    angles=angles,
                    patterns=patterns,
                    ratios=ratios,
                    confidence=0.9,
                    raw=list(raw),
                    cal="user",
                    device_seq=seq,
                )
            )
        runs.append((clock() - t0) / calls / 1e3)
        gc.enable()
    return statistics.median(runs), len(data)


def pooled(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Runs of one setting as one: frames pooled for the percentiles, CPU and load averaged."""
    lat = sorted(x for r in runs for x in r["lat"])
    segs = [sorted(x for r in runs for x in r["segs"][i]) for i in range(3)]
    read_sub = sorted(x for r in runs for x in r["read_sub"])
    n = len(runs)
    return {
        "frames": sum(r["frames"] for r in runs),
        "runs": n,
        "p50_ms": pct(lat, 0.50),
        "p99_ms": pct(lat, 0.99),
        "max_ms": lat[-1] / 1e6 if lat else float("nan"),
        "missing": sum(r["missing"] for r in runs),
        "out_of_order": sum(r["out_of_order"] for r in runs),
        "cpu_pct": sum(r["cpu_pct"] for r in runs) / n,
        "rss_mb": max(r["rss_mb"] for r in runs),
        "read_sub_p50_ms": pct(read_sub, 0.5),
        "read_sub_p99_ms": pct(read_sub, 0.99),
        "seg_p50_ms": tuple(pct(x, 0.5) for x in segs),
        "seg_p99_ms": tuple(pct(x, 0.99) for x in segs),
        "load": sum(r["load"] for r in runs) / n,
        "threads_pct": {
            k: sum(r["threads_pct"][k] for r in runs) / n for k in runs[0]["threads_pct"]
        },
        "estimate_p50_us": sorted(r["estimate_p50_us"] for r in runs)[n // 2],
        "rate_hz": sum(r["rate_hz"] for r in runs) / n,
    }


def main() -> int:
    if len(sys.argv) in (4, 5, 6) and sys.argv[1] == "--fake":
        baud = int(sys.argv[4]) if len(sys.argv) >= 5 and sys.argv[4] else None
        protocol = sys.argv[5] if len(sys.argv) == 6 else "dg5-vhand"
        return run_fake(float(sys.argv[2]), sys.argv[3], baud, protocol)
    if len(sys.argv) in (4, 5) and sys.argv[1] == "--reference":
        return run_reference(*sys.argv[2:])
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="100 Hz measurement window")
    ap.add_argument("--fast-seconds", type=float, default=5.0, help="1 kHz measurement window")
    ap.add_argument(
        "--repeats",
        type=int,
        default=2,
        help="runs per setting, alternated (the machine's speed drifts)",
    )
    ap.add_argument(
        "--load",
        type=int,
        default=os.cpu_count() or 2,
        help="busy-loop processes of the loaded runs (default: one per core)",
    )
    ap.add_argument(
        "--protocol",
        default="dg5-vhand",
        help="the fake glove's protocol (dg5-vhand, lucidgloves, 5dt-serial); "
        "only dg5-vhand frames carry a counter, so only it gives latency figures",
    )
    ap.add_argument(
        "--pose-only",
        action="store_true",
        help="only the pose message figure (no processes, a few seconds)",
    )
    ap.add_argument(
        "--only",
        nargs="+",
        metavar="LABEL",
        help='only these settings, e.g. --only "100 Hz" "100 Hz unix" (the summary rows '
        "that need a missing setting are left out)",
    )
    args = ap.parse_args()
    if args.pose_only:
        us, size = pose_message_us()
        print(f"| pose message: wire.pose + pack, per frame ({size} bytes) | {us:.2f} µs | - |")
        return 0
    import tempfile

    # (label, rate, seconds, server, transport, baud, load): interleaved, repeated
    settings = [
        ("100 Hz", 100.0, args.seconds, "gloved", "tcp", None, 0),
        ("100 Hz reference", 100.0, args.seconds, "reference", "tcp", None, 0),
        ("100 Hz lowlatency", 100.0, args.seconds, "gloved", "lowlatency", None, 0),
        ("100 Hz unix", 100.0, args.seconds, "gloved", "unix", None, 0),
        ("1 kHz unix", 1000.0, args.fast_seconds, "gloved", "unix", 0, 0),
        ("100 Hz loaded", 100.0, args.seconds, "gloved", "tcp", None, args.load),
        ("100 Hz reference loaded", 100.0, args.seconds, "reference", "tcp", None, args.load),
        ("1 kHz", 1000.0, args.fast_seconds, "gloved", "tcp", 0, 0),
        ("1 kHz reference", 1000.0, args.fast_seconds, "reference", "tcp", 0, 0),
        ("1 kHz loaded", 1000.0, args.fast_seconds, "gloved", "tcp", 0, args.load),
        ("1 kHz reference loaded", 1000.0, args.fast_seconds, "reference", "tcp", 0, args.load),
        (
            "100 Hz loaded, real-time subscriber",
            100.0,
            args.seconds,
            "gloved",
            "tcp",
            None,
            args.load,
        ),
        (
            "1 kHz loaded, real-time subscriber",
            1000.0,
            args.fast_seconds,
            "gloved",
            "tcp",
            0,
            args.load,
        ),
    ]
    if args.only:
        unknown = set(args.only) - {s[0] for s in settings}
        if unknown:
            ap.error(f"no setting {sorted(unknown)}; settings: {[s[0] for s in settings]}")
        settings = [s for s in settings if s[0] in args.only]
    runs: dict[str, list[dict[str, Any]]] = {s[0]: [] for s in settings}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.repeats):
            for label, rate, secs, server, transport, baud, load in settings:
                runs[label].append(
                    measure(
                        rate,
                        secs,
                        pathlib.Path(d),
                        transport,
                        server=server,
                        baud=baud,
                        load=load,
                        rt_subscriber="real-time" in label,
                        protocol=args.protocol,
                    )
                )
    res = {label: pooled(r) for label, r in runs.items()}
    for label, r in res.items():
        print(f"{label}: " + str(r), file=sys.stderr)
    from gloved.drivers import registry

    # only the VHand fake's frames carry its counter: the other protocols give no latency
    counted = registry.canonical(args.protocol) == "dg5-vhand"
    if not counted:
        res = {f"{label} ({args.protocol})": r for label, r in res.items()}
    print("| benchmark | figure | target |")
    print("|---|---|---|")
    for label, r in res.items():
        split = ", ".join(f"{k} {v:.1f} %" for k, v in r["threads_pct"].items())
        cpu_target = "≤ 2 %" if label == "100 Hz" else "≤ 10 %" if label == "1 kHz" else "-"
        who = "reference reader" if "reference" in label else "gloved"
        if not counted:
            print(
                f"| {who} CPU, {label} (load {r['load']:.1f}) | {r['cpu_pct']:.1f} % of a core "
                f"({split}); {r['rate_hz']:.0f} frames/s | - |"
            )
            continue
        target = "≤ 0.30 / 0.8 ms" if label == "100 Hz" else "-"
        print(
            f"| end to end {label}: fake byte → subscriber, p50 / p99 / max ({r['frames']} "
            f"frames in {r['runs']} runs; load {r['load']:.1f}) | {r['p50_ms']:.3f} / "
            f"{r['p99_ms']:.3f} / {r['max_ms']:.2f} ms | {target} |"
        )
        loaded_target = "p99 ≤ 1.0 ms" if "loaded" in label and "reference" not in label else "-"
        print(
            f"| end to end {label}: read → subscriber in another process, p50 / p99 (load "
            f"{r['load']:.1f}) | {r['read_sub_p50_ms']:.3f} / {r['read_sub_p99_ms']:.3f} ms | "
            f"{loaded_target} |"
        )
        print(
            f"| end to end {label}: frames lost / out of order, rate (load {r['load']:.1f}) | "
            f"{r['missing']} / {r['out_of_order']}, {r['rate_hz']:.0f} frames/s | 0 / 0 |"
        )
        rd, dm, zn = r["seg_p50_ms"]
        rd99, dm99, zn99 = r["seg_p99_ms"]
        print(
            f"| {label} breakdown p50 (p99): pty write→read / read→put / put→callback "
            f"(load {r['load']:.1f}) | {rd:.3f} ({rd99:.2f}) / {dm:.3f} ({dm99:.2f}) / "
            f"{zn:.3f} ({zn99:.2f}) ms | - |"
        )
        print(
            f"| {who} CPU, {label} (load {r['load']:.1f}) | {r['cpu_pct']:.1f} % of a core "
            f"({split}) | {cpu_target} |"
        )
    for label in ("100 Hz", "100 Hz loaded", "1 kHz", "1 kHz loaded"):
        ref_label = (
            label.replace(" loaded", "") + " reference" + (" loaded" if "loaded" in label else "")
        )
        if not counted:
            label, ref_label = f"{label} ({args.protocol})", f"{ref_label} ({args.protocol})"
        if label not in res or ref_label not in res:
            continue
        g, ref = res[label], res[ref_label]
        if not counted:
            print(
                f"| gloved / reference reader, {label}: CPU (load {g['load']:.1f} / "
                f"{ref['load']:.1f}) | {g['cpu_pct'] / ref['cpu_pct']:.2f}× | ≤ 1.5× |"
            )
            continue
        print(
            f"| gloved / reference reader, {label}: p50, p99, CPU (load {g['load']:.1f} / "
            f"{ref['load']:.1f}) | {g['p50_ms'] / ref['p50_ms']:.2f}×, "
            f"{g['p99_ms'] / ref['p99_ms']:.2f}×, {g['cpu_pct'] / ref['cpu_pct']:.2f}× | "
            "≤ 1.1×, -, ≤ 1.5× |"
        )
    for label in ("100 Hz", "100 Hz loaded"):
        if label not in res or not counted:
            continue
        print(
            f"| estimate_plain in the daemon, {label}: median of the 1 s windows' p50 "
            f"(load {res[label]['load']:.1f}) | {res[label]['estimate_p50_us']:.0f} µs | "
            "≤ 50 µs |"
        )
    rss = max((r["rss_mb"] for label, r in res.items() if "reference" not in label), default=0)
    ref_rss = max((r["rss_mb"] for label, r in res.items() if "reference" in label), default=0)
    print(
        f"| gloved resident memory, one glove (reference reader: {ref_rss:.0f} MB) | "
        f"{rss:.1f} MB | ≤ 50 MB |"
    )
    us, size = pose_message_us()
    print(f"| pose message: wire.pose + pack, per frame ({size} bytes) | {us:.2f} µs | - |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
