"""DG5 VHand 3.0 (DGTech): ``$ CMD LEN payload CRC #`` over USB serial, 115200 8N1.

Every fact here comes from BioKom/dataGlove ``dataGloveDGTechVHandCommunication/`` (snapshot
e819e90): framing and CRC in ``nModel/src/cMessageDataGlove.cpp`` L220-239, L318-330; command bytes
in ``nModel/incl/cMessageDataGlove.h`` L70-86; sampling layouts in
``nModel/src/cMessageSamplingDataFromDataGlove.cpp`` L65-132; GET_ID reply in
``nModel/src/cMessageGetIdFromDataGlove.cpp`` L119-288; six real frames in ``todo.txt``.

Wire format (both directions): ``0x24 '$'``, CMD, LEN, payload, CRC, ``0x23 '#'`` where
LEN = len(payload) + 2 (so a frame is LEN + 3 bytes) and CRC = sum of every byte before it
(``$`` included) mod 256. All multi-byte fields are big-endian; quaternion and IMU values are
signed, the rest unsigned.

Sampling frame (glove -> host, CMD 0x0A), bytes from the ``$``::

    [3] mode  [4-5] glove id u16  [6-9] clock u32   <body by mode>   status u16, CRC, '#'
    mode 0: no body              LEN 11      mode 1: quaternion 4 x i32, fingers 5 x u16  LEN 37
    mode 2: quaternion           LEN 27      mode 3: gyro, mag, accel 3 x 3 i16, fingers  LEN 39
    mode 4: gyro, mag, accel     LEN 29      mode 5: fingers                           LEN 21

Decoded into :class:`~gloved.drivers.base.Frame`: ``raw`` = the 5 fingers (thumb..little,
thousandths of full flexion, 0 = none, 1000 = full; values above 1000 are passed through, never
clamped: unconfirmed but the BioKom mapper expects up to 1500), ``device_seq`` = the clock field
(unit unconfirmed), ``extras`` = ``mode``, ``glove_id``, ``status`` (meaning unconfirmed),
``quaternion`` (q1..q4 = int32 / 32768; q1 is about 1 at rest so probably w: unconfirmed),
``imu`` = ``{"gyro": (x, y, z), "mag": (...), "accel": (...)}`` raw int16 counts (units
unconfirmed; accelerometer z about -16 500 at rest). Modes 0, 2 and 4 carry no fingers: they are
recognised and counted (``skipped_no_fingers``) but yield no Frame, and the driver refuses to
start them.

Unconfirmed, and handled tolerantly:

- command CRCs: BioKom sends stop with a rule-correct CRC but GET_ID with 0x50 and start with the
  sum of its first 3 bytes only, and its glove answered; so the glove probably ignores command
  CRCs. This driver sends rule-correct CRCs; :class:`VHandFake` accepts any CRC.
- GET_ID reply length: documented 22 bytes (LEN 19: type, micro, id, IP, netmask, gateway, DHCP);
  no real reply was captured, so any reply with LEN >= 19 is accepted (extra bytes are kept in
  ``details["id_extra"]``). A glove that never answers GET_ID but streams after start is accepted
  with ``details["id_reply"] = False`` and the port path as serial.
- hand: nothing the glove sends names it (GET_ID carries none); ``hand=`` (from the port spec,
  ``vhand/right:/dev/ttyUSB0``, or the detector) gives it, else it is "unknown".
- finger order on a right glove, clock unit, status meaning, rate (about 100 Hz quoted), USB ids.

Resync: a byte-by-byte lexer (gpsd style). Unlike BioKom's reader it rescans from the byte after
a bad frame's ``$``, so a stray ``$`` in noise never costs the next frame; a candidate must have
CMD 0x0A (with the LEN of its mode) or 0x0C (LEN >= 19), then ``#`` and the CRC. While the
candidate at the head is incomplete, a complete valid frame further on wins (a cut-short frame
never holds back the whole one after it). Skips are counted: ``skipped_garbage_bytes``,
``skipped_bad_header``, ``skipped_bad_trailer``, ``skipped_bad_checksum``, ``skipped_truncated``,
``skipped_no_fingers``, ``skipped_info`` (GET_ID replies while streaming), ``skipped_other_glove``
(checked frames carrying another glove id than the GET_ID reply's, or than the first frame's
when the glove did not answer GET_ID: another glove's bytes, or noise that passed the CRC).

Handshake (like BioKom's, plus retries): if bytes are already waiting, send stop and drain until
quiet (at most 3 s); send GET_ID (again every second) until a reply, up to ``probe_timeout_s``;
send start with the requested mode (1, 3 or 5; default 1 as BioKom's tools).
"""

