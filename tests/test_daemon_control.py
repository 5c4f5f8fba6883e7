"""The control plane against real daemons: no get changes anything, replies keep every glove and
daemon apart, and the ritual's request rules (start, refuse, cancel, rate limit, which user).

Two gloved processes with two fake gloves each, a client session connected to both, real Zenoh
on loopback.
"""

from __future__ import annotations

import contextlib
import json
import pathlib
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import msgpack
import zenoh
from daemon_helpers import (
    ROOT,
    constant_motion,
    decode,
    free_port,
    gloved,
    make_test_model,
    stream_args,
    wait_for,
)

from gloved.daemon import wire
from gloved.daemon.channel import START_EVERY_S, StatusLimiter
from gloved.daemon.ritual import Ritual, RitualSettings
from gloved.drivers.fake import FakeGlove
from gloved.drivers.vhand import VHandFake

OPEN = [150.0, 120.0, 130.0, 125.0, 140.0]
FIST = [600.0, 800.0, 820.0, 790.0, 760.0]
CONFIG = """
[daemon]
name = "{name}"
user = "carol"
log_level = "info"
[calibration]
auto = false
countdown_s = 0.6
hold_s = 0.6
attempts = 1
[publish]
pose_congestion = "block"
"""


def gid(n: int) -> str:
    return f"dg5-vhand-{n:04d}-unknown"


def session_to(endpoints: list[str]) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps(endpoints))
    return zenoh.open(conf)


def get(
    session: zenoh.Session,
    selector: str,
    request: dict[str, Any] | None = None,
    timeout: float = 2.0,
) -> list[Any]:
    payload = None if request is None else msgpack.packb(request)
    return list(session.get(selector, payload=payload, timeout=timeout))


