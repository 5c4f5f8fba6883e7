"""5DT serial drivers against their fake gloves on real ptys (drivers.fake.FakeGlove)."""

from __future__ import annotations

import contextlib
import time

import numpy as np
import pytest
from helpers_drivers import read_frames, read_until_error

from gloved.drivers import registry
from gloved.drivers.errors import GloveLost, GloveStalled, ProbeFailed
from gloved.drivers.fake import FakeGlove
from gloved.drivers.fivedt_lexers import FiveDTSerialLexer
from gloved.drivers.fivedt_serial import (
    FiveDTSerialFake,
    FiveDTSerialGlove,
    FiveDTUltraSerialFake,
    FiveDTUltraSerialGlove,
    probe_5dt_serial,
    probe_5dt_ultra_serial,
    sniff_5dt_ultra_serial,
)
from gloved.drivers.motion import Motion
from gloved.drivers.transport import open_serial
from gloved.testing import spawn


def assert_no_frame_lost(frames, fake: FakeGlove, glove=None) -> None:
    """The frames read are a gap-free run of the valid frames the fake sent on its current pty
    (since the last replug), values exact. ``glove``: read on while waiting for the fake's log
    (the fake logs a burst once its write returned, and a full pty holds the write up)."""
    got = [f.raw for f in frames]
    assert got, "no frame read"
    end = time.monotonic() + 5.0
    while True:  # the fake logs a frame just after writing it: let the log catch up
        sent = [s.raw for s in fake.sent_frames() if s.epoch == fake.epoch]  # this pty's
        start = sent.index(got[0]) if got[0] in sent else -1
        if (start >= 0 and len(sent) - start >= len(got)) or time.monotonic() > end:
            break
        if glove is not None:
            with contextlib.suppress(GloveStalled):
                glove.read(0.01)
        else:
            time.sleep(0.01)
    assert got == sent[start : start + len(got)]
    assert [f.seq for f in frames] == list(range(frames[0].seq, frames[0].seq + len(frames)))


ULTRA_VARIANTS = [("12bit", "between"), ("12bit", "all"), ("16bit", "between"), ("16bit", "all")]


@pytest.mark.parametrize(("packing", "checksum"), ULTRA_VARIANTS)
def test_ultra_streams_at_2khz_without_loss_each_variant(packing, checksum) -> None:
    proto = FiveDTUltraSerialFake(hand="left", packing=packing, checksum=checksum)
    with FakeGlove(proto, rate_hz=2000) as fake, FiveDTUltraSerialGlove(fake.path) as glove:
        info = glove.start()
        assert (info.protocol, info.glove_type) == ("5dt-ultra-serial", "5dt-ultra")
        assert info.hand == "left"
        assert (info.details["packing"], info.details["checksum"]) == (packing, checksum)
        frames = read_frames(glove, 1000)
        assert len(frames) == 1000
        assert glove.counters["frames"] == 1000
        assert_no_frame_lost(frames, fake, glove)
        assert frames[0].hand == "left" and len(frames[0].extras["sensors"]) == 16


def test_ultra_100hz_pinned_variant_and_latency_is_small() -> None:
    proto = FiveDTUltraSerialFake(packing="16bit", checksum="all")
    with (
        FakeGlove(proto, rate_hz=100) as fake,
        FiveDTUltraSerialGlove(fake.path, packing="16bit", checksum="all") as glove,
    ):
        glove.start()
        frames = read_frames(glove, 30)
        assert len(frames) == 30
        assert_no_frame_lost(frames, fake)
        gaps = np.diff([f.t_read_ns for f in frames]) / 1e6
        # each frame is returned as it arrives, not held back for the next one: at 100 Hz the
        # typical gap is 10 ms (wide bounds: the fake's pacing jitters on a loaded box)
        assert 3 < float(np.median(gaps)) < 30


def test_ultra_two_gloves_on_one_kit_filtered_by_hand() -> None:
    proto = FiveDTUltraSerialFake(hand="right", two_gloves=True)
    with (
        FakeGlove(proto, rate_hz=500) as fake,
        FiveDTUltraSerialGlove(fake.path, hand="left") as glove,
    ):
        assert glove.start().hand == "left"
        frames = read_frames(glove, 100)
        assert len(frames) == 100 and {f.hand for f in frames} == {"left"}
        assert {f.extras["type_byte"] for f in frames} == {0x11}
        assert glove.counters["skipped_other_glove"] >= 99


