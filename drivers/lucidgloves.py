"""LucidGloves / OpenGloves over USB serial or Bluetooth SPP (115200 8N1): ASCII lines.

Facts from LucidVR/lucidgloves ``firmware/lucidgloves-firmware/`` (snapshot 76472c7):
``src/Encoding/ AlphaEncoding.cpp`` L3-39, ``src/Encoding/LegacyEncoding.cpp`` L3-9,
``src/Main.cpp`` L131-154, ``Config.h``, ``AdvancedConfig.h``; and LucidVR/opengloves-driver
(snapshot a462ff6): ``server/src/communication/encoding/alpha_encoding_service.cpp`` L17-314,
``hardware_communication_manager.cpp`` L32-56.

Two line formats, sniffed per line:

- **alpha**: ``A<thumb>B<index>C<middle>D<ring>E<little>F<joyX>G<joyY>P<trigger>`` then button
  letters (present only while pressed, no value): ``H`` joystick click, ``I`` trigger, ``J`` A,
  ``K`` B, ``L`` grab, ``M`` pinch, ``N`` menu, ``O`` calibrate; then optionally splay
  ``(AB)..(EB)``; ``\\n``. Also understood (the OpenGloves driver knows them, the lucidgloves
  firmware never sends them): per-joint ``(XAY)`` with finger X in A-E and joint Y in A-D (joint
  0-3; it overrides the finger's curl for that joint), and info keys ``(ZV)`` firmware version,
  ``(ZG)`` device type, ``(ZH)`` hand (values kept raw in ``info_keys``; their meaning is not
  documented, so the hand is not derived from them). A key is one letter A-Z or a ``(..)`` run,
  its value the digits right after it (no sign, no point); unknown keys are skipped.
- **legacy** (``ENCODE_LEGACY``): 13 integers joined by ``&``: thumb, index, middle, ring,
  little, joyX, joyY, joy click, trigger button, A, B, grab, pinch (buttons 0/1).

Decoded into :class:`~gloved.drivers.base.Frame`: ``raw`` = the 5 curls A..E in firmware units
(0..MAX; MAX/2 while uncalibrated; for a finger sent only as joint keys, the mean of its joints),
``device_seq`` None (lines carry no counter), ``extras``: ``format`` ("alpha"/"legacy"),
``joystick`` (x, y), ``trigger`` (P, alpha only), ``buttons`` (dict name -> bool: joy_click,
trigger, a, b, grab, pinch, menu, calibrate), ``splay`` (5 values, when sent), ``joints``
({finger index: {joint index: value}}, when sent), ``max_value``.

MAX (the firmware's ``ANALOG_MAX``) is 1023 on AVR boards and 4095 on ESP32, and the line does not
say which. ``max_value=1023`` or ``4095`` fixes it; ``None`` (default) guesses, and no single
line can change the guess: the first accepted line decides from a blank joystick (F = G = MAX/2
with ``JOYSTICK_BLANK``, the default build): 511/512 -> 1023, 2047/2048 -> 4095; else 1023. The
guess is revised to 4095 only after :data:`REVISE_AFTER` consecutive accepted lines each carry
a curl, joystick or splay value above 1024 (P may reach MAX + 1), as a bent hand on a 12-bit
board does for as long as it is bent; a lost byte, an extra digit or a rejected line is one
line, and a line with every value at or below 1024 restarts the count. Until then a line whose
finger reads above the full scale is refused (``skipped_out_of_range``): the firmware never
sends one, so it is corrupt, never published. The guess only ever goes up;
``counters["max_value_revised"]`` counts changes (in the daemon's latency ``counters``),
``GloveInfo.details["max_value_reason"]`` and :attr:`LucidLexer.max_reason` say why.
The driver reports the current value as :attr:`LucidGlove.full_scale` (every frame's
``extras["max_value"]`` carries it too).

Host side: after EVERY line received the driver writes ``\\n`` (or one queued force-feedback
line ``A%dB%dC%dD%dE%d\\n``, 0-1000, see :meth:`LucidGlove.set_force_feedback`), because the
firmware with force feedback (on by default) waits up to 1 s for a reply line after each line it
sends; when no line came for 0.4 s it writes one ``\n`` anyway (``counters["nudges"]``), so
a firmware waiting for a reply that got lost resumes within about 0.4 s instead of 1 s.
Opening asserts DTR, which resets Arduino-style boards: the handshake writes one ``\n``
(releasing a firmware that is waiting for the reply to a line the open flushed), waits out the
reset (answering each line meanwhile) and drops the first, partial line.

No checksum: a line is rejected (counted) when the parser would reject it — a byte that is
neither key nor digit, a line with no finger value, a legacy line without exactly 13 integers.
Resync: lines split at ``\\n``; when a line holds a second ``A`` key (a line cut short and glued
to the next one), or junk before an ``A``, parsing restarts at that ``A``, so a truncated line
costs only itself. Garbage that happens to parse as a valid line cannot be told apart from one.
Skips: ``skipped_bad_line``, ``skipped_truncated``, ``skipped_info``, ``skipped_garbage_bytes``,
``skipped_overlong``, ``skipped_out_of_range`` (a finger above the full scale).
"""

