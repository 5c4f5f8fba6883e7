"""Fake gloves on real ptys, speaking the real byte protocols (python-can's ``virtual`` bus,
gpsd's ``gpsfake``).

Two parts:

1. :class:`FakeProtocol` — one subclass per protocol, living in the protocol's own module
   (``VHandFake`` in vhand.py, ``LucidFake`` in lucidgloves.py, ``FiveDT*Fake`` in
   fivedt_serial.py; named by its protocol's spec). It encodes frames with the SAME codec tables
   the driver decodes and answers host commands like the real glove. A subclass provides:

   - class attributes ``spec`` (the protocol's :class:`~gloved.drivers.base.ProtocolSpec`, from
     which ``protocol``, the registry key, and ``raw_min``/``raw_max``, the glove units that scale
     the built-in motion, follow), ``streams_on_open`` (True: streams as soon as a host opens the
     port, like LucidGloves; False: waits for a start command, like VHand), ``line_based`` (the
     protocol is newline-framed: garbage bursts end in ``\\n`` so they cost no valid line),
     ``device_seq_modulo`` (the counter field wraps there, or None when frames carry no counter);
   - ``encode_frame(raw: Sequence[float], seq: int) -> bytes``: one valid frame for the 5 raw
     values thumb..little (glove units, floats; the codec rounds/clamps like the glove) carrying
     ``seq`` (the fake's frame counter) where the protocol has a field for it;
   - ``on_host_bytes(data: bytes) -> list[bytes]``: bytes the host wrote (any chunking); returns
     the replies to send (each written whole, before the next frame); sets ``self.streaming``
     for start/stop commands; for protocols whose firmware waits for a host reply after each
     frame, clears ``self.awaiting_reply`` when it came (see ``reply_timeout_s``);
   - ``corrupt(frame: bytes, kind: str, rng: random.Random) -> bytes`` for kinds
     ``"bad_checksum"`` and ``"truncated"`` (the base class truncates; a protocol without a
     checksum makes a frame its driver must reject some other way, documented there);
   - ``garbage(n: int, rng) -> bytes``: n bytes that can neither form a valid frame nor complete
     one with what follows (the base class draws from ``garbage_alphabet``);
   - ``reply_timeout_s``: None, or the seconds the firmware waits for the host's reply line after
     each frame (LucidGloves with force feedback: 1.0); the fake then sends the next frame only
     after the reply or the timeout;
   - ``reset()``: back to power-on state (called on replug).

2. :class:`FakeGlove` — the engine: opens a pty (``os.openpty``, raw mode), exposes ``.path``
   (the slave, e.g. ``/dev/pts/7``), and streams from a thread with precise pacing (sleep to
   ~0.2 ms before each deadline, then spin; when late it writes all due frames in one go, never
   drops one). Frame k plays the motion at t = k / rate_hz (jitter moves when a frame is
   sent, not what it holds: at the recording's own rate, frames are its samples exactly).
   It writes only while a host has the slave open (the master sees POLLHUP
   otherwise); frames are generated on demand, so nothing is "sent" into a port no one reads.
   With no host it checks for one at most every 50 ms (no CPU burnt while idle).
   ``baud=None`` paces frames to the link like a real UART's (the protocol's
   ``spec.baudrate``, 10 bits a byte; an int: that rate): a frame of b bytes takes
   ``10 b / baud`` s on the wire, so a 19200-baud 5DT carries at most 213 nine-byte frames/s
   whatever ``rate_hz`` asks, and motion time follows the frames actually sent. The default,
   ``baud=0``, lifts the limit: the suite and the soak stress readers beyond what the links
   carry (``glovectl fake`` paces by default, ``--baud 0`` lifts it).

       fake = FakeGlove(VHandFake(hand="left"), motion=None, rate_hz=100, jitter=0.0,
                        seed=0, fault_every_s=None, fault_kinds=("garbage", "truncated",
                        "bad_checksum"), on_replug=None, log_limit=200_000)
       fake.start(); fake.path                  # or: with FakeGlove(...) as fake:
       fake.garbage(64); fake.truncated(); fake.bad_checksum(); fake.stall(1.5)
       fake.unplug(); new_path = fake.replug(); fake.mute(); fake.unmute(); fake.set_rate(500)
       fake.command("garbage 64") -> "ok" (the line protocol of glovectl fake's control channel)
       fake.wait_frames(n, timeout_s) -> bool; fake.frames_sent; fake.epoch; fake.connected
       fake.log  -> deque[Sent]; fake.sent_frames() -> [Sent of kind "frame"]; fake.counters
       fake.close()                             # idempotent: thread joined, fds closed

   Every method that injects a fault runs it on the streaming thread (ordering with frames is
   exact) and returns once done. ``Sent(counter, kind, t_ns, data, raw, epoch)``: ``counter``
   is the frame counter (frames only, else -1); ``kind`` is ``frame``, ``garbage``,
   ``truncated``, ``bad_checksum``, ``reply``; ``t_ns`` is ``time.monotonic_ns()`` just after
   the last byte was written; ``raw`` the 5 values the codec actually encoded
   (``protocol.last_encoded``, or the input); ``epoch`` 0 for the first pty, +1 per replug.
   A corrupted frame does NOT consume a counter value: the valid frames' counters are 0, 1, 2,
   ... without gaps, so a checker can tell "every valid frame sent while connected was
   published exactly once, in order" (frames written in the instant a reader opens the port can
   be flushed by the reader's open: count from the first one it saw).

Fault semantics: ``garbage n`` writes n garbage bytes between two frames; the corruptions
(:data:`CORRUPT_KINDS`) write one corrupted copy of the next frame just before it (not counted
as a frame; several injected back to back go before successive frames, one each):
``truncated`` cut short, ``bad_checksum`` a wrong checksum, ``byte_loss`` 1-3 bytes lost at
random places (a line keeps its ``\n``), ``digit_sub`` / ``letter_sub`` one ASCII digit /
capital letter replaced by another (a text line's value or key changes; a binary frame gets a
byte changed instead), ``impostor`` bytes that pass the protocol's checks as a frame but are
not this glove's (each protocol's :meth:`FakeProtocol.impostor` says what: another glove's
packet, noise that verifies);
``stall s`` sends nothing for s seconds (still answers commands), then resumes pacing from
now (no backlog burst); ``unplug`` closes the pty (a reader sees EOF / EIO); ``replug`` (also
after unplug) opens a new pty, resets the protocol to power-on state, bumps ``epoch``, calls
``on_replug(new_path)`` and returns the path; ``mute``/``unmute``: while muted, host bytes
are read and ignored (no replies, no start/stop, no LucidGloves reply line: a hung command
parser), streaming goes on as it was. Scheduled faults (``fault_every_s``) draw a kind from
``fault_kinds`` each time (``unplug`` is followed by ``replug``, and ``mute`` by ``unmute``,
after ``replug_delay_s``; a scheduled ``stall`` lasts 0.5 s, ``garbage`` 1-128 bytes).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import os
import queue
import random
import select
import threading
import time
import tty
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

from .motion import Motion, synthetic_motion

if TYPE_CHECKING:
    from .base import ProtocolSpec

#: kinds that write a corrupted copy of the next frame just before it
CORRUPT_KINDS = ("truncated", "bad_checksum", "byte_loss", "digit_sub", "letter_sub", "impostor")
FAULT_KINDS = ("garbage", *CORRUPT_KINDS, "stall", "unplug", "replug", "mute", "unmute")
_DIGITS = b"0123456789"
_LETTERS = b"ABCDEFGHIJKLMNOPQRSTUVWXYZ"

_SPIN_S = 0.0002
#: one entry of a write: (frame counter or -1, encoded values, bytes, kind)
_Item = tuple[int, tuple[float, ...] | None, bytes, str]


class FakeProtocol:
    """Per-protocol encoder and command responder for :class:`FakeGlove` (see module doc)."""

    #: the protocol's one record; ``protocol``, ``raw_min`` and ``raw_max`` follow from it
    spec: ClassVar[ProtocolSpec | None] = None
    protocol: ClassVar[str] = ""
    raw_min: float = 0.0
    raw_max: float = 1000.0
    streams_on_open: ClassVar[bool] = True
    line_based: ClassVar[bool] = False
    device_seq_modulo: ClassVar[int | None] = None
    #: bytes garbage may be drawn from (default: every byte)
    garbage_alphabet: ClassVar[bytes] = bytes(range(256))

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.spec is not None:
            cls.protocol = cls.spec.name
            cls.raw_min, cls.raw_max = cls.spec.raw_min, cls.spec.raw_max

    def __init__(self, *, hand: str = "left") -> None:
        if hand not in ("left", "right"):
            raise ValueError(f"hand must be 'left' or 'right', got {hand!r}")
        self.hand = hand
        self.streaming = self.streams_on_open
        self.awaiting_reply = False
        self.reply_timeout_s: float | None = None
        #: the 5 values the last encode_frame() put on the wire (after rounding/clamping)
        self.last_encoded: tuple[float, ...] | None = None
        #: report requests (polls) the host sent that still wait for their frame: each is
        #: answered with the motion's next frame, logged and counted as any frame
        self.polls_due = 0

    def reset(self) -> None:
        self.streaming = self.streams_on_open
        self.awaiting_reply = False
        self.polls_due = 0

    def encode_frame(self, raw: Sequence[float], seq: int) -> bytes:
        raise NotImplementedError

    def on_host_bytes(self, data: bytes) -> list[bytes]:
        return []

    def corrupt(self, frame: bytes, kind: str, rng: random.Random) -> bytes:
        """A corrupted copy of ``frame`` (see the module docstring for the kinds)."""
        if kind == "truncated":
            return frame[: rng.randint(1, max(1, len(frame) - 1))]
        if kind == "byte_loss":
            return lose_bytes(frame, rng, keep_end=self.line_based)
        if kind == "digit_sub":
            return substitute(frame, rng, _DIGITS)
        if kind == "letter_sub":
            return substitute(frame, rng, _LETTERS)
        if kind == "impostor":
            return self.impostor(frame, rng)
        raise ValueError(f"{self.protocol}: cannot make a {kind!r} frame")

    def impostor(self, frame: bytes, rng: random.Random) -> bytes:
        """Bytes that pass the protocol's own checks as a frame but are not this glove's: another
        glove's packet, or noise that happens to verify (each protocol says which)."""
        raise ValueError(f"{self.protocol}: no impostor frame defined")

    def garbage(self, n: int, rng: random.Random) -> bytes:
        alphabet = self.garbage_alphabet
        out = bytes(rng.choice(alphabet) for _ in range(n))
        if self.line_based:
            out = out.replace(b"\n", b"") + b"\n"
        return out


