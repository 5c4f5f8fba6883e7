"""Transport by URL, the DTR-reset wait, the registry, and motion loading."""

from __future__ import annotations

import os
import threading
import time
import tty

import numpy as np
import pytest

from gloved.drivers import registry
from gloved.drivers.base import Glove
from gloved.drivers.errors import GloveLost
from gloved.drivers.motion import MotionError, load_motion_csv, synthetic_motion
from gloved.drivers.transport import SerialTransport, open_serial, wait_arduino_reset


class RawPty:
    """A bare pty (master side written by the test)."""

    def __enter__(self):
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        os.close(slave)
        return self

    def __exit__(self, *exc):
        if self.master is not None:
            os.close(self.master)

    def hang_up(self):
        os.close(self.master)
        self.master = None


def ms(n):
    return time.monotonic_ns() + int(n * 1e6)


def test_loop_url_reads_with_deadline():
    t = open_serial("loop://")
    try:
        t.write(b"hello")
        assert t.read_exactly(5, ms(500)) == b"hello"
        t0 = time.monotonic()
        assert t.read(ms(50)) == b""
        assert time.monotonic() - t0 >= 0.04
    finally:
        t.close()
        t.close()
    with pytest.raises(GloveLost, match="closed"):
        t.read(ms(1))


def test_pty_read_write_drain_and_eof_is_glove_lost():
    with RawPty() as pty:
        t = open_serial(pty.path)
        try:
            os.write(pty.master, b"abc")
            assert t.read_exactly(3, ms(500)) == b"abc"
            t.write(b"xyz")
            assert os.read(pty.master, 10) == b"xyz"
            os.write(pty.master, b"0123456789")
            assert t.drain(quiet_s=0.01, max_s=0.5) == 10
            assert t.read(time.monotonic_ns()) == b""  # past deadline: a poll, no wait
            pty.hang_up()
            with pytest.raises(GloveLost, match=r"end of file|read failed") as err:
                t.read(ms(500))
            assert err.value.__cause__ is None or isinstance(err.value.__cause__, OSError)
        finally:
            t.close()


def test_open_failures_are_glove_lost_or_value_error():
    with pytest.raises(GloveLost, match="/dev/ttyDOESNOTEXIST: cannot open"):
        open_serial("/dev/ttyDOESNOTEXIST")
    with pytest.raises(ValueError):
        open_serial("loop://", baudrate=0)
    with pytest.raises(ValueError):
        open_serial("nosuchscheme://x")


def test_exclusive_open_refuses_a_second_user():
    with RawPty() as pty:
        first = open_serial(pty.path)
        try:
            with pytest.raises(GloveLost, match="cannot open"):
                open_serial(pty.path)
        finally:
            first.close()


def test_wait_arduino_reset_drops_the_partial_first_line_and_answers_lines():
    with RawPty() as pty:
        t = open_serial(pty.path)
        answered = []

        def board():
            time.sleep(0.15)  # the bootloader's silence
            os.write(pty.master, b"B300C2\nA1B2C3D4E5\nA6")

        th = threading.Thread(target=board)
        th.start()
        try:
            t0 = time.monotonic()
            rest = wait_arduino_reset(
                t, settle_s=3.0, max_s=4.0, on_newline=lambda: answered.append(1)
            )
            assert rest.startswith(b"A1B2C3D4E5\n")
            # returned once a full line was seen, not after the settle time (the board spoke
            # at 0.15 s: the bound leaves a loaded box plenty of room)
            assert time.monotonic() - t0 < 2.5
            assert len(answered) == 2
        finally:
            th.join()
            t.close()
    with RawPty() as pty:
        t = open_serial(pty.path)
        try:
            assert wait_arduino_reset(t, settle_s=0.05, max_s=0.2) == b""  # silence
        finally:
            t.close()


def test_registry_is_lazy_and_explains_unknown_protocols():
    assert set(registry.PROTOCOLS) >= {
        "dg5-vhand",
        "lucidgloves",
        "5dt-usb",
        "5dt-ultra-serial",
        "5dt-serial",
    }
    cls = registry.driver_class("dg5-vhand")
    assert issubclass(cls, Glove) and cls.protocol == "dg5-vhand"
    assert registry.fake_protocol_class("lucidgloves").protocol == "lucidgloves"
    with pytest.raises(ValueError, match="unknown driver protocol 'x'; known: "):
        registry.driver_class("x")
    with pytest.raises(ValueError, match="bad driver options"):
        registry.open_glove("loop://", "dg5-vhand", warp=9)
    assert registry.probe_function("lucidgloves") is None
    assert callable(registry.sniff_function("lucidgloves"))
    glove = registry.open_glove("loop://", "lucidgloves", max_value=4095)
    glove.close()