from __future__ import annotations

import collections
import random
import re
import time
from collections.abc import Sequence
from typing import Any, ClassVar

from .base import GloveInfo, Lexer, ProtocolSpec, StreamGlove
from .errors import ProbeFailed
from .fake import FakeProtocol
from .transport import SerialTransport, wait_arduino_reset

LUCIDGLOVES_SPEC = ProtocolSpec(
    name="lucidgloves",
    glove_type="lucidgloves",
    title="LucidGloves",
    module=__name__,
    driver="LucidGlove",
    fake="LucidFake",
    sniffer="sniff_lucidgloves",
    baudrates=(115200,),
    aliases=("lucid", "lucidglove"),
    raw_min=0.0,
    raw_max=1023.0,  # ANALOG_MAX until a line shows more (the driver's full_scale follows it)
    counts=True,
    nominal_rate_hz=None,  # no fixed rate: one line per firmware loop
)
FINGER_KEYS = "ABCDE"
#: alpha button letters in firmware order (AlphaEncoding.cpp)
BUTTON_KEYS: dict[str, str] = {
    "H": "joy_click",
    "I": "trigger",
    "J": "a",
    "K": "b",
    "L": "grab",
    "M": "pinch",
    "N": "menu",
    "O": "calibrate",
}
SPLAY_KEYS = tuple(f"{f}B" for f in FINGER_KEYS)  # (AB)..(EB)
JOINT_KEYS = {f"{f}A{j}": (i, k) for i, f in enumerate(FINGER_KEYS) for k, j in enumerate("ABCD")}
INFO_KEYS = ("ZV", "ZG", "ZH")
KNOWN_KEYS = frozenset(
    [*FINGER_KEYS, "F", "G", "P", *BUTTON_KEYS, *SPLAY_KEYS, *JOINT_KEYS, *INFO_KEYS]
)
#: legacy fields in order (LegacyEncoding.cpp)
LEGACY_FIELDS = (
    "thumb",
    "index",
    "middle",
    "ring",
    "little",
    "joy_x",
    "joy_y",
    "joy_click",
    "trigger",
    "a",
    "b",
    "grab",
    "pinch",
)
LEGACY_BUTTONS = ("joy_click", "trigger", "a", "b", "grab", "pinch")
MAX_LINE = 512
_DIGITS = frozenset(b"0123456789")


class LineRejected(ValueError):
    """A line the parser rejects; ``kind`` names the counter."""

    def __init__(self, kind: str, why: str) -> None:
        super().__init__(why)
        self.kind = kind


_LINE_RE = re.compile(rb"(?:(?:\([A-Z]{1,4}\)|[A-Z])[0-9]*)+")
_PAREN_KEY_RE = re.compile(rb"\(([A-Z]{1,4})\)")
_TOKEN_RE = re.compile(rb"\(([A-Z]{1,4})\)([0-9]*)|([A-Z])([0-9]*)")


#: the line every alpha firmware sends, in its order (AlphaEncoding.cpp): the 8 values, the
#: pressed buttons H..O, then either no splay or all five; the frame path decodes it with this
#: one match (:meth:`LucidLexer._decode_plain_alpha`), anything else goes through parse_alpha
_PLAIN_ALPHA = re.compile(
    rb"A([0-9]+)B([0-9]+)C([0-9]+)D([0-9]+)E([0-9]+)F([0-9]+)G([0-9]+)P([0-9]+)"
    rb"(H?)(I?)(J?)(K?)(L?)(M?)(N?)(O?)"
    rb"(?:\(AB\)([0-9]+)\(BB\)([0-9]+)\(CB\)([0-9]+)\(DB\)([0-9]+)\(EB\)([0-9]+))?"
).fullmatch
assert "".join(BUTTON_KEYS) == "HIJKLMNO"  # _PLAIN_ALPHA's groups 8-15, in this order


