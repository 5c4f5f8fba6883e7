"""Suite-wide fixtures: real data location, a guard against leaked threads and ptys, and the
``system`` marker that ``make check`` leaves out."""

from __future__ import annotations

import os
import pathlib
import re
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
REAL_DATA = SHARED / "data" / "west_hogan_r2g"


@pytest.fixture
def real_data_dir() -> pathlib.Path:
    """The West & Hogan CyberGlove recordings (optional, ``../shared/data/west_hogan_r2g`` beside
    the checkout); skips the test when they are absent."""
    if not (REAL_DATA / "subject1.csv").exists():
        pytest.skip(
            f"real CyberGlove recordings not found at {REAL_DATA} (optional data beside "
            "the checkout)"
        )
    return REAL_DATA


#: what makes a test module a system test: a pty, a Zenoh session, another process, or the
#: helpers that start fake gloves and daemons
_SYSTEM = re.compile(r"\b(zenoh|pty|openpty|subprocess|FakeGlove|daemon_helpers|helpers_drivers)\b")


@pytest.fixture(scope="module")
def selected_params(request: pytest.FixtureRequest) -> Callable[[str], list[Any]]:
    """``selected_params(name)``: the values of parameter ``name`` of this module's tests that
    were selected to run, in order (for a module fixture that starts every selected case's
    command up front, so that ``-k`` or one test's id starts only what it checks)."""

    def values(name: str) -> list[Any]:
        return [
            item.callspec.params[name]
            for item in request.session.items
            if item.path == request.path
            and hasattr(item, "callspec")
            and name in item.callspec.params
        ]

    return values


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every test of a module that uses a pty, Zenoh or a subprocess ``system``."""
    system: dict[pathlib.Path, bool] = {}
    for item in items:
        path = item.path
        if path not in system:
            system[path] = bool(_SYSTEM.search(path.read_text(encoding="utf-8")))
        if system[path]:
            item.add_marker(pytest.mark.system)


def _fds() -> set[str]:
    try:
        return {os.readlink(f"/proc/self/fd/{fd}") for fd in os.listdir("/proc/self/fd")}
    except OSError:
        return set()


@pytest.fixture(autouse=True)
def no_leaks():
    """Fail a test that leaves a thread running or a pty open behind it."""
    threads_before = set(threading.enumerate())
    ptys_before = {f for f in _fds() if f.startswith("/dev/pts/") or f == "/dev/ptmx"}
    yield
    deadline = time.monotonic() + 2.0
    while True:
        leaked = [
            t
            for t in threading.enumerate()
            if t not in threads_before and t.is_alive() and not t.daemon
        ]
        ptys = {f for f in _fds() if f.startswith("/dev/pts/") or f == "/dev/ptmx"} - ptys_before
        if not leaked and not ptys:
            return
        if time.monotonic() > deadline:
            break
        time.sleep(0.02)
    msgs = []
    if leaked:
        msgs.append(f"leaked threads: {[t.name for t in leaked]}")
    if ptys:
        msgs.append(f"leaked pty fds: {sorted(ptys)}")
    pytest.fail("; ".join(msgs))
