"""The daemon's pure parts: the ritual's checks, profiles on disk, latency statistics."""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np
import pytest

from gloved.daemon.latency import LatencyMonitor, percentile_nearest_rank, stage_summary
from gloved.daemon.profiles import Profile, ProfileStore
from gloved.daemon.ritual import Ritual, RitualSettings

S = 1_000_000_000
OPEN = (100.0, 100.0, 100.0, 100.0, 100.0)
FIST = (600.0, 700.0, 700.0, 700.0, 650.0)


def feed(
    ritual: Ritual,
    t0: int,
    seconds: float,
    raw: tuple[float, ...] | None = None,
    wobble: int | None = None,
) -> int:
    """Feed 100 Hz frames; ``wobble`` = index of a finger that shakes."""
    t = t0
    for i in range(int(seconds * 100)):
        t = t0 + i * S // 100
        value = list(raw or OPEN)
        if wobble is not None:
            value[wobble] += 80.0 * (i % 2)
        ritual.feed(t, tuple(value))
    return t


def settings(**kw: float) -> RitualSettings:
    base = {
        "countdown_s": 0.5,
        "hold_s": 1.0,
        "still_bound": 0.02,
        "min_travel": 0.1,
        "attempts": 3,
    }
    base.update(kw)
    return RitualSettings(**base)  # type: ignore[arg-type]


TABLETOP = (100.0, 300.0, 300.0, 300.0, 280.0)
HOOK = (100.0, 500.0, 520.0, 500.0, 480.0)


