"""ROS 2 without a bridge: the poses as ROS 2 topics, spoken the way rmw_zenoh speaks them.

A ROS 2 system running ``rmw_zenoh_cpp`` (``RMW_IMPLEMENTATION=rmw_zenoh_cpp``) sees, for every
glove, a ``sensor_msgs/msg/JointState`` topic (the 15 joints by name, radians, stamped with the
read time) and the hand skeleton on ``/tf`` (``tf2_msgs/msg/TFMessage``), published by a node
``/gloved`` — ``ros2 topic list``, ``ros2 topic echo`` and rviz work on them — with no ROS
installed here and no bridge process: this module writes the Zenoh keys, payloads, attachments
and liveliness tokens an ``rmw_zenoh_cpp`` publisher writes.

Formats, as rmw_zenoh writes them (``ros2/rmw_zenoh``, ``rmw_zenoh_cpp/src/detail/``; the
zenoh 1.x releases, where ``rmw_publisher_data.cpp`` declares an ``AdvancedPublisher``; line
numbers are of the commits named):

- **Data key expression** ``<domain_id>/<topic without leading/trailing '/'>/<type name>/<type
  hash>``: ``liveliness_utils.cpp`` (commit 3411fdec), ``TopicInfo::TopicInfo``, lines 76-94;
  the publisher is declared on it in ``rmw_publisher_data.cpp`` (commit 3e19ec73),
  ``PublisherData::make`` (``zenoh::KeyExpr pub_ke(entity->topic_info()->topic_keyexpr_)``).
  E.g. ``0/gloved/dg5_vhand_vh0042_left/joint_states/sensor_msgs::msg::dds_::JointState_/
  RIHS01_a13e…260e``.
- **Type name** ``<package>::msg::dds_::<Message>_``: the DDS name ``rosidl_typesupport_fastrtps``
  gives (``message_type_support.cpp`` commit 24ada2ff, ``_create_type_name``).
- **Type hash** ``RIHS01_<sha256 hex>`` of REP-2011's type description
  (``rosidl_stringify_type_hash`` in ``PublisherData::make``). The two used here,
  :data:`JOINT_STATE` and :data:`TF_MESSAGE`, are the ones ``ros2 topic info --verbose`` prints
  for these types on Iron, Jazzy and later; the tests recompute them from the type
  descriptions with ``rosbags`` (``Typestore.hash_rihs01``, an independent REP-2011
  implementation).
- **Payload**: CDR little-endian, the encapsulation header ``00 01 00 00`` first
  (``type_support.cpp`` commit 81d03612, ``TypeSupport::serialize_ros_message`` calls
  ``ser.serialize_encapsulation()``); :mod:`gloved.bridges.cdr` writes it.
- **Attachment**, on every put: ``zenoh::ext::Serializer`` of (``int64`` sequence number,
  ``int64`` source timestamp, ``std::array<uint8_t, 16>`` publisher GID)
  (``attachment_helpers.cpp`` commit 534747dc, ``AttachmentData::serialize_to_zbytes``, lines
  67-74). Zenoh's serializer writes the integers little-endian and the array as a sequence:
  a LEB128 length (one byte, ``0x10``) then the 16 bytes (zenoh-cpp
  ``include/zenoh/api/ext/serialization.hxx``: ``std::array`` goes through
  ``__serialize_sequence_with_serializer``). 33 bytes in all. The sequence number starts at 1
  per publisher (``PublisherData::PublisherData``: ``sequence_number_(1)``) and the source
  timestamp is the system clock in ns at the put (``get_system_time_in_ns``).
- **GID**: XXH3-128 of the publisher's liveliness key expression, the low 64 bits then the high
  64 bits, each little-endian (``liveliness_utils.cpp`` commit 3411fdec, ``Entity::Entity``,
  the ``simplified_XXH3_128bits`` call at its end; ``simplified_xxhash3.cpp`` is XXH3 with
  the default secret and seed 0, which ``xxhash.xxh3_128_intdigest`` computes).
- **Liveliness tokens** ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/
  <namespace>/<node name>[/<topic>/<type>/<type hash>/<qos>]``, every name with ``/``
  replaced by ``%`` (``mangle_name``), kinds ``NN`` (node) and ``MP`` (publisher)
  (``liveliness_utils.cpp``: the ``KeyexprIndex`` enum and ``ADMIN_SPACE`` ... ``CLI_STR``
  constants, lines 100-131, and the key assembled in ``Entity::Entity``). A node's entity id
  is its node id (``rmw_node_data.cpp``, ``NodeData::make``: ``std::to_string(id)`` twice).
  The zid is the session's Zenoh id as text (``zid.to_string()`` in ``Entity::make``; Python's
  ``str(session.info.zid())`` is the same Rust ``Display``).
- **QoS in the token**: ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:
  <lifespan s>,<ns>:<liveliness>,<lease s>,<ns>``, each field empty when it equals rmw_zenoh's
  default (``liveliness_utils.cpp``, ``qos_to_keyexpr``; defaults in ``qos.cpp`` commit
  13225454, lines 17-33: reliable, volatile, keep last, depth 42, durations infinite,
  liveliness automatic). Enum numbers are ``rmw/types.h``'s: reliable 1, best effort 2;
  transient local 1, volatile 2; keep last 1, keep all 2. JointState goes out reliable,
  volatile, depth 10 (``::,10:,:,:,,``), ``/tf`` depth 100 like tf2's broadcaster
  (``::,100:,:,:,,``).

The skeleton on ``/tf``: per glove a frame ``<prefix><glove>_hand`` under the configured parent
frame, rotated from OpenXR's axes (+Y up, −Z forward) to REP-103's (+X forward, +Z up), and
under it the 26 OpenXR joints as frames ``<prefix><glove>_<joint>`` with the positions and
orientations of :func:`gloved.estimator.skeleton.hand_skeleton` (each joint frame keeps
XR_EXT_hand_tracking's axes).

Not done: services, parameters, ``/rosout`` and the type-description service (``ros2 topic
info`` and ``echo`` do not need them).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import re
import struct
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import xxhash

from gloved.estimator.joints import JOINT_NAMES
from gloved.estimator.skeleton import XR_HAND_JOINTS, hand_skeleton

from . import cdr

#: the liveliness admin space of rmw_zenoh
ADMIN_SPACE = "@ros2_lv"
NODE_KIND, PUB_KIND = "NN", "MP"
#: highest ROS_DOMAIN_ID (REP: domain ids 0-232 for the default port mapping)
DOMAIN_ID_MAX = 232
#: length of an rmw GID (``RMW_GID_STORAGE_SIZE``)
GID_SIZE = 16
#: rmw/types.h numbers
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
#: rmw_zenoh's defaults (qos.cpp): a field equal to its default is left empty in a token
DEFAULT_QOS = (RELIABLE, VOLATILE, KEEP_LAST, 42)
#: OpenXR axes (+X right, +Y up, -Z forward) in REP-103's (+X forward, +Y left, +Z up):
#: the rotation whose matrix has rows (0, 0, -1), (-1, 0, 0), (0, 1, 0), as (x, y, z, w)
XR_TO_ROS = (0.5, -0.5, -0.5, 0.5)


@dataclasses.dataclass(frozen=True)
class RosType:
    """A message type: ROS name, the DDS type name rmw_zenoh puts in keys, its RIHS01 hash."""

    name: str
    dds_name: str
    hash: str


JOINT_STATE = RosType(
    "sensor_msgs/msg/JointState",
    "sensor_msgs::msg::dds_::JointState_",
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
)
TF_MESSAGE = RosType(
    "tf2_msgs/msg/TFMessage",
    "tf2_msgs::msg::dds_::TFMessage_",
    "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
)


# ----------------------------------------------------------------------------- names and keys
_NOT_ROS = re.compile(r"[^A-Za-z0-9]+")


def ros_name(glove: str) -> str:
    """A glove id as one ROS name token: runs of other characters become one ``_`` (ROS names
    allow no ``-`` and no ``__``), and a token that would start with a digit gets ``g``."""
    token = _NOT_ROS.sub("_", glove).strip("_") or "unknown"
    return f"g{token}" if token[0].isdigit() else token


def mangle(name: str) -> str:
    """rmw_zenoh's ``mangle_name``: every ``/`` becomes ``%``."""
    return name.replace("/", "%")


