"""The shipped Zenoh access control, through real sessions on loopback: in the studio (a router
with deploy/zenohd-studio.json5, gloved with deploy/zenoh-studio.json5) a peer without rights
cannot connect, a viewer reads but cannot calibrate or publish poses, an operator calibrates; on
one PC (deploy/zenoh-one-pc.json5) loopback TCP reads but cannot calibrate, the control socket
can. The files are the shipped ones, with only addresses, paths and passwords replaced.
"""

from __future__ import annotations

import contextlib
import json
import pathlib
import time
from collections.abc import Iterator
from typing import Any

import msgpack
import pytest
import zenoh
from daemon_helpers import (
    ROOT,
    constant_motion,
    decode,
    free_port,
    gloved,
    make_test_model,
    wait_for,
)

from gloved.daemon import wire
from gloved.drivers.fake import FakeGlove
from gloved.drivers.vhand import VHandFake

DEPLOY = ROOT / "deploy"
GLOVE = "dg5-vhand-0009-unknown"
OPEN = [150.0, 120.0, 130.0, 125.0, 140.0]
USERS = {"gloved": "daemon-pw", "viewer": "viewer-pw", "operator": "operator-pw"}
START = msgpack.packb({"action": "start"})
CANCEL = msgpack.packb({"action": "cancel"})


def client(endpoint: str, user: str | None = None, password: str | None = None) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    if user is not None:
        conf.insert_json5("transport/auth/usrpwd", json.dumps({"user": user, "password": password}))
    return zenoh.open(conf)


def calibrate(session: zenoh.Session, payload: bytes) -> list[dict[str, Any]]:
    return [
        decode(r.ok)
        for r in session.get(wire.key(GLOVE, wire.CALIBRATE), payload=payload, timeout=1.5)
        if r.ok is not None
    ]


def statuses(session: zenoh.Session) -> list[dict[str, Any]]:
    return [decode(r.ok) for r in session.get(wire.STATUS_ALL, timeout=1.5) if r.ok is not None]


@contextlib.contextmanager
def daemon_with(tmp_path: pathlib.Path, zenoh_file: pathlib.Path) -> Iterator[Any]:
    models = tmp_path / "models"
    make_test_model(models)
    config = tmp_path / "gloved.toml"
    config.write_text(
        f'[zenoh]\nconfig_file = "{zenoh_file}"\n[calibration]\nauto = false\ncountdown_s = 1.0\n'
    )
    fake = FakeGlove(VHandFake(glove_id=9), motion=constant_motion(OPEN), rate_hz=100)
    try:
        fake.start()
        args = [
            "--config",
            str(config),
            "--port",
            f"vhand:{fake.path}",
            "--model-dir",
            str(models),
            "--profile-dir",
            str(tmp_path / "profiles"),
        ]
        with gloved(args) as daemon:
            yield daemon
    finally:
        fake.close()


def test_studio_router_lets_viewers_read_and_only_operators_calibrate(
    tmp_path: pathlib.Path,
) -> None:
    router_ep = f"tcp/127.0.0.1:{free_port()}"
    users = tmp_path / "users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in USERS.items()))
    users.chmod(0o600)
    conf = zenoh.Config.from_file(str(DEPLOY / "zenohd-studio.json5"))
    conf.insert_json5("listen/endpoints", json.dumps([router_ep]))
    conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(users)))
    sock = tmp_path / "control.sock"
    studio = (DEPLOY / "zenoh-studio.json5").read_text()
    assert "tcp/studio-router:7447" in studio and "CHANGE-ME-daemon-password" in studio
    daemon_file = tmp_path / "zenoh-studio.json5"
    daemon_file.write_text(
        studio.replace("tcp/studio-router:7447", router_ep)
        .replace("/run/gloved/control.sock", str(sock))
        .replace("CHANGE-ME-daemon-password", USERS["gloved"])
    )
    with zenoh.open(conf) as _router, daemon_with(tmp_path, daemon_file) as daemon:
        viewer = client(router_ep, "viewer", USERS["viewer"])
        operator = client(router_ep, "operator", USERS["operator"])
        try:
            assert wait_for(
                lambda: [s for s in statuses(viewer) if s["state"] == "STREAMING"], 30, 0.3
            ), daemon.log
            # no account, a wrong password: no session at all
            for user, password in ((None, None), ("operator", "guess"), ("mallory", "x")):
                with pytest.raises(zenoh.ZError):
                    client(router_ep, user, password).close()
            # a viewer reads poses and status ...
            poses: list[dict[str, Any]] = []
            sub = viewer.declare_subscriber(wire.POSE_ALL, lambda s: poses.append(decode(s)))
            assert wait_for(lambda: len(poses) > 10, 10), daemon.log
            # ... but its calibrate request never reaches gloved, and nothing starts
            assert calibrate(viewer, START) == []
            time.sleep(0.5)
            assert [s["state"] for s in statuses(viewer)] == ["STREAMING"]
            # ... and poses it publishes reach no one
            fakes: list[Any] = []
            spy = operator.declare_subscriber(wire.key("impostor", "pose"), fakes.append)
            time.sleep(0.3)
            for _ in range(5):
                viewer.put(wire.key("impostor", "pose"), b"\x80")
            time.sleep(0.5)
            assert fakes == []
            # an operator calibrates and cancels
            replies = calibrate(operator, START)
            assert len(replies) == 1 and replies[0]["accepted"], replies
            assert wait_for(lambda: [s for s in statuses(viewer) if s["state"] == "CALIBRATING"], 5)
            assert calibrate(operator, CANCEL)[0]["accepted"]
            assert wait_for(lambda: "for user default cancelled" in daemon.log, 5), daemon.log
            sub.undeclare()
            spy.undeclare()
        finally:
            viewer.close()
            operator.close()


def test_one_pc_loopback_reads_and_the_control_socket_calibrates(tmp_path: pathlib.Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    sock = tmp_path / "control.sock"
    one_pc = (DEPLOY / "zenoh-one-pc.json5").read_text()
    assert "tcp/127.0.0.1:7447" in one_pc
    zfile = tmp_path / "zenoh-one-pc.json5"
    zfile.write_text(
        one_pc.replace("tcp/127.0.0.1:7447", ep).replace("/run/gloved/control.sock", str(sock))
    )

    def connect(endpoint: str) -> zenoh.Session | None:
        try:
            return client(endpoint)
        except zenoh.ZError:  # gloved is not listening yet
            return None

    with daemon_with(tmp_path, zfile) as daemon:
        tcp = wait_for(lambda: connect(ep), 20, 0.2)
        assert tcp is not None, daemon.log
        try:
            assert wait_for(
                lambda: [s for s in statuses(tcp) if s["state"] == "STREAMING"], 30, 0.3
            ), daemon.log
            assert calibrate(tcp, START) == []  # refused by Zenoh: no reply
            time.sleep(0.5)
            assert [s["state"] for s in statuses(tcp)] == ["STREAMING"]
            with client(f"unixsock-stream/{sock}") as control:
                replies = calibrate(control, START)
                assert len(replies) == 1 and replies[0]["accepted"], replies
                assert calibrate(control, CANCEL)[0]["accepted"]
        finally:
            tcp.close()
