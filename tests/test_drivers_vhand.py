"""DG5 VHand 3.0: codec against BioKom's layouts, resync properties, and the driver against its fake
on a real pty (handshake, streaming, every fault, unplug, replug)."""

from __future__ import annotations

import time

import pytest
from helpers_drivers import assert_consecutive, read_frames, read_until_error, sent_by_counter
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gloved.drivers import registry
from gloved.drivers.errors import GloveLost, GloveStalled, ProbeFailed
from gloved.drivers.fake import FakeGlove
from gloved.drivers.transport import open_serial
from gloved.drivers.vhand import (
    MODE_LEN,
    SOF,
    VHandFake,
    VHandGlove,
    VHandLexer,
    crc,
    decode_id_reply,
    decode_sampling,
    encode_get_id,
    encode_id_reply,
    encode_sampling,
    encode_start,
    encode_stop,
    probe_dg5_vhand,
    sniff_dg5_vhand,
)

# --- codec ------------------------------------------------------------------------------------


def test_command_bytes_follow_the_rule_and_match_biokom_where_it_does():
    # BioKom's stop frame obeys the rule: 24 0B 02 31 23
    assert encode_stop() == bytes.fromhex("240b023123")
    # GET_ID: BioKom sends CRC 0x50; the rule gives 0x32
    assert encode_get_id() == bytes.fromhex("240c023223")
    # start: the rule gives 0x31 + mode (BioKom leaves the mode byte out of its sum)
    assert encode_start(1) == bytes.fromhex("240a03013223")
    assert encode_start(5)[4] == 0x31 + 5
    assert encode_start(9) == encode_start(0)  # any other value is sent as 0


@pytest.mark.parametrize("mode", sorted(MODE_LEN))
def test_sampling_frame_lengths_and_round_trip(mode):
    frame = encode_sampling(
        mode,
        0x0001,
        0xDEADBEEF,
        fingers=(0, 1000, 1500, 65535, 7),
        quaternion=(32768, -1, 2**31 - 1, -(2**31)),
        imu=(-32768, 32767, 0, 1, -1, 2, 3, 4, -16500),
        status=0x0510,
    )
    assert frame[0] == SOF and frame[-1] == 0x23 and frame[1] == 0x0A
    assert frame[2] == MODE_LEN[mode] and len(frame) == MODE_LEN[mode] + 3
    assert frame[-2] == crc(frame[:-2])
    fields = decode_sampling(frame)
    assert (fields["mode"], fields["glove_id"], fields["clock"], fields["status"]) == (
        mode,
        1,
        0xDEADBEEF,
        0x0510,
    )
    if mode in (1, 3, 5):
        assert fields["fingers"] == (0, 1000, 1500, 65535, 7)  # never clamped
    else:
        assert "fingers" not in fields
    if mode in (1, 2):
        assert fields["quaternion"] == (1.0, -1 / 32768, (2**31 - 1) / 32768, -(2**31) / 32768)
    if mode in (3, 4):
        assert fields["imu"]["gyro"] == (-32768, 32767, 0)
        assert fields["imu"]["accel"] == (3, 4, -16500)


def test_frame_sizes_match_the_captures():
    # BioKom's layouts: frame bytes 14, 40, 30, 42, 32, 24 for modes 0..5
    assert {m: n + 3 for m, n in MODE_LEN.items()} == {0: 14, 1: 40, 2: 30, 3: 42, 4: 32, 5: 24}


def test_id_reply_round_trip_and_longer_replies():
    frame = encode_id_reply(
        2, 1, 0xBEEF, (192, 168, 1, 7), (255, 255, 255, 0), (192, 168, 1, 1), True
    )
    assert len(frame) == 22 and frame[2] == 19
    info = decode_id_reply(frame)
    assert info == {
        "device_type": "wifi",
        "microcontroller": "X32",
        "glove_id": 0xBEEF,
        "ip": "192.168.1.7",
        "netmask": "255.255.255.0",
        "gateway": "192.168.1.1",
        "dhcp": True,
        "id_extra": "",
    }
    lexer = VHandLexer()
    lexer.feed(encode_id_reply(glove_id=3, extra=b"\x01\x02\x03"))
    assert lexer.pop() is None and lexer.id_replies[0]["glove_id"] == 3
    assert lexer.id_replies[0]["id_extra"] == "010203"


def test_lexer_drops_bad_frames_counts_them_and_keeps_the_next():
    good = [encode_sampling(1, 1, k, fingers=(k, 2, 3, 4, 5)) for k in range(4)]
    bad_crc = bytearray(good[1])
    bad_crc[-2] ^= 0xFF
    stream = (
        b"\x00\x24junk"
        + good[0]
        + bytes(bad_crc)
        + good[1][:17]
        + good[2]
        + encode_sampling(2, 1, 99)
        + b"$"
        + good[3]
    )
    lexer = VHandLexer()
    for i in range(0, len(stream), 7):  # any chunking
        lexer.feed(stream[i : i + 7])
    frames = lexer.pop_all()
    assert [f["device_seq"] for f in frames] == [0, 2, 3]
    assert lexer.counters["skipped_bad_checksum"] >= 1
    assert lexer.counters["skipped_no_fingers"] == 1


