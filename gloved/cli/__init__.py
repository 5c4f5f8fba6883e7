"""gloved.cli: ``glovectl``, the command-line client over all of gloved.

- :mod:`.glovectl`: the entry point (``glovectl``, ``python -m gloved.cli``); one parser whose
  subcommands come from the modules below, each with a ``register(subparsers)`` function;
- :mod:`.daemon`: ``status``, ``watch``, ``calibrate`` (a Zenoh client of a running gloved);
- :mod:`.recording`: ``record`` (poses to a recording CSV) and ``replay`` (a recording through
  a fake glove);
- :mod:`.fake`: ``fake`` (a fake glove on a pty, controllable at runtime);
- :mod:`.model`: ``fit``, ``evaluate`` (models from recordings, and their scores);
- :mod:`.soak`: ``soak`` (the soak harness, :mod:`gloved.soak`).

The CLI sits on top of the rooms and may import any of them. Every command answers bad input
with one line naming the problem and the fix and exit code 2, a failure at run time with one
line and exit code 1, never a traceback; the argument types below check numbers and ports
before anything starts.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def number_type(
    what: str, *, low: float = -math.inf, high: float = math.inf, low_open: bool = False
) -> Callable[[str], float]:
    """An argparse ``type``: a finite float in ``[low, high]`` (``(low, high]`` if ``low_open``).

    A bad value is a usage error (exit 2) whose message names the range, e.g.
    ``argument --rate: -5 is not a rate in Hz > 0``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        ok = math.isfinite(value) and value <= high and (value > low if low_open else value >= low)
        if not ok:
            bounds = f"> {low:g}" if low_open else f">= {low:g}" if math.isfinite(low) else ""
            if math.isfinite(high):
                bounds = (bounds + " and " if bounds else "") + f"<= {high:g}"
            raise argparse.ArgumentTypeError(f"{text!r} is not {what} {bounds}".rstrip())
        return value

    parse.__name__ = what  # argparse names the type in its message
    return parse


#: seconds to run, 0 meaning "until stopped"
SECONDS = number_type("a number of seconds", low=0.0)
#: a time limit that must pass some time
TIMEOUT = number_type("a number of seconds", low=0.0, low_open=True)
#: frames per second
RATE = number_type("a rate in Hz", low=0.0, low_open=True, high=100_000.0)


def port_number(text: str) -> int:
    """An argparse ``type``: a TCP port, 0-65535 (0: any free port)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port 0-65535 (0: any free port)")
    return value
