"""Configuration: a TOML file (every option in docs/configuration.md), then command-line overrides.

Every value is checked; an unknown key, a wrong type or a bad value raises :class:`ConfigError`
with a message naming the file, the ``[section] key`` and the fix. Defaults suit one PC: peer
mode, multicast scouting off, listening on ``tcp/127.0.0.1:7447`` only.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import re
import socket
import stat
import tomllib
from collections.abc import Callable, Sequence
from typing import Any

from .wire import USER_RE, USER_RULE

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: Zenoh tx queue size (batches) for the priorities gloved publishes on (see zenoh_config);
#: 16 is Zenoh's maximum (RBLEN)
TX_QUEUE_BATCHES = 16
LOG_LEVELS = ("debug", "info", "warning", "error")
ZENOH_MODES = ("peer", "client", "router")
CONGESTION = ("drop", "block")
PRIORITIES = ("real_time", "interactive_high", "interactive_low", "data_high", "data")
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")
#: a config file is small; a FIFO, a device or a huge file is refused before reading
MAX_CONFIG_BYTES = 1 << 20


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


@dataclasses.dataclass(frozen=True)
class Opt:
    """One option: its type, default, check (returns an error text or None) and example fix."""

    kind: type | tuple[type, ...]
    default: Any
    check: Callable[[Any], str | None] | None = None
    example: str = ""


def _range(lo: float, hi: float, unit: str = "") -> Callable[[Any], str | None]:
    def check(x: Any) -> str | None:
        return None if lo <= x <= hi else f"must be between {lo:g} and {hi:g}{unit}"

    return check


def _choice(options: Sequence[str]) -> Callable[[Any], str | None]:
    def check(x: Any) -> str | None:
        return None if x in options else f"must be one of {', '.join(map(repr, options))}"

    return check


def _endpoints(xs: list[Any]) -> str | None:
    for x in xs:
        if not isinstance(x, str) or not _ENDPOINT.match(x):
            return f'{x!r} is not a Zenoh endpoint like "tcp/127.0.0.1:7447"'
        if not x.startswith("unixsock-stream/"):
            port = x.split("#", 1)[0].rsplit(":", 1)
            if len(port) != 2 or not port[1].isdigit() or not 1 <= int(port[1]) <= 65535:
                return f'{x!r} needs a port from 1 to 65535, like "tcp/127.0.0.1:7447"'
    return None


def _strings(xs: list[Any]) -> str | None:
    bad = [x for x in xs if not isinstance(x, str) or not x]
    return f"entries must be non-empty strings, not {bad[0]!r}" if bad else None


def _user(x: str) -> str | None:
    return None if USER_RE.fullmatch(x) else f"must be {USER_RULE}"


#: the schema: section -> key -> option (documented one by one in docs/configuration.md)
SCHEMA: dict[str, dict[str, Opt]] = {
    "daemon": {
        "name": Opt(str, "", None, 'name = "vr-pc-1"'),
        "user": Opt(str, "default", _user, 'user = "alice"'),
        "profile_dir": Opt(str, "", None, 'profile_dir = "/var/lib/gloved/profiles"'),
        "log_level": Opt(str, "info", _choice(LOG_LEVELS), 'log_level = "info"'),
        "model_dir": Opt(str, "", None, 'model_dir = "/etc/gloved/models"'),
    },
    "gloves": {
        "ports": Opt(list, [], _strings, 'ports = ["vhand:/dev/ttyUSB0"]'),
        "protocol": Opt(str, "", None, 'protocol = "dg5-vhand"'),
        "autodetect": Opt(bool, True, None, "autodetect = true"),
        "allow_probe": Opt(bool, False, None, "allow_probe = false"),
        "sniff_s": Opt((int, float), 1.0, _range(0.1, 10, " s"), "sniff_s = 1.0"),
        "scan_interval_s": Opt((int, float), 0.5, _range(0.1, 10, " s"), "scan_interval_s = 0.5"),
        "stall_timeout_s": Opt((int, float), 2.0, _range(0.05, 60, " s"), "stall_timeout_s = 2.0"),
        "reconnect_min_s": Opt((int, float), 0.2, _range(0.01, 10, " s"), "reconnect_min_s = 0.2"),
        "reconnect_max_s": Opt((int, float), 5.0, _range(0.1, 300, " s"), "reconnect_max_s = 5.0"),
    },
    "calibration": {
        "auto": Opt(bool, True, None, "auto = true"),
        "countdown_s": Opt((int, float), 3.0, _range(0, 30, " s"), "countdown_s = 3.0"),
        "hold_s": Opt((int, float), 2.0, _range(0.2, 30, " s"), "hold_s = 2.0"),
        "still_bound": Opt((int, float), 0.04, _range(0.001, 0.5), "still_bound = 0.04"),
        "min_travel": Opt((int, float), 0.1, _range(0.0, 0.9), "min_travel = 0.1"),
        "attempts": Opt(int, 3, _range(1, 20), "attempts = 3"),
    },
    "latency": {
        "window_s": Opt((int, float), 1.0, _range(0.1, 60, " s"), "window_s = 1.0"),
        "p99_warn_ms": Opt((int, float), 1.0, _range(0.01, 10000, " ms"), "p99_warn_ms = 1.0"),
    },
    "publish": {
        "raw": Opt(bool, True, None, "raw = true"),
        "pose_congestion": Opt(str, "drop", _choice(CONGESTION), 'pose_congestion = "drop"'),
        "pose_priority": Opt(
            str, "interactive_high", _choice(PRIORITIES), 'pose_priority = "interactive_high"'
        ),
    },
    "zenoh": {
        "mode": Opt(str, "peer", _choice(ZENOH_MODES), 'mode = "peer"'),
        "listen": Opt(list, [DEFAULT_ENDPOINT], _endpoints, f'listen = ["{DEFAULT_ENDPOINT}"]'),
        "connect": Opt(list, [], _endpoints, 'connect = ["tcp/192.168.1.10:7447"]'),
        "multicast_scouting": Opt(bool, False, None, "multicast_scouting = false"),
        "lowlatency": Opt(bool, False, None, "lowlatency = true"),
        "config_file": Opt(str, "", None, 'config_file = "/etc/gloved/zenoh.json5"'),
    },
}


@dataclasses.dataclass
class Config:
    """The validated configuration: ``cfg.section[key]`` plus provenance."""

    values: dict[str, dict[str, Any]]
    source: str = "<defaults>"
    #: (section, key) pairs set explicitly by the file or the command line
    explicit: set[tuple[str, str]] = dataclasses.field(default_factory=set)

    def __getitem__(self, section: str) -> dict[str, Any]:
        return self.values[section]

    @property
    def daemon_name(self) -> str:
        return self["daemon"]["name"] or socket.gethostname()

    @property
    def profile_dir(self) -> pathlib.Path:
        """``daemon.profile_dir``, else $STATE_DIRECTORY/profiles (systemd), else XDG state."""
        if self["daemon"]["profile_dir"]:
            return pathlib.Path(self["daemon"]["profile_dir"]).expanduser()
        state = os.environ.get("STATE_DIRECTORY", "").split(":")[0]
        if state:
            return pathlib.Path(state) / "profiles"
        xdg = os.environ.get("XDG_STATE_HOME") or str(pathlib.Path.home() / ".local" / "state")
        return pathlib.Path(xdg) / "gloved" / "profiles"


def defaults() -> Config:
    return Config({s: {k: _copy(o.default) for k, o in opts.items()} for s, opts in SCHEMA.items()})


def _copy(x: Any) -> Any:
    return list(x) if isinstance(x, list) else x


def _type_name(kind: type | tuple[type, ...]) -> str:
    names = {str: "a string", bool: "true or false", int: "an integer", float: "a number",
             list: "a list"}  # fmt: skip
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return "a number" if float in kinds else " or ".join(names[k] for k in kinds)


def set_value(cfg: Config, section: str, name: str, value: Any, where: str) -> None:
    """Check and store one value; ``where`` names its origin (file path or ``--flag``)."""
    opts = SCHEMA.get(section)
    if opts is None:
        raise ConfigError(
            f"{where}: unknown section [{section}]; fix: use one of "
            f"{', '.join(f'[{s}]' for s in SCHEMA)} (see docs/configuration.md), or "
            f"[ros2], [osc] for gloved-bridge (docs/bridges.md)"
        )
    opt = opts.get(name)
    if opt is None:
        raise ConfigError(
            f"{where}: unknown key {name!r} in [{section}]; fix: use one of "
            f"{', '.join(opts)} (see docs/configuration.md)"
        )
    kinds = opt.kind if isinstance(opt.kind, tuple) else (opt.kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        raise ConfigError(
            f"{where}: [{section}] {name} = {value!r} must be {_type_name(opt.kind)}; "
            f"fix: {opt.example}"
        )
    problem = opt.check(value) if opt.check else None
    if problem:
        raise ConfigError(f"{where}: [{section}] {name} = {value!r} {problem}; fix: {opt.example}")
    stored: Any = value
    cfg.values[section][name] = float(stored) if float in kinds else _copy(stored)
    cfg.explicit.add((section, name))


#: sections of the same file that belong to ``gloved-bridge`` (checked by gloved.bridges.config,
#: docs/bridges.md); the daemon skips them
BRIDGE_SECTIONS = ("ros2", "osc")


def load(path: str | os.PathLike[str] | None) -> Config:
    """Defaults, overlaid by the TOML file at ``path`` (if given), fully validated."""
    cfg = defaults()
    if path is None:
        return cfg
    where = str(path)
    try:
        text = _read_regular(pathlib.Path(path))
        data = tomllib.loads(text)
    except FileNotFoundError as err:
        raise ConfigError(f"{where}: no such config file; fix: give an existing file") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{where}: cannot read the config file: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML: {err}; fix: correct the syntax there") from err
    cfg.source = where
    for section, table in data.items():
        if section in BRIDGE_SECTIONS and isinstance(table, dict):
            continue
        if not isinstance(table, dict):
            raise ConfigError(
                f"{where}: top-level key {section!r} must be a [section] table; fix: put options "
                f"under one of {', '.join(f'[{s}]' for s in SCHEMA)}"
            )
        for name, value in table.items():
            set_value(cfg, section, name, value, where)
    check_consistency(cfg)
    return cfg


def _read_regular(path: pathlib.Path) -> str:
    """A config file's text; a FIFO, a device or a file over MAX_CONFIG_BYTES is refused
    (OSError) without blocking on it."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise OSError(f"not a regular file (mode {stat.filemode(st.st_mode)})")
        if st.st_size > MAX_CONFIG_BYTES:
            raise OSError(f"{st.st_size} bytes, over the {MAX_CONFIG_BYTES}-byte limit")
        data = os.read(fd, MAX_CONFIG_BYTES + 1)
    finally:
        os.close(fd)
    return data.decode("utf-8")


