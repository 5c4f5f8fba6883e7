"""The OpenXR hand skeleton: 15 joint angles + grasp ratios + hand size -> the 26 hand joints.

Pure numpy, no I/O. ``hand_skeleton(angles_deg, ratios, h_size_cm, hand)`` returns the 26 joints
of ``XR_EXT_hand_tracking`` in the extension's order (:data:`XR_HAND_JOINTS`, the order of
``XrHandJointEXT``: palm, wrist, thumb metacarpal/proximal/distal/tip, then index, middle, ring
and little metacarpal/proximal/intermediate/distal/tip) as a :class:`Skeleton`:

* ``positions`` (26, 3): metres, in the hand's own space: the wrist joint at the origin;
* ``orientations`` (26, 4): unit quaternions ``(x, y, z, w)`` (``XrQuaternionf`` order);
* ``radii`` (26,): metres, the distance from the joint to the skin (``XrHandJointLocationEXT``).

Conventions, from the OpenXR 1.1 specification, section ``XR_EXT_hand_tracking``
(https://registry.khronos.org/OpenXR/specs/1.1/html/xrspec.html#XR_EXT_hand_tracking, with the
reference pages ``XrHandJointEXT`` and ``XrHandJointLocationEXT``, "Conventions of hand
joints"):

* space: right-handed, +Y up, -Z forward (the OpenXR convention for every space). In the hand's
  space the hand lies palm down with the fingers pointing forward (-Z) and the back of the hand
  up (+Y); for the right hand the thumb is on the -X side.
* per joint: "the backward (+Z) direction is parallel to the corresponding bone and points away
  from the finger tip. The up (+Y) direction is pointing out of the back of and perpendicular to
  the corresponding finger nail at the fully opened hand pose. The X direction is perpendicular
  to Y and Z and follows the right hand rule." A joint's bone is the bone that starts there
  (the ``proximal`` joint sits at the knuckle and is oriented along the proximal phalanx); a tip
  takes the orientation of the distal bone.
* wrist: "+Z parallel to the line from wrist joint to middle finger metacarpal joint, and points
  away from the finger tips; +Y out towards back of the hand": here the identity.
* palm: "located at the center of the middle finger's metacarpal bone", oriented like it.
* both hands follow the right hand rule, so the left hand is the mirror image of the right
  (``x -> -x``): positions ``(-x, y, z)``, orientations ``(x, -y, -z, w)``.

Bone lengths scale with the user's hand size H_size (wrist crease to the middle fingertip, the
estimator's calibrated ``h_size_cm``; None gives :data:`DEFAULT_H_SIZE_CM`) from the link lengths
(joint centre to joint centre) of Greiner, T.M. (1991) "Hand Anthropometry of U.S. Army
Personnel", NATICK/TR-92/011 (DTIC ADA244533), n = 1304 women and 1003 men: the mean of the two
sexes' means (:data:`GREINER_CM`), all scaled by ``H_size / REFERENCE_H_SIZE_CM`` where the
reference is Greiner's middle-finger "tip to wrist crease" (its four links sum to it exactly).
What is taken from the table, and where it is repaired:

* fingers 2-5: the metacarpal, proximal, medial and distal links. The index proximal link is
  inflated in the table (its MCP was located from the palm crease: the four links overshoot the
  measured tip-to-crease length by 3 mm), so the index proximal link used is Greiner's
  "MCP to tip" link minus the medial and distal links, which closes both totals.
* thumb: the table's metacarpal and proximal rows are not usable for a chain (their split is
  wrong); the thumb's CMC-to-tip length is Greiner's "thenar crease to tip" link, its distal
  link is used as is, and the rest is split between the metacarpal and the proximal phalanx
  56 : 44, the proportion of the thumb segment lengths in Buchholz, Armstrong & Goldstein (1992),
  Ergonomics 35:261 (as commonly quoted: 0.251 and 0.196 of hand length).
* joint radii: Greiner's PIP, DIP and thumb IP circumferences / 2 pi; the palm's and the wrist's
  half-thickness from the hand's (wrist's) breadth and circumference taken as an ellipse
  (Ramanujan's perimeter). Knuckle (MCP) and metacarpal-base radii are 1.1 and 1.2 times the
  PIP's, tips 0.85 times the DIP's (plausible values, not measured).
* where the joints sit across the hand (the knuckles' and metacarpal bases' X, the thumb's CMC)
  is not in the table: plausible values scaled the same way (:data:`MCP_X_CM`,
  :data:`CMC_X_CM`, :data:`THUMB_CMC_CM`).

The degrees of freedom no sensor sees get plausible values, coupled to the pose:

* finger spread (MCP abduction, about the joint's Y after the metacarpal): ``SPLAY_DEG[f] *
  (u_splay - curl_f)``, ``curl_f = (MCP + PIP) / 180 deg``: spread when the hand is open, together
  as it closes, slightly converging in a fist (the fingers of a fist point to the thenar);
* ring and little metacarpal flexion (the palm cupping in a grip): ``CUP_DEG[f] * curl_f``;
* thumb palmar abduction and axial rotation (opposition), about the metacarpal's X and then its
  own long axis: ``u_abd + 0.5 * thumb_cmc`` and ``u_opp + 0.3 * thumb_cmc`` degrees;
* ``u_splay``, ``u_abd`` and ``u_opp`` mix per-pattern presets with the pattern ratios
  (:func:`pattern_preset`: a pattern named like a lateral pinch keeps the thumb along the index,
  a tripod/pinch opposes it, a parallel extension keeps the fingers together; any other pattern,
  the shipped models' object grasps among them, gets the power-grasp preset).

Thumb CMC flexion, MCP and IP are the estimator's ``thumb_cmc``, ``thumb_mcp`` and ``thumb_ip``;
a finger's MCP, PIP and DIP flex about the joint's X axis (flexion positive, towards the palm).

Speed: every output is linear in a few products of sines and cosines of the joint angles, so
:meth:`HandModel.pose` is one small matvec for the angles, one ``sin``, one outer product and one
stacked matvec (the matrices are built once per hand size and side, from the chain's constant
rotations; :func:`hand_skeleton` caches the model). ``tests/test_estimator_skeleton.py`` holds it
to a plain joint-by-joint chain of rotations.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

#: The 26 joints of XR_EXT_hand_tracking, in ``XrHandJointEXT`` order (index = enum value).
XR_HAND_JOINTS: tuple[str, ...] = (
    "palm", "wrist",
    "thumb_metacarpal", "thumb_proximal", "thumb_distal", "thumb_tip",
    "index_metacarpal", "index_proximal", "index_intermediate", "index_distal", "index_tip",
    "middle_metacarpal", "middle_proximal", "middle_intermediate", "middle_distal", "middle_tip",
    "ring_metacarpal", "ring_proximal", "ring_intermediate", "ring_distal", "ring_tip",
    "little_metacarpal", "little_proximal", "little_intermediate", "little_distal", "little_tip",
)  # fmt: skip

#: Each joint's parent in the chain (the joint at the other end of its bone towards the
#: wrist); -1 for the wrist. Bones are (parent, joint) for every joint but palm and wrist.
XR_HAND_PARENTS: tuple[int, ...] = (
    1, -1,
    1, 2, 3, 4,
    1, 6, 7, 8, 9,
    1, 11, 12, 13, 14,
    1, 16, 17, 18, 19,
    1, 21, 22, 23, 24,
)  # fmt: skip

#: H_size used when no calibration gave one, cm (wrist crease to middle fingertip).
DEFAULT_H_SIZE_CM = 18.3

#: Greiner (1991), means of the female and male means (cm) of the rows used: (F, M).
GREINER_CM: dict[str, tuple[float, float]] = {
    "hand_breadth_measured": (7.95, 9.04),
    "hand_circumference": (18.65, 21.33),
    "wrist_breadth": (5.70, 6.58),
    "wrist_circumference": (15.14, 17.43),
    "d1_link_thenar_crease_to_tip": (11.05, 12.34),
    "d1_distal_phalanx_link": (3.08, 3.45),
    "d1_ip_joint_circumference": (6.30, 7.23),
    "d2_link_mcp_to_tip": (10.02, 10.83),
    "d2_metacarpal_link": (6.96, 7.68),
    "d2_medial_phalanx_link": (2.11, 2.26),
    "d2_distal_phalanx_link": (2.55, 2.84),
    "d3_metacarpal_link": (7.81, 8.46),
    "d3_proximal_phalanx_link": (4.97, 5.48),
    "d3_medial_phalanx_link": (2.51, 2.64),
    "d3_distal_phalanx_link": (2.55, 2.87),
    "d3_tip_to_wrist_crease": (17.84, 19.45),
    "d4_metacarpal_link": (7.16, 7.81),
    "d4_proximal_phalanx_link": (4.84, 5.29),
    "d4_medial_phalanx_link": (2.28, 2.43),
    "d4_distal_phalanx_link": (2.61, 2.96),
    "d5_metacarpal_link": (6.79, 7.39),
    "d5_proximal_phalanx_link": (3.78, 4.15),
    "d5_medial_phalanx_link": (1.63, 1.75),
    "d5_distal_phalanx_link": (2.37, 2.73),
    "d2_pip_joint_circumference": (6.12, 6.84),
    "d2_dip_joint_circumference": (5.08, 5.74),
    "d3_pip_joint_circumference": (6.13, 6.96),
    "d3_dip_joint_circumference": (5.09, 5.78),
    "d4_pip_joint_circumference": (5.74, 6.49),
    "d5_pip_joint_circumference": (5.06, 5.78),
}


def _g(name: str) -> float:
    f, m = GREINER_CM[name]
    return (f + m) / 2.0


#: The reference hand's H_size: Greiner's middle finger tip to wrist crease, cm.
REFERENCE_H_SIZE_CM = _g("d3_tip_to_wrist_crease")

#: Buchholz et al. (1992) thumb metacarpal : proximal phalanx proportion (0.251 : 0.196).
THUMB_MC_SHARE = 0.251 / (0.251 + 0.196)

#: Knuckle (MCP) X of the index, middle, ring and little finger (right hand), cm, reference
#: hand; the knuckle's distance from the wrist crease is the finger's metacarpal link.
MCP_X_CM = (-2.1, 0.0, 1.9, 3.6)
#: Metacarpal base (the metacarpal joint) X, cm, and its distance beyond the wrist crease.
CMC_X_CM = (-1.1, 0.0, 1.0, 1.9)
CMC_Z_CM = 1.5
#: The thumb's CMC (its metacarpal joint), cm, reference right hand: radial, palmar, distal.
THUMB_CMC_CM = (-2.0, -1.2, -1.4)
#: The thumb metacarpal's fixed yaw towards the radial side, degrees (before the abduction).
THUMB_YAW_DEG = 40.0
#: Finger spread of the open hand at u_splay = 1, degrees towards the thumb (index..little).
SPLAY_DEG = (8.0, 0.0, -5.0, -12.0)
#: Metacarpal flexion of a full curl, degrees (index..little): the palm cups in a grip.
CUP_DEG = (0.0, 0.0, 6.0, 12.0)
#: Coupling of the thumb's unsensed axes to its CMC flexion (degrees per degree).
THUMB_ABD_PER_CMC = 0.5
THUMB_OPP_PER_CMC = 0.3

#: Per-pattern presets ``(u_abd deg, u_opp deg, u_splay)``, chosen by a keyword in the name.
PRESETS: dict[str, tuple[float, float, float]] = {
    "power": (15.0, 60.0, 1.0),  # the default: a cylindrical / power grasp, open hand spread
    "lateral": (5.0, 20.0, 0.6),  # lateral (key) pinch: the thumb along the index's side
    "tripod": (35.0, 45.0, 0.8),  # tripod / pinch / precision: the thumb opposed
    "parallel": (30.0, 45.0, 0.3),  # parallel extension: fingers straight and together
}
_PRESET_KEYWORDS = (
    ("lateral", "lateral"), ("key", "lateral"),
    ("tripod", "tripod"), ("pinch", "tripod"), ("precision", "tripod"), ("tip", "tripod"),
    ("parallel", "parallel"), ("extension", "parallel"), ("flat", "parallel"),
)  # fmt: skip


def pattern_preset(name: str) -> tuple[float, float, float]:
    """``(u_abd, u_opp, u_splay)`` of one grasp pattern, by a keyword in its name."""
    low = name.lower()
    for key, preset in _PRESET_KEYWORDS:
        if key in low:
            return PRESETS[preset]
    return PRESETS["power"]


class Skeleton(NamedTuple):
    """26 OpenXR hand joints: positions (26, 3) m, orientations (26, 4) xyzw, radii (26,) m."""

    positions: np.ndarray
    orientations: np.ndarray
    radii: np.ndarray


# ----------------------------------------------------------------------------- rotations
def qmul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product of two quaternions ``(x, y, z, w)``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)  # fmt: skip


def quat_matrix(q: Sequence[float]) -> np.ndarray:
    """The rotation matrix (3, 3) of a unit quaternion ``(x, y, z, w)``."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def axis_quat(axis: int, angle_rad: float) -> tuple[float, float, float, float]:
    """The quaternion of a rotation by ``angle_rad`` about the X (0), Y (1) or Z (2) axis."""
    q = [0.0, 0.0, 0.0, math.cos(angle_rad / 2)]
    q[axis] = math.sin(angle_rad / 2)
    return (q[0], q[1], q[2], q[3])


