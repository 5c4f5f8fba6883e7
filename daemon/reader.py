"""One thread per glove port: open → identify → (calibrate) → stream, and reconnect with backoff.

The frame path runs entirely on this thread with no queue hop::

    frame = glove.read()          # driver: bytes → valid Frame (corrupt frames never get here)
    est = estimator.estimate_plain(raw)  # 15 angles, pattern ratios, confidence
    pose_pub.put(msgpack)         # express, congestion control DROP: never blocks on subscribers
    monitor.record(t_read, t_est, t_put)

Once per ``latency.window_s`` the thread publishes the latency report. Calibration requests
arrive from the Zenoh queryable as a flag the thread picks up on its next frame.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import msgpack
import numpy as np

from gloved.drivers.errors import GloveError, GloveLost, GloveStalled

from . import hand, wire
from .latency import LatencyMonitor
from .profiles import Profile, ProfileStore
from .ritual import Ritual, RitualSettings

if TYPE_CHECKING:
    from gloved.drivers.base import Glove, GloveInfo

    from .channel import GloveChannel
    from .config import Config

log = logging.getLogger("gloved.reader")

#: driver counters that are not corrupt frames
_NOT_CORRUPT = {"frames", "stalls", "skipped_garbage_bytes", "skipped_info"}
#: read timeout: bounds how long a stop request or a calibration request waits
READ_TIMEOUT_S = 0.1
#: the latency warning is logged at most this often (it is in every status while it lasts)
WARN_EVERY_NS = 60_000_000_000
#: a connection that streamed this long resets the reconnect backoff
STABLE_S = 5.0


@dataclasses.dataclass(frozen=True)
class PortSpec:
    """A port to read: device path or pyserial URL, its protocol, and where it came from."""

    url: str
    protocol: str  # "" = identify it (sniff, then probe) before each open
    configured: bool = True
    hand: str = "unknown"
    #: what the driver opens when not the url (the raw hidapi path of a 5DT USB glove)
    handle: Any = dataclasses.field(default=None, compare=False)

    def __str__(self) -> str:
        return f"{self.protocol or 'auto'}:{self.url}"


def corrupt_count(counters: Any) -> int:
    return sum(int(v) for k, v in counters.items() if k.startswith("skipped_")
               and k not in _NOT_CORRUPT)


def dropped_count(counters: Any) -> int:
    return sum(int(v) for k, v in counters.items() if k.startswith("dropped"))


class PortWorker(threading.Thread):
    """Reads one port for the daemon's lifetime (or, for a detected port, until it vanishes)."""

    def __init__(self, port: PortSpec, *, cfg: Config,
                 opener: Callable[[PortSpec, float], Glove],
                 identify: Callable[[PortSpec], PortSpec] | None = None,
                 channel_for: Callable[[GloveInfo, PortSpec], GloveChannel],
                 models: hand.ModelCache, profiles: Callable[[], ProfileStore],
                 stop: threading.Event) -> None:
        super().__init__(name=f"reader {port.url}", daemon=True)
        self.port = port
        self.cfg = cfg
        self.opener = opener
        self.identify = identify
        self.channel_for = channel_for
        self.models = models
        self.profiles = profiles
        self.stop_event = stop
        self._quit = threading.Event()  # this worker only (port removed on reload)
        self.state = "opening"
        self.error: str | None = None
        self.channel: GloveChannel | None = None
        #: glove units -> model units, set per connection (hand.UnitConverter)
        self._to_model = hand.UnitConverter("", 1.0, 1.0)
        self.connections = 0
        self._warned_ns = -WARN_EVERY_NS
        #: monotonic ns of the frame loop's last turn; 0 while not in the loop (watchdog)
        self.beat_ns = 0
        #: the last estimator built, kept across reconnects: ((model, calibration JSON), est)
        self._est_cache: tuple[tuple[int, str], Any] | None = None

    def _estimator(self, model: Any, calibration: dict[str, Any] | None) -> Any:
        """``hand.make_estimator``, reused while the model and calibration stay the same: a
        glove that reconnects (unplug, stall) gets its estimator back instead of a rebuilt one
        (its arrays are a few hundred kB that would otherwise be freed and reallocated, amid the
        other threads' allocations, at every reconnect)."""
        key = (id(model), json.dumps(calibration, sort_keys=True, default=repr))
        cached = self._est_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        est = hand.make_estimator(model, calibration)
        self._est_cache = (key, est)
        return est

    # ---------------------------------------------------------------------------- lifetime
    def quit(self) -> None:
        self._quit.set()

    def _stopping(self) -> bool:
        return self.stop_event.is_set() or self._quit.is_set()

    def run(self) -> None:
        name_os_thread(f"rd {self.port.url.removeprefix('/dev/')}")
        g = self.cfg["gloves"]
        delay = g["reconnect_min_s"]
        while not self._stopping():
            started = time.monotonic()
            try:
                self._connect_and_stream()
            except Exception as err:  # a bug must not kill the daemon: log, back off, retry
                log.exception("%s: reader failed", self.port)
                self.error = f"internal error: {err!r}"
            if self._stopping():
                break
            if not self.port.configured and not _port_exists(self.port.url):
                log.info("%s: port vanished; forgetting it", self.port)
                break
            g = self.cfg["gloves"]
            if time.monotonic() - started > STABLE_S:
                delay = g["reconnect_min_s"]
            self._wait_retry(delay)
            delay = min(g["reconnect_max_s"], delay * 2)

    def _wait_retry(self, delay: float) -> None:
        """Sleep ``delay``, waking early when the port path (re)appears or changes."""
        before = _port_identity(self.port.url)
        end = time.monotonic() + delay
        while time.monotonic() < end and not self._stopping():
            self.stop_event.wait(0.05)
            now = _port_identity(self.port.url)
            if now is not None and now != before:
                return
            before = before if now is not None else None

    # ---------------------------------------------------------------------------- connection
    def _connect_and_stream(self) -> None:
        g = self.cfg["gloves"]
        self.state = "opening"
        if self.channel is not None:
            self.channel.publish_status("DETECTED", f"reconnecting to {self.port}")
        try:
            port = self.port
            if not port.protocol and self.identify is not None:
                port = self.identify(port)  # ValueError when nothing glove-like answers
            glove = self.opener(port, g["stall_timeout_s"])
        except (GloveError, ValueError, OSError) as err:
            self.error = f"cannot open {self.port}: {err}"
            self.state = "waiting"
            log.info("%s", self.error)
            return
        try:
            try:
                info = glove.start()
            except (GloveError, ValueError, OSError) as err:
                self.error = f"{self.port}: no glove answered: {err}"
                self.state = "waiting"
                log.info("%s", self.error)
                return
            self._stream(glove, info)
        finally:
            try:
                glove.close()
            except Exception as err:
                log.debug("%s: close: %s", self.port, err)

    def _stream(self, glove: Glove, info: GloveInfo) -> None:
        ch = self.channel_for(info, self.port)
        self.channel = ch
        self.connections += 1
        ch.info = {
            "protocol": info.protocol, "glove_type": info.glove_type, "serial": info.serial,
            "hand": info.hand, "name": info.name, "nominal_rate_hz": info.nominal_rate_hz,
            "port": self.port.url,
        }
        ch.error = None
        ch.publish_status("DETECTED", f"found a {info.protocol} glove on {self.port.url}")
        self.state = "IDENTIFIED"
        ch.set_alive(True)
        try:
            model = self.models.get(info.glove_type)
        except (ValueError, OSError) as err:
            self.error = ch.error = str(err)
            log.error("%s: %s", ch.glove, err)
            ch.publish_status("IDENTIFIED", "cannot estimate: no usable model")
            self._idle_until_lost(glove)
            self._lost(ch, glove, self.error)
            return
        ch.patterns = hand.pattern_names(model)
        to_model = self._to_model = hand.unit_converter(info, model)
        cfg = self.cfg
        store = self.profiles()
        profile, problem = store.load(ch.user, ch.glove)
        if profile is not None:
            try:
                est = self._estimator(model, profile.calibration)
            except ValueError as err:  # valid JSON, but not usable with this model
                problem = store.set_aside(ch.user, ch.glove, f"not usable with the model: {err}")
                profile = None
        if profile is None:
            est = self._estimator(model, None)
        ch.profile = profile
        ch.cal = "user" if profile else "default"
        ch.publish_status("IDENTIFIED", f"{info.name or info.protocol} ({info.hand} hand), "
                          f"serial {info.serial}, user {ch.user}")
        ritual: Ritual | None = None
        ritual_user = ch.user
        if profile is None and cfg["calibration"]["auto"]:
            ritual = self._start_ritual(ch, info, None, problem)
        else:
            ch.error = problem
            ch.publish_status("STREAMING", "streaming" + (
                "" if profile else " with the model's default hand size (no profile)"))
        self.state = ch.state
        self.error = None
        ch.connected = True

        # ---- the frame loop: locals only ---------------------------------------------------
        self.beat_ns = time.monotonic_ns()
        lat = cfg["latency"]
        monitor = LatencyMonitor(lat["window_s"], int(lat["p99_warn_ms"] * 1e6))
        nominal = info.nominal_rate_hz
        pose_put = ch.pose_pub.put
        raw_pub = ch.raw_pub
        publish_raw = cfg["publish"]["raw"]
        pack = msgpack.Packer(use_single_float=True, use_bin_type=True).pack  # = wire.pack
        patterns = ch.patterns
        gid = ch.glove
        SCHEMA = wire.SCHEMA_VERSION  # the frame loop reads locals only
        rejected = 0
        last_ritual_status = 0
        monotonic_ns = time.monotonic_ns
        reason = "stopped"
        try:
            while not self._stopping():
                try:
                    frame = glove.read(READ_TIMEOUT_S)
                except GloveStalled as err:
                    reason = f"stalled: {err}"
                    break
                except GloveLost as err:
                    reason = f"lost: {err}"
                    break
                except GloveError as err:
                    reason = f"error: {err}"
                    break
                now = monotonic_ns()
                self.beat_ns = now
                if frame is not None:
                    raw = frame.raw  # NaN/inf are refused by estimate_plain() below (InputError)
                    raw_m = to_model(raw, frame.extras)  # the model's units (hand.UnitConverter)
                    try:
                        e = est.estimate_plain(raw_m)  # plain lists: cheap to pack
                    except ValueError as err:  # InputError: out of range for this model
                        rejected += 1
                        if rejected in (1, 10, 100) or rejected % 10000 == 0:
                            log.warning("%s: frame not estimated (%d so far): %s", gid,
                                        rejected, err)
                        e = None
                if frame is not None and e is not None:
                    t_est = monotonic_ns()
                    seq = ch.seq
                    raw_list = list(raw)  # glove units, shared by the pose and raw messages
                    payload = {
                        "v": SCHEMA, "glove": gid, "seq": seq, "t_ns": frame.t_wall_ns,
                        "t_mono_ns": frame.t_read_ns, "t_est_ns": t_est, "t_pub_ns": 0,
                        "angles": e.angles, "ratios": dict(zip(patterns, e.ratios, strict=True)),
                        "confidence": e.confidence, "raw": raw_list, "cal": ch.cal,
                    }
                    if frame.device_seq is not None:
                        payload["device_seq"] = frame.device_seq
                    payload["t_pub_ns"] = monotonic_ns()
                    pose_put(pack(payload))
                    now = monotonic_ns()
                    ch.seq = seq + 1
                    monitor.record(frame.t_read_ns, t_est, now)
                    if publish_raw and ch.raw_wanted:
                        raw_msg = {"v": SCHEMA, "glove": gid, "seq": seq,
                                   "t_ns": frame.t_wall_ns, "t_mono_ns": frame.t_read_ns,
                                   "raw": raw_list}
                        if frame.device_seq is not None:
                            raw_msg["device_seq"] = frame.device_seq
                        if frame.extras:
                            raw_msg["extras"] = _plain(dict(frame.extras))
                        raw_pub.put(pack(raw_msg))
                    if ritual is not None:
                        changed = ritual.feed(frame.t_read_ns, raw_m)
                        if ritual.done or ritual.failed:
                            est = self._finish_ritual(ch, info, model, ritual, ritual_user, est)
                            ritual = None
                        elif changed or now - last_ritual_status > 200_000_000:
                            ch.ritual = ritual.view.to_wire()
                            ch.publish_status(None, ritual.view.prompt)
                            last_ritual_status = now
                elif ritual is not None and now - last_ritual_status > 200_000_000:
                    ch.ritual = ritual.view.to_wire()
                    ch.publish_status(None, ritual.view.prompt)
                    last_ritual_status = now
                if ch.profile_stale and ritual is None:
                    ch.profile_stale = False
                    est, ritual = self._reload_profile(ch, info, model, est)
                    if ritual is not None:
                        ritual_user = ch.user
                request = ch.take_request()
                if request is not None:
                    ritual_user = request.user or ch.user
                    ritual = self._start_ritual(ch, info, request.hold_s, None, ritual_user)
                if monitor.due(now):
                    self._publish_latency(ch, glove, monitor, now, nominal, rejected)
                    # a reload (SIGHUP) takes effect here, once a second
                    live = self.cfg
                    publish_raw = live["publish"]["raw"]
                    monitor.window_ns = int(live["latency"]["window_s"] * 1e9)
                    monitor.p99_bound_ns = int(live["latency"]["p99_warn_ms"] * 1e6)
        finally:
            self.beat_ns = 0
            ch.connected = False
            ch.corrupt_base += corrupt_count(glove.counters) + rejected
            ch.dropped_base += dropped_count(glove.counters)
        self._lost(ch, glove, reason)

    def _reload_profile(self, ch: GloveChannel, info: GloveInfo, model: Any,
                        est: Any) -> tuple[Any, Ritual | None]:
        """After a reload changed the user: that user's profile, or the ritual (if auto)."""
        profile, problem = self.profiles().load(ch.user, ch.glove)
        if profile is not None:
            ch.profile = profile
            ch.cal = "user"
            ch.publish_status("STREAMING", f"using the profile of user {ch.user}")
            return self._estimator(model, profile.calibration), None
        ch.profile = None
        if self.cfg["calibration"]["auto"]:
            return self._estimator(model, None), self._start_ritual(ch, info, None, problem)
        ch.cal = "default"
        ch.publish_status("STREAMING", f"no profile for user {ch.user}: default hand size")
        return self._estimator(model, None), None

    def _idle_until_lost(self, glove: Glove) -> None:
        while not self._stopping():
            try:
                glove.read(READ_TIMEOUT_S)
            except GloveError:
                return

    def _lost(self, ch: GloveChannel, glove: Glove, reason: str) -> None:
        self.state = "LOST"
        ch.owner = None
        ch.ritual = None
        ch.set_alive(False)
        if self._stopping():
            ch.publish_status("LOST", "gloved is stopping")
            return
        self.error = ch.error = f"{self.port}: {reason}"
        log.warning("%s: %s; reconnecting", ch.glove, ch.error)
        ch.publish_status("LOST", f"glove {reason}; reconnecting")

    # ---------------------------------------------------------------------------- latency
    def _publish_latency(self, ch: GloveChannel, glove: Glove, monitor: LatencyMonitor,
                         now: int, nominal: float | None, rejected: int) -> None:
        report = monitor.report(now, nominal)
        counters = {str(k): int(v) for k, v in glove.counters.items()}
        payload = {
            "v": wire.SCHEMA_VERSION, "glove": ch.glove, "t_ns": time.time_ns(),
            **report,
            "published": ch.seq,
            "corrupt": ch.corrupt_base + corrupt_count(counters) + rejected,
            "dropped": ch.dropped_base + dropped_count(counters),
            "counters": counters,
        }
        # keep wire order: move the bound and warning to the end
        payload["p99_bound_ns"] = payload.pop("p99_bound_ns")
        payload["warning"] = payload.pop("warning")
        ch.last_latency = payload
        ch.latency_pub.put(wire.pack(payload))
        warning = report["warning"]
        had = bool(ch.warnings)
        if warning and not had and now - self._warned_ns > WARN_EVERY_NS:
            self._warned_ns = now
            log.warning("%s: %s (logged at most once a minute; status carries every window)",
                        ch.glove, warning)
        if bool(warning) != had:
            ch.warnings = [warning] if warning else []
            ch.publish_status()

    # ---------------------------------------------------------------------------- ritual
    def _start_ritual(self, ch: GloveChannel, info: GloveInfo, hold_s: float | None,
                      problem: str | None, user: str | None = None) -> Ritual:
        c = self.cfg["calibration"]
        settings = RitualSettings(countdown_s=c["countdown_s"], hold_s=hold_s or c["hold_s"],
                                  still_bound=c["still_bound"], min_travel=c["min_travel"],
                                  attempts=c["attempts"])
        scale = self._to_model.scale  # the ritual sees values in the model's units
        ritual = Ritual(settings, info.raw_min * scale, info.raw_max * scale, time.monotonic_ns())
        ch.cal = "calibrating"
        ch.error = problem
        ch.ritual = ritual.view.to_wire()
        self.state = "CALIBRATING"
        log.info("%s: calibration ritual for user %s", ch.glove, user or ch.user)
        ch.publish_status("CALIBRATING", ritual.view.prompt)
        return ritual

    def _finish_ritual(self, ch: GloveChannel, info: GloveInfo, model: Any, ritual: Ritual,
                       user: str, est: Any) -> Any:
        ch.ritual = ritual.view.to_wire()
        if ritual.done:
            assert ritual.neutral is not None and ritual.closed is not None
            try:
                cal = hand.calibrate(model, ritual.neutral, ritual.closed)
                profile = Profile(user, ch.glove, info.glove_type, time.time_ns(), cal)
                path = self.profiles().save(profile)
                new_est = self._estimator(model, cal)
            except (ValueError, OSError) as err:
                ch.error = f"calibration could not be used: {err}"
                log.error("%s: %s", ch.glove, ch.error)
            else:
                ch.profile = dataclasses.replace(profile, path=path)
                ch.user = user
                ch.cal = "user"
                ch.error = None
                h = cal.get("h_size_cm")
                size = f"hand size {h:.1f} cm" if h is not None else "offset only"
                self.state = "STREAMING"
                ch.ritual = None
                notes = "".join(f"; note: {n}" for n in cal.get("notes") or ())
                ch.publish_status("STREAMING",
                                  f"calibration done ({size}), saved to {path}{notes}")
                return new_est
        else:
            ch.error = ritual.failed
            log.warning("%s: %s", ch.glove, ritual.failed)
        ch.cal = "user" if ch.profile else "default"
        self.state = "STREAMING"
        ch.publish_status("STREAMING", "calibration not completed; streaming with the "
                          + ("previous profile" if ch.profile else "default hand size"))
        ch.ritual = None
        return est


def _plain(value: Any) -> Any:
    """Extras as msgpack-able values: arrays and tuples become lists, numpy scalars numbers,
    anything else unknown its ``str`` (a driver's extras never break the raw message)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, bool | int | float | str | bytes):
        return value
    return str(value)


def name_os_thread(name: str) -> None:
    """Give the calling thread a kernel name (``top -H``, ``/proc/<pid>/task/*/comm``; Linux
    ``prctl(PR_SET_NAME)``, at most 15 bytes); best effort, silently skipped elsewhere."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(15, name.encode()[:15], 0, 0, 0)  # 15 = PR_SET_NAME
    except (OSError, AttributeError):
        pass


def _port_exists(url: str) -> bool:
    return "://" in url or os.path.exists(url)


def _port_identity(url: str) -> tuple[int, int] | None:
    """(device, inode) of the port path's target, None when absent or not a path."""
    if "://" in url:
        return None
    try:
        st = os.stat(url)
    except OSError:
        return None
    return st.st_rdev, st.st_ino
