"""5DT data gloves on a serial line: drivers, probes, sniffer and fake-glove protocols.

Two protocols (their byte layouts, the unconfirmed parts and the variants accepted are in
:mod:`gloved.drivers.fivedt_lexers`, which holds the codec tables both sides use):

- ``"5dt-ultra-serial"``, :class:`FiveDTUltraSerialGlove`: the Data Glove 5 (or 14) Ultra
  serial / wireless kit, 115200 8N1, transmit-only (the kit answers no command). Packets
  ``< type version 16x12-bit checksum >``; bit packing and checksum auto-detected (the variant
  whose checksums verify wins, like gpsd's lexer) or pinned with ``packing=`` / ``checksum=``.
  Two gloves on one kit: packets alternate, told apart by the type byte: ``hand=`` or
  ``type_byte=`` keeps one, else the glove of the first packets read. ``start()`` needs three
  verified packets back to back (:data:`ULTRA_CONFIRM`; random bytes verify one at a time at
  the checksum's odds, never three in a row), then keeps only packets of that variant, type and
  version. The 5DT Data Glove 16's layout (``packing="dg16"``, auto-detected too) is the one
  VRPN's ``vrpn_5dt16`` reads: ``<D`` data packets of 16 big-endian values and ``<I`` info
  packets (vrpn ``vrpn_5DT16.C`` L83-106, L143, L185-205, commit 893c749; VRPN's sample config
  runs it at 19200 baud: give ``baudrate=19200`` on a real line). Sources: 5DT Ultra manual
  appendix B (excerpt); 5DT SDK ``fglove.h``; vrpn ``vrpn_5DT16.C``.
- ``"5dt-serial"``, :class:`FiveDTSerialGlove`: the older 8-bit Data Glove 5, 19200 8N1
  (``wireless=True``: 9600, transmit-only, 10-byte frames ending in a capability byte).
  Handshake as VRPN ``vrpn_Analog_5dt.C``: ``A`` -> 0x55, ``G`` -> 32-byte info (``BR``,
  version, hand, pitch/roll flag, name), then ``D`` (stream) or, with ``poll=True``, one ``C``
  per frame (each answered with a fresh sample: the fake plays its motion one frame per ``C``).
  Checksum = sum of the 7 value bytes (unconfirmed; ``lenient=True`` also accepts frames
  failing it when the stream structure confirms them); since random bytes pass it once in 256,
  frames come out only in runs of three back to back, and never beside skipped bytes
  (fivedt_lexers).

Frames: ``raw`` = the 5 finger values thumb..little in glove units (Ultra 0..4095,
Data Glove 5 0..255);
``extras``: Ultra ``sensors`` (16 values, fglove.h order), ``type_byte``, ``version``; Data Glove 5
``pitch_roll`` (2 raw bytes) and ``tail`` (the 10th byte, when present).

Probes (named by the specs): :func:`probe_5dt_serial` sends ``A``/``G`` (so only on ports
the detector may probe); :func:`probe_5dt_ultra_serial` only listens; :func:`sniff_5dt_ultra_serial`
recognises captured bytes.
"""

from __future__ import annotations

import contextlib
import random
import time
from collections.abc import Sequence
from typing import Any, ClassVar

from .base import GloveInfo, ProtocolSpec, StreamGlove
from .errors import GloveLost, ProbeFailed
from .fake import FakeProtocol
from .fivedt_lexers import (
    SERIAL_FRAME_HEADER,
    SERIAL_INIT_REPLY,
    ULTRA_HEADER,
    ULTRA_INFO_BIT,
    FiveDTSerialLexer,
    FiveDTUltraSerialLexer,
    UltraPacket,
    UltraVariant,
    encode_dg16_info,
    encode_serial_frame,
    encode_serial_info,
    encode_ultra_packet,
)
from .fivedt_usb import FIVE_SLOTS, N_SENSORS, describe_5dt_type
from .transport import SerialTransport, open_serial

