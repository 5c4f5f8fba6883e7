"""The soak orchestrator: starts the processes, injects the faults, runs the checker, reports.

What a soak run is, its processes and its options: :mod:`gloved.soak` and docs/soak.md.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import pathlib
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from typing import IO, Any

import numpy as np

from gloved.cli import RATE, SECONDS, TIMEOUT, number_type
from gloved.cli.glovectl import OneLineParser
from gloved.soak import checker as sc
from gloved.soak import faults as soak_faults
from gloved.soak.fake import SENT_DTYPE
from gloved.soak.router import command as router_command
from gloved.soak.subscriber import RECORD_DTYPE, client_config
from gloved.testing import Stopped, free_port, spawn, stand_in_model, stop_on_signals

ROOT = pathlib.Path(__file__).resolve().parents[2]
WEST_HOGAN = ROOT.parent / "shared" / "data" / "west_hogan_r2g"
#: router restarts in the warm-up round of a run long enough to judge memory growth: the
#: daemon's RSS rose 0.8-1.1 MB over its first 5 Zenoh reconnects, 0.1-0.3 MB over the next 5
#: and 0.02-0.09 MB over the 5 after (docs/soak.md, "Warm-up"), its Python heap flat throughout
ROUTER_WARMUP_LONG = 10
LONG_RUN_S = 20 * 60.0
#: glove type (the modelling converter's name) per fake protocol
GLOVE_TYPE = {
    "dg5-vhand": "dg5-vhand",
    "lucidgloves": "lucidgloves",
    "5dt-ultra-serial": "5dt-ultra",
    "5dt-serial": "5dt-ultra",
}


def parse_duration(text: str) -> float:
    """``90``, ``90s``, ``30m``, ``2h``, ``1h30m`` -> seconds."""
    num = r"(\d+(?:\.\d+)?)"
    m = re.fullmatch(rf"\s*(?:{num}h)?\s*(?:{num}m)?\s*(?:{num}s?)?\s*", text)
    if not text.strip() or not m or not any(m.groups()):
        raise ValueError(f"--duration {text!r}: give e.g. 90s, 30m, 2h or 1h30m")
    h, mi, s = (float(g) if g else 0.0 for g in m.groups())
    return h * 3600 + mi * 60 + s


def now_ns() -> int:
    return time.monotonic_ns()


class LineProc:
    """A child process whose stdout lines are read by a thread into a queue."""

    def __init__(
        self,
        name: str,
        argv: list[str],
        log_path: pathlib.Path,
        *,
        stdin: bool = False,
        env: dict[str, str] | None = None,
    ) -> None:
        self.name = name
        self._log: IO[bytes] = open(log_path, "ab")  # noqa: SIM115 - closed in close()
        # the parent-death signal: no part outlives the soak, even a soak killed with SIGKILL
        self.proc = spawn(
            argv,
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
            bufsize=1,
            env=env,
            start_new_session=True,
        )
        self.lines: queue.Queue[str | None] = queue.Queue()
        self._thread = threading.Thread(target=self._pump, name=f"{name}-stdout", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def expect(self, prefix: str, timeout_s: float) -> str:
        """The next stdout line starting with ``prefix``; RuntimeError on timeout or exit."""
        end = time.monotonic() + timeout_s
        while True:
            left = end - time.monotonic()
            try:
                line = self.lines.get(timeout=max(0.01, left))
            except queue.Empty:
                if left <= 0:
                    raise RuntimeError(
                        f"{self.name}: no {prefix!r} line within {timeout_s} s"
                    ) from None
                continue
            if line is None:
                raise RuntimeError(
                    f"{self.name} exited (code {self.proc.wait()}) before printing {prefix!r}"
                )
            if line.startswith(prefix):
                return line

    def send(self, line: str, timeout_s: float = 15.0) -> str:
        """Write a control line, return the reply line (``ok ...`` / ``error ...``)."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        reply = self.expect("", timeout_s)
        return reply

    def send_signal(self, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            self.proc.send_signal(sig)

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 5.0) -> int:
        if self.proc.poll() is None:
            self.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.send_signal(signal.SIGKILL)
                self.proc.wait(5.0)
        self.close()
        return int(self.proc.returncode)

    def close(self) -> None:
        for f in (self.proc.stdin, self.proc.stdout):
            if f is not None:
                with contextlib.suppress(OSError):
                    f.close()
        self._log.close()


