"""``glovectl view``: every connected glove's hand in 3D, in the browser.

    glovectl view [--port 8765] [--seconds N] [--connect EP | --config FILE]

Serves a page on ``http://127.0.0.1:<port>/`` that draws each glove's OpenXR hand skeleton
(orbit with the mouse, zoom with the wheel, double-click to reset) with its 15 angles, pattern
ratios, confidence, rate and latency beside it. The page (``gloved/web/``) is plain JavaScript
on a canvas, no dependencies; it gets the hands over a WebSocket on the same port,
``ws://127.0.0.1:<port>/ws``, which any other client (a browser, Node, a script) may read too:
its JSON messages are in docs/wire-contract.md ("Browser and WebSocket stream"). Two ways to
read it: ``/ws`` passes on every pose in order; ``/ws?poses=latest`` (what the page asks for)
sends each glove's newest pose whenever the connection can take one, so a reader that falls
behind skips poses instead of drawing old ones.

This process is one more Zenoh subscriber of gloved, like ``glovectl watch``: it subscribes to
``gloved/*/pose``, ``…/latency`` and ``…/status`` and computes the skeleton of every pose itself
with :func:`gloved.estimator.skeleton.hand_skeleton` (the glove's hand and calibrated hand size
come from its status), so the daemon's frame path does no extra work for a viewer.

Threads: Zenoh's callbacks hand each message to the asyncio loop of the WebSocket server (its
own thread). For ``/ws`` clients the callback builds every pose's message (skeleton, JSON) and
each client has a bounded queue: one that does not keep up loses its oldest messages (a gap in
``seq``). For ``?poses=latest`` clients the callback only keeps the newest pose of each glove
and wakes the loop (at most one wake-up waiting at a time); the loop builds a pose's message
when a client is ready to send it, once for all such clients. Neither kind of client slows the
others or the Zenoh callbacks.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import http
import importlib.resources
import json
import signal
import socket
import sys
import threading
import time
import urllib.parse
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from gloved.cli import SECONDS, port_number
from gloved.cli.daemon import add_connection_args, daemon_status, open_session, payload_of
from gloved.daemon import wire
from gloved.estimator.joints import JOINT_NAMES
from gloved.estimator.skeleton import XR_HAND_JOINTS, XR_HAND_PARENTS, hand_skeleton

#: version of the WebSocket messages (the ``v`` field of each)
VIEW_VERSION = 1
WS_PATH = "/ws"
DEFAULT_PORT = 8765
#: messages queued per client before the oldest are dropped (about 2 s of a 1 kHz glove)
CLIENT_QUEUE = 2048
#: the ``poses`` query values of ``/ws``: every pose in order, or each glove's newest
POSE_MODES = ("all", "latest")
#: status and latency messages queued per ``latest`` client (a few seconds of them)
LATEST_QUEUE = 64
#: the kernel send buffer of a ``latest`` connection (bytes): poses waiting in it cannot be
#: replaced by newer ones, so it is kept to a few dozen messages
LATEST_SNDBUF = 1 << 16
#: gloves whose newest pose is kept for ``latest`` clients; poses of more are not kept
MAX_GLOVES = 64
#: the page's files, shipped in gloved/web/
STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/view.js": ("view.js", "text/javascript; charset=utf-8"),
}


# ----------------------------------------------------------------------------- messages
def hello_message() -> dict[str, Any]:
    """Sent first on every connection: the names that index the other messages' arrays."""
    return {
        "type": "hello",
        "v": VIEW_VERSION,
        "joints": list(XR_HAND_JOINTS),
        "parents": list(XR_HAND_PARENTS),
        "angle_names": list(JOINT_NAMES),
        "angle_unit": "deg",
        "position_unit": "m",
    }


def pose_message(
    pose: dict[str, Any], hand: str, h_size_cm: float | None, t_view_ns: int
) -> dict[str, Any]:
    """One glove pose (a ``gloved/<glove>/pose`` payload) with its OpenXR skeleton."""
    sk = hand_skeleton(pose["angles"], pose.get("ratios") or None, h_size_cm, hand)
    return {
        "type": "pose",
        "v": VIEW_VERSION,
        "glove": pose["glove"],
        "seq": pose["seq"],
        "t_ns": pose["t_ns"],
        "t_mono_ns": pose["t_mono_ns"],
        "t_view_ns": t_view_ns,
        "angles": pose["angles"],
        "ratios": pose["ratios"],
        "confidence": pose["confidence"],
        "cal": pose["cal"],
        "hand": hand,
        "h_size_cm": h_size_cm,
        "positions": sk.positions.round(5).tolist(),
        "orientations": sk.orientations.round(6).tolist(),
        "radii": sk.radii.round(5).tolist(),
    }