from __future__ import annotations

import contextlib
import math
import random
import struct
import time
import zlib
from collections.abc import Sequence
from typing import Any, ClassVar

from .base import GloveInfo, Lexer, ProtocolSpec, StreamGlove
from .errors import GloveLost, ProbeFailed
from .fake import FakeProtocol
from .transport import SerialTransport

VHAND_SPEC = ProtocolSpec(
    name="dg5-vhand",
    glove_type="dg5-vhand",
    title="DG5 VHand 3.0",
    module=__name__,
    driver="VHandGlove",
    fake="VHandFake",
    probe="probe_dg5_vhand",
    sniffer="sniff_dg5_vhand",
    baudrates=(115200,),
    aliases=("vhand", "dg5"),
    raw_min=0.0,
    raw_max=1000.0,  # thousandths of full flexion, whatever the sensor
    counts=False,
    nominal_rate_hz=100.0,
)

SOF = 0x24  # '$'
EOF = 0x23  # '#'

CMD_START_SAMPLING = 0x0A
CMD_STOP_SAMPLING = 0x0B
CMD_GET_ID = 0x0C
CMD_SET_ID = 0x0D
CMD_SET_LABEL = 0x10
CMD_GET_LABEL = 0x11
CMD_FIRMWARE_VERSION = 0x13
CMD_START_CALIBRATION = 0x31

#: reply CMD bytes the glove sends (it repeats the request's byte)
REPLY_CMDS = (CMD_START_SAMPLING, CMD_GET_ID)

#: sampling body layout per mode: (quaternion, imu, fingers) present
MODE_BODY: dict[int, tuple[bool, bool, bool]] = {
    0: (False, False, False),
    1: (True, False, True),
    2: (True, False, False),
    3: (False, True, True),
    4: (False, True, False),
    5: (False, False, True),
}
FINGER_MODES = (1, 3, 5)

_HEAD = struct.Struct(">BHI")  # mode, glove id, clock: frame bytes [3..9]
_QUAT = struct.Struct(">4i")
_IMU = struct.Struct(">9h")
_FINGERS = struct.Struct(">5H")
_STATUS = struct.Struct(">H")
QUATERNION_SCALE = 32768.0


def _payload_struct(mode: int) -> struct.Struct:
    quat, imu, fingers = MODE_BODY[mode]
    fmt = ">BHI" + ("4i" if quat else "") + ("9h" if imu else "") + ("5H" if fingers else "") + "H"
    return struct.Struct(fmt)


#: the one codec table: payload struct per mode (encoder and decoder both use it)
PAYLOAD: dict[int, struct.Struct] = {m: _payload_struct(m) for m in MODE_BODY}
#: LEN byte of a sampling frame per mode (payload + CRC + '#')
MODE_LEN: dict[int, int] = {m: s.size + 2 for m, s in PAYLOAD.items()}
assert MODE_LEN == {0: 11, 1: 37, 2: 27, 3: 39, 4: 29, 5: 21}  # BioKom's layouts, todo.txt


def _sample_layout(mode: int) -> tuple[int, int, Any, int, int, int, int]:
    """The frame path's table for one finger mode: (frame length, LEN byte, the payload's
    ``unpack_from``, index in the unpacked payload of the quaternion, the IMU, the fingers
    and the status; -1 where absent)."""
    quat, imu, _ = MODE_BODY[mode]
    q = 3 if quat else -1
    m = 3 + 4 * quat if imu else -1
    f = 3 + 4 * quat + 9 * imu
    return MODE_LEN[mode] + 3, MODE_LEN[mode], PAYLOAD[mode].unpack_from, q, m, f, f + 5


#: per finger mode, what :meth:`VHandLexer.pop` needs to decode a frame in one step
SAMPLE_LAYOUT = {m: _sample_layout(m) for m in FINGER_MODES}

#: GET_ID reply: device type, micro, id, ip(4), netmask(4), gateway(4), dhcp
_ID = struct.Struct(">BBH4s4s4sB")
ID_LEN = _ID.size + 2  # 19
DEVICE_TYPES = {1: "usb", 2: "wifi"}
MICROCONTROLLERS = {1: "X32", 2: "X128"}