def proc_sample(pid: int) -> sc.ProcSample | None:
    """RSS (kB), threads and open fds of ``pid`` from /proc; None once it is gone."""
    try:
        status = pathlib.Path(f"/proc/{pid}/status").read_text()
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, ValueError):
        return None
    rss = threads = 0
    for line in status.splitlines():
        if line.startswith("VmRSS:"):
            rss = int(line.split()[1])
        elif line.startswith("Threads:"):
            threads = int(line.split()[1])
    return sc.ProcSample(now_ns(), rss, threads, fds)


def make_motion(protocol: str, work: pathlib.Path, rate_hz: float, use_real: bool) -> str | None:
    """A temporary recording CSV of real motion for ``protocol``, or None (built-in motion)."""
    if not use_real or not (WEST_HOGAN / "subject1.csv").exists():
        return None
    from gloved.modelling import convert

    out = work / f"motion-{GLOVE_TYPE.get(protocol, protocol)}.csv"
    if not out.exists():
        code = convert.main(
            [
                "--glove",
                GLOVE_TYPE.get(protocol, protocol),
                "-o",
                str(out),
                "--rate",
                str(min(rate_hz, 200.0)),
                str(WEST_HOGAN / "subject1.csv"),
            ]
        )
        if code != 0 or not out.exists():
            return None
    return str(out)


def ensure_models(glove_types: Sequence[str], model_dir: pathlib.Path) -> bool:
    """Make sure the daemon finds a model per glove type; True when ``model_dir`` must be used.

    The shipped models (``gloved/models/<glove_type>.npz``, ``make models``) are used where they
    exist; for a missing one :func:`gloved.testing.stand_in_model` fits a small one. A soak tests
    streaming, not accuracy, so any valid model of the right glove type will do.
    """
    from gloved.estimator.model import default_model_path

    missing = [g for g in glove_types if not default_model_path(g).exists()]
    if not missing:
        return False
    model_dir.mkdir(parents=True, exist_ok=True)
    for glove_type in glove_types:
        if glove_type in missing:
            stand_in_model(model_dir, glove_type)
        else:
            shutil.copy(default_model_path(glove_type), model_dir / f"{glove_type}.npz")
    return True


