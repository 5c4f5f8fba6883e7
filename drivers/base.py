"""The contracts: the frame every driver yields, the records every room shares, and the
``Glove`` base class that owns timing and resync.

Records: :class:`ProtocolSpec` (one per protocol: what the rest of the project knows about it),
:class:`GloveInfo` (what is known about one glove, from a probe, the detector or the driver),
:class:`PortSpec` (a port to read).

A protocol module defines its :class:`ProtocolSpec`, subclasses :class:`Glove` (setting ``spec``)
and fills two hooks:

- ``_handshake()``: identify the glove and start streaming (may be a no-op for sniffed protocols);
- ``_read_frame(deadline_ns)``: return the next *decoded* frame fields, or ``None`` when the
  deadline passed with no complete valid frame. Garbage and bad frames are counted in
  ``self.counters`` (by kind) and skipped inside the hook, never returned.

The base class stamps sequence numbers and host timestamps and enforces the stall timeout;
transport errors reach it already as :class:`~gloved.drivers.errors.GloveLost` (transport.py
and the HID driver translate them).

Byte-stream protocols (serial, pty, socket) subclass :class:`StreamGlove` instead: it owns the
:class:`~gloved.drivers.transport.SerialTransport` and a :class:`Lexer` (the protocol's
packet-sniffing splitter, fed bytes, popping decoded frames), so the protocol module only writes
``_make_lexer()`` and ``_handshake()``. ``read()`` then costs no syscall while the lexer still
holds complete frames from an earlier chunk.

Counters (``glove.counters``, a ``collections.Counter``): ``frames`` (valid frames returned),
``stalls``, and the lexer's skip counts by kind, named ``skipped_<kind>`` (e.g.
``skipped_bad_checksum``, ``skipped_garbage_bytes``, ``skipped_truncated``, ``skipped_info``).
"""

from __future__ import annotations

import collections
import dataclasses
import sys
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, ClassVar

from .errors import GloveStalled

if TYPE_CHECKING:
    from .transport import SerialTransport

FINGERS = ("thumb", "index", "middle", "ring", "little")


@dataclasses.dataclass(frozen=True, slots=True)
class Frame:
    """One valid glove sample.

    seq:        0, 1, 2, ... valid frames since this driver instance opened.
    t_read_ns:  ``time.monotonic_ns()`` when ``read()`` hands the frame out (latency clock):
                just after its last byte was read, or later for a frame that waited in the
                lexer behind earlier frames of the same chunk (so queueing counts as latency).
    t_wall_ns:  ``time.time_ns()`` (CLOCK_REALTIME) at the same moment, for subscribers.
    raw:        the 5 finger readings, thumb..little, in the glove's own units (float).
    hand:       "left", "right" or "unknown".
    device_seq: a counter or clock the glove itself sent (VHand clock, ...), else None.
    extras:     everything else the glove sends: "quaternion", "imu", "buttons", "pitch_roll",
                "joystick", "splay", "joints", ... (protocol-specific, documented per driver).
    """

    seq: int
    t_read_ns: int
    t_wall_ns: int
    raw: tuple[float, float, float, float, float]
    hand: str = "unknown"
    device_seq: int | None = None
    extras: Mapping[str, Any] = dataclasses.field(default_factory=dict)


#: the fields' slot setters, in :class:`Frame`'s order (see :func:`_new_frame`)
_FRAME_SET = tuple(getattr(Frame, f.name).__set__ for f in dataclasses.fields(Frame))


def _new_frame(
    seq: int,
    t_read_ns: int,
    t_wall_ns: int,
    raw: tuple[float, float, float, float, float],
    hand: str,
    device_seq: int | None,
    extras: Mapping[str, Any],
    _new: Any = object.__new__,
    _set: tuple[Any, ...] = _FRAME_SET,
) -> Frame:
    """``Frame(seq, t_read_ns, ...)``, built as :meth:`Glove.read` does once per frame: the
    slots set directly, in half the time of the frozen dataclass's ``__init__`` (which sets
    each field through ``object.__setattr__``). The frame is the same, as frozen as any."""
    f = _new(Frame)
    s_seq, s_read, s_wall, s_raw, s_hand, s_dev, s_extras = _set
    s_seq(f, seq)
    s_read(f, t_read_ns)
    s_wall(f, t_wall_ns)
    s_raw(f, raw)
    s_hand(f, hand)
    s_dev(f, device_seq)
    s_extras(f, extras)
    return f