def crc(data: bytes | bytearray | memoryview) -> int:
    """Sum mod 256 of every byte before the CRC (``$`` included)."""
    if len(data) <= 256:  # every frame's: zlib's C loop sums them (see _adler32)
        return (_adler32(data) - 1) & 0xFF
    return sum(data) & 0xFF


#: Adler-32's first half is 1 + the sum of the bytes mod 65521, which for at most 256 bytes
#: (1 + 256 x 255 < 65521) is 1 + their plain sum: a byte sum in C, without a Python loop
_adler32 = zlib.adler32


def encode_message(cmd: int, payload: bytes = b"") -> bytes:
    """``$ CMD LEN payload CRC #`` with LEN = len(payload) + 2 and the rule's CRC."""
    if not 0 <= cmd <= 255 or len(payload) > 253:
        raise ValueError(f"bad VHand message: cmd {cmd!r}, {len(payload)} payload bytes")
    head = bytes((SOF, cmd, len(payload) + 2)) + payload
    return head + bytes((crc(head), EOF))


def encode_start(mode: int) -> bytes:
    """Start sampling in ``mode`` (any value other than 0..5 is sent as 0, as BioKom does)."""
    return encode_message(CMD_START_SAMPLING, bytes((mode if mode in MODE_BODY else 0,)))


def encode_stop() -> bytes:
    return encode_message(CMD_STOP_SAMPLING)


def encode_get_id() -> bytes:
    return encode_message(CMD_GET_ID)


def encode_sampling(
    mode: int,
    glove_id: int,
    clock: int,
    fingers: Sequence[int] = (0, 0, 0, 0, 0),
    quaternion: Sequence[int] = (32768, 0, 0, 0),
    imu: Sequence[int] = (0,) * 9,
    status: int = 0x0520,
) -> bytes:
    """One sampling frame (glove -> host). Integers as on the wire (quaternion x 32768)."""
    quat, has_imu, has_fingers = MODE_BODY[mode]
    values: list[int] = [mode, glove_id & 0xFFFF, clock & 0xFFFFFFFF]
    if quat:
        values += list(quaternion)
    if has_imu:
        values += list(imu)
    if has_fingers:
        values += list(fingers)
    values.append(status)
    return encode_message(CMD_START_SAMPLING, PAYLOAD[mode].pack(*values))


def decode_sampling(frame: bytes | bytearray | memoryview) -> dict[str, Any]:
    """Fields of a checked sampling frame: mode, glove_id, clock, status, fingers?, quaternion?,
    imu?. ``frame`` is the whole frame, ``$`` .. ``#``."""
    mode = frame[3]
    values = PAYLOAD[mode].unpack_from(frame, 3)
    quat, imu, fingers = MODE_BODY[mode]
    out: dict[str, Any] = {"mode": mode, "glove_id": values[1], "clock": values[2]}
    i = 3
    if quat:
        out["quaternion"] = tuple(v / QUATERNION_SCALE for v in values[i : i + 4])
        i += 4
    if imu:
        v = values[i : i + 9]
        out["imu"] = {"gyro": v[0:3], "mag": v[3:6], "accel": v[6:9]}
        i += 9
    if fingers:
        out["fingers"] = values[i : i + 5]
        i += 5
    out["status"] = values[i]
    return out


def encode_id_reply(
    device_type: int = 1,
    microcontroller: int = 2,
    glove_id: int = 1,
    ip: Sequence[int] = (0, 0, 0, 0),
    netmask: Sequence[int] = (0, 0, 0, 0),
    gateway: Sequence[int] = (0, 0, 0, 0),
    dhcp: bool = False,
    extra: bytes = b"",
) -> bytes:
    """The GET_ID reply (documented 22 bytes; ``extra`` appends undocumented payload bytes)."""
    payload = _ID.pack(
        device_type,
        microcontroller,
        glove_id,
        bytes(ip),
        bytes(netmask),
        bytes(gateway),
        1 if dhcp else 0,
    )
    return encode_message(CMD_GET_ID, payload + extra)


