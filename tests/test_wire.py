"""The wire contract: the page, the golden vectors and the daemon's messages agree.

The daemon builds every message with the builders of gloved.daemon.wire, and the golden vectors
are written by docs/golden/build_golden.py with the same builders; here the vectors on disk are
held to those builders, the page's examples and field tables to the vectors, and the vectors are
decoded by a generic msgpack decoder in Python and by a hand-written one in JavaScript.
"""

from __future__ import annotations

import importlib.util
import json
import pathlib
import re
import shutil
import struct
import subprocess

import msgpack
import pytest

from gloved.daemon import wire

ROOT = pathlib.Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "docs" / "golden"
CONTRACT = (ROOT / "docs" / "wire-contract.md").read_text()
NAMES = sorted(p.stem for p in GOLDEN.glob("*.msgpack"))

# the joint order as the contract page writes it
JOINTS_IN_SPEC = re.search(r"fixed order: `([a-z_, ]+)`", CONTRACT)


#: page section -> the golden vectors of that message kind
SECTIONS = {
    "Pose": ("pose_v1", "pose_v1_calibrating"),
    "Latency": ("latency_v1",),
    "Status": (
        "status_v1_calibrating",
        "status_v1_detected",
        "status_v1_identified",
        "status_v1_streaming",
        "status_v1_lost",
    ),
    "Raw": ("raw_v1",),
    "Skeleton": ("skeleton_v1",),
    "Calibration": ("calibration_v1",),
    "Calibrate": (
        "calibrate_reply_v1",
        "calibrate_request_v1",
        "calibrate_refused_v1",
        "calibrate_cancel_v1",
    ),
    "Daemon status": ("daemon_status_v1",),
}


def _expected(name: str) -> dict:
    return json.loads((GOLDEN / f"{name}.json").read_text())