def test_ultra_faults_counted_and_no_valid_frame_lost() -> None:
    proto = FiveDTUltraSerialFake(info_every=25)
    with FakeGlove(proto, rate_hz=500, seed=4) as fake, FiveDTUltraSerialGlove(fake.path) as glove:
        glove.start()
        frames = read_frames(glove, 20)
        for _ in range(3):
            fake.garbage(50)
            fake.truncated()
            fake.bad_checksum()
            frames += read_frames(glove, 20)
        frames += read_frames(glove, 20)
        assert len(frames) == 100
        assert_no_frame_lost(frames, fake)
        c = glove.counters
        # Every bad-checksum packet is counted as such. A truncated packet is counted as
        # truncated when a verified packet starts inside it; when a random garbage byte before
        # it happens to open a would-be packet, its bytes may be counted as garbage instead.
        # What matters is above: no valid frame lost, none invented.
        assert c["skipped_bad_checksum"] == 3
        assert c["skipped_truncated"] >= 1
        assert c["skipped_info"] >= 3


def test_ultra_unplug_is_glove_lost_within_stall_timeout_and_replug_streams() -> None:
    with (
        FakeGlove(FiveDTUltraSerialFake(), rate_hz=200) as fake,
        FiveDTUltraSerialGlove(fake.path, stall_timeout_s=1.0) as glove,
    ):
        glove.start()
        assert len(read_frames(glove, 5)) == 5
        fake.unplug()
        # GloveLost, not GloveStalled: so within the 1 s stall timeout
        read_until_error(glove, GloveLost, within_s=5.0)
        with FiveDTUltraSerialGlove(fake.replug()) as again:
            again.start()
            frames = read_frames(again, 20)
            assert len(frames) == 20
            assert_no_frame_lost(frames, fake)


def test_ultra_stall_is_glove_stalled_and_silence_fails_start() -> None:
    with (
        FakeGlove(FiveDTUltraSerialFake(), rate_hz=200) as fake,
        FiveDTUltraSerialGlove(fake.path, stall_timeout_s=0.3) as glove,
    ):
        glove.start()
        read_frames(glove, 3)
        fake.stall(2.0)
        with pytest.raises(GloveStalled):
            for _ in range(100):
                glove.read()
    # a Data Glove 5 fake never speaks unasked: the Ultra driver finds no packet and says so
    with (
        FakeGlove(FiveDTSerialFake(), rate_hz=100) as fake,
        FiveDTUltraSerialGlove(fake.path, open_timeout_s=0.3) as glove,
        pytest.raises(ProbeFailed, match="valid 5DT Ultra packets in a row"),
    ):
        glove.start()


def test_ultra_listen_probe_and_sniffer() -> None:
    with FakeGlove(FiveDTUltraSerialFake(hand="left"), rate_hz=200) as fake:
        ident = probe_5dt_ultra_serial(fake.path, timeout_s=1.0)
        assert ident is not None and (ident.protocol, ident.hand) == ("5dt-ultra-serial", "left")
        assert fake.counters["host_bytes"] == 0  # listening sends nothing
        with open_serial(fake.path, 115200) as t:
            data = t.read_exactly(200, time.monotonic_ns() + 2_000_000_000)
    assert sniff_5dt_ultra_serial(data) is not None
    assert sniff_5dt_ultra_serial(b"A123B456C789\n" * 20) is None
    # like probe_5dt_serial: a port that cannot be opened is "not this glove", not an error
    assert probe_5dt_ultra_serial("/dev/ttyDOESNOTEXIST", timeout_s=0.1) is None
    assert probe_5dt_serial("/dev/ttyDOESNOTEXIST", timeout_s=0.1) is None


# ----------------------------------------------------------------------------- 8-bit Glove 5
@pytest.mark.parametrize("rate_hz", [100, 2000])
@pytest.mark.parametrize("frame_len", [9, 10])
def test_5dt_serial_handshake_and_stream_without_loss(rate_hz, frame_len) -> None:
    proto = FiveDTSerialFake(hand="left", frame_len=frame_len, name="Glove 5 L")
    n = 30 if rate_hz == 100 else 1000
    with FakeGlove(proto, rate_hz=rate_hz) as fake, FiveDTSerialGlove(fake.path) as glove:
        info = glove.start()
        assert (info.protocol, info.glove_type, info.hand, info.name) == (
            "5dt-serial",
            "5dt-ultra",
            "left",
            "Glove 5 L",
        )
        assert info.raw_max == 255.0 and info.details["version"] == (2, 0)
        frames = read_frames(glove, n)
        assert proto.commands[:3] == ["A", "G", "D"]
        assert len(frames) == n
        assert_no_frame_lost(frames, fake)
        assert frames[0].extras["pitch_roll"] == (128, 128)
        lexer = glove.lexer
        assert isinstance(lexer, FiveDTSerialLexer) and lexer.locked == frame_len


