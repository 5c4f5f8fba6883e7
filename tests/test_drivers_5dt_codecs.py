"""5DT serial codecs and lexers, no I/O: round trips, variants, resync, fault counting."""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gloved.drivers.fivedt_lexers import (
    SERIAL_FRAME_HEADER,
    ULTRA_HEADER,
    FiveDTSerialLexer,
    FiveDTUltraSerialLexer,
    UltraVariant,
    decode_serial_info,
    encode_serial_frame,
    encode_serial_info,
    encode_ultra_packet,
    serial_checksum,
)

VARIANTS = [UltraVariant(p, c) for p in ("12bit", "16bit") for c in ("between", "all")]
values16 = st.lists(st.integers(0, 4095), min_size=16, max_size=16)
values7 = st.lists(st.integers(0, 255), min_size=7, max_size=7)
#: garbage that can contain no header, so it can neither form a frame nor start one
ultra_garbage = st.binary(max_size=40).map(lambda b: b.replace(bytes((ULTRA_HEADER,)), b""))
serial_garbage = st.binary(max_size=30).map(
    lambda b: bytes(x for x in b if x not in (SERIAL_FRAME_HEADER, ord("B")))
)


def _chunks(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    out, last = [], 0
    for p in [*points, len(data)]:
        out.append(data[last:p])
        last = p
    return out


# ------------------------------------------------------------------------------- Ultra
@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: f"{v.packing}-{v.checksum}")
def test_ultra_round_trip_each_variant(variant: UltraVariant) -> None:
    values = [0, 4095, 1, 2048, 17, 4094, 3000, 5, 6, 7, 8, 9, 10, 11, 12, 4095]
    pkt = encode_ultra_packet(values, 0x11, 0x21, variant)
    assert len(pkt) == variant.length == (29 if variant.packing == "12bit" else 37)
    assert pkt[0] == 0x3C and pkt[-1] == 0x3E
    (got,) = FiveDTUltraSerialLexer(variant.packing, variant.checksum).decode(pkt)
    assert got.values == tuple(values) and got.type_byte == 0x11 and got.version == 0x21
    assert got.hand == "left" and got.raw5 == (0.0, 2048.0, 3000.0, 7.0, 10.0)


def test_ultra_12bit_packing_is_big_endian_nibbles() -> None:
    pkt = encode_ultra_packet([0xABC, 0xDEF] + [0] * 14, 0x10, 1, UltraVariant("12bit", "between"))
    assert pkt[3:6] == bytes((0xAB, 0xCD, 0xEF))
    assert pkt[-2] == (sum(pkt[1:-2]) & 0xFF)  # "between": type .. last body byte
    pkt_all = encode_ultra_packet([0] * 16, 0x10, 1, UltraVariant("16bit", "all"))
    assert pkt_all[-2] == (sum(pkt_all[:-2]) & 0xFF)  # "all": header included


@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: f"{v.packing}-{v.checksum}")
def test_ultra_auto_detects_and_locks(variant: UltraVariant) -> None:
    rng = random.Random(3)
    pkts = [
        encode_ultra_packet([rng.randint(0, 4095) for _ in range(16)], 0x10, 1, variant)
        for _ in range(6)
    ]
    lexer = FiveDTUltraSerialLexer()
    got = lexer.decode(b"".join(pkts))
    assert [g.variant for g in got] == [variant] * 6
    assert lexer.locked == variant
    assert not lexer.counters.get("skipped_bad_checksum")


def test_ultra_pinned_variant_ignores_others() -> None:
    pkt = encode_ultra_packet([5] * 16, 0x10, 1, UltraVariant("12bit", "all"))
    lexer = FiveDTUltraSerialLexer("12bit", "between")
    assert lexer.decode(pkt * 3) == []
    assert lexer.counters["skipped_bad_checksum"] == 3


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    variant=st.sampled_from(VARIANTS),
    auto=st.booleans(),
    body=st.lists(st.tuples(ultra_garbage, values16, st.sampled_from([0x10, 0x11])), max_size=8),
    tail=ultra_garbage,
    cuts=st.lists(st.integers(0, 10_000), max_size=6),
)
def test_ultra_garbage_between_frames_never_costs_or_fakes_a_frame(
    variant, auto, body, tail, cuts
) -> None:
    stream = b"".join(g + encode_ultra_packet(v, t, 7, variant) for g, v, t in body) + tail
    lexer = FiveDTUltraSerialLexer(*(() if auto else (variant.packing, variant.checksum)))
    got = []
    for chunk in _chunks(stream, cuts):
        got += lexer.decode(chunk)
    lexer.accept_pending()  # the line goes quiet at the end
    got += lexer.decode(b"")
    assert [(p.values, p.type_byte) for p in got] == [(tuple(v), t) for _, v, t in body]
    assert lexer.counters["skipped_garbage_bytes"] == sum(len(g) for g, _, _ in body) + len(tail)


