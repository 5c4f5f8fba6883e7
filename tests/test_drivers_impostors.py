"""Random bytes and impostor packets never become gloves or poses, and a port whose identity
keeps changing costs a bounded amount.

Real parts: ptys (a fake that spews garbage and lone packets that verify, with a new type byte
each time), the drivers, the daemon's supervisor and readers on a real Zenoh session on
loopback. Threads, channels (glove ids) and Zenoh declarations are counted.
"""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Sequence
from typing import Any, ClassVar

import pytest
import zenoh
from daemon_helpers import free_port, zenoh_session

from gloved.daemon import config
from gloved.daemon.supervisor import IDS_PER_PORT, Supervisor
from gloved.drivers.base import PortSpec
from gloved.drivers.errors import GloveStalled, ProbeFailed
from gloved.drivers.fake import FakeGlove, FakeProtocol
from gloved.drivers.fivedt_lexers import (
    FiveDTSerialLexer,
    FiveDTUltraSerialLexer,
    UltraVariant,
    encode_serial_frame,
    encode_ultra_packet,
)
from gloved.drivers.fivedt_serial import (
    FIVEDT_SERIAL_SPEC,
    FIVEDT_ULTRA_SERIAL_SPEC,
    FiveDTSerialGlove,
    FiveDTUltraSerialGlove,
    sniff_5dt_ultra_serial,
)

VARIANT = UltraVariant("12bit", "between")


def impostor_bytes(rng: random.Random, n_garbage: int = 120) -> bytes:
    """Garbage with many ``<`` in it, then one Ultra packet that verifies on its own, of a new
    type and version byte each time: what a noisy line offers a sniffing lexer at worst."""
    garbage = bytes(rng.choice((0x3C, rng.randrange(256))) for _ in range(n_garbage))
    values = [rng.randrange(4096) for _ in range(16)]
    return garbage + encode_ultra_packet(values, rng.randrange(256), rng.randrange(256), VARIANT)


class ImpostorSpewer(FakeProtocol):
    """Streams :func:`impostor_bytes` as its "frames" (a device that is no glove)."""

    spec = FIVEDT_ULTRA_SERIAL_SPEC
    streams_on_open: ClassVar[bool] = True

    def __init__(self, seed: int = 0) -> None:
        super().__init__(hand="right")
        self.rng = random.Random(seed)

    def encode_frame(self, raw: Sequence[float], seq: int) -> bytes:
        return impostor_bytes(self.rng)


def test_lone_verifying_packets_never_identify_an_ultra_glove() -> None:
    rng = random.Random(1)
    stream = b"".join(impostor_bytes(rng) for _ in range(400))
    lexer = FiveDTUltraSerialLexer()
    pkts = lexer.decode(stream)
    assert len(pkts) >= 100  # many impostors do verify one by one...
    assert max(p.run for p in pkts) == 1  # ...but never two back to back
    assert sniff_5dt_ultra_serial(stream) is None


def test_random_bytes_identify_no_glove_on_a_pty() -> None:
    with FakeGlove(ImpostorSpewer(seed=2), rate_hz=400) as fake:
        for _ in range(3):
            glove = FiveDTUltraSerialGlove(fake.path, open_timeout_s=1.0)
            try:
                with pytest.raises(ProbeFailed, match="in a row"):
                    glove.start()
                assert glove.counters["skipped_unconfirmed"] >= 50  # impostors were seen
            finally:
                glove.close()


def test_random_bytes_at_checksum_odds_publish_no_data_glove_5_frame() -> None:
    # random bytes where every 0x80 starts a 9-byte run whose 8-bit sum passes 1 time in 256;
    # here the sum is made to pass at every header, the worst case: with nothing else in the
    # line, no frame may come out (a run of three back to back is needed)
    rng = random.Random(3)
    parts = []
    for _ in range(3000):
        junk = bytes(rng.choice(b"\x02\x03\x7f\xfe") for _ in range(rng.randint(1, 5)))
        values = [rng.randrange(256) for _ in range(7)]
        parts.append(junk + encode_serial_frame(values))
    lexer = FiveDTSerialLexer()
    got = lexer.decode(b"".join(parts))
    lexer.accept_pending()
    got += lexer.decode(b"")
    assert got == []
    assert lexer.counters["skipped_unconfirmed"] + lexer.counters["skipped_garbage_bytes"] > 0
    # plain random bytes, 1 MB of them: nothing either
    lexer = FiveDTSerialLexer(9)
    assert lexer.decode(random.Random(4).randbytes(1_000_000)) == []


class _SerialSpewer(FakeProtocol):
    """Answers the Data Glove 5 handshake, then streams frames that each pass the checksum
    but are separated by junk: impostor frames at the highest odds there can be."""

    spec = FIVEDT_SERIAL_SPEC
    streams_on_open: ClassVar[bool] = False

    def __init__(self) -> None:
        super().__init__(hand="right")
        self.rng = random.Random(5)

    def encode_frame(self, raw: Sequence[float], seq: int) -> bytes:
        junk = bytes(self.rng.choice(b"\x02\x03\x7f") for _ in range(self.rng.randint(1, 4)))
        return junk + encode_serial_frame([self.rng.randrange(256) for _ in range(7)])

    def on_host_bytes(self, data: bytes) -> list[bytes]:
        from gloved.drivers.fivedt_lexers import encode_serial_info

        out = []
        for b in data:
            if b == ord("A"):
                out.append(b"\x55")
            elif b == ord("G"):
                out.append(encode_serial_info())
            elif b == ord("D"):
                self.streaming = True
        return out


