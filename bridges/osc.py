"""OSC out: the poses as Open Sound Control messages over UDP (``[osc]``, docs/bridges.md).

Two address spaces (``preset``):

- ``gloved`` (default): per pose one OSC bundle, its time tag the read time (``t_ns``), holding
  ``/gloved/<glove>/seq`` (int), ``…/angles`` (15 floats, degrees, the wire contract's joint
  order), ``…/curls`` (5 floats 0..1, thumb..little), ``…/curl/<finger>`` (float 0..1),
  ``…/ratio/<pattern>`` (float, as in the pose) and ``…/confidence`` (float). One bundle is one
  UDP datagram, so a receiver sees a pose whole or not at all.
- ``vrchat``: VRChat-style avatar parameters, plain messages (no bundles),
  ``/avatar/parameters/<prefix><Side><Finger>Curl`` and ``…<Side><Finger><Joint>``
  (``LeftIndexCurl``, ``LeftIndexMCP``, ``RightThumbIP``…), every value a float in 0..1; sent
  at most ``rate_hz`` times a second (default 60), to VRChat's OSC input port 9000 by default.

A curl is the mean of the finger's three joints, each its flexion over the joint's usual
active range (:data:`FLEX_RANGE_DEG`), clipped to 0..1; an open hand is 0, a fist about 1.
Sending never blocks the caller: a UDP send that fails (no receiver, full buffer) is counted
and dropped.
"""

from __future__ import annotations

import dataclasses
import socket
import time
from collections.abc import Mapping, Sequence
from typing import Any

from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder

from gloved.estimator.joints import FINGERS, JOINT_NAMES

PRESETS = ("gloved", "vrchat")
#: flexion (degrees) that counts as fully bent, per joint in JOINT_NAMES order: the usual
#: active ranges of motion of the hand's joints (thumb CMC 50, MCP 60, IP 80; finger MCP 90,
#: PIP 110, DIP 90), rounded; a curl of 1 is every joint of the finger at its range
FLEX_RANGE_DEG: tuple[float, ...] = (50.0, 60.0, 80.0) + (90.0, 110.0, 90.0) * 4
#: the joints' names in the vrchat preset, per finger
_VRC_JOINTS = {"thumb": ("CMC", "MCP", "IP")}
_VRC_FINGER_JOINTS = ("MCP", "PIP", "DIP")
VRCHAT_PORT = 9000
VRCHAT_RATE_HZ = 60.0


@dataclasses.dataclass(frozen=True)
class OscConfig:
    """``[osc]`` of gloved.toml (docs/bridges.md)."""

    enabled: bool = False
    host: str = "127.0.0.1"
    port: int = VRCHAT_PORT
    preset: str = "gloved"
    #: at most this many poses a second per glove (0: every pose); None: the preset's default
    rate_hz: float | None = None
    #: the vrchat preset's parameter name prefix
    prefix: str = ""


def normalised(angles: Sequence[float]) -> list[float]:
    """Each joint's flexion over its range, clipped to 0..1 (JOINT_NAMES order)."""
    return [min(1.0, max(0.0, a / r)) for a, r in zip(angles, FLEX_RANGE_DEG, strict=True)]


def curls(angles: Sequence[float]) -> list[float]:
    """Per finger (thumb..little), the mean of its three normalised joints, 0..1."""
    n = normalised(angles)
    return [(n[3 * i] + n[3 * i + 1] + n[3 * i + 2]) / 3.0 for i in range(len(FINGERS))]


def _message(address: str, *args: Any) -> Any:
    b = OscMessageBuilder(address)
    for a in args:
        if isinstance(a, int):
            b.add_arg(
                a,
                OscMessageBuilder.ARG_TYPE_INT
                if -(2**31) <= a < 2**31
                else OscMessageBuilder.ARG_TYPE_INT64,
            )
        else:
            b.add_arg(float(a), OscMessageBuilder.ARG_TYPE_FLOAT)
    return b.build()