def parse_alpha(line: bytes) -> dict[str, int | None]:
    """Keys -> values (None for a key without digits) of one alpha line (no ``\\n``).

    Restarts at a repeated ``A`` or at an ``A`` after junk (see module doc). Raises
    LineRejected for junk with no ``A`` after it.
    """
    if _LINE_RE.fullmatch(line):
        # fast path (the usual, clean line): one regex pass
        out: dict[str, int | None] = {}
        for paren, pval, letter, lval in _TOKEN_RE.findall(line):
            if paren:
                out[paren.decode()] = int(pval) if pval else None
            else:
                key = letter.decode()
                if key == "A" and "A" in out:
                    return _parse_alpha_slow(line)  # a glued line: restart handling
                out[key] = int(lval) if lval else None
        return out
    return _parse_alpha_slow(line)


def _parse_alpha_slow(line: bytes) -> dict[str, int | None]:
    fields: dict[str, int | None] = {}
    i, n = 0, len(line)
    restarts = 0
    while i < n:
        c = line[i]
        paren = _PAREN_KEY_RE.match(line, i) if c == 0x28 else None  # '('
        if paren is not None:
            key = paren.group(1).decode()
            i = paren.end()
        elif 0x41 <= c <= 0x5A:  # 'A'..'Z'
            key = chr(c)
            i += 1
            if key == "A" and "A" in fields:
                fields = {}  # a cut line glued to the next: start over at this A
                restarts += 1
        else:
            # junk, or a '(' key cut short ("(AA" glued to "A512B..."): restart at the next A
            k = line.find(b"A", i + 1)
            if k < 0:
                raise LineRejected("skipped_bad_line", f"byte {c:#04x} is neither key nor digit")
            fields, i = {}, k
            restarts += 1
            continue
        j = i
        while j < n and line[j] in _DIGITS:
            j += 1
        fields[key] = int(line[i:j]) if j > i else None
        i = j
    if restarts:
        fields["__restarts__"] = restarts
    return fields


def parse_legacy(line: bytes) -> list[int]:
    parts = line.split(b"&")
    if len(parts) != len(LEGACY_FIELDS) or not all(p.isdigit() for p in parts):
        raise LineRejected(
            "skipped_bad_line", f"legacy line needs {len(LEGACY_FIELDS)} &-separated integers"
        )
    return [int(p) for p in parts]


def encode_alpha(
    curls: Sequence[int],
    joystick: Sequence[int],
    trigger: int,
    buttons: Sequence[str] = (),
    splay: Sequence[int] | None = None,
    joints: Sequence[Sequence[int]] | None = None,
) -> bytes:
    """One alpha line as the firmware writes it (``joints``: 5 x 4 values, driver-only keys)."""
    a, b, c, d, e = curls
    out = f"A{a}B{b}C{c}D{d}E{e}F{joystick[0]}G{joystick[1]}P{trigger}"
    pressed = set(buttons)
    out += "".join(k for k, name in BUTTON_KEYS.items() if name in pressed)
    if splay is not None:
        out += "".join(f"({k}){v}" for k, v in zip(SPLAY_KEYS, splay, strict=True))
    if joints is not None:
        for fi, vals in enumerate(joints):
            out += "".join(f"({FINGER_KEYS[fi]}A{'ABCD'[k]}){v}" for k, v in enumerate(vals))
    return (out + "\n").encode("ascii")


def encode_legacy(curls: Sequence[int], joystick: Sequence[int], buttons: Sequence[str]) -> bytes:
    pressed = set(buttons)
    vals = [*curls, *joystick, *(1 if b in pressed else 0 for b in LEGACY_BUTTONS)]
    return ("&".join(str(v) for v in vals) + "\n").encode("ascii")


#: consecutive accepted lines with a value above 1024 before the guess becomes 4095
REVISE_AFTER = 50