class Soak:
    """One soak run (see the module docstring). ``run()`` returns the report."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.duration_s = parse_duration(args.duration)
        self.every = soak_faults.parse_every(args.fault_every)
        self.protocols = [p.strip() for p in args.protocols.split(",") if p.strip()]
        if not self.protocols:
            raise ValueError("--protocols: give at least one, e.g. dg5-vhand,lucidgloves")
        from gloved.drivers import registry

        unknown = [p for p in self.protocols if p not in registry.FAKES]
        if unknown:
            raise ValueError(
                f"--protocols: no fake glove speaks {', '.join(unknown)}; known: "
                + ", ".join(sorted(registry.FAKES))
            )
        self.kinds = (
            tuple(k.strip() for k in args.faults.split(",")) if args.faults else sc.FAULT_KINDS
        )
        unknown = [k for k in self.kinds if k not in sc.FAULT_KINDS]
        if unknown:
            raise ValueError(
                f"--faults: unknown kind(s) {', '.join(unknown)}; known: "
                + ", ".join(sc.FAULT_KINDS)
            )
        self.names = [f"glove{i}" for i in range(args.gloves)]
        if args.router_warmup is not None and args.router_warmup < 1:
            raise ValueError(f"--router-warmup must be at least 1, got {args.router_warmup}")
        self.router_warmup = (
            args.router_warmup
            if args.router_warmup is not None
            else (ROUTER_WARMUP_LONG if self.duration_s >= LONG_RUN_S else 1)
        )
        self.glove_protocol = {
            n: self.protocols[i % len(self.protocols)] for i, n in enumerate(self.names)
        }
        self.work = pathlib.Path(args.workdir or tempfile.mkdtemp(prefix="gloved-soak-"))
        self.work.mkdir(parents=True, exist_ok=True)
        self.router_ep = f"tcp/127.0.0.1:{free_port()}"
        self.faults: list[sc.Fault] = []
        self.samples: list[sc.ProcSample] = []
        self.sub_runs: list[tuple[int, int, int]] = []
        self.fakes: dict[str, LineProc] = {}
        self.router: LineProc | None = None
        self.daemon: LineProc | None = None
        self.sub: LineProc | None = None
        self.sub_index = -1
        self.sub_started = 0
        self.session: Any = None
        self._stop_sampler = threading.Event()
        self.daemon_exit_early: tuple[int, int] | None = None
        self.log = sys.stderr if not args.quiet else open(os.devnull, "w")  # noqa: SIM115

    def say(self, text: str) -> None:
        print(f"[soak {time.strftime('%H:%M:%S')}] {text}", file=self.log, flush=True)

    # --- processes ------------------------------------------------------------------------
    def start_router(self) -> None:
        argv = router_command(self.router_ep)
        self.router = LineProc("router", argv, self.work / "router.log")
        if argv[0].endswith("zenohd"):
            time.sleep(1.0)
        else:
            self.router.expect("ready", 20)

    def start_fake(self, name: str) -> None:
        protocol = self.glove_protocol[name]
        argv = [
            sys.executable,
            "-m",
            "gloved.soak.fake",
            "--protocol",
            protocol,
            "--rate",
            str(self.args.rate),
            "--seed",
            str(self.args.seed),
            "--hand",
            "left" if self.names.index(name) % 2 == 0 else "right",
            "--link",
            str(self.work / name),
            "--log",
            str(self.work / name),
        ]
        motion = make_motion(protocol, self.work, self.args.rate, not self.args.builtin_motion)
        if motion:
            argv += ["--motion", motion]
        fake = LineProc(name, argv, self.work / f"{name}.log", stdin=True)
        fake.expect("ready", 20)
        self.fakes[name] = fake

    def daemon_config(self) -> pathlib.Path:
        path = self.work / "gloved.toml"
        path.write_text(
            "# written by gloved.soak\n"
            "[daemon]\n"
            'name = "soak"\n'
            f'profile_dir = "{self.work / "profiles"}"\n'
            'log_level = "info"\n'
            "[gloves]\n"
            "autodetect = false\n"
            f"stall_timeout_s = {self.args.stall_timeout}\n"
            "reconnect_min_s = 0.05\n"
            f"reconnect_max_s = {self.args.reconnect_max}\n"
            "[calibration]\n"
            "auto = false\n"
            "[zenoh]\n"
            'mode = "client"\n'
            "listen = []\n"
            f'connect = ["{self.router_ep}"]\n'
        )
        return path

    def start_daemon(self) -> None:
        if self.args.daemon_cmd:
            prefix = self.args.daemon_cmd.split()
        else:
            exe = pathlib.Path(sys.executable).parent / "gloved"
            prefix = [str(exe)] if exe.exists() else [sys.executable, "-m", "gloved.daemon.main"]
        argv = [
            *prefix,
            "--config",
            str(self.daemon_config()),
            "--no-calibrate",
            "--mode",
            "client",
            "--connect",
            self.router_ep,
        ]
        types = sorted({GLOVE_TYPE[p] for p in self.glove_protocol.values()})
        if ensure_models(types, self.work / "models"):
            argv += ["--model-dir", str(self.work / "models")]
        for name in self.names:
            argv += ["--port", f"{self.glove_protocol[name]}:{self.work / name}"]
        self.say("daemon: " + " ".join(argv))
        self.daemon = LineProc("daemon", argv, self.work / "daemon.log")

    def start_subscriber(self) -> None:
        self.sub_index += 1
        argv = [
            sys.executable,
            "-m",
            "gloved.soak.subscriber",
            "--connect",
            self.router_ep,
            "--out",
            str(self.work / f"sub-{self.sub_index}"),
        ]
        self.sub_started = now_ns()
        self.sub = LineProc(f"subscriber-{self.sub_index}", argv, self.work / "subscriber.log")
        self.sub.expect("ready", 30)

    def stop_subscriber(self, sig: int) -> None:
        if self.sub is not None:
            self.sub.stop(sig)
            self.sub_runs.append((self.sub_index, self.sub_started, now_ns()))
            self.sub = None

    def open_session(self) -> None:
        import zenoh

        self.session = zenoh.open(client_config(self.router_ep))

    def sampler(self) -> None:
        period = self.args.sample_every
        while not self._stop_sampler.wait(period):
            d = self.daemon
            if d is None:
                continue
            if d.proc.poll() is not None:
                if self.daemon_exit_early is None:
                    self.daemon_exit_early = (int(d.proc.returncode), now_ns())
                    self.say(f"DAEMON EXITED with code {d.proc.returncode}")
                continue
            s = proc_sample(d.proc.pid)
            if s is not None:
                self.samples.append(s)

    def wait_streaming(self, timeout_s: float = 60.0) -> None:
        """Until the subscriber has seen a pose from every glove."""
        end = time.monotonic() + timeout_s
        path = self.work / f"sub-{self.sub_index}.gloves.jsonl"
        while time.monotonic() < end:
            n = len(path.read_text().splitlines()) if path.exists() else 0
            if n >= len(self.names):
                return
            if self.daemon is not None and self.daemon.proc.poll() is not None:
                raise RuntimeError(
                    f"the daemon exited with code {self.daemon.proc.returncode} "
                    f"at start-up; see {self.work / 'daemon.log'}"
                )
            time.sleep(0.2)
        raise RuntimeError(
            f"not every glove streamed within {timeout_s:g} s; see {self.work / 'daemon.log'}"
        )

    # --- faults ---------------------------------------------------------------------------
    def fake_cmd(self, name: str, line: str) -> str:
        reply = self.fakes[name].send(line)
        if not reply.startswith("ok"):
            raise RuntimeError(f"{name}: {line!r} -> {reply!r}")
        return reply

    def inject(self, pf: soak_faults.PlannedFault) -> sc.Fault:
        f = sc.Fault(pf.kind, pf.target, now_ns(), 0, True, dict(pf.params))
        p = pf.params
        try:
            if pf.kind == "garbage":
                self.fake_cmd(pf.target or "", f"garbage {p['n']}")
            elif pf.kind in sc.CORRUPTIONS:  # truncated, bad_checksum, byte_loss, …
                for _ in range(p["count"]):
                    self.fake_cmd(pf.target or "", pf.kind)
            elif pf.kind in ("stall_short", "stall_long"):
                self.fake_cmd(pf.target or "", f"stall {p['s']}")
                time.sleep(p["s"])
            elif pf.kind == "unplug":
                self.fake_cmd(pf.target or "", "unplug")
                time.sleep(p["down_s"])
                f.detail["new_path"] = self.fake_cmd(pf.target or "", "replug").split()[-1]
            elif pf.kind == "mute":
                self.fake_cmd(pf.target or "", "mute")
                self.fake_cmd(pf.target or "", "unplug")
                time.sleep(p["down_s"])
                f.detail["new_path"] = self.fake_cmd(pf.target or "", "replug").split()[-1]
                time.sleep(p["muted_s"])
                self.fake_cmd(pf.target or "", "unmute")
            elif pf.kind == "subscriber_kill":
                self.stop_subscriber(signal.SIGKILL)
                time.sleep(p["down_s"])
                self.start_subscriber()
            elif pf.kind == "router_restart":
                assert self.router is not None
                self.router.stop(signal.SIGKILL)
                time.sleep(p["down_s"])
                self.start_router()
            elif pf.kind == "sighup":
                assert self.daemon is not None
                self.daemon.send_signal(signal.SIGHUP)
            elif pf.kind == "bad_query":
                f.detail.update(self.bad_queries())
            else:
                raise ValueError(f"unknown fault kind {pf.kind!r}")
        except Exception as err:  # recorded as a failed fault, the run goes on
            f.ok = False
            f.detail["error"] = f"{type(err).__name__}: {err}"
        f.t_end_ns = now_ns()
        return f

    def bad_queries(self) -> dict[str, Any]:
        """Malformed requests to every queryable; which ones were not refused."""
        import msgpack

        payloads: dict[str, bytes] = {
            "not msgpack": b"\xc1\xc1\xc1",
            "truncated msgpack": b"\x92\x01",
            "not a map": msgpack.packb([1, 2, 3]),
            "wrong types": msgpack.packb({"user": 5, "hold_s": "long"}),
            "out of range": msgpack.packb({"hold_s": 1e9}),
            "bad user": msgpack.packb({"user": "../../etc/passwd"}),
            "huge": os.urandom(1 << 20),
            "huge map": msgpack.packb({"user": "x" * 200_000}),
        }
        # every queryable of docs/wire-contract.md ("Key expressions"): the action key of each
        # glove by its own name (found from the status replies) and by wildcard, where even a
        # valid start must be refused (no wildcard may change state)
        payloads["valid start"] = msgpack.packb({"action": "start", "user": "soak"})
        gloves = sorted({str(r.ok.key_expr).rsplit("/", 1)[0]
                         for r in self.session.get("gloved/*/status", timeout=3.0)
                         if r.ok is not None and not str(r.ok.key_expr).startswith(
                             "gloved/@daemon")})  # fmt: skip
        selectors = (
            "gloved/*/@calibrate",
            "gloved/**/@calibrate",
            "gloved/*/calibration",
            "gloved/*/status",
            "gloved/@daemon/*/status",
            *(f"{g}/@calibrate" for g in gloves),
        )
        replies: dict[str, int] = {"ok": 0, "err": 0}
        accepted: list[str] = []
        sent = 0
        for sel in selectors:
            for label, payload in payloads.items():
                if label == "valid start" and "*" not in sel:
                    continue  # a valid start on a glove's own key would really calibrate
                sent += 1
                for reply in self.session.get(sel, payload=payload, timeout=3.0):
                    if reply.ok is not None:
                        replies["ok"] += 1
                        if sel.endswith("/@calibrate") and _accepted(reply.ok):
                            accepted.append(f"{reply.ok.key_expr} {label}")
                    else:
                        replies["err"] += 1
        return {"requests": sent, "replies": replies, "accepted": accepted}

    # --- the run --------------------------------------------------------------------------
    def run(self) -> sc.Report:
        a = self.args
        self.say(f"work dir {self.work}; router {self.router_ep}")
        sampler = threading.Thread(target=self.sampler, name="sampler", daemon=True)
        t_begin = now_ns()
        try:
            self.start_router()
            for name in self.names:
                self.start_fake(name)
            self.start_subscriber()
            self.start_daemon()
            self.open_session()
            sampler.start()
            self.wait_streaming()
            t_begin = now_ns()
            schedule = soak_faults.plan(
                self.duration_s,
                self.every,
                self.names,
                seed=a.seed,
                kinds=self.kinds,
                warmup_s=a.warmup,
                tail_s=a.tail,
                stall_timeout_s=a.stall_timeout,
                router_warmup=self.router_warmup,
            )
            (self.work / "schedule.json").write_text(
                json.dumps([pf.__dict__ for pf in schedule], indent=1)
            )
            self.say(f"streaming; {len(schedule)} faults planned over {self.duration_s:g} s")
            for pf in schedule:
                wait = t_begin / 1e9 + pf.at_s - now_ns() / 1e9
                if wait > 0:
                    time.sleep(wait)
                if self.daemon_exit_early is not None:
                    break
                fault = self.inject(pf)
                self.faults.append(fault)
                self.say(
                    f"fault {len(self.faults)}/{len(schedule)} {fault.kind} "
                    f"{fault.target or ''} {'ok' if fault.ok else fault.detail.get('error')}"
                )
            left = t_begin / 1e9 + self.duration_s - now_ns() / 1e9
            if left > 0 and self.daemon_exit_early is None:
                time.sleep(left)
            t_stop = now_ns()
            time.sleep(1.5)  # everything sent before the stop mark reaches the subscriber
        finally:
            t_stop_final = now_ns()
            self._stop_sampler.set()
            if sampler.is_alive():
                sampler.join(5)
            exit_code = self.shutdown()
        if "t_stop" not in locals():
            t_stop = t_stop_final
        return self.judge(t_begin, t_stop, exit_code)

    def shutdown(self) -> int | None:
        for fake in self.fakes.values():
            with contextlib.suppress(OSError, RuntimeError, ValueError):
                fake.send("quit", 10)
            fake.stop()
        code: int | None = None
        if self.daemon is not None:
            early = self.daemon.proc.poll() is not None
            code = self.daemon.stop(signal.SIGTERM, 10)
            if early and self.daemon_exit_early is None:
                self.daemon_exit_early = (code, now_ns())
        self.stop_subscriber(signal.SIGTERM)
        if self.session is not None:
            with contextlib.suppress(Exception):
                self.session.close()
        if self.router is not None:
            self.router.stop(signal.SIGTERM)
        return code

    def judge(self, t_begin: int, t_stop: int, exit_code: int | None) -> sc.Report:
        """Save the run's own facts to ``run.json`` beside the logs, then check it all."""
        a = self.args
        facts = {
            "glove_protocol": self.glove_protocol,
            "faults": [dataclasses.asdict(f) for f in self.faults],
            "proc": [dataclasses.asdict(p) for p in self.samples],
            "subscriber_runs": self.sub_runs,
            "t_begin_ns": t_begin,
            "t_stop_ns": t_stop,
            "daemon_exit_early": self.daemon_exit_early,
            "daemon_exit_code": exit_code,
            "options": {
                "duration": a.duration,
                "rate_hz": a.rate,
                "gloves": a.gloves,
                "protocols": a.protocols,
                "fault_every": a.fault_every,
                "seed": a.seed,
                "stall_timeout_s": a.stall_timeout,
                "motion": "built-in"
                if a.builtin_motion or not (WEST_HOGAN / "subject1.csv").exists()
                else "West & Hogan subject1 through the sensor model",
            },
            "limits": dataclasses.asdict(
                sc.Limits(
                    max_reconnect_s=a.max_reconnect,
                    warmup_s=min(300.0, 0.25 * self.duration_s),
                    max_transit_loss=a.max_transit_loss / 100.0,
                    required_faults=self.kinds if a.require_all_faults else (),
                    warmup_counts={"router_restart": self.router_warmup},
                )
            ),
        }
        (self.work / "run.json").write_text(json.dumps(facts, indent=1))
        run, limits = load_run(self.work)
        return sc.check(run, limits)


