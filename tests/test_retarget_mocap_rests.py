"""Motion-capture rigs whose rest pose is no human shape, and figures whose root sits above the pelvis.

Traits of public mocap datasets (mocapsweep), rebuilt here from the synthetic rigs of ``human_rigs``:
LaFAN1 and Bandai-Namco's BVH files rest with every bone along its joint's local X (at zero rotations
the legs, spine and arms lie on one line; the clip's rotations stand the body up), Bandai-Namco names
its joints Shoulder_L (the collar), UpperLeg_L, LowerLeg_L, Toes_L under a root joint_Root on the
floor, and PHF's root BODY sits at the chest, above the pelvis.
"""
from dataclasses import replace

import numpy as np

from human_rigs import human_rig, walk_clip
from test_mapping import direction_errors
from toolkit.canonical import canonical_skeleton
from toolkit.model import Animation, Asset, Skeleton
from toolkit.ops.fk import forward_kinematics
from toolkit.ops.mapping import map_skeleton
from toolkit.ops.retarget import retarget, retarget_motion
from toolkit.transforms import matrix_to_quat, quat_to_matrix, rotation_between

MAIN = {"hip", "abdomen", "chest", "neck", "head"} | {f"{c}{p}" for c in "lr" for p in
                                                      ("Collar", "Shldr", "ForeArm", "Hand", "Thigh", "Shin", "Foot")}


def line_rest(skeleton: Skeleton, clip: Animation) -> tuple[Skeleton, Animation]:
    """The same rig and motion with each joint's first bone along its local +X at rest (LaFAN1's way).

    Every joint gets a fixed orientation ``A`` turning +X onto its first child's bone; the offsets
    are seen in the parent's ``A`` and the clip's local rotations become ``A_p^T L A``, so every
    frame's world positions are unchanged while the zero-rotation rest folds the body onto lines.
    """
    pos = skeleton.rest_positions()
    turn = np.tile(np.eye(3), (skeleton.joint_count, 1, 1))
    for j in range(skeleton.joint_count):
        bones = [pos[k] - pos[j] for k in skeleton.children(j) if np.linalg.norm(pos[k] - pos[j]) > 1e-9]
        if bones:
            turn[j] = rotation_between(np.array([1.0, 0, 0]), bones[0])
    parent_turn = np.array([turn[p] if p >= 0 else np.eye(3) for p in skeleton.parents])
    rest = skeleton.rest_local.copy()
    rest[:, :3, :3] = np.eye(3)
    rest[:, :3, 3] = np.einsum("jba,jb->ja", parent_turn, skeleton.rest_local[:, :3, 3])
    local = quat_to_matrix(clip.rotations)
    rotations = matrix_to_quat(np.swapaxes(parent_turn, -1, -2)[None] @ local @ turn[None])
    translations = np.einsum("jba,fjb->fja", parent_turn, clip.translations)
    lined = Skeleton(names=skeleton.names, parents=skeleton.parents, rest_local=rest)
    return lined, replace(clip, rotations=rotations, translations=translations)


def test_a_rest_pose_on_one_line_is_mapped_in_a_frame_of_its_clip():
    """LaFAN1's rest: before, 'not a standing human: mapped by names only' (refused under --strict)
    and no leg length, so the pelvis moved in file units (inches here) as if they were meters."""
    rig, labels = human_rig("cmu", "T")
    walk = walk_clip(rig, labels, seconds=1.0)
    # A T-pose first frame, then the walk (the synthetic walk's knees are bent in every frame, which
    # the leg labels, measured from a standing rest, do not read: see the report).
    rest = rig.rest_local[:, :3, 3]
    clip = Animation(name="walk", fps=walk.fps, times=np.arange(walk.frame_count + 1) / walk.fps,
                     rotations=np.concatenate([np.tile([0.0, 0, 0, 1], (1, rig.joint_count, 1)), walk.rotations]),
                     translations=np.concatenate([rest[None], walk.translations]))
    lined, lined_clip = line_rest(rig, clip)
    np.testing.assert_allclose(forward_kinematics(lined, lined_clip)[..., :3, 3],
                               forward_kinematics(rig, clip)[..., :3, 3], atol=1e-9)
    assert not map_skeleton(lined).structural  # the trait: no human at rest
    target = canonical_skeleton()
    upright, _, _ = retarget_motion(Asset(skeleton=rig, animations=(clip,)), target, fps=25)
    out, report, _ = retarget_motion(Asset(skeleton=lined, animations=(lined_clip,)), target, fps=25)
    assert report["mapping"]["structural"] and report["mapping"]["warnings"] == []
    assert report["mapping"]["up_axis"] == "+Y" and report["mapping"]["rest_from_frame"] is not None
    mapping = report["retarget"]["mapping"]
    assert MAIN <= set(mapping.values())
    assert direction_errors(lined, lined_clip, target, out, mapping).max() < 0.5
    # The pelvis walks as the upright rig drives it (1.2 m/s scaled by the legs, and its bob); its
    # height is measured above the clip's own ground (the ankles' 10th percentile), not from a rest.
    hip = target.index("hip")
    path = forward_kinematics(target, out)[:, hip, :3, 3]
    expected = forward_kinematics(target, upright)[:, hip, :3, 3]
    np.testing.assert_allclose(path[:, [0, 2]], expected[:, [0, 2]], atol=1e-3)
    assert np.ptp(path[:, 1] - expected[:, 1]) < 1e-3 and np.abs(path[:, 1] - expected[:, 1]).max() < 0.05