def test_data_glove_5_driver_reads_nothing_from_lone_frames_on_a_pty() -> None:
    with (
        FakeGlove(_SerialSpewer(), rate_hz=500) as fake,
        FiveDTSerialGlove(fake.path, stall_timeout_s=1.5) as glove,
    ):
        glove.start()
        end = time.monotonic() + 2.0
        got = []
        stalled = False
        while time.monotonic() < end:
            try:
                frame = glove.read(0.2)
            except GloveStalled:  # no valid frame: what a line of impostors must give
                stalled = True
                continue
            if frame is not None:
                got.append(frame)
        assert fake.frames_sent > 300
        assert got == [] and stalled


# ------------------------------------------------------------------ the daemon's side


def _config(tmp_path: Any, ep: str) -> config.Config:
    cfg = config.defaults()
    for section, key, value in (
        ("zenoh", "listen", [ep]),
        ("calibration", "auto", False),
        ("gloves", "autodetect", False),
        ("gloves", "stall_timeout_s", 0.5),
        ("daemon", "profile_dir", str(tmp_path / "p")),
    ):
        config.set_value(cfg, section, key, value, "test")
    return cfg


#: threads zenoh-python runs for one glove id's callbacks (3 queryables, 2 matching listeners)
CALLBACK_THREADS = 5


def _threads() -> int:
    return threading.active_count()


def test_supervisor_on_a_spewing_port_makes_no_glove_and_no_threads(tmp_path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    cfg = _config(tmp_path, ep)
    with FakeGlove(ImpostorSpewer(seed=6), rate_hz=400) as fake:
        port = PortSpec(url=fake.path, protocol="5dt-ultra-serial")
        session = zenoh.open(config.zenoh_config(cfg))
        sup = Supervisor(cfg, session, configured_ports=[port])
        runner = threading.Thread(target=sup.run, name="supervisor")
        try:
            runner.start()
            time.sleep(1.0)
            base = _threads()
            time.sleep(5.0)
            assert sup.channels == {}, f"impostor glove ids: {sorted(sup.channels)}"
            assert _threads() <= base + 2
            worker = sup.workers[fake.path]
            assert "in a row" in (worker.error or "")
        finally:
            sup.request_stop()
            runner.join(5)
            session.close()
    assert not runner.is_alive()


def _ultra_info(serial: str) -> Any:
    return FIVEDT_ULTRA_SERIAL_SPEC.info(serial=serial, hand="right")


def test_identity_changes_on_one_port_release_every_resource(tmp_path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    cfg = _config(tmp_path, ep)
    session = zenoh.open(config.zenoh_config(cfg))
    client = zenoh_session(ep)
    sup = Supervisor(cfg, session, configured_ports=[])
    port = PortSpec(url="/dev/ttyFAKE0", protocol="5dt-ultra-serial")
    other = PortSpec(url="/dev/ttyFAKE1", protocol="5dt-ultra-serial")
    try:
        kept = sup.channel_for(_ultra_info("elsewhere"), other)  # another port's glove
        kept.reconnecting(other.url)  # it has a status to answer with
        kept.connected = True
        time.sleep(0.5)
        base_threads = _threads()
        gids = []
        for k in range(25):  # the issue saw 25 phantom ids in 45 s on one port
            ch = sup.channel_for(_ultra_info(f"/dev/ttyFAKE0#{k:02x}"), port)
            ch.set_alive(True)
            gids.append(ch.glove)
            ch.lost("gone")  # what the reader does when the impostor stalls
        mine = [g for g in sup.channels if g != kept.glove]
        assert mine == gids[-IDS_PER_PORT:]
        assert sup.ids_released == 25 - IDS_PER_PORT
        assert kept.glove in sup.channels  # another port's glove is never touched
        time.sleep(0.5)
        # zenoh-python runs each callback on a thread of its own: a glove id holds 5 (three
        # queryables, two matching listeners) until it is closed; only the kept ids may
        assert _threads() <= base_threads + CALLBACK_THREADS * IDS_PER_PORT
        # the released ids answer no query and hold no liveliness token any more
        time.sleep(0.3)
        replies = list(client.get("gloved/*/status", timeout=2.0))
        answered = {str(r.ok.key_expr).split("/")[1] for r in replies if r.ok is not None}
        assert answered == {kept.glove, *gids[-IDS_PER_PORT:]}
        alive = list(client.liveliness().get("gloved/*/alive", timeout=1.0))
        assert {str(r.ok.key_expr).split("/")[1] for r in alive if r.ok} <= {kept.glove}
        # the same glove coming back keeps its id (stable), and is still one id
        again = sup.channel_for(_ultra_info(f"/dev/ttyFAKE0#{24:02x}"), port)
        assert again.glove == gids[-1]
    finally:
        sup.shutdown()
        client.close()
        session.close()


def test_threads_do_not_grow_when_the_ids_keep_changing(tmp_path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    cfg = _config(tmp_path, ep)
    session = zenoh.open(config.zenoh_config(cfg))
    sup = Supervisor(cfg, session, configured_ports=[])
    port = PortSpec(url="/dev/ttyFAKE2", protocol="5dt-ultra-serial")
    try:
        for k in range(5):
            sup.channel_for(_ultra_info(f"warm{k}"), port).lost("gone")
        time.sleep(0.5)
        base = _threads()
        for k in range(60):
            sup.channel_for(_ultra_info(f"id{k}"), port).lost("gone")
        time.sleep(0.5)
        assert len(sup.channels) == IDS_PER_PORT
        assert _threads() <= base + 1, f"{base} -> {_threads()} threads"
    finally:
        sup.shutdown()
        session.close()
