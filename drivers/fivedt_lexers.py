"""Codec tables and resynchronising lexers of the 5DT serial protocols: the Data Glove 5 Ultra
serial/wireless kit and the older 8-bit Data Glove 5 (drivers, fakes, probes: fivedt_serial.py).

Sources: 5DT Data Glove Ultra manual, appendix B (excerpt); 5DT SDK
``fglove.h`` (type codes ``DG5U_R = 0x10`` ...); vrpn/vrpn ``vrpn_Analog_5dt.C`` (the 8-bit glove:
``A``/``G``/``C``/``D``, 9- or 10-byte frames, wireless capability byte 0x40 / 0x01);
vrpn/vrpn ``vrpn_5DT16.C`` (commit 893c749; the Data Glove 16 layout below);
BackupTheBerlios/rorss-svn ``gloves/gloves.c`` (checksum = sum of the 7 value bytes, unconfirmed).

**Ultra packet** (115200 8N1, the glove only transmits)::

    0x3C '<' | type | version | 16 sensors (body) | checksum | 0x3E '>'

The body's bit packing and the checksum are UNCONFIRMED, so every plausible variant is decoded:

- packing ``"12bit"``: two 12-bit values per 3 bytes, big-endian nibble order
  (``v0 = b0 << 4 | b1 >> 4``, ``v1 = (b1 & 0xF) << 8 | b2``): 24 body bytes, 29-byte packet;
- packing ``"16bit"``: 16 big-endian uint16 with the top 4 bits zero: 32 body bytes, 37 bytes;
- packing ``"dg16"``: the 5DT Data Glove 16's layout as VRPN's ``vrpn_5dt16`` reads it: ``<``
  ``D``, 16 big-endian 16-bit values, two more bytes: 36 bytes (``vrpn_5DT16.C`` L143, L185,
  L203-205). VRPN ignores the last two; here they are taken as checksum and ``>`` (as in the
  Ultra packet: unconfirmed), and values as 12-bit (VRPN's sample thresholds, 1493-3029 in
  ``server_src/vrpn.cfg``, fit). The glove also sends 7-byte info packets ``<`` ``I``,
  hardware version major, minor, hand (bit 0: right), link (bit 0: wired), one byte VRPN
  ignores (``>`` assumed) (``vrpn_5DT16.C`` L83-119, L185-192). Which glove it is: the file's
  header says "the 5dt Data Glove 16 sensors", and VRPN's ``server_src/vrpn.cfg`` lists it as
  the 16-sensor serial glove, apart from the Ultra (USB/wireless, ``vrpn_Analog_5dtUSB``): a
  sibling of the Ultra serial kit (same ``<`` framing, 16 sensors), not the kit itself. Its
  data packets name neither glove type nor hand: the hand comes from the last info packet.
- checksum ``"between"``: sum mod 256 of the bytes between header and checksum (type..body);
- checksum ``"all"``: sum mod 256 of every byte before the checksum, ``<`` included.

With ``packing="auto"`` / ``checksum="auto"`` (the default) the :class:`FiveDTUltraSerialLexer`
tries every allowed variant at each ``<`` and, like gpsd's packet lexer, accepts a packet only when
trailer and checksum verify; after ``lock_after`` consecutive packets of one variant it locks to it
and tries only that one. Either can be pinned by the constructor arguments. The type byte is assumed
to follow the USB product-id bit field of ``fglove.h`` (bit 0 set = left hand, 0x10 = 5-sensor, 0x80
= info packet, which is counted and dropped): unconfirmed. With two gloves on one wireless kit the
packets alternate; ``hand=`` or ``type_byte=`` keeps only one glove's packets (the others are
counted as ``skipped_other_glove``). Until the variant is locked a packet that verifies as a 29-byte
variant waits until the 37-byte variants can be ruled out too (or, via ``pending`` /
``accept_pending()``, until the driver saw the line go quiet).

**Impostors.** An 8-bit checksum and a trailer byte let random bytes verify as a packet about
once per 65,536 headers. Every packet carries ``run``: how many verified packets of its variant
came back to back, with no byte between them. The driver identifies a glove only at the end of
a run of three (random bytes practically never line up three times in a row) and then
:meth:`FiveDTUltraSerialLexer.pin` s the lexer to that packet's variant, type byte and version
byte, so a stray packet of another type or version is counted as ``skipped_other_glove`` and
never becomes a frame or a new glove; a pinned Data Glove 16 (no type or version to hold it
to) drops a packet that follows skipped bytes instead (``skipped_unconfirmed``).

**Data Glove 5 (8-bit) frame** (19200 8N1 wired; 9600 for the transmit-only wireless glove)::

    0x80 | thumb | index | middle | ring | little | pitch | roll | checksum [| tail]

The checksum is assumed to be the sum of the 7 value bytes mod 256 (VRPN never checks it:
unconfirmed). Random bytes pass it once in 256 headers, so a frame must also be framed by the
stream: a 9-byte frame is taken only with a header, tail byte or ``G`` reply right behind it
(or a quiet line, ``accept_pending()``); ``confirm`` (3) frames back to back start a run before
any of them goes out; and the frame right behind skipped bytes is dropped (the stream's first
excepted), as noise that verifies sits next to the garbage it came from (``skipped_unconfirmed``
counts those). So a garbage burst costs the frame on either side of it, and random bytes pass
three times in a row about once in 16 million headers. Frames whose checksum fails are
dropped, unless ``lenient=True``, which also accepts a frame whose checksum fails but whose
structure is confirmed by the next header (or a tail byte then a header) right behind it;
counted as ``bad_checksum_accepted``. Lenient mode can mistake garbage for a frame: use it
only for a glove whose checksum differs. Some units add a
10th byte 0x55; the wireless glove always sends 10, ending in a capability byte (0x01 right
hand, 0x40 left, per VRPN). ``frame_len="auto"`` learns 9 vs 10 from the stream (what follows
each verified frame: a header, or a tail byte; a quiet line behind a frame, reported by the
driver through ``accept_pending()``, means 9).

Lexer counters (shared with the driver, ``skipped_<kind>`` as in base.py): ``skipped_garbage_bytes``
(every byte that did not end up in a returned frame), and per packet ``skipped_bad_checksum``,
``skipped_truncated`` (a header whose frame is cut short by a verified frame starting inside it),
``skipped_info`` (info packets), ``skipped_other_glove`` (filtered by hand / type byte), the
8-bit glove also ``skipped_tail_bytes`` (a lone tail byte behind a frame while locked to 9) and
``bad_checksum_accepted`` (lenient mode), ``skipped_unconfirmed`` (frames or packets not
confirmed by the stream, see "Impostors" and the 8-bit frame above). No frame that fails its
checks is ever returned; a frame cut short followed by the next one can line up into bytes that
pass them (1/256 for the 8-bit sum, about 1/65536 for an Ultra packet with its trailer), which
is why the stream must confirm them too: the Ultra's pinned type and version bytes, the 8-bit
glove's framing and runs. Garbage that holds no header byte can never do so (the property
tests' premise).
"""

