"""``gloved-bridge``: gloved's poses re-encoded for ROS 2 (rmw_zenoh) and OSC.

    gloved-bridge [--config FILE] [--connect EP]... [--ros2] [--osc HOST:PORT]
                  [--osc-preset gloved|vrchat] [--seconds N]

A subscriber of gloved like ``glovectl view``: one Zenoh session, subscribed to
``gloved/*/pose`` and ``gloved/*/status`` (for each glove's hand and calibrated hand size); every
pose goes, in the Zenoh callback (no queue), to each enabled bridge: :mod:`.ros2` (``[ros2]
enabled = true`` or ``--ros2``) and :mod:`.osc` (``[osc] enabled = true`` or ``--osc``). The
config file is gloved's own (``[zenoh]`` says how to reach the daemon); see docs/bridges.md.
Exits 2 on a bad config or when no bridge is enabled, 1 when the session cannot open.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import gloved.daemon.config as daemon_config
import gloved.daemon.wire as wire

from . import config as bridge_config
from .osc import PRESETS, OscBridge
from .ros2 import Ros2Bridge


class Bridge(Protocol):
    def on_pose(self, pose: Mapping[str, Any], hand: str, h_size_cm: float | None) -> None: ...

    def close(self) -> None: ...

    def counts(self) -> str: ...


class Gloves:
    """Each glove's hand and calibrated hand size, from its status (``info.hand``,
    ``h_size_cm``)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._gloves: dict[str, tuple[str, float | None]] = {}

    def on_status(self, status: Mapping[str, Any]) -> None:
        info = status.get("info") or {}
        with self._lock:
            self._gloves[status["glove"]] = (info.get("hand") or "unknown", status.get("h_size_cm"))

    def get(self, glove: str) -> tuple[str, float | None]:
        with self._lock:
            return self._gloves.get(glove, ("unknown", None))


class Fanout:
    """Hands every pose to every bridge; a bridge that raises is reported once a second at most
    and never stops the others."""

    def __init__(self, bridges: list[Bridge], gloves: Gloves) -> None:
        self.bridges, self.gloves = bridges, gloves
        self.poses = 0
        self.errors = 0
        self._last_report = 0.0

    def on_pose(self, pose: Mapping[str, Any]) -> None:
        self.poses += 1
        hand, h_size = self.gloves.get(pose["glove"])
        for b in self.bridges:
            try:
                b.on_pose(pose, hand, h_size)
            except Exception as err:  # one bad pose or bridge: report, go on
                self.errors += 1
                now = time.monotonic()
                if now - self._last_report > 1.0:
                    self._last_report = now
                    print(f"gloved-bridge: {type(b).__name__}: {err}", file=sys.stderr)


def _on(handler: Callable[[dict[str, Any]], None]) -> Callable[[Any], None]:
    def on_sample(sample: Any) -> None:
        try:
            handler(wire.unpack(sample.payload.to_bytes(), max_bytes=1 << 20))
        except (ValueError, KeyError, TypeError) as err:  # a malformed payload: skip it
            print(f"gloved-bridge: skipped a message: {err}", file=sys.stderr)

    return on_sample


def zenoh_config(cfg: bridge_config.BridgeConfig, connect: list[str]) -> Any:
    """The session's config: a client of the daemon (as glovectl's), plus ``[ros2] connect``."""
    d = cfg.daemon
    if connect:
        daemon_config.set_value(d, "zenoh", "connect", list(connect), "--connect")
        d["zenoh"]["listen"] = []
        d.explicit.add(("zenoh", "listen"))
    conf = daemon_config.zenoh_config(d, for_client=True)
    # as the daemon's own session: 16 tx batches per priority, so a tx thread off-CPU for a
    # few ms on a busy PC does not drop the (express) ROS messages
    for prio in ("real_time", "interactive_high", "data_high", "data"):
        conf.insert_json5(
            f"transport/link/tx/queue/size/{prio}", str(daemon_config.TX_QUEUE_BATCHES)
        )
    if cfg.ros2.enabled and cfg.ros2.connect:
        eps = json.loads(conf.get_json("connect/endpoints") or "[]")
        conf.insert_json5("connect/endpoints", json.dumps([*eps, *cfg.ros2.connect]))
    return conf


