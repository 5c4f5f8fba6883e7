"""The ROS 2 bridge writes what an rmw_zenoh publisher writes.

Payloads are decoded with ``rosbags`` (an independent CDR implementation with its own
JointState and TFMessage definitions), and the type hashes recomputed with its REP-2011
``hash_rihs01``; the attachment is decoded with Zenoh's own deserializer (the Rust code that
zenoh-cpp's ``zenoh::ext::Serializer`` wraps). Keys and liveliness tokens are checked field by
field against rmw_zenoh's layout (``liveliness_utils.cpp``: ``TopicInfo``, ``KeyexprIndex``,
``qos_to_keyexpr``). End to end: a real daemon on a fake VHand glove (a real pty), ``gloved-
bridge --ros2`` in its own process, and a "ROS side" Zenoh session on loopback that the bridge
connects to, as it would to an rmw_zenohd router: every pose arrives as one JointState, in
order, stamped with its read time, and the tokens and GIDs agree.
"""

from __future__ import annotations

import math
import pathlib
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np
import pytest
import xxhash
import zenoh
from daemon_helpers import ROOT, free_port, gloved, make_test_model, wait_for, zenoh_session
from rosbags.typesys import Stores, get_typestore

from gloved.bridges import cdr, ros2
from gloved.bridges.config import ConfigError, parse
from gloved.drivers.fake import FakeGlove
from gloved.drivers.vhand import VHandFake
from gloved.estimator.joints import JOINT_NAMES
from gloved.estimator.skeleton import XR_HAND_JOINTS, hand_skeleton, quat_matrix
from gloved.testing import spawn

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

POSE = {
    "glove": "dg5-vhand-vh0042-left",
    "seq": 41,
    "t_ns": 1_781_000_000_123_456_789,
    "t_mono_ns": 98_765_432_100,
    "angles": [5.0 * i - 10.0 for i in range(15)],
    "ratios": {"scissors": 0.7, "screwdriver": 0.3},
    "confidence": 0.5,
}


# ----------------------------------------------------------------------------- types and payloads
@pytest.mark.parametrize("store", [Stores.ROS2_IRON, Stores.ROS2_JAZZY, Stores.ROS2_KILTED])
def test_the_type_hashes_are_rep_2011s_of_the_type_descriptions(store: Stores) -> None:
    ts = get_typestore(store)
    for t in (ros2.JOINT_STATE, ros2.TF_MESSAGE):
        assert ts.hash_rihs01(t.name) == t.hash
        pkg, _, msg = t.name.split("/")
        assert t.dds_name == f"{pkg}::msg::dds_::{msg}_"


def test_a_joint_state_decodes_with_an_independent_cdr_reader() -> None:
    data = ros2.joint_state_payload(POSE, [f"left_{n}" for n in JOINT_NAMES])
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little-endian, options 0
    msg = TYPESTORE.deserialize_cdr(data, "sensor_msgs/msg/JointState")
    assert msg.header.stamp.sec == 1_781_000_000 and msg.header.stamp.nanosec == 123_456_789
    assert msg.header.frame_id == ""
    assert msg.name == [f"left_{n}" for n in JOINT_NAMES]
    assert np.allclose(msg.position, np.radians(POSE["angles"]), rtol=0, atol=1e-12)
    assert len(msg.velocity) == 0 and len(msg.effort) == 0
    # and byte for byte what the reference serializer writes for the same message
    assert TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/JointState") == data


def test_the_skeleton_as_tf_decodes_and_keeps_the_skeletons_numbers() -> None:
    data = ros2.tf_payload(POSE, "left", 18.5, "world", "glove_")
    assert data[:4] == b"\x00\x01\x00\x00"
    msg = TYPESTORE.deserialize_cdr(data, "tf2_msgs/msg/TFMessage")
    assert TYPESTORE.serialize_cdr(msg, "tf2_msgs/msg/TFMessage") == data
    tfs = msg.transforms
    assert len(tfs) == 1 + len(XR_HAND_JOINTS) == 27
    assert (tfs[0].header.frame_id, tfs[0].child_frame_id) == ("world", "glove_hand")
    sk = hand_skeleton(POSE["angles"], POSE["ratios"], 18.5, "left")
    for i, (joint, tf) in enumerate(zip(XR_HAND_JOINTS, tfs[1:], strict=True)):
        assert (tf.header.frame_id, tf.child_frame_id) == ("glove_hand", f"glove_{joint}")
        assert tf.header.stamp.sec == 1_781_000_000 and tf.header.stamp.nanosec == 123_456_789
        t, r = tf.transform.translation, tf.transform.rotation
        assert [t.x, t.y, t.z] == pytest.approx(sk.positions[i].tolist(), abs=1e-12)
        assert [r.x, r.y, r.z, r.w] == pytest.approx(sk.orientations[i].tolist(), abs=1e-12)


