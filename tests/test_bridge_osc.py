"""OSC out, received by a python-osc server on 127.0.0.1 (real UDP).

In process: one pose in the ``gloved`` preset is one bundle whose messages carry the pose's
numbers; the ``vrchat`` preset sends ``/avatar/parameters/...`` floats in 0..1 and is rate
limited. End to end: a real daemon on a fake VHand glove (a real pty) and ``gloved-bridge --osc``
in its own process; the server receives the poses in order with their angles.
"""

from __future__ import annotations

import pathlib
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from daemon_helpers import ROOT, Subscriber, free_port, gloved, make_test_model, wait_for
from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import BlockingOSCUDPServer

from gloved.bridges import osc
from gloved.bridges.config import ConfigError, parse
from gloved.drivers.fake import FakeGlove
from gloved.drivers.vhand import VHandFake
from gloved.testing import spawn

POSE = {
    "glove": "dg5-vhand-vh0042-left",
    "seq": 41,
    "t_ns": 1_781_000_000_123_456_789,
    "angles": [0.0, 30.0, 80.0, 45.0, 110.0, 200.0, -10.0] + [0.0] * 8,
    "ratios": {"scissors": 0.75, "screwdriver": 0.25},
    "confidence": 0.5,
}


class Server:
    """A python-osc UDP server on 127.0.0.1 in a thread, keeping (address, args) received in
    the order they arrive (one thread reads every datagram; a thread per datagram, python-osc's
    threading server, can record them out of order and falls behind on a busy machine)."""

    def __init__(self) -> None:
        self.got: list[tuple[str, tuple[Any, ...]]] = []
        self.lock = threading.Lock()
        d = Dispatcher()
        d.set_default_handler(self._on)
        self.server = BlockingOSCUDPServer(("127.0.0.1", 0), d)
        self.server.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.port = self.server.server_address[1]
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def _on(self, address: str, *args: Any) -> None:
        with self.lock:
            self.got.append((address, args))

    def messages(self) -> list[tuple[str, tuple[Any, ...]]]:
        with self.lock:
            return list(self.got)

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def server() -> Iterator[Server]:
    s = Server()
    try:
        yield s
    finally:
        s.close()


def test_curls_are_each_fingers_mean_bend_in_0_to_1() -> None:
    c = osc.curls(POSE["angles"])
    # thumb: 0/50, 30/60, 80/80 -> (0 + 0.5 + 1) / 3; index: 45/90, 110/110, 200/90 clipped 1
    assert c[0] == pytest.approx(0.5) and c[1] == pytest.approx((0.5 + 1 + 1) / 3)
    assert c[2] == 0.0  # hyperextension counts as open
    assert osc.curls([0.0] * 15) == [0.0] * 5
    assert osc.curls(list(osc.FLEX_RANGE_DEG)) == [1.0] * 5


def test_a_pose_is_one_bundle_of_its_numbers(server: Server) -> None:
    bridge = osc.OscBridge(osc.OscConfig(enabled=True, port=server.port))
    try:
        bridge.on_pose(POSE, "left")
        assert wait_for(lambda: len(server.messages()) >= 11, 10)
    finally:
        bridge.close()
    got = dict(server.messages())
    base = "/gloved/dg5-vhand-vh0042-left"
    assert got[f"{base}/seq"] == (41,)
    assert list(got[f"{base}/angles"]) == pytest.approx(POSE["angles"], abs=1e-4)
    curls = osc.curls(POSE["angles"])
    assert list(got[f"{base}/curls"]) == pytest.approx(curls, abs=1e-6)
    for finger, c in zip(("thumb", "index", "middle", "ring", "little"), curls, strict=True):
        assert got[f"{base}/curl/{finger}"] == pytest.approx((c,), abs=1e-6)
    assert got[f"{base}/ratio/scissors"] == pytest.approx((0.75,))
    assert got[f"{base}/ratio/screwdriver"] == pytest.approx((0.25,))
    assert got[f"{base}/confidence"] == pytest.approx((0.5,))
    assert len(server.messages()) == 1 + 1 + 1 + 5 + 2 + 1
    assert bridge.sent == 1  # one datagram


def test_the_vrchat_preset_sends_avatar_parameters_in_0_to_1(server: Server) -> None:
    assert osc.OscBridge(osc.OscConfig(preset="vrchat")).min_interval_ns == 1e9 // 60
    cfg = osc.OscConfig(enabled=True, port=server.port, preset="vrchat", rate_hz=0.05)
    bridge = osc.OscBridge(cfg)
    try:
        bridge.on_pose(POSE, "left")
        bridge.on_pose(POSE, "left")  # within 20 s of the first: skipped
        assert bridge.skipped == 1
        assert wait_for(lambda: len(server.messages()) >= 20, 10)
    finally:
        bridge.close()
    got = dict(server.messages())
    assert len(got) == 20
    assert all(a.startswith("/avatar/parameters/Left") for a in got)
    assert all(len(v) == 1 and isinstance(v[0], float) and 0 <= v[0] <= 1 for v in got.values())
    assert got["/avatar/parameters/LeftThumbCurl"] == pytest.approx((0.5,))
    assert got["/avatar/parameters/LeftThumbIP"] == pytest.approx((1.0,))
    assert got["/avatar/parameters/LeftIndexPIP"] == pytest.approx((1.0,))
    assert got["/avatar/parameters/LeftIndexMCP"] == pytest.approx((0.5,))
    assert got["/avatar/parameters/LeftLittleDIP"] == (0.0,)
    names = {a.rsplit("/", 1)[1] for a in got}
    assert names == {
        f"Left{f}{j}"
        for f, joints in [("Thumb", ("Curl", "CMC", "MCP", "IP"))]
        + [(f, ("Curl", "MCP", "PIP", "DIP")) for f in ("Index", "Middle", "Ring", "Little")]
        for j in joints
    }