def test_5dt_serial_wireless_sniffs_frames_and_hand_from_capability_byte() -> None:
    proto = FiveDTSerialFake(hand="left", wireless=True)
    with (
        FakeGlove(proto, rate_hz=200) as fake,
        FiveDTSerialGlove(fake.path, wireless=True) as glove,
    ):
        info = glove.start()
        assert info.hand == "left" and info.details["capability"] == 0x40
        frames = read_frames(glove, 50)
        assert len(frames) == 50 and frames[0].hand == "left"
        assert_no_frame_lost(frames, fake)
        assert proto.commands == []  # a transmit-only glove is never sent a command


def test_5dt_serial_poll_mode_one_c_per_frame_each_the_next_of_the_motion() -> None:
    # VRPN's sample config recommends the polled mode (vrpn server_src/vrpn.cfg, vrpn_5dt):
    # each C must be answered with a fresh sample, not the same frame again
    proto = FiveDTSerialFake()
    with FakeGlove(proto, rate_hz=100) as fake, FiveDTSerialGlove(fake.path, poll=True) as glove:
        glove.start()
        frames = read_frames(glove, 30, timeout_s=5.0)
        assert len(frames) == 30
        assert proto.commands[:2] == ["A", "G"] and "D" not in proto.commands
        # one C per frame; a reply later than 0.25 s (a loaded box) is asked for once more
        assert 30 <= proto.commands.count("C") <= 36
        assert fake.frames_sent == proto.commands.count("C")  # each C got one frame
        assert_no_frame_lost(frames, fake)  # the polled frames, in order, none repeated
        assert len({f.raw for f in frames}) > 20, "the motion does not advance per poll"
        assert (127.0,) * 5 not in [f.raw for f in frames[:3]]


def test_5dt_serial_faults_counted_and_info_reply_mid_stream() -> None:
    # constant values chosen so that no truncated prefix + next frame can pass the checksum
    raw = (17.0, 33.0, 65.0, 97.0, 3.0)
    motion = Motion(np.array([0.0]), np.array([raw]))
    proto = FiveDTSerialFake(pitch_roll=(100, 100))
    with (
        FakeGlove(proto, motion, rate_hz=500, seed=1) as fake,
        FiveDTSerialGlove(fake.path) as glove,
    ):
        glove.start()
        frames = read_frames(glove, 20)
        for _ in range(3):
            fake.garbage(40)
            fake.truncated()
            fake.bad_checksum()
            frames += read_frames(glove, 20)
        glove.transport.write(b"G")  # the info reply lands between streamed frames
        frames += read_frames(glove, 40)
        first = fake.sent_frames().index(next(s for s in fake.sent_frames() if s.raw == raw))
        assert len(frames) == 120 and {f.raw for f in frames} == {raw}
        assert frames[-1].seq == 119
        # no frame invented: the fake sent at least as many (it counts a frame just after
        # writing it, so on a loaded box the count may lag the reader for a moment)
        assert fake.wait_frames(first + 120, timeout_s=2.0)
        c = glove.counters
        assert c["skipped_truncated"] + c["skipped_bad_checksum"] >= 6
        assert c["skipped_bad_checksum"] >= 3
        assert c["skipped_info"] == 1


def test_5dt_serial_handshake_on_a_glove_still_streaming_reads_the_real_info_reply() -> None:
    # every frame holds 'B','R' (66, 82): the G reply must not be taken from inside a frame
    raw = (66.0, 82.0, 66.0, 82.0, 66.0)
    motion = Motion(np.array([0.0]), np.array([raw]))
    proto = FiveDTSerialFake(hand="left", name="Glove L", version=(3, 1))
    with FakeGlove(proto, motion, rate_hz=2000) as fake:
        with FiveDTSerialGlove(fake.path) as first:
            first.start()  # A, G, D: the glove streams from now on
            assert len(read_frames(first, 5)) == 5
        # a new driver (the daemon restarted) on a glove that never stopped streaming
        with FiveDTSerialGlove(fake.path) as glove:
            info = glove.start()
            assert (info.hand, info.name, info.details["version"]) == ("left", "Glove L", (3, 1))
            frames = read_frames(glove, 20)
            assert len(frames) == 20 and {f.raw for f in frames} == {raw}
        ident = probe_5dt_serial(fake.path, timeout_s=1.0)
        assert ident is not None and (ident.hand, ident.details["name"]) == ("left", "Glove L")