def decode_id_reply(frame: bytes | bytearray | memoryview) -> dict[str, Any]:
    """Fields of a checked GET_ID reply (LEN >= 19; bytes past the documented ones -> id_extra)."""
    dtype, micro, gid, ip, mask, gw, dhcp = _ID.unpack_from(frame, 3)
    extra = bytes(frame[3 + _ID.size : len(frame) - 2])
    return {
        "device_type": DEVICE_TYPES.get(dtype, f"unknown({dtype})"),
        "microcontroller": MICROCONTROLLERS.get(micro, f"unknown({micro})"),
        "glove_id": gid,
        "ip": ".".join(str(b) for b in ip),
        "netmask": ".".join(str(b) for b in mask),
        "gateway": ".".join(str(b) for b in gw),
        "dhcp": dhcp == 1,
        "id_extra": extra.hex(),
    }


class VHandLexer(Lexer):
    """Splits the glove's byte stream into checked frames (rescans after every bad candidate).

    ``pop()`` returns the next sampling frame with fingers as Glove fields; GET_ID replies are
    kept in ``self.id_replies`` (decoded dicts); finger-less frames in ``self.last_sample``.
    """

    empty_pops_nothing: ClassVar[bool] = True  # pop() of an empty buffer: None, nothing counted

    def __init__(self, counters: Any = None) -> None:
        super().__init__(counters)
        # the general path counts garbage (0 bytes too) on its every turn; the frame path
        # never does, so the counter is there from the start, as it always was after a pop
        self.counters["skipped_garbage_bytes"] += 0
        self.id_replies: list[dict[str, Any]] = []
        self.last_sample: dict[str, Any] | None = None

    def _check_at(self, i: int) -> tuple[int, str]:
        """Candidate frame at ``buf[i]`` (a ``$``): (length, "") when complete and valid,
        (0, "") when more bytes are needed, (-1, why) when it is not a frame."""
        buf = self.buf
        n = len(buf) - i
        if n < 3:
            return 0, ""
        cmd, ln = buf[i + 1], buf[i + 2]
        if cmd == CMD_START_SAMPLING:
            if n < 4:
                return 0, ""
            if MODE_LEN.get(buf[i + 3]) != ln:
                return -1, "skipped_bad_header"
        elif cmd == CMD_GET_ID:
            if ln < ID_LEN:
                return -1, "skipped_bad_header"
        else:
            return -1, "skipped_bad_header"
        total = ln + 3
        if n < total:
            return 0, ""
        if buf[i + total - 1] != EOF:
            return -1, "skipped_bad_trailer"
        if crc(memoryview(buf)[i : i + total - 2]) != buf[i + total - 2]:
            return -1, "skipped_bad_checksum"
        return total, ""

    def _valid_frame_after_head(self) -> int:
        """Offset of a later ``$`` where a complete valid frame already sits, or -1.

        Used while the candidate at buf[0] is still incomplete: a frame cut short and followed
        by a whole one would otherwise hold that one back until enough bytes arrive to reject
        the cut one (and at the end of a stream, forever). A real frame whose payload held a
        complete valid frame (CMD, LEN, mode, '#' and CRC all right) is vanishingly unlikely.
        """
        buf = self.buf
        j = buf.find(SOF, 1)
        while j >= 0:
            if self._check_at(j)[0] > 0:
                return j
            j = buf.find(SOF, j + 1)
        return -1

    def pop_message(self) -> tuple[int, bytes] | None:
        """The next checked message of any kind, as (cmd, frame bytes), or None."""
        buf = self.buf
        while True:
            i = buf.find(SOF)
            if i < 0:
                self.counters["skipped_garbage_bytes"] += len(buf)
                buf.clear()
                return None
            if i:
                self.counters["skipped_garbage_bytes"] += i
                del buf[:i]
            total, why = self._check_at(0)
            if total == 0:
                j = self._valid_frame_after_head()
                if j < 0:
                    return None  # wait for more bytes
                self.counters["skipped_truncated"] += 1
                self.counters["skipped_garbage_bytes"] += j
                del buf[:j]
                continue
            if total < 0:
                self.counters[why] += 1
                self.counters["skipped_garbage_bytes"] += 1
                del buf[:1]  # rescan from the next byte: a stray '$' costs nothing
                continue
            frame = bytes(buf[:total])
            del buf[:total]
            return frame[1], frame

    def pop(self) -> dict[str, Any] | None:
        # The frame path: a whole, valid sampling frame with fingers at the head of the buffer
        # (what a streaming glove's every read brings) is checked and decoded in one step, with
        # the checks pop_message and _check_at would make, and the fields decode_sampling
        # would give; anything else (garbage, a cut or bad frame, GET_ID replies, finger-less
        # modes) takes the general path below, which counts and resyncs.
        buf = self.buf
        if not buf:
            return None
        if len(buf) > 3 and buf[0] == SOF and buf[1] == CMD_START_SAMPLING:
            layout = SAMPLE_LAYOUT.get(buf[3])
            if layout is not None:
                total, ln, unpack, q, m, f, st = layout
                if (
                    len(buf) >= total
                    and buf[2] == ln
                    and buf[total - 1] == EOF
                    and (_adler32(buf[: total - 2]) - 1) & 0xFF == buf[total - 2]  # crc()
                ):
                    v = unpack(buf, 3)
                    del buf[:total]
                    extras: dict[str, Any] = {"mode": v[0], "glove_id": v[1], "status": v[st]}
                    if q >= 0:
                        extras["quaternion"] = (
                            v[q] / QUATERNION_SCALE,
                            v[q + 1] / QUATERNION_SCALE,
                            v[q + 2] / QUATERNION_SCALE,
                            v[q + 3] / QUATERNION_SCALE,
                        )
                    if m >= 0:
                        extras["imu"] = {
                            "gyro": v[m : m + 3],
                            "mag": v[m + 3 : m + 6],
                            "accel": v[m + 6 : m + 9],
                        }
                    return {
                        "raw": (
                            float(v[f]),
                            float(v[f + 1]),
                            float(v[f + 2]),
                            float(v[f + 3]),
                            float(v[f + 4]),
                        ),
                        "device_seq": v[2],
                        "extras": extras,
                    }
        return self._pop_general()

    def _pop_general(self) -> dict[str, Any] | None:
        while True:
            msg = self.pop_message()
            if msg is None:
                return None
            cmd, frame = msg
            if cmd == CMD_GET_ID:
                self.id_replies.append(decode_id_reply(frame))
                self.counters["skipped_info"] += 1
                continue
            fields = decode_sampling(frame)
            if "fingers" not in fields:
                self.last_sample = fields
                self.counters["skipped_no_fingers"] += 1
                continue
            extras: dict[str, Any] = {
                "mode": fields["mode"],
                "glove_id": fields["glove_id"],
                "status": fields["status"],
            }
            if "quaternion" in fields:
                extras["quaternion"] = fields["quaternion"]
            if "imu" in fields:
                extras["imu"] = fields["imu"]
            f = fields["fingers"]
            return {
                "raw": (float(f[0]), float(f[1]), float(f[2]), float(f[3]), float(f[4])),
                "device_seq": fields["clock"],
                "extras": extras,
            }


