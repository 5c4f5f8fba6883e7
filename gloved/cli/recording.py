"""``glovectl record|replay``: a glove's frames to a recording CSV, and a recording back through
a fake glove.

    glovectl record FILE [GLOVE] [--seconds N]      poses (raw + angles) to a recording CSV
    glovectl replay FILE [--protocol P] [--rate HZ] play a recording through a fake glove

``record`` is a Zenoh client of a running gloved (found as in :mod:`gloved.cli.daemon`) and
writes the recording format of :mod:`gloved.drivers.recording_format` with three more columns,
``seq, device_seq, confidence``; ``replay`` plays a recording's ``s_*`` columns through a fake
glove on a pty and prints its path, for ``gloved --port PROTOCOL:PATH``.
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import sys
import threading
import time
from typing import Any

from gloved.cli import RATE, SECONDS
from gloved.cli.daemon import add_connection_args, open_session, payload_of, pick_glove
from gloved.daemon import wire
from gloved.drivers.recording_format import RecordingWriter

#: columns ``glovectl record`` adds after the recording format's own
RECORD_EXTRA = ("seq", "device_seq", "confidence")


def _writable(path: str) -> str | None:
    """Why ``path`` cannot be written as a new file (None: it can), said with the fix."""
    folder = pathlib.Path(path).parent
    if pathlib.Path(path).is_dir():
        return f"{path} is a folder; fix: give a file name, e.g. {path.rstrip('/')}/take1.csv"
    if not folder.is_dir():
        return f"no folder {folder} for {path}; fix: create it (mkdir -p {folder}) or pick another"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"cannot write in {folder}; fix: pick a folder you may write to"
    return None


def cmd_record(args: argparse.Namespace) -> int:
    problem = _writable(args.file)
    if problem:
        print(f"glovectl record: {problem}", file=sys.stderr)
        return 2
    session = open_session(args)
    sub = None
    count = 0
    try:
        gid = pick_glove(session, args.glove, args.timeout)
        lock = threading.Lock()
        rows: list[dict[str, Any]] = []

        def on_pose(sample: Any) -> None:
            try:
                p = payload_of(sample)
            except ValueError:
                return
            with lock:
                rows.append(p)

        try:
            fh = open(args.file, "w", newline="")  # noqa: SIM115 - closed below
        except OSError as err:
            print(f"glovectl record: cannot write {args.file}: {err.strerror}", file=sys.stderr)
            return 1
        with fh:
            writer = RecordingWriter(fh, wire.JOINT_NAMES, extra=RECORD_EXTRA)
            sub = session.declare_subscriber(wire.key(gid, "pose"), on_pose)
            t0: int | None = None
            end = time.monotonic() + args.seconds if args.seconds else math.inf
            print(f"recording {gid} to {args.file} (Ctrl-C to stop)", file=sys.stderr)
            try:
                while time.monotonic() < end:
                    time.sleep(0.1)
                    with lock:
                        batch, rows[:] = list(rows), []
                    for p in batch:
                        t0 = p["t_mono_ns"] if t0 is None else t0
                        writer.row(
                            args.trial,
                            args.pattern,
                            (p["t_mono_ns"] - t0) / 1e9,
                            p["raw"],
                            p["angles"],
                            extra=(p["seq"], p.get("device_seq", ""), f"{p['confidence']:.4f}"),
                        )
                    count += len(batch)
            except KeyboardInterrupt:
                pass
        print(f"recorded {count} frames", file=sys.stderr)
        return 0 if count else 1
    finally:
        if sub is not None:
            sub.undeclare()
        session.close()


def cmd_replay(args: argparse.Namespace) -> int:
    from gloved.drivers import registry
    from gloved.drivers.fake import FakeGlove
    from gloved.drivers.motion import MotionError, load_motion_csv

    try:
        motion = load_motion_csv(args.file, trial=args.trial)
        proto = registry.fake_protocol_class(args.protocol)()
    except (MotionError, ValueError) as err:
        print(f"glovectl: {err}", file=sys.stderr)
        return 2
    rate = args.rate
    if rate is None:
        steps = [b - a for a, b in zip(motion.t, motion.t[1:], strict=False)]
        rate = 1.0 / sorted(steps)[len(steps) // 2] if steps else 100.0
    with FakeGlove(proto, motion=motion, rate_hz=rate) as fake:
        fake.start()
        print(fake.path, flush=True)
        print(
            f"replaying {args.file} ({motion.duration_s:.1f} s, looped) as a {args.protocol} "
            f"glove at {rate:g} Hz: gloved --port {args.protocol}:{fake.path}",
            file=sys.stderr,
        )
        end = time.monotonic() + args.seconds if args.seconds else math.inf
        try:
            while time.monotonic() < end:
                time.sleep(0.1)
        except KeyboardInterrupt:
            pass
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("record", help="record a glove's frames (raw + angles) to CSV")
    add_connection_args(p)
    p.add_argument("file", help="output recording CSV (the recording format + seq columns)")
    p.add_argument("glove", nargs="?", help="glove id (or a unique prefix)")
    p.add_argument("--seconds", type=SECONDS, default=0, help="stop after this long (0: Ctrl-C)")
    p.add_argument("--trial", default="recorded", help="value of the trial column")
    p.add_argument("--pattern", default="", help="value of the pattern column")
    p.set_defaults(func=cmd_record)

    p = subparsers.add_parser("replay", help="play a recording through a fake glove on a pty")
    p.add_argument("file", help="recording CSV (its s_* columns are played)")
    p.add_argument("--protocol", default="dg5-vhand", help="fake glove protocol")
    p.add_argument("--rate", type=RATE, help="frames per second (default: the recording's)")
    p.add_argument("--trial", help="play only this trial")
    p.add_argument("--seconds", type=SECONDS, default=0, help="stop after this long (0: Ctrl-C)")
    p.set_defaults(func=cmd_replay)
