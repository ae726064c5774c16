"""Joint mapping from the skeleton itself: topology, rest geometry, names as evidence."""
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import FIXTURES
from human_rigs import NAMINGS, UNITS, bone_directions, human_rig, walk_clip
from toolkit import io
from toolkit.canonical import canonical_skeleton
from toolkit.cli import main
from toolkit.errors import ReadError, UsageError, ValidationError
from toolkit.model import Animation, Asset, Skeleton
from toolkit.ops.fk import forward_kinematics
from toolkit.io.joint_map import read_mapping_file
from toolkit.ops.mapping import check_mapping, map_skeleton, with_source_names
from toolkit.ops.retarget import retarget

FIGURE = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
#: Body joints geometry alone must place (the spine's subdivisions and fingers lean on names).
LIMBS = {f"{c}{part}" for c in "lr" for part in ("Collar", "Shldr", "ForeArm", "Hand", "Thigh", "Shin", "Foot", "Toe")}
#: Bones whose directions are compared: (joint, child) by canonical name.
BONES = [(f"{c}{a}", f"{c}{b}") for c in "lr" for a, b in (("Collar", "Shldr"), ("Shldr", "ForeArm"),
                                                            ("ForeArm", "Hand"), ("Thigh", "Shin"), ("Shin", "Foot"))]
BONES += [("chest", "neck"), ("neck", "head")]


def direction_errors(source: Skeleton, clip: Animation, target: Skeleton, out: Animation, mapping: dict) -> np.ndarray:
    """Angles (degrees) between the source's and the target's bone directions, every frame and bone of BONES."""
    to_source = {t: source.names.index(s) for s, t in mapping.items()}
    rest = source.rest_positions()
    pairs = [(a, b) for a, b in BONES if a in to_source and b in to_source
             and np.linalg.norm(rest[to_source[b]] - rest[to_source[a]]) > 1e-6]  # CMU's neck sits on the chest
    src = bone_directions(forward_kinematics(source, clip), [(to_source[a], to_source[b]) for a, b in pairs])
    tgt = bone_directions(forward_kinematics(target, out), [(target.index(a), target.index(b)) for a, b in pairs])
    return np.degrees(np.arccos(np.clip(np.sum(src * tgt, axis=-1), -1, 1)))


@pytest.mark.parametrize("pose", ["T", "A"])
@pytest.mark.parametrize("naming", sorted(NAMINGS))
def test_six_namings_in_two_rest_poses_map_completely_and_retarget(naming, pose):
    rig, expected = human_rig(naming, pose)
    found = map_skeleton(rig)
    assert found.structural and found.warnings == [] and found.unmapped_chains == ()
    assert {k: v for k, v in expected.items() if v is not None} == found.mapping
    assert found.scheme == naming
    clip = walk_clip(rig, expected, units=UNITS[naming])
    target = canonical_skeleton()
    out, report = retarget(rig, clip, target)
    assert report.warnings == ()
    errors = direction_errors(rig, clip, target, out, found.mapping)
    assert np.median(errors) < 2.0 and np.percentile(errors, 95) < 10.0, (np.median(errors), errors.max())
    # The figure walks forward as the rig does (1.2 m/s for 2 s, scaled by leg length).
    hip = forward_kinematics(target, out)[:, target.index("hip"), :3, 3]
    assert 2.0 < hip[-1, 2] - hip[0, 2] < 2.8


@pytest.mark.parametrize("naming", ["cmu", "mocapbank", "mixamo", "unreal", "vrm"])
def test_limbs_and_spine_come_from_geometry_without_any_names(naming):
    rig, expected = human_rig(naming, "A")
    anonymous = Skeleton(names=[f"j{i}" for i in range(rig.joint_count)], parents=rig.parents,
                         rest_local=rig.rest_local)
    found = map_skeleton(anonymous)
    got = {rig.names[int(k[1:])]: v for k, v in found.mapping.items()}
    body = LIMBS | {"hip", "abdomen", "chest", "neck", "head"}
    assert {k: v for k, v in expected.items() if v in body} == {k: v for k, v in got.items() if v in body}
    assert "facing from toes" in " ".join(i.message for i in found.issues) or naming == "mocapbank"