def topic_key(domain_id: int, topic: str, rtype: RosType) -> str:
    """The key expression a topic's samples are put on (``TopicInfo::TopicInfo``)."""
    return f"{domain_id}/{topic.strip('/')}/{rtype.dds_name}/{rtype.hash}"


def qos_keyexpr(
    reliability: int = RELIABLE,
    durability: int = VOLATILE,
    history: int = KEEP_LAST,
    depth: int = 42,
) -> str:
    """The QoS part of a token (``qos_to_keyexpr``): a field equal to rmw_zenoh's default is
    empty; deadline, lifespan and liveliness are always the defaults here."""
    d_rel, d_dur, d_hist, d_depth = DEFAULT_QOS

    def f(x: int, default: int) -> str:
        return "" if x == default else str(x)

    return (
        f"{f(reliability, d_rel)}:{f(durability, d_dur)}:{f(history, d_hist)},{f(depth, d_depth)}"
        ":,:,:,,"
    )


def node_token(domain_id: int, zid: str, node_id: int, namespace: str, name: str,
               enclave: str = "/") -> str:  # fmt: skip
    """The liveliness token of a node (kind ``NN``; its entity id is its node id)."""
    return "/".join(
        (ADMIN_SPACE, str(domain_id), zid, str(node_id), str(node_id), NODE_KIND,
         mangle(enclave), mangle(namespace), mangle(name))
    )  # fmt: skip


