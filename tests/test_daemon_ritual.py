"""The calibration ritual end to end, a corrupt profile set aside, unplug/replug, SIGHUP.

A test plays the user: it reads the prompts on ``gloved/<glove>/status`` and moves the fake
glove's sensors accordingly (open hand, then fist), like a person following ``glovectl
calibrate``.
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import threading
import time

import msgpack
import pytest
from daemon_helpers import (
    constant_motion,
    decode,
    free_port,
    gloved,
    make_test_model,
    wait_for,
    zenoh_session,
)

from gloved.drivers.fake import FakeGlove
from gloved.drivers.vhand import VHandFake

pytestmark = pytest.mark.slow

GLOVE = "dg5-vhand-0001-unknown"
OPEN = [150.0, 120.0, 130.0, 125.0, 140.0]
FIST = [600.0, 800.0, 820.0, 790.0, 760.0]
FIST_RING_STUCK = [600.0, 800.0, 820.0, 125.0, 760.0]

CONFIG = """
[daemon]
log_level = "info"
[calibration]
countdown_s = 0.4
hold_s = 0.5
attempts = 3
[latency]
p99_warn_ms = 50.0
[publish]
# these tests check ordering and continuity of the daemon's own stream; Zenoh's DROP policy
# under CPU overload is the slow-subscriber test's subject (test_daemon_stream.py)
pose_congestion = "block"
"""


class Follower:
    """Collects statuses and poses; moves the fake's hand when the prompt says so."""

    def __init__(self, fake: FakeGlove) -> None:
        self.fake = fake
        self.statuses: list[dict] = []
        self.poses: list[dict] = []
        self.fist = FIST
        self.lock = threading.Lock()

    def on_status(self, sample: object) -> None:
        st = decode(sample)
        with self.lock:
            self.statuses.append(st)
        ritual = st.get("ritual")
        if ritual and ritual["step"] == "neutral":
            self.fake.motion = constant_motion(OPEN)
        elif ritual and ritual["step"] == "closed":
            self.fake.motion = constant_motion(self.fist)

    def on_pose(self, sample: object) -> None:
        self.poses.append(decode(sample))

    def states(self) -> list[str]:
        with self.lock:
            return [s["state"] for s in self.statuses]

    def last(self) -> dict:
        with self.lock:
            return self.statuses[-1] if self.statuses else {}


def _link(target: str, link: pathlib.Path) -> None:
    tmp = link.with_name(link.name + ".new")
    tmp.unlink(missing_ok=True)
    os.symlink(target, tmp)
    os.replace(tmp, link)