def test_no_receiver_is_no_error() -> None:
    bridge = osc.OscBridge(osc.OscConfig(enabled=True, port=free_port()))
    try:
        for _ in range(3):
            bridge.on_pose(POSE, "right")
    finally:
        bridge.close()
    assert bridge.sent + bridge.dropped == 3


def test_the_osc_section_is_checked() -> None:
    cfg = parse({"osc": {"enabled": True, "port": 9001, "preset": "vrchat", "rate_hz": 30}})
    assert (cfg.osc.port, cfg.osc.preset, cfg.osc.rate_hz) == (9001, "vrchat", 30)
    for bad in ({"port": 0}, {"preset": "tuio"}, {"host": "localhost"}, {"rate_hz": -1}):
        with pytest.raises(ConfigError, match=r"\[osc\]"):
            parse({"osc": bad})


@pytest.mark.slow
def test_the_daemons_poses_arrive_over_osc_in_order(tmp_path: pathlib.Path, server: Server) -> None:
    models = tmp_path / "models"
    make_test_model(models)
    ep = f"tcp/127.0.0.1:{free_port()}"
    fake = FakeGlove(VHandFake(glove_id=8), rate_hz=100.0, seed=8)
    config = tmp_path / "gloved.toml"
    config.write_text('[publish]\npose_congestion = "block"\n')
    poses: dict[int, dict[str, Any]] = {}
    proc = None
    try:
        fake.start()
        args = ["--config", str(config), "--listen", ep, "--model-dir", str(models)]
        args += ["--profile-dir", str(tmp_path / "profiles"), "--no-calibrate"]
        args += ["--port", f"vhand:{fake.path}"]
        with gloved(args):
            # the poses, seen by a subscriber of its own (in its own process)
            sub = Subscriber(ep, "gloved/*/pose", tmp_path / "poses")
            assert sub.wait_first(60), "the daemon streams no poses"
            proc = spawn(
                [sys.executable, "-m", "gloved.bridges.main", "--connect", ep,
                 "--osc", f"127.0.0.1:{server.port}"],
                stderr=(tmp_path / "bridge.log").open("w"), stdout=subprocess.DEVNULL, cwd=ROOT,
            )  # fmt: skip

            def seqs() -> list[int]:
                return [a[0] for addr, a in server.messages() if addr.endswith("/seq")]

            assert wait_for(lambda: len(seqs()) > 100, 60), "no OSC bundles"
            fake.mute()  # no more poses: everything sent can arrive
            time.sleep(1.0)
            poses = {p["seq"]: p for _, p in sub.stop()}
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(10)
        fake.close()
    got = seqs()
    assert got == sorted(got) and len(set(got)) == len(got)  # in order, none twice
    # UDP on loopback: nothing lost at 100 Hz, from the first bundle on
    sent = [s for s in sorted(poses) if s >= got[0]]
    assert sent, (len(poses), got[:3])
    both = [s for s in got if s <= sent[-1]]
    log = (tmp_path / "bridge.log").read_text()
    assert both == sent[: len(both)], (sorted(set(sent[: len(both)]) - set(both)), log)
    assert len(both) > 100
    msgs = server.messages()
    angles = [a for addr, a in msgs if addr.endswith("/angles")]
    checked = 0
    for s, a in zip(got, angles, strict=True):
        if s in poses:
            assert list(a) == pytest.approx(poses[s]["angles"], abs=1e-4)
            checked += 1
    assert checked > 50, (len(poses), sorted(poses)[:3], got[:3])


def test_gloved_bridge_refuses_a_bad_config_and_no_bridge(tmp_path: pathlib.Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "gloved.bridges.main", *args],
            capture_output=True, text=True, cwd=ROOT, timeout=120, check=False,
        )  # fmt: skip

    r = run("--seconds", "0.1")
    assert r.returncode == 2 and "no bridge enabled" in r.stderr
    bad = tmp_path / "gloved.toml"
    bad.write_text("[osc]\nenabled = true\nport = 70000\n")
    r = run("--config", str(bad))
    assert r.returncode == 2 and "[osc] port = 70000" in r.stderr and "fix:" in r.stderr
    r = run("--osc", "nonsense")
    assert r.returncode == 2
