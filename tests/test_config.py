"""Configuration: every option documented, defaults for one PC, errors naming file/field/fix."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

import pytest

from gloved.daemon import config
from gloved.daemon.main import build_config, build_parser

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "configuration.md").read_text()


def test_every_option_is_documented_and_the_example_config_is_valid() -> None:
    for section, opts in config.SCHEMA.items():
        assert f"[{section}]" in DOC
        for name in opts:
            assert re.search(rf"^\| `{name}` \|", DOC, flags=re.M), f"[{section}] {name}"
    cfg = config.load(ROOT / "deploy" / "gloved.toml")
    assert cfg["zenoh"]["listen"] == ["tcp/127.0.0.1:7447"]


def test_defaults_are_for_one_pc() -> None:
    cfg = config.defaults()
    assert cfg["zenoh"]["mode"] == "peer"
    assert cfg["zenoh"]["multicast_scouting"] is False
    assert cfg["zenoh"]["listen"] == ["tcp/127.0.0.1:7447"]
    assert cfg["gloves"]["autodetect"] is True and cfg["gloves"]["ports"] == []


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[daemon]\nuser = 'x'\ncolour = 1\n", r"unknown key 'colour' in \[daemon\].*fix"),
        ("[gloves]\nports = '/dev/ttyUSB0'\n", r"\[gloves\] ports = '/dev/ttyUSB0' must be a list"),
        ("[calibration]\nhold_s = -1\n", r"hold_s = -1 must be between.*fix: hold_s"),
        ("[calibration]\nauto = 1\n", r"\[calibration\] auto = 1 must be true or false"),
        ("[zenoh]\nlisten = ['127.0.0.1:7447']\n", r"not a Zenoh endpoint"),
        ("[zenoh]\nmode = 'server'\n", r"mode = 'server' must be one of 'peer'"),
        ("[nonsense]\na = 1\n", r"unknown section \[nonsense\]"),
        ("[daemon\n", r"not valid TOML"),
        ("user = 'x'\n", r"top-level key 'user' must be a \[section\]"),
        ("[gloves]\nreconnect_min_s = 9\nreconnect_max_s = 1\n", r"reconnect_min_s = 9 is above"),
        ("[zenoh]\nconfig_file = '/nonexistent.json5'\n", r"config_file .* does not exist"),
        ("[zenoh]\nlisten = ['tcp/127.0.0.1:99999']\n", r"needs a port from 1 to 65535"),
        ("[zenoh]\nconnect = ['tcp/studio-router']\n", r"needs a port from 1 to 65535"),
        ("[daemon]\nmodel_dir = '/nonexistent'\n", r"model_dir = '/nonexistent' is not a folder"),
        ("[daemon]\nuser = '../mallory'\n", r"user = '../mallory' must be 1-32 lowercase"),
    ],
)
def test_bad_config_names_file_field_and_fix(
    tmp_path: pathlib.Path, text: str, expected: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(config.ConfigError, match=expected) as info:
        config.load(path)
    assert str(path) in str(info.value)


def test_command_line_overrides_and_port_specs(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "g.toml"
    path.write_text("[zenoh]\nlisten = ['tcp/127.0.0.1:9000']\n[daemon]\nuser = 'ann'\n")
    args = build_parser().parse_args(
        [
            "--config",
            str(path),
            "--listen",
            "tcp/127.0.0.1:9001",
            "--user",
            "bob",
            "--port",
            "vhand:/dev/pts/3",
            "--port",
            "dg5-vhand:socket://localhost:9",
            "--port",
            "/dev/ttyACM0",
            "--protocol",
            "lucid",
        ]
    )
    cfg, ports = build_config(args)
    assert cfg["zenoh"]["listen"] == ["tcp/127.0.0.1:9001"] and cfg["daemon"]["user"] == "bob"
    assert [(p.protocol, p.url) for p in ports] == [
        ("dg5-vhand", "/dev/pts/3"),
        ("dg5-vhand", "socket://localhost:9"),
        ("lucidgloves", "/dev/ttyACM0"),
    ]
    bad = build_parser().parse_args(["--port", "warp:/dev/x", "--protocol", "warp"])
    with pytest.raises(config.ConfigError, match=r"unknown glove protocol 'warp'.*fix"):
        build_config(bad)


def test_zenoh_config_for_daemon_and_client(tmp_path: pathlib.Path) -> None:
    zfile = tmp_path / "z.json5"
    zfile.write_text('{ mode: "client", connect: { endpoints: ["tcp/10.0.0.1:7447"] } }')
    path = tmp_path / "g.toml"
    path.write_text(f"[zenoh]\nconfig_file = '{zfile}'\n")
    cfg = config.load(path)
    conf = config.zenoh_config(cfg)
    assert '"client"' in conf.get_json("mode")
    assert "10.0.0.1" in conf.get_json("connect/endpoints")
    client = config.zenoh_config(config.defaults(), for_client=True)
    assert "127.0.0.1:7447" in client.get_json("connect/endpoints")
    assert client.get_json("listen/endpoints").replace(" ", "") in ("[]", '{"peer":[]}')


def test_gloved_exits_2_on_a_corrupt_config(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[calibration]\nhold_s = 'long'\n")
    proc = subprocess.run(
        [sys.executable, "-m", "gloved.daemon.main", "--config", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert proc.returncode == 2
    assert str(path) in proc.stderr and "hold_s" in proc.stderr and "fix:" in proc.stderr


@pytest.mark.parametrize(
    "name", ["zenoh-one-pc.json5", "zenoh-studio.json5", "zenohd-studio.json5"]
)
def test_example_zenoh_configs_load(name: str) -> None:
    import zenoh

    conf = zenoh.Config.from_file(str(ROOT / "deploy" / name))
    assert "false" in conf.get_json("scouting/multicast/enabled")


def test_client_mode_does_not_listen_by_default() -> None:
    cfg = config.defaults()
    config.set_value(cfg, "zenoh", "mode", "client", "--mode")
    config.set_value(cfg, "zenoh", "connect", ["tcp/127.0.0.1:7448"], "--connect")
    assert config.zenoh_config(cfg).get_json("listen/endpoints").replace(" ", "") in (
        "[]",
        '{"peer":[]}',
    )
    config.set_value(cfg, "zenoh", "listen", ["tcp/127.0.0.1:7449"], "--listen")
    assert "7449" in config.zenoh_config(cfg).get_json("listen/endpoints")


def test_a_config_that_is_not_a_regular_file_is_refused_without_hanging(
    tmp_path: pathlib.Path,
) -> None:
    import os

    fifo = tmp_path / "gloved.toml"
    os.mkfifo(fifo)
    with pytest.raises(config.ConfigError, match="not a regular file"):
        config.load(fifo)  # returns at once: nothing ever writes to the FIFO
    with pytest.raises(config.ConfigError, match="not a regular file"):
        config.load("/dev/zero")
    cfg = config.load(None)
    config.set_value(cfg, "zenoh", "listen", ["unixsock-stream//run/gloved/control.sock"], "x")


def test_bad_listen_port_and_model_dir_exit_2(tmp_path: pathlib.Path) -> None:
    """Bad input is exit code 2 (systemd's RestartPreventExitStatus), never a restart loop."""
    for args in (["--listen", "tcp/127.0.0.1:99999"], ["--model-dir", str(tmp_path / "none")]):
        proc = subprocess.run(
            [sys.executable, "-m", "gloved.daemon.main", *args],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=ROOT,
        )
        assert proc.returncode == 2, (args, proc.stderr)
        assert "fix:" in proc.stderr


# ----------------------------------------------------------------- --port specs: typos refused


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("vhnad:/dev/ttyUSB0", r"unknown glove protocol 'vhnad' \(did you mean 'vhand'\?\)"),
        ("Vhnad:/dev/ttyUSB0", r"unknown glove protocol 'Vhnad' \(did you mean 'vhand'\?\)"),
        ("lucidglvoes:/dev/rfcomm0", r"'lucidglvoes' \(did you mean 'lucidgloves'\?\)"),
        ("5td-usb:/dev/hidraw0", r"'5td-usb' \(did you mean '5dt-usb'\?\)"),
        ("dg5-vhnad:socket://localhost:9", r"'dg5-vhnad' \(did you mean 'dg5-vhand'\?\)"),
        ("xyzzy:/dev/ttyUSB0", r"unknown glove protocol 'xyzzy'; fix: use one of"),
        ("ttyUSB0:", r"unknown glove protocol 'ttyUSB0'"),
        ("sockt://localhost:9", r"unknown URL scheme 'sockt://' \(did you mean 'socket'\?\)"),
        ("vhand:rfc2218://host:7", r"unknown URL scheme 'rfc2218://' \(did you mean 'rfc2217'\?\)"),
        ("vhand://dev/ttyUSB0", r"unknown URL scheme 'vhand://'.*one colon \(vhand:/dev/ttyUSB0\)"),
        ("vhand:", r"no path or URL; fix"),
    ],
)
def test_a_mistyped_port_prefix_is_refused_by_name(spec: str, message: str) -> None:
    from gloved.daemon.ports import parse_port

    with pytest.raises(ValueError, match=message) as info:
        parse_port(spec)
    text = str(info.value)
    assert text.startswith(f"--port {spec!r}: ") and "fix:" in text and "\n" not in text
    if "glove protocol" in text:
        for name in ("dg5-vhand", "vhand", "lucidgloves", "5dt-usb", "5dt-ultra-serial"):
            assert name in text
    if "URL scheme" in text:
        for scheme in ("socket://", "rfc2217://", "loop://"):
            assert scheme in text