def above_10_bit(values: dict[str, int | None]) -> int | None:
    """The largest curl, joystick or splay value above 1024 in one line (P excluded: it may
    reach MAX + 1), or None."""
    big = [v for k, v in values.items() if v is not None and k != "P" and v > 1024]
    return max(big) if big else None


def guess_max_value(values: dict[str, int | None], current: int | None) -> tuple[int, str]:
    """(max_value, reason) of a connection's first accepted line; keeps ``current`` when there
    is one (revisions are :class:`LucidLexer`'s, over many lines)."""
    if current is not None:
        return current, "kept"
    joy = (values.get("F"), values.get("G"))
    if joy[0] in (511, 512) and joy[1] in (511, 512):
        return 1023, "blank joystick at 511/512 (AVR, ANALOG_MAX 1023)"
    if joy[0] in (2047, 2048) and joy[1] in (2047, 2048):
        return 4095, "blank joystick at 2047/2048 (ESP32, ANALOG_MAX 4095)"
    return 1023, (
        f"no blank joystick (assumed AVR; raised to 4095 after {REVISE_AFTER} "
        "lines in a row with a value above 1024)"
    )


class LucidLexer(Lexer):
    """Splits the stream at ``\\n`` and decodes each line (alpha or legacy)."""

    empty_pops_nothing: ClassVar[bool] = True  # pop() of an empty buffer: None, nothing counted

    def __init__(self, counters: Any = None, max_value: int | None = None) -> None:
        super().__init__(counters)
        if max_value not in (None, 1023, 4095) and not (
            isinstance(max_value, int) and max_value > 0
        ):
            raise ValueError(f"max_value must be 1023, 4095, a positive int or None: {max_value}")
        self.fixed_max = max_value is not None
        self.max_value: int | None = max_value
        self.max_reason = "configured" if max_value is not None else ""
        self.lines = 0  # complete lines received (each one gets a host reply)
        self.info_keys: dict[str, int | None] = {}
        self._last_joints: dict[int, dict[int, int]] = {}
        self._big_run = 0  # consecutive accepted lines with a value above 1024

    def pop(self) -> dict[str, Any] | None:
        buf = self.buf
        while True:
            i = buf.find(b"\n")
            if i < 0:
                if len(buf) > MAX_LINE:
                    self.counters["skipped_overlong"] += 1
                    self.counters["skipped_garbage_bytes"] += len(buf)
                    buf.clear()
                return None
            line = bytes(buf[:i]).rstrip(b"\r")
            del buf[: i + 1]
            self.lines += 1
            if not line:
                continue
            try:
                fields = self.decode_line(line)
            except LineRejected as err:
                self.counters[err.kind] += 1
                self.counters["skipped_garbage_bytes"] += i + 1
                continue
            if fields is not None:
                return fields

    def decode_line(self, line: bytes) -> dict[str, Any] | None:
        """Fields of one line; None for an info-only line; LineRejected when invalid, or when a
        finger reads above the glove's full scale (the firmware clamps every value to MAX, so
        such a line is a corrupted one, e.g. a digit changed in transit; it still counts
        towards a revision of the full scale, see the module doc)."""
        fields = self._decode_plain_alpha(line)
        if fields is None:
            fields = self._decode_line(line)
        if fields is not None and self.max_value is not None:
            top = max(fields["raw"])
            if top > self.max_value:
                raise LineRejected(
                    "skipped_out_of_range",
                    f"a finger reads {top:g}, above the glove's full scale {self.max_value}",
                )
        return fields

    def _decode_line(self, line: bytes) -> dict[str, Any] | None:
        if b"&" in line:
            vals = parse_legacy(line)
            keyed: dict[str, int | None] = {"F": vals[5], "G": vals[6]}
            keyed.update(zip(FINGER_KEYS, vals[:5], strict=True))
            self._update_max(keyed)
            buttons = {name: vals[7 + k] != 0 for k, name in enumerate(LEGACY_BUTTONS)}
            return {
                "raw": tuple(float(v) for v in vals[:5]),
                "extras": {
                    "format": "legacy",
                    "joystick": (vals[5], vals[6]),
                    "buttons": buttons,
                    "max_value": self.max_value,
                },
            }
        values = parse_alpha(line)
        restarts = values.pop("__restarts__", 0)
        if restarts:
            self.counters["skipped_truncated"] += restarts
        if not any(k in KNOWN_KEYS for k in values):
            raise LineRejected("skipped_bad_line", "no known key")
        info = {k: v for k, v in values.items() if k in INFO_KEYS}
        if info:
            self.info_keys.update(info)
        joints: dict[int, dict[int, int]] = {}
        for k, v in values.items():
            if k in JOINT_KEYS and v is not None:
                fi, ji = JOINT_KEYS[k]
                joints.setdefault(fi, {})[ji] = v
        raw: list[float] = []
        for fi, key in enumerate(FINGER_KEYS):
            v = values.get(key)
            if v is not None:
                raw.append(float(v))
            elif fi in joints:
                raw.append(sum(joints[fi].values()) / len(joints[fi]))
            else:
                raw = []
                break
        if not raw:
            if info and not any(k in FINGER_KEYS for k in values):
                self.counters["skipped_info"] += 1
                return None
            raise LineRejected("skipped_bad_line", "a finger has neither curl nor joint value")
        self._update_max(values)
        buttons = {name: k in values for k, name in BUTTON_KEYS.items()}
        extras: dict[str, Any] = {
            "format": "alpha",
            "joystick": (values.get("F"), values.get("G")),
            "trigger": values.get("P"),
            "buttons": buttons,
            "max_value": self.max_value,
        }
        splay = [values.get(k) for k in SPLAY_KEYS]
        if any(v is not None for v in splay):
            extras["splay"] = tuple(splay)
        if joints:
            extras["joints"] = joints
        return {"raw": tuple(raw), "extras": extras}

    def _decode_plain_alpha(self, line: bytes) -> dict[str, Any] | None:
        """The frame path: the fields of a line as the alpha firmware writes it (see
        ``_PLAIN_ALPHA``) in one regex match, the same fields and full-scale bookkeeping as
        :meth:`_decode_line` gives it; None for any other line (then _decode_line decodes it)."""
        m = _PLAIN_ALPHA(line)
        if m is None:
            return None
        g = m.groups()
        a, b, c, d, e, jx, jy, trigger = (
            int(g[0]),
            int(g[1]),
            int(g[2]),
            int(g[3]),
            int(g[4]),
            int(g[5]),
            int(g[6]),
            int(g[7]),
        )
        splay = None
        top = max(a, b, c, d, e, jx, jy)  # above_10_bit's values: all but the trigger
        if g[16] is not None:
            splay = (int(g[16]), int(g[17]), int(g[18]), int(g[19]), int(g[20]))
            top = max(top, *splay)
        if not self.fixed_max:  # _update_max
            if self.max_value is None:
                self.max_value, self.max_reason = guess_max_value({"F": jx, "G": jy}, None)
            self._count_big(top if top > 1024 else None)
        extras: dict[str, Any] = {
            "format": "alpha",
            "joystick": (jx, jy),
            "trigger": trigger,
            "buttons": {
                "joy_click": bool(g[8]),
                "trigger": bool(g[9]),
                "a": bool(g[10]),
                "b": bool(g[11]),
                "grab": bool(g[12]),
                "pinch": bool(g[13]),
                "menu": bool(g[14]),
                "calibrate": bool(g[15]),
            },
            "max_value": self.max_value,
        }
        if splay is not None:
            extras["splay"] = splay
        return {"raw": (float(a), float(b), float(c), float(d), float(e)), "extras": extras}

    def _update_max(self, values: dict[str, int | None]) -> None:
        """After each accepted line: the first one sets the guess, a sustained run of lines
        above 10 bits revises it (never one line; see the module doc)."""
        if self.fixed_max:
            return
        if self.max_value is None:
            self.max_value, self.max_reason = guess_max_value(values, None)
        self._count_big(above_10_bit(values))

    def _count_big(self, big: int | None) -> None:
        """One accepted line's largest value above 1024 (None: none): the run that revises the
        full scale to 4095 (see :meth:`_update_max`)."""
        assert self.max_value is not None
        if big is None or self.max_value >= 4095:
            self._big_run = 0
            return
        self._big_run += 1
        if self._big_run >= REVISE_AFTER:
            self.counters["max_value_revised"] += 1
            self.max_value = 4095
            self.max_reason = (
                f"{REVISE_AFTER} lines in a row with values above 1024 (the "
                f"last {big}): a 12-bit board (ESP32, ANALOG_MAX 4095)"
            )
            self._big_run = 0


