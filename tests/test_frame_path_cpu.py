"""The frame path's fast decoders (the CPU work per frame) give what the general decoders give:
the same fields, the same counters, the same resync, for any stream and any chunking."""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Iterator

import pytest

from gloved.drivers.base import Frame, _new_frame
from gloved.drivers.fivedt_lexers import FiveDTSerialFrame, FiveDTSerialLexer, _serial_frame
from gloved.drivers.fivedt_serial import FiveDTSerialFake
from gloved.drivers.lucidgloves import (
    BUTTON_KEYS,
    REVISE_AFTER,
    LucidLexer,
    encode_alpha,
    encode_legacy,
)
from gloved.drivers.vhand import (
    MODE_LEN,
    VHandFake,
    VHandLexer,
    encode_id_reply,
    encode_sampling,
)


def _vhand_stream(rng: random.Random, n: int) -> bytes:
    """Frames of every mode, GET_ID replies, corrupt frames and garbage, mixed."""
    fake = VHandFake()
    out = bytearray()
    for seq in range(n):
        mode = rng.choice(sorted(MODE_LEN))
        fingers = [rng.randrange(1600) for _ in range(5)]
        quat = [rng.randrange(-(2**31), 2**31) for _ in range(4)]
        imu = [rng.randrange(-32768, 32768) for _ in range(9)]
        frame = encode_sampling(mode, rng.choice((1, 1, 1, 7)), seq, fingers, quat, imu)
        r = rng.random()
        if r < 0.05:
            out += encode_id_reply(glove_id=seq & 0xFFFF, extra=bytes(rng.randrange(3)))
        elif r < 0.10:
            out += fake.corrupt(frame, "bad_checksum", rng)
        elif r < 0.15:
            out += fake.corrupt(frame, "truncated", rng)
        elif r < 0.20:
            out += fake.corrupt(frame, "byte_loss", rng)
        elif r < 0.25:
            out += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 12)))
        elif r < 0.28:
            out += b"$" + bytes((0x0A, MODE_LEN[1]))  # a stray header
        out += frame
    return bytes(out)


def _chunks(rng: random.Random, data: bytes, sizes: tuple[int, ...]) -> Iterator[bytes]:
    """``data`` in consecutive pieces of sizes drawn from ``sizes`` (reads as a pty gives them)."""
    i = 0
    while i < len(data):
        step = rng.choice(sizes)
        yield data[i : i + step]
        i += step


@pytest.mark.parametrize("seed", range(6))
def test_vhand_frame_path_pops_what_the_general_path_pops(seed: int) -> None:
    rng = random.Random(seed)
    data = _vhand_stream(rng, 400)
    fast, general = VHandLexer(), VHandLexer()
    got_fast: list[object] = []
    got_general: list[object] = []
    for chunk in _chunks(rng, data, (1, 3, 17, 40, 41, 200, 4096)):
        fast.feed(chunk)
        general.feed(chunk)
        while (f := fast.pop()) is not None:
            got_fast.append(f)
        while (g := general._pop_general()) is not None:
            got_general.append(g)
    assert got_fast == got_general
    assert len(got_fast) > 150
    assert +fast.counters == +general.counters  # zero counts aside
    assert fast.counters["skipped_garbage_bytes"] == general.counters["skipped_garbage_bytes"]
    assert fast.id_replies == general.id_replies and fast.last_sample == general.last_sample
    assert bytes(fast.buf) == bytes(general.buf)


def test_vhand_frame_path_keeps_the_extras_order() -> None:
    """The raw message carries ``extras`` as built: the same keys, in the same order."""
    for mode in (1, 3, 5):
        frame = encode_sampling(mode, 1, 9, (1, 2, 3, 4, 5), (32768, -5, 7, 0), tuple(range(9)))
        a, b = VHandLexer(), VHandLexer()
        a.feed(frame)
        b.feed(frame)
        fa, fb = a.pop(), b._pop_general()
        assert fa is not None and fb is not None
        assert list(fa["extras"]) == list(fb["extras"]) and fa == fb
        assert all(type(v) is float for v in fa["raw"])


def test_a_frame_built_by_slots_is_the_dataclass_frame() -> None:
    args = (3, 10, 20, (1.0, 2.0, 3.0, 4.0, 5.0), "left", 7, {"mode": 1})
    f = _new_frame(*args)
    assert f == Frame(*args) and repr(f) == repr(Frame(*args))
    assert dataclasses.astuple(f)[:6] == args[:6]
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.seq = 4  # type: ignore[misc]


def _lucid_lines(rng: random.Random, n: int) -> list[bytes]:
    """Alpha lines as the firmware writes them (10- and 12-bit, buttons, splay) and lines
    the frame path must leave to the general decoder: partial splay, joints, info keys, keys
    out of order, a key without digits, legacy lines, garbage, a glued cut line."""
    out = []
    for _ in range(n):
        mx = rng.choice((1023, 1023, 4095))
        curls = [rng.randrange(mx + 200) for _ in range(5)]
        joy = rng.choice(((511, 512), (2047, 2048), (rng.randrange(mx), rng.randrange(mx))))
        buttons = rng.sample(list(BUTTON_KEYS.values()), rng.randrange(4))
        splay = [rng.randrange(mx + 200) for _ in range(5)] if rng.random() < 0.3 else None
        line = encode_alpha(curls, joy, rng.randrange(mx + 2), buttons, splay=splay).rstrip()
        r = rng.random()
        if r < 0.05:
            line += b"(AB)12"
        elif r < 0.10:
            line += b"(BAC)7(ZV)3"
        elif r < 0.13:
            line = line.replace(b"F", b"G", 1)
        elif r < 0.16:
            line = line.split(b"P")[0] + b"P"
        elif r < 0.20:
            line = encode_legacy(curls, joy, buttons).rstrip()
        elif r < 0.24:
            line = bytes(rng.randrange(33, 127) for _ in range(rng.randrange(1, 30)))
        elif r < 0.28:
            line = line[: rng.randrange(1, len(line))] + line
        elif r < 0.30:
            line = b"(ZH)1(ZV)2"
        out.append(line + b"\n")
    return out


