"""The systemd unit and the install scripts: shape, hardening score, sd_notify protocol."""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import socket
import subprocess

import pytest

from gloved.daemon.sdnotify import Notifier

ROOT = pathlib.Path(__file__).resolve().parents[1]
UNIT = ROOT / "systemd" / "gloved.service"


def test_unit_is_notify_with_watchdog_and_unprivileged() -> None:
    text = UNIT.read_text()
    for line in (
        "Type=notify",
        "DynamicUser=yes",
        "NoNewPrivileges=yes",
        "CapabilityBoundingSet=",
        "ProtectSystem=strict",
        "StateDirectory=gloved",
        "ExecReload=/bin/kill -HUP",
    ):
        assert re.search(rf"^{re.escape(line)}", text, flags=re.M), line
    assert re.search(r"^WatchdogSec=\d+", text, flags=re.M)
    assert re.search(r"^MemoryMax=\d+[KMG]$", text, flags=re.M)
    assert re.search(r"^TasksMax=\d+$", text, flags=re.M)
    assert "SupplementaryGroups=gloved" in text


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze")
def test_systemd_analyze_security_rates_at_most_1_5() -> None:
    proc = subprocess.run(
        ["systemd-analyze", "security", "--offline=true", str(UNIT)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    m = re.search(r"Overall exposure level for gloved.service: ([0-9.]+)", proc.stdout)
    if m is None:
        pytest.skip(f"systemd-analyze could not rate the unit: {proc.stderr[-300:]}")
    assert float(m.group(1)) <= 1.5  # the README's figure


@pytest.mark.parametrize("script", ["install.sh", "uninstall.sh"])
def test_deploy_scripts_parse(script: str) -> None:
    path = ROOT / "deploy" / script
    assert os.access(path, os.X_OK)
    subprocess.run(["sh", "-n", str(path)], check=True, timeout=10)


def test_sd_notify_datagrams_and_watchdog(tmp_path: pathlib.Path) -> None:
    addr = str(tmp_path / "notify")
    server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    server.bind(addr)
    server.settimeout(2)
    try:
        n = Notifier({"NOTIFY_SOCKET": addr, "WATCHDOG_USEC": "2000000"})
        assert n.enabled and n.watchdog_s == 2.0
        n.ready("streaming")
        assert server.recv(1024) == b"READY=1\nSTATUS=streaming"
        n.watchdog()
        assert server.recv(1024) == b"WATCHDOG=1"
        n.watchdog()  # within half the interval: no second ping
        server.settimeout(0.1)
        with pytest.raises(TimeoutError):
            server.recv(1024)
        n.close()
    finally:
        server.close()
    off = Notifier({})
    assert not off.enabled and off.notify("READY=1") is False
    other = Notifier({"NOTIFY_SOCKET": addr, "WATCHDOG_USEC": "1000", "WATCHDOG_PID": "1"})
    assert other.watchdog_s is None
    other.close()


def test_gloved_notifies_ready_watchdog_and_stopping(tmp_path: pathlib.Path) -> None:
    import msgpack
    from daemon_helpers import free_port, gloved, wait_for, zenoh_session

    addr = str(tmp_path / "notify")
    ep = f"tcp/127.0.0.1:{free_port()}"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    server.bind(addr)
    server.settimeout(15)
    try:
        env = {"NOTIFY_SOCKET": addr, "WATCHDOG_USEC": "400000"}
        args = [
            "--port",
            f"vhand:{tmp_path / 'no-such-tty'}",
            "--listen",
            ep,
            "--profile-dir",
            str(tmp_path / "p"),
        ]
        with gloved(args, env=env) as daemon:
            messages = [server.recv(4096).decode()]
            assert messages[0].startswith("READY=1\nSTATUS=gloved"), daemon.log
            messages += [server.recv(4096).decode() for _ in range(3)]
            assert "WATCHDOG=1" in messages
            # the daemon status names the port it keeps trying, and why it fails
            session = zenoh_session(ep)
            try:

                def ports() -> list:
                    replies = list(session.get("gloved/@daemon/*/status", timeout=1))
                    return [
                        row
                        for r in replies
                        if r.ok
                        for row in msgpack.unpackb(r.ok.payload.to_bytes())["ports"]
                    ]

                rows = wait_for(ports, 5)
            finally:
                session.close()
            assert rows[0]["state"] in ("opening", "waiting")
            assert "no-such-tty" in rows[0]["port"]
            rc, dt = daemon.terminate()
            assert rc == 0 and dt < 1.0, daemon.log
            server.settimeout(0.5)
            rest = []
            try:
                while True:
                    rest.append(server.recv(4096).decode())
            except TimeoutError:
                pass
            assert "STOPPING=1" in rest
    finally:
        server.close()
