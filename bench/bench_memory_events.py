"""Daemon memory per fault: RSS growth per Zenoh router restart and per glove reconnect.

The soak's setup shrunk to what moves memory (docs/soak.md, docs/daemon.md "Growth in the
soak"): a real router (``python -m gloved.soak.router``, or ``zenohd``), the real ``gloved`` in
client mode with the soak's settings on two fake gloves (``python -m gloved.soak.fake``: a DG5
VHand and a LucidGloves, real ptys behind stable links) at 1 kHz, and this script subscribed
to their poses through the router. After one 1 MiB query (as the soak's first ``bad_query``)
and a quiet stretch, it

1. SIGKILLs and restarts the router ``--restarts`` times (down 0.5 s, as the soak does), each
   time waiting until poses flow again and ``--settle`` seconds more;
2. unplugs and replugs a glove ``--replugs`` times (down 0.3 s, the gloves in turn), waiting
   until that glove's poses flow again, and ``--settle`` more;
3. stalls a glove for 1.5 s ``--stalls`` times (past the 1 s stall timeout: the daemon reopens
   the port), likewise;
4. sends SIGHUP (the configuration reloaded, unchanged) ``--reloads`` times, each followed by
   a replug of every glove (each reader's next connection after a reload);

and samples the daemon's ``VmRSS`` after each event. Growth is printed per event for the first
``--first`` events of each kind and for the rest (does it flatten?), and over a quiet stretch
as long as the first events, for comparison. About 3 minutes.

    python bench/bench_memory_events.py [--restarts 8] [--replugs 12] [--stalls 12]
        [--env MALLOC_ARENA_MAX=2] [--daemon-cmd "python my_daemon.py"] [--label TEXT]

``--env NAME=VALUE`` (repeatable) adds to the daemon's environment, for A/B runs of allocator
settings; ``--rows-only`` prints only the table. Prints Markdown rows
``| benchmark | figure | target |`` (bench/run_all.py collects them); exits 0 whatever the
figures. Target: the soak's 1 MB/h after warm-up spread over its ~120 faults an hour (one every
20-40 s) leaves 8 kB per event once warm.
"""

from __future__ import annotations

import argparse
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
from collections.abc import Callable
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]


def rss_kb(pid: int) -> int:
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for {pid}")


class Poses:
    """Counts poses arriving at a client session on the router (it reconnects by itself)."""

    def __init__(self, endpoint: str) -> None:
        import zenoh

        from gloved.soak.subscriber import client_config

        self.count = 0
        #: poses per key expression (``gloved/<glove>/pose``)
        self.by_key: dict[str, int] = {}
        self._lock = threading.Lock()
        self.session = zenoh.open(client_config(endpoint))
        self._sub = self.session.declare_subscriber("gloved/*/pose", self._on_pose)

    def _on_pose(self, sample: Any) -> None:
        key = str(sample.key_expr)
        with self._lock:
            self.count += 1
            self.by_key[key] = self.by_key.get(key, 0) + 1

    def _of(self, part: str) -> int:
        with self._lock:
            return sum(n for k, n in self.by_key.items() if part in k)

    def wait_flowing(self, timeout_s: float = 30.0, n: int = 200, glove: str = "") -> float:
        """Seconds until ``n`` more poses have arrived (of gloves whose id contains ``glove``);
        RuntimeError after ``timeout_s``."""
        t0 = time.monotonic()
        start = self._of(glove)
        while self._of(glove) - start < n:
            if time.monotonic() - t0 > timeout_s:
                raise RuntimeError(f"no poses for {timeout_s:g} s")
            time.sleep(0.02)
        return time.monotonic() - t0

    def huge_query(self) -> None:
        """A 1 MiB query to every glove's calibration queryable (the soak's ``bad_query``
        sends such): the daemon refuses it, after Zenoh has received it."""
        for _ in self.session.get("gloved/*/calibration", payload=os.urandom(1 << 20)):
            pass

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()


class Fake:
    """A soak fake glove process with its stdin control channel."""

    def __init__(self, work: pathlib.Path, protocol: str, name: str, rate: float) -> None:
        self.protocol = protocol
        self.link = work / name
        argv = [sys.executable, "-m", "gloved.soak.fake", "--protocol", protocol]
        argv += ["--rate", str(rate), "--link", str(self.link), "--log", str(self.link)]
        self.proc = subprocess.Popen(
            argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1, cwd=ROOT
        )
        self._expect("ready")

    def _expect(self, prefix: str) -> str:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if not line.startswith(prefix):
            raise RuntimeError(f"fake glove: expected {prefix!r}, got {line!r}")
        return line

    def send(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        self._expect("ok")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)


