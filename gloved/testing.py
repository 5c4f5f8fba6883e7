"""Helpers shared by the test suite, the soak harness, the benchmarks and the demo.

- :func:`free_port`: a free TCP port on loopback, for a Zenoh endpoint ``tcp/127.0.0.1:<port>``;
- :func:`stand_in_model`: a small valid model of a glove type, fitted from the estimator's
  synthetic trials scaled into the glove's raw range, for runs that test streaming rather than
  accuracy when the shipped model (``make models``) has not been built;
- :func:`spawn`, :func:`die_with_parent` and :func:`exit_with_parent`: a child process that
  cannot outlive the process that started it, however that one ends (the kernel's parent-death
  signal);
- :func:`stop_on_signals`: SIGTERM and SIGHUP become :class:`Stopped` (a KeyboardInterrupt), so
  the ``finally`` blocks that stop the children run when the parent is told to stop;
- :func:`stop_process`, :func:`percentile` and :func:`serve_fake_vhand`: what the benchmarks
  and the demo share (end a child, a rank quantile, a fake glove as a child process).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import pathlib
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

#: prctl(2) option: the signal the kernel sends this process when its parent thread exits
PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGTERM) -> Callable[[], None] | None:
    """A ``preexec_fn`` for :class:`subprocess.Popen`: the child gets ``sig`` when the thread
    that started it ends, so it never outlives its parent, even one killed with SIGKILL.

    ``prctl(PR_SET_PDEATHSIG)`` (Linux) ties the child to the *thread* that forked it: start
    children from a thread that lives as long as they should (the main thread, as the demo, the
    soak and the test helpers do). The check of the parent's pid after the prctl closes the race
    of a parent that died before it. None where the call does not exist (not Linux)."""
    if not sys.platform.startswith("linux"):
        return None
    libc = ctypes.CDLL(None, use_errno=True)
    prctl = libc.prctl
    parent = os.getpid()

    def preexec() -> None:
        prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
        if os.getppid() != parent:  # the parent is already gone
            os.kill(os.getpid(), sig)

    return preexec


def exit_with_parent(sig: int = signal.SIGTERM) -> bool:
    """Have the kernel send this process ``sig`` when its parent ends (make, a shell, a test);
    False where that cannot be asked for (not Linux)."""
    if not sys.platform.startswith("linux"):
        return False
    parent = os.getppid()
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    if os.getppid() != parent:  # it ended before we asked
        os.kill(os.getpid(), sig)
    return True


def spawn(argv: list[str], *, death_signal: int = signal.SIGTERM, **kwargs: Any) -> Any:
    """:class:`subprocess.Popen` of ``argv`` whose process gets ``death_signal`` when this
    thread ends (:func:`die_with_parent`); ``kwargs`` as for Popen."""
    return subprocess.Popen(argv, preexec_fn=die_with_parent(death_signal), **kwargs)


class Stopped(KeyboardInterrupt):
    """Raised in the main thread by :func:`stop_on_signals` when SIGTERM or SIGHUP arrives; a
    KeyboardInterrupt, so code that stops cleanly on Ctrl-C stops cleanly on these too."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def stop_on_signals(
    signals: tuple[int, ...] = (signal.SIGTERM, signal.SIGHUP),
) -> Iterator[None]:
    """While inside: each of ``signals`` raises :class:`Stopped` in the main thread (once; the
    same signals are ignored during the cleanup that follows, so a second one cannot cut the
    ``finally`` blocks short). The previous handlers are restored on the way out."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in signals}

    def handler(signum: int, frame: object) -> None:
        for s in signals:
            signal.signal(s, signal.SIG_IGN)
        raise Stopped(signum)

    for s in signals:
        signal.signal(s, handler)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (bound, read, released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stand_in_model(model_dir: pathlib.Path, glove_type: str = "dg5-vhand") -> pathlib.Path:
    """``<model_dir>/<glove_type>.npz``, fitted unless it exists: a two-person synthetic model.

    Three synthetic patterns, two reference people (hand sizes 17 and 20 cm), six repetitions of
    30 samples each; the synthetic sensors span about 900..3300, mapped from 0..3500 onto the
    glove's raw range.
    """
    from gloved.estimator.fit import Trial, fit_model
    from gloved.estimator.joints import RAW_RANGES
    from gloved.estimator.synthetic import make_truth, synthetic_trials

    path = model_dir / f"{glove_type}.npz"
    if path.exists():
        return path
    lo, hi = RAW_RANGES[glove_type]
    truth = make_truth(n_patterns=3, seed=0)
    trials = synthetic_trials(
        truth, persons=(("a", 17.0), ("b", 20.0)), reps=6, n_samples=30, noise=5.0
    )
    scale = (hi - lo) / 3500.0
    scaled = [
        Trial(t.pattern, lo + t.sensors * scale, t.angles, t.person, t.hand_size_cm, t.t)
        for t in trials
    ]
    model = fit_model(scaled, glove_type, "two-joint", n_points=30)
    model_dir.mkdir(parents=True, exist_ok=True)
    model.save(path)
    return path


def stop_process(proc: Any, timeout_s: float = 10.0) -> None:
    """End a child: SIGTERM, then SIGKILL if it has not ended within ``timeout_s``."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def percentile(xs: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0-1) of ``xs`` by rank (no interpolation); NaN for none."""
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * len(s)))] if s else float("nan")


def serve_fake_vhand(rate_hz: float, glove_id: int, baud: int | None = 0) -> int:
    """A benchmark's child mode: one fake DG5 VHand on a pty at ``rate_hz`` (``baud`` 0: link
    unpaced); prints the pty's path, streams until SIGTERM."""
    from gloved.drivers.fake import FakeGlove
    from gloved.drivers.vhand import VHandFake

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    with FakeGlove(VHandFake(glove_id=glove_id), rate_hz=rate_hz, baud=baud) as fake:
        fake.start()
        print(fake.path, flush=True)
        stop.wait()
    return 0


def start_fake_and_daemon(
    script: str, rate_hz: float, config: pathlib.Path, profile_dir: pathlib.Path, root: pathlib.Path
) -> tuple[Any, Any]:
    """A benchmark's fake glove (``script --fake RATE``, :func:`serve_fake_vhand` as its child
    mode) and a ``gloved`` reading it with ``config`` and no ritual: (fake, daemon) processes,
    both children that end with their parent; end them with :func:`stop_process`."""
    fake = spawn([sys.executable, script, "--fake", str(rate_hz)], stdout=subprocess.PIPE,
                 text=True, cwd=root)  # fmt: skip
    assert fake.stdout is not None
    path = fake.stdout.readline().strip()
    daemon = spawn(
        [sys.executable, "-m", "gloved.daemon.main", "--config", str(config),
         "--port", f"vhand:{path}", "--no-calibrate", "--profile-dir", str(profile_dir),
         "--log-level", "warning"],
        cwd=root,
    )  # fmt: skip
    return fake, daemon