def lose_bytes(frame: bytes, rng: random.Random, *, keep_end: bool = False) -> bytes:
    """``frame`` with 1-3 bytes lost at random places (a UART overrun); ``keep_end`` keeps the
    last byte (a line's ``\n``: a line with a byte lost, not a line glued to the next)."""
    body, end = (frame[:-1], frame[-1:]) if keep_end else (frame, b"")
    if len(body) < 2:
        return body + end
    out = bytearray(body)
    for _ in range(min(rng.randint(1, 3), len(out) - 1)):
        del out[rng.randrange(len(out))]
    return bytes(out) + end


def substitute(frame: bytes, rng: random.Random, alphabet: bytes) -> bytes:
    """``frame`` with one byte from ``alphabet`` replaced by another from it (a digit or letter
    of a text line changed, ``5`` -> ``8``, ``B`` -> ``C``); a frame without such a byte (binary
    protocols) gets one of its inner bytes replaced by a different value (a bit error)."""
    spots = [k for k, c in enumerate(frame) if c in alphabet]
    out = bytearray(frame)
    if spots:
        k = rng.choice(spots)
        out[k] = rng.choice([c for c in alphabet if c != frame[k]])
    elif len(frame) > 2:
        k = rng.randrange(1, len(frame) - 1)
        out[k] = (frame[k] + rng.randrange(1, 256)) & 0xFF
    return bytes(out)


