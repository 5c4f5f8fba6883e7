"""The soak's fault schedule: which fault, when, on which glove, with what parameters (seeded).

:func:`plan` draws the whole schedule up front from ``random.Random(seed)``, so a failing soak
can be re-run fault for fault with the same ``--seed``. Faults are spaced by a uniform draw from
``every_s`` (the CLI's ``--fault-every 20-40``) after a warm-up, and none starts in the quiet
tail. The first faults (the warm-up round) go through every selected kind once, in a seeded order
(so a short run still covers each kind when it has room), with ``router_restart`` repeated
``router_warmup`` times in that round; then kinds are drawn at random. The repeats exist because
Zenoh's reconnect machinery in the daemon grows its native memory over its first few reconnects
and then stays flat (docs/soak.md, "Warm-up"); a long run judges memory growth after them.

Kinds (see :data:`gloved.soak.checker.FAULT_EFFECTS` for what each does to the glove link):

=================  ================================================================================
``garbage``        ``n`` random bytes (1-512) between two frames, from the fake's
                   ``garbage_alphabet``: letters and digits included (what a lost byte or an extra
                   digit makes of a text link)
``truncated``      1-3 truncated copies of the next frames
``bad_checksum``   1-3 copies of the next frames with a wrong checksum
``byte_loss``      1-3 copies of the next frames with 1-3 bytes lost (a UART overrun)
``digit_sub``      1-3 copies with one ASCII digit changed (a text line's value; binary: a byte)
``letter_sub``     1-3 copies with one capital letter changed (a text line's key; binary: a byte)
``impostor``       1-3 packets that pass the protocol's checks but are not the glove's (another
                   glove's, or noise that verifies); what the checker requires of each
                   corruption: :data:`gloved.soak.checker.FAULT_REQUIREMENTS`
``stall_short``    no frames for 0.2-0.6 x the daemon's stall timeout (must not disconnect)
``stall_long``     no frames for 1.5-2.5 x the stall timeout (the daemon must reconnect)
``unplug``         the pty goes away for 0.2-2 s, then a new pty (new path, same link)
``mute``           the glove stops answering commands, is unplugged and replugged, and stays mute
                   for 1-3 s more (the daemon's handshake must wait it out, then stream again)
``subscriber_kill`` the subscriber process is SIGKILLed, then restarted after 0.2-2 s
``router_restart`` the Zenoh router is SIGKILLed, then restarted after 0.5-3 s on the same port
``sighup``         SIGHUP to the daemon (config reload)
``bad_query``      malformed requests to every queryable (bad msgpack, wrong types, huge)
=================  ================================================================================
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Sequence
from typing import Any

from gloved.soak.checker import CORRUPTIONS, FAULT_KINDS

#: kinds aimed at one glove (the others act on the whole system)
GLOVE_KINDS = ("garbage", *CORRUPTIONS, "stall_short", "stall_long", "unplug", "mute")


@dataclasses.dataclass(frozen=True)
class PlannedFault:
    at_s: float  # seconds after the start of the run's streaming phase
    kind: str
    target: str | None  # a fake glove's name, or None
    params: dict[str, Any]


def parse_every(text: str) -> tuple[float, float]:
    """``"20-40"`` -> (20.0, 40.0); ``"30"`` -> (30.0, 30.0). ValueError names the fix."""
    try:
        parts = [float(p) for p in text.split("-")]
    except ValueError:
        parts = []
    if len(parts) == 1:
        parts *= 2
    if len(parts) != 2 or not 0 < parts[0] <= parts[1]:
        raise ValueError(f"--fault-every {text!r}: give seconds as A-B with 0 < A <= B, e.g. 20-40")
    return parts[0], parts[1]


def _params(kind: str, rng: random.Random, stall_timeout_s: float) -> dict[str, Any]:
    if kind == "garbage":
        return {"n": rng.randint(1, 512)}
    if kind in CORRUPTIONS:
        return {"count": rng.randint(1, 3)}
    if kind == "stall_short":
        return {"s": round(rng.uniform(0.2, 0.6) * stall_timeout_s, 3)}
    if kind == "stall_long":
        return {"s": round(rng.uniform(1.5, 2.5) * stall_timeout_s, 3)}
    if kind == "unplug":
        return {"down_s": round(rng.uniform(0.2, 2.0), 3)}
    if kind == "mute":
        return {"down_s": round(rng.uniform(0.2, 1.0), 3), "muted_s": round(rng.uniform(1, 3), 3)}
    if kind == "subscriber_kill":
        return {"down_s": round(rng.uniform(0.2, 2.0), 3)}
    if kind == "router_restart":
        return {"down_s": round(rng.uniform(0.5, 3.0), 3)}
    return {}


def plan(
    duration_s: float,
    every_s: tuple[float, float],
    gloves: Sequence[str],
    *,
    seed: int = 0,
    kinds: Sequence[str] = FAULT_KINDS,
    warmup_s: float = 5.0,
    tail_s: float = 5.0,
    stall_timeout_s: float = 2.0,
    router_warmup: int = 1,
) -> list[PlannedFault]:
    """The fault schedule of a run of ``duration_s`` seconds (see the module docstring)."""
    unknown = [k for k in kinds if k not in FAULT_KINDS]
    if unknown:
        raise ValueError(f"unknown fault kind(s) {unknown}; known: {', '.join(FAULT_KINDS)}")
    if not gloves:
        raise ValueError("need at least one glove")
    rng = random.Random(seed)
    if router_warmup < 1:
        raise ValueError(f"router_warmup must be at least 1, got {router_warmup}")
    first = list(kinds)
    if "router_restart" in first:
        first += ["router_restart"] * (router_warmup - 1)
    rng.shuffle(first)
    out: list[PlannedFault] = []
    t = warmup_s
    while True:
        t += rng.uniform(*every_s)
        if t > duration_s - tail_s:
            break
        kind = first.pop(0) if first else rng.choice(list(kinds))
        target = rng.choice(list(gloves)) if kind in GLOVE_KINDS else None
        out.append(PlannedFault(round(t, 3), kind, target, _params(kind, rng, stall_timeout_s)))
    return out