from __future__ import annotations

import collections
import dataclasses
import struct
from collections.abc import Iterable, Sequence
from typing import Any, Generic, TypeVar

from .base import Lexer
from .fivedt_usb import N_SENSORS, hand_from_type_byte

# ============================================================================ Ultra codec tables
ULTRA_HEADER = 0x3C  # '<'
ULTRA_TRAILER = 0x3E  # '>'
ULTRA_INFO_BIT = 0x80
#: body length in bytes per packing variant (16 sensors)
ULTRA_BODY_LEN = {"12bit": 24, "16bit": 32, "dg16": 32}
ULTRA_CHECKSUMS = ("between", "all")
#: the Data Glove 16 layout's tag bytes after ``<`` (vrpn ``vrpn_5DT16.C`` L83-95, L185)
DG16_DATA_TAG = 0x44  # 'D'
DG16_INFO_TAG = 0x49  # 'I'
#: a Data Glove 16 info packet: ``<`` ``I`` hardware major, minor, hand, link, one more byte
DG16_INFO_LEN = 7


@dataclasses.dataclass(frozen=True, slots=True)
class UltraVariant:
    """One guess at the Ultra packet layout: bit packing and checksum rule."""

    packing: str  # "12bit" | "16bit"
    checksum: str  # "between" | "all"

    @property
    def length(self) -> int:
        """Packet length in bytes: header, type, version (the Data Glove 16 layout: the ``D``
        tag alone), body, checksum, trailer."""
        return (2 if self.packing == "dg16" else 3) + ULTRA_BODY_LEN[self.packing] + 2

    @property
    def head_len(self) -> int:
        """Bytes before the body: ``<`` type version, or ``<`` ``D``."""
        return 2 if self.packing == "dg16" else 3


def _pack_12bit(values: Sequence[int]) -> bytes:
    out = bytearray()
    for a, b in zip(values[0::2], values[1::2], strict=True):
        out += bytes((a >> 4, ((a & 0xF) << 4) | (b >> 8), b & 0xFF))
    return bytes(out)


def _unpack_12bit(body: bytes | bytearray) -> tuple[int, ...]:
    out: list[int] = []
    for k in range(0, len(body), 3):
        b0, b1, b2 = body[k], body[k + 1], body[k + 2]
        out += ((b0 << 4) | (b1 >> 4), ((b1 & 0xF) << 8) | b2)
    return tuple(out)


_U16X16 = struct.Struct(">16H")


def _unpack_16bit(body: bytes | bytearray) -> tuple[int, ...] | None:
    values = _U16X16.unpack(bytes(body))
    if any(v > 0x0FFF for v in values):
        return None  # top 4 bits must be zero: not this variant
    return values


def _ultra_sum(prefix: bytes | bytearray, rule: str) -> int:
    """Checksum over ``prefix`` = packet bytes from the header up to the last body byte."""
    total = sum(prefix) if rule == "all" else sum(prefix) - prefix[0]
    return total & 0xFF


