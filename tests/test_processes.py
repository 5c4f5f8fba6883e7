"""No process the project starts outlives the one that started it, however that one ends.

Each case starts a real parent (the demo, the soak, a script using the test helpers, a
script starting ``glovectl fake``), waits until its children are up, ends the parent with
SIGTERM, SIGHUP, SIGINT or SIGKILL, and checks that every process below it is gone within a
generous bound (the machine may be busy).
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from gloved.testing import free_port

ROOT = pathlib.Path(__file__).resolve().parents[1]
SIGNALS = [signal.SIGTERM, signal.SIGHUP, signal.SIGINT, signal.SIGKILL]
#: seconds the children have to go after their parent ended
GONE_S = 30.0


def _children() -> dict[int, list[int]]:
    """ppid -> pids of every live (not zombie) process."""
    out: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = pathlib.Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] == "Z":
            continue
        out.setdefault(int(fields[1]), []).append(int(entry))
    return out


def descendants(pid: int) -> set[int]:
    tree = _children()
    found: set[int] = set()
    todo = [pid]
    while todo:
        for child in tree.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def alive(pid: int) -> bool:
    try:
        stat = pathlib.Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def cmdline(pid: int) -> str:
    try:
        return pathlib.Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return "?"


def wait_descendants(
    proc: subprocess.Popen[bytes], want: list[str | tuple[str, ...]], timeout_s: float
) -> set[int]:
    """The descendants of ``proc`` once one runs each of ``want`` (a substring of a cmdline, or
    a tuple of alternatives)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if proc.poll() is not None:
            pytest.fail(f"the parent exited early with {proc.returncode}")
        pids = descendants(proc.pid)
        lines = [cmdline(p) for p in pids]
        alternatives = [(w,) if isinstance(w, str) else w for w in want]
        if all(any(a in line for a in alt for line in lines) for alt in alternatives):
            time.sleep(2.0)  # still running a moment later: up, not failing at start
            dead = [cmdline(p) for p in pids if not alive(p)]
            if not dead:
                return pids | descendants(proc.pid)
            pytest.fail(f"children exited at start: {dead}")
        time.sleep(0.3)
    pytest.fail(f"no descendants running {want} in {timeout_s} s: {lines}")


def assert_gone(pids: set[int], timeout_s: float = GONE_S) -> None:
    end = time.monotonic() + timeout_s
    left = pids
    while time.monotonic() < end:
        left = {p for p in pids if alive(p)}
        if not left:
            return
        time.sleep(0.2)
    names = {p: cmdline(p) for p in left}
    for p in left:  # do not leave them behind for the next test
        with contextlib.suppress(ProcessLookupError):
            os.kill(p, signal.SIGKILL)
    pytest.fail(f"still running {timeout_s} s after their parent ended: {names}")


def end_parent(proc: subprocess.Popen[bytes], sig: int, *, group: bool = False) -> None:
    """``sig`` to the parent, or to its whole process group as a terminal sends Ctrl-C or a
    hangup (``group``; the parent must lead its own group)."""
    if group:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    try:
        proc.wait(GONE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"the parent did not end on {signal.Signals(sig).name}")


def start(
    argv: list[str], env: dict[str, str] | None = None, *, own_group: bool = False
) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        argv,
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, **(env or {})},
        start_new_session=own_group,
    )


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_demo_leaves_nothing_running(sig: int) -> None:
    demo = start([sys.executable, "deploy/demo.py"], {"DEMO_SECONDS": "300"})
    try:
        # watch starts after view (which a very busy machine may not get going in time)
        pids = wait_descendants(demo, ["gloved.daemon.main", "gloved.cli watch"], 120)
        end_parent(demo, sig)
        assert_gone(pids)
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait()


@pytest.mark.skipif(
    shutil.which("make") is None or not (ROOT / ".venv" / "bin" / "python").exists(),
    reason="needs make and the checkout's .venv (make demo runs .venv/bin/python)",
)
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_make_demo_leaves_nothing_running(sig: int) -> None:
    """``make demo`` as a user runs it (its venv step skipped: -o), then ended: SIGTERM and
    SIGKILL to make alone (``kill``), SIGINT and SIGHUP to its process group, as the terminal
    sends Ctrl-C and a hangup (make itself waits for its child then)."""
    make = start(
        ["make", "-s", "-o", ".venv/.installed", "demo"], {"DEMO_SECONDS": "300"}, own_group=True
    )
    try:
        pids = wait_descendants(make, ["deploy/demo.py", "gloved.daemon.main"], 120)
        end_parent(make, sig, group=sig in (signal.SIGINT, signal.SIGHUP))
        assert_gone(pids)
    finally:
        if make.poll() is None:
            make.kill()
            make.wait()