def test_the_hand_frame_turns_openxr_axes_into_rep_103s() -> None:
    m = quat_matrix(ros2.XR_TO_ROS)
    # OpenXR forward (-Z) is ROS forward (+X), OpenXR up (+Y) is ROS up (+Z), OpenXR right
    # (+X) is ROS right (-Y)
    assert m @ [0, 0, -1] == pytest.approx([1, 0, 0])
    assert m @ [0, 1, 0] == pytest.approx([0, 0, 1])
    assert m @ [1, 0, 0] == pytest.approx([0, -1, 0])


def test_cdr_aligns_from_after_the_encapsulation_header() -> None:
    w = cdr.CdrWriter()
    w.uint32(1)  # 4 bytes, then a float64 needs 4 bytes of padding
    w.float64(2.0)
    assert w.bytes() == b"\x00\x01\x00\x00" + b"\x01\x00\x00\x00" + b"\x00" * 4 + b"\x00" * 6 + (
        b"\x00\x40"
    )


# ----------------------------------------------------------------------------- keys and tokens
def test_the_data_key_is_domain_topic_type_and_hash() -> None:
    key = ros2.topic_key(7, "/gloved/left/joint_states", ros2.JOINT_STATE)
    assert key == (
        "7/gloved/left/joint_states/sensor_msgs::msg::dds_::JointState_/"
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    )
    zenoh.KeyExpr(key)  # a valid key expression


def test_qos_fields_equal_to_rmw_zenohs_defaults_are_left_empty() -> None:
    assert ros2.qos_keyexpr() == "::,:,:,:,,"
    assert ros2.qos_keyexpr(depth=10) == "::,10:,:,:,,"
    assert ros2.qos_keyexpr(depth=100) == "::,100:,:,:,,"
    assert ros2.qos_keyexpr(ros2.BEST_EFFORT, ros2.TRANSIENT_LOCAL, depth=5) == "2:1:,5:,:,:,,"


def test_tokens_have_rmw_zenohs_fields_in_order() -> None:
    zid = "e02501a4f5faaebc93f01b09ee850556"
    node = ros2.node_token(3, zid, 0, "/", "gloved")
    assert node == f"@ros2_lv/3/{zid}/0/0/NN/%/%/gloved"
    pub = ros2.publisher_token(
        3, zid, 0, 2, "/", "gloved", "/gloved/a/joint_states", ros2.JOINT_STATE, "::,10:,:,:,,"
    )
    parts = pub.split("/")
    # KeyexprIndex: AdminSpace, DomainId, Zid, Nid, Id, EntityStr, Enclave, Namespace, NodeName,
    # TopicName, TopicType, TopicTypeHash, TopicQoS
    assert parts == [
        "@ros2_lv", "3", zid, "0", "2", "MP", "%", "%", "gloved", "%gloved%a%joint_states",
        "sensor_msgs::msg::dds_::JointState_", ros2.JOINT_STATE.hash, "::,10:,:,:,,",
    ]  # fmt: skip
    assert all(parts)  # rmw_zenoh refuses a token with an empty part
    zenoh.KeyExpr(pub)


def test_the_gid_is_xxh3_128_of_the_token_low_half_first() -> None:
    token = "@ros2_lv/0/abc/0/1/MP/%/%/gloved/%tf/x/y/::,100:,:,:,,"
    h = xxhash.xxh3_128_intdigest(token.encode())
    g = ros2.gid(token)
    assert len(g) == 16
    assert int.from_bytes(g[:8], "little") == h & (2**64 - 1)
    assert int.from_bytes(g[8:], "little") == h >> 64


def test_the_attachment_is_what_zenohs_serializer_writes() -> None:
    g = bytes(range(16))
    data = ros2.attachment(5, 1_781_000_000_123_456_789, g)
    assert len(data) == 33
    expected = zenoh.ext.z_serialize(
        (zenoh.ext.Int64(5), zenoh.ext.Int64(1_781_000_000_123_456_789), g)
    )
    assert data == expected.to_bytes()
    seq, ts, gg = zenoh.ext.z_deserialize(
        tuple[zenoh.ext.Int64, zenoh.ext.Int64, bytes], zenoh.ZBytes(data)
    )
    assert (int(seq), int(ts), gg) == (5, 1_781_000_000_123_456_789, g)
    assert ros2.parse_attachment(data) == (5, 1_781_000_000_123_456_789, g)


@pytest.mark.parametrize(
    ("glove", "name"),
    [
        ("dg5-vhand-vh0042-left", "dg5_vhand_vh0042_left"),
        ("5dt-ultra-a1b2c3-right", "g5dt_ultra_a1b2c3_right"),
        ("lucidgloves-dev_pts_3-unknown", "lucidgloves_dev_pts_3_unknown"),
        ("a_-b", "a_b"),
    ],
)
def test_glove_ids_become_ros_name_tokens(glove: str, name: str) -> None:
    assert ros2.ros_name(glove) == name