def encode_ultra_packet(
    values: Sequence[int], type_byte: int, version: int, variant: UltraVariant
) -> bytes:
    """Encode one Ultra packet. ``values``: 16 ints in 0..4095 (fglove.h ``EfdSensors`` order).
    The Data Glove 16 layout (``"dg16"``) carries no type and version bytes (both ignored)."""
    if len(values) != N_SENSORS:
        raise ValueError(f"an Ultra packet carries {N_SENSORS} sensors, got {len(values)}")
    vals = [min(4095, max(0, int(v))) for v in values]
    body = _pack_12bit(vals) if variant.packing == "12bit" else _U16X16.pack(*vals)
    if variant.packing == "dg16":
        head = bytes((ULTRA_HEADER, DG16_DATA_TAG))
    else:
        head = bytes((ULTRA_HEADER, type_byte & 0xFF, version & 0xFF))
    prefix = head + body
    return prefix + bytes((_ultra_sum(prefix, variant.checksum), ULTRA_TRAILER))


def encode_dg16_info(
    *, right_hand: bool = True, wired: bool = True, version: tuple[int, int] = (1, 0)
) -> bytes:
    """A Data Glove 16 info packet as VRPN's ``vrpn_5dt16::reset`` reads it (``vrpn_5DT16.C``
    L83-119): ``<`` ``I``, hardware version major, minor, [4] bit 0 right hand, [5] bit 0 wired
    (clear: wireless); VRPN reads one more byte and ignores it (here ``>``, unconfirmed)."""
    major, minor = version[0] & 0xFF, version[1] & 0xFF
    return bytes(
        (ULTRA_HEADER, DG16_INFO_TAG, major, minor, int(right_hand), int(wired), ULTRA_TRAILER)
    )


def decode_dg16_info(packet: bytes | bytearray) -> dict[str, Any]:
    """The fields of a Data Glove 16 info packet (see :func:`encode_dg16_info`)."""
    return {
        "hw_version": (packet[2], packet[3]),
        "hand": "right" if packet[4] & 1 else "left",
        "link": "wired" if packet[5] & 1 else "wireless",
    }


@dataclasses.dataclass(frozen=True, slots=True)
class UltraPacket:
    """One verified Ultra packet. ``values``: 16 ints, the fglove.h ``EfdSensors`` order.

    ``run``: how many verified packets of this variant, this one included, came back to back
    (no byte between them) in the stream: real glove output runs on, random bytes that happen
    to verify stand alone. ``dg16_hand``: the hand of the last Data Glove 16 info packet
    (its data packets carry none)."""

    type_byte: int
    version: int
    values: tuple[int, ...]
    variant: UltraVariant
    run: int = 1
    dg16_hand: str = "unknown"

    @property
    def hand(self) -> str:
        if self.variant.packing == "dg16":
            return self.dg16_hand
        return hand_from_type_byte(self.type_byte)

    @property
    def raw5(self) -> tuple[float, float, float, float, float]:
        """The 5 near sensors, thumb..little (slots 0/3/6/9/12)."""
        v = self.values
        return (float(v[0]), float(v[3]), float(v[6]), float(v[9]), float(v[12]))


def _variants(packing: str, checksum: str) -> list[UltraVariant]:
    packings = ("16bit", "dg16", "12bit") if packing == "auto" else (packing,)
    checksums = ULTRA_CHECKSUMS if checksum == "auto" else (checksum,)
    for p in packings:
        if p not in ULTRA_BODY_LEN:
            raise ValueError(f"packing must be 'auto', '12bit', '16bit' or 'dg16', got {p!r}")
    for c in checksums:
        if c not in ULTRA_CHECKSUMS:
            raise ValueError(f"checksum must be 'auto', 'between' or 'all', got {c!r}")
    return [UltraVariant(p, c) for p in packings for c in checksums]


_OK, _NEED_MORE, _BAD_CHECKSUM, _NO_MATCH = range(4)

_Item = TypeVar("_Item")


class _ScanLexer(Lexer, Generic[_Item]):
    """What both 5DT lexers share: ``_scan()`` moves every complete item (packet or frame) from
    the byte buffer to the queue ``self.out``; :meth:`_next` and :meth:`decode` hand them out."""

    def __init__(self, counters: collections.Counter[str] | None = None) -> None:
        super().__init__(counters)
        self.out: collections.deque[_Item] = collections.deque()
        #: False once a scan left the buffer waiting for more bytes, until bytes are fed (or
        #: the state a scan reads changes, :meth:`FiveDTUltraSerialLexer.pin`): a scan of the
        #: same bytes in the same state finds nothing new, so :meth:`_next` skips it (on the
        #: frame path, the pop before each read would rescan the frame held for its next byte)
        self._fresh = True
        self._scanned_len = -1  # len(buf) after the last scan (bytes added by hand: rescan)

    def feed(self, data: bytes) -> None:
        self.buf += data
        self._fresh = True

    def _scan(self) -> None:
        raise NotImplementedError

    def _next(self) -> _Item | None:
        if not self.out and (self._fresh or len(self.buf) != self._scanned_len):
            self._fresh = False
            self._scan()
            self._scanned_len = len(self.buf)
        return self.out.popleft() if self.out else None

    def decode(self, data: bytes) -> list[_Item]:
        """Feed ``data`` and return every complete item (for tests and benchmarks)."""
        self.feed(data)
        self._scan()
        out = list(self.out)
        self.out.clear()
        return out