def load_run(work: pathlib.Path) -> tuple[sc.SoakRun, sc.Limits]:
    """A finished run's :class:`~gloved.soak.checker.SoakRun` from its work directory."""
    from gloved.drivers import registry

    facts = json.loads((work / "run.json").read_text())
    sent: dict[str, sc.SentLog] = {}
    for name, proto in facts["glove_protocol"].items():
        rec = _read_records(work / f"{name}.sent.bin", SENT_DTYPE)
        modulo = registry.fake_protocol_class(proto).device_seq_modulo
        sent[name] = sc.SentLog.from_records(name, proto, rec, modulo)
    parts: dict[str, list[np.ndarray]] = {}
    errors: list[dict[str, Any]] = []
    sub_runs = [tuple(r) for r in facts["subscriber_runs"]]
    for run_index, _t0, _t1 in sub_runs:
        prefix = work / f"sub-{run_index}"
        rec = _read_records(pathlib.Path(f"{prefix}.bin"), RECORD_DTYPE)
        gloves = {}
        with contextlib.suppress(OSError):
            for line in pathlib.Path(f"{prefix}.gloves.jsonl").read_text().splitlines():
                with contextlib.suppress(ValueError):
                    d = json.loads(line)
                    gloves[int(d["index"])] = str(d["glove"])
        with contextlib.suppress(OSError):
            for line in pathlib.Path(f"{prefix}.errors.jsonl").read_text().splitlines():
                with contextlib.suppress(ValueError):
                    errors.append(json.loads(line))
        for idx, glove in gloves.items():
            sel = rec[rec["glove"] == idx]
            runs = np.full(sel.shape[0], run_index, np.int64)
            parts.setdefault(glove, []).append(_with_run(sel, runs))
    received = {}
    for glove, chunks in parts.items():
        allrec = np.concatenate(chunks)
        received[glove] = sc.Received(
            glove=glove,
            run=allrec["run"],
            seq=allrec["seq"],
            t_mono_ns=allrec["t_mono_ns"],
            recv_mono_ns=allrec["recv_mono_ns"],
            device_seq=allrec["device_seq"],
            raw=allrec["raw"],
        )
    early = facts["daemon_exit_early"]
    run = sc.SoakRun(
        sent=sent,
        received=received,
        faults=[sc.Fault(**f) for f in facts["faults"]],
        proc=[sc.ProcSample(**p) for p in facts["proc"]],
        t_begin_ns=facts["t_begin_ns"],
        t_stop_ns=facts["t_stop_ns"],
        subscriber_runs=sub_runs,
        decode_errors=errors,
        daemon_exit_early=tuple(early) if early else None,
        daemon_exit_code=facts["daemon_exit_code"],
        options={**facts["options"], "workdir": str(work)},
    )
    lim = facts["limits"]
    lim["required_faults"] = tuple(lim["required_faults"])
    return run, sc.Limits(**lim)