def _bandai_rig() -> tuple[Skeleton, dict[str, str | None]]:
    """The Unreal-shaped test rig (root on the floor above the pelvis) with Bandai-Namco's joint names."""
    rig, labels = human_rig("unreal", "T")
    names = {"root": "joint_Root", "pelvis": "Hips", "spine_01": "Spine", "spine_03": "Chest", "neck_01": "Neck",
             "head": "Head"}
    for c, s in (("l", "L"), ("r", "R")):
        names.update({f"clavicle_{c}": f"Shoulder_{s}", f"upperarm_{c}": f"UpperArm_{s}",
                      f"lowerarm_{c}": f"LowerArm_{s}", f"hand_{c}": f"Hand_{s}", f"thigh_{c}": f"UpperLeg_{s}",
                      f"calf_{c}": f"LowerLeg_{s}", f"foot_{c}": f"Foot_{s}", f"ball_{c}": f"Toes_{s}"})
    renamed = [names.get(n, f"extra{i}") for i, n in enumerate(rig.names)]
    return (Skeleton(names=renamed, parents=rig.parents, rest_local=rig.rest_local),
            {renamed[i]: labels[n] for i, n in enumerate(rig.names)})


def test_bandai_namco_names_map_every_limb():
    """Bandai-Namco's names (Shoulder_L the collar, UpperLeg_L, LowerLeg_L, Toes_L) map by name alone,
    as they must on its line rest; before, both legs' thighs and shins and the collars were lost."""
    rig, labels = _bandai_rig()
    clip = walk_clip(rig, labels, seconds=0.5)
    lined, _ = line_rest(rig, clip)
    found = map_skeleton(lined)
    assert not found.structural and found.scheme == "bandai" and found.unmapped_chains == ()
    expected = {n: lab for n, lab in labels.items() if lab in MAIN | {"BODY", "lToe", "rToe"}}
    assert {n: lab for n, lab in found.mapping.items() if n in expected} == expected


def test_a_figure_root_above_its_pelvis_is_not_turned_over():
    """PHF's BODY sits at the chest, a mocap root (joint_Root) on the floor: aiming BODY's 'bone' to
    the pelvis turned BODY by ~180 degrees, and the pelvis, placed in BODY's rest frame, rose by
    twice BODY's height above it (PHF: feet 0.3-0.4 m in the air)."""
    rig, labels = _bandai_rig()
    walk = walk_clip(rig, labels, seconds=1.0)
    # The mocap root turns 40 degrees about +Y over the clip (a walk along a curve).
    angle = np.radians(np.linspace(0.0, 40.0, walk.frame_count))
    rotations = walk.rotations.copy()
    rotations[:, 0] = np.stack([0 * angle, np.sin(angle / 2), 0 * angle, np.cos(angle / 2)], axis=1)
    clip = replace(walk, rotations=rotations)
    canonical = canonical_skeleton()
    high = canonical.rest_local.copy()  # BODY lifted to 1.2 m, the pelvis kept where it is in the world
    body, hip = canonical.index("BODY"), canonical.index("hip")
    assert canonical.parents[hip] == body
    high[body, 1, 3] += 1.2
    high[hip, 1, 3] -= 1.2
    lifted = Skeleton(names=canonical.names, parents=canonical.parents, rest_local=high)
    found = map_skeleton(rig)
    assert found.mapping["joint_Root"] == "BODY"
    source = forward_kinematics(rig, clip)[:, rig.names.index("Hips"), :3, 3]
    rest_hips = rig.rest_positions()[rig.names.index("Hips")]
    for target in (canonical, lifted):
        out, report = retarget(rig, clip, target, mapping=found.mapping)
        world = forward_kinematics(target, out)
        # The pelvis goes where the source's does (from the figure's rest, scaled by the legs) ...
        path = world[:, hip, :3, 3] - target.rest_positions()[hip]
        np.testing.assert_allclose(path, report.translation_scale * (source - rest_hips), atol=1e-6)
        assert direction_errors(rig, clip, target, out, found.mapping).max() < 0.5
        # ... and BODY turns as the source's root does, not over.
        turn = np.degrees(2 * np.arccos(np.clip(np.abs(out.rotations[:, body, 3]), 0, 1)))
        np.testing.assert_allclose(turn, np.degrees(angle), atol=1e-6)


def test_a_stride_with_the_toes_behind_the_knees_keeps_its_sides():
    """A walk's frame as the rest (how :func:`stand_up` reads a line rest): the feet lie apart along
    the facing and behind the knees, which made the mapping face backwards and swap every limb's side."""
    from toolkit.ops.retarget import pose_as_rest

    rig, labels = human_rig("cmu", "T")
    clip = walk_clip(rig, labels, seconds=1.0)
    for frame in (0, 6, 12, 18):
        found = map_skeleton(pose_as_rest(rig, clip, frame))
        assert found.structural
        sides = {n: lab[0] for n, lab in found.mapping.items() if lab in MAIN and lab[0] in "lr"}
        assert len(sides) >= 12 and sides == {n: labels[n][0] for n in sides}, (frame, sides)
