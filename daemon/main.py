"""``gloved``: the service. Reads the config, opens one Zenoh session, runs the supervisor.

Exit codes: 0 after SIGTERM/SIGINT (clean stop), 2 for a bad command line or configuration
(the message names the file or flag, the field and the fix), 1 when Zenoh cannot start.
"""

from __future__ import annotations

import argparse
import ctypes
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NoReturn

from . import config as config_mod
from . import sched

if TYPE_CHECKING:
    from gloved.drivers.base import PortSpec

log = logging.getLogger("gloved")

#: glibc's mallopt parameter numbers (malloc.h) and the value gloved pins both at: glibc's own
#: starting value, 128 KiB (mallopt(3))
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
MALLOC_THRESHOLD_BYTES = 128 * 1024


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error (exit 2), like every glovectl command."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"gloved: {message}; see `gloved --help`\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="gloved",
        description="Find data gloves, estimate 15 joint angles per frame and publish them "
        "over Zenoh (docs/wire-contract.md). Options override the config file.",
    )
    p.add_argument("--config", metavar="FILE", help="TOML config (docs/configuration.md)")
    p.add_argument(
        "--port",
        action="append",
        default=[],
        metavar="[PROTOCOL[/HAND]:]PATH_OR_URL",
        help="read this port instead of autodetecting (repeatable), e.g. vhand:/dev/ttyUSB0",
    )
    p.add_argument(
        "--protocol", metavar="NAME", help="protocol of --port entries without a PROTOCOL: prefix"
    )
    p.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on (repeatable; replaces [zenoh] listen)",
    )
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to (repeatable; replaces [zenoh] connect)",
    )
    p.add_argument("--mode", choices=config_mod.ZENOH_MODES, help="Zenoh mode")
    p.add_argument("--profile-dir", metavar="DIR", help="where calibration profiles live")
    p.add_argument("--model-dir", metavar="DIR", help="directory of <glove_type>.npz models")
    p.add_argument("--user", metavar="NAME", help="whose calibration profiles to use")
    p.add_argument("--name", metavar="NAME", help="daemon name in gloved/@daemon/<name>/...")
    p.add_argument("--log-level", choices=config_mod.LOG_LEVELS)
    p.add_argument(
        "--no-calibrate",
        action="store_true",
        help="never start the ritual by itself ([calibration] auto = false)",
    )
    return p


def overrides(args: argparse.Namespace) -> list[tuple[str, str, Any, str]]:
    """(section, key, value, flag) for every command-line option given."""
    out: list[tuple[str, str, Any, str]] = []
    if args.listen:
        out.append(("zenoh", "listen", list(args.listen), "--listen"))
    if args.connect:
        out.append(("zenoh", "connect", list(args.connect), "--connect"))
    for flag, section, name in (
        ("mode", "zenoh", "mode"),
        ("profile_dir", "daemon", "profile_dir"),
        ("model_dir", "daemon", "model_dir"),
        ("user", "daemon", "user"),
        ("name", "daemon", "name"),
        ("log_level", "daemon", "log_level"),
        ("protocol", "gloves", "protocol"),
    ):
        value = getattr(args, flag)
        if value is not None:
            out.append((section, name, value, "--" + flag.replace("_", "-")))
    if args.port:
        out.append(("gloves", "ports", list(args.port), "--port"))
    if args.no_calibrate:
        out.append(("calibration", "auto", False, "--no-calibrate"))
    return out


def build_config(args: argparse.Namespace) -> tuple[config_mod.Config, list[PortSpec]]:
    """Config file + command line, validated; the ports to read (empty: autodetect)."""
    from . import ports

    cfg = config_mod.load(args.config)
    for section, name, value, flag in overrides(args):
        config_mod.set_value(cfg, section, name, value, flag)
    config_mod.check_consistency(cfg)
    where = "--port" if args.port else f"{cfg.source}: [gloves] ports"
    try:
        protocol = cfg["gloves"]["protocol"]
        if protocol:
            ports.canonical_protocol(protocol, f"{cfg.source}: [gloves] protocol")
        specs = [ports.parse_port(s, protocol, where) for s in cfg["gloves"]["ports"]]
    except ValueError as err:
        raise config_mod.ConfigError(str(err)) from err
    return cfg, specs


def setup_logging(level: str) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger("gloved")
    root.handlers[:] = [handler]
    root.setLevel(level.upper())
    root.propagate = False


