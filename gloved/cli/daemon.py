"""``glovectl status|watch|calibrate``: talk to a running gloved over Zenoh.

    glovectl status [--json]                       gloves, states, rates, latency
    glovectl watch [GLOVE] [--seconds N]           live view: 15 angles as bars, ratios, latency
    glovectl calibrate [GLOVE] [--user NAME]       guide through the ritual (prompts, countdown);
                                                   Ctrl-C or --max-seconds cancels it in gloved

These (and ``glovectl record``, :mod:`gloved.cli.recording`) find the daemon like gloved does:
``--connect EP`` (repeatable; default ``tcp/127.0.0.1:7447``) or ``--config FILE`` (the
daemon's config: its listen endpoints, or its ``[zenoh] config_file``). GLOVE may be omitted
when exactly one glove is streaming; a unique prefix of its id is enough. Exit codes: 0 ok, 1 no
daemon or glove answered / ritual failed, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gloved.cli import SECONDS, TIMEOUT, number_type
from gloved.daemon import config as config_mod
from gloved.daemon import wire


# ----------------------------------------------------------------------------- connection
def add_connection_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"Zenoh endpoint of gloved (default {config_mod.DEFAULT_ENDPOINT})",
    )
    p.add_argument("--config", metavar="FILE", help="gloved's config file (to find it)")
    p.add_argument("--timeout", type=TIMEOUT, default=2.0, help="query timeout, seconds")


def open_session(args: argparse.Namespace) -> Any:
    """The Zenoh session to gloved. Bad arguments exit 2 with one line naming the fix; a
    session that cannot open exits 1 with one line (no traceback)."""
    import zenoh

    try:
        cfg = config_mod.load(args.config)
        if args.connect:
            config_mod.set_value(cfg, "zenoh", "connect", list(args.connect), "--connect")
            cfg["zenoh"]["listen"] = []
            cfg.explicit.add(("zenoh", "listen"))
        conf = config_mod.zenoh_config(cfg, for_client=True)
    except config_mod.ConfigError as err:
        print(f"glovectl: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    try:
        return zenoh.open(conf)
    except zenoh.ZError as err:
        first = str(err).split("  at ", 1)[0].strip()
        print(
            f"glovectl: cannot open a Zenoh session ({first}); fix: check --connect/--config",
            file=sys.stderr,
        )
        raise SystemExit(1) from None


def payload_of(obj: Any) -> dict[str, Any]:
    return wire.unpack(obj.payload.to_bytes(), max_bytes=1 << 24)


def daemon_status(session: Any, timeout: float) -> list[dict[str, Any]]:
    """Every daemon's status snapshot (docs/wire-contract.md § Daemon status)."""
    import zenoh

    out = []
    # each daemon replies on its own key; no consolidation, so no reply is ever merged away
    for reply in session.get(
        wire.DAEMON_STATUS_ALL, timeout=timeout, consolidation=zenoh.ConsolidationMode.NONE
    ):
        if reply.ok is not None:
            try:
                out.append(payload_of(reply.ok))
            except ValueError:
                continue
    return out


def pick_glove(session: Any, wanted: str | None, timeout: float, wait_s: float = 10.0) -> str:
    """The glove id to use: ``wanted`` (or a unique prefix), else the only glove there is.

    Waits up to ``wait_s`` for a daemon with a glove to answer (gloved may be starting)."""
    deadline = time.monotonic() + wait_s
    while True:
        gloves: list[str] = []
        connected: list[str] = []
        for d in daemon_status(session, timeout):
            for gid, snap in d.get("gloves", {}).items():
                gloves.append(gid)
                if (snap.get("status") or {}).get("state") not in (None, "LOST"):
                    connected.append(gid)
        if gloves or time.monotonic() > deadline:
            break
        time.sleep(0.3)
    if wanted:
        if wanted in gloves:
            return wanted
        matches = [g for g in gloves if g.startswith(wanted)]
        if len(matches) == 1:
            return matches[0]
        raise SystemExit(
            f"glovectl: no single glove matches {wanted!r}; known: {', '.join(gloves) or 'none'}"
        )
    pool = connected or gloves
    if len(pool) == 1:
        return pool[0]
    if not pool:
        raise SystemExit(
            "glovectl: no glove known to gloved (is it running, and is a glove "
            "plugged in? try `glovectl status`)"
        )
    raise SystemExit(f"glovectl: several gloves ({', '.join(pool)}): name one")


