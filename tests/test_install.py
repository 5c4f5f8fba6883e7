"""deploy/install.sh and uninstall.sh into a folder (``--root``): they touch nothing outside it,
the unit follows the overrides, credentials are the service's only, and uninstall removes
exactly what install wrote.

``groupadd``, ``groupdel``, ``udevadm``, ``systemctl`` and ``pip`` are replaced on PATH by
scripts that note every call, so a call on the host in ``--root`` mode fails the test instead
of changing the machine. The venv step (``pip install`` of the checkout, which needs PyPI) is
left out with ``--no-venv``."""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import stat
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
INSTALL = ROOT / "deploy" / "install.sh"
UNINSTALL = ROOT / "deploy" / "uninstall.sh"
HOST_COMMANDS = ("groupadd", "groupdel", "udevadm", "systemctl", "pip", "pip3")
#: host paths the scripts would write by default; none may change in --root mode
HOST_PATHS = ("/opt/gloved", "/etc/gloved", "/etc/systemd/system", "/etc/udev/rules.d",
              "/var/lib/gloved", "/var/lib/private")  # fmt: skip


def snapshot(path: pathlib.Path) -> dict[str, tuple[int, int]]:
    """relative path -> (mode, size) of everything under ``path``."""
    out = {}
    for p in sorted(path.rglob("*")):
        st = p.lstat()
        out[str(p.relative_to(path))] = (stat.S_IMODE(st.st_mode), st.st_size if p.is_file() else 0)
    return out


def host_state() -> dict[str, object]:
    state: dict[str, object] = {}
    for name in HOST_PATHS:
        p = pathlib.Path(name)
        state[name] = sorted(os.listdir(p)) if p.is_dir() else p.exists()
    group = subprocess.run(["getent", "group", "gloved"], capture_output=True, text=True)
    state["group"] = group.stdout
    return state


@pytest.fixture
def spy(tmp_path: pathlib.Path) -> tuple[dict[str, str], pathlib.Path]:
    """An environment whose PATH starts with logging stand-ins for the host commands."""
    bin_dir = tmp_path / "spy-bin"
    bin_dir.mkdir()
    log = tmp_path / "host-calls.log"
    for name in HOST_COMMANDS:
        script = bin_dir / name
        script.write_text(f'#!/bin/sh\necho "{name} $*" >> "{log}"\nexit 0\n')
        script.chmod(0o755)
    env = {k: v for k, v in os.environ.items() if k not in ("PREFIX", "CONF_DIR", "DESTDIR")}
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    return env, log


def run(argv: list[str], env: dict[str, str], **extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["sh", *map(str, argv)], env={**env, **extra}, capture_output=True, text=True, timeout=120
    )


def test_install_into_a_root_touches_nothing_else(spy, tmp_path: pathlib.Path) -> None:
    env, log = spy
    dest = tmp_path / "root"
    before = host_state()
    done = run([INSTALL, "--root", dest, "--no-venv"], env, CONF_DIR="/etc/gloved-lab")
    assert done.returncode == 0, done.stderr
    assert not log.exists(), log.read_text()  # no groupadd, udevadm, systemctl, pip
    assert host_state() == before

    tree = snapshot(dest)
    for path, mode in {
        "etc/systemd/system/gloved.service": 0o644,
        "etc/udev/rules.d/70-gloved.rules": 0o644,
        "etc/gloved-lab/gloved.toml": 0o644,
        "etc/gloved-lab/gloved.toml.example": 0o644,
        "etc/gloved-lab/zenoh-studio.json5.example": 0o644,
        "opt/gloved/install-manifest": 0o644,
    }.items():
        assert tree[path][0] == mode, path
    assert not any(p.startswith("etc/gloved/") or p == "etc/gloved" for p in tree)
    # the unit runs the installed gloved on the config where CONF_DIR put it
    unit = (dest / "etc/systemd/system/gloved.service").read_text()
    assert re.search(
        r"^ExecStart=/opt/gloved/bin/gloved --config /etc/gloved-lab/gloved.toml$", unit, re.M
    )
    assert "/etc/gloved/gloved.toml" not in unit
    assert re.search(r"^MemoryMax=\d+[KMG]$", unit, re.M)
    assert re.search(r"^TasksMax=\d+$", unit, re.M)
    # every file it wrote is in the manifest (paths as on the target system)
    manifest = (dest / "opt/gloved/install-manifest").read_text().split("\n")
    listed = {line.split(" ", 1)[1].lstrip("/") for line in manifest if line}
    assert set(tree) - {"opt/gloved/install-manifest"} <= listed


