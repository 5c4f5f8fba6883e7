"""The hand skeleton on ``gloved/<glove>/skeleton``: published only while someone subscribes.

A real daemon on a fake VHand glove (a real pty) with subscribers in their own processes: every
skeleton decodes as the wire contract says (26 joints, unit quaternions), follows the poses'
``seq`` one for one and is the estimator's skeleton of that pose. In process, with a real Zenoh
session, the frame loop's publish step (``PortWorker._sender``): with no skeleton subscriber
the skeleton is never computed nor put (the matching status is false, the counter stays 0),
whoever else subscribes; with one it is, for the glove's hand and the user's hand size.
"""

from __future__ import annotations

import math
import pathlib
import threading
import time
from types import SimpleNamespace
from typing import Any

import pytest
import zenoh
from daemon_helpers import (
    Subscriber,
    decode,
    free_port,
    gloved,
    make_test_model,
    wait_for,
    zenoh_session,
)

from gloved.daemon import hand, wire
from gloved.drivers.fake import FakeGlove
from gloved.drivers.vhand import VHandFake

pytestmark = pytest.mark.slow

N = len(wire.SKELETON_JOINTS)


def _check(skel: dict[str, Any]) -> None:
    """One skeleton message as the contract says: 26 joints, unit quaternions."""
    wire.check_skeleton(skel)
    assert len(skel["positions"]) == 3 * N == 78
    assert len(skel["orientations"]) == 4 * N and len(skel["radii"]) == N
    q = skel["orientations"]
    for i in range(N):
        assert math.fsum(c * c for c in q[4 * i : 4 * i + 4]) == pytest.approx(1.0, abs=1e-5)
    assert all(r > 0 for r in skel["radii"])
    assert skel["positions"][3:6] == [0.0, 0.0, 0.0]  # the wrist at the origin


def _same_skeleton(skel: dict[str, Any], pose: dict[str, Any], h_size: float | None) -> None:
    positions, orientations, radii = hand.skeleton(
        pose["angles"], pose["ratios"], h_size, skel["hand"]
    )
    # the message's binary32 values against the skeleton of the pose's binary32 angles
    assert skel["positions"] == pytest.approx(positions, abs=2e-6)
    assert skel["orientations"] == pytest.approx(orientations, abs=2e-6)
    assert skel["radii"] == pytest.approx(radii, abs=2e-6)