def test_motion_csv_trials_end_to_end(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text(
        "trial,pattern,t,s_thumb,s_index,s_middle,s_ring,s_little,extra\n"
        "1,std,0.0,0,1,2,3,4,x\n1,std,0.1,10,11,12,13,14,x\n"
        "2,std,0.0,20,21,22,23,24,x\n2,std,0.1,30,31,32,33,34,x\n"
    )
    m = load_motion_csv(path)
    assert m.raw.shape == (4, 5) and np.allclose(m.t, [0, 0.1, 0.2, 0.3])
    assert m.at(0.05) == (5.0, 6.0, 7.0, 8.0, 9.0)
    assert m.at(0.3) == (30.0, 31.0, 32.0, 33.0, 34.0)
    assert m.at(0.4) == m.at(0.0)  # loops
    assert load_motion_csv(path, trial="2").raw[0, 0] == 20


@pytest.mark.parametrize(
    "text,needle",
    [
        ("", "empty file"),
        ("t,s_thumb\n0,1\n", "missing column"),
        ("t,s_thumb,s_index,s_middle,s_ring,s_little\n0,1,2,x,4,5\n", "line 2: column s_middle"),
        ("t,s_thumb,s_index,s_middle,s_ring,s_little\n0,1,2,nan,4,5\n", "NaN"),
        ("t,s_thumb,s_index,s_middle,s_ring,s_little\n", "no data rows"),
    ],
)
def test_motion_csv_errors_name_file_line_and_column(tmp_path, text, needle):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MotionError, match=needle) as err:
        load_motion_csv(path)
    assert str(path) in str(err.value)


def test_synthetic_motion_stays_in_range_and_loops():
    m = synthetic_motion(0, 4095, period_s=1.0)
    vals = np.array([m.at(k / 100) for k in range(300)])
    assert vals.min() >= 0 and vals.max() <= 4095 and vals[:, 1].max() > 3000
    assert np.allclose(m.at(0.25), m.at(1.25))


def test_vhand_over_socket_url_and_server_going_away_is_glove_lost():
    import socket as socketlib

    from gloved.drivers.vhand import VHandFake, VHandGlove

    server = socketlib.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    fake = VHandFake(glove_id=0x0ABC)

    def serve():
        conn, _ = server.accept()
        with conn:
            conn.settimeout(2.0)
            while not fake.streaming:
                for reply in fake.on_host_bytes(conn.recv(256)):
                    conn.sendall(reply)
            conn.sendall(b"".join(fake.encode_frame((1, 2, 3, 4, 5), k) for k in range(20)))
        # closing the connection: the glove "went away"

    th = threading.Thread(target=serve)
    th.start()
    try:
        with VHandGlove(f"socket://127.0.0.1:{port}", stall_timeout_s=2.0) as glove:
            assert glove.start().serial == "0abc"
            frames = [glove.read(1.0) for _ in range(20)]
            assert [f.device_seq for f in frames] == list(range(20))
            with pytest.raises(GloveLost):
                for _ in range(50):
                    glove.read(0.1)
    finally:
        th.join(5)
        server.close()


class FloodTransport(SerialTransport):
    """A line that never goes quiet: every read returns junk at once, for ``flood_s``."""

    def __init__(self, flood_s: float = 3.0) -> None:  # no port behind it
        self.url = "flood://"
        self._fd = None
        self._closed = False
        self._until = time.monotonic() + flood_s
        # no header byte of any protocol: no 0x80, '<', 'B', '$', '\n'
        self._junk = b"\x11" * 64

    def read(self, deadline_ns: int, max_bytes: int = 65536) -> bytes:
        return self._junk if time.monotonic() < self._until else b""

    def write(self, data: bytes) -> None:
        pass

    def close(self) -> None:
        self._closed = True


@pytest.mark.parametrize("protocol", ["5dt-serial", "5dt-ultra-serial", "dg5-vhand", "lucidgloves"])
def test_a_line_that_never_goes_quiet_does_not_hold_read_past_its_timeout(protocol):
    # a wrong baud rate or a noisy line: bytes keep coming, none forms a frame
    with registry.driver_class(protocol)(FloodTransport(flood_s=3.0)) as glove:
        t0 = time.monotonic()
        assert glove.read(0.05) is None
        assert time.monotonic() - t0 < 1.5  # the flood lasts 3 s: read() did not wait it out
        assert glove.counters["skipped_garbage_bytes"] > 0