__all__ = [
    "FIVEDT_SERIAL_SPEC",
    "FIVEDT_ULTRA_SERIAL_SPEC",
    "FiveDTSerialFake",
    "FiveDTSerialGlove",
    "FiveDTUltraSerialFake",
    "FiveDTUltraSerialGlove",
    "probe_5dt_serial",
    "probe_5dt_ultra_serial",
    "sniff_5dt_ultra_serial",
]

FIVEDT_ULTRA_SERIAL_SPEC = ProtocolSpec(
    name="5dt-ultra-serial",
    glove_type="5dt-ultra",  # the estimator's model family for every 5DT glove
    title="5DT Data Glove Ultra (serial)",
    module=__name__,
    driver="FiveDTUltraSerialGlove",
    fake="FiveDTUltraSerialFake",
    probe="probe_5dt_ultra_serial",
    probe_writes=False,  # the kit is transmit-only: its probe listens
    sniffer="sniff_5dt_ultra_serial",
    baudrates=(115200,),
    raw_min=0.0,
    raw_max=4095.0,  # 12-bit readings
    counts=True,
)
FIVEDT_SERIAL_SPEC = ProtocolSpec(
    name="5dt-serial",
    glove_type="5dt-ultra",
    title="5DT Data Glove 5",
    module=__name__,
    driver="FiveDTSerialGlove",
    fake="FiveDTSerialFake",
    probe="probe_5dt_serial",
    baudrates=(19200, 9600),  # wired; the transmit-only wireless glove
    raw_min=0.0,
    raw_max=255.0,  # 8-bit readings
    counts=True,
)
_WIRELESS_BAUDRATE = FIVEDT_SERIAL_SPEC.baudrates[1]


def _ns(seconds: float) -> int:
    return time.monotonic_ns() + int(seconds * 1e9)


def _read_idle_aware(glove: StreamGlove, deadline_ns: int, idle_ns: int) -> dict[str, Any] | None:
    """StreamGlove's read loop, plus: when the lexer holds a verified frame that only waits to
    see whether longer bytes follow (``lexer.pending``), a quiet line for ``idle_ns`` settles it
    (a few byte times at the baud rate), so the frame is not held until the next one arrives.
    Like StreamGlove's loop it returns at the deadline even while bytes keep coming (a noisy
    line or a wrong baud rate never goes quiet), so a stall is still noticed."""
    lexer: Any = glove.lexer
    transport = glove.transport
    fields = lexer.pop()
    while fields is None:
        if lexer.pending:
            data = transport.read(min(deadline_ns, time.monotonic_ns() + idle_ns))
            if not data:
                lexer.accept_pending()
                fields = lexer.pop()
                if fields is not None or time.monotonic_ns() >= deadline_ns:
                    return fields
                continue
        else:
            data = transport.read(deadline_ns)
            if not data:
                return None
        lexer.feed(data)
        fields = lexer.pop()
        # the clock is read only when the bytes made no frame
        if fields is None and time.monotonic_ns() >= deadline_ns:
            return None
    return fields


def _idle_ns(baudrate: int) -> int:
    """Three byte times (10 bits each) at ``baudrate``, at least 1 ms."""
    return max(1_000_000, int(30 / max(1, baudrate) * 1e9))