def latency_message(latency: dict[str, Any]) -> dict[str, Any]:
    """A ``gloved/<glove>/latency`` payload, passed on as it is."""
    return {"type": "latency", "v": VIEW_VERSION, "glove": latency["glove"], "latency": latency}


def status_message(status: dict[str, Any]) -> dict[str, Any]:
    """A ``gloved/<glove>/status`` payload, passed on as it is."""
    return {"type": "status", "v": VIEW_VERSION, "glove": status["glove"], "status": status}


def encode(msg: dict[str, Any]) -> str:
    return json.dumps(msg, separators=(",", ":"), allow_nan=False)


def pose_mode(query: str) -> str:
    """The ``poses`` value of a ``/ws`` query string (``all`` when absent), or ValueError
    naming what is allowed."""
    try:
        fields = urllib.parse.parse_qs(query, keep_blank_values=True, strict_parsing=bool(query),
                                       max_num_fields=8)  # fmt: skip
    except ValueError as err:
        raise ValueError(f"bad query {query[:80]!r}: use /ws or /ws?poses=latest") from err
    unknown = sorted(set(fields) - {"poses"})
    if unknown:
        raise ValueError(f"unknown query field {unknown[0][:40]!r}: the one field is poses")
    values = fields.get("poses", ["all"])
    if len(values) != 1 or values[0] not in POSE_MODES:
        raise ValueError(f"poses must be one of {', '.join(POSE_MODES)}, got {values!r:.80}")
    return values[0]


# ----------------------------------------------------------------------------- the hub
@dataclass(eq=False)
class LatestClient:
    """A ``?poses=latest`` connection: its status/latency messages and a wake-up event."""

    wake: asyncio.Event = field(default_factory=asyncio.Event)
    messages: deque[str] = field(default_factory=lambda: deque(maxlen=LATEST_QUEUE))
    sent: dict[str, int] = field(default_factory=dict)  # glove -> seq of the last pose sent