def test_the_skeleton_follows_the_poses_while_subscribed(tmp_path: pathlib.Path) -> None:
    models = tmp_path / "models"
    make_test_model(models)
    ep = f"tcp/127.0.0.1:{free_port()}"
    fake = FakeGlove(VHandFake(glove_id=5), rate_hz=200.0, seed=5)
    gid = "dg5-vhand-0005-unknown"
    subs: list[Subscriber] = []
    try:
        fake.start()
        config = tmp_path / "gloved.toml"
        # every pose and skeleton arrives on a loaded machine (see tests/test_daemon_stream.py)
        config.write_text('[publish]\npose_congestion = "block"\n')
        args = ["--config", str(config), "--listen", ep, "--model-dir", str(models)]
        args += ["--profile-dir", str(tmp_path / "profiles"), "--no-calibrate"]
        args += ["--port", f"vhand:{fake.path}"]
        with gloved(args) as daemon:
            subs = [
                Subscriber(ep, key, tmp_path / f"sub{i}")
                for i, key in enumerate((wire.POSE_ALL, wire.SKELETON_ALL))
            ]
            assert all(s.wait_first(20) for s in subs), daemon.log
            time.sleep(2.0)
            received = [s.stop() for s in subs]
            rc, _ = daemon.terminate()
        assert rc == 0, daemon.log
    finally:
        for s in subs:
            if s.proc.poll() is None:
                s.proc.kill()
                s.proc.wait()
        fake.close()

    poses = {p["seq"]: p for _, p in received[0] if p["glove"] == gid}
    skeletons = [s for _, s in received[1]]
    assert len(skeletons) > 200, f"{len(skeletons)} skeletons in 2 s at 200 Hz"
    seqs = [s["seq"] for s in skeletons]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "skeleton seq must step by 1"
    # once both subscriptions are routed, every pose has its skeleton and the other way round
    lo, hi = max(seqs[0], min(poses)), min(seqs[-1], max(poses))
    both = [s for s in skeletons if lo <= s["seq"] <= hi]
    assert len(both) > 200 and all(s["seq"] in poses for s in both)
    for s in skeletons:
        assert s["glove"] == gid
        assert s["hand"] == "right" and s["h_size_cm"] is None  # hand unknown, no profile
    for s in both[:: max(1, len(both) // 100)]:
        _check(s)
        pose = poses[s["seq"]]
        assert (s["t_ns"], s["t_mono_ns"]) == (pose["t_ns"], pose["t_mono_ns"])
        _same_skeleton(s, pose, None)
    # the fake glove moves: so does the skeleton
    assert len({tuple(s["positions"]) for s in both}) > 10


def _peer(ep: str) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", f'["{ep}"]')
    return zenoh.open(conf)


def test_no_skeleton_is_computed_or_put_without_a_subscriber(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gloved.daemon.channel import GloveChannel
    from gloved.daemon.profiles import Profile
    from gloved.daemon.reader import PortWorker
    from gloved.drivers.base import PortSpec
    from gloved.estimator.estimator import PlainEstimate

    computed = []
    real = hand.skeleton

    def counting(*args: Any) -> Any:
        computed.append(args)
        return real(*args)

    monkeypatch.setattr(hand, "skeleton", counting)
    ep = f"tcp/127.0.0.1:{free_port()}"
    gid = "dg5-vhand-vh0042-left"
    session = _peer(ep)
    client = zenoh_session(ep)
    ch = GloveChannel(session, gid)
    try:
        ch.found(wire.glove_info("dg5-vhand", "dg5-vhand", "VH0042", "left", "", 100.0, "/x"))
        ch.identified(["scissors", "zip_tie"], None, "identified")
        worker = PortWorker(
            PortSpec("/dev/null", "dg5-vhand"),
            cfg=SimpleNamespace(),  # type: ignore[arg-type]
            opener=lambda *a: None,  # type: ignore[arg-type,return-value]
            channel_for=lambda *a: ch,
            models=hand.ModelCache(),
            profiles=lambda: None,  # type: ignore[arg-type,return-value]
            stop=threading.Event(),
        )
        send = worker._sender(ch)
        estimate = PlainEstimate([20.0] * 15, [0.75, 0.25], 0.9)

        def frames(n: int) -> None:
            for i in range(n):
                t = time.monotonic_ns()
                frame = SimpleNamespace(
                    t_wall_ns=time.time_ns(),
                    t_read_ns=t,
                    raw=(1.0, 2.0, 3.0, 4.0, 5.0),
                    device_seq=i,
                    extras={},
                )
                send(frame, estimate, t)  # type: ignore[arg-type]

        # others subscribe to the pose and raw, not to the skeleton: nothing computed, nothing put
        poses: list[Any] = []
        pose_sub = client.declare_subscriber(wire.POSE_ALL, poses.append)
        raw_sub = client.declare_subscriber(wire.key(gid, "raw"), lambda s: None)
        assert wait_for(lambda: ch.raw_wanted, 10)
        frames(50)
        assert wait_for(lambda: len(poses) == 50, 10)
        assert not ch.skeleton_wanted
        assert ch.skeletons == 0 and computed == []

        # a subscriber: every frame's skeleton, for the glove's hand and the profile's size
        ch.profile = Profile("ann", gid, "dg5-vhand", 1, {"h_size_cm": 20.5})
        got: list[dict[str, Any]] = []
        sub = client.declare_subscriber(wire.SKELETON_ALL, lambda s: got.append(decode(s)))
        assert wait_for(lambda: ch.skeleton_wanted, 10)
        first = ch.seq
        frames(20)
        assert wait_for(lambda: len(got) == 20, 10), len(got)
        assert ch.skeletons == 20 and len(computed) == 20
        assert [s["seq"] for s in got] == list(range(first, first + 20))
        for s in got:
            _check(s)
            assert (s["glove"], s["hand"], s["h_size_cm"]) == (gid, "left", 20.5)
        pose = {"angles": estimate.angles, "ratios": {"scissors": 0.75, "zip_tie": 0.25}}
        _same_skeleton(got[0], pose, 20.5)  # (one more call of hand.skeleton)

        # the subscriber leaves: the skeleton stops again
        sub.undeclare()
        assert wait_for(lambda: not ch.skeleton_wanted, 10)
        frames(20)
        assert ch.skeletons == 20 and len(computed) == 21
        pose_sub.undeclare()
        raw_sub.undeclare()
    finally:
        ch.close()
        client.close()
        session.close()
