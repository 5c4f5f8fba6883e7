"""Run every benchmark of the project and write one table (``make bench``).

Each ``bench/bench_*.py`` is a script that prints, among anything else, Markdown table rows of
the form ``| benchmark | figure | target |``. This runner collects those rows into
``bench/RESULTS.md`` with the machine, the date and the machine's 1-minute load average
before and after each script (rows that time something also carry the load during it), and
prints the table.

Exit codes: a script exits 0 when it measured, whatever its figures; a missed target is a
figure in the table beside its target, never a failed run. A script exits non-zero only when
it could not measure (an exception, a daemon that did not start, frames lost so that the
figure would be wrong); the runner names it in the table and exits 1.
"""

from __future__ import annotations

import datetime
import os
import pathlib
import platform
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent


def machine() -> str:
    cpu = "unknown cpu"
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def main() -> int:
    rows: list[str] = []
    failed = []
    loads: list[str] = []
    for script in sorted(HERE.glob("bench_*.py")):
        print(f"== {script.name}", flush=True)
        before = os.getloadavg()[0]
        proc = subprocess.run(
            [sys.executable, str(script)], capture_output=True, text=True, check=False
        )
        sys.stdout.write(proc.stdout)
        if proc.returncode != 0:
            sys.stdout.write(proc.stderr)
            failed.append(script.name)
            rows.append(
                f"| {script.name} | could not measure (exit code {proc.returncode}) | exit 0 |"
            )
        rows += [
            ln
            for ln in proc.stdout.splitlines()
            if ln.startswith("| ") and "---" not in ln and not ln.startswith("| benchmark ")
        ]
        loads.append(f"{script.stem.removeprefix('bench_')} {before:.1f}→{os.getloadavg()[0]:.1f}")
    date = datetime.date.today().isoformat()
    table = [
        f"Measured {date} on {machine()}, with `make bench`.",
        "",
        f"1-minute load average before → after each script: {', '.join(loads)}.",
        "",
        "| benchmark | figure | target |",
        "|---|---|---|",
        *rows,
    ]
    (HERE / "RESULTS.md").write_text("\n".join(table) + "\n")
    print("\n".join(table))
    if failed:
        print(f"benchmarks that failed: {failed}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