class Hub:
    """Fan-out from any thread to the WebSocket clients, on the server's asyncio loop; keeps
    each glove's last status and latency for clients that connect later, and its newest pose
    for the ``latest`` clients."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.clients: set[asyncio.Queue[str]] = set()
        self.latest_clients: set[LatestClient] = set()
        self.last: dict[tuple[str, str], str] = {}  # (glove, type) -> message
        self.lock = threading.Lock()
        self.gloves: dict[str, tuple[str, float | None]] = {}  # glove -> (hand, h_size_cm)
        # glove -> (pose payload, hand, h_size_cm, t_view_ns, its message if the Zenoh callback
        # built one for the /ws clients): the newest pose of each glove
        self.newest: dict[str, tuple[dict[str, Any], str, float | None, int, str | None]] = {}
        self._texts: dict[str, tuple[int, str]] = {}  # glove -> (seq, message), loop only
        self._wake_pending = False
        self.sent = 0
        self.dropped = 0

    def publish(self, msg: dict[str, Any], keep: bool = False) -> None:
        """Send a status or latency message to every client; ``keep``: also to clients that
        come later. (Poses go their own way: :meth:`on_pose`.)"""
        text = encode(msg)
        if keep:
            with self.lock:
                self.last[(msg["glove"], msg["type"])] = text
        self._on_loop(self._fanout, text, True)

    def _on_loop(self, fn: Callable[..., None], *args: Any) -> None:
        """``fn(*args)`` on the server's loop, from any thread; nothing once it has closed."""
        loop = self.loop
        if loop is not None:
            with contextlib.suppress(RuntimeError):  # the loop closed: shutting down
                loop.call_soon_threadsafe(fn, *args)

    def _fanout(self, text: str, to_latest: bool) -> None:
        for q in self.clients:
            if q.full():
                q.get_nowait()
                self.dropped += 1
            q.put_nowait(text)
            self.sent += 1
        if to_latest:
            for c in self.latest_clients:
                c.messages.append(text)
                c.wake.set()

    def _wake_latest(self) -> None:
        with self.lock:
            self._wake_pending = False
        for c in self.latest_clients:
            c.wake.set()

    def poses_for(self, client: LatestClient) -> list[str]:
        """(On the loop.) The newest pose message of every glove that ``client`` has not been
        sent yet; each message is built once, whoever asks for it first."""
        with self.lock:
            newest = list(self.newest.items())
        out = []
        for glove, (pose, hand, h_size, t_view, text) in newest:
            seq = pose["seq"]
            if client.sent.get(glove) == seq:
                continue
            client.sent[glove] = seq
            if text is None:
                cached = self._texts.get(glove)
                if cached is not None and cached[0] == seq:
                    text = cached[1]
                else:
                    try:
                        text = encode(pose_message(pose, hand, h_size, t_view))
                    except (ValueError, KeyError, TypeError) as err:  # a malformed payload
                        print(f"glovectl view: skipped a message: {err}", file=sys.stderr)
                        continue
                    self._texts[glove] = (seq, text)
            out.append(text)
        return out

    # Zenoh callbacks --------------------------------------------------------------------
    def on_status(self, status: dict[str, Any]) -> None:
        info = status.get("info") or {}
        with self.lock:
            self.gloves[status["glove"]] = (info.get("hand") or "unknown", status.get("h_size_cm"))
        self.publish(status_message(status), keep=True)

    def on_latency(self, latency: dict[str, Any]) -> None:
        self.publish(latency_message(latency), keep=True)

    def on_pose(self, pose: dict[str, Any]) -> None:
        t_view = time.monotonic_ns()
        glove, seq = pose["glove"], pose["seq"]
        if not isinstance(glove, str) or not isinstance(seq, int):
            raise TypeError(f"a pose needs a glove id and an integer seq, got {glove!r}, {seq!r}")
        with self.lock:
            hand, h_size = self.gloves.get(glove, ("unknown", None))
        # the /ws clients take every pose; the message is kept for the latest ones too
        text = encode(pose_message(pose, hand, h_size, t_view)) if self.clients else None
        with self.lock:
            if glove in self.newest or len(self.newest) < MAX_GLOVES:
                self.newest[glove] = (pose, hand, h_size, t_view, text)
            wake = bool(self.latest_clients) and not self._wake_pending
            if wake:
                self._wake_pending = True
        if text is not None:
            self._on_loop(self._fanout, text, False)
        if wake:
            self._on_loop(self._wake_latest)


def _subscriber(handler: Callable[[dict[str, Any]], None]) -> Callable[[Any], None]:
    def on_sample(sample: Any) -> None:
        try:
            payload = payload_of(sample)
            handler(payload)
        except (ValueError, KeyError, TypeError) as err:  # a malformed payload: skip it
            print(f"glovectl view: skipped a message: {err}", file=sys.stderr)

    return on_sample


