"""The OpenXR hand skeleton (gloved.estimator.skeleton): the 26 joints in the extension's order,
bone lengths fixed by the hand size whatever the pose, unit quaternions oriented as the extension
defines them, hand-computed open hand and fist, left = mirrored right, and the fast path held to
a plain joint-by-joint chain of rotations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gloved.estimator import JOINT_NAMES
from gloved.estimator import skeleton as sk
from gloved.estimator.skeleton import (
    DEFAULT_H_SIZE_CM,
    REFERENCE_H_SIZE_CM,
    XR_HAND_JOINTS,
    XR_HAND_PARENTS,
    hand_model,
    hand_skeleton,
    qmul,
    quat_matrix,
)

#: XrHandJointEXT, as the OpenXR 1.1 specification lists it (value = position).
XR_ENUM = (
    "XR_HAND_JOINT_PALM_EXT", "XR_HAND_JOINT_WRIST_EXT",
    "XR_HAND_JOINT_THUMB_METACARPAL_EXT", "XR_HAND_JOINT_THUMB_PROXIMAL_EXT",
    "XR_HAND_JOINT_THUMB_DISTAL_EXT", "XR_HAND_JOINT_THUMB_TIP_EXT",
    "XR_HAND_JOINT_INDEX_METACARPAL_EXT", "XR_HAND_JOINT_INDEX_PROXIMAL_EXT",
    "XR_HAND_JOINT_INDEX_INTERMEDIATE_EXT", "XR_HAND_JOINT_INDEX_DISTAL_EXT",
    "XR_HAND_JOINT_INDEX_TIP_EXT",
    "XR_HAND_JOINT_MIDDLE_METACARPAL_EXT", "XR_HAND_JOINT_MIDDLE_PROXIMAL_EXT",
    "XR_HAND_JOINT_MIDDLE_INTERMEDIATE_EXT", "XR_HAND_JOINT_MIDDLE_DISTAL_EXT",
    "XR_HAND_JOINT_MIDDLE_TIP_EXT",
    "XR_HAND_JOINT_RING_METACARPAL_EXT", "XR_HAND_JOINT_RING_PROXIMAL_EXT",
    "XR_HAND_JOINT_RING_INTERMEDIATE_EXT", "XR_HAND_JOINT_RING_DISTAL_EXT",
    "XR_HAND_JOINT_RING_TIP_EXT",
    "XR_HAND_JOINT_LITTLE_METACARPAL_EXT", "XR_HAND_JOINT_LITTLE_PROXIMAL_EXT",
    "XR_HAND_JOINT_LITTLE_INTERMEDIATE_EXT", "XR_HAND_JOINT_LITTLE_DISTAL_EXT",
    "XR_HAND_JOINT_LITTLE_TIP_EXT",
)  # fmt: skip

PATTERNS = ("standard", "lateral", "tripod", "parallel_ext", "scissors")
J = {name: i for i, name in enumerate(XR_HAND_JOINTS)}
OPEN = np.zeros(15)
FIST = np.array([30, 40, 30, 90, 90, 60, 90, 90, 60, 90, 90, 60, 90, 90, 60], dtype=float)

angles_st = st.lists(st.floats(-30.0, 130.0), min_size=15, max_size=15)
sizes_st = st.one_of(st.none(), st.floats(14.0, 24.0))
hands_st = st.sampled_from(("left", "right"))


@st.composite
def ratios_st(draw: st.DrawFn) -> dict[str, float]:
    names = draw(st.lists(st.sampled_from(PATTERNS), min_size=1, max_size=5, unique=True))
    w = [draw(st.floats(0.01, 1.0)) for _ in names]
    return {n: x / sum(w) for n, x in zip(names, w, strict=True)}


# ----------------------------------------------------------------------------- reference
def qx(t: float) -> tuple[float, float, float, float]:
    return (math.sin(t / 2), 0.0, 0.0, math.cos(t / 2))


def qy(t: float) -> tuple[float, float, float, float]:
    return (0.0, math.sin(t / 2), 0.0, math.cos(t / 2))


def qz(t: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(t / 2), math.cos(t / 2))


def reference(angles, ratios, h_size_cm=None, hand="right"):
    """The skeleton joint by joint: each bone's rotation composed onto its parent's, the
    coupling of the unsensed axes written out from the module's constants."""
    m = hand_model(h_size_cm, "right")
    th = np.radians(np.asarray(angles, dtype=float)).reshape(5, 3)
    w = np.array([ratios[n] for n in ratios]) if ratios else np.ones(1)
    presets = np.array([sk.pattern_preset(n) for n in ratios] if ratios else [sk.PRESETS["power"]])
    u_abd, u_opp, u_splay = w @ presets
    down = np.array([0.0, 0.0, -1.0])
    pos = np.zeros((26, 3))
    quat = np.zeros((26, 4))
    quat[J["wrist"]] = (0, 0, 0, 1)

    def chain(name, parts, start, w1, flex):
        q, p = w1, start
        for k, part in enumerate(parts):
            q = qmul(q, qx(-flex[k])) if k < 3 else q
            pos[J[f"{name}_{part}"]] = p
            quat[J[f"{name}_{part}"]] = q
            if k < 3:
                p = p + quat_matrix(q) @ down * m.bone_lengths[sk.FINGERS.index(name), k]

    cmc_deg = math.degrees(th[0, 0])
    a = -math.radians(u_abd + sk.THUMB_ABD_PER_CMC * cmc_deg)
    b = math.radians(u_opp + sk.THUMB_OPP_PER_CMC * cmc_deg)
    w1 = qmul(qmul(tuple(m.base_quats[0]), qx(a)), qz(b))
    chain("thumb", ("metacarpal", "proximal", "distal", "tip"), m.cmc_points[0], w1, th[0])
    for f, name in enumerate(sk.FINGERS[1:], start=1):
        curl = math.degrees(th[f, 0] + th[f, 1]) / 180.0
        a = -math.radians(sk.CUP_DEG[f - 1] * curl)
        b = math.radians(sk.SPLAY_DEG[f - 1] * (u_splay - curl))
        q_mc = qmul(tuple(m.base_quats[f]), qx(a))
        pos[J[f"{name}_metacarpal"]] = m.cmc_points[f]
        quat[J[f"{name}_metacarpal"]] = q_mc
        knuckle = m.cmc_points[f] + quat_matrix(q_mc) @ down * m.metacarpal_lengths[f]
        chain(
            name, ("proximal", "intermediate", "distal", "tip"), knuckle, qmul(q_mc, qy(b)), th[f]
        )
    pos[J["palm"]] = (pos[J["middle_metacarpal"]] + pos[J["middle_proximal"]]) / 2
    quat[J["palm"]] = quat[J["middle_metacarpal"]]
    if hand == "left":
        pos[:, 0] *= -1
        quat[:, 1:3] *= -1
    return pos, quat