def test_the_ros2_section_is_checked() -> None:
    cfg = parse({"ros2": {"enabled": True, "domain_id": 5, "connect": ["tcp/127.0.0.1:7447"]}})
    assert cfg.ros2.enabled and cfg.ros2.domain_id == 5
    assert cfg.ros2.connect == ("tcp/127.0.0.1:7447",)
    for bad in (
        {"domain_id": 300},
        {"domain_id": "0"},
        {"joint_states_topic": "joint_states"},
        {"joint_states_topic": "/a-b"},
        {"tf_topic": "/9tf"},
        {"node_name": "glo ved"},
        {"colour": "red"},
    ):
        with pytest.raises(ConfigError, match=r"\[ros2\]"):
            parse({"ros2": bad})
    with pytest.raises(ConfigError, match="unknown section"):
        parse({"rosetta": {"enabled": True}})


def test_tf_rate_hz_thins_the_skeleton_not_the_joint_states() -> None:
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    session = zenoh.open(conf)
    try:
        bridge = ros2.Ros2Bridge(session, ros2.Ros2Config(enabled=True, tf_rate_hz=0.05))
        for _ in range(3):
            bridge.on_pose(POSE, "left", None)
        assert bridge.joint_states[POSE["glove"]].seq == 3
        assert bridge.tf is not None and bridge.tf.seq == 1
        bridge.close()
    finally:
        session.close()


# ----------------------------------------------------------------------------- end to end
class RosSide:
    """A Zenoh session standing in for a ROS 2 system's router: listens on loopback and keeps
    every sample on the domain's keys and every liveliness token."""

    def __init__(self, domain: int) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        conf = zenoh.Config()
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints", f'["{self.endpoint}"]')
        self.session = zenoh.open(conf)
        self.samples: list[tuple[str, bytes, bytes]] = []
        self.lock = threading.Lock()
        self.sub = self.session.declare_subscriber(f"{domain}/**", self._on)
        self.domain = domain

    def _on(self, s: Any) -> None:
        att = s.attachment.to_bytes() if s.attachment is not None else b""
        with self.lock:
            self.samples.append((str(s.key_expr), s.payload.to_bytes(), att))

    def tokens(self) -> list[str]:
        replies = self.session.liveliness().get(f"@ros2_lv/{self.domain}/**", timeout=2.0)
        return [str(r.ok.key_expr) for r in replies if r.ok is not None]

    def on(self, key: str) -> list[tuple[bytes, bytes]]:
        with self.lock:
            return [(p, a) for k, p, a in self.samples if k == key]

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def _bridge(args: list[str]) -> subprocess.Popen[str]:
    return spawn(
        [sys.executable, "-m", "gloved.bridges.main", *args],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        cwd=ROOT,
    )


def _stop(proc: subprocess.Popen[str]) -> str:
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