def query_id(
    transport: SerialTransport, lexer: VHandLexer, timeout_s: float = 3.0
) -> dict[str, Any] | None:
    """Stop a running stream (drain), then GET_ID until a reply or ``timeout_s``.

    Sampling frames that arrive meanwhile stay decoded-and-dropped in the lexer. Returns the
    decoded reply or None.
    """
    early = transport.read(time.monotonic_ns() + 20_000_000)
    if early:
        transport.write(encode_stop())
        transport.drain(quiet_s=0.01, max_s=min(3.0, timeout_s))
    lexer.buf.clear()
    lexer.id_replies.clear()
    end = time.monotonic_ns() + int(timeout_s * 1e9)
    next_ask = 0
    while True:
        now = time.monotonic_ns()
        if now >= end:
            return None
        if now >= next_ask:
            transport.write(encode_get_id())
            next_ask = now + 1_000_000_000
        data = transport.read(min(end, next_ask))
        if data:
            lexer.feed(data)
            while (msg := lexer.pop_message()) is not None:
                if msg[0] == CMD_GET_ID:
                    return decode_id_reply(msg[1])


class VHandGlove(StreamGlove):
    """Driver for the DG5 VHand 3.0. ``VHandGlove(port, mode=1, hand="unknown", ...)``.

    ``port``: device path / pyserial URL, or an open SerialTransport. ``mode``: 1, 3 or 5
    (the modes with fingers). ``hand``: the VHand reports no hand side; pass it from config.
    """

    spec = VHAND_SPEC
    open_dtr: ClassVar[bool | None] = None  # BioKom does no DTR/RTS handling

    def __init__(
        self,
        port: str | SerialTransport,
        *,
        mode: int = 1,
        hand: str = "unknown",
        probe_timeout_s: float = 3.0,
        stall_timeout_s: float | None = None,
        baudrate: int | None = None,
        exclusive: bool = True,
    ) -> None:
        if mode not in FINGER_MODES:
            raise ValueError(
                f"VHand mode must be 1, 3 or 5 (the modes that send fingers), got {mode!r}"
            )
        if hand not in ("left", "right", "unknown"):
            raise ValueError(f"hand must be left, right or unknown, got {hand!r}")
        self.mode = mode
        self.hand = hand
        self.probe_timeout_s = probe_timeout_s
        super().__init__(
            port, baudrate=baudrate, stall_timeout_s=stall_timeout_s, exclusive=exclusive
        )

    def _make_lexer(self) -> VHandLexer:
        return VHandLexer(self.counters)

    @property
    def vlexer(self) -> VHandLexer:
        assert isinstance(self.lexer, VHandLexer)
        return self.lexer

    def _handshake(self) -> GloveInfo:
        reply = query_id(self.transport, self.vlexer, self.probe_timeout_s)
        self.transport.write(encode_start(self.mode))
        details: dict[str, Any] = {"mode": self.mode, "url": self.url}
        if reply is None:
            # tolerate a glove that does not answer GET_ID, if it streams after start
            deadline = time.monotonic_ns() + int(min(self.probe_timeout_s, 1.0) * 1e9)
            first = self._read_frame(deadline)
            if first is None:
                raise ProbeFailed(
                    f"{self.url}: no VHand answered GET_ID within {self.probe_timeout_s:g} s "
                    "and nothing streamed after start (wrong port or protocol, or glove off?)"
                )
            self._requeue = first  # handed out by the first read()
            serial = self.url
            details["id_reply"] = False
        else:
            details.update(reply, id_reply=True)
            serial = vhand_serial(reply["glove_id"])
            self._glove_id = reply["glove_id"]
        return VHAND_SPEC.info(serial=serial, hand=self.hand, details=details)

    _requeue: dict[str, Any] | None = None
    #: the glove id frames must carry: the GET_ID reply's, else the first frame's
    _glove_id: int | None = None

    def _read_frame(self, deadline_ns: int) -> dict[str, Any] | None:
        if self._requeue is not None:
            requeued, self._requeue = self._requeue, None
            return requeued
        while True:
            fields = StreamGlove._read_frame(self, deadline_ns)
            if fields is None:
                return None
            gid = fields["extras"]["glove_id"]
            if self._glove_id is None:
                self._glove_id = gid
            if gid == self._glove_id:
                return fields
            # a checked frame of another glove (two gloves' bytes mixed, noise that passed the
            # 8-bit CRC): never this glove's pose
            self.counters["skipped_other_glove"] += 1

    def close(self) -> None:
        if not self.transport.closed:
            with contextlib.suppress(GloveLost):
                self.transport.write(encode_stop())
        super().close()