def gloved_bundle(pose: Mapping[str, Any]) -> bytes:
    """The ``gloved`` preset: one pose as one OSC bundle (a datagram)."""
    base = f"/gloved/{pose['glove']}"
    angles = pose["angles"]
    c = curls(angles)
    bundle = OscBundleBuilder(pose["t_ns"] / 1e9 if pose.get("t_ns") else IMMEDIATELY)
    bundle.add_content(_message(f"{base}/seq", int(pose["seq"])))
    bundle.add_content(_message(f"{base}/angles", *angles))
    bundle.add_content(_message(f"{base}/curls", *c))
    for finger, value in zip(FINGERS, c, strict=True):
        bundle.add_content(_message(f"{base}/curl/{finger}", value))
    for pattern, ratio in (pose.get("ratios") or {}).items():
        bundle.add_content(_message(f"{base}/ratio/{pattern}", ratio))
    bundle.add_content(_message(f"{base}/confidence", pose["confidence"]))
    return bytes(bundle.build().dgram)


def vrchat_parameters(
    angles: Sequence[float], hand: str, prefix: str = ""
) -> list[tuple[str, float]]:
    """The ``vrchat`` preset: (address, value 0..1) for the 5 curls and the 15 joints."""
    side = "Left" if hand == "left" else "Right"
    n = normalised(angles)
    out = []
    for i, (finger, curl) in enumerate(zip(FINGERS, curls(angles), strict=True)):
        name = f"{prefix}{side}{finger.capitalize()}"
        out.append((f"/avatar/parameters/{name}Curl", curl))
        for j, joint in enumerate(_VRC_JOINTS.get(finger, _VRC_FINGER_JOINTS)):
            out.append((f"/avatar/parameters/{name}{joint}", n[3 * i + j]))
    return out


class OscBridge:
    """Sends each pose to ``host:port`` in the configured preset, rate-limited per glove."""

    def __init__(self, cfg: OscConfig) -> None:
        if cfg.preset not in PRESETS:
            raise ValueError(f"[osc] preset = {cfg.preset!r}; fix: one of {', '.join(PRESETS)}")
        self.cfg = cfg
        rate = cfg.rate_hz if cfg.rate_hz is not None else (
            VRCHAT_RATE_HZ if cfg.preset == "vrchat" else 0.0
        )  # fmt: skip
        self.min_interval_ns = int(1e9 / rate) if rate > 0 else 0
        self._last: dict[str, int] = {}
        family = socket.AF_INET6 if ":" in cfg.host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.addr = (cfg.host, cfg.port)
        self.sent = 0
        self.dropped = 0
        self.skipped = 0

    def _send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.addr)
            self.sent += 1
        except OSError:  # no receiver (ECONNREFUSED), buffer full: this datagram is lost
            self.dropped += 1

    def on_pose(self, pose: Mapping[str, Any], hand: str, h_size_cm: float | None = None) -> None:
        if self.min_interval_ns:
            now = time.monotonic_ns()
            last = self._last.get(pose["glove"])
            if last is not None and now - last < self.min_interval_ns:
                self.skipped += 1
                return
            self._last[pose["glove"]] = now
        if self.cfg.preset == "gloved":
            self._send(gloved_bundle(pose))
        else:
            for address, value in vrchat_parameters(pose["angles"], hand, self.cfg.prefix):
                self._send(bytes(_message(address, value).dgram))

    def counts(self) -> str:
        return f"{self.sent} datagrams sent, {self.dropped} not sent, {self.skipped} poses skipped"

    def close(self) -> None:
        self.sock.close()


__all__ = [
    "FLEX_RANGE_DEG",
    "JOINT_NAMES",
    "PRESETS",
    "OscBridge",
    "OscConfig",
    "curls",
    "gloved_bundle",
    "normalised",
    "vrchat_parameters",
]
