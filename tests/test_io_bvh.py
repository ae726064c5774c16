import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from toolkit import io
from toolkit.canonical import match_joint_names
from toolkit.conventions import EULER_ORDERS
from toolkit.errors import ReadError
from toolkit.io.bvh import BvhData, BvhJoint, bvh_text, from_asset, parse_bvh, to_asset
from toolkit.ops.fk import forward_kinematics
from toolkit.transforms import euler_to_matrix, quat_to_matrix


def three_joint_bvh(orders, motion):
    joints = [BvhJoint("root", -1, np.zeros(3), ["Xposition", "Yposition", "Zposition"]
                       + [f"{a}rotation" for a in orders[0]]),
              BvhJoint("mid", 0, np.array([0, 10.0, 0]), [f"{a}rotation" for a in orders[1]]),
              BvhJoint("tip", 1, np.array([0, 0, 5.0]), [f"{a}rotation" for a in orders[2]],
                       end_site=np.array([0, 0, 2.0]))]
    return BvhData(joints=joints, frame_time=1 / 30, motion=motion)


@given(orders=st.lists(st.sampled_from(EULER_ORDERS), min_size=3, max_size=3),
       motion=arrays(np.float64, (4, 12), elements=st.floats(-179, 179)))
def test_write_read_round_trip_all_orders(orders, motion):
    data = three_joint_bvh(orders, motion)
    back = parse_bvh("x.bvh", bvh_text(data))
    assert np.max(np.abs(back.motion - data.motion)) < 1e-6
    assert [j.channels for j in back.joints] == [j.channels for j in data.joints]
    assert [back.rotation_order(i) for i in range(3)] == orders


@given(orders=st.lists(st.sampled_from(EULER_ORDERS), min_size=3, max_size=3),
       angles=arrays(np.float64, (4, 9), elements=st.floats(-80, 80)))
def test_channel_order_is_the_product_order_and_survives_asset_round_trip(orders, angles):
    motion = np.hstack([np.zeros((4, 3)), angles])
    data = three_joint_bvh(orders, motion)
    asset = to_asset(data)
    clip = asset.animations[0]
    for j, order in enumerate(orders):
        col = angles[:, 3 * j:3 * j + 3]  # in channel order
        xyz = np.zeros_like(col)
        for k, axis in enumerate(order):
            xyz[:, "XYZ".index(axis)] = col[:, k]
        assert np.allclose(quat_to_matrix(clip.rotations[:, j]), euler_to_matrix(np.radians(xyz), order), atol=1e-9)
    again = to_asset(parse_bvh("y.bvh", bvh_text(from_asset(asset))))
    assert np.allclose(quat_to_matrix(again.animations[0].rotations), quat_to_matrix(clip.rotations), atol=1e-9)


def test_real_files_parse_and_map(shared_assets):
    walk = io.read(shared_assets / "bvh" / "walk.bvh")
    assert walk.skeleton.joint_count == 31 and walk.animations[0].frame_count == 344
    assert walk.animations[0].fps == pytest.approx(120, rel=1e-4)
    qav = io.read(shared_assets / "bvh" / "qavimator_TPose.bvh")
    assert len(match_joint_names(qav.skeleton.names).mapping) >= 18
    orders = dict(zip(qav.skeleton.names, qav.skeleton.metadata["rotation_orders"]))
    assert orders["hip"] == "XZY" and orders["lCollar"] == "YZX" and orders["lShldr"] == "ZYX" and orders["lFoot"] == "XYZ"
    raw = [j.name for j in parse_bvh(shared_assets / "bvh" / "bvhpython_test_freebvh.bvh").joints]
    mixamo = match_joint_names(raw)
    assert mixamo.scheme == "mixamo"
    read = io.read(shared_assets / "bvh" / "bvhpython_test_freebvh.bvh")  # renamed to canonical on reading
    assert "lThumb1" in read.skeleton.names and read.skeleton.source_names[0] == "mixamorig:Hips"
    assert any("mapped onto the canonical skeleton (mixamo)" in line for line in read.metadata["report"])
    for name in ("hip", "abdomen", "chest", "neck", "head", "lShldr", "rForeArm", "lHand", "lThigh", "rShin",
                 "lFoot", "rToe", "lThumb1", "rIndex3", "lMid2", "rRing1", "lPinky3"):
        assert name in mixamo.mapping.values(), name


@pytest.mark.parametrize("name", ["walk.bvh", "qavimator_TPose.bvh", "bvhpython_test_freebvh.bvh"])
def test_real_files_round_trip(shared_assets, name, tmp_path):
    source = shared_assets / "bvh" / name
    data = parse_bvh(source)
    assert np.array_equal(parse_bvh("x", bvh_text(data)).motion, data.motion)
    asset = io.read(source)
    io.write(asset, tmp_path / "out.bvh")
    back = io.read(tmp_path / "out.bvh")
    assert np.allclose(quat_to_matrix(back.animations[0].rotations), quat_to_matrix(asset.animations[0].rotations),
                       atol=1e-9)
    assert np.allclose(back.animations[0].translations, asset.animations[0].translations, atol=1e-6)


@pytest.mark.parametrize("text, message", [
    ("ROOT a\n{\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n", "must start with HIERARCHY"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Wrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n",
     r"line 5: unknown channel 'Wrotation'"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 x\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n\n", r"line 4: expected 3 numbers"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0\n",
     r"'Frames: 2' but only 1 motion rows"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n", "no MOTION section"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 1e-320\n0\n",
     r"line 9: Frame Time must be a positive number"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: nan\n0\n",
     r"line 9: Frame Time must be a positive number"),
])
def test_bad_bvh_files(text, message):
    with pytest.raises(ReadError, match=message):
        parse_bvh("bad.bvh", text)


