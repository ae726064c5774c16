import json

import numpy as np
import pytest

from toolkit.canonical import (CANONICAL_JOINT_NAMES, MOVABLE_JOINT_NAMES, TRANSLATABLE_JOINT_NAMES,
                               alias_schemes, bone_lengths, canonical_skeleton, match_joint_names,
                               mirror_name, schema_dir, side_of, suggest_joint_names)

FIXED = {"BODY", "leftEye", "rightEye", "lButtock", "rButtock"}


def test_56_joints_51_movable_parents_first():
    skel = canonical_skeleton()
    assert skel.joint_count == 56 == len(CANONICAL_JOINT_NAMES)
    assert len(MOVABLE_JOINT_NAMES) == 51
    assert set(CANONICAL_JOINT_NAMES) - set(MOVABLE_JOINT_NAMES) == FIXED
    assert set(TRANSLATABLE_JOINT_NAMES) == {"BODY", "hip"}
    assert np.all(skel.parents < np.arange(56))
    assert skel.roots() == [0] and skel.names[0] == "BODY"


def test_hierarchy_follows_the_spec():
    skel = canonical_skeleton()
    parent = {n: (skel.names[p] if p >= 0 else None) for n, p in zip(skel.names, skel.parents)}
    for child, par in [("hip", "BODY"), ("abdomen", "hip"), ("chest", "abdomen"), ("neck", "chest"),
                       ("head", "neck"), ("leftEye", "head"), ("lCollar", "chest"), ("lShldr", "lCollar"),
                       ("lForeArm", "lShldr"), ("lHand", "lForeArm"), ("lThumb1", "lHand"),
                       ("lPinky3", "lPinky2"), ("lButtock", "hip"), ("lThigh", "lButtock"),
                       ("lShin", "lThigh"), ("lFoot", "lShin"), ("lToe", "lFoot")]:
        assert parent[child] == par
        assert parent[mirror_name(child)] == (mirror_name(par) if par else None)


def test_rest_pose_is_a_symmetric_t_pose_in_meters_facing_z():
    skel = canonical_skeleton()
    pos = dict(zip(skel.names, skel.rest_positions()))
    assert np.allclose(skel.rest_local[:, :3, :3], np.eye(3))  # rest axes = world axes
    for name in skel.names:
        mirrored = pos[mirror_name(name)]
        assert np.allclose(pos[name], mirrored * [-1, 1, 1]), name
    assert pos["lHand"][0] > 0.6 and abs(pos["lHand"][1] - pos["lShldr"][1]) < 1e-9  # arms out along +X
    assert pos["lToe"][2] > pos["lFoot"][2]  # feet point forward (+Z)
    assert 0 < pos["lFoot"][1] < 0.15
    tails = skel.metadata["tails"]
    assert 1.70 <= tails[skel.index("head")][1] <= 1.80
    assert min(bone_lengths().values()) > 0


def test_mirror_and_side():
    assert mirror_name("lThumb2") == "rThumb2" and mirror_name("leftEye") == "rightEye"
    assert mirror_name("head") == "head" and side_of("rToe") == "right" and side_of("chest") == "center"
    assert side_of("lShldr") == "left" and side_of("leftEye") == "left"


def test_json_file_matches_its_schema_shape():
    doc = json.loads((schema_dir() / "canonical-skeleton.json").read_text())
    schema = json.loads((schema_dir() / "canonical-skeleton.schema.json").read_text())
    required = schema["properties"]["joints"]["items"]["required"]
    assert all(set(required) <= set(j) for j in doc["joints"])
    assert all(set(j) <= set(schema["properties"]["joints"]["items"]["properties"]) for j in doc["joints"])


def test_alias_files_cover_every_scheme():
    schemes = {s.scheme for s in alias_schemes()}
    assert {"poser", "secondlife", "cmu", "mixamo", "smpl", "humanik"} <= schemes


@pytest.mark.parametrize("names, scheme, expected", [
    (["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2", "mixamorig:LeftHandThumb1"],
     "mixamo", {"mixamorig:Hips": "hip", "mixamorig:Spine": "abdomen", "mixamorig:Spine2": "chest",
                "mixamorig:LeftHandThumb1": "lThumb1"}),
    (["Hips", "LHipJoint", "LeftUpLeg", "LowerBack", "Spine", "Spine1", "LThumb"], "cmu",
     {"Hips": "hip", "LHipJoint": "lButtock", "LeftUpLeg": "lThigh", "LowerBack": "abdomen", "Spine1": "chest",
      "LThumb": "lThumb1"}),
    (["pelvis", "left_hip", "right_knee", "spine3"], "smpl",
     {"pelvis": "hip", "left_hip": "lThigh", "right_knee": "rShin", "spine3": "chest"}),
    (["hip", "abdomen", "lShldr", "rEye"], "poser", {"hip": "hip", "abdomen": "abdomen", "lShldr": "lShldr",
                                                     "rEye": "rightEye"}),
])
def test_match_joint_names(names, scheme, expected):
    match = match_joint_names(names)
    assert match.scheme == scheme
    assert match.mapping == expected
    assert set(match.unmatched) == set(names) - set(expected)
    assert "BODY" in match.missing


def test_each_canonical_joint_taken_once():
    match = match_joint_names(["Hips", "hip", "HIP"])
    assert list(match.mapping.values()).count("hip") == 1


def test_suggestions_for_typos():
    assert suggest_joint_names("lForearm")[0] == "lForeArm"
    assert "lShldr" in suggest_joint_names("lShoulder")