def publisher_token(
    domain_id: int,
    zid: str,
    node_id: int,
    entity_id: int,
    namespace: str,
    node: str,
    topic: str,
    rtype: RosType,
    qos: str,
    enclave: str = "/",
) -> str:
    """The liveliness token of a publisher (kind ``MP``)."""
    return "/".join(
        (ADMIN_SPACE, str(domain_id), zid, str(node_id), str(entity_id), PUB_KIND,
         mangle(enclave), mangle(namespace), mangle(node), mangle(topic), mangle(rtype.dds_name),
         mangle(rtype.hash), qos)
    )  # fmt: skip


def gid(token: str) -> bytes:
    """An entity's 16-byte GID: XXH3-128 of its liveliness token, low then high 64 bits, LE."""
    h = xxhash.xxh3_128_intdigest(token.encode("utf-8"))
    return struct.pack("<QQ", h & 0xFFFF_FFFF_FFFF_FFFF, h >> 64)


_ATTACHMENT = struct.Struct("<qqB16s")


def attachment(sequence_number: int, source_timestamp_ns: int, publisher_gid: bytes) -> bytes:
    """The 33-byte attachment of one sample: seq, source timestamp (int64 LE), then the GID as
    a zenoh-serialized sequence (length byte 16, the bytes)."""
    return _ATTACHMENT.pack(sequence_number, source_timestamp_ns, GID_SIZE, publisher_gid)


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp ns, GID) of an attachment written as rmw_zenoh does."""
    seq, ts, n, g = _ATTACHMENT.unpack(data)
    if n != GID_SIZE:
        raise ValueError(f"GID length byte {n}, expected {GID_SIZE}")
    return seq, ts, g


# ----------------------------------------------------------------------------- messages
def joint_state_payload(pose: Mapping[str, Any], names: Sequence[str]) -> bytes:
    """A pose (``gloved/<glove>/pose`` payload) as a ``JointState``: radians, stamped with the
    read time (``t_ns``, CLOCK_REALTIME)."""
    rad = math.pi / 180.0
    return cdr.joint_state(pose["t_ns"], "", names, [a * rad for a in pose["angles"]])


def tf_payload(
    pose: Mapping[str, Any],
    hand: str,
    h_size_cm: float | None,
    parent_frame: str,
    frame_prefix: str,
) -> bytes:
    """The pose's skeleton as one ``TFMessage``: ``parent → <prefix>hand`` (OpenXR axes to
    REP-103's), then ``<prefix>hand → <prefix><joint>`` for the 26 joints."""
    sk = hand_skeleton(pose["angles"], pose.get("ratios") or None, h_size_cm, hand)
    hand_frame = f"{frame_prefix}hand"
    transforms: list[tuple[str, str, Sequence[float], Sequence[float]]] = [
        (parent_frame, hand_frame, (0.0, 0.0, 0.0), XR_TO_ROS)
    ]
    pos, ori = sk.positions.tolist(), sk.orientations.tolist()
    for i, joint in enumerate(XR_HAND_JOINTS):
        transforms.append((hand_frame, f"{frame_prefix}{joint}", pos[i], ori[i]))
    return cdr.tf_message(pose["t_ns"], transforms)


# ----------------------------------------------------------------------------- the publisher side
@dataclasses.dataclass(frozen=True)
class Ros2Config:
    """``[ros2]`` of gloved.toml (docs/bridges.md)."""

    enabled: bool = False
    domain_id: int = 0
    node_name: str = "gloved"
    namespace: str = "/"
    #: ``{glove}`` is the glove id as a ROS name (:func:`ros_name`)
    joint_states_topic: str = "/gloved/{glove}/joint_states"
    joint_prefix: str = ""
    tf: bool = True
    #: at most this many TFMessages a second per glove (0: one per pose)
    #: /tf carries at most this many skeletons a second per glove (0: one per pose): tf
    #: listeners and rviz need display rate, and at 1 kHz the skeleton is most of the
    #: bridge's CPU (50 % of a core, and a lost burst of JointStates, measured)
    tf_rate_hz: float = 100.0
    tf_topic: str = "/tf"
    frame_id: str = "gloved"
    #: more Zenoh endpoints for the bridge's session (an rmw_zenohd router)
    connect: tuple[str, ...] = ()


