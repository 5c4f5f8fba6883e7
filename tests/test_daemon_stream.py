"""gloved as a real process on fake VHand gloves (real ptys), a subscriber on loopback Zenoh.

One daemon reads three gloves at once (75, 100 and 1000 Hz): every valid frame the fake sent is
published exactly once, in order, with the values the fake encoded; then SIGTERM stops it with
exit code 0 within 1 s.

That test runs with ``[publish] pose_congestion = "block"``: it checks the daemon (every frame
read is published once, in order), and must not depend on Zenoh's DROP policy, which on a
heavily overloaded 2-core machine (load average 6) occasionally dropped a few express messages
when its transmit thread was starved for more than its 16-batch queue. The default DROP policy
is checked by the slow-subscriber test: a healthy subscriber next to a slow one loses nothing.
"""

from __future__ import annotations

import pathlib
import time

import pytest
from daemon_helpers import (
    Subscriber,
    free_port,
    gloved,
    make_test_model,
    stream_args,
    wait_for,
)

from gloved.drivers.fake import FakeGlove
from gloved.drivers.vhand import VHandFake

pytestmark = pytest.mark.slow

RATES = {1: 75.0, 2: 100.0, 3: 1000.0}


def test_every_frame_in_order_at_75_100_and_1000_hz(tmp_path: pathlib.Path) -> None:
    models = tmp_path / "models"
    make_test_model(models)
    ep = f"tcp/127.0.0.1:{free_port()}"
    fakes = {
        gid: FakeGlove(VHandFake(glove_id=gid), rate_hz=rate, seed=gid)
        for gid, rate in RATES.items()
    }
    ids = {gid: f"dg5-vhand-{gid:04x}-unknown" for gid in RATES}
    subs: list[Subscriber] = []
    try:
        for f in fakes.values():
            f.start()
        config = tmp_path / "gloved.toml"
        config.write_text('[publish]\npose_congestion = "block"\n')
        args = [
            "--config",
            str(config),
            "--listen",
            ep,
            "--model-dir",
            str(models),
            "--profile-dir",
            str(tmp_path / "profiles"),
            "--no-calibrate",
        ]
        for f in fakes.values():
            args += ["--port", f"vhand:{f.path}"]
        with gloved(args) as daemon:
            # subscribers in their own processes: poses, latency reports, one glove's raw key
            subs = [
                Subscriber(ep, key, tmp_path / f"sub{i}")
                for i, key in enumerate(
                    ("gloved/*/pose", "gloved/*/latency", f"gloved/{ids[2]}/raw")
                )
            ]
            assert wait_for(lambda: all(f.frames_sent > 200 for f in fakes.values()), 15)
            time.sleep(3.0)
            sent_until = {gid: f.frames_sent for gid, f in fakes.items()}
            time.sleep(1.0)  # the last frames' way to the subscribers
            received = [s.stop() for s in subs]
            rc, dt = daemon.terminate()
        assert rc == 0, daemon.log
        assert dt < 1.0, f"SIGTERM took {dt:.2f} s"
    finally:
        for s in subs:
            if s.proc.poll() is None:
                s.proc.kill()
                s.proc.wait()
        for f in fakes.values():
            f.close()

    poses: dict[str, list[dict]] = {}
    for _, p in received[0]:
        poses.setdefault(p["glove"], []).append(p)
    latency = {p["glove"]: p for _, p in received[1]}
    windows: dict[str, list[dict]] = {}
    for _, p in received[1]:
        windows.setdefault(p["glove"], []).append(p)
    raws = [p for _, p in received[2]]
    # raw frames (published because someone subscribed): same seq and values as the poses
    by_seq = {p["seq"]: p for p in poses[ids[2]]}
    raws = [r for r in raws if r["seq"] in by_seq]
    assert len(raws) > 100
    for r in raws[::20]:
        assert r["raw"] == by_seq[r["seq"]]["raw"]
        assert r["device_seq"] == by_seq[r["seq"]]["device_seq"]
        assert "quaternion" in r["extras"]
    for gid, fake in fakes.items():
        got = poses[ids[gid]]
        sent = {s.counter: s.raw for s in fake.sent_frames()}
        seqs = [p["seq"] for p in got]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "pose seq must step by 1"
        dev = [p["device_seq"] for p in got]
        first = dev[0]
        # every frame from the first one seen up to the end of the run, once, in order
        assert dev[: sent_until[gid] - first] == list(range(first, sent_until[gid]))
        for p in got[:: max(1, len(got) // 200)]:
            assert p["raw"] == pytest.approx(list(sent[p["device_seq"]]), abs=1e-3)
            assert len(p["angles"]) == 15 and p["cal"] == "default"
            assert p["t_mono_ns"] <= p["t_est_ns"] <= p["t_pub_ns"]
        lat = latency[ids[gid]]
        assert lat["nominal_hz"] == 100.0 and lat["corrupt"] == 0
        # the measured rate over all windows (one window alone can lag on a loaded machine)
        w = windows[ids[gid]][1:]
        rate = sum(x["frames"] for x in w) / sum(x["window_s"] for x in w)
        assert rate == pytest.approx(RATES[gid], rel=0.2)


SLOW_SUBSCRIBER = """
import json, os, sys, time, zenoh
conf = zenoh.Config()
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("listen/endpoints", "[]")
conf.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
session = zenoh.open(conf)
count = [0]
def on_pose(sample):
    count[0] += 1
    time.sleep(0.05)  # 20 messages a second, from a 1 kHz glove
sub = session.declare_subscriber("gloved/*/pose", on_pose)
print("ready", flush=True)
time.sleep(float(sys.argv[2]))
print(count[0], flush=True)
os._exit(0)
"""


def test_a_slow_subscriber_never_slows_the_reader(tmp_path: pathlib.Path) -> None:
    """A subscriber that takes 50 ms per message, in its own process, on a 1 kHz glove, with the
    default congestion control (DROP): another subscriber (also its own process) still gets
    every frame in order, and the glove's rate is kept."""
    import subprocess
    import sys

    models = tmp_path / "models"
    make_test_model(models)
    ep = f"tcp/127.0.0.1:{free_port()}"
    fake = FakeGlove(VHandFake(glove_id=9), rate_hz=1000)
    slow = None
    subs: list[Subscriber] = []
    try:
        fake.start()
        with gloved(
            stream_args(ep=ep, models=models, profiles=tmp_path / "p", ports=[f"vhand:{fake.path}"])
        ) as daemon:
            subs = [
                Subscriber(ep, "gloved/*/pose", tmp_path / "pose"),
                Subscriber(ep, "gloved/*/latency", tmp_path / "latency"),
            ]
            assert subs[0].wait_first() and subs[1].wait_first(), daemon.log
            slow = subprocess.Popen(
                [sys.executable, "-c", SLOW_SUBSCRIBER, ep, "3"], stdout=subprocess.PIPE, text=True
            )
            assert slow.stdout is not None and slow.stdout.readline().strip() == "ready"
            t_slow = fake.frames_sent
            slow_count = int(slow.stdout.readline())
            slow.wait(10)
            sent_until = fake.frames_sent
            time.sleep(1.0)
            got = [p["device_seq"] for _, p in subs[0].stop()]
            windows = [p for _, p in subs[1].stop()]
            assert daemon.terminate()[0] == 0
    finally:
        for s in subs:
            if s.proc.poll() is None:
                s.proc.kill()
                s.proc.wait()
        if slow is not None and slow.poll() is None:
            slow.kill()
            slow.wait()
        if slow is not None and slow.stdout:
            slow.stdout.close()
        fake.close()
    assert 0 < slow_count < 200  # it really was slow
    assert got[0] < t_slow, "the healthy subscriber was there before the slow one came"
    assert got[: sent_until - got[0]] == list(range(got[0], sent_until)), "frames lost"
    rate = sum(w["frames"] for w in windows[1:]) / sum(w["window_s"] for w in windows[1:])
    assert rate > 900, rate


def test_lowlatency_streams_to_lowlatency_and_to_default_subscribers(
    tmp_path: pathlib.Path,
) -> None:
    """``[zenoh] lowlatency = true``: a subscriber that enables it too and one that does not
    (its link falls back to the normal transport) both get every pose, in order."""
    import zenoh
    from daemon_helpers import decode, zenoh_session

    from gloved.daemon.config import enable_lowlatency

    models = tmp_path / "models"
    make_test_model(models)
    ep = f"tcp/127.0.0.1:{free_port()}"
    config = tmp_path / "gloved.toml"
    config.write_text("[zenoh]\nlowlatency = true\n")
    got: dict[str, list[int]] = {"lowlatency": [], "default": []}
    sessions = []
    with FakeGlove(VHandFake(glove_id=7), rate_hz=100.0) as fake:
        fake.start()
        with gloved(
            stream_args(
                ep=ep,
                models=models,
                profiles=tmp_path / "profiles",
                ports=[f"vhand:{fake.path}"],
                config=str(config),
            )
        ) as daemon:
            try:
                conf = zenoh.Config()
                conf.insert_json5("scouting/multicast/enabled", "false")
                conf.insert_json5("listen/endpoints", "[]")
                conf.insert_json5("connect/endpoints", f'["{ep}"]')
                enable_lowlatency(conf)
                for name, session in (
                    ("lowlatency", zenoh.open(conf)),
                    ("default", zenoh_session(ep)),
                ):
                    sessions.append(session)
                    session.declare_subscriber(
                        "gloved/*/pose", lambda s, n=name: got[n].append(decode(s)["seq"])
                    )
                assert wait_for(lambda: min(len(v) for v in got.values()) >= 150, 20), (
                    {k: len(v) for k, v in got.items()},
                    daemon.log,
                )
            finally:
                for session in sessions:
                    session.close()
            rc, _ = daemon.terminate()
    assert rc == 0, daemon.log
    for name, seqs in got.items():
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), name
