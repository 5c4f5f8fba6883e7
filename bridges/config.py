"""The bridges' configuration: ``[ros2]`` and ``[osc]`` of gloved.toml, beside the daemon's.

The bridges read the daemon's own file, so one file says how to reach the daemon (``[zenoh]``)
and what to bridge. This module takes ``[ros2]`` and ``[osc]`` out, checks every key of them
(an unknown key, a wrong type or a bad value is a :class:`ConfigError` naming the file, the
``[section] key`` and the fix, as the daemon's are) and hands the rest to the daemon's
validator (:mod:`gloved.daemon.config`), which checks it as the daemon would.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import os
import pathlib
import re
import tomllib
from typing import Any

import gloved.daemon.config as daemon_config
from gloved.daemon.config import ConfigError

from .osc import PRESETS, OscConfig
from .ros2 import DOMAIN_ID_MAX, Ros2Config

SECTIONS = ("ros2", "osc")
#: a ROS name: absolute, tokens of letters, digits and single underscores, not starting with a
#: digit; ``{glove}`` stands for one token
_ROS_TOPIC = re.compile(r"^(/([A-Za-z_][A-Za-z0-9_]*|\{glove\}))+$")
_ROS_TOKEN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_FRAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_/.-]*$")
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")


@dataclasses.dataclass(frozen=True)
class BridgeConfig:
    daemon: daemon_config.Config
    ros2: Ros2Config
    osc: OscConfig


def _check_topic(x: str) -> str | None:
    if not _ROS_TOPIC.match(x) or "__" in x:
        return "is not an absolute ROS topic name (/a/b_c; {glove} for the glove)"
    return None


def _check_namespace(x: str) -> str | None:
    if x == "/" or (_check_topic(x) is None and "{glove}" not in x):
        return None
    return "is not an absolute ROS namespace (/ or /a/b)"


def _check_endpoints(xs: list[Any]) -> str | None:
    bad = [x for x in xs if not isinstance(x, str) or not _ENDPOINT.match(x)]
    return f"has {bad[0]!r}, not a Zenoh endpoint (tcp/host:port)" if bad else None


def _check_host(x: str) -> str | None:
    try:
        ipaddress.ip_address(x)
    except ValueError:
        return "is not an IP address; fix: e.g. 127.0.0.1"
    return None


def _opt(kind: type | tuple[type, ...], check: Any = None, example: str = "") -> tuple[Any, ...]:
    return (kind, check, example)


#: section -> key -> (type, check, example); defaults are the dataclasses' own
SCHEMA: dict[str, dict[str, tuple[Any, ...]]] = {
    "ros2": {
        "enabled": _opt(bool, None, "enabled = true"),
        "domain_id": _opt(
            int,
            lambda x: None if 0 <= x <= DOMAIN_ID_MAX else f"is outside 0-{DOMAIN_ID_MAX}",
            "domain_id = 0",
        ),
        "node_name": _opt(
            str, lambda x: None if _ROS_TOKEN.match(x) else "is not a ROS node name",
            'node_name = "gloved"',
        ),
        "namespace": _opt(str, _check_namespace, 'namespace = "/"'),
        "joint_states_topic": _opt(
            str, _check_topic, 'joint_states_topic = "/gloved/{glove}/joint_states"'
        ),
        "joint_prefix": _opt(
            str, lambda x: None if re.fullmatch(r"[A-Za-z0-9_]*", x) else "is not a name prefix",
            'joint_prefix = "left_"',
        ),
        "tf": _opt(bool, None, "tf = true"),
        "tf_rate_hz": _opt(
            (int, float), lambda x: None if 0 <= x <= 10000 else "is outside 0-10000",
            "tf_rate_hz = 60",
        ),
        "tf_topic": _opt(str, _check_topic, 'tf_topic = "/tf"'),
        "frame_id": _opt(
            str, lambda x: None if _FRAME.match(x) else "is not a tf frame id",
            'frame_id = "gloved"',
        ),
        "connect": _opt(list, _check_endpoints, 'connect = ["tcp/127.0.0.1:7447"]'),
    },
    "osc": {
        "enabled": _opt(bool, None, "enabled = true"),
        "host": _opt(str, _check_host, 'host = "127.0.0.1"'),
        "port": _opt(int, lambda x: None if 1 <= x <= 65535 else "is outside 1-65535",
                     "port = 9000"),
        "preset": _opt(str, lambda x: None if x in PRESETS else
                       f"is not one of {', '.join(PRESETS)}", 'preset = "gloved"'),
        "rate_hz": _opt((int, float), lambda x: None if 0 <= x <= 10000 else "is outside 0-10000",
                        "rate_hz = 60"),
        "prefix": _opt(str, lambda x: None if re.fullmatch(r"[A-Za-z0-9_]*", x) else
                       "is not a parameter name prefix", 'prefix = ""'),
    },
}  # fmt: skip


def _section(where: str, name: str, table: Any) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: {name!r} must be a [{name}] table; fix: [{name}] then keys")
    out: dict[str, Any] = {}
    for key, value in table.items():
        opt = SCHEMA[name].get(key)
        if opt is None:
            raise ConfigError(
                f"{where}: unknown key {key!r} in [{name}]; fix: use one of "
                f"{', '.join(SCHEMA[name])} (see docs/bridges.md)"
            )
        kind, check, example = opt
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            raise ConfigError(
                f"{where}: [{name}] {key} = {value!r} has the wrong type; fix: {example}"
            )
        problem = check(value) if check else None
        if problem:
            raise ConfigError(f"{where}: [{name}] {key} = {value!r} {problem}; fix: {example}")
        out[key] = tuple(value) if isinstance(value, list) else value
    return out


def parse(data: dict[str, Any], where: str = "<config>") -> BridgeConfig:
    """A parsed TOML document (a dict) as the daemon's config plus ``[ros2]`` and ``[osc]``."""
    rest = {k: v for k, v in data.items() if k not in SECTIONS}
    ros2 = Ros2Config(**_section(where, "ros2", data.get("ros2", {})))
    osc = OscConfig(**_section(where, "osc", data.get("osc", {})))
    cfg = daemon_config.defaults()
    if data:
        cfg.source = where
    for section, table in rest.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: top-level key {section!r} must be a [section] table")
        for key, value in table.items():
            daemon_config.set_value(cfg, section, key, value, where)
    daemon_config.check_consistency(cfg)
    return BridgeConfig(cfg, ros2, osc)


def load(path: str | os.PathLike[str] | None) -> BridgeConfig:
    """The file at ``path`` (None: every default)."""
    if path is None:
        return parse({})
    where = str(path)
    p = pathlib.Path(path)
    try:
        if not p.is_file():
            raise ConfigError(f"{where}: no such config file; fix: give an existing file")
        if p.stat().st_size > daemon_config.MAX_CONFIG_BYTES:
            raise ConfigError(f"{where}: too large for a config file")
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{where}: cannot read the config file: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML: {err}; fix: correct the syntax there") from err
    return parse(data, where)