class FiveDTUltraSerialLexer(_ScanLexer[UltraPacket]):
    """Split a byte stream into verified Ultra packets, resynchronising byte by byte.

    ``feed(data)`` then ``pop_packet()`` (an :class:`UltraPacket`) or ``pop()`` (the driver's
    frame fields). Info packets and, with a ``hand`` / ``type_byte`` filter, other gloves'
    packets are counted and dropped. Incomplete bytes wait in the buffer for the next feed.
    """

    def __init__(
        self,
        packing: str = "auto",
        checksum: str = "auto",
        *,
        hand: str | None = None,
        type_byte: int | None = None,
        version: int | None = None,
        lock_after: int = 2,
        counters: collections.Counter[str] | None = None,
    ) -> None:
        super().__init__(counters)
        if hand not in (None, "left", "right"):
            raise ValueError(f"hand must be None, 'left' or 'right', got {hand!r}")
        self.candidates = _variants(packing, checksum)
        self.locked: UltraVariant | None = self.candidates[0] if len(self.candidates) == 1 else None
        self.hand, self.type_byte, self.lock_after = hand, type_byte, lock_after
        self.version = version
        self._last: UltraVariant | None = None
        self._streak = 0
        self._run = 0  # verified packets back to back so far (see UltraPacket.run)
        self._pinned = False
        self._chain_end = -1  # buffer index right behind the last verified packet
        #: the last Data Glove 16 info packet's fields (decode_dg16_info), if one came
        self.dg16_info: dict[str, Any] | None = None
        self._max_len = max(v.length for v in self.candidates)
        #: a verified packet at the buffer head that waits only for longer candidates' bytes
        self.pending: UltraPacket | None = None

    # -- public
    def pop_packet(self) -> UltraPacket | None:
        return self._next()

    def pop(self) -> dict[str, Any] | None:
        pkt = self.pop_packet()
        if pkt is None:
            return None
        return {
            "raw": pkt.raw5,
            "hand": pkt.hand,
            "extras": {"sensors": pkt.values, "type_byte": pkt.type_byte, "version": pkt.version},
        }

    def pin(self, pkt: UltraPacket) -> None:
        """Keep only packets like ``pkt`` from now on: its variant, and (unless a ``hand`` or
        ``type_byte`` filter was given) its type and version bytes. The driver pins the packet
        that identified the glove, so a stray run of bytes that verifies mid-stream as another
        glove type (the odds of an 8-bit checksum and a trailer byte) is dropped, counted as
        ``skipped_other_glove``, instead of becoming a frame or a new glove."""
        self.locked = pkt.variant
        self._pinned = True
        self._fresh = True  # the scan's filters changed: held bytes are looked at again
        if pkt.variant.packing != "dg16":
            if self.hand is None and self.type_byte is None:
                self.type_byte = pkt.type_byte
            self.version = pkt.version

    def accept_pending(self) -> None:
        """The line went quiet behind :attr:`pending`: no longer variant can follow, take it."""
        pkt, self.pending = self.pending, None
        if pkt is not None and self.buf[: pkt.variant.length] == encode_ultra_packet(
            pkt.values, pkt.type_byte, pkt.version, pkt.variant
        ):
            pkt = self._chained(pkt, 0)
            del self.buf[: pkt.variant.length]
            self._chain_end = 0
            if self._accept(pkt):
                self.out.append(pkt)
            self._scan()

    def _chained(self, pkt: UltraPacket, i: int) -> UltraPacket:
        """``pkt`` (found at buffer index ``i``) with its :attr:`UltraPacket.run` filled in."""
        adjacent = i == self._chain_end and self._last == pkt.variant
        self._run = self._run + 1 if adjacent else 1
        self._chain_end = i + pkt.variant.length
        hand = self.dg16_info["hand"] if self.dg16_info else "unknown"
        return dataclasses.replace(pkt, run=self._run, dg16_hand=hand)

    # -- the scanner
    def _try_at(self, buf: bytearray, i: int, variants: Iterable[UltraVariant]) -> tuple:
        """At header ``i``: (_OK, packet) or (_NEED_MORE | _BAD_CHECKSUM | _NO_MATCH,)."""
        n = len(buf)
        need_more = False
        bad_checksum = 0  # length of a candidate whose trailer matched but checksum failed
        found: UltraPacket | None = None
        for v in variants:
            end = i + v.length
            if end > n:
                need_more = True
                continue
            if buf[end - 1] != ULTRA_TRAILER:
                continue
            if v.packing == "dg16" and buf[i + 1] != DG16_DATA_TAG:
                continue
            if _ultra_sum(buf[i : end - 2], v.checksum) != buf[end - 2]:
                bad_checksum = bad_checksum or v.length
                continue
            body = buf[i + v.head_len : end - 2]
            values = _unpack_12bit(body) if v.packing == "12bit" else _unpack_16bit(body)
            if values is not None and found is None:
                version = 0 if v.packing == "dg16" else buf[i + 2]
                found = UltraPacket(buf[i + 1], version, values, v)
        # until the variant is locked, wait for every candidate before choosing
        if found is not None and (self.locked is not None or not need_more):
            return (_OK, found)
        if need_more:
            return (_NEED_MORE, found)
        return (_BAD_CHECKSUM, bad_checksum) if bad_checksum else (_NO_MATCH,)

    def _ordered(self) -> list[UltraVariant]:
        if self.locked is not None:
            return [self.locked]
        if self._last is None:
            return self.candidates
        return [self._last, *(v for v in self.candidates if v != self._last)]

    def _inner_valid(self, buf: bytearray, i: int, length: int, pending_ok: bool = False) -> int:
        """Where a verified packet starts inside ``buf[i+1 : i+length]`` (then the one at i was
        cut short), else -1. ``pending_ok``: a packet that verified but still waits for the
        longer variants' bytes counts too."""
        j = buf.find(ULTRA_HEADER, i + 1, i + length)
        while j >= 0:
            status = self._try_at(buf, j, self._ordered())
            if status[0] == _OK or (pending_ok and status[0] == _NEED_MORE and status[1]):
                return j
            j = buf.find(ULTRA_HEADER, j + 1, i + length)
        return -1

    def _accept(self, pkt: UltraPacket) -> bool:
        v = pkt.variant
        self._streak = self._streak + 1 if v == self._last else 1
        self._last = v
        if self.locked is None and self._streak >= self.lock_after:
            self.locked = v
        if pkt.variant.packing == "dg16" and self._pinned and pkt.run == 1:
            # a Data Glove 16 packet names no glove type or version to hold it to: one right
            # behind skipped bytes may be noise that verified, and is dropped
            kind = "skipped_unconfirmed"
        elif pkt.type_byte & ULTRA_INFO_BIT:
            kind = "skipped_info"
        elif (
            (self.type_byte is not None and pkt.type_byte != self.type_byte)
            or (self.version is not None and pkt.version != self.version)
            or (self.hand is not None and pkt.hand != self.hand)
        ):
            kind = "skipped_other_glove"
        else:
            return True
        self.counters[kind] += 1
        self.counters["skipped_garbage_bytes"] += v.length
        return False

    def _scan(self) -> None:
        buf, c = self.buf, self.counters
        i, n = 0, len(buf)
        self.pending = None
        while i < n:
            j = buf.find(ULTRA_HEADER, i)
            if j < 0:
                c["skipped_garbage_bytes"] += n - i
                i = n
                break
            if j > i:
                c["skipped_garbage_bytes"] += j - i
            i = j
            info = self._dg16_info_at(buf, i)
            if info < 0:
                break
            if info:
                i += info
                continue
            status = self._try_at(buf, i, self._ordered())
            if status[0] == _NEED_MORE and status[1] is None:
                # the head is incomplete and verifies as nothing yet; if a packet further on
                # already verifies, the head was cut short: do not hold that packet back for
                # bytes that may never come (the line going quiet, unlocked variants)
                inner = self._inner_valid(buf, i, n - i, pending_ok=True)
                if inner >= 0:
                    c["skipped_truncated"] += 1
                    c["skipped_garbage_bytes"] += inner - i
                    i = inner
                    continue
            if status[0] == _NEED_MORE:
                self.pending = status[1]
                break
            if status[0] == _OK:
                pkt = self._chained(status[1], i)
                if self._accept(pkt):
                    self.out.append(pkt)
                i += pkt.variant.length
                continue
            span = status[1] if status[0] == _BAD_CHECKSUM else None
            span = span or (self.locked.length if self.locked else self._max_len)
            inner = self._inner_valid(buf, i, span)
            if inner >= 0:  # resume at the verified packet inside
                c["skipped_truncated"] += 1
                c["skipped_garbage_bytes"] += inner - i
                i = inner
                continue
            if status[0] == _BAD_CHECKSUM:
                c["skipped_bad_checksum"] += 1
            c["skipped_garbage_bytes"] += 1
            i += 1
        del buf[:i]
        self._chain_end -= i

    def _dg16_info_at(self, buf: bytearray, i: int) -> int:
        """At header ``i``: the length of a Data Glove 16 info packet there (7; its fields go to
        :attr:`dg16_info`), 0 if none, -1 if more bytes are needed to tell. Only while the
        Data Glove 16 layout is a candidate; the packet must end in ``>`` (unconfirmed)."""
        if self.locked is not None and self.locked.packing != "dg16":
            return 0
        if not any(v.packing == "dg16" for v in self.candidates):
            return 0
        n = len(buf) - i
        if n < 2:
            return -1
        if buf[i + 1] != DG16_INFO_TAG:
            return 0
        if n < DG16_INFO_LEN:
            return -1
        if buf[i + DG16_INFO_LEN - 1] != ULTRA_TRAILER:
            return 0
        self.dg16_info = decode_dg16_info(buf[i : i + DG16_INFO_LEN])
        self.counters["skipped_info"] += 1
        self.counters["skipped_garbage_bytes"] += DG16_INFO_LEN
        if i == self._chain_end:  # an info packet between data packets keeps the run going
            self._chain_end = i + DG16_INFO_LEN
        return DG16_INFO_LEN