class Runner:
    """The bridges of one config on one session: :meth:`start`, then :meth:`close`."""

    def __init__(self, cfg: bridge_config.BridgeConfig, session: Any) -> None:
        self.cfg, self.session = cfg, session
        self.gloves = Gloves()
        self.bridges: list[Bridge] = []
        self.subs: list[Any] = []
        self.fanout = Fanout(self.bridges, self.gloves)

    def start(self, timeout_s: float = 2.0) -> None:
        if self.cfg.ros2.enabled:
            self.bridges.append(Ros2Bridge(self.session, self.cfg.ros2))
        if self.cfg.osc.enabled:
            self.bridges.append(OscBridge(self.cfg.osc))
        self.subs.append(
            self.session.declare_subscriber(wire.STATUS_ALL, _on(self.gloves.on_status))
        )
        # the gloves already streaming: their last status (a glove's status is a queryable)
        for reply in self.session.get(wire.STATUS_ALL, timeout=timeout_s):
            if reply.ok is not None:
                _on(self.gloves.on_status)(reply.ok)
        self.subs.append(self.session.declare_subscriber(wire.POSE_ALL, _on(self.fanout.on_pose)))

    def close(self) -> None:
        for s in self.subs:
            with contextlib.suppress(Exception):  # the session is closing
                s.undeclare()
        for b in self.bridges:
            b.close()


def _parse_osc(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r}: expected HOST:PORT, e.g. 127.0.0.1:9000")
    return host.strip("[]") or "127.0.0.1", int(port)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gloved-bridge", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", metavar="FILE", help="gloved's config file ([zenoh], [ros2], [osc])")
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"Zenoh endpoint of gloved (default {daemon_config.DEFAULT_ENDPOINT})",
    )
    p.add_argument("--ros2", action="store_true", help="enable the ROS 2 bridge ([ros2] enabled)")
    p.add_argument(
        "--osc",
        type=_parse_osc,
        metavar="HOST:PORT",
        help="enable OSC out to HOST:PORT ([osc] enabled, host, port)",
    )
    p.add_argument("--osc-preset", choices=PRESETS, help="OSC address space ([osc] preset)")
    p.add_argument("--seconds", type=float, default=0, help="stop after this long (0: never)")
    return p  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        cfg = bridge_config.load(args.config)
        ros2, osc = cfg.ros2, cfg.osc
        if args.ros2:
            ros2 = dataclasses.replace(ros2, enabled=True)
        if args.osc:
            osc = dataclasses.replace(osc, enabled=True, host=args.osc[0], port=args.osc[1])
        if args.osc_preset:
            osc = dataclasses.replace(osc, preset=args.osc_preset)
        cfg = dataclasses.replace(cfg, ros2=ros2, osc=osc)
        if not (ros2.enabled or osc.enabled):
            raise daemon_config.ConfigError(
                f"{cfg.daemon.source}: no bridge enabled; fix: [ros2] enabled = true or "
                "[osc] enabled = true (or --ros2, --osc HOST:PORT)"
            )
        conf = zenoh_config(cfg, args.connect)
    except daemon_config.ConfigError as err:
        print(f"gloved-bridge: {err}", file=sys.stderr)
        return 2
    import zenoh

    try:
        session = zenoh.open(conf)
    except zenoh.ZError as err:
        first = str(err).split("  at ", 1)[0].strip()
        print(f"gloved-bridge: cannot open a Zenoh session ({first})", file=sys.stderr)
        return 1
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    runner = Runner(cfg, session)
    try:
        runner.start()
        names = [type(b).__name__ for b in runner.bridges]
        print(f"gloved-bridge: running {', '.join(names)}", file=sys.stderr, flush=True)
        stop.wait(args.seconds if args.seconds > 0 else None)
    finally:
        runner.close()
        session.close()
    f = runner.fanout
    counts = "".join(f"; {type(b).__name__} {b.counts()}" for b in runner.bridges)
    print(f"gloved-bridge: {f.poses} poses, {f.errors} errors{counts}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