@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: f"{v.packing}-{v.checksum}")
def test_ultra_bad_checksum_truncated_info_counted_and_dropped(variant: UltraVariant) -> None:
    good = [encode_ultra_packet([100 + i] * 16, 0x10, 1, variant) for i in range(5)]
    bad_cs = bytearray(good[1])
    bad_cs[-2] ^= 0x01
    info = encode_ultra_packet([0] * 16, 0x90, 1, variant)
    stream = good[0] + bytes(bad_cs) + good[1] + good[2][:11] + good[2] + info + good[3] + good[4]
    pinned = FiveDTUltraSerialLexer(variant.packing, variant.checksum)
    for lexer in (FiveDTUltraSerialLexer(), pinned):
        got = lexer.decode(stream)
        assert [p.values[0] for p in got] == [100, 101, 102, 103, 104]
        assert lexer.counters["skipped_bad_checksum"] == 1
        assert lexer.counters["skipped_truncated"] == 1
        assert lexer.counters["skipped_info"] == 1


def test_ultra_two_gloves_filtered_by_hand_and_type() -> None:
    v = UltraVariant("12bit", "between")
    stream = b"".join(
        encode_ultra_packet([i] * 16, 0x10, 1, v) + encode_ultra_packet([i + 50] * 16, 0x11, 1, v)
        for i in range(4)
    )
    left = FiveDTUltraSerialLexer(hand="left")
    assert [p.values[0] for p in left.decode(stream)] == [50, 51, 52, 53]
    assert left.counters["skipped_other_glove"] == 4
    right = FiveDTUltraSerialLexer(type_byte=0x10)
    assert [p.values[0] for p in right.decode(stream)] == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="hand"):
        FiveDTUltraSerialLexer(hand="both")
    with pytest.raises(ValueError, match="packing"):
        FiveDTUltraSerialLexer(packing="10bit")


# ------------------------------------------------------------------------------- Glove 5
def test_5dt_serial_frame_and_info_round_trip() -> None:
    frame = encode_serial_frame([1, 2, 3, 4, 5, 6, 7])
    assert frame == bytes((0x80, 1, 2, 3, 4, 5, 6, 7, 28))
    assert serial_checksum([200, 100, 0, 0, 0, 0, 0]) == 44
    assert encode_serial_frame([0] * 7, 0x55)[-1] == 0x55
    info = encode_serial_info(right_hand=False, pitch_roll=True, version=(3, 1), name="glove-x")
    assert len(info) == 32 and info[:2] == b"BR"
    assert decode_serial_info(info) == {
        "version": (3, 1),
        "hand": "left",
        "pitch_roll": True,
        "name": "glove-x",
    }
    with pytest.raises(ValueError, match=r"\[0:2\]"):
        decode_serial_info(b"XX" + info[2:])


@pytest.mark.parametrize("tail", [None, 0x55, 0x01, 0x40])
@pytest.mark.parametrize("frame_len", ["auto", "fixed"])
def test_5dt_serial_9_or_10_bytes(tail, frame_len) -> None:
    frames = [encode_serial_frame([i, 2, 3, 4, 5, 128, 128], tail) for i in range(10)]
    fixed = 9 if tail is None else 10
    lexer = FiveDTSerialLexer("auto" if frame_len == "auto" else fixed)
    got = lexer.decode(b"".join(frames))
    lexer.accept_pending()
    got += lexer.decode(b"")
    assert [f.values[0] for f in got] == list(range(10))
    assert lexer.locked == fixed
    assert not lexer.counters.get("skipped_garbage_bytes")
    assert all(f.tail == tail for f in got)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    tail=st.sampled_from([None, 0x55, 0x01]),
    auto=st.booleans(),
    body=st.lists(st.tuples(serial_garbage, values7), max_size=10),
    end=serial_garbage,
    cuts=st.lists(st.integers(0, 10_000), max_size=6),
)
def test_5dt_serial_garbage_between_frames_never_fakes_a_frame(tail, auto, body, end, cuts) -> None:
    # garbage (no header byte in it) may cost the frames whose run it breaks: a 9-byte frame
    # needs the next frame's header (or a quiet line) behind it, and a run needs 3 frames back
    # to back before its first goes out; but every frame out was sent, in order, and a stream
    # without garbage loses nothing
    stream = b"".join(g + encode_serial_frame(v, tail) for g, v in body) + end
    lexer = FiveDTSerialLexer("auto" if auto else (9 if tail is None else 10))
    got = []
    for chunk in _chunks(stream, cuts):
        got += lexer.decode(chunk)
        lexer.accept_pending()  # a quiet line between chunks
        got += lexer.decode(b"")
    sent = [tuple(v) for _, v in body]
    it = iter(sent)
    assert all(any(f.values == s for s in it) for f in got), "a frame out was never sent"
    if not end and not any(g for g, _ in body) and len(body) >= 3:
        assert [f.values for f in got] == sent


