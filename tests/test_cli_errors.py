"""Every command of the README's command table, given bad arguments, as a user runs it: one
line on stderr naming the problem and the fix, exit code 2 for bad input or usage and 1 for a
failure at run time, never a traceback."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import pytest

from gloved.modelling import generator as g
from gloved.modelling.recording import write_recording
from gloved.testing import free_port

ROOT = pathlib.Path(__file__).resolve().parents[1]
GLOVECTL = [sys.executable, "-m", "gloved.cli"]
GLOVED = [sys.executable, "-m", "gloved.daemon.main"]
CLOSED = f"tcp/127.0.0.1:{free_port()}"  # nothing listens there

#: (id, argv, expected exit code); {rec} is a small 5DT recording, {tmp} a fresh folder
CASES = [
    ("gloved-config-missing", [*GLOVED, "--config", "/nonexistent.toml"], 2),
    ("gloved-listen-port", [*GLOVED, "--listen", "tcp/127.0.0.1:99999"], 2),
    ("gloved-port-typo", [*GLOVED, "--port", "vhnad:/dev/ttyUSB0", "--listen", CLOSED], 2),
    ("glovectl-nothing", [*GLOVECTL], 2),
    ("glovectl-unknown", [*GLOVECTL, "bogus"], 2),
    ("status-connect", [*GLOVECTL, "status", "--connect", "bogus"], 2),
    ("status-config-missing", [*GLOVECTL, "status", "--config", "/nonexistent.toml"], 2),
    ("status-config-bad", [*GLOVECTL, "status", "--config", "{tmp}/bad.toml"], 2),
    ("status-timeout", [*GLOVECTL, "status", "--timeout", "-1"], 2),
    ("status-no-daemon", [*GLOVECTL, "status", "--connect", CLOSED, "--timeout", "0.5"], 1),
    ("watch-seconds", [*GLOVECTL, "watch", "--seconds", "-1"], 2),
    ("calibrate-hold", [*GLOVECTL, "calibrate", "--hold", "-3"], 2),
    ("calibrate-max-seconds", [*GLOVECTL, "calibrate", "--max-seconds", "0"], 2),
    ("record-folder", [*GLOVECTL, "record", "/nonexistent/take.csv"], 2),
    ("record-seconds", [*GLOVECTL, "record", "{tmp}/take.csv", "--seconds", "x"], 2),
    ("replay-rate", [*GLOVECTL, "replay", "--rate", "-5", "{rec}"], 2),
    ("replay-missing", [*GLOVECTL, "replay", "/nonexistent.csv"], 2),
    ("fake-protocol", [*GLOVECTL, "fake", "--protocol", "nope"], 2),
    ("fake-rate", [*GLOVECTL, "fake", "--protocol", "dg5-vhand", "--rate", "-1"], 2),
    ("fake-motion", [*GLOVECTL, "fake", "--protocol", "dg5-vhand", "--motion", "/no.csv"], 2),
    ("fit-glove", [*GLOVECTL, "fit", "--glove", "nope", "-o", "{tmp}/m.npz", "{rec}"], 2),
    ("fit-missing", [*GLOVECTL, "fit", "--glove", "dg5-vhand", "-o", "{tmp}/m.npz", "/no.csv"], 2),
    ("evaluate-missing", [*GLOVECTL, "evaluate", "--model", "/nonexistent.npz", "{rec}"], 2),
    (
        "evaluate-other-glove",
        [*GLOVECTL, "evaluate", "--model", "5dt-ultra", "--glove", "dg5-vhand", "{rec}"],
        2,
    ),
    ("evaluate-range", [*GLOVECTL, "evaluate", "--model", "dg5-vhand", "{rec}"], 2),
    ("soak-duration", [*GLOVECTL, "soak", "--duration", "bogus"], 2),
    ("soak-gloves", [*GLOVECTL, "soak", "--gloves", "0"], 2),
    ("soak-faults", [*GLOVECTL, "soak", "--faults", "bogus"], 2),
    ("view-port", [*GLOVECTL, "view", "--port", "99999"], 2),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    d = tmp_path_factory.mktemp("cli-errors")
    rec = d / "5dt.csv"
    write_recording(rec, g.generate("5dt-ultra", ["Standard"], g.TEST_PEOPLE[:1], n_reps=1))
    (d / "bad.toml").write_text("x = [\n")
    return {"rec": str(rec), "tmp": str(d)}


def run_case(argv: list[str], files: dict[str, str]) -> subprocess.CompletedProcess[str]:
    """``argv`` (its {rec} and {tmp} filled in) run as a user runs it."""
    return subprocess.run(
        [a.format(**files) for a in argv],
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )


@pytest.fixture(scope="module")
def runs(
    selected_params: Callable[[str], list[Any]], files: dict[str, str]
) -> Iterator[dict[str, Future[subprocess.CompletedProcess[str]]]]:
    """Every selected case's command, started up front and run a few at a time: each is a
    process of its own that depends on no other, and most of its time is Python's start-up, so
    running them side by side keeps the module's wall time down; each test checks its own."""
    argv = {c[0]: c[1] for c in CASES}
    selected = selected_params("case")
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 1)) as pool:
        yield {case: pool.submit(run_case, argv[case], files) for case in selected}


@pytest.mark.parametrize(("case", "code"), [(c[0], c[2]) for c in CASES], ids=[c[0] for c in CASES])
def test_bad_arguments_give_one_line_and_the_exit_code(
    case: str, code: int, runs: dict[str, Future[subprocess.CompletedProcess[str]]]
) -> None:
    run = runs[case].result()
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert "Traceback" not in run.stderr, run.stderr
    assert len(lines) == 1, run.stderr
    assert run.returncode == code, run.stderr


def test_gloved_usage_error_has_no_traceback() -> None:
    """gloved's own usage errors (argparse): exit 2, no traceback; one line once its parser
    does as glovectl's does."""
    run = subprocess.run(
        [*GLOVED, "--bogus"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "unrecognized arguments: --bogus" in run.stderr.strip().splitlines()[-1]