class LucidGlove(StreamGlove):
    """Driver for LucidGloves / OpenGloves firmware.

    ``LucidGlove(port, max_value=None, hand="unknown", serial="", host_reply=True,
    reset_settle_s=1.5, reset_timeout_s=3.0, ...)``: ``hand``/``serial`` come from config or
    the detector (Bluetooth name ``lucidgloves-left``, USB serial number), as the lines carry
    neither.
    """

    spec = LUCIDGLOVES_SPEC
    open_dtr: ClassVar[bool | None] = True  # as the OpenGloves driver opens it

    def __init__(
        self,
        port: str | SerialTransport,
        *,
        max_value: int | None = None,
        hand: str = "unknown",
        serial: str = "",
        host_reply: bool = True,
        reset_settle_s: float = 1.5,
        reset_timeout_s: float = 3.0,
        stall_timeout_s: float | None = None,
        baudrate: int | None = None,
        exclusive: bool = True,
    ) -> None:
        if hand not in ("left", "right", "unknown"):
            raise ValueError(f"hand must be left, right or unknown, got {hand!r}")
        self.max_value = max_value
        self.hand = hand
        self.serial = serial
        self.host_reply = host_reply
        self.reset_settle_s = reset_settle_s
        self.reset_timeout_s = reset_timeout_s
        self._replied = 0
        # the queued force-feedback line: one slot, written by any thread, taken by the reader
        # (deque append / popleft are atomic, so a line set while a reply is built is not lost)
        self._ff_line: collections.deque[bytes] = collections.deque(maxlen=1)
        super().__init__(
            port, baudrate=baudrate, stall_timeout_s=stall_timeout_s, exclusive=exclusive
        )

    def _make_lexer(self) -> LucidLexer:
        self._lx = LucidLexer(self.counters, self.max_value)
        return self._lx

    @property
    def llexer(self) -> LucidLexer:
        return self._lx

    @property
    def full_scale(self) -> float:
        """The board's ``ANALOG_MAX``: configured, or the lexer's current guess (it only ever
        rises, e.g. to 4095 when an ESP32's first large value arrives)."""
        return float(self._lx.max_value or LUCIDGLOVES_SPEC.raw_max)

    def set_force_feedback(self, values: Sequence[int]) -> None:
        """Queue ``A%dB%dC%dD%dE%d`` (thumb..little, 0-1000) as the next host reply line.

        All five are always sent: the current firmware drives a missing finger's servo to 0.
        Safe to call from another thread (the reader thread writes it).
        """
        vals = [int(v) for v in values]
        if len(vals) != 5 or not all(0 <= v <= 1000 for v in vals):
            raise ValueError(f"force feedback needs 5 values in 0..1000, got {values!r}")
        self._ff_line.append(
            "".join(f"{k}{v}" for k, v in zip(FINGER_KEYS, vals, strict=True)).encode()
        )

    def _reply(self) -> None:
        """Answer every line received since the last reply (one line each)."""
        lines = self._lx.lines
        if not self.host_reply:
            self._replied = lines
            return
        due = lines - self._replied
        if due <= 0:
            return
        ff = self._ff_line.popleft() if self._ff_line else None
        out = (ff + b"\n" if ff else b"\n") + b"\n" * (due - 1)
        self._replied = lines
        self.transport.write(out)

    _requeue: dict[str, Any] | None = None

    def _read_frame(self, deadline_ns: int) -> dict[str, Any] | None:
        if self._requeue is not None:  # the handshake's first line is the first frame
            first, self._requeue = self._requeue, None
            return first
        lx, monotonic_ns = self._lx, time.monotonic_ns
        while True:
            lines_before = lx.lines
            nudge_at = self._last_line_ns + self.nudge_ns
            now = monotonic_ns()
            wait_until = nudge_at if nudge_at > now + 1_000_000 else now + 1_000_000
            if wait_until > deadline_ns:
                wait_until = deadline_ns
            fields = StreamGlove._read_frame(self, wait_until)
            self._reply()
            now = monotonic_ns()
            if lx.lines != lines_before:
                self._last_line_ns = now
            if fields is not None or now >= deadline_ns:
                return fields
            if self.host_reply and now >= self._last_line_ns + self.nudge_ns:
                # a quiet force-feedback firmware may be waiting for a reply it never got
                # (lost, or sent before it listened): an empty line releases it
                self.transport.write(b"\n")
                self.counters["nudges"] += 1
                self._last_line_ns = now

    _last_line_ns = 0
    #: no line for this long -> write one "\n" (the firmware waits up to 1 s for a reply)
    nudge_ns = 400_000_000

    def _handshake(self) -> GloveInfo:
        replies = 0

        def on_newline() -> None:
            nonlocal replies
            replies += 1
            if self.host_reply:
                self.transport.write(b"\n")

        if self.host_reply:
            # a firmware that sent a line before we opened (flushed by the open) is waiting up
            # to 1 s for its reply: one empty line releases it (lines < 5 chars are ignored)
            self.transport.write(b"\n")
        rest = wait_arduino_reset(
            self.transport, self.reset_settle_s, self.reset_timeout_s, on_newline=on_newline
        )
        # lines in ``rest`` were answered already by on_newline
        self.lexer.feed(rest)
        first = self.lexer.pop()
        self._replied = self.llexer.lines
        if first is None:
            first = super()._read_frame(_deadline(self.reset_timeout_s))
            self._reply()
        if first is None:
            raise ProbeFailed(
                f"{self.url}: no valid LucidGloves line within {self.reset_timeout_s:g} s "
                f"after open ({replies} line ends seen; wrong port, baud rate or protocol?)"
            )
        self._requeue = first
        self._last_line_ns = time.monotonic_ns()
        lx = self.llexer
        return LUCIDGLOVES_SPEC.info(
            serial=self.serial or self.url,
            hand=self.hand,
            raw_max=self.full_scale,
            details={
                "format": first["extras"]["format"],
                "max_value": lx.max_value,
                "max_value_reason": lx.max_reason,
                "info_keys": dict(lx.info_keys),
                "url": self.url,
            },
        )