def glovectl(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gloved.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


# ------------------------------------------------------------------------------- in process
def test_the_first_ritual_view_is_sane_and_progress_stays_in_0_1() -> None:
    s = RitualSettings(countdown_s=3.0, hold_s=2.0, attempts=3)
    t0 = 10**12
    r = Ritual(s, 0.0, 1000.0, t0)
    v = r.view
    assert v.progress == 0.0 and v.remaining_s == 3.0 and v.attempt == 1
    # frames read just before the ritual started, and long after: still in range
    for t in (t0 - 10**9, t0, t0 + 10**8, t0 + 4 * 10**9, t0 + 60 * 10**9):
        r.feed(t, (100.0,) * 5)
        v = r.view
        assert 0.0 <= v.progress <= 1.0 and 0.0 <= v.remaining_s <= 3.0, v


def test_status_limiter_puts_at_most_5_in_any_second_and_always_the_last() -> None:
    puts: list[float] = []
    lim = StatusLimiter(lambda: puts.append(time.monotonic()), max_puts=5, window_s=1.0)
    try:
        t0 = time.monotonic()
        n = 0
        while time.monotonic() - t0 < 1.5:  # a flood: ~1000 publishes in 1.5 s (fewer when busy)
            lim.publish()
            n += 1
            time.sleep(0.0015)
        time.sleep(1.2)  # the coalesced last one arrives within a window
        assert n > 100
        assert lim.coalesced >= n - len(puts)  # every publish not put was coalesced
        assert len(puts) <= 5 * 3
        for i in range(len(puts) - 5):
            assert puts[i + 5] - puts[i] >= 0.999, puts
        assert puts[-1] > t0 + 1.4  # the latest status was put after the flood
    finally:
        lim.close()


# ------------------------------------------------------------------------------- two daemons
class Statuses:
    """Every status of every glove, and a hand that follows the prompts of one fake."""

    def __init__(self) -> None:
        self.items: list[tuple[float, dict[str, Any]]] = []
        self.lock = threading.Lock()
        self.fakes: dict[str, FakeGlove] = {}
        self.follow: set[str] = set()

    def __call__(self, sample: Any) -> None:
        st = decode(sample)
        with self.lock:
            self.items.append((time.monotonic(), st))
        ritual = st.get("ritual") or {}
        fake = self.fakes.get(st["glove"])
        if fake is not None and st["glove"] in self.follow and ritual.get("step"):
            fake.motion = constant_motion(FIST if ritual["step"] == "closed" else OPEN)

    def of(self, glove: str, since: float = 0.0) -> list[dict[str, Any]]:
        with self.lock:
            return [st for t, st in self.items if st["glove"] == glove and t >= since]

    def last(self, glove: str) -> dict[str, Any]:
        items = self.of(glove)
        return items[-1] if items else {}


@contextlib.contextmanager
def two_daemons(
    tmp_path: pathlib.Path,
) -> Iterator[tuple[list[str], list[Any], Statuses, zenoh.Session, pathlib.Path]]:
    models = tmp_path / "models"
    make_test_model(models)
    profiles = tmp_path / "profiles"
    fakes = {
        gid(n): FakeGlove(VHandFake(glove_id=n), motion=constant_motion(OPEN), rate_hz=100)
        for n in (1, 2, 3, 4)
    }
    statuses = Statuses()
    statuses.fakes = fakes
    eps = [f"tcp/127.0.0.1:{free_port()}" for _ in range(2)]
    session = None
    sub = None
    with contextlib.ExitStack() as stack:
        try:
            for f in fakes.values():
                f.start()
            daemons = []
            for i, name in enumerate(("studio-a", "studio-b")):
                config = tmp_path / f"{name}.toml"
                config.write_text(CONFIG.format(name=name))
                ports = [f"--port=vhand:{fakes[gid(n)].path}" for n in (2 * i + 1, 2 * i + 2)]
                args = [
                    "--config",
                    str(config),
                    *ports,
                    "--listen",
                    eps[i],
                    "--model-dir",
                    str(models),
                    "--profile-dir",
                    str(profiles),
                ]
                daemons.append(stack.enter_context(gloved(args)))
            session = session_to(eps)
            sub = session.declare_subscriber("gloved/*/status", statuses)

            def all_streaming() -> bool:
                states = {}
                for r in get(session, "gloved/*/status", timeout=1):
                    if r.ok is not None:
                        states[str(r.ok.key_expr)] = decode(r.ok)["state"]
                return len(states) == 4 and set(states.values()) == {"STREAMING"}

            assert wait_for(all_streaming, 30, 0.3), [d.log for d in daemons]
            yield eps, daemons, statuses, session, profiles
        finally:
            if sub is not None:
                sub.undeclare()
            if session is not None:
                session.close()
            for f in fakes.values():
                f.close()


def test_gets_never_start_anything_and_every_glove_and_daemon_replies(
    tmp_path: pathlib.Path,
) -> None:
    with two_daemons(tmp_path) as (eps, daemons, statuses, session, profiles):
        # every glove on its own key: 2 daemons x 2 gloves = 4 replies, 2 daemon replies
        replies = [r for r in get(session, "gloved/*/status") if r.ok is not None]
        assert sorted(str(r.ok.key_expr) for r in replies) == [
            wire.key(gid(n), "status") for n in (1, 2, 3, 4)
        ]
        daemon_replies = [r for r in get(session, wire.DAEMON_STATUS_ALL) if r.ok is not None]
        assert sorted(str(r.ok.key_expr) for r in daemon_replies) == [
            "gloved/@daemon/studio-a/status",
            "gloved/@daemon/studio-b/status",
        ]
        out = glovectl("status", "--connect", eps[0], "--connect", eps[1])
        assert out.returncode == 0, out.stderr
        assert "on studio-a" in out.stdout and "on studio-b" in out.stdout
        for n in (1, 2, 3, 4):
            assert gid(n) in out.stdout

        # wildcards, with and without a valid start payload: nothing starts anywhere
        t0 = time.monotonic()
        start = {"action": "start"}
        for selector in ("gloved/**", "gloved/*/*", "gloved/*/calibrate", "gloved/**/@calibrate"):
            for request in (None, start):
                for r in get(session, selector, request, timeout=1):
                    assert r.ok is None or "@calibrate" not in str(r.ok.key_expr), selector
        # a wildcard that names the verbatim chunk reaches every glove, which refuses it
        errs = get(session, "gloved/*/@calibrate", start)
        assert len(errs) == 4 and all(r.err is not None for r in errs)
        assert "exact key" in msgpack.unpackb(errs[0].err.payload.to_bytes())["error"]
        # the exact key without an action (a plain get) is refused too
        r = get(session, wire.key(gid(1), wire.CALIBRATE))
        assert len(r) == 1 and r[0].err is not None
        time.sleep(1.0)
        for n in (1, 2, 3, 4):
            assert all(
                st["state"] == "STREAMING" and st["ritual"] is None
                for st in statuses.of(gid(n), t0)
            ), statuses.of(gid(n), t0)
            assert statuses.last(gid(n)).get("state", "STREAMING") == "STREAMING"
        assert not profiles.exists() or not any(profiles.rglob("*.json"))
        for d in daemons:
            assert "calibration ritual" not in d.log, d.log


def test_ritual_requests_follow_the_written_rules(tmp_path: pathlib.Path) -> None:
    with two_daemons(tmp_path) as (eps, _daemons, statuses, session, profiles):
        g = gid(1)
        key = wire.key(g, wire.CALIBRATE)

        def ask(request: dict[str, Any]) -> dict[str, Any]:
            replies = get(session, key, request)
            assert len(replies) == 1 and replies[0].ok is not None, replies
            assert str(replies[0].ok.key_expr) == key
            return decode(replies[0].ok)

        # 1. start with no user: the daemon's configured user, named in the reply
        t0 = time.monotonic()
        reply = ask({"action": "start", "extra": "ignored"})
        assert reply["accepted"] and reply["user"] == "carol", reply
        assert wait_for(lambda: any(st.get("ritual") for st in statuses.of(g, t0)), 5)
        first = next(st for st in statuses.of(g, t0) if st.get("ritual"))["ritual"]
        assert 0.0 <= first["progress"] <= 0.05 and 0.0 < first["remaining_s"] <= 0.6 + 1e-6, first
        assert first["attempt"] == 1
        # 2. a second start while it runs is refused, naming whose ritual runs
        reply = ask({"action": "start", "user": "bob"})
        assert not reply["accepted"] and "carol" in reply["message"] and reply["user"] is None
        # 3. cancel: streaming again, no ritual, nothing saved
        reply = ask({"action": "cancel"})
        assert reply["accepted"] and reply["user"] == "carol", reply
        assert wait_for(lambda: statuses.last(g).get("state") == "STREAMING", 5)
        last = statuses.last(g)
        assert last["ritual"] is None and "cancelled" in last["message"] and last["user"] == "carol"
        assert not ask({"action": "cancel"})["accepted"]  # nothing left to cancel
        # 4. rate limit: a start within START_EVERY_S of the last one is refused
        reply = ask({"action": "start"})
        assert not reply["accepted"] and "too many" in reply["message"], reply
        # 5. a flood of starts (after the limit's interval): one ritual, status stays <= 5 Hz
        time.sleep(START_EVERY_S)
        t_flood = time.monotonic()
        accepted = 0
        # shorter than the rate limit: the flood's ritual may fail (the hand never moves) before
        # the flood ends, and a start after START_EVERY_S would then be rightly accepted
        while time.monotonic() - t_flood < START_EVERY_S - 0.5:
            accepted += sum(
                decode(r.ok)["accepted"]
                for r in get(session, key, {"action": "start", "user": "mallory"})
                if r.ok is not None
            )
        assert accepted == 1
        time.sleep(0.3)
        times = [t for t, st in statuses.items if st["glove"] == g and t >= t_flood]
        assert times, "the flood's ritual published no status"
        for i in range(len(times) - 5):  # received times: allow 10 % for the network
            assert times[i + 5] - times[i] >= 0.9, times
        ask({"action": "cancel"})
        assert wait_for(lambda: statuses.last(g).get("state") == "STREAMING", 5)
        assert not (profiles / "mallory").exists() and statuses.last(g)["user"] == "carol"
        # 6. a failed ritual (the hand never moves, attempts = 1): STREAMING, ritual nil, error
        time.sleep(START_EVERY_S)
        t_fail = time.monotonic()
        assert ask({"action": "start", "user": "bob"})["user"] == "bob"
        assert wait_for(
            lambda: (
                any(
                    st["state"] == "STREAMING"
                    for st in statuses.of(g, t_fail)
                    if not st.get("ritual")
                )
                and statuses.last(g).get("error")
            ),
            15,
        ), statuses.of(g, t_fail)[-3:]
        last = statuses.last(g)
        assert last["ritual"] is None and "did not move" in last["error"]
        assert last["user"] == "carol" and not (profiles / "bob").exists()
        for st in statuses.of(g, t_fail):
            if st.get("ritual"):
                assert 1 <= st["ritual"]["attempt"] <= 1 and 0 <= st["ritual"]["progress"] <= 1
        # 7. glovectl calibrate stopped by --max-seconds cancels the daemon's ritual
        time.sleep(START_EVERY_S)
        t_cli = time.monotonic()
        out = glovectl(
            "calibrate", gid(3), "--connect", eps[1], "--user", "dave", "--max-seconds", "1.0"
        )
        assert out.returncode == 1 and "cancelled" in out.stderr, (out.stdout, out.stderr)
        assert wait_for(
            lambda: (
                statuses.last(gid(3)).get("state") == "STREAMING"
                and statuses.last(gid(3)).get("ritual") is None
            ),
            5,
        )
        assert any(st.get("ritual") for st in statuses.of(gid(3), t_cli))
        time.sleep(1.0)
        assert not (profiles / "dave").exists()
        assert statuses.last(gid(3))["user"] == "carol"
        # 8. a ritual that completes switches the glove's user, and only that glove's
        time.sleep(START_EVERY_S)
        statuses.follow.add(g)
        assert ask({"action": "start", "user": "erin"})["accepted"]
        assert wait_for(lambda: statuses.last(g).get("cal") == "user", 20), statuses.of(g)[-3:]
        assert statuses.last(g)["user"] == "erin" and (profiles / "erin" / f"{g}.json").exists()
        other = get(session, wire.key(gid(2), "status"))
        assert decode(other[0].ok)["user"] == "carol"


def test_subscriber_recovers_after_a_daemon_restart(tmp_path: pathlib.Path) -> None:
    """A subscriber connected to the daemon's endpoint gets poses again soon after the daemon
    restarts on the same endpoint (figure printed; docs/daemon.md "Restart")."""
    models = tmp_path / "models"
    make_test_model(models)
    fake = FakeGlove(VHandFake(glove_id=5), motion=constant_motion(OPEN), rate_hz=100)
    ep = f"tcp/127.0.0.1:{free_port()}"
    poses: list[float] = []
    session = None
    sub = None
    try:
        fake.start()
        args = stream_args(
            ep=ep, models=models, profiles=tmp_path / "p", ports=[f"vhand:{fake.path}"]
        )
        session = session_to([ep])
        sub = session.declare_subscriber("gloved/*/pose", lambda s: poses.append(time.monotonic()))
        with gloved(args) as daemon:
            assert wait_for(lambda: len(poses) > 20, 20), daemon.log
            daemon.terminate()
        t_down = time.monotonic()
        gaps = []
        with gloved(args) as daemon:
            t_up = time.monotonic()
            assert wait_for(lambda: poses and poses[-1] > t_up, 20), daemon.log
            first = next(t for t in poses if t > t_up)
            gaps.append((first - t_down, first - t_up))
            # a subscriber that takes 50 ms per pose on this 100 Hz glove, taking only the
            # newest (docs/wire-contract.md, "A subscriber that falls behind"): fresh data,
            # and the poses it skipped are gaps in seq
            ring = session.declare_subscriber(wire.POSE_ALL, zenoh.handlers.RingChannel(1))
            lags, seqs = [], []
            end = time.monotonic() + 4.0
            while time.monotonic() < end:
                pose = decode(ring.recv())
                lags.append((time.monotonic_ns() - pose["t_mono_ns"]) / 1e9)
                seqs.append(pose["seq"])
                time.sleep(0.05)
            ring.undeclare()
        print(
            f"slow subscriber: {len(seqs)} poses, last lag {lags[-1] * 1e3:.1f} ms, "
            f"max lag {max(lags[5:]) * 1e3:.1f} ms"
        )
        assert max(lags[5:]) < 0.5 and seqs[-1] - seqs[0] > 2 * len(seqs)
        print(
            f"restart: first pose {gaps[0][0]:.2f} s after the old daemon stopped, "
            f"{gaps[0][1]:.2f} s after the new one was started"
        )
        assert gaps[0][1] < 10.0
    finally:
        if sub is not None:
            sub.undeclare()
        if session is not None:
            session.close()
        fake.close()


def test_a_calibration_that_cannot_be_saved_is_used_for_the_session(tmp_path: pathlib.Path) -> None:
    """The profile folder cannot be written (here: it would be inside a regular file, as on a
    full or read-only disk): the finished calibration is used all the same, and said so."""
    models = tmp_path / "models"
    make_test_model(models)
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    config = tmp_path / "gloved.toml"
    config.write_text("[calibration]\ncountdown_s = 0.4\nhold_s = 0.5\n")
    g = gid(6)
    fake = FakeGlove(VHandFake(glove_id=6), motion=constant_motion(OPEN), rate_hz=100)
    ep = f"tcp/127.0.0.1:{free_port()}"
    statuses = Statuses()
    statuses.fakes = {g: fake}
    statuses.follow = {g}
    session = None
    sub = None
    try:
        fake.start()
        session = session_to([ep])
        sub = session.declare_subscriber(wire.key(g, "status"), statuses)
        args = [
            "--config",
            str(config),
            "--port",
            f"vhand:{fake.path}",
            "--listen",
            ep,
            "--model-dir",
            str(models),
            "--profile-dir",
            str(blocker / "profiles"),
        ]
        with gloved(args) as daemon:
            assert wait_for(lambda: statuses.last(g).get("cal") == "user", 20), daemon.log
            last = statuses.last(g)
            assert last["state"] == "STREAMING" and last["profile"] is None
            assert "could not be saved" in last["error"] and last["h_size_cm"] is not None
            assert "in use until gloved stops" in last["message"]
    finally:
        if sub is not None:
            sub.undeclare()
        if session is not None:
            session.close()
        fake.close()
