"""The fake-glove engine and ``glovectl fake``: pacing without loss, the sent log, fault
commands, unplug/replug, cleanup; the CLI as a real subprocess driven over stdin and a socket."""

from __future__ import annotations

import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from gloved.drivers.errors import GloveLost
from gloved.drivers.fake import FakeGlove, FakeProtocol
from gloved.drivers.lucidgloves import LucidFake, LucidGlove
from gloved.drivers.motion import Motion
from gloved.drivers.transport import open_serial
from gloved.drivers.vhand import VHandFake, VHandGlove
from gloved.testing import spawn

ROOT = pathlib.Path(__file__).resolve().parents[1]


class Counter4(FakeProtocol):
    """A minimal protocol: ``#`` + 4-digit counter + ``\\n``."""

    protocol = "counter4"
    line_based = True

    def encode_frame(self, raw, seq):
        return b"#%04d\n" % (seq % 10000)


def test_stream_is_paced_and_logged_and_nothing_is_sent_without_a_reader():
    with FakeGlove(Counter4(), rate_hz=1000) as fake:
        time.sleep(0.1)
        assert fake.frames_sent == 0 and not fake.connected  # no reader: nothing generated
        t = open_serial(fake.path)
        try:
            assert fake.wait_frames(300, 3.0)
            data = t.read_exactly(6 * 300, time.monotonic_ns() + 2_000_000_000)
        finally:
            t.close()
        lines = data.split(b"\n")[:-1]
        counts = [int(x[1:]) for x in lines]
        assert counts == list(range(counts[0], counts[0] + len(counts)))
        log = fake.sent_frames()
        assert [s.counter for s in log[:5]] == [0, 1, 2, 3, 4]
        assert all(s.epoch == 0 and s.kind == "frame" for s in log)
        assert log[-1].t_ns > log[0].t_ns


def test_commands_and_errors():
    with FakeGlove(Counter4(), rate_hz=100) as fake:
        assert fake.command("garbage 10") == "ok"
        assert fake.command("stall 0.01") == "ok"
        assert fake.command("rate 250") == "ok" and fake.rate_hz == 250
        assert fake.command("mute") == "ok" and fake.muted
        assert fake.command("unmute") == "ok" and not fake.muted
        assert fake.command("status").startswith("ok path=")
        assert fake.command("explode").startswith("error unknown command")
        assert fake.command("rate -1").startswith("error")
        assert fake.command("replug").startswith("ok replugged /dev/pts/")
    with pytest.raises(ValueError):
        FakeGlove(Counter4(), fault_kinds=["meteor"])
    with pytest.raises(ValueError):
        FakeGlove(Counter4(), rate_hz=0)


def test_scheduled_faults_with_unplug_and_auto_replug():
    paths = []
    with FakeGlove(
        VHandFake(),
        rate_hz=500,
        fault_every_s=0.05,
        fault_kinds=["unplug"],
        replug_delay_s=0.05,
        on_replug=paths.append,
    ) as fake:
        deadline = time.monotonic() + 3
        while not paths and time.monotonic() < deadline:
            time.sleep(0.01)
        assert paths and fake.epoch >= 1 and fake.counters["unplug"] >= 1


def test_motion_values_reach_the_driver_exactly():
    t = np.arange(4) * 0.01
    raw = np.array(
        [
            [0, 100, 200, 300, 400],
            [10, 110, 210, 310, 410],
            [20, 120, 220, 320, 420],
            [30, 130, 230, 330, 430],
        ],
        float,
    )
    with (
        FakeGlove(VHandFake(), Motion(t, raw), rate_hz=100) as fake,
        VHandGlove(fake.path) as glove,
    ):
        glove.start()
        frames = [glove.read(1.0) for _ in range(8)]
        # at the recording's own rate, frame k is sample k mod 4, exactly
        assert [f.raw for f in frames] == [tuple(raw[f.device_seq % 4]) for f in frames]


def test_close_cleans_up_even_with_a_reader_attached():
    fake = FakeGlove(LucidFake(force_feedback=True), rate_hz=100).start()
    glove = LucidGlove(fake.path)
    glove.start()
    fake.close()
    fake.close()  # idempotent
    with pytest.raises(GloveLost):
        for _ in range(20):
            glove.read(0.1)
    glove.close()
    assert fake.command("garbage 1").startswith("error")


def _spawn(*args):
    return spawn(
        [sys.executable, "-m", "gloved.cli", "fake", *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )


def test_cli_fake_prints_its_path_obeys_stdin_and_a_socket_and_stops_on_sigterm(tmp_path):
    sock_path = str(tmp_path / "ctl.sock")
    proc = _spawn(
        "--protocol",
        "dg5-vhand",
        "--rate",
        "200",
        "--opt",
        "glove_id=77",
        "--control-socket",
        sock_path,
    )
    try:
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/")
        with VHandGlove(path) as glove:
            assert glove.start().serial == "004d"
            assert glove.read(1.0) is not None
        proc.stdin.write("garbage 32\n")
        proc.stdin.flush()
        assert proc.stdout.readline().strip() == "ok"
        deadline = time.monotonic() + 5
        while not os.path.exists(sock_path) and time.monotonic() < deadline:
            time.sleep(0.01)
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.connect(sock_path)
            s.sendall(b"replug\n")
            reply = s.makefile().readline().strip()
        assert reply.startswith("ok replugged /dev/pts/")
        new = reply.split()[-1]
        assert proc.stdout.readline().strip() == f"replugged {new}"
        with VHandGlove(new) as glove:
            glove.start()
            assert glove.read(1.0) is not None
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(5) == 0
        assert not os.path.exists(sock_path)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdin.close()
        proc.stdout.close()
        proc.stderr.close()


def test_cli_fake_rejects_bad_options_with_a_message(tmp_path, capsys):
    from gloved.cli import glovectl

    assert glovectl.main(["fake", "--protocol", "lucidgloves", "--opt", "warp=9"]) == 2
    assert "bad --opt" in capsys.readouterr().err
    bad_csv = tmp_path / "m.csv"
    bad_csv.write_text("t,s_thumb\n0,1\n")
    assert glovectl.main(["fake", "--protocol", "lucidgloves", "--motion", str(bad_csv)]) == 2
    err = capsys.readouterr().err
    assert "missing column" in err and "s_index" in err and str(bad_csv) in err


def test_cli_fake_control_socket_that_cannot_be_bound_is_a_message(tmp_path, capsys):
    from gloved.cli import glovectl

    where = tmp_path / "no" / "such" / "dir" / "fake.sock"
    code = glovectl.main(["fake", "--protocol", "dg5-vhand", "--control-socket", str(where)])
    assert code == 2
    assert f"--control-socket {where}" in capsys.readouterr().err