def _read_records(path: pathlib.Path, dtype: np.dtype) -> np.ndarray:
    """Whole records of ``dtype`` from ``path`` (a torn last record, after a SIGKILL, dropped)."""
    try:
        data = path.read_bytes()
    except OSError:
        return np.zeros(0, dtype)
    n = len(data) // dtype.itemsize
    return np.frombuffer(data[: n * dtype.itemsize], dtype).copy()


def _with_run(rec: np.ndarray, runs: np.ndarray) -> np.ndarray:
    out = np.zeros(rec.shape[0], [*RECORD_DTYPE.descr, ("run", "<i8")])
    for field in RECORD_DTYPE.names or ():
        out[field] = rec[field]
    out["run"] = runs
    return out


def _glove_count(text: str) -> int:
    """``--gloves``: 1 to 16 fake gloves."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= 16:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of gloves from 1 to 16")
    return n


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = parser or OneLineParser(prog="python -m gloved.soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", default="30m", help="run length: 90s, 30m, 2h (default 30m)")
    p.add_argument("--rate", type=RATE, default=1000.0, help="frames/s per glove (default 1000)")
    p.add_argument(
        "--gloves", type=_glove_count, default=2, help="number of fake gloves (default 2)"
    )
    p.add_argument(
        "--protocols",
        default="dg5-vhand,lucidgloves",
        help="protocols, assigned to the gloves in turn (default dg5-vhand,lucidgloves)",
    )
    p.add_argument(
        "--fault-every",
        default="20-40",
        metavar="A-B",
        help="seconds between faults, uniform in [A, B] (default 20-40)",
    )
    p.add_argument(
        "--faults",
        default="",
        help="comma-separated fault kinds (default: all: " + ",".join(sc.FAULT_KINDS) + ")",
    )
    p.add_argument(
        "--require-all-faults",
        action="store_true",
        help="fail unless every selected fault kind was injected at least once",
    )
    p.add_argument("--seed", type=int, default=1, help="seed of the fault schedule (default 1)")
    p.add_argument("--report", metavar="FILE", help="write the text report here (and FILE.json)")
    p.add_argument("--workdir", help="keep logs here (default: a new temporary directory)")
    p.add_argument("--keep", action="store_true", help="keep the temporary work directory")
    p.add_argument(
        "--stall-timeout",
        type=TIMEOUT,
        default=1.0,
        help="the daemon's stall timeout for the run, s (default 1.0)",
    )
    p.add_argument(
        "--reconnect-max",
        type=TIMEOUT,
        default=0.5,
        help="the daemon's reconnect backoff ceiling for the run, s (default 0.5)",
    )
    p.add_argument(
        "--max-reconnect",
        type=TIMEOUT,
        default=2.0,
        help="fail when a replugged glove takes longer to stream again, s (default 2)",
    )
    p.add_argument("--warmup", type=SECONDS, default=5.0, help="no faults in the first N s")
    p.add_argument(
        "--router-warmup",
        type=int,
        default=None,
        metavar="N",
        help="router restarts in the warm-up round, before memory growth is judged "
        f"(default {ROUTER_WARMUP_LONG} for runs of {LONG_RUN_S / 60:g} min or more, "
        "else 1)",
    )
    p.add_argument(
        "--tail",
        type=SECONDS,
        default=20.0,
        help="no faults in the last N s, so transient threads settle (default 20)",
    )
    p.add_argument(
        "--max-transit-loss",
        type=number_type("a percentage", low=0.0, high=100.0),
        default=0.5,
        metavar="PERCENT",
        help="poses dropped on the way with no outage to explain them, before it "
        "fails (default 0.5 %%)",
    )
    p.add_argument(
        "--sample-every",
        type=TIMEOUT,
        default=2.0,
        help="seconds between /proc samples of the daemon (default 2)",
    )
    p.add_argument(
        "--builtin-motion",
        action="store_true",
        help="play the fakes' built-in motion even where real recordings exist",
    )
    p.add_argument(
        "--daemon-cmd",
        default="",
        help="argv prefix that starts the daemon (default: the installed gloved)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument(
        "--recheck", metavar="WORKDIR", help="only re-run the checker on a kept work directory"
    )
    return p


def run_from_args(args: argparse.Namespace) -> int:
    if args.recheck:
        work = pathlib.Path(args.recheck)
        if not (work / "run.json").is_file():
            print(
                f"soak: {work}/run.json not found: --recheck needs the work directory of a "
                "run (kept after a failing run, or with --keep / --workdir)",
                file=sys.stderr,
            )
            return 2
        run, limits = load_run(work)
        rechecked = sc.check(run, limits)
        print(sc.render(rechecked))
        return 0 if rechecked.passed else 1
    try:
        soak = Soak(args)
    except ValueError as err:
        print(f"soak: {err}", file=sys.stderr)
        return 2
    report: sc.Report | None = None
    try:
        with stop_on_signals():  # SIGTERM / SIGHUP stop every part, as Ctrl-C does
            report = soak.run()
    except RuntimeError as err:  # a part that would not start: the soak fails
        print(f"soak: FAIL: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as err:
        why = f"by {err}" if isinstance(err, Stopped) else "by Ctrl-C"
        print(f"soak: stopped {why}; every part stopped, nothing judged", file=sys.stderr)
        return 130
    finally:
        if not args.workdir and not args.keep:
            if report is not None and report.passed:
                shutil.rmtree(soak.work, ignore_errors=True)
            else:
                print(f"soak: logs kept in {soak.work}", file=sys.stderr)
    text = sc.render(report)
    print(text)
    if args.report:
        pathlib.Path(args.report).write_text(text)
        pathlib.Path(args.report + ".json").write_text(
            json.dumps(report.to_json(), indent=1, default=str)
        )
    return 0 if report.passed else 1


def main(argv: Sequence[str] | None = None) -> int:
    return run_from_args(build_parser().parse_args(argv))


def _accepted(sample: Any) -> bool:
    """Whether a reply of the action key says the request was accepted (a ritual started)."""
    import msgpack

    try:
        doc = msgpack.unpackb(sample.payload.to_bytes())
    except (ValueError, msgpack.UnpackException):
        return True  # not the contract's reply: count it against the daemon
    return not isinstance(doc, dict) or bool(doc.get("accepted", True))