def vhand_serial(glove_id: int) -> str:
    """The glove's serial from its GET_ID id: 4 hex digits (``0001``), so the daemon's glove id
    reads ``dg5-vhand-0001-right``: the same for the same glove, whichever port it is on."""
    return f"{glove_id & 0xFFFF:04x}"


def probe_dg5_vhand(transport: SerialTransport, timeout_s: float = 1.5) -> GloveInfo | None:
    """Active identification for the detector: stop + drain if streaming, then GET_ID.

    Leaves the glove stopped. Returns None when nothing answered like a VHand.
    """
    reply = query_id(transport, VHandLexer(), timeout_s)
    if reply is None:
        return None
    return VHAND_SPEC.info(serial=vhand_serial(reply["glove_id"]), details=reply)


def sniff_dg5_vhand(data: bytes) -> GloveInfo | None:
    """Passive: two checked sampling frames in ``data`` (a VHand already streaming)."""
    lexer = VHandLexer()
    lexer.feed(data)
    found: list[int] = []
    while (msg := lexer.pop_message()) is not None:
        cmd, frame = msg
        if cmd == CMD_START_SAMPLING:
            found.append(decode_sampling(frame)["glove_id"])
    if len(found) < 2:
        return None
    return VHAND_SPEC.info(
        serial=vhand_serial(found[-1]),
        details={"mode": None, "sniffed_frames": len(found)},
    )