# ----------------------------------------------------------------------------- tests
def test_26_joints_in_the_extensions_order() -> None:
    assert len(XR_HAND_JOINTS) == 26 == len(XR_ENUM)
    for ours, theirs in zip(XR_HAND_JOINTS, XR_ENUM, strict=True):
        assert theirs == f"XR_HAND_JOINT_{ours.upper()}_EXT"
    s = hand_skeleton(FIST, {"standard": 1.0})
    assert s.positions.shape == (26, 3)
    assert s.orientations.shape == (26, 4)
    assert s.radii.shape == (26,)
    assert JOINT_NAMES[0] == "thumb_cmc"


@settings(max_examples=200, deadline=None)
@given(angles_st, ratios_st(), sizes_st, hands_st)
def test_the_fast_path_is_the_chain_of_rotations(angles, ratios, h, hand) -> None:
    s = hand_skeleton(angles, ratios, h, hand)
    pos, quat = reference(angles, ratios, h, hand)
    np.testing.assert_allclose(s.positions, pos, atol=1e-12)
    np.testing.assert_allclose(s.orientations, quat, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(angles_st, ratios_st(), sizes_st, hands_st)
def test_bone_lengths_are_constant_over_any_motion(angles, ratios, h, hand) -> None:
    rest = hand_skeleton(OPEN, None, h, hand).positions
    moved = hand_skeleton(angles, ratios, h, hand).positions
    for j, parent in enumerate(XR_HAND_PARENTS):
        if parent < 0 or XR_HAND_JOINTS[j] == "palm":
            continue
        assert np.linalg.norm(moved[j] - moved[parent]) == pytest.approx(
            np.linalg.norm(rest[j] - rest[parent]), abs=1e-12
        ), XR_HAND_JOINTS[j]
    # the palm stays at the middle metacarpal's centre
    np.testing.assert_allclose(
        moved[J["palm"]],
        (moved[J["middle_metacarpal"]] + moved[J["middle_proximal"]]) / 2,
        atol=1e-12,
    )


@settings(max_examples=200, deadline=None)
@given(angles_st, ratios_st(), sizes_st, hands_st)
def test_quaternions_are_unit_and_oriented_as_the_extension_says(angles, ratios, h, hand) -> None:
    """+Z of every joint points along its bone away from the tip (towards the wrist); a tip has
    the orientation of its distal joint; the wrist's +Z is the line from the middle knuckle."""
    s = hand_skeleton(angles, ratios, h, hand)
    np.testing.assert_allclose(np.linalg.norm(s.orientations, axis=1), 1.0, atol=1e-12)
    children = {p: j for j, p in enumerate(XR_HAND_PARENTS) if p > 1}
    for j, name in enumerate(XR_HAND_JOINTS):
        R = quat_matrix(s.orientations[j])
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)  # the right hand rule, both hands
        if name.endswith("_tip"):
            np.testing.assert_allclose(s.orientations[j], s.orientations[j - 1], atol=1e-12)
            continue
        if name == "palm":
            child, origin = J["middle_proximal"], J["middle_metacarpal"]
        elif name == "wrist":
            child, origin = J["middle_proximal"], j
        else:
            child, origin = children[j], j
        back = s.positions[origin] - s.positions[child]
        np.testing.assert_allclose(R[:, 2], back / np.linalg.norm(back), atol=1e-9)