def _builder_vectors() -> dict:
    spec = importlib.util.spec_from_file_location("build_golden", GOLDEN / "build_golden.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.VECTORS


def _f32(obj: object) -> object:
    """``obj`` with every float rounded to binary32, as a decoder reads it back."""
    if isinstance(obj, float):
        return struct.unpack(">f", struct.pack(">f", obj))[0]
    if isinstance(obj, dict):
        return {k: _f32(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_f32(v) for v in obj]
    return obj


def _section(title: str) -> str:
    return CONTRACT.split(f"\n## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_golden_vectors_exist() -> None:
    assert {n for names in SECTIONS.values() for n in names} <= set(NAMES)


def test_golden_files_are_what_the_builders_write() -> None:
    """The vectors on disk are the builders' output (rerun docs/golden/build_golden.py)."""
    vectors = _builder_vectors()
    assert set(vectors) == set(NAMES)
    for name, payload in vectors.items():
        assert wire.pack(payload) == (GOLDEN / f"{name}.msgpack").read_bytes(), name
        assert _f32(json.loads(json.dumps(payload))) == _expected(name), name


def test_the_pages_examples_are_the_golden_vectors() -> None:
    examples = re.findall(
        r"Example \(`docs/golden/([a-z0-9_]+)\.json`\)[^\n]*:\n\n```json\n"
        r"(.*?)```",
        CONTRACT,
        flags=re.S,
    )
    shown = {name for name, _ in examples}
    assert shown == {names[0] for names in SECTIONS.values()} | {
        "calibrate_request_v1",
        "calibrate_error_v1",
    }
    for name, text in examples:
        assert _f32(json.loads(text)) == _expected(name), name


@pytest.mark.parametrize("title", sorted(SECTIONS))
def test_each_field_table_lists_the_messages_fields(title: str) -> None:
    """Every field a builder writes is in the page's table, and every documented field is in
    a vector (optional ones in at least one)."""
    rows = re.findall(r"^\| (`[^|]+`) \|", _section(title), flags=re.M)
    documented = {f for row in rows for f in re.findall(r"`([a-z_0-9]+)`", row)}
    fields = {f for name in SECTIONS[title] for f in _expected(name)}
    assert fields == documented


class _Payload:
    """A stand-in for a Zenoh query payload."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def __len__(self) -> int:
        return len(self.data)

    def to_bytes(self) -> bytes:
        return self.data


def test_the_daemon_reads_the_calibrate_request_it_documents() -> None:
    from gloved.daemon.channel import parse_calibrate_request

    request = parse_calibrate_request(
        _Payload((GOLDEN / "calibrate_request_v1.msgpack").read_bytes())
    )
    expected = _expected("calibrate_request_v1")
    assert (request.action, request.user, request.hold_s) == (
        expected["action"],
        expected["user"],
        expected["hold_s"],
    )
    cancel = parse_calibrate_request(
        _Payload((GOLDEN / "calibrate_cancel_v1.msgpack").read_bytes())
    )
    assert cancel.action == "cancel"
    with pytest.raises(ValueError, match="'action' must be one of start, cancel") as err:
        parse_calibrate_request(_Payload(wire.pack({"user": "alice"})))
    assert wire.error_reply(str(err.value)) == _expected("calibrate_error_v1")


def test_a_calibrate_request_needs_an_action_and_ignores_unknown_fields() -> None:
    """No payload, an empty one or one without a valid action starts nothing; fields the daemon
    does not know are ignored, as the contract asks of every decoder."""
    from gloved.daemon.channel import parse_calibrate_request

    for bad in (
        None,
        _Payload(b""),
        _Payload(wire.pack({})),
        _Payload(wire.pack({"action": "START"})),
        _Payload(wire.pack({"action": 1})),
    ):
        with pytest.raises(ValueError, match=r"payload is needed|'action' must be"):
            parse_calibrate_request(bad)
    request = parse_calibrate_request(
        _Payload(
            wire.pack({"action": "start", "user": "bob", "hands": 2, "v": 1, "future": {"x": [1]}})
        )
    )
    assert (request.action, request.user, request.hold_s) == ("start", "bob", None)


@pytest.mark.parametrize(
    "user", ["../etc", "a/b", "Bob", "-x", ".hidden", "", "x" * 33, "caf\u00e9", "a b", "a\x00b"]
)
def test_user_names_that_are_paths_or_variants_are_refused(user: str) -> None:
    from gloved.daemon.channel import parse_calibrate_request
    from gloved.daemon.profiles import ProfileStore

    with pytest.raises(ValueError, match="'user' must be 1-32 lowercase"):
        parse_calibrate_request(_Payload(wire.pack({"action": "start", "user": user})))
    with pytest.raises(ValueError, match="must be 1-32 lowercase"):
        ProfileStore(pathlib.Path("/nonexistent")).path(user, "g")
    assert wire.USER_RE.fullmatch("alice_2-b") and wire.USER_RE.fullmatch("x" * 32)


def test_pattern_names_are_one_vocabulary_in_vectors_and_stream() -> None:
    """The golden vectors' pattern names and what the daemon publishes for each shipped model
    (the channel maps a model's names with ``wire.pattern_key``) come from one vocabulary."""
    from gloved.daemon import hand

    assert wire.pattern_key("Lateral Contact") == "lateral_contact"
    assert wire.pattern_key("Hook-like") == "hook_like" and wire.pattern_key("MC2") == "mc2"
    for name in NAMES:
        obj = _expected(name)
        for st in [obj, *[g["status"] for g in obj.get("gloves", {}).values()]]:
            for p in [*st.get("ratios", {}), *st.get("patterns", [])]:
                assert p in wire.PATTERNS, (name, p)
    models = ROOT / "gloved" / "models"
    for path in sorted(models.glob("*.npz")):
        cache = hand.ModelCache(str(models))
        model = cache.get(path.stem)
        names = [wire.pattern_key(p) for p in hand.pattern_names(model)]
        assert names and set(names) <= set(wire.PATTERNS), (path.name, names)
    section = _section("Pose")
    for p in wire.PATTERNS:
        assert f"`{p}`" in section, p


def test_latency_counters_are_the_drivers_names() -> None:
    """The counters carry the driver's names (``skipped_<kind>``, base.Glove), and ``corrupt``
    counts the ``skipped_*`` frames the way the daemon does."""
    from gloved.daemon.reader import corrupt_count

    lat = _expected("latency_v1")
    assert all(
        re.fullmatch(r"frames|stalls|skipped_[a-z_]+|dropped[a-z_]*", k) for k in lat["counters"]
    )
    assert lat["corrupt"] == corrupt_count(lat["counters"])


def test_no_message_is_built_or_packed_outside_wire() -> None:
    """wire.py is the only place in the daemon that names the schema or packs msgpack."""
    for path in sorted((ROOT / "daemon").glob("*.py")):
        if path.name in ("wire.py", "__init__.py"):
            continue
        text = path.read_text()
        assert "SCHEMA_VERSION" not in text and "import msgpack" not in text, path.name
        assert not re.search(r"""\{\s*["']v["']\s*:""", text), path.name


def test_the_ritual_steps_are_the_documented_ones() -> None:
    from gloved.daemon.ritual import STEPS

    row = next(r for r in _section("Status").splitlines() if r.startswith("| `ritual` |"))
    documented = re.search(r"`step` \(([^)]*)\)", row)
    assert documented is not None
    assert set(re.findall(r"`([a-z_]+)`", documented.group(1))) == {
        step for step, _, _ in STEPS
    } | {"done", "failed"}


def test_every_glove_state_has_a_golden_status() -> None:
    """One status vector per state of the state machine, named on the page's Status section."""
    states = {_expected(name)["state"] for name in SECTIONS["Status"]}
    assert states == set(wire.STATES)
    for name in SECTIONS["Status"]:
        assert f"`{name}`" in _section("Status"), name
        if _expected(name)["state"] != "CALIBRATING":
            assert _expected(name)["ritual"] is None, name


def test_states_are_one_vocabulary() -> None:
    assert wire.STATES == ("DETECTED", "IDENTIFIED", "CALIBRATING", "STREAMING", "LOST")
    assert all(f"`{s}`" in _section("Status") for s in wire.STATES)
    assert all(f"`{s}`" in _section("Daemon status") for s in wire.PORT_STATES)
    assert {s.value for s in wire.GloveState} == set(wire.STATES) | set(wire.PORT_STATES)


@pytest.mark.parametrize("name", NAMES)
def test_golden_decodes_to_documented_values(name: str) -> None:
    data = (GOLDEN / f"{name}.msgpack").read_bytes()
    assert data[0] & 0xF0 == 0x80 or data[0] in (0xDE, 0xDF), "top level is a msgpack map"
    decoded = msgpack.unpackb(data, raw=False)
    assert decoded == _expected(name)
    if name not in ("calibrate_request_v1", "calibrate_cancel_v1"):  # a request: its fields
        assert decoded["v"] == 1


@pytest.mark.parametrize("name", NAMES)
def test_encoder_reproduces_golden_bytes(name: str) -> None:
    assert wire.pack(_expected(name)) == (GOLDEN / f"{name}.msgpack").read_bytes()


def test_pose_fields_match_the_contract_table() -> None:
    pose = msgpack.unpackb((GOLDEN / "pose_v1.msgpack").read_bytes(), raw=False)
    section = CONTRACT.split("## Pose", 1)[1].split("\n## ", 1)[0]
    documented = re.findall(r"^\| `([a-z_]+)` \|", section, flags=re.M)
    assert set(pose) == set(documented)
    assert JOINTS_IN_SPEC is not None
    joints = tuple(j.strip() for j in JOINTS_IN_SPEC.group(1).split(","))
    assert joints == wire.JOINT_NAMES
    assert len(pose["angles"]) == 15 and len(pose["raw"]) == 5
    assert abs(sum(pose["ratios"].values()) - 1.0) < 1e-6
    # floats are binary32 on the wire: 0xca markers, no 0xcb
    data = (GOLDEN / "pose_v1.msgpack").read_bytes()
    assert data.count(b"\xca") >= 15 + 5 + 1
    wire.check_pose(pose)


def test_every_key_of_the_contract_is_built_by_wire() -> None:
    leaves = ("pose", "latency", "status", "raw", "skeleton", "alive", "calibration")
    for leaf in (*leaves, wire.CALIBRATE):
        assert f"`gloved/<glove>/{leaf}`" in CONTRACT
        assert wire.key("g", leaf) == f"gloved/g/{leaf}"
    assert wire.CALIBRATE.startswith("@")  # a verbatim chunk: no wildcard matches it
    assert wire.daemon_key("My Host.local", "status") == "gloved/@daemon/my_host_local/status"


@pytest.mark.parametrize(
    ("parts", "expected"),
    [
        (("dg5-vhand", "VH0042", "left"), "dg5-vhand-vh0042-left"),
        (("lucidgloves", "/dev/pts/3", ""), "lucidgloves-dev_pts_3-unknown"),
        (("5dt-ultra", "a*b$c?#d/@e", "right"), "5dt-ultra-a_b_c_d_e-right"),
        (("5dt-ultra", "", "RIGHT"), "5dt-ultra-unknown-right"),
    ],
)
def test_glove_id_is_one_safe_chunk(parts: tuple[str, str, str], expected: str) -> None:
    gid = wire.glove_id(*parts)
    assert gid == expected
    assert re.fullmatch(r"[a-z0-9_-]+", gid)


def test_unpack_rejects_bad_payloads() -> None:
    for bad in (b"\xc1", b"\x93\x01\x02\x03", b"\xa3abc", b"\x81\x01\x02"):
        with pytest.raises(ValueError):
            wire.unpack(bad)
    with pytest.raises(ValueError, match="limit"):
        wire.unpack(b"\x80" + b"\x00" * 70000)


def test_check_pose_names_the_bad_field() -> None:
    pose = _expected("pose_v1")
    wire.check_pose(pose)
    with pytest.raises(ValueError, match="'angles'"):
        wire.check_pose({**pose, "angles": [1.0] * 14})
    with pytest.raises(ValueError, match="'seq'"):
        wire.check_pose({k: v for k, v in pose.items() if k != "seq"})


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
@pytest.mark.parametrize("name", NAMES)
def test_node_decoder_reads_golden_vectors(name: str) -> None:
    """A second language: the hand-written JavaScript decoder in docs/golden (no npm needed)."""
    proc = subprocess.run(
        ["node", str(GOLDEN / "decode_msgpack.js"), str(GOLDEN / f"{name}.msgpack")],
        capture_output=True,
        text=True,
        timeout=30,
        check=True,
    )
    assert json.loads(proc.stdout) == _expected(name)


def test_the_wire_order_is_the_estimators_output_order():
    from gloved.estimator import JOINT_NAMES

    assert wire.JOINT_NAMES == JOINT_NAMES


def test_the_skeleton_vector_is_the_skeleton_of_the_pose_vector() -> None:
    """skeleton_v1 is what the daemon computes for pose_v1 (left hand, 18.5 cm), in the
    page's joint order (the estimator's), with unit quaternions; a decoder's checks hold."""
    from gloved.daemon import hand
    from gloved.estimator.skeleton import XR_HAND_JOINTS

    assert wire.SKELETON_JOINTS == XR_HAND_JOINTS
    order = re.search(r"fixed skeleton order:\s*`([a-z_,\s]+)`", _section("Skeleton"))
    assert order is not None
    assert tuple(j.strip() for j in order.group(1).split(",")) == XR_HAND_JOINTS
    skel, pose = _expected("skeleton_v1"), _expected("pose_v1")
    wire.check_skeleton(skel)
    assert (skel["glove"], skel["seq"], skel["t_ns"], skel["t_mono_ns"]) == (
        pose["glove"],
        pose["seq"],
        pose["t_ns"],
        pose["t_mono_ns"],
    )
    positions, orientations, radii = hand.skeleton(
        pose["angles"], pose["ratios"], skel["h_size_cm"], skel["hand"]
    )
    assert skel["positions"] == pytest.approx(positions, abs=1e-5)
    assert skel["orientations"] == pytest.approx(orientations, abs=1e-5)
    assert skel["radii"] == pytest.approx(radii, abs=1e-5)
    q = skel["orientations"]
    for i in range(26):
        assert sum(c * c for c in q[4 * i : 4 * i + 4]) == pytest.approx(1.0, abs=1e-5)
    assert wire.skeleton_hand("unknown") == "right" and wire.skeleton_hand("left") == "left"
    with pytest.raises(ValueError, match="'positions'"):
        wire.check_skeleton({**skel, "positions": skel["positions"][:-3]})
    with pytest.raises(ValueError, match="'hand'"):
        wire.check_skeleton({**skel, "hand": "unknown"})