_UNIT = np.eye(3)


def _rodrigues_terms(axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``R(axis, t) = N0 + cos t * Nc + sin t * Ns`` (Rodrigues): the three constant matrices."""
    n = _UNIT[axis]
    n0 = np.outer(n, n)
    cross = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
    return n0, _UNIT - n0, cross


def _quat_terms(axis: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``q(axis, t) = cos(t/2) * e0 + sin(t/2) * e1``: the two constant quaternions."""
    e1 = [0.0, 0.0, 0.0, 0.0]
    e1[axis] = 1.0
    return (0.0, 0.0, 0.0, 1.0), tuple(e1)


# ----------------------------------------------------------------------------- the hand
FINGERS = ("thumb", "index", "middle", "ring", "little")

# Per finger, five angles: th1, th2, th3 (the cumulative signed flexion of the chain's three
# bones), a (about the base's X) and b (about Y for the fingers, Z for the thumb).
_N_ANG = 5
_B_AXIS = (2, 1, 1, 1, 1)  # thumb: axial rotation (Z); fingers: spread (Y)


# The trig vector: for each kind (0: half angles, for the quaternions; 1: full angles, for the
# positions) and finger, Phi = [1, cos th1, sin th1, .., sin th3] (7), then for each kind and
# finger U = [1, cos a, sin a, cos b, sin b, cos(a+b), sin(a+b), cos(a-b), sin(a-b)] (9).
_N_PHI, _N_U = 7, 9
_N_TRIG = 10 * (_N_PHI + _N_U)

#: ``A_j B_k`` (A, B: 1, cos, sin) as linear combinations of U (product-to-sum identities).
_AB_TO_U = np.zeros((3, 3, 9))
_AB_TO_U[0, 0, 0] = 1.0
_AB_TO_U[1, 0, 1] = _AB_TO_U[2, 0, 2] = _AB_TO_U[0, 1, 3] = _AB_TO_U[0, 2, 4] = 1.0
_AB_TO_U[1, 1, [5, 7]] = (0.5, 0.5)  # cos a cos b = (cos(a+b) + cos(a-b)) / 2
_AB_TO_U[2, 2, [5, 7]] = (-0.5, 0.5)  # sin a sin b = (cos(a-b) - cos(a+b)) / 2
_AB_TO_U[1, 2, [6, 8]] = (0.5, -0.5)  # cos a sin b = (sin(a+b) - sin(a-b)) / 2
_AB_TO_U[2, 1, [6, 8]] = (0.5, 0.5)  # sin a cos b = (sin(a+b) + sin(a-b)) / 2

# Output slots: per finger 6 joints of 4 numbers (quaternion; position padded with a 0).
# Thumb: metacarpal, proximal, distal, tip, -, wrist. Fingers: metacarpal, proximal,
# intermediate, distal, tip, and for the middle finger the palm.
_SLOT: dict[str, tuple[int, int]] = {"wrist": (0, 5), "palm": (2, 4 + 1)}
for _f, _name in enumerate(FINGERS):
    _parts = (
        ("metacarpal", "proximal", "distal", "tip")
        if _f == 0
        else ("metacarpal", "proximal", "intermediate", "distal", "tip")
    )
    for _i, _part in enumerate(_parts):
        _SLOT[f"{_name}_{_part}"] = (_f, _i)
_OUT_INDEX = np.array([f * 6 + i for f, i in (_SLOT[n] for n in XR_HAND_JOINTS)], dtype=np.intp)
# flat indices into the (2, 5, 24) result: 26 positions (x, y, z), then 26 quaternions
_OUT_FLAT = np.concatenate(
    [
        (120 + 4 * _OUT_INDEX[:, None] + np.arange(3)).ravel(),
        (4 * _OUT_INDEX[:, None] + np.arange(4)).ravel(),
    ]
)
# the trig products of pose(): per kind and finger (10 blocks) the 7 Phi terms times the 9 U
# terms, as two gathers from the (160,) sines: Phi at 0-69 (7 per block), U at 70-159 (9 each)
_PHI_AT = np.repeat(np.arange(70).reshape(10, 7), 9, axis=1).ravel()
_U_AT = (70 + np.tile(np.arange(90).reshape(10, 1, 9), (1, 7, 1))).ravel()


class HandModel:
    """One hand (size and side), everything that does not depend on the pose precomputed.

    Geometry (right hand, metres): ``base_points`` (5, 3) where each finger's chain of three
    flexing bones starts (thumb: its CMC; fingers: the knuckle at rest), ``cmc_points`` (5, 3)
    the metacarpal joints, ``base_quats`` (5, 4) the fixed orientation before the finger's
    unsensed rotations, ``metacarpal_lengths`` (5,) (0 for the thumb), ``bone_lengths`` (5, 3)
    the chain's three bones (thumb: metacarpal, proximal, distal; fingers: proximal, medial,
    distal), ``radii`` (26,).
    """

    def __init__(self, h_size_cm: float | None = None, hand: str = "right") -> None:
        h = DEFAULT_H_SIZE_CM if h_size_cm is None else float(h_size_cm)
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"hand size must be a positive number of cm, not {h_size_cm!r}")
        self.h_size_cm = h
        self.hand = "left" if hand == "left" else "right"
        s = h / REFERENCE_H_SIZE_CM / 100.0  # reference cm -> this hand's metres
        self.scale = s
        self._geometry(s)
        self._angle_map()
        self._feature_maps()
        self._by_names: dict[tuple[str, ...], np.ndarray] = {}

    # geometry -----------------------------------------------------------------------------
    def _geometry(self, s: float) -> None:
        thumb_total = _g("d1_link_thenar_crease_to_tip")
        thumb_distal = _g("d1_distal_phalanx_link")
        rest = thumb_total - thumb_distal
        index_prox = (
            _g("d2_link_mcp_to_tip") - _g("d2_medial_phalanx_link") - _g("d2_distal_phalanx_link")
        )
        chain_cm = [
            (THUMB_MC_SHARE * rest, (1 - THUMB_MC_SHARE) * rest, thumb_distal),
            (index_prox, _g("d2_medial_phalanx_link"), _g("d2_distal_phalanx_link")),
            *(
                (
                    _g(f"d{d}_proximal_phalanx_link"),
                    _g(f"d{d}_medial_phalanx_link"),
                    _g(f"d{d}_distal_phalanx_link"),
                )
                for d in (3, 4, 5)
            ),
        ]
        self.bone_lengths = np.array(chain_cm) * s
        cmc = np.zeros((5, 3))
        base = np.zeros((5, 3))
        quats: list[tuple[float, float, float, float]] = []
        mc_len = np.zeros(5)
        cmc[0] = base[0] = np.array(THUMB_CMC_CM) * s
        quats.append(axis_quat(1, math.radians(THUMB_YAW_DEG)))
        for f, d in enumerate((2, 3, 4, 5), start=1):
            link = _g(f"d{d}_metacarpal_link")
            x_mcp = MCP_X_CM[f - 1]
            mcp = np.array([x_mcp, 0.0, -math.sqrt(link * link - x_mcp * x_mcp)])
            start = np.array([CMC_X_CM[f - 1], 0.0, -CMC_Z_CM])
            v = mcp - start
            mc_len[f] = float(np.linalg.norm(v)) * s
            cmc[f] = start * s
            base[f] = mcp * s
            quats.append(axis_quat(1, math.atan2(-v[0], -v[2])))  # yaw: -Z along the bone
        self.cmc_points, self.base_points = cmc, base
        self.base_quats = np.array(quats)
        self.metacarpal_lengths = mc_len
        # radii (cm at the reference size)
        two_pi = 2 * math.pi
        pip = [_g(f"d{d}_pip_joint_circumference") / two_pi for d in (2, 3, 4, 5)]
        dip23 = [_g(f"d{d}_dip_joint_circumference") / two_pi for d in (2, 3)]
        dip = [*dip23, pip[2] * dip23[1] / pip[1], pip[3] * dip23[1] / pip[1]]
        ip = _g("d1_ip_joint_circumference") / two_pi
        r = {
            "palm": _ellipse_semi_axis(_g("hand_breadth_measured"), _g("hand_circumference")),
            "wrist": _ellipse_semi_axis(_g("wrist_breadth"), _g("wrist_circumference")),
            "thumb_metacarpal": 1.2 * ip,
            "thumb_proximal": 1.1 * ip,
            "thumb_distal": ip,
            "thumb_tip": 0.85 * ip,
        }
        for f, name in enumerate(FINGERS[1:]):
            r |= {
                f"{name}_metacarpal": 1.2 * pip[f],
                f"{name}_proximal": 1.1 * pip[f],
                f"{name}_intermediate": pip[f],
                f"{name}_distal": dip[f],
                f"{name}_tip": 0.85 * dip[f],
            }
        radii = np.array([r[n] for n in XR_HAND_JOINTS]) * s
        radii.setflags(write=False)
        self.radii = radii

    # the pose's angles as one linear map ---------------------------------------------------
    def _angle_map(self) -> None:
        """``G`` (2 * 5 * W, 19): the arguments of the trig features from x = [15 angles deg,
        u_abd, u_opp, u_splay, 1], so that ``sin(G @ x)`` is, per kind (half angles for the
        quaternions, full angles for the positions) and finger, ``[1, cos(nu.v), sin(nu.v)
        ...]`` over the frequencies the outputs use (cos t = sin(t + pi/2), 1 = sin(pi/2))."""
        d = math.pi / 180.0
        ang = np.zeros((5, _N_ANG, 19))  # the five angles per finger, rad, as rows over x
        for f in range(5):
            c0 = 3 * f
            for bone in range(3):  # cumulative flexion, signed: flexion is -X rotation
                ang[f, bone, c0 : c0 + bone + 1] = -d
        # thumb: a = -(u_abd + k * cmc) (palmar abduction), b = u_opp + k * cmc (axial)
        ang[0, 3, 15] = -d
        ang[0, 3, 0] = -d * THUMB_ABD_PER_CMC
        ang[0, 4, 16] = d
        ang[0, 4, 0] = d * THUMB_OPP_PER_CMC
        for f in range(1, 5):
            c0 = 3 * f
            # a: metacarpal flexion (cupping) = CUP * curl, curl = (mcp + pip) / 180
            ang[f, 3, c0 : c0 + 2] = -d * CUP_DEG[f - 1] / 180.0
            # b: spread = SPLAY * (u_splay - curl)
            ang[f, 4, 17] = d * SPLAY_DEG[f - 1]
            ang[f, 4, c0 : c0 + 2] = -d * SPLAY_DEG[f - 1] / 180.0
        self.angle_rows = ang
        # per finger the trig arguments as rows over the five angles (the 1s: zero rows)
        sel_phi = np.zeros((_N_PHI, _N_ANG))
        for bone in range(3):
            sel_phi[1 + 2 * bone : 3 + 2 * bone, bone] = 1.0
        sel_u = np.zeros((_N_U, _N_ANG))
        sel_u[1:3, 3] = sel_u[3:5, 4] = 1.0
        sel_u[5:7, 3:5] = (1.0, 1.0)
        sel_u[7:9, 3:5] = (1.0, -1.0)
        G = np.zeros((_N_TRIG, 19))
        for kind in (0, 1):
            for f in range(5):
                half = 0.5 if kind == 0 else 1.0
                block = kind * 5 + f
                for sel, first, n in (
                    (sel_phi, block * _N_PHI, _N_PHI),
                    (sel_u, 10 * _N_PHI + block * _N_U, _N_U),
                ):
                    G[first : first + n] = sel @ ang[f] * half
                    G[first, 18] += math.pi / 2  # 1 = sin(pi/2)
                    G[first + 1 : first + n : 2, 18] += math.pi / 2  # cos t = sin(t + pi/2)
        self._G_angles = np.ascontiguousarray(G[:, :15])
        self._G_presets = G[:, 15:18]
        self._G_const = np.ascontiguousarray(G[:, 18])

    def angles_for(self, names: tuple[str, ...]) -> np.ndarray:
        """``(N_TRIG, 16 + P)``: the angle map for ratios over these pattern names, the presets
        folded in (x = [15 angles deg, P ratios, 1])."""
        m = self._by_names.get(names)
        if m is None:
            presets = np.array([pattern_preset(n) for n in names]).reshape(len(names), 3)
            const = self._G_const.copy()
            if not names:
                const += self._G_presets @ np.array(PRESETS["power"])
            m = np.hstack([self._G_angles, self._G_presets @ presets.T, const[:, None]])
            if len(self._by_names) < 64:
                self._by_names[names] = m
        return m

    # outputs as linear maps of the trig products ------------------------------------------
    def _feature_maps(self) -> None:
        """``M`` (2, 5, 24, 63): per finger, quaternions (0) and positions (1) of its 6 slots as
        linear maps of the outer product Phi (7) x A (3) x B (3) of its trig features."""
        M = np.zeros((2, 5, 24, 7, 3, 3))
        qx0, qx1 = _quat_terms(0)
        for f in range(5):
            base = tuple(self.base_quats[f])
            b_axis = _B_AXIS[f]
            qb0, qb1 = _quat_terms(b_axis)
            rb = _rodrigues_terms(b_axis)
            rx = _rodrigues_terms(0)
            R0 = quat_matrix(base)
            # quaternions: q = base (x) (c_a + s_a i) (x) (c_b + s_b e_b) (x) (c_k + s_k i)
            qa = {1: qx0, 2: qx1}  # A index 1 = cos(a/2), 2 = sin(a/2)
            qb = {0: (0.0, 0.0, 0.0, 1.0), 1: qb0, 2: qb1}
            slots: list[tuple[int, int | None]] = []  # (slot, bone) ; bone None: metacarpal
            if f == 0:
                slots = [(0, 0), (1, 1), (2, 2), (3, 2)]
            else:
                slots = [(0, None), (1, 0), (2, 1), (3, 2), (4, 2)]
                if f == 2:
                    slots.append((5, None))  # palm: oriented like the middle metacarpal
            for slot, bone in slots:
                rows = slice(4 * slot, 4 * slot + 4)
                for ia, ea in qa.items():
                    qa_ = qmul(base, ea)
                    if bone is None:
                        M[0, f, rows, 0, ia, 0] = qa_
                        continue
                    for ib, eb in qb.items():
                        if ib == 0:
                            continue
                        qab = qmul(qa_, eb)
                        M[0, f, rows, 1 + 2 * bone, ia, ib] = qab  # cos(th/2)
                        M[0, f, rows, 2 + 2 * bone, ia, ib] = qmul(qab, qx1)  # sin(th/2)
            if f == 0:  # the wrist, in the thumb's spare slot: identity, a constant
                M[0, 0, 20:24, 0, 0, 0] = (0.0, 0.0, 0.0, 1.0)
            # positions: start + R0 Rx(a) Rb(b) Rx(th_k) (0, 0, -L_k), summed along the chain
            down = np.array([0.0, 0.0, -1.0])
            rx_terms = dict(enumerate(rx))  # A/B index: 0 -> N0, 1 -> cos, 2 -> sin
            rb_terms = dict(enumerate(rb))
            start = self.cmc_points[f] if f == 0 else self.base_points[f]
            chain_slots = (
                [(0, 0), (1, 1), (2, 2), (3, 3)] if f == 0 else [(1, 0), (2, 1), (3, 2), (4, 3)]
            )
            for slot, n_bones in chain_slots:
                rows = slice(4 * slot, 4 * slot + 3)
                M[1, f, rows, 0, 0, 0] += start if f == 0 else self.cmc_points[f]
                if f > 0:  # the knuckle: cmc + R0 Rx(a) (0, 0, -L_mc)
                    for ia, na in rx_terms.items():
                        M[1, f, rows, 0, ia, 0] += R0 @ na @ down * self.metacarpal_lengths[f]
                for bone in range(n_bones):
                    L = self.bone_lengths[f, bone]
                    for ia, na in rx_terms.items():
                        for ib, nb in rb_terms.items():
                            left = R0 @ na @ nb
                            # Rx(th) = N0 + cos th Nc + sin th Ns; N0 (0,0,-1) = 0 for X
                            M[1, f, rows, 1 + 2 * bone, ia, ib] += left @ rx[1] @ down * L
                            M[1, f, rows, 2 + 2 * bone, ia, ib] += left @ rx[2] @ down * L
            if f > 0:  # the metacarpal joint itself
                M[1, f, 0:3, 0, 0, 0] = self.cmc_points[f]
            if f == 2:  # the palm: the middle metacarpal's centre
                rows = slice(20, 23)
                M[1, f, rows, 0, 0, 0] = self.cmc_points[f]
                for ia, na in rx_terms.items():
                    M[1, f, rows, 0, ia, 0] += R0 @ na @ down * self.metacarpal_lengths[f] / 2
        # positions: the knuckle depends on a (rows above) but is not affected by the chain's
        # bones; joints past the knuckle carry it too (added above as the first term).
        if self.hand == "left":  # mirror x -> -x: positions (-x, y, z), quaternions (x, -y, -z, w)
            M[1, :, 0::4] *= -1.0
            M[0, :, 1::4] *= -1.0
            M[0, :, 2::4] *= -1.0
        M2 = np.einsum("...ijk,jku->...iu", M, _AB_TO_U)  # (2, 5, 24, 7, 9)
        self._sparse_maps(M2.reshape(10 * 24, 63))

    def _sparse_maps(self, M: np.ndarray) -> None:
        """The nonzero terms of ``M`` (240, 63): per (kind, finger) block of 24 output rows,
        each row a linear map of the block's 63 trig products (about 950 of 15120 entries are
        not zero). Output ``o`` of :meth:`pose` (positions then quaternions, flat) is the sum
        over its terms ``k`` of ``value[k] * t[phi[k]] * t[u[k]]`` with ``t = sin(G @ x)``:
        one gather for both factors and one weighted bincount, not the products of all 630
        features and a matmul over a matrix that is 94 % zeros."""
        out_rows = M[_OUT_FLAT]  # (182, 63) in output order
        rows, cols = np.nonzero(out_rows)
        feature = (_OUT_FLAT[rows] // 24) * 63 + cols  # index into the 630 products
        self._term_values = out_rows[rows, cols]
        self._term_factors = np.concatenate([_PHI_AT[feature], _U_AT[feature]])
        self._term_rows = np.ascontiguousarray(rows)  # nonzero gives strided views
        self._n_out = len(_OUT_FLAT)

    # the per-frame path ---------------------------------------------------------------------
    def pose(self, angles_deg: Any, ratios: Mapping[str, float] | None = None) -> Skeleton:
        """The 26 joints for 15 angles (degrees, ``JOINT_NAMES`` order) and the pattern ratios
        (name -> ratio, as in a pose message; None: the power-grasp preset)."""
        angles = angles_deg if type(angles_deg) is list else np.asarray(angles_deg).tolist()
        if len(angles) != 15:
            raise ValueError(f"a pose has 15 angles (JOINT_NAMES order), got {len(angles)}")
        if ratios:
            G = self.angles_for(tuple(ratios))
            x = angles + list(ratios.values())
        else:
            G = self.angles_for(())
            x = angles.copy()
        x.append(1.0)
        t = np.sin(G @ np.array(x, dtype=np.float64))
        f = t.take(self._term_factors).reshape(2, -1)
        w = self._term_values * f[0]
        w *= f[1]
        out = np.bincount(self._term_rows, w, self._n_out)
        return Skeleton(out[:78].reshape(26, 3), out[78:].reshape(26, 4), self.radii)


def _ellipse_semi_axis(breadth: float, circumference: float) -> float:
    """The minor semi-axis b of an ellipse of major axis ``breadth`` (= 2a) and perimeter
    ``circumference`` (Ramanujan: P = pi (3(a+b) - sqrt((3a+b)(a+3b)))), by bisection."""
    a = breadth / 2

    def perimeter(b: float) -> float:
        return math.pi * (3 * (a + b) - math.sqrt((3 * a + b) * (a + 3 * b)))

    lo, hi = 0.0, a
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if perimeter(mid) < circumference else (lo, mid)
    return (lo + hi) / 2


@functools.lru_cache(maxsize=32)
def hand_model(h_size_cm: float | None = None, hand: str = "right") -> HandModel:
    """The (cached) :class:`HandModel` of one hand size (cm; None: the default) and side
    (``left``; anything else is a right hand)."""
    return HandModel(h_size_cm, hand)


def hand_skeleton(
    angles_deg: Any,
    ratios: Mapping[str, float] | None = None,
    h_size_cm: float | None = None,
    hand: str = "right",
) -> Skeleton:
    """The 26 OpenXR hand joints of one pose: 15 angles (degrees, ``JOINT_NAMES`` order), the
    pattern ratios (name -> ratio), the hand size (cm, wrist crease to middle fingertip; None:
    :data:`DEFAULT_H_SIZE_CM`) and the side (``left`` or ``right``; ``unknown`` is drawn right).
    """
    return hand_model(h_size_cm, hand).pose(angles_deg, ratios)


__all__ = [
    "DEFAULT_H_SIZE_CM",
    "GREINER_CM",
    "PRESETS",
    "REFERENCE_H_SIZE_CM",
    "XR_HAND_JOINTS",
    "XR_HAND_PARENTS",
    "HandModel",
    "Skeleton",
    "hand_model",
    "hand_skeleton",
    "pattern_preset",
    "qmul",
    "quat_matrix",
]