def test_ritual_asks_for_every_pose_and_gives_each_mean() -> None:
    r = Ritual(settings(), 0, 1000, start_ns=0)
    assert r.view.prompt.startswith("Hold your hand open and relaxed")
    assert r.view.phase == "countdown" and r.view.step == "neutral"
    t = feed(r, 0, 1.6, OPEN)
    assert r.step == "closed" and r.view.prompt.startswith("Make a fist")
    progress = r.view.progress
    assert 0.2 < progress < 0.3  # one of four poses held
    t = feed(r, t + S // 100, 1.6, FIST)
    assert r.step == "tabletop" and "knuckles" in r.view.prompt
    t = feed(r, t + S // 100, 1.6, TABLETOP)
    assert r.step == "hook" and "hook" in r.view.prompt
    feed(r, t + S // 100, 1.6, HOOK)
    assert r.done and r.failed is None
    assert r.neutral == pytest.approx(OPEN) and r.closed == pytest.approx(FIST)
    assert r.readings["tabletop"] == pytest.approx(TABLETOP)
    assert r.readings["hook"] == pytest.approx(HOOK)
    assert r.view.progress == 1.0


def test_a_refused_calibration_is_another_try_then_a_failure() -> None:
    r = Ritual(settings(attempts=2), 0, 1000, start_ns=0)
    t = 0
    for raw in (OPEN, FIST, TABLETOP, HOOK):
        t = feed(r, t, 1.6, raw) + S // 100
    assert r.done
    r.reject("the poses were reversed", t)
    assert not r.done and r.failed is None and r.step == "neutral" and r.attempt == 2
    assert r.retry == "the poses were reversed" and r.readings == {}
    r.reject("again", t)
    assert r.failed is not None and "2 tries" in r.failed and r.view.step == "failed"
    assert r.view.attempt == 2  # never "attempt 3 of 2"


def test_ritual_status_never_shows_time_before_its_start() -> None:
    r = Ritual(settings(), 0, 1000, start_ns=5 * S)
    v = r.view
    assert v.remaining_s == pytest.approx(0.5) and v.progress == 0.0


def test_ritual_names_the_finger_that_moved_during_a_hold() -> None:
    r = Ritual(settings(), 0, 1000, start_ns=0)
    feed(r, 0, 1.6, OPEN, wobble=2)
    assert r.retry is not None and "middle" in r.retry and "hold still" in r.retry
    assert r.step == "neutral" and r.attempt == 2


def test_ritual_names_the_finger_that_did_not_move_and_gives_up() -> None:
    stuck = (600.0, 700.0, 700.0, 100.0, 650.0)  # ring stays open
    r = Ritual(settings(attempts=2), 0, 1000, start_ns=0)
    t = 0
    for _ in range(2):
        t = feed(r, t, 1.6, OPEN) + S // 100
        t = feed(r, t, 1.6, stuck) + S // 100
    assert r.failed is not None and "ring" in r.failed and "thumb" not in r.failed
    assert not r.done and r.view.step == "failed"


def _profile(user: str = "ann", glove: str = "dg5-vhand-x-left") -> Profile:
    cal = {
        "h_size_cm": 18.5,
        "offset": [0.0] * 5,
        "s_total": 3.0,
        "neutral": [1.0] * 5,
        "closed": [2.0] * 5,
        "iterations": 2,
        "notes": [],
    }
    return Profile(user, glove, "dg5-vhand", 1_700_000_000_000_000_000, cal)


def test_profile_round_trip_is_atomic(tmp_path: pathlib.Path) -> None:
    store = ProfileStore(tmp_path)
    path = store.save(_profile())
    assert path == tmp_path / "ann" / "dg5-vhand-x-left.json"
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no tmp file left
    loaded, problem = store.load("ann", "dg5-vhand-x-left")
    assert problem is None and loaded is not None
    assert loaded.calibration["h_size_cm"] == 18.5 and loaded.path == path
    assert store.load("bob", "dg5-vhand-x-left") == (None, None)


def test_failed_save_keeps_the_previous_profile(tmp_path: pathlib.Path, monkeypatch) -> None:
    store = ProfileStore(tmp_path)
    path = store.save(_profile())
    before = path.read_text()

    def boom(fd: int) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", boom)
    bad = _profile()
    with pytest.raises(OSError):
        store.save(Profile(bad.user, bad.glove, bad.glove_type, 1, bad.calibration))
    assert path.read_text() == before
    assert [p.name for p in path.parent.iterdir()] == [path.name]


@pytest.mark.parametrize(
    "text",
    [
        "{not json",
        "[]",
        '{"format": "other"}',
        json.dumps(
            {
                "format": "gloved-profile",
                "version": 1,
                "user": "ann",
                "glove": "g",
                "glove_type": "dg5-vhand",
                "created_ns": 1,
                "calibration": {
                    "offset": [0] * 4,
                    "neutral": [0] * 5,
                    "closed": [0] * 5,
                    "s_total": 1.0,
                    "h_size_cm": None,
                },
            }
        ),
    ],
)
def test_corrupt_profile_is_set_aside_never_overwritten(tmp_path: pathlib.Path, text: str) -> None:
    store = ProfileStore(tmp_path)
    path = store.path("ann", "g")
    path.parent.mkdir(parents=True)
    path.write_text(text)
    profile, problem = store.load("ann", "g")
    assert profile is None and problem is not None and "moved it to" in problem
    aside = [p for p in path.parent.iterdir() if ".corrupt-" in p.name]
    assert len(aside) == 1 and aside[0].read_text() == text
    assert not path.exists()


def test_percentiles_and_latency_warning() -> None:
    values = list(range(1, 101))
    assert percentile_nearest_rank(values, 0.5) == 50
    assert percentile_nearest_rank(values, 0.99) == 99
    assert percentile_nearest_rank([], 0.5) == 0
    assert stage_summary([5, 1, 3]) == {"p50": 3, "p99": 5, "max": 5}
    mon = LatencyMonitor(window_s=1.0, p99_bound_ns=1_000_000)
    t0 = mon.window_start_ns
    for i in range(100):
        t = t0 + i * 10_000_000
        mon.record(t, t + 50_000, t + (2_000_000 if i >= 98 else 100_000))
    assert mon.due(t0 + S)
    rep = mon.report(t0 + S, 100.0)
    assert rep["frames"] == 100 and rep["rate_hz"] == pytest.approx(100.0)
    assert rep["stages"]["estimate"]["p50"] == 50_000
    assert rep["stages"]["total"]["max"] == 2_000_000
    assert rep["warning"] and "above the bound" in rep["warning"]
    assert mon.report(t0 + 2 * S, 100.0)["frames"] == 0


def test_a_reconnecting_reader_gets_its_estimator_back(tmp_path: pathlib.Path) -> None:
    """The reader's EstimatorCache: the same model and calibration give the same Estimator
    object (no rebuild at every reconnect); another calibration or model gives a new one."""
    from daemon_helpers import make_test_model

    from gloved.daemon import hand
    from gloved.daemon.reader import EstimatorCache
    from gloved.estimator import Model

    model = Model.load(make_test_model(tmp_path))
    cache = EstimatorCache()
    default = cache.get(model, None)
    assert cache.get(model, None) is default
    span = model.raw_max - model.raw_min
    cal = hand.calibrate(
        model,
        {
            "open": model.raw_min + 0.1 * span * np.ones(5),
            "fist": model.raw_min + 0.8 * span * np.ones(5),
        },
    )
    mine = cache.get(model, cal)
    assert mine is not default and mine.hand_size_cm == pytest.approx(cal["h_size_cm"])
    assert cache.get(model, json.loads(json.dumps(cal))) is mine  # same values
    assert cache.get(Model.load(make_test_model(tmp_path)), cal) is not mine


def test_zenoh_shared_memory_is_off_unless_a_zenoh_config_file_turns_it_on(
    tmp_path: pathlib.Path,
) -> None:
    """A daemon maps no peer's 16 MB shared-memory pool (docs/daemon.md, Memory); a user's
    ``[zenoh] config_file`` still decides for itself."""
    from gloved.daemon import config

    conf = config.zenoh_config(config.defaults())
    assert json.loads(conf.get_json("transport/shared_memory/enabled")) is False
    own = tmp_path / "zenoh.json5"
    own.write_text("{transport: {shared_memory: {enabled: true}}}")
    cfg = config.defaults()
    cfg.values["zenoh"]["config_file"] = str(own)
    conf = config.zenoh_config(cfg)
    assert json.loads(conf.get_json("transport/shared_memory/enabled")) is True


_MALLOC_PROBE = """
import ctypes, sys
from gloved.daemon import main
pinned = main.pin_malloc_thresholds() if sys.argv[1] == "pin" else False
libc = ctypes.CDLL(None)
libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]
def rss_kb():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
libc.free(libc.malloc(1 << 20))  # a freed 1 MiB mapping: glibc would raise its thresholds
before = rss_kb()
block = libc.malloc(512 << 10)
ctypes.memset(block, 1, 512 << 10)
libc.free(block)
print(pinned, rss_kb() - before)
"""


@pytest.mark.skipif(not pathlib.Path("/proc/self/status").exists(), reason="needs /proc")
def test_freed_buffers_go_back_to_the_system_after_a_large_query(tmp_path: pathlib.Path) -> None:
    """After the first 1 MiB block (a large query) is freed, a 512 KiB buffer the daemon frees
    no longer stays resident (daemon/main.py pin_malloc_thresholds); a threshold the user set
    in the environment is left alone."""
    import subprocess
    import sys

    def probe(mode: str, env: dict[str, str]) -> tuple[str, int]:
        out = subprocess.run(
            [sys.executable, "-c", _MALLOC_PROBE, mode],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, **env},
        ).stdout.split()
        return out[0], int(out[1])

    pinned, kept_kb = probe("pin", {})
    if pinned != "True":
        pytest.skip("not glibc: no mallopt")
    assert kept_kb < 128
    assert probe("pin", {"MALLOC_MMAP_THRESHOLD_": "65536"})[0] == "False"


def test_a_reload_keeps_the_models_whose_files_did_not_change(tmp_path: pathlib.Path) -> None:
    """After SIGHUP a reader's next connection gets the same Model object when its file did not
    change (so its estimator is not rebuilt: docs/daemon.md, Growth in the soak), and the new
    one when the file was rewritten or another model_dir names another file."""
    from daemon_helpers import make_test_model

    from gloved.daemon import hand

    path = make_test_model(tmp_path / "a")
    cache = hand.ModelCache(str(tmp_path / "a"))
    model = cache.get("dg5-vhand")
    again = cache.reloaded(str(tmp_path / "a"))
    assert again.get("dg5-vhand") is model
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # `glovectl fit` wrote it
    assert again.reloaded(str(tmp_path / "a")).get("dg5-vhand") is not model
    other = make_test_model(tmp_path / "b")
    assert cache.reloaded(str(other.parent)).get("dg5-vhand") is not model