# ----------------------------------------------------------------------------- status
def _ms(ns: float | None) -> str:
    return "-" if ns is None else f"{ns / 1e6:.2f}"


def format_status(daemons: list[dict[str, Any]]) -> str:
    lines = []
    for d in daemons:
        lines.append(
            f"gloved {d.get('version')} on {d.get('daemon')} (pid {d.get('pid')}, "
            f"up {d.get('uptime_s', 0):.0f} s)"
        )
        gloves = d.get("gloves", {})
        if not gloves:
            lines.append("  no glove yet")
        for gid, snap in sorted(gloves.items()):
            st = snap.get("status") or {}
            lat = snap.get("latency") or {}
            total = (lat.get("stages") or {}).get("total", {})
            rate = lat.get("rate_hz")
            nominal = lat.get("nominal_hz")
            h = st.get("h_size_cm")
            lines.append(
                f"  {gid}: {st.get('state', '?')}  user {st.get('user')}  "
                f"cal {st.get('cal')}" + (f" (H_size {h:.1f} cm)" if h else "")
            )
            info = st.get("info") or {}
            lines.append(f"    {info.get('name') or info.get('protocol')} on {info.get('port')}")
            if lat:
                lines.append(
                    f"    rate {rate:.1f} Hz"
                    + (f" (nominal {nominal:g})" if nominal else "")
                    + f"  latency read->put p50 {_ms(total.get('p50'))} ms  p99 "
                    f"{_ms(total.get('p99'))} ms  max {_ms(total.get('max'))} ms"
                )
                lines.append(
                    f"    published {lat.get('published')}  corrupt "
                    f"{lat.get('corrupt')}  dropped {lat.get('dropped')}"
                )
            for w in st.get("warnings") or []:
                lines.append(f"    warning: {w}")
            if st.get("error"):
                lines.append(f"    error: {st['error']}")
        for port in d.get("ports", []):
            lines.append(
                f"  port {port['port']}: {port['state']}"
                + (f" ({port['error']})" if port.get("error") else "")
            )
    return "\n".join(lines)


def cmd_status(args: argparse.Namespace) -> int:
    session = open_session(args)
    try:
        daemons = daemon_status(session, args.timeout)
    finally:
        session.close()
    if args.json:
        print(json.dumps(daemons, indent=1))
    elif daemons:
        print(format_status(daemons))
    if not daemons:
        print(
            "glovectl: no gloved answered (is it running? check --connect/--config)",
            file=sys.stderr,
        )
        return 1
    return 0


# ----------------------------------------------------------------------------- watch
#: the angle bars' axis, degrees: 0 = straight (the bars grow from there: right for flexion,
#: left for hyperextension), 120 = well flexed; values beyond clamp to the ends, the number
#: beside the bar never does
BAR_MIN_DEG, BAR_MAX_DEG = -30.0, 120.0
#: the axis ticks, degrees
BAR_TICK_DEG = 30.0
#: fewest bar columns before labels are shortened instead
_MIN_BAR = 10


def bar(value: float, lo: float, hi: float, width: int) -> str:
    if not math.isfinite(value):
        return "?" * width
    frac = min(1.0, max(0.0, (value - lo) / (hi - lo)))
    n = frac * width
    full = int(n)
    partial = " ▏▎▍▌▋▊▉"[int((n - full) * 8)] if full < width else ""
    return ("█" * full + partial).ljust(width)


def signed_bar(value: float, lo: float, hi: float, width: int) -> str:
    """A bar over ``lo..hi`` that grows from 0: rightwards for positive values (with eighth
    blocks), leftwards for negative ones (whole cells)."""
    if not math.isfinite(value):
        return "?" * width
    zero = min(width, max(0, round(-lo / (hi - lo) * width)))
    if value >= 0:
        return " " * zero + bar(value, 0.0, hi, width - zero) if width > zero else " " * width
    n = min(zero, round(min(1.0, value / lo) * zero)) if lo < 0 else 0
    return (" " * (zero - n) + "█" * n).ljust(width)


def fit(text: str, width: int) -> str:
    """``text`` in at most ``width`` columns: cut with an ellipsis, never wrapped."""
    if width <= 0:
        return ""
    if len(text) <= width:
        return text
    return text[: width - 1].rstrip() + "…"