def start_router(endpoint: str) -> subprocess.Popen[str]:
    from gloved.soak.router import command

    argv = command(endpoint)
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    if argv[0].endswith("zenohd"):
        time.sleep(1.0)
    else:
        assert proc.stdout is not None
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the router did not start")
    return proc


def start_daemon(
    work: pathlib.Path, endpoint: str, fakes: list[Fake], env: dict[str, str], prefix: list[str]
) -> subprocess.Popen[bytes]:
    """``gloved`` with the soak's daemon settings (gloved/soak/orchestrator.py)."""
    config = work / "gloved.toml"
    config.write_text(
        "[daemon]\n"
        'name = "bench"\n'
        f'profile_dir = "{work / "profiles"}"\n'
        'log_level = "warning"\n'
        "[gloves]\n"
        "autodetect = false\n"
        "stall_timeout_s = 1.0\n"
        "reconnect_min_s = 0.05\n"
        "reconnect_max_s = 0.5\n"
        "[calibration]\n"
        "auto = false\n"
        "[zenoh]\n"
        'mode = "client"\n'
        "listen = []\n"
        f"connect = [{json.dumps(endpoint)}]\n"
    )
    argv = [*prefix, "--config", str(config), "--no-calibrate"]
    for fake in fakes:
        argv += ["--port", f"{fake.protocol}:{fake.link}"]
    log = open(work / "daemon.log", "wb")  # noqa: SIM115 - lives as long as the daemon
    return subprocess.Popen(
        argv, cwd=ROOT, env={**os.environ, **env}, stdout=log, stderr=subprocess.STDOUT
    )