def test_5dt_serial_unplug_replug_and_mute() -> None:
    with (
        FakeGlove(FiveDTSerialFake(), rate_hz=200) as fake,
        FiveDTSerialGlove(fake.path, stall_timeout_s=1.0) as glove,
    ):
        glove.start()
        read_frames(glove, 5)
        old = fake.path
        fake.unplug()
        # GloveLost, not GloveStalled: so within the 1 s stall timeout
        read_until_error(glove, GloveLost, within_s=5.0)
        new = fake.replug()  # a new pty; the glove is back at power-on (not streaming)
        assert new != old
        with FiveDTSerialGlove(new) as again:
            assert again.start().hand == "right"
            assert len(read_frames(again, 20)) == 20
    with FakeGlove(FiveDTSerialFake(), rate_hz=200) as fake:
        fake.mute()
        with (
            FiveDTSerialGlove(fake.path, handshake_timeout_s=0.3) as glove,
            pytest.raises(ProbeFailed, match="no 5DT Data Glove answer"),
        ):
            glove.start()


def test_5dt_serial_probe_answers_and_refusals() -> None:
    with FakeGlove(FiveDTSerialFake(hand="right", name="Glove5 R"), rate_hz=100) as fake:
        ident = probe_5dt_serial(fake.path, timeout_s=1.0)
        assert ident is not None
        assert (ident.protocol, ident.glove_type) == ("5dt-serial", "5dt-ultra")
        assert ident.hand == "right"
        assert ident.details["name"] == "Glove5 R"
        with open_serial(fake.path, 19200) as t:  # the detector's open transport
            assert probe_5dt_serial(t, timeout_s=1.0) is not None
    with FakeGlove(FiveDTUltraSerialFake(), rate_hz=100) as fake:
        assert probe_5dt_serial(fake.path, timeout_s=0.3) is None


def test_registry_rows_resolve() -> None:
    assert registry.driver_class("5dt-serial") is FiveDTSerialGlove
    assert registry.driver_class("5dt-ultra-serial") is FiveDTUltraSerialGlove
    assert registry.fake_protocol_class("5dt-serial") is FiveDTSerialFake
    assert registry.probe_function("5dt-serial") is probe_5dt_serial
    assert registry.probe_function("5dt-ultra-serial") is probe_5dt_ultra_serial
    assert registry.sniff_function("5dt-ultra-serial") is sniff_5dt_ultra_serial
    from gloved.drivers.fivedt_usb import FiveDTUsbGlove

    assert registry.driver_class("5dt-usb") is FiveDTUsbGlove


@pytest.mark.parametrize(
    ("protocol", "opts", "driver"),
    [
        ("5dt-serial", ["--opt", "frame_len=10"], FiveDTSerialGlove),
        (
            "5dt-ultra-serial",
            ["--opt", "packing=16bit", "--opt", "checksum=all"],
            FiveDTUltraSerialGlove,
        ),
    ],
)
def test_glovectl_fake_process_speaks_to_the_driver(protocol, opts, driver) -> None:
    import subprocess
    import sys

    proc = spawn(
        [
            sys.executable,
            "-m",
            "gloved.cli",
            "fake",
            "--protocol",
            protocol,
            "--rate",
            "200",
            "--hand",
            "right",
            *opts,
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None and proc.stdin is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/")
        with driver(path) as glove:
            assert glove.start().hand == "right"
            assert len(read_frames(glove, 20)) == 20
        proc.stdin.write("quit\n")
        proc.stdin.flush()
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for stream in (proc.stdin, proc.stdout):
            if stream is not None:
                stream.close()


def test_detector_finds_both_5dt_serial_gloves_with_these_probes() -> None:
    from gloved.drivers import detect

    config = detect.DetectConfig(allow_probe=True, sniff_s=0.4, probe_timeout_s=0.5)
    with FakeGlove(FiveDTUltraSerialFake(hand="left"), rate_hz=200) as fake:
        found = detect.identify(fake.path, config)
        assert isinstance(found, detect.Found), found
        assert (found.protocol, found.hand) == ("5dt-ultra-serial", "left")
    with FakeGlove(FiveDTSerialFake(hand="right"), rate_hz=200) as fake:
        found = detect.identify(fake.path, config)
        assert isinstance(found, detect.Found), found
        assert (found.protocol, found.glove_type) == ("5dt-serial", "5dt-ultra")
        assert found.hand == "right"
        with FiveDTSerialGlove(found.url) as glove:  # and the driver opens what was found
            glove.start()
            assert len(read_frames(glove, 10)) == 10
