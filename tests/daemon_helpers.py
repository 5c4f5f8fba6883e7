"""Helpers for the daemon tests: a test model, free ports, subprocess gloved, Zenoh sessions.

``make_test_model`` (``gloved.testing.stand_in_model``) fits a small model from the estimator's
synthetic trials (scaled into the glove's raw range) so the daemon tests do not depend on the
shipped models being built; when ``gloved/models/<glove_type>.npz`` exists the daemon would use
that instead of ``--model-dir``. ``free_port`` is ``gloved.testing.free_port``.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import msgpack
import numpy as np
import zenoh

from gloved.testing import free_port as free_port
from gloved.testing import spawn, stand_in_model

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: a small test model: ``make_test_model(model_dir, glove_type)`` -> its path (fitted once)
make_test_model = stand_in_model


def zenoh_session(connect: str) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    return zenoh.open(conf)


class Gloved:
    """``gloved`` as a subprocess with its stderr collected."""

    def __init__(self, args: list[str], env: dict[str, str] | None = None) -> None:
        self.endpoint = ""
        self.proc = spawn(
            [sys.executable, "-m", "gloved.daemon.main", *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, **(env or {})},
            cwd=ROOT,
        )
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._drain, daemon=True)
        self._t.start()

    def _drain(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))

    @property
    def log(self) -> str:
        return "\n".join(self.lines)

    def terminate(self, timeout_s: float = 5.0) -> tuple[int, float]:
        """SIGTERM; (exit code, seconds until exit)."""
        t0 = time.monotonic()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        dt = time.monotonic() - t0
        self._t.join(2)
        if self.proc.stderr:
            self.proc.stderr.close()
        return rc, dt


def stream_args(
    *, ep: str, models: Any, profiles: Any, ports: list[str], config: Any = None
) -> list[str]:
    """The command line of a test daemon that streams at once: listening on ``ep``, the
    models and profiles of the test's folders, these ``--port`` specs, no ritual."""
    args = ["--config", str(config)] if config is not None else []
    for port in ports:
        args += ["--port", port]
    return [*args, "--listen", ep, "--model-dir", str(models), "--profile-dir", str(profiles),
            "--no-calibrate"]  # fmt: skip


@contextlib.contextmanager
def gloved(args: list[str], env: dict[str, str] | None = None) -> Iterator[Gloved]:
    g = Gloved(args, env)
    try:
        yield g
    finally:
        g.terminate()


def wait_for(pred: Callable[[], Any], timeout_s: float, step_s: float = 0.02) -> Any:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = pred()
        if value:
            return value
        time.sleep(step_s)
    return pred()


def decode(sample: Any) -> dict[str, Any]:
    return msgpack.unpackb(sample.payload.to_bytes(), raw=False)


def constant_motion(raw: list[float]) -> Any:
    from gloved.drivers.motion import Motion

    return Motion(np.array([0.0, 1.0]), np.array([raw, raw], dtype=float), name="hold")


SUBSCRIBER_SCRIPT = r"""
import json, os, signal, struct, sys, threading, time, zenoh
ep, key, out = sys.argv[1], sys.argv[2], sys.argv[3]
conf = zenoh.Config()
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("listen/endpoints", "[]")
conf.insert_json5("connect/endpoints", json.dumps([ep]))
session = zenoh.open(conf)
chunks = []
lock = threading.Lock()
def on_sample(sample):
    data = sample.payload.to_bytes()
    with lock:
        chunks.append(struct.pack("<qI", time.monotonic_ns(), len(data)) + data)
        if len(chunks) == 1:
            print("first", flush=True)
sub = session.declare_subscriber(key, on_sample)
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *a: stop.set())
print("ready", flush=True)
stop.wait()
with lock, open(out, "wb") as fh:
    fh.write(b"".join(chunks))
os._exit(0)
"""


class Subscriber:
    """A Zenoh subscriber in its own process (no GIL shared with fakes or the test), logging
    every sample's receive time and payload; ``stop()`` returns ``[(recv_mono_ns, dict)]``."""

    def __init__(self, endpoint: str, key: str, out: pathlib.Path) -> None:
        self.out = out
        self.proc = spawn(
            [sys.executable, "-c", SUBSCRIBER_SCRIPT, endpoint, key, str(out)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline().strip()
        if line != "ready":
            self.proc.kill()
            raise RuntimeError(f"subscriber did not start: {line!r}")

    def wait_first(self, timeout_s: float = 15.0) -> bool:
        """Block until the first sample arrived (the subscription is routed)."""
        import select

        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        return bool(ready) and self.proc.stdout.readline().strip() == "first"

    def stop(self) -> list[tuple[int, dict[str, Any]]]:
        import struct

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(20)
        if self.proc.stdout:
            self.proc.stdout.close()
        data = self.out.read_bytes() if self.out.exists() else b""
        out = []
        i = 0
        while i < len(data):
            t, n = struct.unpack_from("<qI", data, i)
            i += 12
            out.append((t, msgpack.unpackb(data[i : i + n], raw=False)))
            i += n
        return out
