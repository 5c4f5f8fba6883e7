"""The fakes' corruption classes (byte loss, digit and letter substitution, impostor packets)
against every serial driver, on real ptys: what each driver must make of them.

- Checksummed protocols (VHand, 5DT Ultra serial, 5DT Data Glove 5): no frame that was not sent
  is ever read; the 5DT Data Glove 5's 8-bit sum may cost the frames on either side of a copy.
- LucidGloves (no checksum): a copy that still parses as a line can be read (nothing tells it
  from the glove's own), at most one per copy, and the full scale never changes.
"""

from __future__ import annotations

import random
import time

import pytest
from helpers_drivers import read_frames

from gloved.drivers.base import Frame, Glove
from gloved.drivers.fake import CORRUPT_KINDS, FakeGlove, lose_bytes, substitute
from gloved.drivers.fivedt_serial import (
    FiveDTSerialFake,
    FiveDTSerialGlove,
    FiveDTUltraSerialFake,
    FiveDTUltraSerialGlove,
)
from gloved.drivers.lucidgloves import LucidFake, LucidGlove, LucidLexer
from gloved.drivers.vhand import VHandFake, VHandGlove

NEW_KINDS = ("byte_loss", "digit_sub", "letter_sub", "impostor")


def test_corruption_helpers() -> None:
    rng = random.Random(0)
    line = b"A515B508C1023D509E0F511G511P0\n"
    for _ in range(200):
        lost = lose_bytes(line, rng, keep_end=True)
        assert lost.endswith(b"\n") and len(line) - 3 <= len(lost) < len(line)
        d = substitute(line, rng, b"0123456789")
        assert len(d) == len(line) and sum(a != b for a, b in zip(d, line, strict=True)) == 1
        assert all(c in b"0123456789" for a, c in zip(line, d, strict=True) if a != c)
    binary = bytes(range(0x80, 0x89))
    assert substitute(binary, rng, b"0123456789") != binary  # a byte of it changed instead
    assert set(NEW_KINDS) <= set(CORRUPT_KINDS)


def _inject_and_read(fake: FakeGlove, glove: Glove, kind: str, n: int) -> list[Frame]:
    """``n`` copies of ``kind``, each followed by reading a few frames (so the reader keeps
    up with the fake and every copy has been read past when this returns)."""
    frames: list[Frame] = []
    for _ in range(n):
        fake.corrupt_next(kind)
        frames += read_frames(glove, 4, timeout_s=3.0)
    return frames


CHECKED = [
    ("dg5-vhand", lambda: VHandFake(glove_id=7), VHandGlove, {}),
    ("5dt-ultra-serial", lambda: FiveDTUltraSerialFake(), FiveDTUltraSerialGlove, {}),
    ("5dt-serial", lambda: FiveDTSerialFake(), FiveDTSerialGlove, {}),
]


@pytest.mark.parametrize(
    ("name", "make_fake", "driver", "opts"), CHECKED, ids=[c[0] for c in CHECKED]
)
def test_checksummed_drivers_read_no_corrupted_copy(name, make_fake, driver, opts) -> None:
    with FakeGlove(make_fake(), rate_hz=200, seed=3) as fake, driver(fake.path, **opts) as glove:
        glove.start()
        read_frames(glove, 20)
        frames = []
        for kind in NEW_KINDS:
            frames += _inject_and_read(fake, glove, kind, 10)
        frames += read_frames(glove, 30)
        time.sleep(0.1)
        sent = {s.raw for s in fake.sent_frames()}
        assert fake.counters["impostor"] == 10
        stray = [f.raw for f in frames if f.raw not in sent]
        assert stray == [], f"{name}: read {len(stray)} frames never sent: {stray[:3]}"
        assert len(frames) >= 120
        if name == "dg5-vhand":
            assert glove.counters["skipped_other_glove"] >= 8  # the impostors, by glove id
        if name == "5dt-ultra-serial":
            assert glove.counters["skipped_other_glove"] >= 8  # by type and version byte


def test_lucidgloves_reads_at_most_one_line_per_copy_and_keeps_its_full_scale() -> None:
    fake = LucidFake(force_feedback=False)
    with FakeGlove(fake, rate_hz=200, seed=4) as g, LucidGlove(g.path) as glove:
        glove.start()
        read_frames(glove, 20)
        scale = glove.full_scale
        frames = []
        n = 40
        for kind in NEW_KINDS:
            frames += _inject_and_read(g, glove, kind, 10)
        frames += read_frames(glove, 30)
        time.sleep(0.1)
        sent = {s.raw for s in g.sent_frames()}
        stray = [f.raw for f in frames if f.raw not in sent]
        assert len(stray) <= n
        assert glove.full_scale == scale == 1023.0  # no line changed the meaning of the rest
        assert len(frames) - len(stray) >= 120


def test_a_lucidgloves_copy_often_reads_as_its_own_frame() -> None:
    # a byte lost from, or a letter or digit changed in, the joystick, trigger or button keys
    # leaves the five curls as they were: the driver reads the copy as a line with its frame's
    # values (the soak's checker must match it as the copy's, not as a later identical frame)
    fake = LucidFake(force_feedback=False)
    rng = random.Random(5)
    for kind in ("byte_loss", "digit_sub", "letter_sub"):
        same = 0
        for k in range(300):
            line = fake.encode_frame([925 + k % 7, 1023, 1023, 1023, 1023], k)
            lexer = LucidLexer()
            lexer.buf += fake.corrupt(line, kind, rng) + line
            first, second = lexer.pop(), lexer.pop()
            if second is None:
                continue  # the copy's line was rejected; the frame's was read
            assert second["raw"] == (925.0 + k % 7, 1023.0, 1023.0, 1023.0, 1023.0)
            same += first is not None and first["raw"] == second["raw"]
        assert same >= 30, kind