def _frames_strategy():
    return st.lists(
        st.tuples(
            st.sampled_from((1, 3, 5)),
            st.integers(0, 2**32 - 1),
            st.tuples(*[st.integers(0, 65535)] * 5),
        ),
        min_size=1,
        max_size=8,
    )


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames=_frames_strategy(), garbage=st.lists(st.binary(max_size=60), min_size=9, max_size=9))
def test_property_garbage_without_sof_never_costs_or_fakes_a_frame(frames, garbage):
    garbage = [g.replace(b"$", b"") for g in garbage]
    encoded = [encode_sampling(m, 1, c, fingers=f) for m, c, f in frames]
    stream = garbage[0] + b"".join(e + g for e, g in zip(encoded, garbage[1:], strict=False))
    lexer = VHandLexer()
    lexer.feed(stream)
    got = lexer.pop_all()
    assert [(f["device_seq"], f["raw"]) for f in got] == [
        (c, tuple(float(v) for v in f)) for _m, c, f in frames
    ]


@settings(max_examples=150, deadline=None)
@given(
    frames=_frames_strategy(),
    garbage=st.lists(st.binary(max_size=60), min_size=9, max_size=9),
    cut=st.integers(1, 39),
)
def test_property_any_garbage_and_truncation_lose_no_valid_frame(frames, garbage, cut):
    # garbage may hold '$' and a truncated frame precedes every valid one: each valid frame
    # must still come out, in order, and every frame that comes out must be one sent whole
    encoded = [encode_sampling(m, 1, c, fingers=f) for m, c, f in frames]
    parts = []
    for k, (e, g) in enumerate(zip(encoded, garbage, strict=False)):
        cut_from = encoded[k - 1]  # a cut-short copy of a different frame (k = 0: the last)
        parts += [g, cut_from[: min(cut, len(cut_from) - 1)], e]
    stream = b"".join(parts)
    lexer = VHandLexer()
    lexer.feed(stream)
    got = [
        encode_sampling(f["extras"]["mode"], 1, f["device_seq"], fingers=[int(v) for v in f["raw"]])
        for f in lexer.pop_all()
    ]
    it = iter(got)
    assert all(any(x == e for x in it) for e in encoded), "a valid frame was lost"
    assert all(g in stream for g in got)


def test_sniff_recognises_a_running_stream():
    data = b"xx" + b"".join(encode_sampling(1, 9, k) for k in range(3))
    ident = sniff_dg5_vhand(data)
    assert ident is not None and ident.protocol == "dg5-vhand" and ident.serial == "0009"
    assert sniff_dg5_vhand(b"A512B300C2D4E5F511G511P0\n") is None


# --- driver against the fake, on a pty ---------------------------------------------------------


def test_handshake_reads_id_and_streams_mode1_at_100hz():
    with (
        FakeGlove(VHandFake(glove_id=0x1234), rate_hz=100) as fake,
        registry.open_glove(fake.path, "dg5-vhand", stall_timeout_s=1.0) as glove,
    ):
        info = glove.start()
        assert info.protocol == info.glove_type == "dg5-vhand"
        assert info.serial == "1234" and info.details["device_type"] == "usb"
        assert (info.raw_min, info.raw_max) == (0.0, 1000.0)
        frames = read_frames(glove, 30)
        assert len(frames) == 30
        assert_consecutive([f.device_seq for f in frames])
        assert [f.seq for f in frames] == list(range(30))
        sent = sent_by_counter(fake, frames[-1].device_seq)
        for f in frames:
            assert f.raw == sent[f.device_seq]
            assert abs(sum(q * q for q in f.extras["quaternion"]) - 1) < 1e-3
        assert fake.protocol.commands_seen[:2] == [encode_get_id(), encode_start(1)]


@pytest.mark.parametrize("mode", [3, 5])
def test_modes_3_and_5_decode(mode):
    with FakeGlove(VHandFake(), rate_hz=200) as fake, VHandGlove(fake.path, mode=mode) as glove:
        glove.start()
        frames = read_frames(glove, 10)
        assert all(f.extras["mode"] == mode for f in frames)
        assert ("imu" in frames[0].extras) == (mode == 3)
        if mode == 3:
            assert frames[0].extras["imu"]["accel"][2] == -16500


def test_modes_without_fingers_are_refused():
    with pytest.raises(ValueError, match="1, 3 or 5"):
        VHandGlove("loop://", mode=2)


def test_2khz_stream_loses_nothing():
    with FakeGlove(VHandFake(), rate_hz=2000) as fake, VHandGlove(fake.path) as glove:
        glove.start()
        frames = read_frames(glove, 1000)
        assert len(frames) == 1000
        assert_consecutive([f.device_seq for f in frames])


