"""``glovectl fake``: run a fake glove on a pty in its own process, controllable at runtime.

    glovectl fake --protocol dg5-vhand --rate 100 [--baud 0] [--motion REC.csv [--trial T]]
                  [--hand left] [--jitter 0.05] [--seed 0]
                  [--fault-every 30 [--fault-kinds garbage,stall]]
                  [--control-socket /run/user/1000/fake.sock] [--opt glove_id=7 --opt ...]

stdout, one event per line, flushed:
    line 1: the pty path (``/dev/pts/N``), nothing else on it
    ``replugged <newpath>``, ``unplugged``: when that happens (by command or schedule)
    the reply to each control line: ``ok ...`` or ``error ...``
Control lines (stdin, and each connection of ``--control-socket``, a unix stream socket whose
replies go back on that connection): ``garbage N``, ``truncated``, ``bad_checksum``,
``byte_loss``, ``digit_sub``, ``letter_sub``, ``impostor`` (a corrupted copy of the next frame,
see gloved.drivers.fake), ``stall SECONDS``, ``unplug``, ``replug``, ``mute``, ``unmute``,
``rate HZ``, ``status``, ``quit``. Runs until SIGTERM / SIGINT / ``quit``; exits 0. End of
stdin does not stop it.
``--opt key=value`` goes to the protocol's fake (ints, floats, true/false, else text):
e.g. dg5-vhand ``glove_id``, ``mode``; lucidgloves ``max_value``, ``encoding``, ``splay``,
``joints``, ``force_feedback``, ``counter_in_joystick``; 5dt-ultra-serial ``packing``
(``12bit``, ``16bit``, ``dg16``: the Data Glove 16 layout VRPN reads), ``checksum``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import selectors
import signal
import socket
import sys
import threading
from typing import Any

from gloved.drivers import registry
from gloved.drivers.fake import FAULT_KINDS, FakeGlove
from gloved.drivers.motion import MotionError, load_motion_csv


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "fake",
        help="run a fake glove on a pty (prints its path)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--protocol", required=True, choices=sorted(registry.FAKES))
    p.add_argument("--rate", type=float, default=100.0, help="frames per second (default 100)")
    p.add_argument(
        "--baud",
        type=int,
        default=None,
        metavar="BITS_PER_S",
        help="pace frames to this link rate, 10 bits a byte (default: the "
        "protocol's baud rate; 0: unpaced, for stress tests)",
    )
    p.add_argument(
        "--motion",
        help="recording CSV whose s_* columns are played (default: built-in open/close motion)",
    )
    p.add_argument("--trial", help="play only this trial of --motion")
    p.add_argument("--hand", choices=("left", "right"), default="left")
    p.add_argument("--jitter", type=float, default=0.0, help="relative rate jitter, 0..1")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--fault-every",
        type=float,
        default=None,
        metavar="SECONDS",
        help="inject a random fault this often",
    )
    p.add_argument(
        "--fault-kinds",
        default="garbage,truncated,bad_checksum",
        help=f"comma list of scheduled kinds, from {','.join(FAULT_KINDS)}",
    )
    p.add_argument("--control-socket", metavar="PATH", help="also accept control lines here")
    p.add_argument(
        "--opt",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="protocol option for the fake (repeatable)",
    )
    p.set_defaults(func=run)


def _parse_value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _options(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--opt needs KEY=VALUE, got {pair!r}")
        out[key.strip()] = _parse_value(value.strip())
    return out


def build_fake(args: argparse.Namespace) -> FakeGlove:
    cls = registry.fake_protocol_class(args.protocol)
    opts = _options(args.opt)
    try:
        proto = cls(hand=args.hand, **opts)
    except TypeError as err:
        raise ValueError(f"{args.protocol}: bad --opt {sorted(opts)}: {err}") from err
    motion = load_motion_csv(args.motion, args.trial) if args.motion else None
    kinds = tuple(k.strip() for k in args.fault_kinds.split(",") if k.strip())

    def on_replug(path: str) -> None:
        _say(f"replugged {path}")

    return FakeGlove(
        proto,
        motion,
        rate_hz=args.rate,
        jitter=args.jitter,
        seed=args.seed,
        fault_every_s=args.fault_every,
        fault_kinds=kinds,
        on_replug=on_replug,
        baud=args.baud,
    )


_say_lock = threading.Lock()


def _say(line: str) -> None:
    with _say_lock:
        sys.stdout.write(line + "\n")
        sys.stdout.flush()


def _handle(fake: FakeGlove, line: str, stop: threading.Event) -> str | None:
    line = line.strip()
    if not line:
        return None
    if line.split()[0].lower() == "quit":
        stop.set()
        return "ok quitting"
    reply = fake.command(line)
    if line.split()[0].lower() == "unplug" and reply.startswith("ok"):
        _say("unplugged")
    return reply


def run(args: argparse.Namespace) -> int:
    try:
        fake = build_fake(args)
    except (ValueError, MotionError) as err:
        print(f"glovectl fake: {err}", file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)}
    sel = selectors.DefaultSelector()
    server: socket.socket | None = None
    buffers: dict[int, bytearray] = {}
    try:
        fake.start()
        _say(fake.path)
        stdin_fd = -1
        with contextlib.suppress(AttributeError, ValueError, OSError):  # no usable stdin
            stdin_fd = sys.stdin.fileno()
        if stdin_fd >= 0:
            with contextlib.suppress(ValueError, OSError):
                sel.register(stdin_fd, selectors.EVENT_READ, "stdin")
                buffers[stdin_fd] = bytearray()
        if args.control_socket:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(args.control_socket)
            server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                server.bind(args.control_socket)
                server.listen(4)
            except OSError as err:
                print(
                    f"glovectl fake: --control-socket {args.control_socket}: {err}", file=sys.stderr
                )
                server.close()
                server = None  # never bound: nothing to unlink
                return 2
            sel.register(server, selectors.EVENT_READ, "server")
        while not stop.is_set():
            for key, _ in sel.select(timeout=0.2):
                if key.data == "server":
                    assert server is not None
                    conn, _addr = server.accept()
                    sel.register(conn, selectors.EVENT_READ, "client")
                    buffers[conn.fileno()] = bytearray()
                    continue
                fd = key.fd
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    data = b""
                if not data:
                    sel.unregister(key.fileobj)
                    buffers.pop(fd, None)
                    if key.data == "client":
                        key.fileobj.close()  # type: ignore[union-attr]
                    continue
                buf = buffers[fd]
                buf += data
                while (i := buf.find(b"\n")) >= 0:
                    line = buf[:i].decode("utf-8", "replace")
                    del buf[: i + 1]
                    reply = _handle(fake, line, stop)
                    if reply is None:
                        continue
                    if key.data == "client":
                        with contextlib.suppress(OSError):
                            key.fileobj.sendall((reply + "\n").encode())  # type: ignore[union-attr]
                    else:
                        _say(reply)
        return 0
    finally:
        try:
            for key in list(sel.get_map().values()):
                if key.data == "client":
                    key.fileobj.close()  # type: ignore[union-attr]
            sel.close()
            if server is not None:
                server.close()
                with contextlib.suppress(OSError):
                    os.unlink(args.control_socket)
        finally:
            # whatever failed above: the fake's thread and pty go, the signal handlers come back
            # (a fake left running would keep the process alive with SIGTERM ignored)
            fake.close()
            for s, h in old.items():
                signal.signal(s, h)