def _deadline(seconds: float) -> int:
    return time.monotonic_ns() + int(seconds * 1e9)


def sniff_lucidgloves(data: bytes) -> GloveInfo | None:
    """Passive recognition over the complete lines in ``data``: one clean alpha line carrying
    all of ``A``..``E`` (a strong signature, and force-feedback firmware that gets no reply
    sends only one line per second), or two valid legacy lines.

    The first line is not dropped here (recognition only, no values are used): a line cut at
    the front loses its ``A`` key, so it cannot pass as a clean alpha line.
    """
    lexer = LucidLexer()
    alpha = legacy = 0
    fmt = ""
    for line in data.split(b"\n")[:-1]:
        line = line.rstrip(b"\r")
        try:
            fields = lexer.decode_line(line)
        except LineRejected:
            continue
        if fields is None:
            continue
        fmt = fields["extras"]["format"]
        if fmt == "legacy":
            legacy += 1
            continue
        keys = parse_alpha(line)
        if "__restarts__" not in keys and all(keys.get(k) is not None for k in FINGER_KEYS):
            alpha += 1
    if alpha < 1 and legacy < 2:
        return None
    return LUCIDGLOVES_SPEC.info(
        raw_max=float(lexer.max_value or LUCIDGLOVES_SPEC.raw_max),
        details={
            "format": "alpha" if alpha else "legacy",
            "max_value": lexer.max_value,
            "max_value_reason": lexer.max_reason,
            "sniffed_lines": alpha + legacy,
        },
    )