# ============================================================================= Ultra serial
class FiveDTUltraSerialGlove(StreamGlove):
    """5DT Data Glove Ultra serial / wireless kit (transmit-only, 115200).

    Options: ``packing`` "auto" | "12bit" | "16bit"; ``checksum`` "auto" | "between" | "all";
    ``hand`` None | "left" | "right" and ``type_byte`` None | int (keep one glove of a pair);
    ``open_timeout_s``: how long ``start()`` listens for the first packet.
    ``start()`` sends nothing: it waits for a verified packet and reads hand, model and
    firmware version from it. The first packet is not lost: ``read()`` returns it first.
    """

    spec = FIVEDT_ULTRA_SERIAL_SPEC

    def __init__(
        self,
        port: str | SerialTransport,
        *,
        packing: str = "auto",
        checksum: str = "auto",
        hand: str | None = None,
        type_byte: int | None = None,
        open_timeout_s: float = 2.0,
        baudrate: int | None = None,
        stall_timeout_s: float | None = None,
        exclusive: bool = True,
    ) -> None:
        # checked before the port opens, so a bad option leaks no fd
        self._lexer_args = dict(packing=packing, checksum=checksum, hand=hand, type_byte=type_byte)
        FiveDTUltraSerialLexer(**self._lexer_args)  # type: ignore[arg-type]
        self.open_timeout_s = open_timeout_s
        self._idle = _idle_ns(baudrate or self.baudrate)
        super().__init__(
            port, baudrate=baudrate, stall_timeout_s=stall_timeout_s, exclusive=exclusive
        )

    def _make_lexer(self) -> FiveDTUltraSerialLexer:
        return FiveDTUltraSerialLexer(**self._lexer_args, counters=self.counters)  # type: ignore[arg-type]

    def _read_frame(self, deadline_ns: int) -> dict[str, Any] | None:
        return _read_idle_aware(self, deadline_ns, self._idle)

    def _handshake(self) -> GloveInfo:
        lexer = self.lexer
        assert isinstance(lexer, FiveDTUltraSerialLexer)
        pkt = _first_ultra_packet(self.transport, lexer, _ns(self.open_timeout_s))
        if pkt is None:
            raise ProbeFailed(
                f"{self.url}: no {ULTRA_CONFIRM} valid 5DT Ultra packets in a row within "
                f"{self.open_timeout_s:g} s (115200 baud; tried "
                f"{[(v.packing, v.checksum) for v in lexer.candidates]}; "
                f"counters {dict(self.counters)}); is the glove on and this the right port?"
            )
        lexer.pin(pkt)
        lexer.out.appendleft(pkt)  # read() returns it first
        return _ultra_info(self.url, pkt, lexer.dg16_info)


#: verified packets back to back (one variant, no byte between) that identify a glove: the
#: checksum is 8 bits and the trailer one byte, so random bytes verify as a packet about once
#: per 65,536 headers, but three in a row practically never (the first pose waits for them)
ULTRA_CONFIRM = 3


def _first_ultra_packet(
    transport: SerialTransport,
    lexer: FiveDTUltraSerialLexer,
    deadline_ns: int,
    confirm: int = ULTRA_CONFIRM,
) -> UltraPacket | None:
    """The first packet that ends a run of ``confirm`` back-to-back verified packets (the ones
    before it are dropped, counted as ``skipped_unconfirmed``), or None at the deadline. A Data
    Glove 16 also needs its info packet first (its data packets do not name the hand; VRPN's
    reset waits for one too, ``vrpn_5DT16.C`` L83-102)."""
    while True:
        pkt = lexer.pop_packet()
        if pkt is not None:
            if pkt.run >= confirm and (pkt.variant.packing != "dg16" or pkt.hand != "unknown"):
                return pkt
            lexer.counters["skipped_unconfirmed"] += 1
            continue
        data = transport.read(deadline_ns)
        if not data:
            return None
        lexer.feed(data)


def _describe(pkt: UltraPacket, dg16_info: dict[str, Any] | None) -> dict[str, Any]:
    if pkt.variant.packing == "dg16":
        # vrpn_5DT16.C L1 and vrpn's server_src/vrpn.cfg: the 16-sensor serial Data Glove 16
        return {
            "model": "Data Glove 16",
            "sensors": 16,
            "hand": pkt.hand,
            "link": (dg16_info or {}).get("link", "unknown"),
            "info": False,
            **({"hw_version": dg16_info["hw_version"]} if dg16_info else {}),
        }
    return describe_5dt_type(pkt.type_byte)