def test_demo_ends_with_whatever_started_it() -> None:
    """make (here a shell) killed with SIGKILL: the demo and its children stop too."""
    shell = start(
        ["/bin/sh", "-c", f"{sys.executable} deploy/demo.py; exit 0"], {"DEMO_SECONDS": "300"}
    )
    try:
        pids = wait_descendants(shell, ["deploy/demo.py", "gloved.daemon.main"], 120)
        end_parent(shell, signal.SIGKILL)
        assert_gone(pids)
    finally:
        if shell.poll() is None:
            shell.kill()
            shell.wait()


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_soak_leaves_nothing_running(sig: int, tmp_path: pathlib.Path) -> None:
    soak = start(
        [sys.executable, "-m", "gloved.soak", "--duration", "10m", "--rate", "100",
         "--gloves", "1", "--protocols", "dg5-vhand", "--fault-every", "600-700",
         "--workdir", str(tmp_path / "work"), "--quiet"],
    )  # fmt: skip
    try:
        pids = wait_descendants(
            soak,
            [
                ("gloved.soak.router", "zenohd"),
                "gloved.soak.subscriber",
                "gloved.soak.fake",
                ("gloved.daemon.main", "bin/gloved "),
            ],
            120,
        )
        end_parent(soak, sig)
        assert_gone(pids)
    finally:
        if soak.poll() is None:
            soak.kill()
            soak.wait()


HELPER_PARENT = """
import pathlib, sys, time
sys.path.insert(0, "tests")
from daemon_helpers import Gloved, stand_in_model
work = pathlib.Path(sys.argv[1])
g = Gloved(["--listen", sys.argv[2], "--model-dir", str(stand_in_model(work / "models").parent),
            "--profile-dir", str(work / "profiles"), "--no-calibrate"])
time.sleep(600)
"""


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_test_helpers_daemon_dies_with_its_parent(sig: int, tmp_path: pathlib.Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    parent = start([sys.executable, "-c", HELPER_PARENT, str(tmp_path), ep])
    try:
        pids = wait_descendants(parent, ["gloved.daemon.main"], 120)
        end_parent(parent, sig)
        assert_gone(pids)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


FAKE_PARENT = textwrap.dedent("""
    import sys, time
    from gloved.testing import spawn
    spawn([sys.executable, "-m", "gloved.cli", "fake", "--protocol", "dg5-vhand"])
    time.sleep(600)
""")


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_glovectl_fake_dies_with_its_parent(sig: int) -> None:
    parent = start([sys.executable, "-c", FAKE_PARENT])
    try:
        pids = wait_descendants(parent, ["gloved.cli fake"], 60)
        end_parent(parent, sig)
        assert_gone(pids)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def test_gloved_run_in_a_terminal_stops_when_the_terminal_hangs_up(tmp_path) -> None:
    """gloved started by hand: SIGHUP reloads while its terminal is there (kill -HUP), and
    stops it once the terminal hung up, instead of leaving it running with no one to see it."""
    import fcntl
    import pty
    import termios
    import threading

    from gloved.testing import stand_in_model

    master, slave = pty.openpty()
    argv = [sys.executable, "-m", "gloved.daemon.main", "--listen",
            f"tcp/127.0.0.1:{free_port()}", "--model-dir", str(stand_in_model(tmp_path).parent),
            "--profile-dir", str(tmp_path / "profiles"), "--no-calibrate",
            "--log-level", "info"]  # fmt: skip
    out = bytearray()

    stop = threading.Event()

    def drain() -> None:  # (select, so that closing the master below really closes it)
        import select

        while not stop.is_set():
            if not select.select([master], [], [], 0.1)[0]:
                continue
            try:
                chunk = os.read(master, 4096)
            except OSError:
                return
            if not chunk:
                return
            out.extend(chunk)

    proc = subprocess.Popen(
        argv, cwd=ROOT, stdin=slave, stdout=slave, stderr=slave, start_new_session=True,
        preexec_fn=lambda: fcntl.ioctl(0, termios.TIOCSCTTY, 0),
    )  # fmt: skip
    os.close(slave)
    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        end = time.monotonic() + 120
        while b"gloved" not in out and time.monotonic() < end and proc.poll() is None:
            time.sleep(0.2)
        time.sleep(2.0)  # past start-up, signal handlers in place
        proc.send_signal(signal.SIGHUP)
        time.sleep(3.0)
        assert proc.poll() is None, out.decode(errors="replace")[-2000:]
        assert b"reloading" in out
        stop.set()
        reader.join(5)
        os.close(master)  # the terminal goes away: the kernel sends SIGHUP
        master = -1
        try:
            proc.wait(GONE_S)
        except subprocess.TimeoutExpired:
            pytest.fail("gloved still runs after its terminal hung up: " + out.decode()[-1500:])
    finally:
        if master >= 0:
            os.close(master)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