def test_motion_columns_follow_the_written_hierarchy(tmp_path):
    """A parents-first skeleton that lists a sibling's subtree in between (not depth first) round trips."""
    from toolkit.model import Animation, Asset, Skeleton
    from toolkit.ops.fk import forward_kinematics
    from toolkit.transforms import euler_to_quat

    local = np.tile(np.eye(4), (5, 1, 1))
    local[:, :3, 3] = [[0, 1, 0], [0.2, 0, 0], [-0.2, 0, 0], [0.3, 0, 0], [-0.3, 0, 0]]
    skel = Skeleton(names=["root", "a", "b", "a2", "b2"], parents=[-1, 0, 0, 1, 2], rest_local=local)
    times = np.arange(4) / 25
    angles = np.radians(np.arange(4 * 5 * 3).reshape(4, 5, 3) * 3.0)
    clip = Animation(name="c", fps=25, times=times, rotations=euler_to_quat(angles, "ZYX"),
                     translations=np.broadcast_to(local[:, :3, 3], (4, 5, 3)).copy())
    path = tmp_path / "order.bvh"
    io.write(Asset(skeleton=skel, animations=(clip,)), path)
    back = io.read(path)
    assert list(back.skeleton.names) == ["root", "a", "a2", "b", "b2"]
    order = [back.skeleton.names.index(n) for n in skel.names]
    ours = forward_kinematics(skel, clip)[..., :3, :]
    theirs = forward_kinematics(back.skeleton, back.animations[0])[:, order][..., :3, :]
    assert np.max(np.abs(ours - theirs)) < 1e-7


def test_a_joint_with_two_rotation_channels_turns_in_their_order():
    """``CHANNELS 2 Xrotation Yrotation`` is R = Rx @ Ry (as three channels would be); the order used to
    fall back to ZYX for any joint without all three, giving Ry @ Rx."""
    text = ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
            "Yrotation\n JOINT Knee\n {\n  OFFSET 0 -10 0\n  CHANNELS 2 Xrotation Yrotation\n  JOINT Foot\n  {\n"
            "   OFFSET 0 -10 2\n   CHANNELS 1 Zrotation\n   End Site\n   {\n    OFFSET 0 -1 5\n   }\n  }\n }\n}\n"
            "MOTION\nFrames: 1\nFrame Time: 0.04\n0 0 0 0 0 0 40 50 60\n")
    asset = to_asset(parse_bvh("two.bvh", text))
    world = forward_kinematics(asset.skeleton, asset.animations[0])[0]

    def rot(axis, degrees):
        c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
        i, j = [(1, 2), (2, 0), (0, 1)]["XYZ".index(axis)]
        m = np.eye(3)
        m[i, i] = m[j, j] = c
        m[i, j], m[j, i] = -s, s
        return m

    knee = rot("X", 40) @ rot("Y", 50)
    foot = np.array([0, -10, 0]) + knee @ np.array([0, -10, 2])
    np.testing.assert_allclose(world[2, :3, 3], foot, atol=1e-9)
    np.testing.assert_allclose(world[2, :3, :3], knee @ rot("Z", 60), atol=1e-9)


SMALL_BVH = ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
             "Yrotation\n JOINT Knee\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
             "  End Site\n  {\n   OFFSET 0 -10 2\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.04\n"
             "0 0 0 0 0 0 0 0 0\n1 2 3 10 20 30 40 50 60\n")


def test_a_file_with_a_byte_order_mark_reads(tmp_path):
    """Windows tools write UTF-8 with a BOM; it used to make the first word not HIERARCHY."""
    path = tmp_path / "bom.bvh"
    path.write_bytes(b"\xef\xbb\xbf" + SMALL_BVH.replace("\n", "\r\n").encode())
    data = parse_bvh(path)
    assert [j.name for j in data.joints] == ["Hips", "Knee"]
    np.testing.assert_array_equal(data.motion, parse_bvh("plain.bvh", SMALL_BVH).motion)


def test_channel_names_are_read_in_any_case():
    """Some writers spell channels "XRotation" or "xposition"; Blender's importer reads them alike."""
    odd = SMALL_BVH.replace("Xposition", "XPOSITION").replace("Zrotation", "ZRotation").replace("Yrotation", "yrotation")
    data, plain = parse_bvh("odd.bvh", odd), parse_bvh("plain.bvh", SMALL_BVH)
    assert [j.channels for j in data.joints] == [j.channels for j in plain.joints]
    assert data.rotation_order(1) == "ZXY"


def test_frames_zero_is_a_rig_without_a_clip(tmp_path):
    """'Frames: 0' (a hierarchy alone) used to fail as 'motion rows must have 9 values'."""
    text = SMALL_BVH.split("MOTION")[0] + "MOTION\nFrames: 0\nFrame Time: 0.04\n"
    data = parse_bvh("rig.bvh", text)
    assert data.motion.shape == (0, 9)
    asset = to_asset(data)
    assert asset.skeleton.joint_count == 2 and asset.animations == ()
    for name in ("rig.glb", "rig.gltf"):  # no data: no buffer (a buffer of byteLength 0 is invalid glTF)
        io.write(asset, tmp_path / name)
        io.read(tmp_path / name)
    assert not (tmp_path / "rig.bin").exists()
    doc = json.loads((tmp_path / "rig.gltf").read_text())
    assert "buffers" not in doc and [n["name"] for n in doc["nodes"]][:2] == ["Hips", "Knee"]
