"""``make demo``: gloved on a fake glove playing real recorded motion, watched live.

1. Motion: when the West & Hogan CyberGlove recordings are present (``../shared/data``, a folder
   beside the checkout; optional), a few of their reach-and-grasp trials are turned into DG5
   VHand sensor streams by the modelling room's bend-sensor model (``gloved.modelling.convert``)
   into a temporary file (never into the repository); else the fake glove's built-in open/close
   motion. Each grasp is played from its first movement to a second after its last (the
   recordings hold the grasp still for about 8 s; the demo plays motion, not that wait).
2. A fake DG5 VHand on a real pty plays it at 100 Hz (the real byte protocol).
3. ``gloved`` runs on that pty, listening on a free loopback port, profiles in a temp dir.
4. ``glovectl view`` serves the live 3D hand on 127.0.0.1 (a free port): its URL is printed,
   and opened in a browser when the terminal has a display to show one on.
5. ``glovectl watch`` shows the hand. On a terminal it runs until Ctrl-C (or ``DEMO_SECONDS``);
   without one (CI) it prints a line per second for ``DEMO_SECONDS`` (default 10).

Nothing it starts outlives it: each child gets the kernel's parent-death signal, the demo itself
stops when whatever started it (make, a shell) ends, and SIGTERM or SIGHUP (a closed terminal)
stop the children as Ctrl-C does.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import select
import subprocess
import sys
import tempfile
import webbrowser
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
WEST_HOGAN = ROOT.parent / "shared" / "data" / "west_hogan_r2g" / "subject1.csv"


def motion_file(tmp: pathlib.Path) -> pathlib.Path | None:
    if not WEST_HOGAN.exists():
        return None
    try:
        from gloved.modelling.convert import convert_west_hogan
        from gloved.modelling.recording import write_recording
    except ImportError as err:
        print(f"demo: modelling converter unavailable ({err}); built-in motion", file=sys.stderr)
        return None
    trials = [moving_part(t) for t in convert_west_hogan([WEST_HOGAN], "dg5-vhand")[:6]]
    out = tmp / "west-hogan-subject1-vhand.csv"
    write_recording(out, trials)
    print(
        f"demo: playing {len(trials)} real CyberGlove grasp trials of {WEST_HOGAN.name} "
        "through a DG5 VHand sensor model",
        file=sys.stderr,
    )
    return out


#: a window of this many seconds whose sensor spread exceeds MOVING_FRACTION of the trial's
#: whole spread counts as motion
MOVING_WINDOW_S = 0.25
MOVING_FRACTION = 0.1
#: stillness kept before the first and after the last movement, seconds
LEAD_S, TAIL_S = 0.3, 1.0


def moving_part(trial: Any) -> Any:
    """A copy of a recorded trial from just before its first movement to a second after its
    last one (times shifted to start where the trial started); the trial itself is unchanged."""
    import dataclasses

    import numpy as np

    t, s = trial.t, trial.sensors
    if len(t) < 3:
        return trial
    dt = float(np.median(np.diff(t)))
    win = max(1, round(MOVING_WINDOW_S / dt))
    spread = float(np.ptp(s, axis=0).max())
    if spread <= 0:
        return trial
    moving = [
        i
        for i in range(0, len(t) - win + 1)
        if float(np.ptp(s[i : i + win], axis=0).max()) > MOVING_FRACTION * spread
    ]
    if not moving:
        return trial
    a = max(0, moving[0] - round(LEAD_S / dt))
    b = min(len(t), moving[-1] + win + round(TAIL_S / dt))
    return dataclasses.replace(
        trial,
        t=t[a:b] - t[a] + t[0],
        sensors=s[a:b],
        angles=trial.angles[a:b],
    )


def start_view(ep: str, tty: bool) -> tuple[subprocess.Popen[str] | None, str | None]:
    """``glovectl view`` on a free port of 127.0.0.1: (its process, its page's URL), or
    (None, None) with the reason printed when it could not start."""
    from gloved.testing import spawn, stop_process

    view = spawn(
        [sys.executable, "-m", "gloved.cli", "view", "--connect", ep, "--port", "0"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        # on a terminal its messages would scribble over the watch screen
        stderr=subprocess.DEVNULL if tty else None,
        text=True,
    )
    assert view.stdout is not None
    ready, _, _ = select.select([view.stdout], [], [], 20.0)
    line = view.stdout.readline().strip() if ready else ""
    url = line.split()[2] if line.startswith("glovectl view: http") else None
    if url is None:
        stop_process(view, 5.0)
        print(f"demo: glovectl view did not start ({line or 'no answer in 20 s'})", file=sys.stderr)
        return None, None
    return view, url


def main() -> int:
    from gloved.testing import exit_with_parent, stop_on_signals

    exit_with_parent()  # make or the shell that started the demo ended: stop too
    try:
        with stop_on_signals():
            return run()
    except KeyboardInterrupt as stopped:  # Ctrl-C, SIGTERM, SIGHUP: the children are stopped
        print(f"demo: stopped ({stopped or 'interrupted'})", file=sys.stderr)
        return 130


def run() -> int:
    from gloved.drivers.fake import FakeGlove
    from gloved.drivers.motion import load_motion_csv
    from gloved.drivers.vhand import VHandFake
    from gloved.testing import free_port, spawn, stop_process

    tty = sys.stdout.isatty()
    seconds = float(os.environ.get("DEMO_SECONDS", "0" if tty else "10"))
    with tempfile.TemporaryDirectory(prefix="gloved-demo-") as d:
        tmp = pathlib.Path(d)
        path = motion_file(tmp)
        motion = load_motion_csv(path) if path else None
        ep = f"tcp/127.0.0.1:{free_port()}"
        with FakeGlove(VHandFake(glove_id=1, hand="right"), motion=motion, rate_hz=100) as fake:
            fake.start()
            print(f"demo: fake DG5 VHand on {fake.path}; gloved listening on {ep}", file=sys.stderr)
            daemon: subprocess.Popen[str] | None = None
            view: subprocess.Popen[str] | None = None
            watcher: subprocess.Popen[str] | None = None
            try:
                daemon = spawn(
                    [
                        sys.executable,
                        "-m",
                        "gloved.daemon.main",
                        "--port",
                        f"vhand/right:{fake.path}",
                        "--listen",
                        ep,
                        "--profile-dir",
                        str(tmp / "profiles"),
                        "--no-calibrate",
                        "--log-level",
                        "warning",
                    ],
                    cwd=ROOT,
                    text=True,
                )
                view, url = start_view(ep, tty)
                if url is not None:
                    print(f"demo: the 3D hand is at {url}", file=sys.stderr)
                    if tty and (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                        with contextlib.suppress(webbrowser.Error):
                            webbrowser.open(url)
                watch = [sys.executable, "-m", "gloved.cli", "watch", "--connect", ep]
                if seconds:
                    watch += ["--seconds", str(seconds)]
                if not tty:
                    watch.append("--plain")
                watcher = spawn(watch, cwd=ROOT, text=True)
                try:
                    rc = watcher.wait()
                except KeyboardInterrupt as err:
                    if err.__class__ is not KeyboardInterrupt:
                        raise  # SIGTERM / SIGHUP: main() says so
                    rc = 0
            finally:
                for proc in (watcher, view, daemon):
                    if proc is not None:
                        stop_process(proc, 5.0)
    return rc


if __name__ == "__main__":
    sys.exit(main())