def _label(name: str, width: int) -> str:
    """A name in a column of ``width``: whole where it fits, else cut at a word with an
    ellipsis where a word boundary leaves at least half of it, else cut mid-word."""
    if len(name) <= width:
        return name.ljust(width)
    head = name[: width - 1]
    space = head.rfind(" ")
    if space >= width // 2:
        head = head[:space]
    return (head.rstrip() + "…").ljust(width)


@dataclass
class GloveView:
    """What the watch view knows of one glove: the latest pose, latency and status samples."""

    glove: str
    pose: dict[str, Any] | None = None
    latency: dict[str, Any] | None = None
    status: dict[str, Any] | None = None


def _hand_size(st: dict[str, Any]) -> str:
    h = st.get("h_size_cm")
    return f"hand {h:.1f} cm" if isinstance(h, int | float) and math.isfinite(h) else "hand ?"


def _header(g: GloveView) -> str:
    st = g.status or {}
    cal = (g.pose or {}).get("cal") or st.get("cal", "?")
    calibrated = cal == "user"
    line = f"{g.glove}  {st.get('state', '?')}  user {st.get('user') or '-'}  cal {cal}"
    if calibrated or st.get("h_size_cm"):
        line += f"  {_hand_size(st)}"
    return line


def _rate(lat: dict[str, Any] | None) -> str:
    if not lat:
        return "  rate -   (no latency report yet)"
    t = (lat.get("stages") or {}).get("total") or {}
    nominal = lat.get("nominal_hz")
    return (
        f"  rate {lat.get('rate_hz', 0.0):.1f}"
        + (f"/{nominal:g}" if nominal else "")
        + f" Hz  read->put p50 {_ms(t.get('p50'))} p99 {_ms(t.get('p99'))} "
        f"max {_ms(t.get('max'))} ms  corrupt {lat.get('corrupt', 0)} "
        f"dropped {lat.get('dropped', 0)}"
    )


