"""LucidGloves / OpenGloves: line codecs, max-value guess, resync properties, and the driver
against its fake firmware on a real pty (host replies, force-feedback pacing, faults)."""

from __future__ import annotations

import random
import time

import pytest
from helpers_drivers import assert_consecutive, read_frames, read_until_error, sent_by_counter
from hypothesis import given, settings
from hypothesis import strategies as st

from gloved.drivers.errors import GloveLost, GloveStalled, ProbeFailed
from gloved.drivers.fake import FakeGlove
from gloved.drivers.lucidgloves import (
    REVISE_AFTER,
    LucidFake,
    LucidGlove,
    LucidLexer,
    encode_alpha,
    encode_legacy,
    guess_max_value,
    sniff_lucidgloves,
)


def lex(data: bytes, **kw):
    lexer = LucidLexer(**kw)
    lexer.feed(data)
    return lexer, lexer.pop_all()


def joy_counts(frames):
    return [f.extras["joystick"][0] for f in frames]


# --- codecs -----------------------------------------------------------------------------------


def test_alpha_line_as_the_firmware_writes_it():
    line = encode_alpha(
        (0, 100, 600, 1023, 5), (511, 511), 154, ["trigger", "grab"], splay=(1, 2, 3, 4, 5)
    )
    assert line == b"A0B100C600D1023E5F511G511P154IL(AB)1(BB)2(CB)3(DB)4(EB)5\n"
    _, [f] = lex(line)
    assert f["raw"] == (0.0, 100.0, 600.0, 1023.0, 5.0)
    ex = f["extras"]
    assert ex["format"] == "alpha" and ex["joystick"] == (511, 511) and ex["trigger"] == 154
    assert ex["buttons"]["trigger"] and ex["buttons"]["grab"] and not ex["buttons"]["pinch"]
    assert ex["splay"] == (1, 2, 3, 4, 5)


def test_all_buttons_and_valueless_keys():
    _, [f] = lex(b"A1B2C3D4E5F6G7P0HIJKLMNO\n")
    assert all(f["extras"]["buttons"].values())


def test_per_joint_keys_and_info_keys():
    lexer, frames = lex(b"(ZV)3(ZG)1(ZH)0\n(AAA)10(AAB)20(AAC)30(AAD)40B5C5D5E5\n")
    assert lexer.counters["skipped_info"] == 1 and lexer.info_keys == {"ZV": 3, "ZG": 1, "ZH": 0}
    [f] = frames
    assert f["raw"][0] == 25.0  # a finger sent only as joints: their mean
    assert f["extras"]["joints"] == {0: {0: 10, 1: 20, 2: 30, 3: 40}}


def test_legacy_line():
    line = encode_legacy((1, 2, 3, 4, 5), (511, 512), ["a", "pinch"])
    assert line == b"1&2&3&4&5&511&512&0&0&1&0&0&1\n"
    _, [f] = lex(line)
    assert f["raw"] == (1.0, 2.0, 3.0, 4.0, 5.0) and f["extras"]["format"] == "legacy"
    assert f["extras"]["buttons"] == {
        "joy_click": False,
        "trigger": False,
        "a": True,
        "b": False,
        "grab": False,
        "pinch": True,
    }


@pytest.mark.parametrize(
    "line,kind",
    [
        (b"hello world\n", "skipped_bad_line"),  # no key at all
        (b"Q7R8\n", "skipped_bad_line"),  # unknown keys only
        (b"A1B2C3D4\n", "skipped_bad_line"),  # a finger missing
        (b"A1B2xC3D4E5\n", "skipped_bad_line"),  # a byte that is neither key nor digit
        (b"1&2&3\n", "skipped_bad_line"),  # legacy needs 13
        (b"1&2&3&4&5&6&7&8&9&10&11&12&x\n", "skipped_bad_line"),
    ],
)
def test_rejected_lines(line, kind):
    lexer, frames = lex(line + b"A1B2C3D4E5\n")
    assert len(frames) == 1 and frames[0]["raw"] == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert lexer.counters[kind] == 1


def test_truncated_line_glued_to_the_next_costs_nothing():
    lexer, frames = lex(b"A12B3" + b"A1B2C3D4E5F511G511P0\n")
    assert [f["raw"] for f in frames] == [(1.0, 2.0, 3.0, 4.0, 5.0)]
    assert lexer.counters["skipped_truncated"] == 1
    _, frames = lex(b"\x01\x02junk" + b"A1B2C3D4E5\n")  # junk before the line's A
    assert len(frames) == 1