@pytest.mark.parametrize(
    ("spec", "default", "expected"),
    [
        ("VHAND:/dev/ttyUSB0", "", ("dg5-vhand", "/dev/ttyUSB0")),
        ("lucid:/dev/rfcomm0", "", ("lucidgloves", "/dev/rfcomm0")),
        ("socket://localhost:9", "vhand", ("dg5-vhand", "socket://localhost:9")),
        ("rfc2217://host:7000", "", ("", "rfc2217://host:7000")),
        ("loop://", "lucid", ("lucidgloves", "loop://")),
        ("hwgrep://10c4:ea60", "", ("", "hwgrep://10c4:ea60")),
        ("5dt-serial:spy://localhost:9", "", ("5dt-serial", "spy://localhost:9")),
        (
            "/dev/serial/by-path/pci-0000:00:14.0-usb-0:2:1.0-port0",
            "",
            ("", "/dev/serial/by-path/pci-0000:00:14.0-usb-0:2:1.0-port0"),
        ),
        ("./odd:name", "vhand", ("dg5-vhand", "./odd:name")),
        ("0001:0004:00", "5dt-usb", ("5dt-usb", "0001:0004:00")),
        ("1-2:1.0", "5dt", ("5dt-usb", "1-2:1.0")),
        ("5dt-usb:0001:000a:00", "", ("5dt-usb", "0001:000a:00")),
    ],
)
def test_paths_urls_and_addresses_with_colons_still_work(
    spec: str, default: str, expected: tuple[str, str]
) -> None:
    from gloved.daemon.ports import parse_port

    port = parse_port(spec, default)
    assert (port.protocol, port.url) == expected


