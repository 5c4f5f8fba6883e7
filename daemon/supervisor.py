"""The supervisor: finds gloves, runs one reader per port, answers daemon-wide queries.

It runs on the main thread: every 0.1 s it checks for stop/reload requests and pings the systemd
watchdog; every ``[gloves] scan_interval_s`` (1 s by default, so a new glove is noticed within
2 s) it asks the detector for gloves on ports no reader owns. Readers reconnect on their own
with backoff (reader.py), so one lost glove never stops the others.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import zenoh

from . import config as config_mod
from . import hand, ports, wire
from .channel import MSGPACK, GloveChannel
from .profiles import ProfileStore
from .reader import PortWorker
from .sdnotify import Notifier

if TYPE_CHECKING:
    from gloved.drivers.base import Glove, GloveInfo, PortSpec

log = logging.getLogger("gloved.supervisor")

#: a reader whose frame loop has not turned for this long is stuck (see _readers_alive)
READER_HUNG_S = 5.0
#: glove ids kept per port: the one there now and the one before it (a glove swapped for
#: another keeps its LOST status visible); older ones are closed, releasing their publishers,
#: queryables, matching listeners, liveliness token and status thread, so a port whose
#: identity keeps changing (a device that is no glove, noise that passed a handshake) costs
#: a bounded amount whatever it sends
IDS_PER_PORT = 2

try:
    from importlib.metadata import version as _version

    VERSION = _version("gloved")
except Exception:  # not installed as a distribution
    VERSION = "0+unknown"


class Supervisor:
    """Owns the readers and the per-glove channels of one Zenoh session."""

    def __init__(
        self,
        cfg: config_mod.Config,
        session: zenoh.Session,
        *,
        configured_ports: list[PortSpec],
        reload: Callable[[], tuple[config_mod.Config, list[PortSpec]]] | None = None,
        opener: Callable[[PortSpec, float], Glove] = ports.open_port,
        scanner: Callable[[set[str]], list[PortSpec]] | None = None,
        identify: Callable[[PortSpec], PortSpec] | None = ports.identify,
        notifier: Notifier | None = None,
    ) -> None:
        self.cfg = cfg
        self.session = session
        self.configured = configured_ports
        self.reload_fn = reload
        self.opener = opener
        self.scanner = scanner or ports.Scanner(
            cfg["gloves"]["allow_probe"], cfg["gloves"]["sniff_s"]
        )
        self.identify = identify
        self._scan_thread: threading.Thread | None = None
        self._scan_results: list[PortSpec] | None = None
        self.notifier = notifier or Notifier()
        self.stop_event = threading.Event()
        self._reload_requested = threading.Event()
        self.models = hand.ModelCache(cfg["daemon"].get("model_dir", ""))
        self._store = ProfileStore(cfg.profile_dir)
        self.workers: dict[str, PortWorker] = {}
        self.channels: dict[str, GloveChannel] = {}
        self._channels_lock = threading.Lock()
        #: (port url, glove type) -> the glove id last identified there
        self._port_ids: dict[tuple[str, str], str] = {}
        #: port url -> the glove ids identified there, oldest first (at most IDS_PER_PORT)
        self._port_history: dict[str, list[str]] = {}
        #: glove ids closed because their port changed identity too often
        self.ids_released = 0
        self.started = time.monotonic()
        self.name = wire.sanitize_chunk(cfg.daemon_name)
        self._queryable: Any = None
        self._token: Any = None
        self._hung_logged = False
        #: the [zenoh] settings the session was opened with (a reload cannot change them)
        self._zenoh_applied = dict(cfg["zenoh"])

    # ------------------------------------------------------------------------- requests
    def request_stop(self) -> None:
        self.stop_event.set()

    def request_reload(self) -> None:
        self._reload_requested.set()

    # ------------------------------------------------------------------------- readers
    def _profiles(self) -> ProfileStore:
        return self._store

    def channel_for(self, info: GloveInfo, port: PortSpec) -> GloveChannel:
        gid = wire.glove_id(info.glove_type, info.serial, info.hand)
        # a glove that did not identify itself this time (a VHand that streams but did not answer
        # GET_ID) keeps the id it had on this port, so its subscribers do not lose it (the soak's
        # "mute" fault found this)
        if info.details.get("id_reply") is False:
            gid = self._port_ids.get((port.url, info.glove_type), gid)
        else:
            self._port_ids[(port.url, info.glove_type)] = gid
        with self._channels_lock:
            ch = self.channels.get(gid)
            if ch is not None and ch.owner not in (None, port.url):
                # two gloves reporting the same serial and hand: keep them apart by port
                gid = f"{gid}-{wire.sanitize_chunk(port.url)}"
                log.warning(
                    "glove on %s has the same id as the one on %s; publishing it as %s",
                    port.url,
                    ch.owner,
                    gid,
                )
                ch = self.channels.get(gid)
            if ch is None:
                p = self.cfg["publish"]
                ch = GloveChannel(
                    self.session,
                    gid,
                    pose_congestion=p["pose_congestion"],
                    pose_priority=p["pose_priority"],
                )
                ch.user = ch.default_user = self.cfg["daemon"]["user"]
                self.channels[gid] = ch
                log.info("glove %s on %s", gid, port)
            ch.owner = port.url
            stale = self._remember(port.url, gid)
        for old in stale:  # outside the lock: undeclaring waits for Zenoh's callbacks
            try:
                old.close()
            except zenoh.ZError as err:
                log.debug("undeclare %s: %s", old.glove, err)
        return ch

    def _remember(self, url: str, gid: str) -> list[GloveChannel]:
        """Record ``gid`` as the newest id on port ``url``; the channels to close (under
        ``_channels_lock``): ids beyond :data:`IDS_PER_PORT` that no reader holds."""
        history = self._port_history.setdefault(url, [])
        if gid in history:
            history.remove(gid)
        history.append(gid)
        stale: list[GloveChannel] = []
        for old in history[:-IDS_PER_PORT]:
            ch = self.channels.get(old)
            if ch is not None and (ch.connected or ch.owner not in (None, url)):
                continue  # another port has that glove now
            history.remove(old)
            if ch is not None:
                del self.channels[old]
                stale.append(ch)
                self.ids_released += 1
                log.warning(
                    "%s changed identity again (now %s): forgetting glove %s", url, gid, old
                )
        return stale

    def _start_worker(self, port: PortSpec) -> None:
        worker = PortWorker(
            port,
            cfg=self.cfg,
            opener=self.opener,
            identify=self.identify,
            channel_for=self.channel_for,
            models=self.models,
            profiles=self._profiles,
            stop=self.stop_event,
        )
        self.workers[port.url] = worker
        worker.start()

    @property
    def scanning(self) -> bool:
        return self._scan_thread is not None and self._scan_thread.is_alive()

    def _scan(self) -> None:
        """Start readers for what the last scan found; start the next scan in the background
        (detection listens to each candidate port for a while, so it never runs on the main
        loop, which must stay responsive to signals and the watchdog)."""
        for url in [u for u, w in self.workers.items() if not w.is_alive()]:
            del self.workers[url]
        found, self._scan_results = self._scan_results, None
        for port in found or []:
            if port.url not in self.workers and not self.stop_event.is_set():
                log.info("detected a %s glove on %s", port.protocol, port.url)
                self._start_worker(port)
        if self.configured or not self.cfg["gloves"]["autodetect"] or self.scanning:
            return
        exclude = set(self.workers)

        def run() -> None:
            try:
                self._scan_results = self.scanner(exclude)
            except Exception as err:
                log.warning("autodetection failed: %s", err)

        self._scan_thread = threading.Thread(target=run, name="detect", daemon=True)
        self._scan_thread.start()

    # ------------------------------------------------------------------------- daemon status
    def status_snapshot(self) -> dict[str, Any]:
        with self._channels_lock:
            gloves = {gid: ch.snapshot() for gid, ch in self.channels.items()}
        owned = {ch.info.get("port") for ch in self.channels.values() if ch.connected}
        port_rows = [
            wire.port_row(str(w.port), w.state, w.error)
            for w in list(self.workers.values())
            if w.port.url not in owned
        ]
        return wire.daemon_status(
            daemon=self.name,
            t_ns=time.time_ns(),
            pid=os.getpid(),
            version=VERSION,
            uptime_s=time.monotonic() - self.started,
            gloves=gloves,
            ports=port_rows,
        )

    def _on_status_query(self, query: zenoh.Query) -> None:
        try:
            # on the daemon's own key: replies of many daemons to one wildcard get are kept apart
            query.reply(
                wire.daemon_key(self.name, "status"),
                wire.pack(self.status_snapshot()),
                encoding=MSGPACK,
            )
        except Exception as err:
            log.warning("status query: %s", err)

    def summary(self) -> str:
        with self._channels_lock:
            states = [f"{gid} {ch.state}" for gid, ch in self.channels.items()]
        return "; ".join(states) if states else "no glove yet"

    # ------------------------------------------------------------------------- main loop
    def run(self) -> None:
        self._queryable = self.session.declare_queryable(
            wire.daemon_key(self.name, "status"), self._on_status_query
        )
        self._token = self.session.liveliness().declare_token(wire.daemon_key(self.name, "alive"))
        for port in self.configured:
            self._start_worker(port)
        self._scan()
        self.notifier.ready(f"gloved {VERSION}: {self.summary()}")
        log.info(
            "gloved %s running as %s (%s ports configured, autodetect %s)",
            VERSION,
            self.name,
            len(self.configured),
            "off" if self.configured else self.cfg["gloves"]["autodetect"],
        )
        next_scan = time.monotonic() + self.cfg["gloves"]["scan_interval_s"]
        last_summary = ""
        while not self.stop_event.wait(0.1):
            if self._readers_alive():
                self.notifier.watchdog()
            if self._reload_requested.is_set():
                self._reload_requested.clear()
                self._reload()
            now = time.monotonic()
            if self._scan_results is not None:
                self._scan()
            if now >= next_scan:
                self._scan()
                next_scan = now + self.cfg["gloves"]["scan_interval_s"]
                summary = self.summary()
                if summary != last_summary:
                    self.notifier.status(summary)
                    last_summary = summary
        self.shutdown()

    def _readers_alive(self) -> bool:
        """False when a reader is stuck inside its frame loop (then the systemd watchdog is not
        fed, and systemd restarts gloved). The loop turns at least every 0.1 s."""
        now = time.monotonic_ns()
        stuck = [
            w
            for w in list(self.workers.values())
            if w.beat_ns and now - w.beat_ns > READER_HUNG_S * 1e9
        ]
        if stuck and not self._hung_logged:
            log.error(
                "reader(s) %s stuck for over %g s: no longer feeding the watchdog",
                ", ".join(str(w.port) for w in stuck),
                READER_HUNG_S,
            )
            self._hung_logged = True
        return not stuck

    def _reload(self) -> None:
        if self.reload_fn is None:
            return
        self.notifier.notify("RELOADING=1", f"MONOTONIC_USEC={time.monotonic_ns() // 1000}")
        try:
            new_cfg, new_ports = self.reload_fn()
        except config_mod.ConfigError as err:
            log.error("reload refused, keeping the running configuration: %s", err)
            self.notifier.notify("READY=1", f"STATUS=reload refused: {err}")
            return
        if new_cfg["zenoh"] != self.cfg["zenoh"]:  # changed since the last reload
            if new_cfg["zenoh"] != self._zenoh_applied:
                log.warning("the [zenoh] settings changed: restart gloved to apply them")
            else:
                log.info("the [zenoh] settings are back to those gloved runs with")
        old_user, new_user = self.cfg["daemon"]["user"], new_cfg["daemon"]["user"]
        self.cfg = new_cfg
        if new_user != old_user:
            with self._channels_lock:
                for ch in self.channels.values():
                    ch.user = ch.default_user = new_user
                    ch.profile_stale = True
        logging.getLogger("gloved").setLevel(new_cfg["daemon"]["log_level"].upper())
        self._store = ProfileStore(new_cfg.profile_dir)
        self.models = self.models.reloaded(new_cfg["daemon"].get("model_dir", ""))
        for w in self.workers.values():
            w.cfg = new_cfg
            w.models = self.models
        old = {p.url for p in self.configured}
        self.configured = new_ports
        new = {p.url for p in new_ports}
        for url in old - new:
            if url in self.workers:
                self.workers[url].quit()
        for port in new_ports:
            if port.url not in self.workers:
                self._start_worker(port)
        log.info("configuration reloaded from %s", new_cfg.source)
        self.notifier.notify("READY=1", f"STATUS=reloaded: {self.summary()}")

    def shutdown(self) -> None:
        """Stop readers (each exits within its read timeout), undeclare everything."""
        self.notifier.notify("STOPPING=1")
        self.stop_event.set()
        deadline = time.monotonic() + 0.6
        for w in list(self.workers.values()):
            w.join(max(0.0, deadline - time.monotonic()))
            if w.is_alive():
                log.warning("reader %s did not stop in time", w.port)
        with self._channels_lock:
            channels = list(self.channels.values())
        for ch in channels:
            try:
                ch.close()
            except zenoh.ZError as err:
                log.debug("undeclare %s: %s", ch.glove, err)
        for obj in (self._queryable, self._token):
            if obj is not None:
                with contextlib.suppress(zenoh.ZError):
                    obj.undeclare()
        self._queryable = self._token = None
        self.notifier.close()