@dataclasses.dataclass(frozen=True, slots=True)
class Sent:
    counter: int
    kind: str
    t_ns: int
    data: bytes
    raw: tuple[float, ...] | None
    epoch: int


@dataclasses.dataclass
class _Call:
    kind: str
    arg: Any
    done: threading.Event = dataclasses.field(default_factory=threading.Event)
    result: Any = None
    error: BaseException | None = None


class FakeGlove:
    """A fake glove on a real pty; see the module docstring for the whole interface."""

    def __init__(
        self,
        protocol: FakeProtocol,
        motion: Motion | None = None,
        *,
        rate_hz: float = 100.0,
        jitter: float = 0.0,
        seed: int = 0,
        fault_every_s: float | None = None,
        fault_kinds: Sequence[str] = ("garbage", "truncated", "bad_checksum"),
        replug_delay_s: float = 0.5,
        on_replug: Callable[[str], None] | None = None,
        log_limit: int | None = 200_000,
        spin_s: float = _SPIN_S,
        baud: int | None = 0,
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        if baud is not None and baud < 0:
            raise ValueError(f"baud must be >= 0 (0: unpaced), got {baud!r}")
        if not 0 <= jitter < 1:
            raise ValueError(f"jitter must be in [0, 1), got {jitter!r}")
        bad = [k for k in fault_kinds if k not in FAULT_KINDS]
        if bad:
            raise ValueError(f"unknown fault kind(s) {bad}; known: {', '.join(FAULT_KINDS)}")
        if fault_every_s is not None and not fault_every_s > 0:
            raise ValueError(f"fault_every_s must be > 0, got {fault_every_s!r}")
        self.protocol = protocol
        self.motion = motion or synthetic_motion(protocol.raw_min, protocol.raw_max)
        self.rate_hz = float(rate_hz)
        self.jitter = float(jitter)
        self.rng = random.Random(seed)
        self.fault_every_s = fault_every_s
        self.fault_kinds = tuple(fault_kinds) or ("garbage",)
        self.replug_delay_s = replug_delay_s
        self.on_replug = on_replug
        self.spin_s = spin_s
        spec = protocol.spec
        #: link pacing in bits/s (0: none); None asks for the protocol's (none for HID)
        self.baud = (spec.baudrate if spec is not None else 0) if baud is None else int(baud)
        self.log: collections.deque[Sent] = collections.deque(maxlen=log_limit)
        self.counters: collections.Counter[str] = collections.Counter()
        self.frames_sent = 0
        self.epoch = 0
        self.muted = False
        self.path = ""
        self._master: int | None = None
        self._slave_name = ""
        self._calls: queue.SimpleQueue[_Call] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._frame_cv = threading.Condition()
        self._pending_corrupt: list[str] = []
        self._stall_until = 0
        self._connected = False
        self._t0_ns = 0
        self._motion_t = 0.0  # motion time of the next frame: frame k plays t = k / rate
        self._next_ns = 0
        self._next_fault_ns: int | None = None
        self._replug_at: int | None = None
        self._unmute_at: int | None = None
        self._open_pty()

    # --- lifetime ---------------------------------------------------------------------------
    def start(self) -> FakeGlove:
        if self._thread is None:
            self._t0_ns = time.monotonic_ns()
            self._next_ns = self._t0_ns
            if self.fault_every_s:
                self._next_fault_ns = self._t0_ns + int(self.fault_every_s * 1e9)
            self._thread = threading.Thread(
                target=self._run, name=f"fake-{self.protocol.protocol}", daemon=False
            )
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._close_pty()
        # wake anyone blocked in a call
        while True:
            try:
                call = self._calls.get_nowait()
            except queue.Empty:
                break
            call.error = RuntimeError("fake glove closed")
            call.done.set()

    def __enter__(self) -> FakeGlove:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def connected(self) -> bool:
        """A host has the pty open (as seen by the streaming thread)."""
        return self._connected

    # --- the pty ----------------------------------------------------------------------------
    def _open_pty(self, avoid: str = "") -> None:
        """Open a pty in raw mode; its path differs from ``avoid`` (the kernel would reuse the
        number of a pty just closed: we hold that one until we have another)."""
        rejected: list[int] = []
        try:
            while True:
                master, slave = os.openpty()
                try:
                    tty.setraw(slave)
                    name = os.ttyname(slave)
                finally:
                    # no slave fd held: the master sees POLLHUP while no host has the port open
                    os.close(slave)
                if name != avoid or len(rejected) >= 4:
                    break
                rejected.append(master)
        finally:
            for fd in rejected:
                os.close(fd)
        self._slave_name = name
        os.set_blocking(master, False)
        self._master = master
        self.path = self._slave_name
        self._connected = False

    def _close_pty(self) -> None:
        if self._master is not None:
            with contextlib.suppress(OSError):
                os.close(self._master)
            self._master = None
            self._connected = False

    # --- public fault injection -------------------------------------------------------------
    def _call(self, kind: str, arg: Any = None, timeout_s: float = 10.0) -> Any:
        call = _Call(kind, arg)
        if self._thread is None or threading.current_thread() is self._thread:
            self._do(call)
        else:
            if self._stop.is_set():
                raise RuntimeError("fake glove closed")
            self._calls.put(call)
            if not call.done.wait(timeout_s):
                raise TimeoutError(f"fake glove did not run {kind!r} within {timeout_s} s")
        if call.error is not None:
            raise call.error
        return call.result

    def garbage(self, n: int = 64) -> None:
        self._call("garbage", int(n))

    def truncated(self) -> None:
        self._call("truncated")

    def bad_checksum(self) -> None:
        self._call("bad_checksum")

    def corrupt_next(self, kind: str) -> None:
        """A corrupted copy (any of :data:`CORRUPT_KINDS`) just before the next frame."""
        if kind not in CORRUPT_KINDS:
            raise ValueError(f"unknown corruption {kind!r}; known: {', '.join(CORRUPT_KINDS)}")
        self._call(kind)

    def stall(self, seconds: float) -> None:
        self._call("stall", float(seconds))

    def unplug(self) -> None:
        self._call("unplug")

    def replug(self) -> str:
        result: str = self._call("replug")
        return result

    def mute(self) -> None:
        self._call("mute")

    def unmute(self) -> None:
        self._call("unmute")

    def set_rate(self, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate must be > 0, got {rate_hz!r}")
        self._call("rate", float(rate_hz))

    def command(self, line: str) -> str:
        """Run one control line (``garbage 64``, ``stall 3.0``, ``status`` ...); returns a reply
        line starting with ``ok`` or ``error``."""
        parts = line.split()
        if not parts:
            return "error empty command"
        name, args = parts[0].lower(), parts[1:]
        try:
            if name == "garbage":
                self.garbage(int(args[0]) if args else 64)
            elif name in CORRUPT_KINDS:
                self.corrupt_next(name)
            elif name in ("unplug", "mute", "unmute"):
                getattr(self, name)()
            elif name == "stall":
                self.stall(float(args[0]) if args else 3.0)
            elif name == "replug":
                return f"ok replugged {self.replug()}"
            elif name == "rate":
                self.set_rate(float(args[0]))
            elif name == "status":
                return (
                    f"ok path={self.path} epoch={self.epoch} frames={self.frames_sent} "
                    f"connected={int(self.connected)} streaming={int(self.protocol.streaming)} "
                    f"muted={int(self.muted)} rate={self.rate_hz:g}"
                )
            else:
                known = ", ".join((*FAULT_KINDS, "rate", "status"))
                return f"error unknown command {name!r}; known: {known}"
        except (ValueError, IndexError) as err:
            return f"error {name}: {err}"
        except (RuntimeError, TimeoutError) as err:
            return f"error {name}: {err}"
        return "ok"

    # --- observing ------------------------------------------------------------------------
    def sent_frames(self) -> list[Sent]:
        return [s for s in list(self.log) if s.kind == "frame"]

    def wait_frames(self, n: int, timeout_s: float = 5.0) -> bool:
        """Block until at least ``n`` valid frames were sent in total."""
        end = time.monotonic() + timeout_s
        with self._frame_cv:
            while self.frames_sent < n:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._frame_cv.wait(left)
        return True

    # --- the streaming thread ---------------------------------------------------------------
    def _do(self, call: _Call) -> None:
        try:
            k = call.kind
            if k == "garbage":
                self._write(self.protocol.garbage(call.arg, self.rng), "garbage")
            elif k in CORRUPT_KINDS:
                self._pending_corrupt.append(k)
                if not (self.protocol.streaming and self._connected):
                    # no frame is coming: corrupt one right now
                    self._send_corrupt(k)
                    self._pending_corrupt.remove(k)
            elif k == "stall":
                self._stall_until = time.monotonic_ns() + int(call.arg * 1e9)
                self.counters["stall"] += 1
            elif k == "unplug":
                self._close_pty()
                self.counters["unplug"] += 1
            elif k == "replug":
                old_path = self.path
                self._close_pty()
                self._open_pty(avoid=old_path)
                self.protocol.reset()
                self.epoch += 1
                self.counters["replug"] += 1
                self._replug_at = None
                call.result = self.path
                if self.on_replug is not None:
                    self.on_replug(self.path)
            elif k == "mute":
                self.muted = True
            elif k == "unmute":
                self.muted = False
            elif k == "rate":
                self.rate_hz = call.arg
            else:
                raise ValueError(f"unknown fault kind {k!r}")
        except BaseException as err:  # handed back to the caller
            call.error = err
        finally:
            call.done.set()

    def _run(self) -> None:
        poller = select.poll()
        registered: int | None = None
        idle_s = 0.001
        try:
            while not self._stop.is_set():
                self._drain_calls()
                now = time.monotonic_ns()
                self._scheduled_faults(now)
                master = self._master
                if master is None:  # unplugged
                    self._stop.wait(0.002)
                    continue
                if registered != master:
                    if registered is not None:
                        with contextlib.suppress(KeyError, ValueError):
                            poller.unregister(registered)
                    poller.register(master, select.POLLIN | select.POLLHUP | select.POLLERR)
                    registered = master
                    self._connected = False
                self._service_host(poller, 0)
                if not self._connected:
                    self._next_ns = time.monotonic_ns()
                    # no host: look again soon, then every 50 ms (a host that opens the port
                    # gets its first frame within that; idle costs no CPU to speak of)
                    self._stop.wait(idle_s)
                    idle_s = min(0.05, idle_s * 2)
                    continue
                idle_s = 0.001
                now = time.monotonic_ns()
                if now < self._stall_until:
                    self._next_ns = self._stall_until
                    self._wait_host(poller, min(self._stall_until, now + 5_000_000))
                    continue
                if not self.protocol.streaming:
                    if self._pending_corrupt:
                        self._send_corrupt(self._pending_corrupt.pop(0))
                    self._next_ns = now
                    self._wait_host(poller, now + 5_000_000)
                    continue
                if self.protocol.awaiting_reply:
                    self._await_reply(poller)
                    continue
                if now < self._next_ns:
                    self._wait_host(poller, self._next_ns)
                    continue
                self._send_due(now)
        finally:
            if registered is not None:
                with contextlib.suppress(KeyError, ValueError):
                    poller.unregister(registered)

    def _drain_calls(self) -> None:
        while True:
            try:
                call = self._calls.get_nowait()
            except queue.Empty:
                return
            self._do(call)

    def _scheduled_faults(self, now: int) -> None:
        if self._replug_at is not None and now >= self._replug_at:
            self._do(_Call("replug", None))
        if self._next_fault_ns is not None and now >= self._next_fault_ns:
            assert self.fault_every_s is not None
            self._next_fault_ns = now + int(self.fault_every_s * 1e9)
            kind = self.rng.choice(self.fault_kinds)
            arg: Any = None
            if kind == "garbage":
                arg = self.rng.randint(1, 128)
            elif kind == "stall":
                arg = 0.5
            self._do(_Call(kind, arg))
            if kind == "unplug":
                self._replug_at = now + int(self.replug_delay_s * 1e9)
            elif kind == "mute":
                self._unmute_at = now + int(self.replug_delay_s * 1e9)
        if self._unmute_at is not None and now >= self._unmute_at:
            self._unmute_at = None
            self.muted = False

    def _wait_host(self, poller: select.poll, until_ns: int) -> None:
        """Serve host bytes until ``until_ns``: sleep in poll, spin the last ``spin_s``."""
        spin_ns = int(self.spin_s * 1e9)
        while not self._stop.is_set():
            now = time.monotonic_ns()
            left = until_ns - now
            if left <= 0:
                return
            if left > spin_ns:
                timeout_ms = max(0, (left - spin_ns) // 1_000_000)
                # poll's resolution is 1 ms: below that, a zero-timeout poll and a short sleep
                if timeout_ms >= 1:
                    self._service_host(poller, min(timeout_ms, 20))
                else:
                    self._service_host(poller, 0)
                    time.sleep(max(0.0, (left - spin_ns) / 1e9))
                if not self._calls.empty() or self._master is None or not self._connected:
                    return
            else:
                while time.monotonic_ns() < until_ns:
                    pass
                return

    def _service_host(self, poller: select.poll, timeout_ms: int) -> None:
        master = self._master
        if master is None:
            return
        events = poller.poll(timeout_ms)
        for _fd, ev in events:
            if ev & select.POLLIN:
                try:
                    data = os.read(master, 65536)
                except BlockingIOError:
                    data = b""
                except OSError:  # EIO: no host has the slave open
                    data = b""
                    self._connected = False
                    continue
                if data:
                    self._connected = True
                    self.counters["host_bytes"] += len(data)
                    if self.muted:  # a hung command parser: host bytes go nowhere
                        self.counters["muted_host_bytes"] += len(data)
                        continue
                    for r in self.protocol.on_host_bytes(data):
                        self._write(r, "reply")
                    if self.protocol.polls_due:
                        self._send_polled()
            if ev & (select.POLLHUP | select.POLLERR) and not ev & select.POLLIN:
                self._connected = False
        if not events:
            self._connected = True

    def _await_reply(self, poller: select.poll) -> None:
        timeout = self.protocol.reply_timeout_s or 1.0
        end = time.monotonic_ns() + int(timeout * 1e9)
        while self.protocol.awaiting_reply and not self._stop.is_set():
            now = time.monotonic_ns()
            if now >= end:
                self.counters["reply_timeouts"] += 1
                self.protocol.awaiting_reply = False
                break
            self._service_host(poller, min(20, max(1, (end - now) // 1_000_000)))
            if not self._calls.empty() or not self._connected or self._master is None:
                return
        # the firmware's loop goes on from now: no catch-up burst after waiting for the host
        self._next_ns = max(self._next_ns, time.monotonic_ns())

    def _period_ns(self) -> int:
        period = 1e9 / self.rate_hz
        if self.jitter:
            period *= 1 + self.jitter * self.rng.uniform(-1, 1)
        return max(1, int(period))

    def _next_frame(self, counter: int, chunks: list[bytes], items: list[_Item]) -> bytes:
        """The motion's next frame (after a corrupted copy of it, if one is pending) onto
        ``chunks``/``items``; returns the frame's bytes."""
        raw = self.motion.at(self._motion_t)
        if self._pending_corrupt:
            # at most one corrupted copy before each valid frame, so faults injected
            # back to back stay apart (truncated, frame k, bad_checksum, frame k+1);
            # a corrupted copy takes no counter value and no time slot of its own
            kind = self._pending_corrupt.pop(0)
            bad = self.protocol.corrupt(self.protocol.encode_frame(raw, counter), kind, self.rng)
            chunks.append(bad)
            items.append((-1, None, bad, kind))
            self.counters[kind] += 1
        frame = self.protocol.encode_frame(raw, counter)
        chunks.append(frame)
        items.append((counter, self.protocol.last_encoded or tuple(raw), frame, "frame"))
        return frame

    def _send_polled(self) -> None:
        """Answer each pending poll with the motion's next frame (a polled glove samples its
        sensors per request), one motion step (1 / rate) apart."""
        chunks: list[bytes] = []
        items: list[_Item] = []
        counter = self.frames_sent
        while self.protocol.polls_due > 0:
            self.protocol.polls_due -= 1
            self._next_frame(counter, chunks, items)
            counter += 1
            self._motion_t += 1.0 / self.rate_hz
        self._flush(chunks, items)

    def _send_due(self, now: int) -> None:
        chunks: list[bytes] = []
        items: list[_Item] = []
        counter = self.frames_sent
        # every due frame goes out in one write (never dropped), at most 1000 per burst
        while self._next_ns <= now and len(items) < 1000:
            frame = self._next_frame(counter, chunks, items)
            counter += 1
            period = self._period_ns()
            wire = len(frame) * 10_000_000_000 // self.baud if self.baud else 0
            if wire > period:  # the link is the limit: the glove's loop waits on its UART
                self._motion_t += wire / 1e9
                self._next_ns += wire
            else:
                self._motion_t += 1.0 / self.rate_hz
                self._next_ns += period
            if self.protocol.reply_timeout_s is not None:
                self.protocol.awaiting_reply = True
                break
        self._flush(chunks, items)

    def _flush(self, chunks: list[bytes], items: list[_Item]) -> None:
        """Write ``chunks`` in one go, then log ``items`` and count their frames."""
        if not chunks:
            return
        if not self._write_raw(b"".join(chunks)):
            return
        t_ns = time.monotonic_ns()
        n_frames = 0
        for c, raw_v, data, kind in items:
            self.log.append(Sent(c, kind, t_ns, data, raw_v, self.epoch))
            n_frames += kind == "frame"
        self.counters["frames"] += n_frames
        with self._frame_cv:
            self.frames_sent += n_frames
            self._frame_cv.notify_all()

    def _send_corrupt(self, kind: str) -> None:
        raw = self.motion.at(self._motion_t)
        frame = self.protocol.encode_frame(raw, self.frames_sent)
        self._write(self.protocol.corrupt(frame, kind, self.rng), kind)

    def _write(self, data: bytes, kind: str) -> None:
        if self._write_raw(data):
            if kind != "reply":
                self.counters[kind] += 1
            else:
                self.counters["replies"] += 1
            self.log.append(Sent(-1, kind, time.monotonic_ns(), data, None, self.epoch))

    def _write_raw(self, data: bytes) -> bool:
        """Write all of ``data`` to the master; False if the pty went away meanwhile."""
        view = memoryview(data)
        while view:
            master = self._master
            if master is None or self._stop.is_set():
                return False
            try:
                n = os.write(master, view)
            except BlockingIOError:
                # the host is not reading fast enough: wait (a real UART would overrun)
                select.select([], [master], [], 0.05)
                continue
            except OSError:
                self._connected = False
                return False
            view = view[n:]
        return True