@pytest.mark.slow
def test_every_pose_arrives_as_a_joint_state_in_order(tmp_path: pathlib.Path) -> None:
    models = tmp_path / "models"
    make_test_model(models)
    ep = f"tcp/127.0.0.1:{free_port()}"
    fake = FakeGlove(VHandFake(glove_id=7), rate_hz=200.0, seed=7)
    ros_side = RosSide(domain=4)
    config = tmp_path / "gloved.toml"
    # every pose arrives on a loaded machine (see tests/test_daemon_stream.py)
    config.write_text('[publish]\npose_congestion = "block"\n')
    bridge_conf = tmp_path / "bridge.toml"
    bridge_conf.write_text(
        f'[ros2]\nenabled = true\ndomain_id = 4\nconnect = ["{ros_side.endpoint}"]\n'
        'joint_prefix = "g_"\nframe_id = "world"\ntf_rate_hz = 0\n'  # one skeleton per pose
    )
    poses: list[dict[str, Any]] = []
    proc = None
    try:
        fake.start()
        args = ["--config", str(config), "--listen", ep, "--model-dir", str(models)]
        args += ["--profile-dir", str(tmp_path / "profiles"), "--no-calibrate"]
        args += ["--port", f"vhand:{fake.path}"]
        with gloved(args) as daemon:
            proc = _bridge(["--config", str(bridge_conf), "--connect", ep])
            pose_session = zenoh_session(ep)
            import msgpack

            lock = threading.Lock()

            def on_pose(s: Any) -> None:
                with lock:
                    poses.append(msgpack.unpackb(s.payload.to_bytes()))

            sub = pose_session.declare_subscriber("gloved/*/pose", on_pose)
            try:
                got = wait_for(lambda: len(ros_side.samples) > 20, 60)
                assert got, f"no ROS samples; bridge: {daemon.log[-2000:]}"
                time.sleep(2.0)
                fake.mute()  # no more poses: everything sent can arrive
                time.sleep(1.5)
            finally:
                sub.undeclare()
                pose_session.close()
            tokens = ros_side.tokens()
        err = _stop(proc)
        proc = None
    finally:
        fake.close()
        if proc is not None:
            _stop(proc)
        ros_side.close()
    glove = poses[0]["glove"]
    topic = f"/gloved/{ros2.ros_name(glove)}/joint_states"
    js_key = ros2.topic_key(4, topic, ros2.JOINT_STATE)
    tf_key = ros2.topic_key(4, "/tf", ros2.TF_MESSAGE)
    js = ros_side.on(js_key)
    assert len(js) > 100, (sorted({k for k, _, _ in ros_side.samples}), err)

    # JointStates in order, each the pose with that read time. The publisher drops what Zenoh
    # cannot send at once (CongestionControl.DROP, as rmw_zenoh does for a KEEP_LAST topic: a
    # slow ROS subscriber must not stall the bridge), so on a starved machine a burst can be
    # lost; the attachment's sequence numbers show it as a gap, which must stay rare. The
    # 1 kHz loss figure is bench/bench_bridges.py's.
    atts = [ros2.parse_attachment(a) for _, a in js]
    seqs = [s for s, _, _ in atts]
    assert seqs == sorted(set(seqs)), "JointStates out of order or twice"
    missing = seqs[-1] - seqs[0] + 1 - len(seqs)
    assert missing <= 0.05 * len(seqs), f"{missing} JointStates lost of {len(seqs) + missing}"
    msgs = [TYPESTORE.deserialize_cdr(p, "sensor_msgs/msg/JointState") for p, _ in js]
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs]
    by_t = {p["t_ns"]: p for p in poses if p["glove"] == glove}
    # while both the bridge and this test's pose subscriber listened: the poses, once, in order
    # (all of them but the gaps above)
    lo, hi = max(stamps[0], min(by_t)), min(stamps[-1], max(by_t))
    overlap = [t for t in stamps if lo <= t <= hi]
    published = [t for t in sorted(by_t) if lo <= t <= hi]
    assert overlap == [t for t in published if t in set(overlap)]
    assert len(published) - len(overlap) <= missing
    assert len(overlap) > 100
    for m, t in zip(msgs, stamps, strict=True):
        assert m.name == [f"g_{n}" for n in JOINT_NAMES]
        if t in by_t:
            assert np.allclose(m.position, np.radians(by_t[t]["angles"]), atol=1e-6)
    # source timestamps: the bridge's clock at the put, after the read
    assert all(ts >= t for (_, ts, _), t in zip(atts, stamps, strict=True))

    # the skeleton on /tf, one message per JointState
    tf = ros_side.on(tf_key)
    assert abs(len(tf) - len(js)) <= 1
    tfm = TYPESTORE.deserialize_cdr(tf[-1][0], "tf2_msgs/msg/TFMessage")
    assert tfm.transforms[0].header.frame_id == "world"
    assert {t.child_frame_id for t in tfm.transforms[1:]} == {
        f"{ros2.ros_name(glove)}_{j}" for j in XR_HAND_JOINTS
    }
    for t in tfm.transforms[1:]:
        r = t.transform.rotation
        assert math.isclose(r.x**2 + r.y**2 + r.z**2 + r.w**2, 1.0, abs_tol=1e-6)

    # liveliness: the node and both publishers, tokens as rmw_zenoh writes them, and each
    # publisher's attachment GID the hash of its token
    node = [t for t in tokens if "/NN/" in t]
    pubs = {t.split("/")[9]: t for t in tokens if "/MP/" in t}
    assert len(node) == 1 and node[0].endswith("/0/0/NN/%/%/gloved"), tokens
    zid = node[0].split("/")[2]
    assert set(pubs) == {ros2.mangle(topic), "%tf"}, tokens
    assert pubs[ros2.mangle(topic)] == ros2.publisher_token(
        4, zid, 0, int(pubs[ros2.mangle(topic)].split("/")[4]), "/", "gloved", topic,
        ros2.JOINT_STATE, "::,10:,:,:,,",
    )  # fmt: skip
    assert pubs["%tf"].endswith("/tf2_msgs::msg::dds_::TFMessage_/" + ros2.TF_MESSAGE.hash
                                + "/::,100:,:,:,,")  # fmt: skip
    assert {g for _, _, g in atts} == {ros2.gid(pubs[ros2.mangle(topic)])}
    assert ros2.parse_attachment(tf[0][1])[2] == ros2.gid(pubs["%tf"])