def test_5dt_serial_bad_checksum_truncated_and_info_counted() -> None:
    good = [encode_serial_frame([10 + i, 20, 30, 40, 50, 60, 70]) for i in range(5)]
    bad = bytearray(good[1])
    bad[8] ^= 0xFF
    info = encode_serial_info(name="x")
    # (a frame right before the info reply would be dropped: a 9-byte frame needs a header or
    # a quiet line behind it)
    stream = info + good[0] + bytes(bad) + good[1] + good[2][:4] + good[2] + good[3] + good[4]
    lexer = FiveDTSerialLexer(confirm=1)
    got = lexer.decode(stream)
    lexer.accept_pending()
    got += lexer.decode(b"")
    # the frames right behind skipped bytes (the bad one, the cut one) are dropped: bytes that
    # pass an 8-bit sum by chance sit next to the garbage they came from
    assert [f.values[0] for f in got] == [10, 13, 14]
    assert lexer.counters["skipped_unconfirmed"] == 2
    assert lexer.counters["skipped_bad_checksum"] == 1
    assert lexer.counters["skipped_truncated"] == 1
    assert lexer.counters["skipped_info"] == 1
    assert lexer.infos[0]["name"] == "x"


def test_5dt_serial_lenient_accepts_structurally_sound_frames_only() -> None:
    frames = [bytearray(encode_serial_frame([i, 1, 2, 3, 4, 5, 6])) for i in range(4)]
    frames[1][8] ^= 0x0F  # checksum off, but framed by headers on both sides
    stream = b"".join(bytes(f) for f in frames)
    strict = FiveDTSerialLexer(9, confirm=1)
    # frame 2 sits right behind the skipped bad one: dropped (see the lexer's _emit)
    assert [f.values[0] for f in strict.decode(stream)] == [0]
    strict.accept_pending()  # the last frame ends the stream: the quiet line confirms it
    assert [f.values[0] for f in strict.decode(b"")] == [3]
    lenient = FiveDTSerialLexer(9, lenient=True, confirm=1)
    got = lenient.decode(stream)
    lenient.accept_pending()
    got += lenient.decode(b"")
    assert [f.values[0] for f in got] == [0, 1, 2, 3]
    assert [f.checksum_ok for f in got] == [True, False, True, True]
    assert lenient.counters["bad_checksum_accepted"] == 1
    with pytest.raises(ValueError, match="frame_len"):
        FiveDTSerialLexer(8)


@settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    variant=st.sampled_from(VARIANTS),
    auto=st.booleans(),
    body=st.lists(st.tuples(st.binary(max_size=40), values16), min_size=1, max_size=6),
    cut=st.integers(1, 36),
)
def test_ultra_any_garbage_and_truncation_lose_no_valid_packet(variant, auto, body, cut) -> None:
    # garbage may hold '<' and '>', and a cut-short packet precedes every valid one: each valid
    # packet must still come out, in order, and every packet that comes out must have been sent
    # whole. (An impostor needs trailer and checksum to line up, 1 in 65536: derandomized, so
    # the examples are fixed and the test cannot flake on such odds.)
    packets = [encode_ultra_packet(v, 0x10, 7, variant) for _, v in body]
    parts = []
    for k, (g, _) in enumerate(body):
        before = packets[k - 1]
        parts += [g, before[: min(cut, len(before) - 1)], packets[k]]
    stream = b"".join(parts)
    lexer = FiveDTUltraSerialLexer(*(() if auto else (variant.packing, variant.checksum)))
    got = lexer.decode(stream)
    lexer.accept_pending()
    got += lexer.decode(b"")
    sent = [tuple(v) for _, v in body]
    it = iter(p.values for p in got)
    assert all(any(x == s for x in it) for s in sent), "a valid packet was lost"
    assert all(
        encode_ultra_packet(p.values, p.type_byte, p.version, p.variant) in stream for p in got
    )


@settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    tail=st.sampled_from([None, 0x55]),
    body=st.lists(st.tuples(st.binary(max_size=30), values7), min_size=1, max_size=8),
    cut=st.integers(1, 8),
)
def test_5dt_serial_any_garbage_and_truncation_every_frame_out_was_sent(tail, body, cut) -> None:
    # with an 8-bit checksum an impostor is a 1-in-256 event, so losing no frame cannot be
    # promised for arbitrary garbage (see fivedt_lexers); what must hold: the stream never
    # wedges (the last frame, after clean bytes, comes out) and no frame is made of bytes
    # that were never a frame's
    frames = [encode_serial_frame(v, tail) for _, v in body]
    parts = []
    for k, (g, _) in enumerate(body):
        parts += [g, frames[k - 1][:cut], frames[k]]
    stream = b"".join(parts) + b"".join(frames[-1:] * 3)  # a clean run at the end
    lexer = FiveDTSerialLexer(9 if tail is None else 10)
    got = lexer.decode(stream)
    lexer.accept_pending()
    got += lexer.decode(b"")
    assert [f.values for f in got[-3:]] == [tuple(body[-1][1])] * 3
    assert all(encode_serial_frame(f.values, f.tail) in stream for f in got if f.checksum_ok)