class RosPublisher:
    """One ROS 2 publisher: its Zenoh publisher, liveliness token, GID and sequence number."""

    def __init__(self, session: Any, key: str, token: str) -> None:
        import zenoh

        self.key, self.token, self.gid = key, token, gid(token)
        self.seq = 0
        self.lock = threading.Lock()
        self._pub = session.declare_publisher(
            key,
            congestion_control=zenoh.CongestionControl.DROP,
            reliability=zenoh.Reliability.RELIABLE,
            express=True,
        )
        self._token = session.liveliness().declare_token(token)

    def put(self, payload: bytes) -> int:
        """Put one message; returns its sequence number."""
        with self.lock:
            self.seq += 1
            seq = self.seq
            self._pub.put(payload, attachment=attachment(seq, time.time_ns(), self.gid))
        return seq

    def close(self) -> None:
        for thing in (self._token, self._pub):
            with contextlib.suppress(Exception):  # the session is closing: nothing to undo
                thing.undeclare()


class Ros2Bridge:
    """The ``/gloved`` node: a JointState publisher per glove (declared at its first pose) and,
    with ``tf``, one ``/tf`` publisher for every glove's skeleton."""

    NODE_ID = 0

    def __init__(self, session: Any, cfg: Ros2Config) -> None:
        self.session, self.cfg = session, cfg
        self.zid = str(session.info.zid())
        self._next_id = self.NODE_ID + 1
        self._lock = threading.Lock()
        self._new = threading.Lock()
        self.node_token = node_token(
            cfg.domain_id, self.zid, self.NODE_ID, cfg.namespace, cfg.node_name
        )
        self._node = session.liveliness().declare_token(self.node_token)
        self.joint_names = tuple(f"{cfg.joint_prefix}{n}" for n in JOINT_NAMES)
        self.joint_states: dict[str, RosPublisher] = {}
        self.tf: RosPublisher | None = None
        self._tf_interval_ns = int(1e9 / cfg.tf_rate_hz) if cfg.tf_rate_hz > 0 else 0
        self._tf_last: dict[str, int] = {}
        if cfg.tf:
            self.tf = self._publisher(cfg.tf_topic, TF_MESSAGE, qos_keyexpr(depth=100))

    def _publisher(self, topic: str, rtype: RosType, qos: str) -> RosPublisher:
        cfg = self.cfg
        with self._lock:
            entity_id = self._next_id
            self._next_id += 1
        token = publisher_token(
            cfg.domain_id, self.zid, self.NODE_ID, entity_id, cfg.namespace, cfg.node_name,
            topic, rtype, qos,
        )  # fmt: skip
        return RosPublisher(self.session, topic_key(cfg.domain_id, topic, rtype), token)

    def joint_states_topic(self, glove: str) -> str:
        return self.cfg.joint_states_topic.replace("{glove}", ros_name(glove))

    def on_pose(self, pose: Mapping[str, Any], hand: str, h_size_cm: float | None) -> None:
        glove = pose["glove"]
        pub = self.joint_states.get(glove)
        if pub is None:
            with self._new:  # one publisher per glove, whichever callback sees it first
                pub = self.joint_states.get(glove)
                if pub is None:
                    topic = self.joint_states_topic(glove)
                    pub = self._publisher(topic, JOINT_STATE, qos_keyexpr(depth=10))
                    self.joint_states[glove] = pub
        pub.put(joint_state_payload(pose, self.joint_names))
        if self.tf is not None:
            if self._tf_interval_ns:
                now = time.monotonic_ns()
                if now - self._tf_last.get(glove, -self._tf_interval_ns) < self._tf_interval_ns:
                    return
                self._tf_last[glove] = now
            prefix = f"{ros_name(glove)}_"
            self.tf.put(tf_payload(pose, hand, h_size_cm, self.cfg.frame_id, prefix))

    def counts(self) -> str:
        js = sum(p.seq for p in self.joint_states.values())
        return f"{js} JointState, {self.tf.seq if self.tf else 0} TFMessage"

    def close(self) -> None:
        for pub in [*self.joint_states.values(), *([self.tf] if self.tf else [])]:
            pub.close()
        with contextlib.suppress(Exception):  # the session is closing
            self._node.undeclare()