def test_every_fault_kind_is_skipped_and_counted():
    with FakeGlove(VHandFake(), rate_hz=500) as fake, VHandGlove(fake.path) as glove:
        glove.start()
        read_frames(glove, 5)
        for _ in range(3):
            fake.garbage(200)
            fake.truncated()
            fake.bad_checksum()  # alternates the two wrong-CRC variants
        frames = read_frames(glove, 100)
        assert len(frames) == 100
        assert_consecutive([f.device_seq for f in frames])
        assert glove.counters["skipped_bad_checksum"] >= 3
        assert fake.counters["bad_checksum"] == fake.counters["truncated"] == 3
        assert glove.counters["skipped_garbage_bytes"] >= 600


def test_jitter_and_late_bursts_lose_nothing():
    with FakeGlove(VHandFake(), rate_hz=1000, jitter=0.5) as fake, VHandGlove(fake.path) as g:
        g.start()
        first = read_frames(g, 50)
        time.sleep(0.1)  # the reader falls behind: frames queue in the pty, none is dropped
        rest = read_frames(g, 300)
        assert_consecutive([f.device_seq for f in first + rest])


def test_stall_raises_glove_stalled_then_recovers():
    with (
        FakeGlove(VHandFake(), rate_hz=200) as fake,
        VHandGlove(fake.path, stall_timeout_s=0.3) as glove,
    ):
        glove.start()
        read_frames(glove, 5)
        fake.stall(1.5)  # five stall timeouts: room for a loaded box
        read_until_error(glove, GloveStalled, within_s=1.5)
        # the port is still good: frames come back after the stall (GloveStalled is raised
        # once per stall timeout until the glove speaks again)
        frames = read_frames(glove, 5, timeout_s=6.0, poll_s=0.1, through_stalls=True)
        assert len(frames) == 5


def test_unplug_is_glove_lost_within_the_stall_timeout_and_replug_works():
    paths = []
    with FakeGlove(VHandFake(glove_id=5), rate_hz=100, on_replug=paths.append) as fake:
        glove = VHandGlove(fake.path, stall_timeout_s=1.0)
        try:
            glove.start()
            read_frames(glove, 3)
            old = fake.path
            fake.unplug()
            # GloveLost, not GloveStalled: so within the 1 s stall timeout
            read_until_error(glove, GloveLost, within_s=5.0)
        finally:
            glove.close()
        new = fake.replug()
        assert new != old and paths == [new] and fake.epoch == 1
        with pytest.raises(GloveLost):
            VHandGlove(old)  # the old port is gone
        with VHandGlove(new) as again:
            assert again.start().serial == "0005"
            frames = read_frames(again, 5)
            assert_consecutive([f.device_seq for f in frames])


def test_muted_glove_fails_the_handshake():
    with FakeGlove(VHandFake(), rate_hz=100) as fake:
        fake.mute()
        with VHandGlove(fake.path, probe_timeout_s=0.5) as glove, pytest.raises(ProbeFailed):
            glove.start()


def test_running_stream_is_stopped_and_drained_before_get_id():
    with FakeGlove(VHandFake(glove_id=2), rate_hz=500) as fake:
        # a previous session left the glove streaming
        first = VHandGlove(fake.path)
        first.start()
        read_frames(first, 3)
        first.transport.close()  # no stop sent: it keeps streaming
        with VHandGlove(fake.path) as glove:
            assert glove.start().details["id_reply"] is True
            assert encode_stop() in fake.protocol.commands_seen
            assert len(read_frames(glove, 20)) == 20


def test_muted_but_streaming_glove_is_accepted_without_id():
    with FakeGlove(VHandFake(), rate_hz=200) as fake:
        first = VHandGlove(fake.path)
        first.start()
        read_frames(first, 3)
        first.transport.close()
        fake.mute()
        with VHandGlove(fake.path, probe_timeout_s=0.4) as glove:
            info = glove.start()
            assert info.details["id_reply"] is False and info.serial == fake.path
            assert len(read_frames(glove, 10)) == 10


def test_fake_accepts_biokom_command_crcs():
    with FakeGlove(VHandFake(glove_id=4), rate_hz=200) as fake:
        t = open_serial(fake.path)
        try:
            t.write(bytes.fromhex("240c025023"))  # BioKom's GET_ID, CRC 0x50
            lexer = VHandLexer()
            end = time.monotonic_ns() + 2_000_000_000
            while not lexer.id_replies and time.monotonic_ns() < end:
                lexer.feed(t.read(end))
                lexer.pop()
            assert lexer.id_replies[0]["glove_id"] == 4
            t.write(bytes.fromhex("240a03013123"))  # BioKom's start, CRC without the mode
            assert fake.wait_frames(5, 2.0)
        finally:
            t.close()


def test_probe_identifies_and_leaves_the_glove_stopped():
    with FakeGlove(VHandFake(glove_id=0x42), rate_hz=200) as fake:
        t = open_serial(fake.path)
        try:
            ident = probe_dg5_vhand(t, timeout_s=1.0)
        finally:
            t.close()
        assert ident is not None and ident.serial == "0042"
        assert not fake.protocol.streaming
    with FakeGlove(VHandFake(), rate_hz=200) as fake:
        fake.mute()
        t = open_serial(fake.path)
        try:
            assert probe_dg5_vhand(t, timeout_s=0.3) is None
        finally:
            t.close()