# ================================================ 5DT Data Glove 5 (8-bit serial) codec tables
SERIAL_FRAME_HEADER = 0x80
#: bytes seen after the checksum: 0x55 (wired units, VRPN's note), 0x01 / 0x40 (wireless
#: capability byte; bit 0 = right hand)
SERIAL_TAIL_BYTES = frozenset((0x55, 0x01, 0x40))
SERIAL_INIT_REPLY = 0x55
SERIAL_INFO_LEN = 32


def serial_checksum(values7: Sequence[int]) -> int:
    """Sum of the 7 value bytes (thumb..little, pitch, roll) mod 256. Unconfirmed."""
    return sum(values7) & 0xFF


def encode_serial_frame(values7: Sequence[int], tail: int | None = None) -> bytes:
    """``values7``: thumb, index, middle, ring, little, pitch, roll (0..255). 9 bytes, or 10
    with a ``tail`` byte (0x55 wired, capability byte wireless)."""
    if len(values7) != 7:
        raise ValueError(f"a 5DT Data Glove 5 frame carries 7 values, got {len(values7)}")
    vals = bytes(min(255, max(0, int(v))) for v in values7)
    frame = bytes((SERIAL_FRAME_HEADER,)) + vals + bytes((serial_checksum(vals),))
    return frame if tail is None else frame + bytes((tail,))