def test_uninstall_removes_what_install_wrote_and_nothing_else(spy, tmp_path) -> None:
    env, log = spy
    dest = tmp_path / "root"
    (dest / "etc/systemd/system").mkdir(parents=True)
    (dest / "etc/systemd/system/other.service").write_text("[Unit]\n")  # not ours
    before = snapshot(dest)
    assert run([INSTALL, "--root", dest, "--no-venv", "--studio"], env).returncode == 0
    (dest / "etc/gloved/my-notes.txt").write_text("mine")  # the user's own file
    profiles = dest / "var/lib/private/gloved/alice"
    profiles.mkdir(parents=True)
    (profiles / "glove.json").write_text("{}")

    done = run([UNINSTALL, "--root", dest], env)
    assert done.returncode == 0, done.stderr
    left = snapshot(dest)
    # config and profiles kept without PURGE; unit, rules and examples gone
    assert "etc/gloved/gloved.toml" in left and "etc/gloved/my-notes.txt" in left
    assert "etc/gloved/credentials/zenoh-studio.json5" in left
    assert "var/lib/private/gloved/alice/glove.json" in left
    assert "etc/systemd/system/gloved.service" not in left
    assert "etc/udev/rules.d/70-gloved.rules" not in left
    assert "etc/gloved/gloved.toml.example" not in left

    done = run([UNINSTALL, "--root", dest], env, PURGE="1")
    assert done.returncode == 0, done.stderr
    left = snapshot(dest)
    # only what was there before, the user's own file and the folders this test made for the
    # profiles (the profiles themselves are gone)
    mine = {"etc/gloved", "etc/gloved/my-notes.txt", "var", "var/lib", "var/lib/private"}
    assert set(left) == set(before) | mine
    assert not log.exists(), log.read_text()


def test_uninstall_without_a_manifest_removes_nothing(spy, tmp_path) -> None:
    env, _ = spy
    dest = tmp_path / "root"
    (dest / "opt/gloved/bin").mkdir(parents=True)
    (dest / "opt/gloved/bin/keep").write_text("x")
    before = snapshot(dest)
    done = run([UNINSTALL, "--root", dest], env, PURGE="1")
    assert done.returncode == 2 and "no manifest" in done.stderr
    assert snapshot(dest) == before
    for bad in ("/", "relative/path"):
        done = run([UNINSTALL, "--root", dest], env, PREFIX=bad)
        assert done.returncode == 2, bad
        done = run([INSTALL, "--root", dest, "--no-venv"], env, PREFIX=bad)
        assert done.returncode == 2, bad
    assert snapshot(dest) == before


def test_studio_credentials_are_the_service_s_only(spy, tmp_path) -> None:
    env, _ = spy
    dest = tmp_path / "root"
    assert run([INSTALL, "--root", dest, "--no-venv", "--studio"], env).returncode == 0
    cred = dest / "etc/gloved/credentials/zenoh-studio.json5"
    assert stat.S_IMODE(cred.stat().st_mode) == 0o600
    assert stat.S_IMODE(cred.parent.stat().st_mode) == 0o700
    assert "usrpwd" in cred.read_text()
    dropin = (dest / "etc/systemd/system/gloved.service.d/studio.conf").read_text()
    assert "LoadCredential=zenoh.json5:/etc/gloved/credentials/zenoh-studio.json5" in dropin
    toml = (dest / "etc/gloved/gloved.toml").read_text()
    assert re.search(r'^config_file = "/run/credentials/gloved.service/zenoh.json5"$', toml, re.M)
    assert not re.search(r"^listen = ", toml, re.M)  # the studio file's listener applies
    # valid once systemd has put the credential where the service reads it
    from gloved.daemon import config

    check = tmp_path / "check.toml"
    check.write_text(toml.replace("/run/credentials/gloved.service/zenoh.json5", str(cred)))
    assert config.load(check)["zenoh"]["config_file"] == str(cred)


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze")
def test_installed_unit_keeps_its_security_rating(spy, tmp_path) -> None:
    env, _ = spy
    dest = tmp_path / "root"
    assert run([INSTALL, "--root", dest, "--no-venv"], env).returncode == 0
    unit = dest / "etc/systemd/system/gloved.service"
    proc = subprocess.run(
        ["systemd-analyze", "security", "--offline=true", str(unit)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    m = re.search(r"Overall exposure level for gloved.service: ([0-9.]+)", proc.stdout)
    if m is None:
        pytest.skip(f"systemd-analyze could not rate the unit: {proc.stderr[-300:]}")
    assert float(m.group(1)) <= 1.5