@dataclasses.dataclass(frozen=True, slots=True)
class ProtocolSpec:
    """Everything the project knows about one glove protocol, in one record (gpsd's
    ``gps_type_t``). Each protocol module defines its spec at the top; the registry finds it by
    name and imports the module only when asked (python-can's ``BACKENDS``).

    ``driver``, ``fake``, ``probe`` and ``sniffer`` name objects of ``module`` (defined further
    down in it), resolved on use: :attr:`driver_class`, :attr:`fake_class`,
    :attr:`probe_function`, :attr:`sniff_function`.

    name:        registry key (config files, ``GloveInfo.protocol``, ``glovectl fake --protocol``)
    glove_type:  estimator model family ("5dt-ultra", "dg5-vhand", "lucidgloves")
    title:       the glove's name for people, when the glove does not say
    module:      the defining module (``__name__``)
    driver:      the :class:`Glove` subclass, ``Cls(port, **opts)``
    fake:        the :class:`~gloved.drivers.fake.FakeProtocol` subclass for ``FakeGlove``
                 (byte-stream protocols; "" where the fake lives at another seam)
    probe:       ``probe(transport, timeout_s=...) -> GloveInfo | None``, the protocol's own
                 identification query; ``probe_writes`` False: it only listens
    sniffer:     ``sniff(data: bytes) -> GloveInfo | None``, passive recognition of a stream
    baudrates:   serial line rates, the default first (() for HID)
    aliases:     short names accepted for ``name`` in port specs and ``--protocol``
    raw_min, raw_max: the raw range; ``raw_max`` is the full scale (a driver whose full scale
                 is learnt while streaming reports it as :attr:`Glove.full_scale`)
    counts:      raw values are ADC counts, so a glove whose full scale differs from the
                 model's is rescaled (the VHand reports thousandths of full flexion: False)
    nominal_rate_hz: the glove's own frame rate, None when it has no fixed one
    """

    name: str
    glove_type: str
    title: str
    module: str
    driver: str
    fake: str = ""
    probe: str = ""
    sniffer: str = ""
    probe_writes: bool = True
    baudrates: tuple[int, ...] = ()
    aliases: tuple[str, ...] = ()
    raw_min: float = 0.0
    raw_max: float = 4095.0
    counts: bool = True
    nominal_rate_hz: float | None = None

    @property
    def baudrate(self) -> int:
        """The default serial line rate (0 for HID)."""
        return self.baudrates[0] if self.baudrates else 0

    @property
    def full_scale(self) -> float:
        return self.raw_max

    def _attr(self, name: str) -> Any:
        if not name:
            return None
        return getattr(sys.modules[self.module], name)

    @property
    def driver_class(self) -> type[Glove]:
        cls: type[Glove] = self._attr(self.driver)
        return cls

    @property
    def fake_class(self) -> Any:
        return self._attr(self.fake)

    @property
    def probe_function(self) -> Callable[..., GloveInfo | None] | None:
        fn: Callable[..., GloveInfo | None] | None = self._attr(self.probe)
        return fn

    @property
    def sniff_function(self) -> Callable[[bytes], GloveInfo | None] | None:
        fn: Callable[[bytes], GloveInfo | None] | None = self._attr(self.sniffer)
        return fn

    def info(self, **fields: Any) -> GloveInfo:
        """A :class:`GloveInfo` of this protocol: its name, glove type, raw range, nominal rate
        and title filled in from the spec, ``fields`` on top."""
        base: dict[str, Any] = {
            "protocol": self.name,
            "glove_type": self.glove_type,
            "name": self.title,
            "nominal_rate_hz": self.nominal_rate_hz,
            "raw_min": self.raw_min,
            "raw_max": self.raw_max,
        }
        base.update(fields)
        return GloveInfo(**base)


