"""The frame path's fast decoders (the CPU work per frame) give what the general decoders give:
the same fields, the same counters, the same resync, for any stream and any chunking."""

from __future__ import annotations

import dataclasses
import random

import pytest

from gloved.drivers.base import Frame, _new_frame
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


@pytest.mark.parametrize("seed", range(6))
def test_vhand_frame_path_pops_what_the_general_path_pops(seed: int) -> None:
    rng = random.Random(seed)
    data = _vhand_stream(rng, 400)
    fast, general = VHandLexer(), VHandLexer()
    got_fast: list[object] = []
    got_general: list[object] = []
    i = 0
    while i < len(data):
        step = rng.choice((1, 3, 17, 40, 41, 200, 4096))
        chunk = data[i : i + step]
        i += step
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