def test_max_value_guess():
    assert guess_max_value({"F": 511, "G": 511}, None)[0] == 1023
    assert guess_max_value({"F": 2047, "G": 2047}, None)[0] == 4095
    assert guess_max_value({"A": 3000}, 1023)[0] == 1023  # one line never revises it
    assert guess_max_value({"A": 10}, 4095)[0] == 4095  # never lowered
    # a sustained run of lines above 10 bits (a bent hand on a 12-bit board) revises it
    bent = b"A3000B2C3D4E5F500G500P0\n"
    lexer, frames = lex(b"A1B2C3D4E5F500G500P0\n" + bent * (REVISE_AFTER - 1))
    assert lexer.max_value == 1023 and lexer.counters["max_value_revised"] == 0
    # until then a finger above the full scale is a corrupt line: refused, never a frame
    assert len(frames) == 1 and lexer.counters["skipped_out_of_range"] == REVISE_AFTER - 1
    lexer.feed(bent)
    assert [f["raw"][0] for f in lexer.pop_all()] == [3000.0]  # revised: read as sent
    assert lexer.max_value == 4095 and lexer.counters["max_value_revised"] == 1
    assert "in a row" in lexer.max_reason
    lexer, _ = lex(b"A1B2C3D4E5P1024\n" * 60)  # P reaches MAX + 1: no evidence
    assert lexer.max_value == 1023
    lexer, frames = lex(bent * 60, max_value=1023)
    assert lexer.max_value == 1023  # configured: fixed
    assert frames == [] and lexer.counters["skipped_out_of_range"] == 60


#: one good line of a 10-bit board (blank joystick at 511), and what a bad link makes of it
GOOD = b"A400B500C600D700E800F511G511P0\n"
POISON = [
    b"A4000B500C600D700E800F511G511P0\n",  # an extra digit
    b"A400B500C600D700E8000F511G511P0\n",
    b"A400B500C600D700E800F5111G511P0\n",  # an extra digit in the joystick
    b"A400B5C600D700E800F511G511P0\n",  # lost bytes
    b"A400B500C600D700E800F51G511P0\n",
    b"A400B500C6000D700E800F511G5\n",  # lost bytes and an extra digit
    b"A400B500C600D700E800F511G511P0xx9999\n",  # a rejected line
    b"A400B500C600D7?00E800F511G511P0\n",
    b"(AB)4095A400B500C600D700E800F511G511P0\n",  # an impossible splay value
    b"1023&4000&600&700&800&511&511&0&0&0&0&0&0\n",  # a legacy line
]


@pytest.mark.parametrize("bad", POISON)
def test_one_bad_line_never_changes_the_full_scale_of_later_frames(bad: bytes) -> None:
    """A lost byte, an extra digit or a rejected line costs at most that line: the full scale
    (and so the meaning of every later frame) stays 1023."""
    lexer, frames = lex(GOOD * 3 + bad + GOOD * 100)
    assert lexer.max_value == 1023 and lexer.counters["max_value_revised"] == 0
    later = frames[-100:]
    assert all(f["raw"] == (400.0, 500.0, 600.0, 700.0, 800.0) for f in later)
    assert all(f["extras"]["max_value"] == 1023 for f in later)
    # many bad lines scattered between good ones: the same
    lexer, _ = lex((GOOD * 3 + bad) * 200)
    assert lexer.max_value == 1023


def test_the_fakes_garbage_has_letters_and_digits_and_never_poisons() -> None:
    """The fault injection can produce what a noisy link produces (keys and digits), and a
    stream full of it keeps the 10-bit full scale."""
    alphabet = set(LucidFake.garbage_alphabet)
    assert set(b"ABCDEFGPZ0123456789()&") <= alphabet and b"\n"[0] not in alphabet
    rng = random.Random(7)
    proto = LucidFake(max_value=1023)
    data = b"".join(GOOD + proto.garbage(rng.randint(1, 64), rng) for _ in range(500))
    lexer, frames = lex(data)
    assert lexer.max_value == 1023
    assert sum(f["raw"] == (400.0, 500.0, 600.0, 700.0, 800.0) for f in frames) >= 499


def test_sniff():
    sniff = sniff_lucidgloves
    assert sniff(b"5B3\nA1B2C3D4E5F511G511P0\n") is not None
    assert sniff(b"A1B2C3D4E5F511G511P0\n") is not None  # the first line right after boot
    assert sniff(b"3B4C5D6E7F511G511P0\nA1B2") is None  # a line cut at the front; a partial
    assert sniff(b"(AAA)1(BAA)2(CAA)3(DAA)4(EAA)5\n") is None  # joints only: not a clean line
    assert sniff(b"partial\n1&2&3&4&5&6&7&8&9&10&11&12&13\n") is None  # one legacy line: weak
    assert sniff(b"\n" + encode_legacy((1,) * 5, (1, 1), []) * 2) is not None
    assert sniff(b"$\x0a\x25garbage\n\x00\x01\n") is None