@pytest.mark.parametrize("naming", ["cmu", "mixamo", "unreal"])
def test_shuffled_names_are_caught_from_geometry(naming, rng):
    rig, expected = human_rig(naming, "T")
    limbs = [i for i, n in enumerate(rig.names) if expected[n] in LIMBS]
    names = list(rig.names)
    for a, b in zip(limbs, rng.permutation(limbs)):
        names[a] = rig.names[b]
    shuffled = Skeleton(names=names, parents=rig.parents, rest_local=rig.rest_local)
    found = map_skeleton(shuffled)
    moved = sum(names[i] != rig.names[i] for i in limbs)
    contradictions = [i for i in found.issues if i.kind == "contradiction"]
    assert moved >= 8 and len(contradictions) >= moved - 2
    # The limbs are mapped where the skeleton has them, not where the names say.
    got = {rig.names[i]: found.mapping.get(names[i]) for i in limbs}
    assert got == {rig.names[i]: expected[rig.names[i]] for i in limbs}
    with pytest.raises(ValidationError, match="is named as"):
        check_mapping(found, strict=True)
    check_mapping(found, strict=False)


def test_info_reports_shuffled_names_and_fails_under_strict(tmp_path, capsys, rng):
    rig, expected = human_rig("mocapbank", "T")
    names = list(rig.names)
    a, b = names.index("LeftElbow"), names.index("RightKnee")
    names[a], names[b] = names[b], names[a]
    shuffled = Skeleton(names=names, parents=rig.parents, rest_local=rig.rest_local)
    bvh = tmp_path / "swapped.bvh"
    io.write(Asset(skeleton=shuffled, animations=(Animation.rest(shuffled, times=np.arange(3) / 25),)), bvh)
    assert main(["info", str(bvh)]) == 0
    out = capsys.readouterr().out
    assert "warning: joint mapping: joint 'RightKnee' is named as rShin (mocapbank)" in out
    assert main(["info", str(bvh), "--strict"]) == 1
    assert "'LeftElbow' is named as lForeArm" in capsys.readouterr().err
    assert main(["info", str(bvh), "--json"]) == 0
    found = json.loads(capsys.readouterr().out)["mapping"]
    assert found["mapping"]["RightKnee"] == "lForeArm" and found["mapping"]["LeftElbow"] == "rShin"


def test_a_z_up_rig_is_mapped_by_names_with_a_warning():
    rig, expected = human_rig("mixamo", "T")
    lay = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # +Y up becomes +Z up
    found = map_skeleton(Skeleton(names=rig.names, parents=rig.parents, rest_local=lay @ rig.rest_local @ lay.T))
    assert not found.structural and found.mapping == {k: v for k, v in expected.items() if v is not None}
    assert any("not a standing human's" in w for w in found.warnings)
    anonymous = Skeleton(names=[f"j{i}" for i in range(rig.joint_count)], parents=rig.parents,
                         rest_local=lay @ rig.rest_local @ lay.T)
    assert map_skeleton(anonymous).mapping == {} and "structure" in map_skeleton(anonymous).issues[0].kind


def test_a_mirrored_rig_is_mapped_by_side_of_the_body():
    rig, expected = human_rig("mixamo", "T")
    mirror = np.diag([-1.0, 1, 1, 1])
    local = mirror @ rig.rest_local @ mirror  # Left* joints now on the body's right
    found = map_skeleton(Skeleton(names=rig.names, parents=rig.parents, rest_local=local))
    assert found.mapping["mixamorig:LeftArm"] == "rShldr" and found.mapping["mixamorig:RightUpLeg"] == "lThigh"
    assert any("mixamorig:LeftArm" in w and "lShldr" in w for w in found.warnings)
    # Turned to face -Z (a rotation keeps handedness): the same mapping, no warnings.
    turn = np.diag([-1.0, 1, -1, 1])
    turned = map_skeleton(Skeleton(names=rig.names, parents=rig.parents, rest_local=turn @ rig.rest_local @ turn))
    assert turned.mapping == map_skeleton(rig).mapping and turned.warnings == []