def _ultra_info(url: str, pkt: UltraPacket, dg16_info: dict[str, Any] | None = None) -> GloveInfo:
    desc = _describe(pkt, dg16_info)
    tag = "dg16" if pkt.variant.packing == "dg16" else f"{pkt.type_byte:02x}"
    return FIVEDT_ULTRA_SERIAL_SPEC.info(
        serial=f"{url}#{tag}",
        hand=pkt.hand,
        name=f"5DT {desc['model']} (serial)",
        details={
            "type_byte": pkt.type_byte,
            "version": pkt.version,
            "packing": pkt.variant.packing,
            "checksum": pkt.variant.checksum,
            **desc,
        },
    )


def _ultra_identity(pkt: UltraPacket, how: str) -> GloveInfo:
    return FIVEDT_ULTRA_SERIAL_SPEC.info(
        hand=pkt.hand,
        details={
            "type_byte": pkt.type_byte,
            "version": pkt.version,
            "packing": pkt.variant.packing,
            "checksum": pkt.variant.checksum,
            "how": how,
        },
    )


def sniff_5dt_ultra_serial(data: bytes) -> GloveInfo | None:
    """Passive recognition: :data:`ULTRA_CONFIRM` verified packets back to back in ``data``."""
    for pkt in FiveDTUltraSerialLexer().decode(bytes(data)):
        if pkt.run >= ULTRA_CONFIRM:
            return _ultra_identity(pkt, "sniffed")
    return None


def probe_5dt_ultra_serial(
    transport: SerialTransport | str, timeout_s: float = 1.0
) -> GloveInfo | None:
    """Listen (send nothing) for ``timeout_s``; a GloveInfo once :data:`ULTRA_CONFIRM` packets
    verify back to back, else None
    (also when the port cannot be opened or goes away, as :func:`probe_5dt_serial`)."""
    try:
        with _transport(transport, FIVEDT_ULTRA_SERIAL_SPEC.baudrate) as t:
            pkt = _first_ultra_packet(t, FiveDTUltraSerialLexer(), _ns(timeout_s))
            return None if pkt is None else _ultra_identity(pkt, "listened")
    except GloveLost:
        return None


@contextlib.contextmanager
def _transport(port: SerialTransport | str, baudrate: int) -> Any:
    """Use an open transport as is, or open (and afterwards close) a URL."""
    if isinstance(port, SerialTransport):
        yield port
        return
    t = open_serial(port, baudrate, dtr=None)
    try:
        yield t
    finally:
        t.close()