# --- the fake glove --------------------------------------------------------------------------


class VHandFake(FakeProtocol):
    """A VHand 3.0 for :class:`~gloved.drivers.fake.FakeGlove`.

    Answers GET_ID (``id_extra`` bytes appended to test reply-length tolerance), start (any mode
    0-5; other values stop, like 0) and stop, accepting any command CRC (the real glove probably
    ignores them: see module doc). Streams only after start, in the mode asked for. Frames carry
    the fake's counter in the clock field. ``bad_checksum`` alternates two wrong CRCs: off by
    one, and the sum of ``$ CMD LEN`` only (BioKom's start-command variant).
    """

    spec = VHAND_SPEC
    streams_on_open: ClassVar[bool] = False
    device_seq_modulo: ClassVar[int | None] = 2**32
    garbage_alphabet: ClassVar[bytes] = bytes(b for b in range(256) if b != SOF)

    def __init__(
        self,
        *,
        hand: str = "left",
        glove_id: int = 1,
        device_type: int = 1,
        microcontroller: int = 2,
        id_extra: bytes = b"",
        mode: int = 1,
    ) -> None:
        super().__init__(hand=hand)
        self.glove_id = glove_id
        self.device_type = device_type
        self.microcontroller = microcontroller
        self.id_extra = id_extra
        self.mode = mode
        self._host = bytearray()
        self._bad_variant = 0
        self.commands_seen: list[bytes] = []

    def reset(self) -> None:
        super().reset()
        self._host.clear()

    def encode_frame(self, raw: Sequence[float], seq: int) -> bytes:
        fingers = [min(65535, max(0, round(v))) for v in raw]
        self.last_encoded = tuple(float(v) for v in fingers)
        a = seq * 0.002  # a slow turn about z, so the quaternion changes and stays unit
        quat = (round(math.cos(a) * 32768), 0, 0, round(math.sin(a) * 32768))
        imu = (seq % 200 - 100, -3, 5, 120, -80, 300, 40, -25, -16500)
        return encode_sampling(self.mode, self.glove_id, seq, fingers, quat, imu, 0x0520)

    def on_host_bytes(self, data: bytes) -> list[bytes]:
        self._host += data
        replies: list[bytes] = []
        buf = self._host
        while True:
            i = buf.find(SOF)
            if i < 0:
                buf.clear()
                break
            del buf[:i]
            if len(buf) < 3:
                break
            total = buf[2] + 3
            if buf[2] < 2:
                del buf[:1]
                continue
            if len(buf) < total:
                break
            if buf[total - 1] != EOF:
                del buf[:1]
                continue
            msg = bytes(buf[:total])
            del buf[:total]
            self.commands_seen.append(msg)  # any CRC accepted
            cmd = msg[1]
            if cmd == CMD_START_SAMPLING and len(msg) >= 6:
                mode = msg[3]
                if mode in MODE_BODY and mode != 0:
                    self.mode = mode
                    self.streaming = True
                else:
                    self.streaming = False
            elif cmd == CMD_STOP_SAMPLING:
                self.streaming = False
            elif cmd == CMD_GET_ID:
                replies.append(
                    encode_id_reply(
                        self.device_type,
                        self.microcontroller,
                        self.glove_id,
                        extra=self.id_extra,
                    )
                )
        return replies

    def impostor(self, frame: bytes, rng: random.Random) -> bytes:
        """A checked sampling frame of another glove (another glove id), random fingers."""
        fingers = [rng.randrange(1001) for _ in range(5)]
        return encode_sampling(
            self.mode,
            self.glove_id ^ 0xA5A5,
            rng.randrange(2**32),
            fingers,
            (32768, 0, 0, 0),
            (0,) * 9,
            0x0520,
        )

    def corrupt(self, frame: bytes, kind: str, rng: random.Random) -> bytes:
        if kind == "bad_checksum":
            good = frame[-2]
            self._bad_variant ^= 1
            bad = (sum(frame[:3]) & 0xFF) if self._bad_variant else (good + 1) & 0xFF
            if bad == good:
                bad = (good + 1) & 0xFF
            return frame[:-2] + bytes((bad, EOF))
        return super().corrupt(frame, kind, rng)