def test_open_hand_hand_computed() -> None:
    """All angles 0: the middle finger lies straight along -Z, its joints at Greiner's links
    scaled to H_size; its tip is H_size from the wrist crease; the index is spread 8 deg out
    of its metacarpal's line, towards the thumb."""
    h = 20.0
    s = hand_skeleton(OPEN, {"standard": 1.0}, h, "right")
    k = h / REFERENCE_H_SIZE_CM / 100.0
    links = [7.81, 8.46], [4.97, 5.48], [2.51, 2.64], [2.55, 2.87]  # Greiner d3, F and M
    z = -np.cumsum([sum(v) / 2 for v in links]) * k
    for name, zz in zip(("proximal", "intermediate", "distal", "tip"), z, strict=True):
        np.testing.assert_allclose(s.positions[J[f"middle_{name}"]], (0, 0, zz), atol=1e-12)
        np.testing.assert_allclose(s.orientations[J[f"middle_{name}"]], (0, 0, 0, 1), atol=1e-12)
    np.testing.assert_allclose(s.positions[J["middle_tip"]], (0, 0, -h / 100), atol=1e-12)
    np.testing.assert_allclose(s.orientations[J["wrist"]], (0, 0, 0, 1), atol=1e-15)
    # index: the metacarpal's yaw from where its base and knuckle sit, plus 8 deg of spread
    base = np.array([-1.1, 0.0, -1.5])
    knuckle = np.array([-2.1, 0.0, -math.sqrt(((6.96 + 7.68) / 2) ** 2 - 2.1**2)])
    v = knuckle - base
    yaw = math.atan2(-v[0], -v[2])
    np.testing.assert_allclose(s.positions[J["index_proximal"]], knuckle * k, atol=1e-12)
    beta = yaw + math.radians(8.0)
    np.testing.assert_allclose(
        s.orientations[J["index_proximal"]],
        (0, math.sin(beta / 2), 0, math.cos(beta / 2)),
        atol=1e-12,
    )


