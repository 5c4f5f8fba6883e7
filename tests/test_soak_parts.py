"""The soak's parts on their own: the fault schedule, option parsing, the fake-glove process."""

from __future__ import annotations

import itertools
import os
import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest

from gloved.drivers import vhand
from gloved.soak import faults as soak_faults
from gloved.soak import orchestrator as soak
from gloved.soak.checker import FAULT_KINDS
from gloved.soak.fake import SENT_DTYPE, SENT_KINDS
from gloved.testing import spawn

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_the_schedule_is_seeded_spaced_and_covers_every_kind_first():
    a = soak_faults.plan(300, (7, 9), ["glove0", "glove1"], seed=4, tail_s=20)
    assert a == soak_faults.plan(300, (7, 9), ["glove0", "glove1"], seed=4, tail_s=20)
    assert a != soak_faults.plan(300, (7, 9), ["glove0", "glove1"], seed=5, tail_s=20)
    assert {f.kind for f in a[: len(FAULT_KINDS)]} == set(FAULT_KINDS)
    times = [f.at_s for f in a]
    assert all(7 <= b - t <= 9 for t, b in itertools.pairwise(times))
    assert times[0] >= 5 + 7 and times[-1] <= 300 - 20
    for f in a:
        assert (f.target in ("glove0", "glove1")) == (f.kind in soak_faults.GLOVE_KINDS)
        if f.kind == "stall_short":
            assert f.params["s"] < 2.0  # shorter than the stall timeout
        if f.kind == "stall_long":
            assert f.params["s"] > 2.0


def test_a_long_run_repeats_the_router_restart_in_its_warm_up_round():
    n = len(FAULT_KINDS) + 9
    a = soak_faults.plan(1800, (20, 40), ["glove0", "glove1"], seed=1, router_warmup=10)
    first = [f.kind for f in a[:n]]
    assert set(first) == set(FAULT_KINDS) and first.count("router_restart") == 10
    assert a[n - 1].at_s < 1800 / 2  # the warm-up round leaves most of the run to judge
    with pytest.raises(ValueError, match="at least 1"):
        soak_faults.plan(60, (7, 9), ["glove0"], router_warmup=0)


def test_options_are_parsed_or_refused_with_the_fix():
    assert soak.parse_duration("30m") == 1800
    assert soak.parse_duration("1h30m") == 5400
    assert soak.parse_duration("90s") == soak.parse_duration("90") == 90
    with pytest.raises(ValueError, match="90s, 30m"):
        soak.parse_duration("soon")
    assert soak_faults.parse_every("20-40") == (20, 40)
    assert soak_faults.parse_every("30") == (30, 30)
    with pytest.raises(ValueError, match="A-B"):
        soak_faults.parse_every("40-20")
    with pytest.raises(ValueError, match="unknown fault kind"):
        soak_faults.plan(60, (5, 6), ["glove0"], kinds=("meteor",))


def test_the_fake_process_keeps_its_link_on_the_live_pty_and_logs_what_it_sent(tmp_path):
    link = tmp_path / "glove0"
    proc = spawn(
        [
            sys.executable,
            "-m",
            "gloved.soak.fake",
            "--protocol",
            "dg5-vhand",
            "--rate",
            "500",
            "--link",
            str(link),
            "--log",
            str(tmp_path / "glove0"),
        ],
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdin is not None and proc.stdout is not None

    def cmd(line: str) -> str:
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write(line + "\n")
        proc.stdin.flush()
        return proc.stdout.readline().strip()

    try:
        first = proc.stdout.readline().split()[1]
        assert os.readlink(link) == first
        # a host opens the link, starts the stream and reads a while
        fd = os.open(link, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(fd, vhand.encode_start(1))
            got = b""
            end = time.monotonic() + 5
            while got.count(b"#") < 60 and time.monotonic() < end:
                got += os.read(fd, 4096)
            assert cmd("garbage 10") == "ok"
            time.sleep(0.1)
        finally:
            os.close(fd)
        assert cmd("unplug") == "ok"
        assert not link.exists() and not link.is_symlink()
        reply = cmd("replug")
        assert reply.startswith("ok replugged /dev/pts/")
        assert os.readlink(link) == reply.split()[-1]
        assert cmd("status").startswith("ok path=")
        assert cmd("quit") == "ok bye"
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdin.close()
        proc.stdout.close()
    assert proc.returncode == 0
    assert not link.is_symlink()
    rec = np.frombuffer((tmp_path / "glove0.sent.bin").read_bytes(), SENT_DTYPE)
    frames = rec[rec["kind"] == SENT_KINDS.index("frame")]
    assert frames.shape[0] >= 50
    assert frames["counter"].tolist() == list(range(frames.shape[0]))  # no gaps
    assert np.all(np.diff(frames["t_ns"]) >= 0)
    assert (rec["kind"] == SENT_KINDS.index("garbage")).sum() == 1
    assert set(frames["epoch"].tolist()) == {0}  # nothing was sent on the replugged pty


def test_recheck_of_a_directory_without_a_run_names_what_is_missing(tmp_path, capsys):
    assert soak.main(["--recheck", str(tmp_path)]) == 2
    assert "run.json not found" in capsys.readouterr().err
