"""One fake glove in its own process for soak runs, with a sent-log file and a stable port name.

``python -m gloved.soak.fake --protocol dg5-vhand --rate 1000 --link DIR/glove0 --log DIR/glove0``

Runs :class:`gloved.drivers.fake.FakeGlove` (real pty, the protocol's real bytes) and adds what a
soak needs around it:

- **A stable port name.** ``--link`` is a symlink to the current pty slave (``/dev/pts/N``). On
  ``unplug`` it is removed, as a real ``/dev/serial/by-id/...`` link vanishes with the device; on
  ``replug`` the fake opens a new pty and the link is re-created pointing at it (atomically, via
  a temporary name and ``os.replace``). The daemon is given the link as ``--port``, so it can
  follow a glove that comes back on a new pty path, as it would follow a by-id link.
- **A sent-log file** ``<log>.sent.bin``: every entry of the fake's log (frames, corrupted frames,
  garbage, replies), appended as fixed-size records (:data:`SENT_DTYPE`) by a drain thread every
  20 ms, flushed each time. ``counter`` is the fake's valid-frame counter (-1 for anything else),
  ``kind`` an index into :data:`SENT_KINDS`, ``t_ns`` ``CLOCK_MONOTONIC`` just after the write,
  ``epoch`` the pty generation (+1 per replug), ``raw`` the 5 encoded values (NaN when none).
- **A control channel on stdin/stdout**: one command per line, exactly
  :meth:`FakeGlove.command`'s line protocol (``garbage 64``, ``truncated``, ``bad_checksum``,
  ``byte_loss``, ``digit_sub``, ``letter_sub``, ``impostor``, ``stall 1.5``, ``mute``,
  ``unmute``, ``status``...) plus ``unplug`` / ``replug`` (which also
  manage the link) and ``quit``; each command gets one reply line starting ``ok`` or ``error``.

Prints ``ready <pty path>`` once streaming can start. Exits 0 on ``quit``, EOF on stdin, SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import IO

import numpy as np

from gloved.drivers import registry
from gloved.drivers.fake import FakeGlove, Sent
from gloved.drivers.motion import load_motion_csv

#: values of a sent record's ``kind`` field (index into this tuple)
SENT_KINDS = (
    "frame",
    "garbage",
    "truncated",
    "bad_checksum",
    "reply",
    "other",
    "byte_loss",
    "digit_sub",
    "letter_sub",
    "impostor",
)
SENT_DTYPE = np.dtype(
    [("counter", "<i8"), ("kind", "u1"), ("epoch", "<i4"), ("t_ns", "<i8"), ("raw", "<f8", (5,))]
)
_KIND_INDEX = {k: i for i, k in enumerate(SENT_KINDS)}
_NAN5 = np.full(5, np.nan)


def point_link(link: str, target: str) -> None:
    """Make ``link`` a symlink to ``target``, replacing any old link atomically."""
    tmp = f"{link}.tmp{os.getpid()}"
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)
    os.symlink(target, tmp)
    os.replace(tmp, link)


def remove_link(link: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(link)


class SentLogWriter:
    """Drains ``fake.log`` (a deque the streaming thread appends to) into ``<log>.sent.bin``."""

    def __init__(self, fake: FakeGlove, path: str) -> None:
        self.fake = fake
        self._file: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.n_written = 0
        self._thread = threading.Thread(target=self._run, name="sent-log", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.02):
            self.drain()

    def drain(self) -> None:
        with self._lock:
            if self._file.closed:
                return
            entries: list[Sent] = []
            log = self.fake.log
            while log:
                entries.append(log.popleft())  # deque.popleft vs append: thread-safe
            if not entries:
                return
            rec = np.zeros(len(entries), SENT_DTYPE)
            for i, s in enumerate(entries):
                rec[i] = (
                    s.counter,
                    _KIND_INDEX.get(s.kind, _KIND_INDEX["other"]),
                    s.epoch,
                    s.t_ns,
                    s.raw if s.raw is not None else _NAN5,
                )
            self._file.write(rec.tobytes())
            self._file.flush()
            self.n_written += len(entries)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.drain()
        with self._lock:
            self._file.close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gloved.soak.fake", description=__doc__)
    parser.add_argument("--protocol", required=True, choices=sorted(registry.FAKES))
    parser.add_argument("--rate", type=float, default=100.0, help="frames per second")
    parser.add_argument("--jitter", type=float, default=0.0, help="rate jitter, 0..1")
    parser.add_argument("--hand", choices=("left", "right"), default="left")
    parser.add_argument("--motion", default=None, help="recording CSV (s_* columns)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--link", required=True, help="stable symlink to keep pointed at the pty")
    parser.add_argument("--log", required=True, help="file prefix for the sent log")
    args = parser.parse_args(argv)

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    protocol = registry.fake_protocol_class(args.protocol)(hand=args.hand)
    motion = load_motion_csv(args.motion) if args.motion else None
    fake = FakeGlove(
        protocol,
        motion,
        rate_hz=args.rate,
        jitter=args.jitter,
        seed=args.seed,
        on_replug=lambda path: point_link(args.link, path),
        log_limit=None,
    )
    point_link(args.link, fake.path)
    writer = SentLogWriter(fake, args.log + ".sent.bin")
    fake.start()
    print(f"ready {fake.path}", flush=True)

    def serve() -> None:
        for line in sys.stdin:
            cmd = line.strip()
            if not cmd:
                continue
            if cmd == "quit":
                break
            if cmd == "unplug":
                reply = fake.command("unplug")
                remove_link(args.link)
            else:
                reply = fake.command(cmd)
            print(reply, flush=True)
        stop.set()

    threading.Thread(target=serve, name="control", daemon=True).start()
    try:
        while not stop.wait(0.5):
            pass
    finally:
        fake.close()
        writer.close()
        remove_link(args.link)
    print("ok bye", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