_curls = st.tuples(*[st.integers(0, 4095)] * 5)
#: garbage that cannot be read as keys or values (the fake's own garbage can: see above)
_NOT_LINE = bytes(
    b
    for b in LucidFake.garbage_alphabet
    if not (0x41 <= b <= 0x5A or 0x30 <= b <= 0x39) and b not in b"()&"
)
_garbage_bytes = st.binary(max_size=40).map(lambda b: bytes(c for c in b if c in _NOT_LINE))


@settings(max_examples=150, deadline=None)
@given(
    lines=st.lists(st.tuples(_curls, st.booleans()), min_size=1, max_size=8),
    garbage=st.lists(_garbage_bytes, min_size=9, max_size=9),
    newline_after=st.lists(st.booleans(), min_size=9, max_size=9),
)
def test_property_garbage_between_lines_never_costs_or_fakes_a_line(lines, garbage, newline_after):
    # garbage with or without its own line end, before each valid line
    encoded = [
        encode_alpha(c, (2047, 2047), 0) if alpha else encode_legacy(c, (2047, 2047), [])
        for c, alpha in lines
    ]
    stream = b"\n"
    for e, g, nl in zip(encoded, garbage, newline_after, strict=False):
        # glued garbage (no \n) before a legacy line would corrupt it: only alpha can resync
        stream += g + (b"\n" if nl or not e.startswith(b"A") else b"") + e
    _, frames = lex(stream)
    assert [f["raw"] for f in frames] == [tuple(float(v) for v in c) for c, _ in lines]


@settings(max_examples=150, deadline=None)
@given(
    lines=st.lists(st.tuples(_curls, st.booleans(), st.booleans()), min_size=2, max_size=8),
    cut=st.integers(1, 300),
)
def test_property_truncated_alpha_lines_lose_no_following_line(lines, cut):
    # each valid line is preceded by a cut-short copy of a DIFFERENT line (with or without
    # splay and per-joint keys): the glued result must decode to the valid line exactly
    encoded = [
        encode_alpha(
            c,
            (k, 2047),
            0,
            splay=[7] * 5 if sp else None,
            joints=[[v] * 4 for v in c] if jo else None,
        )
        for k, (c, sp, jo) in enumerate(lines)
    ]
    stream = b"".join(
        encoded[k - 1][: min(cut, len(encoded[k - 1]) - 2)] + encoded[k]
        for k in range(1, len(encoded))
    )
    _, frames = lex(stream, max_value=4095)  # 12-bit curls; the joystick is no blank one
    assert [(f["raw"], f["extras"]["joystick"][0]) for f in frames] == [
        (tuple(float(v) for v in c), k) for k, (c, _, _) in enumerate(lines) if k > 0
    ]


# --- driver against the fake firmware ----------------------------------------------------------


def test_100hz_with_force_feedback_firmware_and_host_replies():
    with (
        FakeGlove(LucidFake(counter_in_joystick=True), rate_hz=100) as fake,
        LucidGlove(fake.path, serial="L1", hand="left") as glove,
    ):
        info = glove.start()
        assert (info.protocol, info.glove_type, info.serial, info.hand) == (
            "lucidgloves",
            "lucidgloves",
            "L1",
            "left",
        )
        assert info.details["format"] == "alpha" and info.raw_max == 1023.0
        assert glove.full_scale == 1023.0
        frames = read_frames(glove, 50)
        assert len(frames) == 50  # at 100 Hz: the firmware never waited its 1 s
        assert_consecutive(joy_counts(frames))
        assert fake.counters["reply_timeouts"] == 0
        sent = sent_by_counter(fake, joy_counts(frames)[-1])
        assert all(f.raw == sent[f.extras["joystick"][0]] for f in frames)


def test_without_host_replies_the_firmware_slows_to_one_line_per_second():
    with (
        FakeGlove(LucidFake(), rate_hz=200) as fake,
        LucidGlove(fake.path, host_reply=False, reset_settle_s=0.1, reset_timeout_s=2.5) as glove,
    ):
        glove.start()
        # read for 2.2 s: the firmware waits out its 1 s for a reply after every line, so a
        # handful of lines come (not the 440 of 200 Hz); a loaded box can only make it fewer
        frames = read_frames(glove, 100, timeout_s=2.2, through_stalls=True)
        assert 2 <= len(frames) <= 4
        assert fake.counters["reply_timeouts"] >= 1