def growth(series: list[int]) -> list[int]:
    return [b - a for a, b in itertools.pairwise(series)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--restarts", type=int, default=8, help="router restarts (default 8)")
    ap.add_argument("--replugs", type=int, default=12, help="glove replugs (default 12)")
    ap.add_argument("--stalls", type=int, default=12, help="glove stalls (default 12)")
    ap.add_argument(
        "--no-huge-query",
        dest="huge_query",
        action="store_false",
        help="skip the 1 MiB query sent before the warm-up (as the soak's first bad_query)",
    )
    ap.add_argument(
        "--reloads", type=int, default=6, help="SIGHUPs, each then every glove replugged"
    )
    ap.add_argument(
        "--stall-s", type=float, default=1.5, help="seconds each stall lasts (default 1.5)"
    )
    ap.add_argument("--first", type=int, default=4, help="events counted as 'first' (default 4)")
    ap.add_argument(
        "--protocols",
        type=lambda text: text.split(","),
        default=["dg5-vhand", "lucidgloves"],
        help="one fake glove per protocol (default dg5-vhand,lucidgloves, as the soak)",
    )
    ap.add_argument("--rate", type=float, default=1000.0, help="glove frames/s (default 1000)")
    ap.add_argument("--settle", type=float, default=1.5, help="seconds after each event")
    ap.add_argument("--warmup", type=float, default=8.0, help="seconds streaming before")
    ap.add_argument("--env", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument(
        "--daemon-cmd",
        default=f"{sys.executable} -m gloved.daemon.main",
        help="argv prefix that starts the daemon (default: this Python's gloved.daemon.main)",
    )
    ap.add_argument("--label", default="", help="text added to each benchmark name")
    ap.add_argument("--rows-only", action="store_true", help="print only the table")
    args = ap.parse_args()
    env = dict(item.split("=", 1) for item in args.env)
    label = (" " + args.label) if args.label else (f" ({', '.join(args.env)})" if env else "")

    from gloved.testing import free_port

    def say(text: str) -> None:
        if not args.rows_only:
            print(text, flush=True)

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with tempfile.TemporaryDirectory(prefix="gloved-bench-mem-") as tmp:
        work = pathlib.Path(tmp)
        router = start_router(endpoint)
        fakes = [Fake(work, p, f"glove{i}", args.rate) for i, p in enumerate(args.protocols)]
        daemon = start_daemon(work, endpoint, fakes, env, args.daemon_cmd.split())
        poses = Poses(endpoint)
        try:
            poses.wait_flowing(60.0)
            if args.huge_query:
                poses.huge_query()
            time.sleep(args.warmup)
            pid = daemon.pid
            quiet = [rss_kb(pid)]
            for _ in range(args.first):  # a quiet stretch as long as the first events
                time.sleep(4.0)
                quiet.append(rss_kb(pid))
            restarts = [rss_kb(pid)]
            for i in range(args.restarts):
                router.send_signal(signal.SIGKILL)
                router.wait(10)
                time.sleep(0.5)
                router = start_router(endpoint)
                back = poses.wait_flowing()
                time.sleep(args.settle)
                restarts.append(rss_kb(pid))
                say(f"router restart {i + 1}: poses back in {back:.2f} s, RSS {restarts[-1]} kB")

            def per_glove(name: str, n: int, fault: Callable[[Fake], None]) -> list[int]:
                """RSS before and after each of ``n`` faults, the gloves in turn (the others
                stream on), each waited out until that glove's poses flow again."""
                rss = [rss_kb(pid)]
                for i in range(n):
                    fake = fakes[i % len(fakes)]
                    fault(fake)
                    back = poses.wait_flowing(glove=fake.protocol)
                    time.sleep(args.settle)
                    rss.append(rss_kb(pid))
                    say(f"{name} {i + 1}: poses back in {back:.2f} s, RSS {rss[-1]} kB")
                return rss

            def replug(fake: Fake) -> None:
                fake.send("unplug")
                time.sleep(0.3)
                fake.send("replug")

            def stall(fake: Fake) -> None:  # past the 1 s stall timeout: the port reopened
                fake.send(f"stall {args.stall_s:g}")
                time.sleep(args.stall_s)

            replugs = per_glove("replug", args.replugs, replug)
            stalls = per_glove("stall", args.stalls, stall)
            reloads = [rss_kb(pid)]
            for i in range(args.reloads):
                daemon.send_signal(signal.SIGHUP)  # the configuration reloaded, unchanged
                time.sleep(1.0)
                for fake in fakes:  # each reader's next connection after the reload
                    replug(fake)
                    poses.wait_flowing(glove=fake.protocol)
                time.sleep(args.settle)
                reloads.append(rss_kb(pid))
                say(f"reload + replugs {i + 1}: RSS {reloads[-1]} kB")
            if daemon.poll() is not None:
                raise RuntimeError(f"the daemon exited with code {daemon.returncode}")
        finally:
            poses.close()
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(10)
            except subprocess.TimeoutExpired:
                daemon.kill()
            for fake in fakes:
                fake.stop()
            router.send_signal(signal.SIGTERM)
            router.wait(10)

    load = os.getloadavg()[0]
    f = args.first
    say(f"per router restart (kB): {growth(restarts)}")
    say(f"per replug (kB): {growth(replugs)}")
    say(f"per stall (kB): {growth(stalls)}")
    say(f"per reload + replugs (kB): {growth(reloads)}")
    say(f"quiet, per 4 s (kB): {growth(quiet)}")
    print("| benchmark | figure | target |")
    print("|---|---|---|")

    def row(what: str, series: list[int], lo: int, hi: int) -> None:
        n = hi - lo
        if n <= 0:
            return
        per = (series[hi] - series[lo]) / n
        print(
            f"| daemon RSS per {what} {lo + 1}-{hi}{label} ({len(args.protocols)} gloves at "
            f"{args.rate:g} Hz, load {load:.1f}) | {per:+.1f} kB each ({n} events, "
            f"{(series[hi] - series[lo]) / 1024:+.2f} MB) | ≤ 8 kB once warm |"
        )

    row("router restart", restarts, 0, min(f, args.restarts))
    row("router restart", restarts, min(f, args.restarts), args.restarts)
    row("glove replug", replugs, 0, min(f, args.replugs))
    row("glove replug", replugs, min(f, args.replugs), args.replugs)
    row("glove stall", stalls, 0, min(f, args.stalls))
    row("glove stall", stalls, min(f, args.stalls), args.stalls)
    row("SIGHUP + every glove replugged", reloads, 0, min(f, args.reloads))
    row("SIGHUP + every glove replugged", reloads, min(f, args.reloads), args.reloads)
    print(
        f"| daemon RSS with no event, {4 * f} s{label} (load {load:.1f}) | "
        f"{(quiet[-1] - quiet[0]):+d} kB | ≈ 0 |"
    )
    print(f"| daemon RSS after the events{label} | {reloads[-1] / 1024:.1f} MB | — |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
