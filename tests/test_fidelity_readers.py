"""The fakes' bytes against what third-party readers of the same protocols accept.

Each reader's behaviour is written down here from its source (named in each test), as a small
model of what it does with the bytes, and byte vectors it accepts are pinned: a fake that
drifts from what real software reads fails here, whatever our own driver thinks of it.

- VRPN ``vrpn_5dt16`` (vrpn/vrpn ``vrpn_5DT16.C``, commit 893c749): the 5DT Data Glove 16.
- LucidGloves firmware (LucidVR/lucidgloves ``firmware/lucidgloves-firmware``, snapshot
  76472c7): ``src/Encoding/AlphaEncoding.cpp`` L3-16 and ``src/Controller/Gesture.cpp`` L3-13.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import select
import struct
import time

from helpers_drivers import read_frames

from gloved.drivers.fake import FakeGlove
from gloved.drivers.fivedt_lexers import (
    FiveDTUltraSerialLexer,
    UltraVariant,
    encode_dg16_info,
    encode_ultra_packet,
)
from gloved.drivers.fivedt_serial import FiveDTUltraSerialFake, FiveDTUltraSerialGlove
from gloved.drivers.lucidgloves import LucidFake, parse_alpha
from gloved.drivers.transport import open_serial

# ---------------------------------------------------------------- VRPN vrpn_5dt16 (DG16)


class Vrpn5dt16Model:
    """What ``vrpn_5dt16`` does with the bytes it reads (vrpn ``vrpn_5DT16.C``):

    - ``reset()`` L83-102: read one byte at a time until ``<`` then ``I``; give up after about
      2 s ("Timeout during reset"); then L103-119 read 5 more bytes: hardware version major,
      minor, [2] bit 0 right hand, [3] bit 0 wired;
    - ``get_report()`` L143-193: gather 36 bytes; unless they start ``<D`` (L185), take them
      for an info packet: drop the first 7, keep the other 29 and gather again;
    - L203-205: channel i = byte[2i+2] * 256 + byte[2i+3] for the 16 channels.
    """

    def __init__(self) -> None:
        self.buf = bytearray()
        self.info: tuple[int, ...] | None = None
        self.reports: list[tuple[int, ...]] = []
        self.recovered = 0
        self._synced = False

    def feed(self, data: bytes) -> None:
        self.buf += data
        if not self._synced:
            k = self.buf.find(b"<I")
            if k < 0 or len(self.buf) < k + 7:
                return
            self.info = tuple(self.buf[k + 2 : k + 6])
            del self.buf[: k + 7]
            self._synced = True
        while len(self.buf) >= 36:
            if self.buf[:2] != b"<D":
                del self.buf[:7]  # "probably info packet (recovering)"
                self.recovered += 1
                continue
            rep = self.buf[:36]
            self.reports.append(tuple(rep[2 * i + 2] * 256 + rep[2 * i + 3] for i in range(16)))
            del self.buf[:36]


def test_dg16_byte_vectors_as_vrpn_reads_them() -> None:
    # a data packet: <D, 16 big-endian values, then two bytes VRPN ignores (here the checksum
    # and the trailer, both unconfirmed); an info packet: <I, version 2.1, right, wired, >
    values = [0, 1, 255, 256, 4095, 1794, 2171, 2110, 2610, 1707, 2673, 2459, 1493, 3029, 2301, 7]
    packet = encode_ultra_packet(values, 0, 0, UltraVariant("dg16", "between"))
    assert packet[:2] == b"<D" and len(packet) == 36
    assert packet[2:34] == struct.pack(">16H", *values)
    assert packet[34] == sum(packet[1:34]) & 0xFF and packet[35] == ord(">")
    info = encode_dg16_info(right_hand=True, wired=True, version=(2, 1))
    assert info == bytes((0x3C, 0x49, 2, 1, 1, 1, 0x3E))
    vrpn = Vrpn5dt16Model()
    vrpn.feed(info + packet + info + packet)
    assert vrpn.info == (2, 1, 1, 1)  # "Hardware Version 2.01", right, wired
    assert vrpn.reports == [tuple(values)] * 2 and vrpn.recovered == 1
    # our lexer reads the same bytes, and the info packet's hand
    lexer = FiveDTUltraSerialLexer()
    got = lexer.decode(info + packet + packet + packet)
    assert [p.values for p in got] == [tuple(values)] * 3
    assert got[-1].hand == "right" and got[-1].run == 3
    assert lexer.counters["skipped_info"] == 1


def _read_pty(path: str, seconds: float) -> bytes:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    out = bytearray()
    try:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            r, _, _ = select.select([fd], [], [], 0.05)
            if r:
                with contextlib.suppress(BlockingIOError):
                    out += os.read(fd, 65536)
    finally:
        os.close(fd)
    return bytes(out)


def test_dg16_fake_stream_is_read_by_the_vrpn_model_and_by_the_driver() -> None:
    proto = FiveDTUltraSerialFake(hand="left", packing="dg16", checksum="between")
    with FakeGlove(proto, rate_hz=200) as fake:
        data = _read_pty(fake.path, 1.0)
        vrpn = Vrpn5dt16Model()
        vrpn.feed(data)
        assert vrpn.info is not None and vrpn.info[2] & 1 == 0  # a left glove
        assert len(vrpn.reports) >= 50
        sent = {s.raw for s in fake.sent_frames()}
        # every report VRPN makes is a frame the fake sent (5 finger slots, fglove.h order)
        for rep in vrpn.reports:
            assert tuple(float(rep[k]) for k in (0, 3, 6, 9, 12)) in sent
        with FiveDTUltraSerialGlove(fake.path) as glove:
            info = glove.start()
            assert info.details["packing"] == "dg16" and info.hand == "left"
            assert info.details["model"] == "Data Glove 16"
            frames = read_frames(glove, 100)
            time.sleep(0.1)  # the fake logs a frame just after writing it
            sent = {s.raw for s in fake.sent_frames()}
            assert len(frames) == 100 and all(f.raw in sent for f in frames)


def test_dg16_stream_is_detected_by_sniffing() -> None:
    from gloved.drivers.fivedt_serial import sniff_5dt_ultra_serial

    proto = FiveDTUltraSerialFake(hand="right", packing="dg16", checksum="all")
    with FakeGlove(proto, rate_hz=200) as fake:
        t = open_serial(fake.path, 115200)
        try:
            data = bytearray()
            end = time.monotonic() + 1.0
            while time.monotonic() < end and len(data) < 400:
                data += t.read(time.monotonic_ns() + 100_000_000)
        finally:
            t.close()
    ident = sniff_5dt_ultra_serial(bytes(data))
    assert ident is not None and ident.details["packing"] == "dg16"


# ---------------------------------------------------------------- LucidGloves firmware


def firmware_alpha_line(curls: tuple[int, ...], analog_max: int = 1023) -> bytes:
    """The line the LucidGloves firmware sends with its default configuration: gestures for
    trigger, grab and pinch (``Gesture.cpp`` L3-13, C ``int`` arithmetic), no joystick
    (``JOYSTICK_BLANK``: MAX/2), no buttons, no splay (``AlphaEncoding.cpp`` L3-16)."""
    half = analog_max // 2  # ANALOG_MAX/2 in C
    thumb, index, middle, ring, pinky = curls
    trigger = (index - half) * 2 if index > half else 0  # AlphaEncoding.cpp L4
    trigger_button = not index <= half  # Gesture.cpp L12
    grab = not (pinky + ring + middle + index) // 4 <= half  # Gesture.cpp L4
    pinch = not (index + thumb) // 2 <= half  # Gesture.cpp L8
    flags = ("I" if trigger_button else "") + ("L" if grab else "") + ("M" if pinch else "")
    a, b, c, d, e = curls
    return f"A{a}B{b}C{c}D{d}E{e}F{half}G{half}P{trigger}{flags}\n".encode()


def test_lucid_fake_line_for_the_edge_case_is_the_firmware_line() -> None:
    curls = (515, 508, 1023, 509, 0)  # pinch mean 511.5: the firmware's int mean is 511
    assert firmware_alpha_line(curls) == b"A515B508C1023D509E0F511G511P0\n"
    fake = LucidFake()
    assert fake.encode_frame([float(c) for c in curls], 0) == firmware_alpha_line(curls)


def test_lucid_fake_lines_match_the_firmware_on_every_edge_input() -> None:
    # every combination of values around MAX/2 (where float and integer means part) and the
    # ends of the range: 7**5 = 16,807 inputs
    edge = (0, 509, 510, 511, 512, 513, 1023)
    fake = LucidFake()
    bad = []
    for curls in itertools.product(edge, repeat=5):
        line = fake.encode_frame([float(c) for c in curls], 0)
        if line != firmware_alpha_line(curls):
            bad.append((curls, line))
    assert not bad, f"{len(bad)} lines differ from the firmware's, e.g. {bad[:3]}"


def test_lucid_fake_lines_match_the_firmware_at_12_bits() -> None:
    edge = (0, 2045, 2046, 2047, 2048, 2049, 4095)
    fake = LucidFake(max_value=4095)
    for curls in itertools.product(edge, repeat=5):
        line = fake.encode_frame([float(c) for c in curls], 0)
        assert line == firmware_alpha_line(curls, 4095), curls
        assert parse_alpha(line.rstrip(b"\n"))["A"] == curls[0]