def test_an_existing_file_whose_name_has_a_colon_is_a_path(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gloved.daemon.ports import parse_port

    monkeypatch.chdir(tmp_path)
    (tmp_path / "vhnad:ttyUSB0").touch()
    assert parse_port("vhnad:ttyUSB0", "vhand").url == "vhnad:ttyUSB0"
    with pytest.raises(ValueError, match="did you mean 'vhand'"):
        parse_port("vhnad:ttyUSB1", "vhand")


def test_a_mistyped_protocol_in_the_config_file_or_protocol_option(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "g.toml"
    path.write_text("[gloves]\nports = ['lucid:/dev/rfcomm0', 'vhnad:/dev/ttyUSB0']\n")
    with pytest.raises(config.ConfigError, match=r"\[gloves\] ports 'vhnad:/dev/ttyUSB0'") as info:
        build_config(build_parser().parse_args(["--config", str(path)]))
    assert str(path) in str(info.value) and "did you mean 'vhand'" in str(info.value)
    bad = build_parser().parse_args(["--port", "/dev/ttyUSB0", "--protocol", "lucidglovs"])
    with pytest.raises(config.ConfigError, match=r"'lucidglovs' \(did you mean 'lucidgloves'"):
        build_config(bad)


def test_gloved_exits_2_with_one_line_on_a_mistyped_port_prefix(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "empty.toml"
    path.write_text("")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "gloved.daemon.main",
            "--config",
            str(path),
            "--port",
            "vhnad:/dev/ttyUSB0",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("gloved: --port 'vhnad:/dev/ttyUSB0': unknown glove protocol")
    assert "did you mean 'vhand'" in lines[0] and "fix: use one of" in lines[0]
    assert "Traceback" not in proc.stderr


def test_the_bridges_sections_in_the_same_file_are_left_to_gloved_bridge(
    tmp_path: pathlib.Path,
) -> None:
    path = tmp_path / "gloved.toml"
    path.write_text(
        '[publish]\npose_congestion = "block"\n'
        '[ros2]\nenabled = true\ndomain_id = 4\n[osc]\nhost = "127.0.0.1"\nport = 9000\n'
    )
    cfg = config.load(path)  # the daemon accepts the file gloved-bridge reads too
    assert cfg.values["publish"]["pose_congestion"] == "block"
    import tomllib

    from gloved.bridges.config import parse

    bridge = parse(tomllib.loads(path.read_text()), str(path))  # the bridge checks its own
    assert bridge.ros2.enabled and bridge.osc.port == 9000
    path.write_text("ros2 = 1\n")  # not a table: still refused
    with pytest.raises(config.ConfigError, match="must be a \\[section\\] table"):
        config.load(path)