@dataclasses.dataclass(frozen=True, slots=True)
class GloveInfo:
    """What is known about one glove: from a probe or sniffer (the protocol's answer), from the
    detector (plus where and why: ``url``, ``reason``), or from the driver at open time.

    protocol:   registry key, e.g. "dg5-vhand"
    glove_type: estimator model family: "5dt-ultra", "dg5-vhand" or "lucidgloves"
    serial:     stable id for profiles: the glove's own id when the protocol reports one (VHand
                glove id, 5DT serial), else the USB serial number or the port path; "" while a
                probe does not know it (the detector fills it in)
    raw_min, raw_max: the raw range at open time (``raw_max`` the full scale; see
                :attr:`Glove.full_scale` for one that is learnt while streaming)
    url:        the port (device path, pyserial URL or hidapi path) the detector found it on
    reason:     why the detector accepted it ("configured", "sniffed a ... stream", ...)
    """

    protocol: str
    glove_type: str
    serial: str = ""
    hand: str = "unknown"
    nominal_rate_hz: float | None = None
    raw_min: float = 0.0
    raw_max: float = 4095.0
    name: str = ""
    details: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    url: str = ""
    reason: str = ""

    @property
    def full_scale(self) -> float:
        return self.raw_max


#: a probe's or sniffer's answer and the detector's: the same record (older names)
Identity = GloveInfo


@dataclasses.dataclass(frozen=True)
class PortSpec:
    """A port to read: device path or pyserial URL, its protocol, and where it came from.

    protocol:   registry key; "" = identify it (sniff, then probe) before each open
    baudrate:   None = the protocol's default
    configured: named by the user (config file or ``--port``), not found by a scan
    handle:     what the driver opens when not the url (the raw hidapi path of a 5DT USB glove)
    """

    url: str
    protocol: str = ""
    configured: bool = True
    hand: str = "unknown"
    handle: Any = dataclasses.field(default=None, compare=False)
    baudrate: int | None = None

    def __str__(self) -> str:
        return f"{self.protocol or 'auto'}:{self.url}"


class Glove:
    """Base class for a glove protocol driver. Not thread-safe: one reader thread per glove."""

    #: the protocol's one record; subclasses set it, and ``protocol`` follows from it
    spec: ClassVar[ProtocolSpec | None] = None
    #: registry key (``spec.name``)
    protocol: ClassVar[str] = ""
    #: default stall timeout in seconds (no valid frame for this long -> GloveStalled)
    stall_timeout_s: float = 2.0

    def __init__(self, *, stall_timeout_s: float | None = None) -> None:
        if stall_timeout_s is not None:
            if not stall_timeout_s > 0:
                raise ValueError(f"stall_timeout_s must be > 0, got {stall_timeout_s!r}")
            self.stall_timeout_s = stall_timeout_s
        self.counters: collections.Counter[str] = collections.Counter()
        self._seq = 0
        self._last_valid_ns = time.monotonic_ns()
        self.info: GloveInfo | None = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.spec is not None:
            cls.protocol = cls.spec.name

    @property
    def full_scale(self) -> float:
        """The glove's full scale in its raw units: ``info.raw_max`` once started, else the
        spec's. A driver that learns it while streaming (LucidGloves) reports the current one."""
        if self.info is not None:
            return self.info.raw_max
        return self.spec.raw_max if self.spec is not None else 4095.0

    # --- the hooks a protocol fills -------------------------------------------------------
    def _handshake(self) -> GloveInfo:
        raise NotImplementedError

    def _read_frame(self, deadline_ns: int) -> dict[str, Any] | None:
        """Return ``{"raw": (5 floats), "hand"?, "device_seq"?, "extras"?}`` or None."""
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    # --- what callers use ------------------------------------------------------------------
    def start(self) -> GloveInfo:
        """Identify the glove and start its stream. Returns (and stores) its :class:`GloveInfo`."""
        self.info = self._handshake()
        self._last_valid_ns = time.monotonic_ns()
        return self.info

    def read(self, timeout_s: float | None = None) -> Frame | None:
        """Next valid frame; ``None`` if ``timeout_s`` passed first (the glove is still alive).

        Raises GloveStalled when no valid frame came for ``stall_timeout_s`` (once per stall
        timeout: reading on after it is allowed), GloveLost when the device went away.
        """
        stall_at = self._last_valid_ns + int(self.stall_timeout_s * 1e9)
        deadline = stall_at
        if timeout_s is not None:
            deadline = time.monotonic_ns() + int(timeout_s * 1e9)
            if deadline > stall_at:
                deadline = stall_at
        fields = self._read_frame(deadline)
        t_read = time.monotonic_ns()
        if fields is None:
            if t_read >= stall_at:
                self.counters["stalls"] += 1
                # the next read waits a whole stall timeout again (the caller may keep going)
                self._last_valid_ns = t_read
                raise GloveStalled(
                    f"{self.protocol}: no valid frame for {self.stall_timeout_s:g} s"
                )
            return None
        self._last_valid_ns = t_read
        seq = self._seq
        self._seq = seq + 1
        self.counters["frames"] += 1
        get = fields.get
        return _new_frame(
            seq,
            t_read,
            time.time_ns(),
            fields["raw"],
            get("hand") or (self.info.hand if self.info else "unknown"),
            get("device_seq"),
            get("extras") or {},
        )

    def __enter__(self) -> Glove:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Lexer:
    """A protocol's byte-stream splitter: ``feed(bytes)``, then ``pop()`` decoded frames.

    ``pop()`` returns the next valid frame's fields (the dict ``Glove._read_frame`` returns) or
    None when the buffer holds no complete valid frame. Anything skipped is counted in
    ``self.counters`` (shared with the owning Glove) under ``skipped_<kind>``; bytes that never
    became part of a valid frame are also summed in ``skipped_garbage_bytes``.
    """

    #: ``pop()`` on an empty buffer returns None and changes nothing (no frames queued
    #: outside ``buf``): :meth:`StreamGlove._read_frame` then skips that call before a read
    empty_pops_nothing: ClassVar[bool] = False

    def __init__(self, counters: collections.Counter[str] | None = None) -> None:
        self.counters: collections.Counter[str] = (
            counters if counters is not None else collections.Counter()
        )
        self.buf = bytearray()

    def feed(self, data: bytes) -> None:
        self.buf += data

    def pop(self) -> dict[str, Any] | None:
        raise NotImplementedError

    def pop_all(self) -> list[dict[str, Any]]:
        out = []
        while (fields := self.pop()) is not None:
            out.append(fields)
        return out