@pytest.mark.parametrize("seed", range(6))
def test_lucid_frame_path_decodes_what_the_general_path_decodes(seed: int) -> None:
    rng = random.Random(seed)
    lines = _lucid_lines(rng, 600)
    fast, general = LucidLexer(), LucidLexer()
    general._decode_plain_alpha = lambda line: None  # type: ignore[method-assign]
    got_fast, got_general = [], []
    for line in lines:
        fast.feed(line)
        general.feed(line)
        got_fast.append(fast.pop())
        got_general.append(general.pop())
        assert (fast.max_value, fast.max_reason, fast._big_run) == (
            general.max_value,
            general.max_reason,
            general._big_run,
        )
    assert got_fast == got_general
    assert [list(f["extras"]) for f in got_fast if f] == [
        list(f["extras"]) for f in got_general if f
    ]
    assert sum(f is not None for f in got_fast) > 100
    assert +fast.counters == +general.counters
    assert fast.info_keys == general.info_keys


def test_lucid_full_scale_revision_is_the_same_on_the_frame_path() -> None:
    """50 lines in a row above 1024 raise a guessed 1023 to 4095, on either path."""
    for plain in (True, False):
        lx = LucidLexer()
        if not plain:
            lx._decode_plain_alpha = lambda line: None  # type: ignore[method-assign]
        lx.feed(encode_alpha([10] * 5, (511, 511), 0))
        assert lx.pop() is not None and lx.max_value == 1023
        for _ in range(REVISE_AFTER):
            lx.feed(encode_alpha([500] * 5, (1500, 511), 0))
            lx.pop()
        assert lx.max_value == 4095 and lx.counters["max_value_revised"] == 1


def _fivedt_stream(rng: random.Random, fake: FiveDTSerialFake, n: int) -> bytes:
    out = bytearray()
    for seq in range(n):
        frame = fake.encode_frame([rng.randrange(256) for _ in range(5)], seq)
        r = rng.random()
        if r < 0.04:
            out += fake.corrupt(frame, "bad_checksum", rng)
        elif r < 0.08:
            out += fake.corrupt(frame, "truncated", rng)
        elif r < 0.10:
            out += fake.impostor(frame, rng)
        elif r < 0.13:
            out += fake.garbage(rng.randrange(1, 20), rng)
        elif r < 0.14:
            out += fake.info_reply()
        out += frame
    return bytes(out)


class _AlwaysScan(FiveDTSerialLexer):
    """The lexer as it was: every pop with nothing queued scans the buffer again."""

    def _next(self) -> FiveDTSerialFrame | None:
        self._fresh = True
        return super()._next()


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("frame_len", [9, 10, "wireless"])
def test_fivedt_serial_lexer_skips_only_scans_that_find_nothing(seed: int, frame_len) -> None:
    """Pops between reads (the frame path) and the line going quiet (accept_pending) at random
    points: the lexer that skips rescans of unchanged bytes pops what the always-scanning one
    pops, and holds the same state."""
    rng = random.Random(seed)
    fake = (
        FiveDTSerialFake(wireless=True)
        if frame_len == "wireless"
        else FiveDTSerialFake(frame_len=frame_len)
    )
    data = _fivedt_stream(rng, fake, 500)
    fast, slow = FiveDTSerialLexer(), _AlwaysScan()
    got_fast: list[object] = []
    got_slow: list[object] = []
    for chunk in _chunks(rng, data, (1, 4, 9, 10, 10, 19, 64)):
        for lx in (fast, slow):
            lx.feed(chunk)
        for _ in range(rng.choice((1, 2, 3))):
            got_fast.append(fast.pop())
            got_slow.append(slow.pop())
            assert fast.pending == slow.pending
        if rng.random() < 0.2:
            fast.accept_pending()
            slow.accept_pending()
    for lx, got in ((fast, got_fast), (slow, got_slow)):
        while (f := lx.pop()) is not None:
            got.append(f)
    assert got_fast == got_slow
    assert sum(f is not None for f in got_fast) > 300
    assert +fast.counters == +slow.counters and fast.infos == slow.infos
    assert (fast.locked, fast.verified, bytes(fast.buf)) == (
        slow.locked,
        slow.verified,
        bytes(slow.buf),
    )


def test_a_serial_frame_built_by_slots_is_the_dataclass_frame() -> None:
    f = _serial_frame((1, 2, 3, 4, 5, 6, 7), 0x55, True)
    assert f == FiveDTSerialFrame((1, 2, 3, 4, 5, 6, 7), 0x55, True)
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.tail = 1  # type: ignore[misc]
