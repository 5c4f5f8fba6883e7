"""glovectl status / watch / calibrate / record / replay against a real gloved process."""

from __future__ import annotations

import csv
import os
import pathlib
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import pytest
from daemon_helpers import (
    ROOT,
    constant_motion,
    decode,
    free_port,
    gloved,
    make_test_model,
    stream_args,
    wait_for,
    zenoh_session,
)

from gloved.cli.daemon import bar, render_watch
from gloved.daemon import wire
from gloved.drivers.fake import FakeGlove
from gloved.drivers.motion import load_motion_csv
from gloved.drivers.vhand import VHandFake
from gloved.testing import spawn

pytestmark = pytest.mark.slow

GLOVE = "dg5-vhand-0007-unknown"
OPEN = [150.0, 120.0, 130.0, 125.0, 140.0]
FIST = [600.0, 800.0, 820.0, 790.0, 760.0]


def glovectl(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    t0 = time.monotonic()
    try:
        return subprocess.run(
            [sys.executable, "-m", "gloved.cli", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=ROOT,
        )
    finally:
        print(f"glovectl {args[0]}: {time.monotonic() - t0:.2f} s")


def test_render_watch_shows_every_joint_and_ratio() -> None:
    pose = {
        "glove": "g",
        "angles": [float(i * 7) for i in range(15)],
        "ratios": {"standard": 0.75, "tripod": 0.25},
        "confidence": 0.5,
        "raw": [1.0] * 5,
        "seq": 3,
        "cal": "user",
    }
    text = render_watch(pose, None, {"state": "STREAMING", "user": "u"})
    for name in wire.JOINT_NAMES:
        assert name in text
    assert "standard" in text and "tripod" in text and "STREAMING" in text
    assert bar(50, 0, 100, 10).startswith("█████") and len(bar(500, 0, 100, 10)) == 10


def test_glovectl_against_a_running_daemon(tmp_path: pathlib.Path) -> None:
    models = tmp_path / "models"
    make_test_model(models)
    config = tmp_path / "gloved.toml"
    config.write_text(
        '[calibration]\ncountdown_s = 0.5\nhold_s = 0.5\n[publish]\npose_congestion = "block"\n'
    )
    ep = f"tcp/127.0.0.1:{free_port()}"
    fake = FakeGlove(VHandFake(glove_id=7), motion=constant_motion(OPEN), rate_hz=100)

    def follow(sample: object) -> None:  # the user's hand follows the prompts
        ritual = decode(sample).get("ritual") or {}
        if ritual.get("step") in ("neutral", "closed"):
            fake.motion = constant_motion(OPEN if ritual["step"] == "neutral" else FIST)

    session = None
    sub = None
    try:
        fake.start()
        session = zenoh_session(ep)
        sub = session.declare_subscriber(f"gloved/{GLOVE}/status", follow)
        args = stream_args(
            ep=ep,
            models=models,
            profiles=tmp_path / "p",
            ports=[f"vhand:{fake.path}"],
            config=str(config),
        )
        with gloved(args) as daemon:

            def streaming() -> bool:
                for reply in session.get("gloved/@daemon/*/status", timeout=1):
                    snap = decode(reply.ok)["gloves"].get(GLOVE) or {}
                    if snap.get("latency") and snap["status"]["state"] == "STREAMING":
                        return True
                return False

            assert wait_for(streaming, 20, 0.2), daemon.log
            # status, watch and record only read: run side by side, as three users would
            rec = tmp_path / "rec.csv"
            with ThreadPoolExecutor(max_workers=3) as pool:
                status = pool.submit(glovectl, "status", "--connect", ep)
                watch = pool.submit(glovectl, "watch", "--connect", ep, "--seconds", "2", "--plain")
                record = pool.submit(
                    glovectl, "record", str(rec), "--connect", ep, "--seconds", "1.5"
                )
            out = status.result()
            assert GLOVE in out.stdout and "latency read->put" in out.stdout

            out = watch.result()
            assert out.returncode == 0, out.stderr
            assert GLOVE in out.stdout and "angles" in out.stdout

            out = record.result()
            assert out.returncode == 0, out.stderr
            rows = list(csv.DictReader(rec.open()))
            assert len(rows) > 50
            assert set(wire.JOINT_NAMES) <= set(rows[0])
            seqs = [int(r["seq"]) for r in rows]
            assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
            motion = load_motion_csv(rec)
            assert motion.raw.shape == (len(rows), 5)

            out = glovectl(
                "calibrate", "--connect", ep, "--user", "carol", "--hold", "0.5", timeout=60
            )
            assert out.returncode == 0, out.stdout + out.stderr + daemon.log
            assert "Hold your hand open and relaxed" in out.stdout
            assert "Make a fist" in out.stdout and "calibration done" in out.stdout
            assert (tmp_path / "p" / "carol" / f"{GLOVE}.json").exists()

            out = glovectl("status", "--connect", ep, "--json")
            assert '"user": "carol"' in out.stdout
    finally:
        if sub is not None:
            sub.undeclare()
        if session is not None:
            session.close()
        fake.close()

    # replay: the recording played through a fake glove, read back by a daemon
    ep2 = f"tcp/127.0.0.1:{free_port()}"
    replay = spawn(
        [sys.executable, "-m", "gloved.cli", "replay", str(rec), "--seconds", "20"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert replay.stdout is not None
        path = replay.stdout.readline().strip()
        assert path.startswith("/dev/pts/")
        poses: list[dict] = []
        lock = threading.Lock()

        def on_pose(sample: object) -> None:
            with lock:
                poses.append(decode(sample))

        session = zenoh_session(ep2)
        sub = session.declare_subscriber("gloved/*/pose", on_pose)
        try:
            with gloved(
                stream_args(ep=ep2, models=models, profiles=tmp_path / "p", ports=[f"vhand:{path}"])
            ) as d2:
                assert wait_for(lambda: len(poses) > 20, 20), d2.log
        finally:
            sub.undeclare()
            session.close()
        recorded = {tuple(row) for row in motion.raw.tolist()}
        assert all(tuple(p["raw"]) in recorded for p in poses[:20])
    finally:
        replay.terminate()
        replay.wait(10)
        if replay.stdout:
            replay.stdout.close()


BAD_ARGUMENTS = [
    ("status", "--connect", "bogus"),
    ("status", "--config", "/nonexistent.toml"),
    ("calibrate", "--connect", "tcp/127.0.0.1:99999"),
    ("watch", "--connect", "nope"),
]


@pytest.fixture(scope="module")
def bad_runs(
    selected_params: Callable[[str], list[Any]],
) -> Iterator[dict[tuple[str, ...], Future[subprocess.CompletedProcess[str]]]]:
    """The selected bad-argument commands, started up front and run side by side (separate
    processes that depend on no other, mostly Python's start-up); each test checks its own."""
    selected = selected_params("args")
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 1)) as pool:
        yield {args: pool.submit(glovectl, *args, timeout=120) for args in selected}


@pytest.mark.parametrize("args", BAD_ARGUMENTS)
def test_bad_arguments_are_one_line_and_exit_2(
    args: tuple[str, ...],
    bad_runs: dict[tuple[str, ...], Future[subprocess.CompletedProcess[str]]],
) -> None:
    out = bad_runs[args].result()
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert "fix:" in out.stderr
