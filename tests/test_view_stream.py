"""``glovectl view``'s WebSocket: every pose on ``/ws``, each glove's newest on
``/ws?poses=latest``; a real server on loopback fed as Zenoh's callbacks feed it."""

from __future__ import annotations

import json
import time

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from gloved.cli.view import MAX_GLOVES, Hub, ViewServer, pose_mode


def pose(seq: int, glove: str = "dg5-vhand-0001-right") -> dict:
    return {"glove": glove, "seq": seq, "t_ns": 1_000 + seq, "t_mono_ns": time.monotonic_ns(),
            "angles": [float(seq % 90)] * 15, "ratios": {"power": 1.0}, "confidence": 0.5,
            "cal": "default"}  # fmt: skip


@pytest.fixture
def served():
    hub = Hub()
    server = ViewServer(hub, 0)
    port = server.start()
    yield hub, f"ws://127.0.0.1:{port}/ws"
    server.stop()


def poses_received(ws, until_seq: int, timeout: float = 20.0) -> list[int]:
    seqs: list[int] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = json.loads(ws.recv(timeout=timeout))
        if msg["type"] == "pose":
            seqs.append(msg["seq"])
            if msg["seq"] == until_seq:
                return seqs
    raise AssertionError(f"seq {until_seq} never came; got {seqs[-5:]}")


def wait_for_clients(hub: Hub, n: int) -> None:
    deadline = time.monotonic() + 10
    while len(hub.clients) + len(hub.latest_clients) < n:
        assert time.monotonic() < deadline, "the client never registered"
        time.sleep(0.01)


def test_every_pose_in_order_on_ws_and_the_newest_on_latest(served) -> None:
    hub, url = served
    with connect(url, max_size=1 << 22) as every, connect(url + "?poses=latest") as latest:
        wait_for_clients(hub, 2)
        for seq in range(400):  # a burst faster than either client reads
            hub.on_pose(pose(seq))
        assert poses_received(every, 399) == list(range(400))
        got = poses_received(latest, 399)
    assert got == sorted(got) and len(set(got)) == len(got), "newest only, never twice"
    assert len(got) < 400, "a burst while the client was busy is coalesced"


def test_a_latest_client_that_stops_reading_gets_the_newest_pose_when_it_reads_again(served):
    hub, url = served
    with connect(url + "?poses=latest") as ws:
        wait_for_clients(hub, 1)
        for seq in range(3000):  # ~3 s of a 1 kHz glove while the page is busy
            hub.on_pose(pose(seq))
        time.sleep(0.3)
        got = poses_received(ws, 2999)
    # what waits in the socket buffers at most, then the newest: not 3000 stale poses
    assert len(got) < 200, f"{len(got)} poses delivered for a client that read none"


def test_latest_clients_see_each_glove_and_status_messages(served) -> None:
    hub, url = served
    with connect(url + "?poses=latest") as ws:
        wait_for_clients(hub, 1)
        hub.on_status({"glove": "a", "info": {"hand": "left"}, "h_size_cm": 19.0})
        hub.on_pose(pose(1, "a"))
        hub.on_pose(pose(7, "b"))
        seen: dict[str, dict] = {}
        types = set()
        deadline = time.monotonic() + 10
        while len(seen) < 2 and time.monotonic() < deadline:
            msg = json.loads(ws.recv(timeout=10))
            types.add(msg["type"])
            if msg["type"] == "pose":
                seen[msg["glove"]] = msg
    assert {"hello", "status", "pose"} <= types
    assert seen["a"]["seq"] == 1 and seen["a"]["hand"] == "left" and seen["a"]["h_size_cm"] == 19
    assert seen["b"]["seq"] == 7 and len(seen["b"]["positions"]) == 26


@pytest.mark.parametrize(
    "query", ["latest", "poses=", "poses=newest", "poses=all&poses=latest", "x=1", "%%", "a" * 5000]
)
def test_a_bad_query_is_refused_with_what_is_allowed(served, query: str) -> None:
    _, url = served
    with pytest.raises(InvalidStatus) as err, connect(f"{url}?{query}", open_timeout=10):
        pass
    assert err.value.response.status_code == 400
    with pytest.raises(ValueError, match="poses"):
        pose_mode(query)


@pytest.mark.parametrize("bad", [{"seq": 1}, {"glove": "a"}, {"glove": 3, "seq": 1},
                                 {"glove": "a", "seq": "1"}])  # fmt: skip
def test_a_malformed_pose_is_refused_and_not_kept(served, bad: dict) -> None:
    hub, _ = served
    with pytest.raises((KeyError, TypeError)):
        hub.on_pose(bad)
    assert hub.newest == {}


def test_the_newest_poses_kept_are_bounded_in_gloves(served) -> None:
    hub, _ = served
    for i in range(MAX_GLOVES + 50):
        hub.on_pose(pose(1, f"glove-{i}"))
    assert len(hub.newest) == MAX_GLOVES
    hub.on_pose(pose(2, "glove-0"))  # a glove kept still updates
    assert hub.newest["glove-0"][0]["seq"] == 2


@pytest.mark.parametrize("query", ["", "?poses=latest"])
def test_a_client_that_leaves_is_forgotten_without_a_pose_to_send(served, query: str) -> None:
    hub, url = served
    with connect(url + query):
        wait_for_clients(hub, 1)
    deadline = time.monotonic() + 10
    while hub.clients or hub.latest_clients:
        assert time.monotonic() < deadline, "a closed connection is still served"
        time.sleep(0.01)