def _axis(label: str, prefix_w: int, bar_w: int, lo: float, hi: float, step: float) -> list[str]:
    """Two lines over a bar column: the tick values, then the axis with its ticks."""
    n = round((hi - lo) / step)
    nums = [" "] * (bar_w + 8)
    rule = ["─"] * bar_w
    for i in range(n + 1):
        pos = min(bar_w - 1, round(i * bar_w / n))
        rule[pos] = "┬" if 0 < i < n else ("┌" if i == 0 else "┐")
        text = f"{lo + i * step:g}"
        start = max(0, min(pos - len(text) // 2, len(nums) - len(text)))
        if i == n:
            start = max(0, pos - len(text) + 1)
        if all(c == " " for c in nums[max(0, start - 1) : start + len(text) + 1]):
            nums[start : start + len(text)] = text
    head = label.ljust(prefix_w)[:prefix_w]
    return [head + " " + "".join(nums).rstrip(), " " * prefix_w + " " + "".join(rule)]


def render_watch_lines(gloves: list[GloveView], width: int = 80, height: int = 24) -> list[str]:
    """The live view, pure: the first glove in detail, the others one line each.

    Every line fits in ``width`` columns and there are at most ``height`` lines. The header
    (glove id, state, user, calibration, hand size; the rate; any ritual, error or warning)
    comes first and always stays; the detail that does not fit is left out, least useful
    first (raw counts, the axis' tick line, the other gloves' lines, then their one-line
    summary), then the bottom is cut."""
    width = max(20, width)
    height = max(1, height)
    if not gloves:
        return [fit("(no glove)", width)]
    g = gloves[0]
    st = g.status or {}
    head = [_header(g), _rate(g.latency)]
    ritual = st.get("ritual")
    if ritual:
        head.append(
            f"  >>> {ritual['prompt']} ({ritual['phase']}, {ritual['remaining_s']:.1f} s)"
            + (f"  retry: {ritual['retry']}" if ritual.get("retry") else "")
        )
    if st.get("error"):
        head.append(f"  error: {st['error']}")
    warnings = [w for w in st.get("warnings") or [] if w]
    if (g.latency or {}).get("warning"):
        warnings.append(g.latency["warning"])  # type: ignore[index]
    for w in dict.fromkeys(warnings):
        head.append(f"  warning: {w}")

    # (priority, line): lower priority is dropped first when the height is short
    body: list[tuple[int, str]] = []
    pose = g.pose
    if pose:
        ratios: dict[str, float] = dict(pose.get("ratios") or {})
        joint_w = max(len(n) for n in wire.JOINT_NAMES)
        want = max([joint_w, *(len(n) for n in ratios)])
        fixed = 2 + 1 + 7 + 2 + 1  # indent, gap, value, " |", "|"
        label_w = max(joint_w, min(want, width - fixed - _MIN_BAR))
        bar_w = max(3, min(60, width - fixed - label_w))
        prefix_w = 2 + label_w + 1 + 7 + 1  # columns before the bar's first cell
        axis = _axis("  flexion, degrees", prefix_w, bar_w, BAR_MIN_DEG, BAR_MAX_DEG, BAR_TICK_DEG)
        body.append((7, axis[0]))
        body.append((2, axis[1]))
        for name, a in zip(wire.JOINT_NAMES, pose["angles"], strict=True):
            cells = signed_bar(a, BAR_MIN_DEG, BAR_MAX_DEG, bar_w)
            body.append((9, f"  {name:<{label_w}} {a:6.1f}° |{cells}|"))
        if ratios:
            body.append((5, _axis("  pattern ratios", prefix_w, bar_w, 0.0, 1.0, 0.25)[0]))
            for name, r in ratios.items():
                body.append((8, f"  {_label(name, label_w)} {r:7.3f} |{bar(r, 0, 1, bar_w)}|"))
        body.append(
            (
                1,
                f"  confidence {pose.get('confidence', float('nan')):.3f}  seq {pose.get('seq')}"
                "  raw " + " ".join(f"{x:.0f}" for x in pose.get("raw") or []),
            )
        )
    else:
        body.append((9, "  (waiting for poses)"))
    others = gloves[1:]
    if others:
        for o in others:
            rate = (o.latency or {}).get("rate_hz")
            body.append(
                (3, "  also " + _header(o) + (f"  {rate:.1f} Hz" if rate is not None else ""))
            )
        summary = "  also: " + ", ".join(
            f"{o.glove} {(o.status or {}).get('state', '?')}" for o in others
        )
        body.append((4, summary))  # kept instead of the per-glove lines when short

    room = height - len(head)
    levels = sorted({p for p, _ in body})
    kept = body
    for cut in [0, *levels]:
        kept = [(p, line) for p, line in body if p > cut]
        kept = _one_kind_of_also(kept)
        if len(kept) <= room:
            break
    lines = head + [line for _, line in kept]
    return [fit(line, width) for line in lines[:height]]


def _one_kind_of_also(body: list[tuple[int, str]]) -> list[tuple[int, str]]:
    """The other gloves either one line each or one summary line, not both."""
    if any(p == 3 for p, _ in body):
        return [(p, line) for p, line in body if p != 4]
    return body


def render_watch(
    pose: dict[str, Any] | None,
    latency: dict[str, Any] | None,
    status: dict[str, Any] | None,
    width: int = 80,
    height: int = 24,
) -> str:
    """The live view of one glove as text (see :func:`render_watch_lines`)."""
    gid = (pose or {}).get("glove") or (status or {}).get("glove") or "?"
    return "\n".join(render_watch_lines([GloveView(gid, pose, latency, status)], width, height))


class _Latest:
    """The latest samples of every glove, fed by wildcard subscribers."""

    def __init__(self, glove: str) -> None:
        self.glove = glove
        self.views: dict[str, GloveView] = {glove: GloveView(glove)}
        self.poses = 0

    @property
    def pose(self) -> dict[str, Any] | None:
        return self.views[self.glove].pose

    @property
    def latency(self) -> dict[str, Any] | None:
        return self.views[self.glove].latency

    @property
    def status(self) -> dict[str, Any] | None:
        return self.views[self.glove].status

    def set(self, gid: str, name: str, value: dict[str, Any] | None) -> None:
        view = self.views.setdefault(gid, GloveView(gid))
        setattr(view, name, value)
        if name == "pose" and gid == self.glove:
            self.poses += 1

    def setter(self, name: str) -> Callable[[Any], None]:
        def set_(sample: Any) -> None:
            parts = str(sample.key_expr).split("/")
            if len(parts) != 3:
                return
            if name == "pose" and parts[1] != self.glove:
                return  # only the watched glove's poses are decoded
            try:
                value = payload_of(sample)
            except ValueError:
                return
            self.set(parts[1], name, value)

        return set_

    def ordered(self) -> list[GloveView]:
        return [self.views[self.glove]] + [
            v for gid, v in sorted(self.views.items()) if gid != self.glove
        ]


def cmd_watch(args: argparse.Namespace) -> int:
    session = open_session(args)
    subs = []
    try:
        gid = pick_glove(session, args.glove, args.timeout)
        latest = _Latest(gid)
        subs.append(session.declare_subscriber(wire.key(gid, "pose"), latest.setter("pose")))
        for leaf, every in (("latency", wire.LATENCY_ALL), ("status", wire.STATUS_ALL)):
            subs.append(session.declare_subscriber(every, latest.setter(leaf)))
        for d in daemon_status(session, args.timeout):
            for other, snap in (d.get("gloves") or {}).items():
                view = latest.views.get(other)
                if view is None or view.status is None:
                    latest.set(other, "status", snap.get("status"))
                if view is None or view.latency is None:
                    latest.set(other, "latency", snap.get("latency"))
        tty = sys.stdout.isatty() and not args.plain
        end = time.monotonic() + args.seconds if args.seconds else math.inf
        if tty:
            sys.stdout.write("\x1b[?25l\x1b[2J")
        try:
            while time.monotonic() < end:
                if tty:
                    size = shutil.get_terminal_size((80, 24))
                    lines = render_watch_lines(latest.ordered(), size.columns, size.lines)
                    if lines and lines[0].startswith(gid):  # the glove id in bold
                        lines[0] = "\x1b[1m" + gid + "\x1b[0m" + lines[0][len(gid) :]
                    sys.stdout.write("\x1b[H" + "\x1b[K\n".join(lines) + "\x1b[K\x1b[J")
                    sys.stdout.flush()
                    time.sleep(1 / 15)
                else:
                    p, lat = latest.pose, latest.latency
                    line = f"{gid} {(latest.status or {}).get('state', '?')} poses {latest.poses}"
                    if p:
                        line += " angles " + " ".join(f"{a:.0f}" for a in p["angles"])
                    if lat:
                        line += (
                            f" rate {lat['rate_hz']:.1f} Hz p99 "
                            f"{_ms(lat['stages']['total']['p99'])} ms"
                        )
                    print(line, flush=True)
                    time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        finally:
            if tty:
                sys.stdout.write("\x1b[?25h\n")
        if not latest.poses:
            print(
                f"glovectl: no pose from {gid} "
                + (f"in {args.seconds:g} s" if args.seconds else "before it was stopped")
                + " (is it streaming? "
                "`glovectl status` shows its state)",
                file=sys.stderr,
            )
            return 1
        return 0
    finally:
        for s in subs:
            s.undeclare()
        session.close()


# ----------------------------------------------------------------------------- calibrate
def _calibrate_get(
    session: Any, gid: str, request: dict[str, Any], timeout: float
) -> tuple[dict[str, Any] | None, str | None]:
    """One request on the glove's ``@calibrate`` key: (reply, None) or (None, why not)."""
    key = wire.key(gid, wire.CALIBRATE)
    replies = list(session.get(key, payload=wire.pack(request), timeout=timeout))
    if replies and replies[0].err is not None:
        try:
            why = payload_of(replies[0].err).get("error")
        except ValueError:
            why = "an undecodable error reply"
        return None, f"refused: {why}"
    if not replies:
        return None, (
            f"gloved did not answer on {key} (with access control on, calibrate "
            "through the control socket: --connect "
            "unixsock-stream//run/gloved/control.sock; docs/configuration.md)"
        )
    try:
        return payload_of(replies[0].ok), None
    except ValueError as err:
        return None, f"gloved's reply could not be decoded ({err})"


def cmd_calibrate(args: argparse.Namespace) -> int:
    session = open_session(args)
    sub = None
    started = False
    gid = ""
    try:
        gid = pick_glove(session, args.glove, args.timeout)
        statuses: list[dict[str, Any]] = []
        cond = threading.Condition()

        def on_status(sample: Any) -> None:
            try:
                st = payload_of(sample)
            except ValueError:
                return
            with cond:
                statuses.append(st)
                cond.notify_all()

        sub = session.declare_subscriber(wire.key(gid, "status"), on_status)
        time.sleep(0.2)  # let the subscription reach the daemon before the ritual starts
        reply, problem = _calibrate_get(
            session,
            gid,
            wire.calibrate_request("start", user=args.user, hold_s=args.hold),
            args.timeout,
        )
        if reply is None:
            print(f"glovectl: {problem}", file=sys.stderr)
            return 1
        print(reply["message"])
        if not reply["accepted"]:
            return 1
        started = True
        rc = _follow_ritual(statuses, cond, sys.stdout.isatty(), args.max_seconds)
        started = rc == 3  # timed out: the ritual still runs, cancel it below
        return 1 if rc == 3 else rc
    except KeyboardInterrupt:
        print("\nglovectl: interrupted", file=sys.stderr)
        return 130
    finally:
        if started:  # stopped (Ctrl-C, --max-seconds): the daemon's ritual stops too
            _cancel(session, gid, args.timeout)
        if sub is not None:
            sub.undeclare()
        session.close()


def _cancel(session: Any, gid: str, timeout: float) -> None:
    try:
        reply, problem = _calibrate_get(session, gid, wire.calibrate_request("cancel"), timeout)
    except KeyboardInterrupt:
        reply, problem = None, "interrupted again"
    if reply is not None and reply["accepted"]:
        print("glovectl: calibration cancelled; nothing was saved", file=sys.stderr)
    elif reply is not None:
        print(f"glovectl: {reply['message']}", file=sys.stderr)
    else:
        print(f"glovectl: could not cancel the ritual: {problem}", file=sys.stderr)


def _follow_ritual(
    statuses: list[dict[str, Any]], cond: threading.Condition, tty: bool, max_seconds: float
) -> int:
    """Print the ritual's prompts until it ends: 0 done, 1 failed or glove lost, 3 still running
    after ``max_seconds``."""
    seen = 0
    last_line = ""
    started = False
    end = time.monotonic() + max_seconds
    while time.monotonic() < end:
        with cond:
            if len(statuses) <= seen:
                cond.wait(timeout=0.5)
            new = statuses[seen:]
            seen = len(statuses)
        for st in new:
            ritual = st.get("ritual")
            if ritual:
                started = True
                progress = bar(ritual["progress"], 0, 1, 20)
                what = "get ready" if ritual["phase"] == "countdown" else "hold still"
                line = (
                    f"[{progress}] {ritual['prompt']}: {what} "
                    f"{math.ceil(ritual['remaining_s'])} s (try {ritual['attempt']})"
                )
                if ritual.get("retry") and ritual["retry"] not in last_line:
                    print(f"\n  retry: {ritual['retry']}" if tty else f"retry: {ritual['retry']}")
                if tty:
                    sys.stdout.write("\r" + line + "\x1b[K")
                    sys.stdout.flush()
                elif line != last_line:
                    print(line, flush=True)
                last_line = line + str(ritual.get("retry"))
            elif started and st.get("state") in ("STREAMING", "LOST"):
                if tty:
                    print()
                print(st.get("message", ""))
                if st.get("error") or st.get("state") == "LOST":
                    print(f"glovectl: {st.get('error') or 'glove lost'}", file=sys.stderr)
                    return 1
                return 0
    print("glovectl: the ritual did not finish in time (--max-seconds)", file=sys.stderr)
    return 3


# ----------------------------------------------------------------------------- registration
def register(subparsers: Any) -> None:
    p = subparsers.add_parser("status", help="gloves, states, rates and latency of gloved")
    add_connection_args(p)
    p.add_argument("--json", action="store_true", help="print the daemon status as JSON")
    p.set_defaults(func=cmd_status)

    p = subparsers.add_parser("watch", help="live view of one glove's hand")
    add_connection_args(p)
    p.add_argument("glove", nargs="?", help="glove id (or a unique prefix)")
    p.add_argument("--seconds", type=SECONDS, default=0, help="stop after this long (0: never)")
    p.add_argument("--plain", action="store_true", help="one text line per second, no ANSI")
    p.set_defaults(func=cmd_watch)

    p = subparsers.add_parser("calibrate", help="run the calibration ritual, with its prompts")
    add_connection_args(p)
    p.add_argument("glove", nargs="?", help="glove id (or a unique prefix)")
    p.add_argument("--user", help="calibrate (and save) for this user")
    p.add_argument(
        "--hold",
        type=number_type("a hold time in seconds", low=0.2, high=30.0),
        help="seconds to hold each pose (0.2-30)",
    )
    p.add_argument("--max-seconds", type=TIMEOUT, default=120.0, help="give up after this long")
    p.set_defaults(func=cmd_calibrate)