# ===================================================================== Data Glove 5 (8-bit)
class FiveDTSerialGlove(StreamGlove):
    """The older 8-bit 5DT Data Glove 5 (and 5-W wireless).

    Options: ``wireless`` (9600 baud, no commands: frames are sniffed, hand from the
    capability byte); ``frame_len`` 9 | 10 | "auto"; ``lenient`` (accept structurally sound
    frames whose checksum fails, see fivedt_lexers); ``poll`` (send ``C`` per frame instead of
    ``D`` streaming); ``handshake_timeout_s`` (per command reply).
    """

    spec = FIVEDT_SERIAL_SPEC

    def __init__(
        self,
        port: str | SerialTransport,
        *,
        wireless: bool = False,
        frame_len: int | str = "auto",
        lenient: bool = False,
        poll: bool = False,
        handshake_timeout_s: float = 2.0,
        baudrate: int | None = None,
        stall_timeout_s: float | None = None,
        exclusive: bool = True,
    ) -> None:
        self._lexer_args: dict[str, Any] = dict(frame_len=frame_len, lenient=lenient)
        FiveDTSerialLexer(**self._lexer_args)  # validate before the port opens
        self.wireless, self.poll = wireless, poll and not wireless
        self.handshake_timeout_s = handshake_timeout_s
        self._poll_sent_ns: int | None = None
        self._poll_verified = 0
        baud = baudrate or (_WIRELESS_BAUDRATE if wireless else self.baudrate)
        self._idle = _idle_ns(baud)
        self._baud = baud
        super().__init__(
            port,
            baudrate=baud,
            stall_timeout_s=stall_timeout_s,
            exclusive=exclusive,
        )

    def _make_lexer(self) -> FiveDTSerialLexer:
        return FiveDTSerialLexer(**self._lexer_args, counters=self.counters)

    def _handshake(self) -> GloveInfo:
        if self.wireless:
            return self._sniff_wireless()
        info = _query_serial(self.transport, self.handshake_timeout_s)
        if info is None:
            raise ProbeFailed(
                f"{self.url}: no 5DT Data Glove answer to 'A' (0x55) and 'G' (32 bytes 'BR'...) "
                f"within {self.handshake_timeout_s:g} s each at {self._baud} baud; "
                "a transmit-only wireless glove needs wireless=True (9600 baud)"
            )
        if not self.poll:
            self.transport.write(b"D")
        return self._info(info["hand"], info)

    def _info(self, hand: str, details: dict[str, Any]) -> GloveInfo:
        return FIVEDT_SERIAL_SPEC.info(
            serial=self.url,
            hand=hand,
            name=str(details.get("name") or FIVEDT_SERIAL_SPEC.title),
            details={"wireless": self.wireless, "poll": self.poll, **details},
        )

    def _sniff_wireless(self) -> GloveInfo:
        deadline = _ns(self.handshake_timeout_s)
        lexer = self.lexer
        assert isinstance(lexer, FiveDTSerialLexer)
        while True:
            frame = lexer.pop_frame()
            if frame is not None:
                lexer.out.appendleft(frame)
                hand = "unknown" if frame.tail is None else ("right" if frame.tail & 1 else "left")
                return self._info(hand, {"capability": frame.tail})
            data = self.transport.read(deadline)
            if not data:
                raise ProbeFailed(
                    f"{self.url}: no valid 5DT Data Glove frame within "
                    f"{self.handshake_timeout_s:g} s (wireless, {self._baud} baud)"
                )
            lexer.feed(data)

    def _read_frame(self, deadline_ns: int) -> dict[str, Any] | None:
        if not self.poll:
            return _read_idle_aware(self, deadline_ns, self._idle)
        lexer = self.lexer
        assert isinstance(lexer, FiveDTSerialLexer)
        while True:
            fields = lexer.pop()
            if fields is not None:
                self._poll_sent_ns = None
                return fields
            now = time.monotonic_ns()
            # one ``C`` per report; again when the last one's report came (held by the lexer
            # until a run confirms it) or after 0.25 s without one
            if (
                self._poll_sent_ns is None
                or now - self._poll_sent_ns > 250_000_000
                or lexer.verified != self._poll_verified
            ):
                self.transport.write(b"C")
                self._poll_sent_ns, self._poll_verified = now, lexer.verified
            step = min(deadline_ns, now + 20_000_000)
            fields = _read_idle_aware(self, step, self._idle)
            if fields is not None:
                self._poll_sent_ns = None
                return fields
            if time.monotonic_ns() >= deadline_ns:
                return None


def _query_serial(transport: SerialTransport, timeout_s: float) -> dict[str, Any] | None:
    """``A`` -> 0x55, then ``G`` -> 32-byte info; the parsed info, or None. Sends bytes."""
    transport.drain(quiet_s=0.005, max_s=0.05)
    transport.write(b"A")
    deadline = _ns(timeout_s)
    got = bytearray()
    while SERIAL_INIT_REPLY not in got:
        data = transport.read(deadline)
        if not data:
            return None
        got += data
    transport.write(b"G")
    deadline = _ns(timeout_s)
    # a glove still streaming from an earlier session keeps sending frames, whose values can
    # hold 'B','R': the lexer takes the reply only where no valid frame overlaps it
    lexer = FiveDTSerialLexer()
    while not lexer.infos:
        data = transport.read(deadline)
        if not data:
            return None
        lexer.feed(data)
        lexer.pop_all()
    return lexer.infos[0]


def probe_5dt_serial(transport: SerialTransport | str, timeout_s: float = 1.0) -> GloveInfo | None:
    """Active probe (sends ``A`` then ``G``, as VRPN does): a GloveInfo, or None.

    ``transport``: an open port (the detector's) or a URL, opened at 19200 and closed again.
    """
    try:
        with _transport(transport, FIVEDT_SERIAL_SPEC.baudrate) as t:
            info = _query_serial(t, timeout_s)
    except GloveLost:
        return None
    if info is None:
        return None
    return FIVEDT_SERIAL_SPEC.info(
        hand=info["hand"],
        details=info,
    )