def encode_serial_info(
    *,
    right_hand: bool = True,
    pitch_roll: bool = True,
    version: tuple[int, int] = (1, 0),
    name: str = "Data Glove 5",
) -> bytes:
    """The 32-byte reply to ``G``: 'B','R', version major, minor, [4] bit0 right hand,
    [5] bit4 pitch/roll fitted, name NUL-padded from [16] (vrpn ``vrpn_Analog_5dt.C``)."""
    head = bytes((0x42, 0x52, version[0], version[1], int(right_hand), 0x10 if pitch_roll else 0))
    raw_name = name.encode("ascii", "replace")[:15]
    return head + bytes(10) + raw_name + bytes(16 - len(raw_name))


def decode_serial_info(reply: bytes | bytearray) -> dict[str, Any]:
    """Parse a ``G`` reply; raises ValueError naming the field when it is not one."""
    if len(reply) != SERIAL_INFO_LEN:
        raise ValueError(f"5DT info reply: expected {SERIAL_INFO_LEN} bytes, got {len(reply)}")
    if reply[0:2] != b"BR":
        raise ValueError(f"5DT info reply: bytes [0:2] must be b'BR', got {bytes(reply[0:2])!r}")
    name = bytes(reply[16:]).split(b"\0", 1)[0].decode("ascii", "replace")
    return {
        "version": (reply[2], reply[3]),
        "hand": "right" if reply[4] & 0x01 else "left",
        "pitch_roll": bool(reply[5] & 0x10),
        "name": name,
    }


def _plausible_info(window: bytes | bytearray) -> bool:
    return all(b == 0 or 0x20 <= b < 0x7F for b in window[16:])


@dataclasses.dataclass(frozen=True, slots=True)
class FiveDTSerialFrame:
    """One verified 8-bit frame. ``values``: thumb..little, pitch, roll (0..255)."""

    values: tuple[int, ...]
    tail: int | None  # 0x55, a capability byte, or None for 9-byte frames
    checksum_ok: bool = True

    @property
    def raw5(self) -> tuple[float, float, float, float, float]:
        v = self.values
        return (float(v[0]), float(v[1]), float(v[2]), float(v[3]), float(v[4]))


_SERIAL_FRAME_SET = tuple(
    getattr(FiveDTSerialFrame, n).__set__ for n in FiveDTSerialFrame.__slots__
)
assert FiveDTSerialFrame.__slots__ == ("values", "tail", "checksum_ok")


def _serial_frame(
    values: tuple[int, ...],
    tail: int | None,
    checksum_ok: bool,
    _new: Any = object.__new__,
    _set: tuple[Any, ...] = _SERIAL_FRAME_SET,
) -> FiveDTSerialFrame:
    """``FiveDTSerialFrame(values, tail, checksum_ok)`` with its slots set directly (the frozen
    dataclass's ``__init__`` costs twice as much; the scanner makes one per frame)."""
    f = _new(FiveDTSerialFrame)
    _set[0](f, values)
    _set[1](f, tail)
    _set[2](f, checksum_ok)
    return f


