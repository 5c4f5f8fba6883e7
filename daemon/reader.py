"""One thread per glove port: open → identify → (calibrate) → stream, and reconnect with backoff.

The frame path runs entirely on this thread with no queue hop (:meth:`PortWorker._frames`)::

    frame = glove.read()            # driver: bytes → valid Frame (corrupt frames never get here)
    e = est.estimate_plain(raw)     # 15 angles, pattern ratios, confidence, as plain lists
    pose_put(pack(wire.pose(...)))  # express, congestion control DROP: never blocks on anyone
    monitor.record(t_read, t_est, t_put)

Once per ``latency.window_s`` the thread publishes the latency report. Calibration requests
arrive from the Zenoh queryable as a flag the thread picks up on its next frame. The glove's
published state changes only through the channel's transition methods (channel.py); the
reader's own state is the port's while no glove answers (:attr:`PortWorker.state`).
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

from gloved.drivers.base import PortSpec
from gloved.drivers.errors import GloveError, GloveLost, GloveStalled

from . import hand, wire
from .latency import LatencyMonitor
from .profiles import Profile, ProfileStore
from .ritual import Ritual, RitualSettings, RitualView
from .wire import GloveState

if TYPE_CHECKING:
    from gloved.drivers.base import Frame, Glove, GloveInfo
    from gloved.estimator import Estimator, Model
    from gloved.estimator.estimator import PlainEstimate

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
#: ritual prompts and countdown steps are published at most this often (5 Hz)
RITUAL_STATUS_EVERY_NS = 200_000_000


def corrupt_count(counters: Any) -> int:
    return sum(
        int(v) for k, v in counters.items() if k.startswith("skipped_") and k not in _NOT_CORRUPT
    )


def dropped_count(counters: Any) -> int:
    return sum(int(v) for k, v in counters.items() if k.startswith("dropped"))


def lost_reason(err: GloveError) -> str:
    """Why a frame loop ended, for the log and the LOST status."""
    if isinstance(err, GloveStalled):
        return f"stalled: {err}"
    if isinstance(err, GloveLost):
        return f"lost: {err}"
    return f"error: {err}"


class EstimatorCache:
    """``hand.make_estimator``, reused while the model and calibration stay the same: a glove
    that reconnects (unplug, stall) gets its estimator back instead of a rebuilt one (its arrays
    are a few hundred kB that would otherwise be freed and reallocated, amid the other threads'
    allocations, at every reconnect). Keeps the last one built; one handed back has its ratio
    smoothing reset, as a fresh one would."""

    def __init__(self) -> None:
        self._last: tuple[tuple[int, str], Estimator] | None = None

    def get(self, model: Model, calibration: dict[str, Any] | None) -> Estimator:
        key = (id(model), json.dumps(calibration, sort_keys=True, default=repr))
        last = self._last
        if last is not None and last[0] == key:
            last[1].reset()  # a new stream: the ratios' smoothing starts afresh
            return last[1]
        est = hand.make_estimator(model, calibration)
        self._last = (key, est)
        return est


class RitualRun:
    """The reader's calibration bookkeeping for one connection: the running ritual (if any),
    the user whose profile it makes, and when its status was last published."""

    def __init__(self) -> None:
        self.ritual: Ritual | None = None
        self.user = ""
        self._status_ns = 0

    @property
    def running(self) -> bool:
        return self.ritual is not None

    @property
    def view(self) -> RitualView:
        assert self.ritual is not None
        return self.ritual.view

    def start(self, ritual: Ritual, user: str) -> None:
        """Run ``ritual`` (replacing a running one) for ``user``."""
        self.ritual, self.user = ritual, user

    def cancel(self) -> None:
        """Forget the running ritual (it ended, or so did its connection)."""
        self.ritual = None

    def feed(self, fed: tuple[int, tuple[float, ...]] | None) -> bool:
        """One frame: (monotonic ns, its values in the model's units), or None when no frame
        was estimated this turn. True when the ritual moved to another phase or step, or ended."""
        assert self.ritual is not None
        return fed is not None and self.ritual.feed(*fed)

    @property
    def finished(self) -> bool:
        r = self.ritual
        return r is not None and (r.done or r.failed is not None)

    def status_due(self, now_ns: int, changed: bool) -> bool:
        """Publish the ritual's view now? On a change, else at most every 200 ms."""
        if changed or now_ns - self._status_ns > RITUAL_STATUS_EVERY_NS:
            self._status_ns = now_ns
            return True
        return False


class PortWorker(threading.Thread):
    """Reads one port for the daemon's lifetime (or, for a detected port, until it vanishes)."""

    def __init__(
        self,
        port: PortSpec,
        *,
        cfg: Config,
        opener: Callable[[PortSpec, float], Glove],
        identify: Callable[[PortSpec], PortSpec] | None = None,
        channel_for: Callable[[GloveInfo, PortSpec], GloveChannel],
        models: hand.ModelCache,
        profiles: Callable[[], ProfileStore],
        stop: threading.Event,
    ) -> None:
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
        #: OPENING/WAITING while no glove answers on the port; None: the channel's state speaks
        self._port_state: GloveState | None = GloveState.OPENING
        self.error: str | None = None
        self.channel: GloveChannel | None = None
        self.connections = 0
        self._warned_ns = -WARN_EVERY_NS
        #: monotonic ns of the frame loop's last turn; 0 while not in the loop (watchdog)
        self.beat_ns = 0
        #: kept across reconnects, so a glove that comes back gets its estimator back
        self.estimators = EstimatorCache()
        # per connection (set in _attach)
        #: glove units -> model units (hand.UnitConverter)
        self._to_model = hand.UnitConverter(False, 1.0, 1.0)
        self._ritual = RitualRun()
        self._rejected = 0  # frames the estimator refused
        self._publish_raw = False

    @property
    def state(self) -> GloveState:
        """The port's state (daemon status ``ports``): opening/waiting, else its glove's."""
        if self._port_state is None and self.channel is not None:
            return self.channel.state
        return self._port_state or GloveState.OPENING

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
        self._port_state = GloveState.OPENING
        if self.channel is not None:
            self.channel.reconnecting(str(self.port))
        try:
            port = self.port
            if not port.protocol and self.identify is not None:
                port = self.identify(port)  # ValueError when nothing glove-like answers
            glove = self.opener(port, g["stall_timeout_s"])
        except (GloveError, ValueError, OSError) as err:
            self._waiting(f"cannot open {self.port}: {err}")
            return
        try:
            try:
                info = glove.start()
            except (GloveError, ValueError, OSError) as err:
                self._waiting(f"{self.port}: no glove answered: {err}")
                return
            self._stream(glove, info)
        finally:
            try:
                glove.close()
            except Exception as err:
                log.debug("%s: close: %s", self.port, err)

    def _waiting(self, error: str) -> None:
        self.error = error
        self._port_state = GloveState.WAITING
        log.info("%s", error)

    def _stream(self, glove: Glove, info: GloveInfo) -> None:
        """One connection: the glove's model and profile, its frames until it fails or the
        reader stops, then LOST."""
        ch = self._attach(info)
        try:
            model = self.models.get(info.glove_type)
        except (ValueError, OSError) as err:
            self._unusable(ch, glove, str(err))
            return
        est = self._prepare(ch, info, model)
        ch.frames_started()
        try:
            reason = self._frames(ch, glove, info, model, est)
        finally:
            self.beat_ns = 0
            self._ritual.cancel()
            ch.frames_ended(
                corrupt_count(glove.counters) + self._rejected, dropped_count(glove.counters)
            )
        self._lost(ch, reason)

    def _attach(self, info: GloveInfo) -> GloveChannel:
        """The glove answered: its channel (DETECTED, alive) and fresh per-connection state."""
        ch = self.channel = self.channel_for(info, self.port)
        self._port_state = None
        self.connections += 1
        self._ritual = RitualRun()
        self._rejected = 0
        ch.found(
            wire.glove_info(
                protocol=info.protocol,
                glove_type=info.glove_type,
                serial=info.serial,
                hand=info.hand,
                name=info.name,
                nominal_rate_hz=info.nominal_rate_hz,
                port=self.port.url,
            )
        )
        ch.set_alive(True)
        return ch

    def _unusable(self, ch: GloveChannel, glove: Glove, error: str) -> None:
        """No model for this glove: IDENTIFIED with the error until the glove goes away."""
        self.error = error
        log.error("%s: %s", ch.glove, error)
        ch.unusable(error)
        self._idle_until_lost(glove)
        self._lost(ch, error)

    def _prepare(self, ch: GloveChannel, info: GloveInfo, model: Model) -> Estimator:
        """Look up the user's profile (setting a broken one aside): IDENTIFIED, then the ritual
        (no profile, automatic calibration) or STREAMING. Returns the estimator to start with."""
        self._to_model = hand.unit_converter(info, model)
        store = self.profiles()
        profile, problem = store.load(ch.user, ch.glove)
        est: Estimator | None = None
        if profile is not None:
            try:
                est = self.estimators.get(model, profile.calibration)
            except ValueError as err:  # valid JSON, but not usable with this model
                problem = store.set_aside(ch.user, ch.glove, f"not usable with the model: {err}")
                profile = None
        if est is None:
            est = self.estimators.get(model, None)
        ch.identified(
            hand.pattern_names(model),
            profile,
            f"{info.name or info.protocol} ({info.hand} hand), serial {info.serial}, "
            f"user {ch.user}",
        )
        if profile is None and self.cfg["calibration"]["auto"]:
            self._start_ritual(ch, info, user=ch.user, problem=problem)
        else:
            ch.streaming(
                "streaming"
                + ("" if profile else " with the model's default hand size (no profile)"),
                error=problem,
            )
        self.error = None
        return est

    # ---------------------------------------------------------------------------- frames
    def _frames(
        self, ch: GloveChannel, glove: Glove, info: GloveInfo, model: Model, est: Estimator
    ) -> str:
        """The frame loop: read → estimate → publish, until the glove fails or the reader stops
        (returns why). The ritual, a reload, requests and the latency window are calls."""
        monitor = self._new_window()
        send = self._sender(ch)
        # hand.UnitConverter; None when the glove's units are the model's whatever its scale
        to_model = self._to_model if self._to_model.counts else None
        ritual = self._ritual
        # the loop reads locals: a reader at glove rate wakes with its caches cold, where every
        # attribute lookup and call costs several times its warm price; a frame costs no clock
        # read of its own (the read's stamp, then the put's, are the loop's "now")
        monotonic_ns, read = time.monotonic_ns, glove.read
        stop_set, quit_set = self.stop_event.is_set, self._quit.is_set
        record, due = monitor.record, monitor.due
        self.beat_ns = monotonic_ns()
        while not (stop_set() or quit_set()):  # self._stopping()
            try:
                frame = read(READ_TIMEOUT_S)
            except GloveError as err:
                return lost_reason(err)
            fed = None  # (t_read_ns, values in the model's units) of a frame estimated now
            if frame is None:
                now = self.beat_ns = monotonic_ns()
            else:
                raw_m = frame.raw if to_model is None else to_model(frame.raw, glove.full_scale)
                try:
                    e = est.estimate_plain(raw_m)  # NaN/inf, out of range: InputError
                except ValueError as err:
                    self._refused(ch, err)
                    now = monotonic_ns()
                else:
                    t_est = monotonic_ns()
                    now = send(frame, e, t_est)  # the monotonic ns after the put
                    record(frame.t_read_ns, t_est, now)
                    fed = (frame.t_read_ns, raw_m)
                self.beat_ns = now
            if ritual.running:
                est = self._ritual_step(ch, info, model, est, fed, now)
            if not ritual.running and ch.take_profile_stale():
                est = self._reload_profile(ch, info, model, est)
            request = ch.take_request()
            if request is not None:
                self._start_ritual(
                    ch,
                    info,
                    user=request.user or ch.user,
                    hold_s=request.hold_s,
                    fallback=ch.profile,
                )
            if due(now):
                self._end_window(ch, glove, monitor, now, info.nominal_rate_hz)
        return "stopped"

    def _sender(self, ch: GloveChannel) -> Callable[[Frame, PlainEstimate, int], int]:
        """The frame loop's publish step for this connection: the pose, then the raw message and
        the hand skeleton while someone listens to each (one attribute read apiece otherwise),
        each built by :mod:`.wire` and packed by this thread's packer; the skeleton is computed
        (``hand.skeleton``) after the pose's put, so the pose never waits for it.
        ``send(frame, estimate, t_est_ns)`` returns the monotonic ns after the pose's put."""
        pack = wire.packer()
        pose, raw_message = wire.pose, wire.raw
        pose_put, raw_put = ch.pose_pub.put, ch.raw_pub.put
        gid, patterns = ch.glove, ch.patterns
        monotonic_ns = time.monotonic_ns
        side = wire.skeleton_hand(str(ch.info.get("hand", "")))

        def put_skeleton(frame: Frame, e: PlainEstimate, seq: int) -> None:
            p = ch.profile  # the calibration in use (a ritual may change it mid-connection)
            h_size = p.calibration.get("h_size_cm") if p is not None else None
            positions, orientations, radii = hand.skeleton(
                e.angles, dict(zip(patterns, e.ratios, strict=True)), h_size, side
            )
            ch.skeleton_pub.put(
                pack(
                    wire.skeleton(
                        glove=gid,
                        seq=seq,
                        t_ns=frame.t_wall_ns,
                        t_mono_ns=frame.t_read_ns,
                        hand=side,
                        h_size_cm=h_size,
                        positions=positions,
                        orientations=orientations,
                        radii=radii,
                    )
                )
            )
            ch.skeletons += 1

        def send(frame: Frame, e: PlainEstimate, t_est: int) -> int:
            seq = ch.seq
            raw = list(frame.raw)  # glove units, shared by the pose and raw messages
            pose_put(
                pack(
                    pose(  # positional (a call with 13 keywords costs more): wire.pose's order
                        gid,  # glove
                        seq,
                        frame.t_wall_ns,  # t_ns
                        frame.t_read_ns,  # t_mono_ns
                        t_est,  # t_est_ns
                        monotonic_ns(),  # t_pub_ns
                        e.angles,
                        patterns,
                        e.ratios,
                        e.confidence,
                        raw,
                        ch.cal,
                        frame.device_seq,
                    )
                )
            )
            t_put = monotonic_ns()
            ch.seq = seq + 1
            if self._publish_raw and ch.raw_wanted:
                raw_put(
                    pack(
                        raw_message(
                            glove=gid,
                            seq=seq,
                            t_ns=frame.t_wall_ns,
                            t_mono_ns=frame.t_read_ns,
                            raw=raw,
                            device_seq=frame.device_seq,
                            extras=frame.extras,
                        )
                    )
                )
            if ch.skeleton_wanted:
                put_skeleton(frame, e, seq)
            return t_put

        return send

    def _refused(self, ch: GloveChannel, err: ValueError) -> None:
        """A frame the estimator refused: counted as corrupt, logged now and then."""
        self._rejected += 1
        n = self._rejected
        if n in (1, 10, 100) or n % 10000 == 0:
            log.warning("%s: frame not estimated (%d so far): %s", ch.glove, n, err)

    def _reload_profile(
        self, ch: GloveChannel, info: GloveInfo, model: Model, est: Estimator
    ) -> Estimator:
        """After a reload changed the user: that user's profile, or the ritual (if auto)."""
        profile, problem = self.profiles().load(ch.user, ch.glove)
        if profile is not None:
            ch.profile_changed(profile, f"using the profile of user {ch.user}")
            return self.estimators.get(model, profile.calibration)
        if self.cfg["calibration"]["auto"]:
            self._start_ritual(ch, info, user=ch.user, problem=problem)
        else:
            ch.profile_changed(None, f"no profile for user {ch.user}: default hand size")
        return self.estimators.get(model, None)

    def _idle_until_lost(self, glove: Glove) -> None:
        while not self._stopping():
            try:
                glove.read(READ_TIMEOUT_S)
            except GloveError:
                return

    def _lost(self, ch: GloveChannel, reason: str) -> None:
        if self._stopping():
            ch.lost("gloved is stopping")
            return
        self.error = f"{self.port}: {reason}"
        log.warning("%s: %s; reconnecting", ch.glove, self.error)
        ch.lost(f"glove {reason}; reconnecting", error=self.error)

    # ---------------------------------------------------------------------------- latency
    def _new_window(self) -> LatencyMonitor:
        lat = self.cfg["latency"]
        self._publish_raw = self.cfg["publish"]["raw"]
        return LatencyMonitor(lat["window_s"], int(lat["p99_warn_ms"] * 1e6))

    def _end_window(
        self,
        ch: GloveChannel,
        glove: Glove,
        monitor: LatencyMonitor,
        now: int,
        nominal: float | None,
    ) -> None:
        """Once a window: the latency report, its warning, and a reload's new settings."""
        report = monitor.report(now, nominal)
        counters = {str(k): int(v) for k, v in glove.counters.items()}
        ch.publish_latency(
            report, counters, corrupt_count(counters) + self._rejected, dropped_count(counters)
        )
        warning = report["warning"]
        had = bool(ch.warnings)
        if warning and not had and now - self._warned_ns > WARN_EVERY_NS:
            self._warned_ns = now
            log.warning(
                "%s: %s (logged at most once a minute; status carries every window)",
                ch.glove,
                warning,
            )
        if bool(warning) != had:
            ch.set_warnings([warning] if warning else [])
        live = self.cfg  # a reload (SIGHUP) takes effect here, once a window
        self._publish_raw = live["publish"]["raw"]
        monitor.window_ns = int(live["latency"]["window_s"] * 1e9)
        monitor.p99_bound_ns = int(live["latency"]["p99_warn_ms"] * 1e6)

    # ---------------------------------------------------------------------------- ritual
    def _start_ritual(
        self,
        ch: GloveChannel,
        info: GloveInfo,
        *,
        user: str,
        hold_s: float | None = None,
        problem: str | None = None,
        fallback: Profile | None = None,
    ) -> None:
        """Start the ritual for ``user``; ``fallback``: the profile to stream with if it fails."""
        c = self.cfg["calibration"]
        settings = RitualSettings(
            countdown_s=c["countdown_s"],
            hold_s=hold_s or c["hold_s"],
            still_bound=c["still_bound"],
            min_travel=c["min_travel"],
            attempts=c["attempts"],
        )
        scale = self._to_model.scale  # the ritual sees values in the model's units
        ritual = Ritual(settings, info.raw_min * scale, info.raw_max * scale, time.monotonic_ns())
        self._ritual.start(ritual, user)
        log.info("%s: calibration ritual for user %s", ch.glove, user)
        ch.calibrating(ritual.view, problem, fallback)

    def _ritual_step(
        self,
        ch: GloveChannel,
        info: GloveInfo,
        model: Model,
        est: Estimator,
        fed: tuple[int, tuple[float, ...]] | None,
        now: int,
    ) -> Estimator:
        """Feed the ritual this turn's frame (``fed`` None: none was estimated); publish its
        prompt or countdown, or finish it. Returns the estimator to use from now on."""
        run = self._ritual
        if ch.take_cancel():  # cancelled on request: nothing is saved
            run.cancel()
            log.info("%s: calibration ritual for user %s cancelled", ch.glove, run.user)
            ch.cancelled(
                f"calibration for user {run.user} cancelled; streaming with the "
                + ("previous profile" if ch.profile else "default hand size")
            )
            return est
        changed = run.feed(fed)
        if run.finished:
            est, again = self._finish_ritual(ch, info, model, est)
            if not again:
                run.cancel()
            return est
        if run.status_due(now, changed):
            ch.ritual_progress(run.view)
        return est

    def _finish_ritual(
        self, ch: GloveChannel, info: GloveInfo, model: Model, est: Estimator
    ) -> tuple[Estimator, bool]:
        """The one place that uses the ritual's results: on success the calibration is saved
        and used from now on; poses the calibration refuses are another try (True: the ritual
        runs on); otherwise the glove streams on with the fallback."""
        ritual, user = self._ritual.ritual, self._ritual.user
        assert ritual is not None
        if ritual.done:
            try:
                cal = hand.calibrate(model, ritual.readings)
            except hand.CalibrationError as err:
                ritual.reject(str(err), time.monotonic_ns())
                if not ritual.failed:
                    log.info("%s: ritual try refused: %s", ch.glove, err)
                    ch.ritual_progress(ritual.view)
                    return est, True
                return self._finish_ritual(ch, info, model, est)
            try:
                profile = Profile(user, ch.glove, info.glove_type, time.time_ns(), cal)
                new_est = self.estimators.get(model, cal)
                path, unsaved = self._save_profile(profile)
            except ValueError as err:
                error = f"calibration could not be used: {err}"
                log.error("%s: %s", ch.glove, error)
            else:
                h = cal.get("h_size_cm")
                size = f"hand size {h:.1f} cm" if h is not None else "offset only"
                notes = "".join(f"; note: {n}" for n in cal.get("notes") or ())
                where = f"saved to {path}" if unsaved is None else "in use until gloved stops"
                ch.calibrated(
                    dataclasses.replace(profile, path=path),
                    f"calibration done ({size}), {where}{notes}",
                    error=unsaved,
                )
                return new_est, False
        else:
            error = ritual.failed or "calibration failed"
            log.warning("%s: %s", ch.glove, error)
        ch.not_calibrated(
            ritual.view,
            error,
            "calibration not completed; streaming with the "
            + ("previous profile" if ch.profile else "default hand size"),
        )
        return est, False

    def _save_profile(self, profile: Profile) -> tuple[Any, str | None]:
        """(path, None) once saved; (None, why) when it could not be written (a full disk, a
        read-only folder): the calibration is then used for this session all the same."""
        try:
            return self.profiles().save(profile), None
        except OSError as err:
            error = f"calibration could not be saved ({err}); it is used until gloved stops"
            log.error("%s: %s", profile.glove, error)
            return None, error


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