def test_unmapped_limb_chain_is_a_warning_and_an_error_under_strict(tmp_path, capsys):
    rig, expected = human_rig("mocapbank", "T")
    keep = [i for i, n in enumerate(rig.names) if not n.startswith("Right") or "Hip" in n or "Knee" in n
            or "Ankle" in n]  # no right arm
    index = {old: new for new, old in enumerate(keep)}
    one_armed = Skeleton(names=[rig.names[i] for i in keep], parents=[index.get(int(rig.parents[i]), -1) for i in keep],
                         rest_local=rig.rest_local[keep])
    found = map_skeleton(one_armed)
    assert "right arm" in found.unmapped_chains
    assert any("right arm chain is not mapped" in w for w in found.warnings)
    bvh = tmp_path / "one-armed.bvh"
    io.write(Asset(skeleton=one_armed, animations=(walk_clip(one_armed, expected, units=0.01),)), bvh)
    out = tmp_path / "x.glb"
    assert main(["convert", str(FIGURE), "--motion", str(bvh), "-o", str(out)]) == 0
    assert "right arm chain is not mapped" in capsys.readouterr().out
    strict = tmp_path / "strict.glb"
    assert main(["convert", str(FIGURE), "--motion", str(bvh), "--strict", "-o", str(strict)]) == 1
    assert "right arm chain is not mapped" in capsys.readouterr().err and not strict.exists()


def mocapbank_bvh(path, pose="A"):
    """A MocapBank-named BVH (19 joints, its own rest pose, in cm) with a 2 s walk at 25 fps."""
    rig, expected = human_rig("mocapbank", pose)
    io.write(Asset(skeleton=rig, animations=(walk_clip(rig, expected, units=UNITS["mocapbank"]),)), path)
    return expected


def test_mocapbank_bvh_maps_all_19_joints_by_geometry(tmp_path):
    expected = mocapbank_bvh(tmp_path / "mocapbank.bvh")
    read = io.read(tmp_path / "mocapbank.bvh")
    source = with_source_names(read.skeleton)
    found = map_skeleton(source)
    assert len(source.names) == 19 and found.mapping == expected
    assert found.mapping["LeftShoulder"] == "lShldr" and found.mapping["LeftCollar"] == "lCollar"
    # The clash with CMU (where LeftShoulder is the collar) is resolved by the skeleton, and said so.
    assert "geometry: shoulder" in found.evidence["LeftShoulder"][0]
    assert any(i.kind == "ambiguous name" and "'LeftShoulder' is lShldr" in i.message for i in found.issues)
    # The reader renames the joints to canonical by the same mapping.
    assert read.skeleton.names[read.skeleton.source_names.index("LeftShoulder")] == "lShldr"


def test_cmu_left_shoulder_stays_the_collar(shared_assets):
    found = map_skeleton(with_source_names(io.read(shared_assets / "bvh" / "walk.bvh").skeleton))
    assert found.mapping["LeftShoulder"] == "lCollar" and found.mapping["LeftArm"] == "lShldr"
    assert found.warnings == [] and len(found.mapping) == 29
    mixamo = map_skeleton(with_source_names(io.read(shared_assets / "bvh" / "bvhpython_test_freebvh.bvh").skeleton))
    assert mixamo.warnings == [] and mixamo.mapping["mixamorig:LeftShoulder"] == "lCollar"
    assert mixamo.mapping["mixamorig:Spine2"] == "chest" and len(mixamo.mapping) == 53


def test_overrides_and_map_files(tmp_path):
    rig, expected = human_rig("cmu", "T")
    found = map_skeleton(rig, {"Spine": "abdomen", "LowerBack": None, "LThumb": None})
    assert found.mapping["Spine"] == "abdomen" and "LowerBack" not in found.mapping and "LThumb" not in found.mapping
    assert found.evidence["Spine"] == ["override: --map"]
    with pytest.raises(UsageError, match="does not have.*'Spine1'"):
        map_skeleton(rig, {"Spine11": "chest"})
    with pytest.raises(UsageError, match="not a canonical joint.*'lForeArm'"):
        map_skeleton(rig, {"LeftArm": "lForarm"})
    with pytest.raises(UsageError, match="several joints"):
        map_skeleton(rig, {"LeftArm": "lHand", "LeftHand": "lHand"})
    good = tmp_path / "map.json"
    good.write_text(json.dumps({"LowerBack": None, "Spine": "abdomen"}))
    assert read_mapping_file(good) == {"LowerBack": None, "Spine": "abdomen"}
    bad = tmp_path / "bad.json"
    bad.write_text('{"Spine": "Abdomen"}')
    with pytest.raises(ReadError, match="bad.json: key 'Spine': 'Abdomen' is not a canonical joint"):
        read_mapping_file(bad)
    bad.write_text('{"Spine": ')
    with pytest.raises(ReadError, match="invalid JSON"):
        read_mapping_file(bad)


