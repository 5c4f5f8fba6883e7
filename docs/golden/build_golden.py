"""Write the golden payload vectors of the wire contract (docs/wire-contract.md), schema v1.

Run from the repository root: ``python docs/golden/build_golden.py``. Every vector is built by
the contract's message builders (the functions of gloved.daemon.wire the daemon calls) and
written as ``<name>.msgpack`` (exact bytes from gloved.daemon.wire.pack) and ``<name>.json``
(the decoded value; floats are the exact binary32 values the decoder must return).
tests/test_wire.py checks that the files are what this script writes, and that the examples in
docs/wire-contract.md are these vectors.
"""

from __future__ import annotations

import json
import pathlib
import struct
from typing import Any

from gloved.daemon import hand, wire

HERE = pathlib.Path(__file__).resolve().parent


def f32(x: float) -> float:
    """The float64 value of ``x`` rounded to binary32 (what a decoder reads back)."""
    return struct.unpack(">f", struct.pack(">f", x))[0]


def as_f32(obj: Any) -> Any:
    if isinstance(obj, float):
        return f32(obj)
    if isinstance(obj, dict):
        return {k: as_f32(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [as_f32(v) for v in obj]
    return obj


GLOVE = "dg5-vhand-vh0042-left"
#: the shipped models' patterns, in the wire's form (tests/test_wire.py holds them to the models)
PATTERNS = [wire.pattern_key(p) for p in wire.SHIPPED_PATTERNS]
INFO = wire.glove_info(
    protocol="dg5-vhand",
    glove_type="dg5-vhand",
    serial="VH0042",
    hand="left",
    name="DG5 VHand 3.0",
    nominal_rate_hz=100.0,
    port="/dev/ttyACM0",
)
STATUS = wire.status(
    glove=GLOVE,
    t_ns=1_781_000_002_000_000_000,
    state=wire.GloveState.CALIBRATING,
    message="Make a fist",
    info=INFO,
    user="alice",
    cal="calibrating",
    h_size_cm=None,
    profile=None,
    patterns=PATTERNS,
    ritual={
        "step": "closed",
        "prompt": "Make a fist",
        "phase": "countdown",
        "remaining_s": 2.0,
        "progress": 0.5,
        "attempt": 1,
        "retry": "the ring finger did not move between open hand and fist",
    },
    warnings=[],
    error=None,
)


def state_status(state: wire.GloveState, message: str, t_s: int, **fields: Any) -> dict[str, Any]:
    """The status of the example glove in ``state``, as the daemon publishes it there (no
    ritual: one runs only in CALIBRATING)."""
    args: dict[str, Any] = {
        "user": "alice", "cal": "default", "h_size_cm": None, "profile": None,
        "patterns": PATTERNS, "warnings": [], "error": None,
    }  # fmt: skip
    args.update(fields)
    return wire.status(
        glove=GLOVE, t_ns=1_781_000_000_000_000_000 + t_s * 1_000_000_000, state=state,
        message=message, info=INFO, ritual=None, **args,
    )  # fmt: skip


PROFILE = "/var/lib/gloved/profiles/alice/dg5-vhand-vh0042-left.json"
#: one status vector for every other state of the glove state machine (docs/wire-contract.md)
STATE_VECTORS = {
    "status_v1_detected": state_status(
        wire.GloveState.DETECTED, "found a dg5-vhand glove on /dev/ttyACM0", 0, patterns=[]
    ),
    "status_v1_identified": state_status(
        wire.GloveState.IDENTIFIED, "identified DG5 VHand 3.0 VH0042 (left hand)", 1
    ),
    "status_v1_streaming": state_status(
        wire.GloveState.STREAMING,
        "streaming with alice's calibration",
        3,
        cal="user",
        h_size_cm=18.5,
        profile=PROFILE,
        warnings=["latency p99 1.30 ms above the bound of 1.00 ms"],
    ),
    "status_v1_lost": state_status(
        wire.GloveState.LOST,
        "glove lost; reconnecting",
        9,
        cal="user",
        h_size_cm=18.5,
        profile=PROFILE,
        error="no frame for 1.0 s (stall timeout)",
    ),
}

LATENCY = wire.latency(
    GLOVE,
    1_781_000_001_000_000_000,
    window_s=1.0,
    frames=100,
    rate_hz=100.0,
    nominal_hz=100.0,
    stages={
        "estimate": {"p50": 41_000, "p99": 80_000, "max": 120_000},
        "put": {"p50": 12_000, "p99": 30_000, "max": 55_000},
        "total": {"p50": 55_000, "p99": 110_000, "max": 170_000},
    },
    published=4100,
    corrupt=2,
    dropped=0,
    counters={"frames": 4100, "skipped_bad_checksum": 2, "skipped_garbage_bytes": 37},
    p99_bound_ns=1_000_000,
    warning=None,
)

POSE_ANGLES = [
    12.5, 30.25, 10.0, 45.0, 60.5, 40.333, 44.0, 61.0, 40.6667, 43.5, 58.0, 38.6667, 40.0,
    55.5, 37.0,
]  # fmt: skip
POSE_RATIOS = [0.5, 0.25, 0.125, 0.0625, 0.0625]


def skeleton_vector() -> dict[str, Any]:
    """The skeleton of ``pose_v1`` (a left hand of 18.5 cm) as the daemon computes it (the
    daemon's ``hand.skeleton``), rounded so the page can show it: positions and radii to
    10 um, orientations to 1e-6 (still unit quaternions to 1e-6)."""
    positions, orientations, radii = hand.skeleton(
        POSE_ANGLES, dict(zip(PATTERNS, POSE_RATIOS, strict=True)), 18.5, "left"
    )
    return wire.skeleton(
        glove=GLOVE,
        seq=41,
        t_ns=1_781_000_000_123_456_789,
        t_mono_ns=98_765_432_100,
        hand=wire.skeleton_hand("left"),
        h_size_cm=18.5,
        positions=[round(v, 5) + 0.0 for v in positions],
        orientations=[round(v, 6) + 0.0 for v in orientations],
        radii=[round(v, 5) + 0.0 for v in radii],
    )


#: every vector, built by the contract's builders (gloved.daemon.wire), as the daemon builds them
VECTORS: dict[str, dict[str, Any]] = {
    "pose_v1": wire.pose(
        glove=GLOVE,
        seq=41,
        t_ns=1_781_000_000_123_456_789,
        t_mono_ns=98_765_432_100,
        t_est_ns=98_765_482_100,
        t_pub_ns=98_765_490_000,
        angles=POSE_ANGLES,
        patterns=PATTERNS,
        ratios=POSE_RATIOS,
        confidence=0.9,
        raw=[812.0, 1530.0, 1602.5, 1490.0, 1388.0],
        cal="user",
        device_seq=123456,
    ),
    "pose_v1_calibrating": wire.pose(
        glove="5dt-ultra-a1b2c3-right",
        seq=0,
        t_ns=1_781_000_000_000_000_000,
        t_mono_ns=5_000_000_000,
        t_est_ns=5_000_040_000,
        t_pub_ns=5_000_050_000,
        angles=[0.0] * 15,
        patterns=[
            wire.pattern_key(p) for p in ("Standard", "Lateral Contact", "Tripod", "Parallel Ext")
        ],
        ratios=[1.0, 0.0, 0.0, 0.0],
        confidence=0.1,
        raw=[100.0, 200.0, 300.0, 400.0, 4095.0],
        cal="calibrating",
    ),
    "raw_v1": wire.raw(
        glove=GLOVE,
        seq=41,
        t_ns=1_781_000_000_123_456_789,
        t_mono_ns=98_765_432_100,
        raw=[812.0, 1530.0, 1602.5, 1490.0, 1388.0],
        device_seq=123456,
        extras={"quaternion": (1.0, 0.0, 0.0, 0.0)},
    ),
    "skeleton_v1": skeleton_vector(),
    "latency_v1": LATENCY,
    "status_v1_calibrating": STATUS,
    **STATE_VECTORS,
    "calibration_v1": wire.calibration(
        glove=GLOVE,
        user="alice",
        source="profile",
        h_size_cm=18.5,
        s_total=16700.0,
        offset=[12.0, -20.5, 0.0, 31.0, -9.5],
        neutral=[812.0, 1530.0, 1602.5, 1490.0, 1388.0],
        closed=[2900.0, 3500.0, 3600.0, 3400.0, 3300.0],
        created_ns=1_780_000_000_000_000_000,
        profile="/var/lib/gloved/profiles/alice/dg5-vhand-vh0042-left.json",
    ),
    "calibrate_request_v1": wire.calibrate_request("start", user="alice", hold_s=2.5),
    "calibrate_cancel_v1": wire.calibrate_request("cancel"),
    "calibrate_reply_v1": wire.calibrate_reply(
        glove=GLOVE,
        action="start",
        accepted=True,
        state=wire.GloveState.STREAMING,
        user="alice",
        message="calibration starting for user alice: follow gloved/dg5-vhand-vh0042-left/status",
    ),
    "calibrate_refused_v1": wire.calibrate_reply(
        glove=GLOVE,
        action="start",
        accepted=False,
        state=wire.GloveState.CALIBRATING,
        user=None,
        message="a calibration ritual for user alice is already running; cancel it first "
        '(action "cancel")',
    ),
    "calibrate_error_v1": wire.error_reply(
        "calibrate request: 'action' must be one of start, cancel, not None"
    ),
    "daemon_status_v1": wire.daemon_status(
        daemon="vr-pc",
        t_ns=1_781_000_003_000_000_000,
        pid=4242,
        version="0.1.0",
        uptime_s=3600.5,
        gloves={GLOVE: (STATUS, LATENCY)},
        ports=[
            wire.port_row(
                "vhand:/dev/ttyUSB1",
                wire.GloveState.WAITING,
                "cannot open vhand:/dev/ttyUSB1: [Errno 2] No such file or "
                "directory: '/dev/ttyUSB1'",
            )
        ],
    ),
}


def main() -> None:
    for name, payload in VECTORS.items():
        data = wire.pack(payload)
        (HERE / f"{name}.msgpack").write_bytes(data)
        text = json.dumps(as_f32(payload), indent=1, ensure_ascii=False)
        (HERE / f"{name}.json").write_text(text + "\n")
        print(f"{name}: {len(data)} bytes")


if __name__ == "__main__":
    main()