# ----------------------------------------------------------------------------- the server
class ViewServer:
    """The HTTP + WebSocket server on 127.0.0.1, on an asyncio loop in its own thread."""

    def __init__(self, hub: Hub, port: int, host: str = "127.0.0.1") -> None:
        self.hub, self.host, self.requested_port = hub, host, port
        self.port = 0
        web = importlib.resources.files("gloved") / "web"
        self.files = {
            path: ((web / name).read_bytes(), ctype) for path, (name, ctype) in STATIC.items()
        }
        self._ready = threading.Event()
        self._stop: asyncio.Event | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="view ws", daemon=True)

    def start(self) -> int:
        self._thread.start()
        self._ready.wait(10)
        if self._error is not None:
            raise self._error
        return self.port

    def stop(self) -> None:
        loop, stop = self.hub.loop, self._stop
        if loop is not None and stop is not None:
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(stop.set)
        self._thread.join(5)

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as err:  # reported to start()
            self._error = err
            self._ready.set()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self.hub.loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with serve(
            self._client,
            self.host,
            self.requested_port,
            process_request=self._http,
            max_size=1 << 16,
        ) as server:
            self.port = next(iter(server.sockets)).getsockname()[1]
            self._ready.set()
            await self._stop.wait()
        self.hub.loop = None

    def _http(self, connection: Any, request: Any) -> Any:
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        path, _, query = request.path.partition("?")
        if path == WS_PATH:
            try:
                pose_mode(query)
            except ValueError as err:
                return connection.respond(http.HTTPStatus.BAD_REQUEST, f"{err}\n")
            return None  # the WebSocket handshake goes on
        if path in self.files:
            body, ctype = self.files[path]
            headers = Headers(
                [
                    ("Content-Type", ctype),
                    ("Content-Length", str(len(body))),
                    ("Cache-Control", "no-store"),
                ]
            )
            return Response(200, "OK", headers, body)
        if path == "/favicon.ico":
            return Response(204, "No Content", Headers([("Content-Length", "0")]), b"")
        return connection.respond(http.HTTPStatus.NOT_FOUND, f"no such page: {path}\n")

    async def _client(self, ws: Any) -> None:
        from websockets.exceptions import ConnectionClosed

        latest = pose_mode(ws.request.path.partition("?")[2]) == "latest"
        await ws.send(encode(hello_message()))
        with self.hub.lock:
            backlog = list(self.hub.last.values())
        for text in backlog:
            await ws.send(text)
        # the sender waits for messages, the reader notices the close: whichever ends first
        # (a closed connection, either way) ends the other, so nothing waits on a gone client
        reader = asyncio.ensure_future(self._drain(ws))
        sender = asyncio.ensure_future(self._send_latest(ws) if latest else self._send_all(ws))
        try:
            await asyncio.wait({reader, sender}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in (reader, sender):
                task.cancel()
            with contextlib.suppress(ConnectionClosed, asyncio.CancelledError):
                await sender

    async def _send_all(self, ws: Any) -> None:
        q: asyncio.Queue[str] = asyncio.Queue(CLIENT_QUEUE)
        self.hub.clients.add(q)
        try:
            while True:
                await ws.send(await q.get())
        finally:
            self.hub.clients.discard(q)

    async def _send_latest(self, ws: Any) -> None:
        sock = ws.transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, LATEST_SNDBUF)
        client = LatestClient()
        client.wake.set()  # the newest poses known, at once
        self.hub.latest_clients.add(client)
        try:
            while True:
                await client.wake.wait()
                client.wake.clear()
                while client.messages:
                    await ws.send(client.messages.popleft())
                for text in self.hub.poses_for(client):
                    await ws.send(text)
        finally:
            self.hub.latest_clients.discard(client)

    @staticmethod
    async def _drain(ws: Any) -> None:
        """Read (and ignore) what the client sends, so closing handshakes complete."""
        with contextlib.suppress(Exception):
            async for _ in ws:
                pass


# ----------------------------------------------------------------------------- command
def cmd_view(args: argparse.Namespace) -> int:
    hub = Hub()
    server = ViewServer(hub, args.port)
    try:
        port = server.start()
    except OSError as err:
        print(f"glovectl view: cannot serve on 127.0.0.1:{args.port}: {err}", file=sys.stderr)
        return 1
    print(
        f"glovectl view: http://127.0.0.1:{port}/  (WebSocket ws://127.0.0.1:{port}{WS_PATH})",
        flush=True,
    )
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = open_session(args)
    subs = []
    try:
        for leaf, handler in (
            ("status", hub.on_status),
            ("latency", hub.on_latency),
            ("pose", hub.on_pose),
        ):
            subs.append(session.declare_subscriber(wire.key("*", leaf), _subscriber(handler)))
        for d in daemon_status(session, args.timeout):  # gloves already streaming
            for snap in d.get("gloves", {}).values():
                if snap.get("status"):
                    hub.on_status(snap["status"])
                if snap.get("latency"):
                    hub.on_latency(snap["latency"])
        end = time.monotonic() + args.seconds if args.seconds else None
        while not stop.is_set():
            if end is not None and time.monotonic() >= end:
                break
            stop.wait(0.2 if end is None else max(0.0, min(0.2, end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        for s in subs:
            s.undeclare()
        session.close()
        server.stop()
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("view", help="every glove's hand in 3D, in the browser")
    add_connection_args(p)
    p.add_argument(
        "--port",
        type=port_number,
        default=DEFAULT_PORT,
        help=f"port on 127.0.0.1 for the page and its WebSocket (default "
        f"{DEFAULT_PORT}; 0: any free port)",
    )
    p.add_argument("--seconds", type=SECONDS, default=0, help="stop after this long (0: never)")
    p.set_defaults(func=cmd_view)