def test_ritual_corrupt_profile_replug_and_reload(tmp_path: pathlib.Path) -> None:
    models = tmp_path / "models"
    make_test_model(models)
    profiles = tmp_path / "profiles"
    # a corrupt profile for this glove and user: set aside, never overwritten; ritual runs
    bad = profiles / "default" / f"{GLOVE}.json"
    bad.parent.mkdir(parents=True)
    bad.write_text('{"format": "gloved-profile", "version": 1, "user": ')
    config = tmp_path / "gloved.toml"
    config.write_text(CONFIG)
    link = tmp_path / "glove0"
    ep = f"tcp/127.0.0.1:{free_port()}"

    fake = FakeGlove(VHandFake(glove_id=1), motion=constant_motion(OPEN), rate_hz=100)
    fake.on_replug = lambda path: _link(path, link)
    follower = Follower(fake)
    session = None
    subs = []
    try:
        fake.start()
        _link(fake.path, link)
        session = zenoh_session(ep)
        subs = [
            session.declare_subscriber(f"gloved/{GLOVE}/status", follower.on_status),
            session.declare_subscriber(f"gloved/{GLOVE}/pose", follower.on_pose),
        ]
        args = [
            "--config",
            str(config),
            "--port",
            f"vhand:{link}",
            "--listen",
            ep,
            "--model-dir",
            str(models),
            "--profile-dir",
            str(profiles),
        ]
        with gloved(args) as daemon:
            # 1. no usable profile -> the ritual runs by itself and saves one
            assert wait_for(lambda: follower.last().get("cal") == "user", 15), daemon.log
            st = follower.last()
            assert st["state"] == "STREAMING" and st["profile"] == str(bad)
            states = follower.states()
            assert states.index("CALIBRATING") < states.index("STREAMING")
            aside = [p.name for p in bad.parent.iterdir() if ".corrupt-" in p.name]
            assert len(aside) == 1, list(bad.parent.iterdir())
            assert "unusable" in daemon.log and aside[0] in daemon.log
            saved = json.loads(bad.read_text())
            assert saved["glove"] == GLOVE and len(saved["calibration"]["offset"]) == 5
            # poses flowed all along, flagged while calibrating (the status saying "user" can
            # arrive before the first pose estimated with the new profile: wait for that pose)
            assert wait_for(lambda: follower.poses[-1]["cal"] == "user", 5)
            cals = [p["cal"] for p in follower.poses]
            assert "calibrating" in cals and cals[-1] == "user"
            seqs = [p["seq"] for p in follower.poses]
            assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))

            # 2. the calibration queryable answers with the saved profile
            replies = list(session.get(f"gloved/{GLOVE}/calibration", timeout=2))
            cal = msgpack.unpackb(replies[0].ok.payload.to_bytes())
            assert cal["source"] == "profile" and cal["user"] == "default"

            # 3. on request, for user bob; a stuck ring finger is named, then a good try
            follower.fist = FIST_RING_STUCK
            n = len(follower.statuses)
            replies = list(
                session.get(
                    f"gloved/{GLOVE}/@calibrate",
                    payload=msgpack.packb({"action": "start", "user": "bob"}),
                    timeout=2,
                )
            )
            reply = msgpack.unpackb(replies[0].ok.payload.to_bytes())
            assert reply["accepted"] is True, reply
            assert wait_for(
                lambda: any((s.get("ritual") or {}).get("retry") for s in follower.statuses[n:]), 10
            ), daemon.log
            retry = next(
                s["ritual"]["retry"]
                for s in follower.statuses[n:]
                if (s.get("ritual") or {}).get("retry")
            )
            assert "ring" in retry and "thumb" not in retry
            follower.fist = FIST
            assert wait_for(
                lambda: (
                    follower.last().get("user") == "bob"
                    and follower.last().get("state") == "STREAMING"
                ),
                10,
            ), daemon.log
            assert (profiles / "bob" / f"{GLOVE}.json").exists()
            steps = {
                s["ritual"]["step"]: s["ritual"]["prompt"]
                for s in follower.statuses[n:]
                if s.get("ritual")
            }
            assert {"neutral", "closed", "tabletop", "hook"} <= set(steps)
            assert steps["neutral"].startswith("Hold your hand open and relaxed")
            assert steps["closed"].startswith("Make a fist")

            # 4. malformed requests get an error reply, the daemon carries on
            for payload in (
                b"\xc1",
                msgpack.packb([1, 2]),
                msgpack.packb({"action": "start", "hold_s": "x"}),
                msgpack.packb({"action": "start", "user": "../../etc"}),
                msgpack.packb({"user": "bob"}),
                b"",
                b"\x80" * 10000,
            ):
                r = list(session.get(f"gloved/{GLOVE}/@calibrate", payload=payload, timeout=2))
                assert r and r[0].err is not None
            assert follower.last()["state"] == "STREAMING"

            # 5. unplug and replug on a new pty path: streaming resumes within 2 s
            fake.unplug()
            assert wait_for(lambda: follower.last().get("state") == "LOST", 5), daemon.log
            time.sleep(0.5)
            t_replug = time.monotonic()
            count = len(follower.poses)
            fake.replug()
            assert wait_for(lambda: len(follower.poses) > count, 5), daemon.log
            resumed = time.monotonic() - t_replug
            assert resumed < 2.0, f"resumed after {resumed:.2f} s"
            assert follower.poses[-1]["cal"] == "user"
            assert follower.poses[count]["seq"] == follower.poses[count - 1]["seq"] + 1

            # 6. SIGHUP: a good config is reloaded, a broken one is refused and kept running
            lat: list[dict] = []
            lat_sub = session.declare_subscriber(
                f"gloved/{GLOVE}/latency", lambda s: lat.append(decode(s))
            )
            subs.append(lat_sub)
            config.write_text(CONFIG.replace("50.0", "20.0"))
            daemon.proc.send_signal(signal.SIGHUP)
            assert wait_for(lambda: "configuration reloaded" in daemon.log, 5), daemon.log
            # the new latency bound applies live, within a report or two
            assert wait_for(lambda: lat and lat[-1]["p99_bound_ns"] == 20_000_000, 5), lat[-1:]
            # a new user: the glove switches to erin, who has no profile, so the ritual runs
            config.write_text(CONFIG.replace('log_level = "info"', 'user = "erin"'))
            daemon.proc.send_signal(signal.SIGHUP)
            assert wait_for(
                lambda: (
                    follower.last().get("user") == "erin" and follower.last().get("cal") == "user"
                ),
                10,
            ), daemon.log
            assert (profiles / "erin" / f"{GLOVE}.json").exists()
            st = list(session.get(f"gloved/{GLOVE}/status", timeout=2))
            assert msgpack.unpackb(st[0].ok.payload.to_bytes())["user"] == "erin"
            config.write_text(CONFIG + "\n[latency]\nbogus = 1\n")
            daemon.proc.send_signal(signal.SIGHUP)
            assert wait_for(lambda: "reload refused" in daemon.log, 5), daemon.log
            count = len(follower.poses)
            assert wait_for(lambda: len(follower.poses) > count + 10, 3)
            rc, _ = daemon.terminate()
            assert rc == 0, daemon.log
    finally:
        for s in subs:
            s.undeclare()
        if session is not None:
            session.close()
        fake.close()