def test_fist_hand_computed() -> None:
    """Middle finger MCP 90, PIP 90, DIP 60: the proximal phalanx points down (-Y), the middle
    one back towards the wrist (+Z), the distal one at 240 deg of flexion."""
    h = DEFAULT_H_SIZE_CM
    s = hand_skeleton(FIST, {"standard": 1.0}, None, "right")
    k = h / REFERENCE_H_SIZE_CM / 100.0
    l_mc, l1, l2, l3 = (
        (7.81 + 8.46) / 2 * k,
        (4.97 + 5.48) / 2 * k,
        (2.51 + 2.64) / 2 * k,
        (2.55 + 2.87) / 2 * k,
    )
    mcp = np.array([0.0, 0.0, -l_mc])
    pip = mcp + np.array([0.0, -l1, 0.0])
    dip = pip + np.array([0.0, 0.0, l2])
    t = math.radians(240.0)
    tip = dip + l3 * np.array([0.0, -math.sin(t), -math.cos(t)])
    for name, p in zip(
        ("proximal", "intermediate", "distal", "tip"), (mcp, pip, dip, tip), strict=True
    ):
        np.testing.assert_allclose(s.positions[J[f"middle_{name}"]], p, atol=1e-12)
    r2 = math.sqrt(0.5)
    np.testing.assert_allclose(s.orientations[J["middle_proximal"]], (-r2, 0, 0, r2), atol=1e-12)
    np.testing.assert_allclose(s.orientations[J["middle_intermediate"]], (-1, 0, 0, 0), atol=1e-12)
    # a fist's fingertips are near the palm, an open hand's far from it
    open_ = hand_skeleton(OPEN, {"standard": 1.0})
    for f in ("index", "middle", "ring", "little"):
        tip_j = J[f"{f}_tip"]
        assert np.linalg.norm(s.positions[tip_j] - s.positions[J["palm"]]) < 0.06
        assert np.linalg.norm(open_.positions[tip_j] - open_.positions[J["palm"]]) > 0.07
        assert s.positions[tip_j][1] < 0  # below the back of the hand: palmar


@settings(max_examples=100, deadline=None)
@given(angles_st, ratios_st(), sizes_st)
def test_left_and_right_hands_are_mirrored(angles, ratios, h) -> None:
    right = hand_skeleton(angles, ratios, h, "right")
    left = hand_skeleton(angles, ratios, h, "left")
    np.testing.assert_allclose(left.positions, right.positions * (-1, 1, 1), atol=1e-12)
    np.testing.assert_allclose(left.orientations, right.orientations * (1, -1, -1, 1), atol=1e-12)
    mirror = np.diag([-1.0, 1.0, 1.0])
    for j in range(26):
        np.testing.assert_allclose(
            quat_matrix(left.orientations[j]),
            mirror @ quat_matrix(right.orientations[j]) @ mirror,
            atol=1e-12,
        )
    np.testing.assert_array_equal(left.radii, right.radii)
    assert (
        hand_skeleton(angles, ratios, h, "unknown").positions.tolist() == right.positions.tolist()
    )


def test_hand_size_scales_the_hand() -> None:
    a = hand_skeleton(FIST, {"tripod": 1.0}, None)
    np.testing.assert_array_equal(
        a.positions, hand_skeleton(FIST, {"tripod": 1.0}, DEFAULT_H_SIZE_CM).positions
    )
    b = hand_skeleton(FIST, {"tripod": 1.0}, 2 * DEFAULT_H_SIZE_CM)
    np.testing.assert_allclose(b.positions, 2 * a.positions, atol=1e-12)
    np.testing.assert_allclose(b.radii, 2 * a.radii)
    assert (a.radii > 0.004).all() and (a.radii < 0.03).all()
    with pytest.raises(ValueError, match="hand size"):
        hand_skeleton(FIST, None, -3.0)


def test_the_patterns_move_the_thumb() -> None:
    """Half closed: a lateral pinch keeps the thumb on the index's radial side, a tripod brings
    it across, under the index's tip; no ratios is the power-grasp preset."""
    half = FIST / 2
    lateral = hand_skeleton(half, {"lateral": 1.0}).positions
    tripod = hand_skeleton(half, {"tripod_pinch": 1.0}).positions
    tip, index_tip = J["thumb_tip"], J["index_tip"]
    assert lateral[tip][0] < lateral[index_tip][0] - 0.02
    assert tripod[tip][0] > tripod[index_tip][0]
    assert np.linalg.norm(tripod[tip] - tripod[index_tip]) < 0.04
    np.testing.assert_allclose(
        hand_skeleton(FIST, None).positions,
        hand_skeleton(FIST, {"cylinder": 1.0}).positions,
        atol=1e-15,
    )


@pytest.mark.parametrize("bad", [[10.0] * 14, [10.0] * 16, [], np.zeros((3, 5))])
def test_a_pose_of_other_than_15_angles_is_refused(bad) -> None:
    with pytest.raises(ValueError, match="15 angles"):
        hand_skeleton(bad, {"power": 1.0})


def test_an_array_of_angles_gives_the_lists_skeleton() -> None:
    angles = np.linspace(0.0, 80.0, 15)
    a = hand_skeleton(angles, None, 18.0)
    b = hand_skeleton(angles.tolist(), None, 18.0)
    assert np.allclose(a.positions, b.positions, atol=1e-12)
    assert np.allclose(a.orientations, b.orientations, atol=1e-12)
