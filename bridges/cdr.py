"""A small CDR writer: the little-endian, plain (XCDR1) encoding ROS 2 messages travel in.

What rmw_zenoh puts on the wire is Fast CDR's output for the message, preceded by the 4-byte
encapsulation header ``00 01 00 00`` (CDR_LE, options 0): ``rmw_zenoh_cpp`` calls
``serialize_encapsulation()`` before the message (``src/detail/type_support.cpp``,
``TypeSupport::serialize_ros_message``). The rules used here (OMG DDS-XTypes 1.3, 7.4.1 "CDR",
as Fast CDR applies them to ROS messages):

- every primitive is aligned to its own size (1, 2, 4 or 8 bytes), counted from the first byte
  **after** the encapsulation header;
- a string is a ``uint32`` length that counts the terminating NUL, the UTF-8 bytes, then the NUL;
- a sequence is a ``uint32`` element count, then its elements (each aligned as above);
- a nested message is its fields in order, with no padding of its own.

Only what the bridges send is here (no reader: the tests decode with ``rosbags``, an
independent implementation).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence

#: the encapsulation header of a little-endian plain CDR payload (CDR_LE, options 0)
ENCAPSULATION_LE = b"\x00\x01\x00\x00"


class CdrWriter:
    """Appends fields to one little-endian CDR payload; :meth:`bytes` returns it, header first."""

    __slots__ = ("_buf",)

    def __init__(self) -> None:
        self._buf = bytearray(ENCAPSULATION_LE)

    def _align(self, n: int) -> None:
        pad = -(len(self._buf) - len(ENCAPSULATION_LE)) % n
        if pad:
            self._buf += b"\x00" * pad

    def int32(self, x: int) -> None:
        self._align(4)
        self._buf += struct.pack("<i", x)

    def uint32(self, x: int) -> None:
        self._align(4)
        self._buf += struct.pack("<I", x)

    def float64(self, x: float) -> None:
        self._align(8)
        self._buf += struct.pack("<d", x)

    def float64s(self, xs: Sequence[float]) -> None:
        """A fixed run of float64 (a ``Vector3``, a ``Quaternion``): no count."""
        self._align(8)
        self._buf += struct.pack(f"<{len(xs)}d", *xs)

    def string(self, s: str) -> None:
        data = s.encode("utf-8")
        self.uint32(len(data) + 1)
        self._buf += data + b"\x00"

    def strings(self, xs: Sequence[str]) -> None:
        """``string[]``: the count, then each string."""
        self.uint32(len(xs))
        for s in xs:
            self.string(s)

    def float64_seq(self, xs: Sequence[float]) -> None:
        """``float64[]``: the count, then the values (aligned to 8 when there are any)."""
        self.uint32(len(xs))
        if xs:
            self.float64s(xs)

    def bytes(self) -> bytes:
        return bytes(self._buf)


def time_fields(t_ns: int) -> tuple[int, int]:
    """``builtin_interfaces/Time`` of a ns timestamp: (sec int32, nanosec uint32)."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return sec, nsec


def header(w: CdrWriter, t_ns: int, frame_id: str) -> None:
    """``std_msgs/Header``: stamp (sec, nanosec), frame_id."""
    sec, nsec = time_fields(t_ns)
    w.int32(sec)
    w.uint32(nsec)
    w.string(frame_id)


def joint_state(t_ns: int, frame_id: str, names: Sequence[str], position: Iterable[float]) -> bytes:
    """``sensor_msgs/msg/JointState``: header, name[], position[], velocity[] and effort[]
    (both empty: the glove measures neither)."""
    w = CdrWriter()
    header(w, t_ns, frame_id)
    w.strings(names)
    w.float64_seq(list(position))
    w.float64_seq(())
    w.float64_seq(())
    return w.bytes()


def tf_message(
    t_ns: int,
    transforms: Sequence[tuple[str, str, Sequence[float], Sequence[float]]],
) -> bytes:
    """``tf2_msgs/msg/TFMessage`` of ``(parent frame, child frame, (x, y, z) m, (x, y, z, w))``
    transforms, all stamped ``t_ns``: each a ``geometry_msgs/TransformStamped`` (header,
    child_frame_id, transform: translation ``Vector3``, rotation ``Quaternion``)."""
    w = CdrWriter()
    w.uint32(len(transforms))
    for parent, child, xyz, q in transforms:
        header(w, t_ns, parent)
        w.string(child)
        w.float64s(xyz)
        w.float64s(q)
    return w.bytes()