def test_info_prints_and_writes_the_mapping_and_convert_reads_it_back(tmp_path, capsys):
    expected = mocapbank_bvh(tmp_path / "mb.bvh")
    written = tmp_path / "map.json"
    assert main(["info", str(tmp_path / "mb.bvh"), "--mapping", "--write-map", str(written)]) == 0
    text = capsys.readouterr().out
    assert "19 of 19 joints mapped" in text and "LeftShoulder" in text and "geometry: elbow" in text
    saved = json.loads(written.read_text())
    assert saved["mapping"] == expected and saved["$schema"] == "joint-map.schema.json"
    # Edit it: leave the neck unmapped; convert honors it.
    saved["mapping"]["Neck"] = None
    written.write_text(json.dumps(saved))
    out = tmp_path / "mb.glb"
    assert main(["convert", str(FIGURE), "--motion", str(tmp_path / "mb.bvh"), "--map", str(written), "-o", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert "Neck" not in summary["drift"]["retarget"]["mapping"] and summary["drift"]["retarget"]["matched"] == 18
    assert main(["info", str(tmp_path / "mb.bvh"), "--json", "--map", str(written)]) == 0
    assert json.loads(capsys.readouterr().out)["mapping"]["mapped"] == 18


@pytest.mark.parametrize("ext", [".usda", ".bvh"])
def test_motion_from_usd_and_bvh_rigs(tmp_path, capsys, ext):
    rig, expected = human_rig("unreal", "A")
    source = tmp_path / f"unreal{ext}"
    clip = walk_clip(rig, expected, units=UNITS["unreal"])
    io.write(Asset(skeleton=rig, animations=(clip,)), source)
    out = tmp_path / "out.glb"
    assert main(["convert", str(FIGURE), "--motion", str(source), "-o", str(out), "--json"]) == 0
    drift = json.loads(capsys.readouterr().out)["drift"]
    assert drift["mapping"]["warnings"] == [] and drift["mapping"]["structural"]
    assert drift["retarget"]["mapping"]["lowerarm_l"] == "lForeArm" and drift["root_height"] == "motion's own"
    assert drift["after"]["foot_skate_m"] < 1e-6
    # The figure's limbs point where the rig's do.
    figure = io.read(out)
    to_target = {s: t for s, t in drift["retarget"]["mapping"].items()}
    errors = direction_errors(rig, clip, figure.skeleton, figure.animations[0], to_target)
    assert np.percentile(errors, 95) < 0.01


def test_motion_from_a_gltf_clip_with_clip_choice(tmp_path, capsys):
    rig, expected = human_rig("vrm", "A")
    walk = walk_clip(rig, expected)
    still = Animation.rest(rig, times=np.arange(26) / 25, name="still")
    source = tmp_path / "vrm.glb"
    io.write(Asset(skeleton=rig, animations=(still, walk)), source)
    out = tmp_path / "out.glb"
    assert main(["convert", str(FIGURE), "--motion", str(source), "--clip", "walk", "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["animations"][0]["name"] == "walk" and summary["animations"][0]["frames"] == 51
    assert summary["drift"]["mapping"]["warnings"] == [] and summary["drift"]["retarget"]["matched"] >= 19
    assert main(["convert", str(FIGURE), "--motion", str(source), "--clip", "run", "-o", str(out)]) == 2
    assert "the file's clips are 0: 'still', 1: 'walk'" in capsys.readouterr().err
    assert main(["convert", str(FIGURE), "--clip", "walk", "-o", str(out)]) == 2
    assert "--clip needs --motion" in capsys.readouterr().err


@settings(max_examples=25)
@given(naming=st.sampled_from(sorted(NAMINGS)), pose=st.sampled_from("TA"), yaw=st.floats(-np.pi, np.pi),
       scale=st.floats(0.01, 100.0), shift=st.tuples(*[st.floats(-10, 10)] * 3))
def test_mapping_ignores_where_the_rig_stands_faces_and_its_units(naming, pose, yaw, scale, shift):
    rig, expected = human_rig(naming, pose)
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]])
    local = rig.rest_local.copy()
    local[:, :3, 3] *= scale
    local[:, :3, :3] = turn[:3, :3] @ local[:, :3, :3] @ turn[:3, :3].T
    local[:, :3, 3] = local[:, :3, 3] @ turn[:3, :3].T
    root = rig.roots()[0]
    local[root, :3, 3] += shift
    found = map_skeleton(Skeleton(names=rig.names, parents=rig.parents, rest_local=local))
    assert found.mapping == {k: v for k, v in expected.items() if v is not None} and found.warnings == []
    assert len(set(found.mapping.values())) == len(found.mapping)


def _limb(side: str, sign: int) -> str:
    """One arm hanging down beside the chest (Biovision example proportions, file units)."""
    return (f"JOINT collar{side} {{ OFFSET {sign * 1.2} 16.0 1.8 CHANNELS 3 Zrotation Xrotation Yrotation "
            f"JOINT upper{side} {{ OFFSET {sign * 5.6} 0 0 CHANNELS 3 Zrotation Xrotation Yrotation "
            f"JOINT lower{side} {{ OFFSET 0 -12.0 0 CHANNELS 3 Zrotation Xrotation Yrotation "
            f"JOINT wrist{side} {{ OFFSET 0 -10.0 0 CHANNELS 3 Zrotation Xrotation Yrotation "
            "End Site { OFFSET 0 -7 0 } } } } }\n")


def _leg(side: str, sign: int) -> str:
    return (f"JOINT thigh{side} {{ OFFSET {sign * 3.9} 0 0 CHANNELS 3 Zrotation Xrotation Yrotation "
            f"JOINT knee{side} {{ OFFSET 0 -18.3 0 CHANNELS 3 Zrotation Xrotation Yrotation "
            f"JOINT ankle{side} {{ OFFSET 0 -17.4 0 CHANNELS 3 Zrotation Xrotation Yrotation "
            f"JOINT toe{side} {{ OFFSET 0 -2.8 4.5 CHANNELS 3 Zrotation Xrotation Yrotation "
            "End Site { OFFSET 0 0 2 } } } } }\n")


ARMS_DOWN_BVH = ("HIERARCHY\nROOT pelvis\n{ OFFSET 0 0 0 CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
                 "Yrotation\nJOINT ribs { OFFSET 0 5.2 0 CHANNELS 3 Zrotation Xrotation Yrotation\n"
                 "JOINT throat { OFFSET 0 18.7 0 CHANNELS 3 Zrotation Xrotation Yrotation JOINT skull { OFFSET 0 5.4 0 "
                 "CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 3.9 0 } } }\n"
                 + _limb("L", 1) + _limb("R", -1) + "}\n" + _leg("L", 1) + _leg("R", -1) + "}\nMOTION\n")


def test_a_rig_with_its_arms_hanging_down_is_mapped_by_its_skeleton():
    """The Biovision example's rest pose (arms down beside a chest joint low in the body, names in no
    alias table): the two arms are the spine's two longest subtrees, and each arm ends at its wrist
    (farthest along the bones; its shoulder is farther from the chest joint in a straight line)."""
    from toolkit.io.bvh import parse_bvh, to_asset

    count = 3 * ARMS_DOWN_BVH.count("CHANNELS 3") + 6
    rng = np.random.default_rng(7)
    rows = np.hstack([np.zeros((4, 3)), rng.uniform(-40, 40, (4, count - 3))])
    text = ARMS_DOWN_BVH + "Frames: 4\nFrame Time: 0.04\n" + "\n".join(" ".join(f"{v:.4f}" for v in r) for r in rows)
    asset = to_asset(parse_bvh("arms-down.bvh", text))
    rig = with_source_names(asset.skeleton)
    found = map_skeleton(rig)
    assert found.structural and found.unmapped_chains == ()
    for side in "LR":
        s = side.lower()
        assert {k: found.mapping[k] for k in (f"upper{side}", f"lower{side}", f"wrist{side}", f"knee{side}")} == {
            f"upper{side}": f"{s}Shldr", f"lower{side}": f"{s}ForeArm", f"wrist{side}": f"{s}Hand",
            f"knee{side}": f"{s}Shin"}
    target = canonical_skeleton()
    out, _ = retarget(rig, asset.animations[0], target, mapping=found.mapping)
    assert direction_errors(rig, asset.animations[0], target, out, found.mapping).max() < 0.5


def test_a_z_up_motion_is_stood_up_before_it_drives_a_figure():
    """A Z-up rig (a file read as it is, as Blender's importer does by default) drives the figure as
    the same rig +Y up does, instead of lying on the floor, and the report says it was turned."""
    from dataclasses import replace

    from toolkit.ops.retarget import retarget_motion
    from toolkit.transforms import matrix_to_quat, quat_multiply

    rig, labels = human_rig("cmu", "T")
    clip = walk_clip(rig, labels, seconds=1.0)
    target = canonical_skeleton()
    upright, report, _ = retarget_motion(Asset(skeleton=rig, animations=(clip,)), target, fps=25)
    assert report["mapping"].get("up_axis", "+Y") == "+Y"
    root = int(np.flatnonzero(rig.parents < 0)[0])
    for axis, lay in (("+Z", [[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), ("-X", [[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])):
        lay = np.array(lay)  # +Y up becomes `axis` up: turn the root's rest and every frame
        rest = rig.rest_local.copy()
        rest[root, :3] = lay @ rest[root, :3]
        lying = Skeleton(names=rig.names, parents=rig.parents, rest_local=rest)
        rotations, translations = clip.rotations.copy(), clip.translations.copy()
        rotations[:, root] = quat_multiply(matrix_to_quat(lay), rotations[:, root])
        translations[:, root] = translations[:, root] @ lay.T
        lying_clip = replace(clip, rotations=rotations, translations=translations)
        out, report, own_height = retarget_motion(Asset(skeleton=lying, animations=(lying_clip,)), target, fps=25)
        world, expected = forward_kinematics(target, out), forward_kinematics(target, upright)
        assert world[:, target.index("head"), 1, 3].min() > 1.4
        np.testing.assert_allclose(world[..., :3, 3], expected[..., :3, 3], atol=1e-6)
        assert report["mapping"]["up_axis"] == axis and report["mapping"]["structural"] and own_height


def _makehuman_like_rig() -> Skeleton:
    """MakeHuman's BVH rig in miniature (anonymous names, T-pose, file units): a face rig above the head
    whose highest leaf is an eye muscle three joints up, and legs that start with a bone from the
    pelvis centre (forward of the root, on the midline) out to the hip joint."""
    from toolkit.io.bvh import parse_bvh, to_asset

    ch = "CHANNELS 3 Xrotation Yrotation Zrotation"

    def j(name, offset, *kids, end=None):
        inner = "".join(kids) + (f"End Site {{ OFFSET {end} }} " if end else "")
        return f"JOINT {name} {{ OFFSET {offset} {ch} {inner}}} "

    def leg(s, x):
        return j(f"pelvis{s}", "0 3 10", j(f"hip{s}", f"{x} -1 0", j(f"knee{s}", "0 -44 0", j(
            f"ankle{s}", "0 -45 2", j(f"toe{s}", "0 -6 12", end="0 0 5")))))

    def arm(s, x):
        return j(f"collar{s}", f"{3 * x} 15 0", j(f"upper{s}", f"{15 * x} 0 0", j(f"lower{s}", f"{28 * x} 0 0", j(
            f"wrist{s}", f"{25 * x} 0 0", j(f"fa{s}", f"{8 * x} 0 2", end=f"{4 * x} 0 0"),
            j(f"fb{s}", f"{8 * x} 0 -2", end=f"{4 * x} 0 0")))))

    face = (j("jaw", "0 -3 8", end="0 -2 4") + j("eyeL", "3 6 8", end="0 0 2") + j("eyeR", "-3 6 8", end="0 0 2")
            + j("temple", "6 8 4", j("brow", "-2 3 2", j("lid", "-2 2 2", end="-1 0 1"))))
    spine = j("waist", "0 3 10", j("ribs", "0 20 0", arm("L", 1), arm("R", -1),
                                   j("throat", "0 20 0", j("skull", "0 10 0", face))))
    text = (f"HIERARCHY\nROOT root {{ OFFSET 0 95 -10 CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation "
            f"Zrotation {leg('L', 10)}{leg('R', -10)}{spine}}}\nMOTION\nFrames: 1\nFrame Time: 0.04\n")
    data = parse_bvh("mh.bvh", text + " ".join(["0"] * (6 + 3 * text.count(ch))) + "\n")
    return with_source_names(to_asset(data).skeleton)


def test_the_head_is_where_the_spine_first_branches_above_the_neck():
    found = map_skeleton(_makehuman_like_rig())
    assert found.structural and found.mapping["skull"] == "head" and found.mapping["throat"] == "neck"
    assert "brow" not in found.mapping and not found.warnings


def test_a_joint_on_the_midline_is_not_the_hip_joint():
    found = map_skeleton(_makehuman_like_rig())
    for s in "LR":
        assert (found.mapping[f"pelvis{s}"], found.mapping[f"hip{s}"]) == (f"{s.lower()}Buttock", f"{s.lower()}Thigh")


def test_a_rig_lying_at_rest_whose_motion_stands_is_not_turned():
    """A rest pose lying along +Z whose every frame's root rotation stands the body up +Y (what a
    Biped/3ds Max export can hold): the motion already stands, so turning it would lay it down."""
    from toolkit.ops.retarget import retarget_motion

    rig, labels = human_rig("cmu", "T")
    clip = walk_clip(rig, labels, seconds=1.0)
    root = int(np.flatnonzero(rig.parents < 0)[0])
    rest = rig.rest_local.copy()
    rest[root, :3] = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]) @ rest[root, :3]
    lying = Skeleton(names=rig.names, parents=rig.parents, rest_local=rest)
    target = canonical_skeleton()
    out, report, _ = retarget_motion(Asset(skeleton=lying, animations=(clip,)), target, fps=25)
    mapping = report["retarget"]["mapping"]
    assert report["mapping"]["up_axis"] == "+Y" and report["mapping"]["structural"] and len(mapping) >= 25
    assert direction_errors(lying, clip, target, out, mapping).max() < 0.5  # the limbs point where the source's do


def test_spine_subdivisions_named_as_the_chest_are_not_contradictions():
    """HumanIK lists Spine2 and Spine1 as the chest; a rig whose arms branch at Spine3 (pybvh's
    example) has both left on the spine below it: extra spine joints, not a contradiction that
    makes --strict refuse the file."""
    from toolkit.io.bvh import parse_bvh, to_asset

    ch = "CHANNELS 3 Zrotation Yrotation Xrotation"

    def chain(names, offsets, end):
        out = "".join(f"JOINT {n} {{ OFFSET {o} {ch} " for n, o in zip(names, offsets))
        return out + f"End Site {{ OFFSET {end} }} " + "} " * len(names)

    def arm(s, x):
        return chain([f"{s}Shoulder", f"{s}Arm", f"{s}ForeArm", f"{s}Hand"],
                     [f"{2 * x} 4 0", f"{5 * x} 0 0", f"{11 * x} 0 0", f"{9 * x} 0 0"], f"{4 * x} 0 0")

    def leg(s, x):
        return chain([f"{s}UpLeg", f"{s}Leg", f"{s}Foot", f"{s}ToeBase"],
                     [f"{4 * x} 0 0", "0 -17 0", "0 -16 0", "0 -3 4"], "0 0 3")

    spine = ("JOINT Spine { OFFSET 0 4 0 " + ch + " JOINT Spine1 { OFFSET 0 4 0 " + ch + " JOINT Spine2 { OFFSET 0 4 0 "
             + ch + " JOINT Spine3 { OFFSET 0 4 0 " + ch + " " + chain(["Neck", "Head"], ["0 5 0", "0 3 0"], "0 4 0")
             + arm("Left", 1) + arm("Right", -1) + "} } } } ")
    text = ("HIERARCHY\nROOT Hips { OFFSET 0 0 0 CHANNELS 6 Xposition Yposition Zposition " + ch[11:] + " "
            + leg("Left", 1) + leg("Right", -1) + spine + "}\nMOTION\nFrames: 1\nFrame Time: 0.04\n")
    data = parse_bvh("humanik.bvh", text + " ".join(["0"] * (6 + 3 * text.count(ch))) + "\n")
    found = map_skeleton(with_source_names(to_asset(data).skeleton))
    assert found.scheme == "humanik" and found.structural
    assert found.mapping["Spine3"] == "chest" and "Spine1" not in found.mapping and "Spine2" not in found.mapping
    assert found.warnings == []
    check_mapping(found, strict=True)