def check_consistency(cfg: Config) -> None:
    """Rules across options."""
    g = cfg["gloves"]
    if g["reconnect_min_s"] > g["reconnect_max_s"]:
        raise ConfigError(
            f"{cfg.source}: [gloves] reconnect_min_s = {g['reconnect_min_s']:g} is above "
            f"reconnect_max_s = {g['reconnect_max_s']:g}; fix: make reconnect_min_s smaller"
        )
    mdir = cfg["daemon"]["model_dir"]
    if mdir and not pathlib.Path(mdir).expanduser().is_dir():
        raise ConfigError(
            f"{cfg.source}: [daemon] model_dir = {mdir!r} is not a folder; fix: give the folder "
            "of your <glove_type>.npz models, or remove the key to use the shipped ones"
        )
    zfile = cfg["zenoh"]["config_file"]
    if zfile and not pathlib.Path(zfile).expanduser().is_file():
        raise ConfigError(
            f"{cfg.source}: [zenoh] config_file = {zfile!r} does not exist; fix: give the path "
            "of a Zenoh json5 config, or remove the key"
        )


def zenoh_config(cfg: Config, *, for_client: bool = False) -> Any:
    """The ``zenoh.Config`` of the daemon (or, ``for_client``, of a glovectl session to it).

    Without ``[zenoh] config_file`` every zenoh option applies; with it, the file is the base and
    only options set explicitly (file or command line) override it. A client never listens: it
    connects to the daemon's listen endpoints (0.0.0.0/[::] read as loopback) and to ``connect``.
    """
    import zenoh

    z = cfg["zenoh"]
    path = z["config_file"]
    if path:
        try:
            conf = zenoh.Config.from_file(str(pathlib.Path(path).expanduser()))
        except Exception as err:  # zenoh raises its own ZError
            raise ConfigError(
                f"{cfg.source}: [zenoh] config_file = {path!r} could not be loaded: {err}"
            ) from err
    else:
        conf = zenoh.Config()

    def applies(name: str) -> bool:
        return not path or ("zenoh", name) in cfg.explicit

    if z["lowlatency"] and applies("lowlatency"):
        enable_lowlatency(conf)
    if for_client:
        conf.insert_json5("mode", json.dumps("client" if z["mode"] == "client" else "peer"))
        conf.insert_json5("scouting/multicast/enabled", json.dumps(z["multicast_scouting"]))
        conf.insert_json5("listen/endpoints", "[]")
        connect = list(z["connect"]) + [_loopback(ep) for ep in z["listen"]]
        if connect and (not path or applies("listen") or applies("connect")):
            conf.insert_json5("connect/endpoints", json.dumps(list(dict.fromkeys(connect))))
        return conf
    if not path:
        # Zenoh's default is 2 batches per priority and a 1 ms wait before dropping: on a busy
        # 2-core PC the tx thread can be off-CPU that long, and express pose messages (one batch
        # each) were dropped. 16 batches absorb 16 ms of tx starvation at 1 kHz, while a really
        # stuck link still drops instead of blocking the reader (congestion control DROP).
        for prio in ("real_time", "interactive_high", "data_high", "data"):
            conf.insert_json5(f"transport/link/tx/queue/size/{prio}", str(TX_QUEUE_BATCHES))
        # Zenoh's shared memory (on by default) maps every peer's 16 MB transport pool the first
        # time that peer sends a message of 3 kB or more, and a 1.3 MB segment of its own at
        # start: measured, 17 MB of a soak daemon's 75 MB were such mappings, one more pool per
        # restarted router. A pose is 330 bytes, for which shared memory is no faster
        # (bench/bench_zenoh_transports.py), so gloved keeps it off; a config_file may enable it.
        conf.insert_json5("transport/shared_memory/enabled", "false")
    if applies("mode"):
        conf.insert_json5("mode", json.dumps(z["mode"]))
    if applies("multicast_scouting"):
        conf.insert_json5("scouting/multicast/enabled", json.dumps(z["multicast_scouting"]))
    if applies("listen"):
        # a client talks only through its router: the one-PC default listen does not apply
        default_listen = ("zenoh", "listen") not in cfg.explicit
        listen = [] if z["mode"] == "client" and default_listen else z["listen"]
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if applies("connect"):
        conf.insert_json5("connect/endpoints", json.dumps(z["connect"]))
    return conf


def enable_lowlatency(conf: Any) -> None:
    """Zenoh's low-latency unicast transport on ``conf`` (``[zenoh] lowlatency = true``).

    Zenoh requires QoS off for it. A link uses it only when both ends enable it (else Zenoh
    falls back to its normal transport). It writes each message on the publishing thread
    (``zenoh-transport/src/unicast/lowlatency/link.rs``: ``block_in_place`` around
    ``write_all``), so there is no tx thread to wake, but also no congestion control and no
    priorities: a subscriber that stops reading stalls the publisher (measured here: a put
    blocked 18 s behind a subscriber stuck in its callback).
    """
    conf.insert_json5("transport/unicast/lowlatency", "true")
    conf.insert_json5("transport/unicast/qos/enabled", "false")


def _loopback(endpoint: str) -> str:
    return endpoint.replace("/0.0.0.0:", "/127.0.0.1:").replace("/[::]:", "/[::1]:")