# ==================================================================================== fakes
class FiveDTUltraSerialFake(FakeProtocol):
    """A fake Ultra serial glove (or a wireless kit with two gloves), same codec tables.

    ``packing`` / ``checksum``: the variant to emit; ``model``: 0x10 (DG5 Ultra) or 0x00
    (DG14 Ultra), the hand bit is added; ``two_gloves``: each frame is a pair of packets,
    this hand's then the other hand's (packets alternate, as on the kit); ``info_every``: an
    info packet (type byte | 0x80) after every N frames. ``raw`` goes to slots 0/3/6/9/12,
    ``fill`` to the other 11 sensors.

    ``packing="dg16"``: the Data Glove 16 layout VRPN's ``vrpn_5dt16`` reads (``<D`` data
    packets, ``<I`` info packets, see fivedt_lexers): an info packet before the first frame
    after power-on and after every ``info_every`` frames (default 25), as VRPN's reset waits
    up to 2 s for one (``vrpn_5DT16.C`` L83-102); ``two_gloves`` is not available there.
    """

    spec = FIVEDT_ULTRA_SERIAL_SPEC
    streams_on_open: ClassVar[bool] = True
    garbage_alphabet: ClassVar[bytes] = bytes(b for b in range(256) if b != ULTRA_HEADER)

    def __init__(
        self,
        *,
        hand: str = "right",
        packing: str = "12bit",
        checksum: str = "between",
        model: int = 0x10,
        version: int = 0x21,
        two_gloves: bool = False,
        info_every: int | None = None,
        fill: int = 0,
    ) -> None:
        super().__init__(hand=hand)
        self.variant = UltraVariant(packing, checksum)
        _ = self.variant.length  # validates packing
        self.dg16 = packing == "dg16"
        if self.dg16 and two_gloves:
            raise ValueError("two_gloves: the Data Glove 16 layout carries no type byte")
        self.type_byte = (model & 0x7E) | (1 if hand == "left" else 0)
        if self.dg16 and info_every is None:
            info_every = 25
        self.version, self.two_gloves, self.info_every, self.fill = (
            version,
            two_gloves,
            info_every,
            fill,
        )
        self._announced = False  # the Data Glove 16's info packet since power-on

    def reset(self) -> None:
        super().reset()
        self._announced = False

    def values16(self, raw: Sequence[float]) -> list[int]:
        values = [self.fill] * N_SENSORS
        for slot, v in zip(FIVE_SLOTS, raw, strict=True):
            values[slot] = max(0, min(4095, round(v)))
        return values

    def encode_frame(self, raw: Sequence[float], seq: int) -> bytes:
        values = self.values16(raw)
        self.last_encoded = tuple(float(values[s]) for s in FIVE_SLOTS)
        out = b""
        if self.dg16 and not self._announced:
            out, self._announced = self.info_packet(), True
        out += encode_ultra_packet(values, self.type_byte, self.version, self.variant)
        if self.two_gloves:
            out += encode_ultra_packet(values, self.type_byte ^ 1, self.version, self.variant)
        if self.info_every and (seq + 1) % self.info_every == 0:
            out += self.info_packet()
        return out

    def info_packet(self) -> bytes:
        if self.dg16:
            return encode_dg16_info(right_hand=self.hand == "right")
        return encode_ultra_packet(
            [0] * N_SENSORS, self.type_byte | ULTRA_INFO_BIT, self.version, self.variant
        )

    def on_host_bytes(self, data: bytes) -> list[bytes]:
        return []  # the kit is transmit-only

    def impostor(self, frame: bytes, rng: random.Random) -> bytes:
        """A lone packet that verifies, of another glove type and firmware version (the Data
        Glove 16 layout has neither: a lone packet after a junk byte)."""
        values = [rng.randrange(4096) for _ in range(N_SENSORS)]
        junk = bytes((rng.choice(self.garbage_alphabet),))
        return junk + encode_ultra_packet(
            values, self.type_byte ^ 0x02, self.version ^ 0x5A, self.variant
        )

    def corrupt(self, frame: bytes, kind: str, rng: random.Random) -> bytes:
        n = self.variant.length
        frame = frame[-n:] if self.dg16 else frame[:n]  # the data packet alone
        if kind == "bad_checksum":
            k = n - 2
            return frame[:k] + bytes((frame[k] ^ rng.randint(1, 255),)) + frame[k + 1 :]
        return super().corrupt(frame, kind, rng)