def pin_malloc_thresholds() -> bool:
    """Keep glibc's mmap and trim thresholds at 128 KiB for the daemon's life; True if done.

    glibc raises both the first time a large block it had mapped is freed: the mmap threshold to
    that block's size, the trim threshold to twice it (mallopt(3), M_MMAP_THRESHOLD). In gloved
    the first such block is the 1 MiB query a client may send, which Zenoh reassembles before
    the queryable refuses it; from then on every buffer under 1 MiB (a 256 KiB msgpack packer
    per glove connection, Zenoh's reassembly of the next large message, the 1 MiB read of a
    reloaded config) came from a thread's arena, which returned nothing under 2 MiB of free
    top. Setting the thresholds turns that adjustment off (mallopt(3)): such buffers are mapped
    and unmapped again (docs/daemon.md, Growth in the soak). Left alone where the environment
    sets either (``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_``) or the C library has
    no mallopt.
    """
    if "MALLOC_MMAP_THRESHOLD_" in os.environ or "MALLOC_TRIM_THRESHOLD_" in os.environ:
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(
        mallopt(_M_MMAP_THRESHOLD, MALLOC_THRESHOLD_BYTES)
        and mallopt(_M_TRIM_THRESHOLD, MALLOC_THRESHOLD_BYTES)
    )


def main(argv: Sequence[str] | None = None) -> int:
    # the frame path's matvecs are far below OpenBLAS's threading threshold: no idle pool
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    pin_malloc_thresholds()
    args = build_parser().parse_args(argv)
    try:
        cfg, specs = build_config(args)
    except config_mod.ConfigError as err:
        print(f"gloved: {err}", file=sys.stderr)
        return 2
    setup_logging(cfg["daemon"]["log_level"])
    # Before any thread starts, so that every thread, Zenoh's included, inherits it: a reader
    # must run the moment its frame arrives, and must not wait for the GIL held by a thread
    # that a busy core preempted (docs/daemon.md, Scheduling). Already so under the unit.
    sched.make_realtime(0, "gloved")

    import zenoh

    from .supervisor import Supervisor

    try:
        session = zenoh.open(config_mod.zenoh_config(cfg))
    except config_mod.ConfigError as err:
        print(f"gloved: {err}", file=sys.stderr)
        return 2
    except zenoh.ZError as err:
        print(
            f"gloved: cannot start Zenoh ({err}); fix: check [zenoh] listen/connect "
            "(is another gloved already listening on that port?)",
            file=sys.stderr,
        )
        return 1

    def reload() -> tuple[config_mod.Config, list[PortSpec]]:
        return build_config(args)

    sup = Supervisor(cfg, session, configured_ports=specs, reload=reload)

    def on_stop(signum: int, frame: object) -> None:
        log.info("signal %s: stopping", signal.Signals(signum).name)
        sup.request_stop()

    had_terminal = _has_terminal()

    def on_hup(signum: int, frame: object) -> None:
        if had_terminal and not _has_terminal():  # the terminal gloved ran in went away
            log.info("SIGHUP: the terminal hung up: stopping")
            sup.request_stop()
            return
        log.info("SIGHUP: reloading the configuration")
        sup.request_reload()

    signal.signal(signal.SIGTERM, on_stop)
    signal.signal(signal.SIGINT, on_stop)
    signal.signal(signal.SIGHUP, on_hup)
    try:
        sup.run()
    finally:
        t0 = time.monotonic()
        _close_session(session)
        log.info("stopped (zenoh closed in %.0f ms)", 1e3 * (time.monotonic() - t0))
        for h in logging.getLogger("gloved").handlers:
            h.flush()
    if sup.scanning:
        # a detection scan is still listening to some port: its threads would hold the exit
        sys.stderr.flush()
        os._exit(0)
    return 0


def _has_terminal() -> bool:
    """Whether gloved has a controlling terminal (run by hand): SIGHUP then means reload only
    while that terminal is still there; when it hung up, SIGHUP is the hangup, and gloved stops
    instead of running on with no one to see it. Under systemd there is none: always reload."""
    try:
        fd = os.open("/dev/tty", os.O_RDONLY | os.O_NOCTTY)
    except OSError:
        return False
    os.close(fd)
    return True


def _close_session(session: Any, timeout_s: float = 0.3) -> None:
    """Close Zenoh, but never hang the stop on it (a known Zenoh failure mode)."""
    done = threading.Event()

    def close() -> None:
        try:
            session.close()
        finally:
            done.set()

    t = threading.Thread(target=close, name="zenoh close", daemon=True)
    t.start()
    if not done.wait(timeout_s):
        log.warning("zenoh session close took over %.1f s; exiting anyway", timeout_s)


if __name__ == "__main__":
    sys.exit(main())