def test_force_feedback_line_reaches_the_glove():
    with FakeGlove(LucidFake(), rate_hz=200) as fake, LucidGlove(fake.path) as glove:
        glove.start()
        glove.set_force_feedback((0, 250, 500, 750, 1000))
        read_frames(glove, 5)
        deadline = time.monotonic() + 2
        while fake.protocol.force_feedback is None and time.monotonic() < deadline:
            glove.read(0.1)
        assert fake.protocol.force_feedback == (0, 250, 500, 750, 1000)
        with pytest.raises(ValueError):
            glove.set_force_feedback((0, 0, 0, 0, 1001))


@pytest.mark.parametrize("encoding", ["alpha", "legacy"])
def test_2khz_stream_loses_nothing(encoding):
    proto = LucidFake(
        counter_in_joystick=True, force_feedback=False, encoding=encoding, max_value=4095
    )
    with FakeGlove(proto, rate_hz=2000) as fake, LucidGlove(fake.path) as glove:
        glove.start()
        frames = read_frames(glove, 1000)
        assert len(frames) == 1000
        assert_consecutive(joy_counts(frames))
        assert frames[-1].extras["max_value"] == 4095
        assert glove.full_scale == 4095.0  # the driver reports the board's ANALOG_MAX


@pytest.mark.parametrize("encoding", ["alpha", "legacy"])
def test_every_fault_kind_is_skipped_and_counted(encoding):
    proto = LucidFake(counter_in_joystick=True, encoding=encoding, splay=True)
    with FakeGlove(proto, rate_hz=500) as fake, LucidGlove(fake.path) as glove:
        glove.start()
        read_frames(glove, 5)
        for _ in range(3):
            fake.garbage(100)
            fake.truncated()
            fake.bad_checksum()
        frames = read_frames(glove, 100)
        assert len(frames) == 100
        assert_consecutive(joy_counts(frames))
        assert glove.counters["skipped_bad_line"] >= 3
        assert fake.counters["truncated"] == fake.counters["bad_checksum"] == 3


def test_joints_and_splay_from_the_fake():
    with (
        FakeGlove(LucidFake(joints=True, splay=True, force_feedback=False), rate_hz=200) as fake,
        LucidGlove(fake.path) as glove,
    ):
        glove.start()
        f = read_frames(glove, 3)[-1]
        assert set(f.extras["joints"]) == {0, 1, 2, 3, 4} and f.extras["splay"] == (511,) * 5


def test_silent_port_fails_the_handshake():
    with FakeGlove(LucidFake(), rate_hz=100) as fake:
        fake.stall(5.0)
        with (
            LucidGlove(fake.path, reset_settle_s=0.1, reset_timeout_s=0.4) as glove,
            pytest.raises(ProbeFailed, match="no valid LucidGloves line"),
        ):
            glove.start()


def test_unplug_is_glove_lost_and_replug_streams_again():
    with FakeGlove(LucidFake(counter_in_joystick=True, force_feedback=False), rate_hz=200) as fake:
        glove = LucidGlove(fake.path, stall_timeout_s=1.0)
        try:
            glove.start()
            read_frames(glove, 3)
            fake.unplug()
            # GloveLost, not GloveStalled: so within the 1 s stall timeout
            read_until_error(glove, GloveLost, within_s=5.0)
        finally:
            glove.close()
        with LucidGlove(fake.replug()) as again:
            again.start()
            assert_consecutive(joy_counts(read_frames(again, 10)))


def test_stall_is_glove_stalled_and_a_muted_firmware_stops_hearing_replies():
    with (
        FakeGlove(LucidFake(counter_in_joystick=True), rate_hz=200) as fake,
        LucidGlove(fake.path, stall_timeout_s=0.3) as glove,
    ):
        glove.start()
        read_frames(glove, 5)
        fake.stall(1.5)  # five stall timeouts: room for a loaded box
        read_until_error(glove, GloveStalled, within_s=1.5)
        fake.mute()  # the firmware's serial reader hangs: it waits out its 1 s each line
        frames = read_frames(glove, 2, timeout_s=6.0, poll_s=0.1, through_stalls=True)
        assert len(frames) == 2 and fake.counters["reply_timeouts"] >= 1
        fake.unmute()
        frames = read_frames(glove, 20, timeout_s=5.0, poll_s=0.1, through_stalls=True)
        assert len(frames) == 20
        assert_consecutive(joy_counts(frames))
        assert glove.counters["nudges"] >= 1  # the driver's empty line released the firmware