class FiveDTSerialFake(FakeProtocol):
    """A fake 8-bit Data Glove 5: answers ``A``, ``G``, ``C``, ``D`` (wired) or just streams
    10-byte frames with a capability byte (``wireless=True``), same codec tables.

    ``frame_len`` 9 or 10 (wired: the 10th byte is 0x55); ``pitch_roll`` the two fixed
    orientation bytes; each ``C`` is answered with the motion's next frame (FakeGlove's polls).
    """

    spec = FIVEDT_SERIAL_SPEC
    streams_on_open: ClassVar[bool] = False
    garbage_alphabet: ClassVar[bytes] = bytes(
        b for b in range(256) if b not in (SERIAL_FRAME_HEADER, ord("B"))
    )

    def __init__(
        self,
        *,
        hand: str = "right",
        frame_len: int = 9,
        wireless: bool = False,
        pitch_roll: tuple[int, int] = (128, 128),
        name: str = "Data Glove 5",
        version: tuple[int, int] = (2, 0),
    ) -> None:
        super().__init__(hand=hand)
        if frame_len not in (9, 10):
            raise ValueError(f"frame_len must be 9 or 10, got {frame_len!r}")
        self.wireless = wireless
        self.frame_len = 10 if wireless else frame_len
        self.pitch_roll, self.name, self.version = pitch_roll, name, version
        self.streaming = wireless
        self.commands: list[str] = []

    def reset(self) -> None:
        super().reset()
        self.streaming = self.wireless

    def _tail(self) -> int | None:
        if self.wireless:
            return 0x01 if self.hand == "right" else 0x40
        return 0x55 if self.frame_len == 10 else None

    def encode_frame(self, raw: Sequence[float], seq: int) -> bytes:
        fingers = [max(0, min(255, round(v))) for v in raw]
        self.last_encoded = tuple(float(v) for v in fingers)
        return encode_serial_frame([*fingers, *self.pitch_roll], self._tail())

    def info_reply(self) -> bytes:
        return encode_serial_info(
            right_hand=self.hand == "right", version=self.version, name=self.name
        )

    def on_host_bytes(self, data: bytes) -> list[bytes]:
        if self.wireless:
            return []
        replies: list[bytes] = []
        for b in data:
            cmd = chr(b)
            self.commands.append(cmd)
            if cmd == "A":
                replies.append(bytes((SERIAL_INIT_REPLY,)))
            elif cmd == "G":
                replies.append(self.info_reply())
            elif cmd == "C":
                self.polls_due += 1  # FakeGlove answers with the motion's next frame
            elif cmd == "D":
                self.streaming = True
        return replies

    def impostor(self, frame: bytes, rng: random.Random) -> bytes:
        """A junk byte, then a frame of random values whose checksum verifies: noise that
        passes the 8-bit sum (1 in 256 of random headers do)."""
        junk = bytes((rng.choice(bytes(range(0x02, 0x40))),))
        return junk + encode_serial_frame([rng.randrange(256) for _ in range(7)], self._tail())

    def corrupt(self, frame: bytes, kind: str, rng: random.Random) -> bytes:
        if kind == "bad_checksum":
            return frame[:8] + bytes((frame[8] ^ rng.randint(1, 255),)) + frame[9:]
        return super().corrupt(frame, kind, rng)