class StreamGlove(Glove):
    """A glove on a byte stream: owns the transport and a :class:`Lexer`.

    ``port``: a URL/device path (opened here with ``baudrate``) or an already open
    :class:`~gloved.drivers.transport.SerialTransport` (the detector hands over probed ports).
    Subclasses implement ``_make_lexer()`` and ``_handshake()``; may override ``_after_frame()``
    (e.g. LucidGloves' host reply).
    """

    #: default baud rate of the protocol (``spec.baudrate``)
    baudrate: ClassVar[int] = 115200
    #: assert DTR on open (resets Arduino boards)
    open_dtr: ClassVar[bool | None] = None

    def __init__(
        self,
        port: str | SerialTransport,
        *,
        baudrate: int | None = None,
        stall_timeout_s: float | None = None,
        exclusive: bool = True,
    ) -> None:
        super().__init__(stall_timeout_s=stall_timeout_s)
        from .transport import SerialTransport, open_serial

        if isinstance(port, SerialTransport):
            self.transport = port
        elif isinstance(port, str):
            self.transport = open_serial(
                port, baudrate or self.baudrate, dtr=self.open_dtr, exclusive=exclusive
            )
        else:
            raise ValueError(f"port must be a URL string or SerialTransport, got {port!r}")
        self.url = self.transport.url
        try:
            self.lexer = self._make_lexer()
        except BaseException:
            self.transport.close()
            raise

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.spec is not None and cls.spec.baudrates:
            cls.baudrate = cls.spec.baudrate

    def _make_lexer(self) -> Lexer:
        raise NotImplementedError

    def _after_frame(self, fields: dict[str, Any]) -> None:
        """Called after each valid frame is popped (before it is returned)."""

    def _read_frame(self, deadline_ns: int) -> dict[str, Any] | None:
        lexer = self.lexer
        # on a streaming glove's every read the buffer is empty: no pop before the read then
        fields = lexer.pop() if lexer.buf or not lexer.empty_pops_nothing else None
        while fields is None:
            data = self.transport.read(deadline_ns)
            if not data:
                return None
            lexer.feed(data)
            fields = lexer.pop()
            # a stream of pure garbage must not hold read() past its deadline (the clock is
            # read only when the bytes made no frame)
            if fields is None and time.monotonic_ns() >= deadline_ns:
                return None
        self._after_frame(fields)
        return fields

    def close(self) -> None:
        self.transport.close()