# --- the fake glove --------------------------------------------------------------------------


class LucidFake(FakeProtocol):
    """LucidGloves firmware for :class:`~gloved.drivers.fake.FakeGlove`.

    Options: ``max_value`` 1023/4095; ``encoding`` "alpha" or "legacy"; ``splay`` (sends
    ``(AB)..(EB)`` = MAX/2); ``joints`` (also sends the driver-only per-joint keys, each = the
    curl); ``force_feedback`` (default True: after each line, waits up to 1 s for the host's reply
    line, like the firmware's ``readBytesUntil``); ``counter_in_joystick`` (joystick X carries
    ``seq % (MAX + 1)`` instead of the blank MAX/2, so a checker can count lines; lines have no
    counter field). Buttons follow the firmware's default gestures (trigger, grab, pinch).
    Host lines of 5 or more characters are parsed as force feedback (``self.force_feedback``);
    ``Z``-commands are recorded in ``self.commands``.
    ``truncated`` cuts a line without its ``\\n`` in alpha (the driver recovers at the next
    ``A``), with ``\\n`` in legacy (there a glued line could not be told apart); ``bad_checksum``
    (no checksum exists) puts a letter inside a value, which the parser rejects.
    """

    spec = LUCIDGLOVES_SPEC
    streams_on_open: ClassVar[bool] = True
    line_based: ClassVar[bool] = True
    #: every byte but the line end: letters and digits included, so garbage can look like
    #: keys and values (a lost byte, an extra digit), the faults a checksum-less protocol meets
    garbage_alphabet: ClassVar[bytes] = bytes(b for b in range(256) if b not in b"\n\r")

    def __init__(
        self,
        *,
        hand: str = "left",
        max_value: int = 1023,
        encoding: str = "alpha",
        splay: bool = False,
        joints: bool = False,
        force_feedback: bool = True,
        counter_in_joystick: bool = False,
    ) -> None:
        super().__init__(hand=hand)
        if encoding not in ("alpha", "legacy"):
            raise ValueError(f"encoding must be alpha or legacy, got {encoding!r}")
        if max_value <= 0:
            raise ValueError(f"max_value must be > 0, got {max_value!r}")
        self.max_value = max_value
        self.raw_max = float(max_value)
        self.encoding = encoding
        self.splay = splay
        self.joints = joints
        self.counter_in_joystick = counter_in_joystick
        self.reply_timeout_s = 1.0 if force_feedback else None
        self.force_feedback: tuple[int, ...] | None = None
        self.commands: list[bytes] = []
        self._host = bytearray()

    def reset(self) -> None:
        super().reset()
        self._host.clear()

    def encode_frame(self, raw: Sequence[float], seq: int) -> bytes:
        mx = self.max_value
        curls = [min(mx, max(0, round(v))) for v in raw]
        self.last_encoded = tuple(float(v) for v in curls)
        half = mx // 2
        joy = ((seq % (mx + 1)) if self.counter_in_joystick else half, half)
        b = curls[1]
        buttons = []
        if b > half:
            buttons.append("trigger")
        # the firmware's gestures take the mean in C integer division (LucidVR/lucidgloves
        # firmware/lucidgloves-firmware/src/Controller/Gesture.cpp L4, L8, snapshot 76472c7):
        # a mean of 511.5 is 511, which is not above MAX/2
        if sum(curls[1:]) // 4 > half:
            buttons.append("grab")
        if (curls[0] + curls[1]) // 2 > half:
            buttons.append("pinch")
        if self.encoding == "legacy":
            return encode_legacy(curls, joy, buttons)
        trigger = (b - half) * 2 if b > half else 0
        return encode_alpha(
            curls,
            joy,
            trigger,
            buttons,
            splay=[half] * 5 if self.splay else None,
            joints=[[c] * 4 for c in curls] if self.joints else None,
        )

    def on_host_bytes(self, data: bytes) -> list[bytes]:
        self._host += data
        while (i := self._host.find(b"\n")) >= 0:
            line = bytes(self._host[:i])
            del self._host[: i + 1]
            self.awaiting_reply = False
            if len(line) < 5:
                continue
            if b"Z" in line:
                self.commands.append(line)
                continue
            try:
                vals = parse_alpha(line)
            except LineRejected:
                continue
            self.force_feedback = tuple(int(vals.get(k) or 0) for k in FINGER_KEYS)
        return []

    def impostor(self, frame: bytes, rng: random.Random) -> bytes:
        """A whole, well-formed line of a 12-bit glove (values 1100-4095): with no checksum the
        driver cannot tell it from this glove's, but it must not change the full scale."""
        curls = [rng.randint(1100, 4095) for _ in range(5)]
        return encode_alpha(curls, (2047, 2047), 0)

    def corrupt(self, frame: bytes, kind: str, rng: random.Random) -> bytes:
        body = frame.rstrip(b"\n")
        if kind == "truncated":
            cut = body[: rng.randint(1, max(1, len(body) - 1))]
            return cut + b"\n" if self.encoding == "legacy" else cut
        if kind == "bad_checksum":
            digits = [i for i, c in enumerate(body) if c in _DIGITS]
            i = rng.choice(digits)
            return body[:i] + b"x" + body[i:] + b"\n"
        return super().corrupt(frame, kind, rng)