class FiveDTSerialLexer(_ScanLexer[FiveDTSerialFrame]):
    """Split a byte stream into 8-bit 5DT Data Glove 5 frames (and ``G`` info replies),
    byte-by-byte resync.

    ``frame_len``: 9, 10 or "auto". In auto mode a frame is only returned once the byte behind
    it shows where it ends, until ``lock_after`` frames in a row agreed on one length; a 9-byte
    lock then returns frames at their 9th byte (a lone tail byte behind a frame counts as
    ``skipped_tail_bytes``, and ``lock_after`` of those in a row switch the lock to 10).
    ``G`` replies found in the stream are counted (``skipped_info``) and kept in ``self.infos``.
    """

    def __init__(
        self,
        frame_len: int | str = "auto",
        *,
        lenient: bool = False,
        lock_after: int = 2,
        confirm: int = 3,
        counters: collections.Counter[str] | None = None,
    ) -> None:
        super().__init__(counters)
        if frame_len not in (9, 10, "auto"):
            raise ValueError(f"frame_len must be 9, 10 or 'auto', got {frame_len!r}")
        if confirm < 1:
            raise ValueError(f"confirm must be at least 1, got {confirm!r}")
        self.confirm = confirm
        #: verified frames of a run not yet confirmed (fewer than ``confirm`` back to back)
        self._held: list[FiveDTSerialFrame] = []
        self._confirmed = False
        #: verified frames seen, confirmed or not (the polling driver asks for the next one)
        self.verified = 0
        self.fixed = frame_len != "auto"
        self.locked: int | None = frame_len if isinstance(frame_len, int) else None
        self.lenient, self.lock_after = lenient, lock_after
        self.infos: list[dict[str, Any]] = []
        self._votes: collections.deque[int] = collections.deque(maxlen=lock_after)
        self._after_frame = -1  # buffer index right behind the last frame returned
        #: a checksum-valid 9-byte frame at the buffer head waiting for the byte behind it
        self.pending = False

    # -- public
    def accept_pending(self) -> None:
        """The line went quiet behind a :attr:`pending` frame: it ends at 9 bytes, take it."""
        buf = self.buf
        self._fresh = True
        if self.pending and len(buf) == 9 and buf[0] == SERIAL_FRAME_HEADER:
            self._emit(_serial_frame(tuple(buf[1:8]), None, True), self._after_frame == 0)
            del buf[:9]
            self._after_frame = 0
            self._vote(9)  # a 10-byte glove sends its tail at once: silence means 9
        self.pending = False

    def pop_frame(self) -> FiveDTSerialFrame | None:
        return self._next()

    def pop(self) -> dict[str, Any] | None:
        f = self.pop_frame()
        if f is None:
            return None
        extras: dict[str, Any] = {"pitch_roll": (f.values[5], f.values[6])}
        if f.tail is not None:
            extras["tail"] = f.tail
        fields: dict[str, Any] = {"raw": f.raw5, "extras": extras}
        if f.tail in (0x01, 0x40):  # wireless capability byte: bit 0 = right hand (VRPN)
            fields["hand"] = "right" if f.tail & 0x01 else "left"
        return fields

    # -- the scanner
    def _emit(self, frame: FiveDTSerialFrame, adjacent: bool) -> None:
        """Queue ``frame`` once it is confirmed: ``confirm`` verified frames back to back (no
        byte between them) start a run, and the run's frames go out together. Skipped bytes
        end a run (the unconfirmed frames held are dropped), and the frame right behind them
        is dropped too unless it is the stream's first: bytes that pass the 8-bit sum by chance
        (1 in 256) sit next to the garbage they came from, so a frame on either side of
        skipped bytes is never published (the one before, by the check of the byte behind it
        in :meth:`_check`). Dropped frames count as ``skipped_unconfirmed``. Random bytes pass
        the sum three times in a row about once in 16 million headers."""
        self.verified += 1
        if not adjacent:
            dropped = self._held + ([frame] if self.verified > 1 else [])
            if dropped:
                self.counters["skipped_unconfirmed"] += len(dropped)
                self.counters["skipped_garbage_bytes"] += sum(
                    9 if f.tail is None else 10 for f in dropped
                )
            self._held = []
            self._confirmed = False
            if self.verified > 1:
                return
        if self._confirmed:
            self.out.append(frame)
            return
        self._held.append(frame)
        if len(self._held) >= self.confirm:
            self.out.extend(self._held)
            self._held = []
            self._confirmed = True

    def _vote(self, length: int) -> None:
        if self.fixed:
            return
        self._votes.append(length)
        if len(self._votes) == self.lock_after and len(set(self._votes)) == 1:
            self.locked = length

    def _check(self, buf: bytearray, i: int) -> tuple[int, int, bool, int]:
        """At header ``i``: (status, length, checksum_ok, vote).

        status is _OK, _NEED_MORE, _BAD_CHECKSUM or _NO_MATCH; vote is the frame length that the
        byte(s) behind the frame confirm (9: a header follows, 10: a tail byte then a header), or 0.
        """
        n = len(buf)
        if n - i < 9:
            return (_NEED_MORE, 0, False, 0)
        cs_ok = (sum(buf[i + 1 : i + 8]) & 0xFF) == buf[i + 8]
        if self.locked == 9 and (cs_ok or self.fixed):
            if cs_ok:
                # the byte behind must start the next frame (or be a tail byte), else this is
                # no frame but bytes that pass the 8-bit sum by chance (a frame cut short and
                # the next one: 1 in 256); a quiet line behind it (accept_pending) also ends it
                if n - i < 10:
                    return (_NEED_MORE, 0, False, 0)
                if self._framed_at(buf, i + 9):
                    return (_OK, 9, True, 0)
                return (_NO_MATCH, 0, False, 0)
            if not self.lenient:
                return (_BAD_CHECKSUM, 0, False, 0)
        if n - i < 10:
            return (_NEED_MORE, 0, False, 0)
        b9 = buf[i + 9]
        b10 = buf[i + 10] if n - i > 10 else None
        if self.fixed and self.locked == 9:  # lenient, checksum failed
            ok = b9 == SERIAL_FRAME_HEADER
            return (_OK, 9, False, 0) if ok else (_BAD_CHECKSUM, 0, False, 0)
        if b9 in SERIAL_TAIL_BYTES:
            vote = 10 if b10 in (None, SERIAL_FRAME_HEADER) else 0
            if cs_ok:
                return (_OK, 10, True, vote)
            if self.lenient:
                if b10 is None:
                    return (_NEED_MORE, 0, False, 0)
                if b10 == SERIAL_FRAME_HEADER:
                    return (_OK, 10, False, 10)
            return (_BAD_CHECKSUM, 0, False, 0)
        if self.fixed:  # fixed 10-byte frames, and no tail byte here
            return (_NO_MATCH, 0, False, 0)
        vote = 9 if b9 == SERIAL_FRAME_HEADER else 0
        if cs_ok and (vote or self._framed_at(buf, i + 9)):
            return (_OK, 9, True, vote)
        if cs_ok:  # no frame or reply behind it: see the locked case above
            return (_NO_MATCH, 0, False, 0)
        if self.lenient and vote:
            return (_OK, 9, False, 9)
        return (_BAD_CHECKSUM, 0, False, 0)

    @staticmethod
    def _framed_at(buf: bytearray, k: int) -> bool:
        """Does glove output start at ``k`` (right behind a 9-byte frame): a frame header, a
        tail byte, or a ``G`` reply's ``BR`` (``R`` not yet read counts)?"""
        b = buf[k]
        if b == SERIAL_FRAME_HEADER or b in SERIAL_TAIL_BYTES:
            return True
        return b == 0x42 and (len(buf) == k + 1 or buf[k + 1] == 0x52)

    @staticmethod
    def _valid_inside(buf: bytearray, i: int, end: int) -> int:
        """Where a checksum-valid frame starts in ``buf[i+1 : end]``, else -1."""
        j = buf.find(SERIAL_FRAME_HEADER, i + 1, end)
        while j >= 0:
            if len(buf) - j >= 9 and (sum(buf[j + 1 : j + 8]) & 0xFF) == buf[j + 8]:
                return j
            j = buf.find(SERIAL_FRAME_HEADER, j + 1, end)
        return -1

    def _try_info(self, buf: bytearray, k: int) -> int:
        """A ``G`` reply at ``k``? Its length (32), 0 if not one, -1 if more bytes are needed."""
        if len(buf) - k < SERIAL_INFO_LEN:
            return -1
        window = buf[k : k + SERIAL_INFO_LEN]
        if not _plausible_info(window) or self._valid_inside(buf, k - 1, k + SERIAL_INFO_LEN) >= 0:
            return 0
        self.infos.append(decode_serial_info(window))
        self.counters["skipped_info"] += 1
        self.counters["skipped_garbage_bytes"] += SERIAL_INFO_LEN
        return SERIAL_INFO_LEN

    def _skip(self, buf: bytearray, i: int, j: int) -> None:
        """Count the bytes ``buf[i:j]`` that lie outside any frame."""
        self.counters["skipped_garbage_bytes"] += j - i
        if j - i == 1 and i == self._after_frame and buf[i] in SERIAL_TAIL_BYTES:
            self._after_frame = j  # a tail byte is glove output: the run goes on
            self.counters["skipped_tail_bytes"] += 1
            if self.locked == 9 and not self.fixed:
                self._vote(10)

    def _scan(self) -> None:
        buf, c = self.buf, self.counters
        i, n = 0, len(buf)
        self.pending = False
        while i < n:
            j = buf.find(SERIAL_FRAME_HEADER, i)
            k = buf.find(b"BR", i, j if j >= 0 else n)
            if k >= 0:
                got = self._try_info(buf, k)
                if got < 0:
                    break
                if got:
                    self._skip(buf, i, k)
                    i = k + got
                    continue
            if j < 0:
                self._skip(buf, i, n)
                i = n
                break
            if j > i:
                self._skip(buf, i, j)
            i = j
            status, length, cs_ok, vote = self._check(buf, i)
            if status == _NEED_MORE:
                self.pending = (
                    n - i == 9
                    and self.locked != 10
                    and (sum(buf[i + 1 : i + 8]) & 0xFF) == buf[i + 8]
                )
                break
            if status == _OK and not cs_ok and self._valid_inside(buf, i, i + 9) >= 0:
                status = _BAD_CHECKSUM  # lenient, but a verified frame starts inside this one
            if status == _OK:
                if not cs_ok:
                    c["bad_checksum_accepted"] += 1
                if vote:
                    self._vote(vote)
                tail = buf[i + 9] if length == 10 else None
                frame = _serial_frame(tuple(buf[i + 1 : i + 8]), tail, cs_ok)
                self._emit(frame, i == self._after_frame)
                i += length
                self._after_frame = i
                continue
            inner = self._valid_inside(buf, i, min(n, i + (self.locked or 9)))
            if inner >= 0:  # resume at the verified frame inside
                c["skipped_truncated"] += 1
                c["skipped_garbage_bytes"] += inner - i
                i = inner
                continue
            if status == _BAD_CHECKSUM:
                c["skipped_bad_checksum"] += 1
            c["skipped_garbage_bytes"] += 1
            i += 1
        del buf[:i]
        self._after_frame -= i
