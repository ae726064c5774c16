import numpy as np

from toolkit import io
from toolkit.canonical import canonical_skeleton
from toolkit.model import Animation, Skeleton
from toolkit.ops.compensate import compensate
from toolkit.ops.fk import forward_kinematics
from toolkit.ops.resample import resample
from toolkit.ops.retarget import retarget


def a_pose_source():
    """The canonical skeleton with its arms down 45 degrees in the rest pose (an A-pose rig)."""
    skel = canonical_skeleton()
    pos = skel.rest_positions().copy()
    for side, sign in (("l", 1), ("r", -1)):
        shoulder = pos[skel.index(f"{side}Shldr")]
        arm = [i for i, n in enumerate(skel.names) if n[0] == side and any(
            p in n for p in ("Shldr", "ForeArm", "Hand", "Thumb", "Index", "Mid", "Ring", "Pinky"))]
        c, s = np.cos(np.radians(-45 * sign)), np.sin(np.radians(-45 * sign))
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        pos[arm] = (pos[arm] - shoulder) @ rot.T + shoulder
    local = np.tile(np.eye(4), (skel.joint_count, 1, 1))
    for i, p in enumerate(skel.parents):
        local[i, :3, 3] = pos[i] - (pos[p] if p >= 0 else 0)
    return Skeleton(names=skel.names, parents=skel.parents, rest_local=local)


def test_a_pose_rest_drives_a_t_pose_target_by_bone_direction():
    source = a_pose_source()
    target = canonical_skeleton()
    clip = Animation.rest(source, times=np.arange(3) / 25)
    out, report = retarget(source, clip, target)
    world = forward_kinematics(target, out)[0]
    l_sh, l_el = target.index("lShldr"), target.index("lForeArm")
    direction = world[l_el, :3, 3] - world[l_sh, :3, 3]
    direction /= np.linalg.norm(direction)
    assert np.allclose(direction, [np.sqrt(0.5), -np.sqrt(0.5), 0], atol=1e-9)  # arm down 45 degrees, as the source
    assert len(report.mapping) == 56 and report.synthesized == ()


def test_same_skeleton_retargets_to_itself(figure):
    skel = figure.skeleton
    clip = figure.animations[0]
    out, report = retarget(skel, clip, skel)
    assert report.synthesized == () and report.translation_scale == 1.0
    a = forward_kinematics(skel, out)[..., :3, :]
    b = forward_kinematics(skel, clip)[..., :3, :]
    assert np.max(np.abs(a - b)) < 1e-9


def test_walk_bvh_with_foot_lock(shared_assets):
    source = io.read(shared_assets / "bvh" / "walk.bvh")
    target = canonical_skeleton()
    clip, report = retarget(source.skeleton, source.animations[0], target)
    assert len(report.mapping) == 29 and set(report.unmatched_source) == {"Spine", "Neck1"}
    clip = resample(clip, 25)
    none, _, drift_none = compensate(target, clip, "none")
    locked, _, drift_locked = compensate(target, clip, "foot-lock")
    assert drift_none.foot_skate_m > 0.05
    assert drift_locked.foot_skate_m <= 0.2 * drift_none.foot_skate_m
    world = forward_kinematics(target, locked)
    assert not np.isnan(world).any()
    offsets = locked.translations[:, target.index("hip")] - clip.translations[:, target.index("hip")]
    jumps = np.linalg.norm(np.diff(offsets, axis=0), axis=1)
    # Frame 0 of this CMU file is a T-pose reference frame: the source itself jumps from it.
    assert jumps[1:].max() < 0.02
    # It walks forward (+Z) about 2.3 m in 2.9 s.
    hip = world[:, target.index("hip"), :3, 3]
    assert 1.5 < hip[-1, 2] - hip[0, 2] < 4.0


def test_a_foot_whose_toe_is_unmapped_still_aims_its_bone():
    """A "straight line" rest pose (bvhio's test.bvh: toes straight below the ankle) leaves the toe
    unmapped; the foot must still point where the source's foot bone points, not turn the figure's
    own foot by the source's rotation from its rest (which lifted the figure's toes up)."""
    from human_rigs import human_rig

    from toolkit.ops.mapping import map_skeleton
    from toolkit.transforms import euler_to_quat

    rig, labels = human_rig("cmu", "T")
    names, rest = list(rig.names), rig.rest_local.copy()
    for side in ("Left", "Right"):
        toe = names.index(f"{side}ToeBase")
        names[toe] = f"{side}Thing"  # no alias table knows it
        rest[toe, :3, 3] = [0.0, -np.linalg.norm(rest[toe, :3, 3]), 0.0]  # straight down
    rig = Skeleton(names=names, parents=rig.parents, rest_local=rest)
    mapping = map_skeleton(rig).mapping
    assert "LeftThing" not in mapping and mapping["LeftFoot"] == "lFoot"
    times = np.arange(5) / 25
    clip = Animation.rest(rig, times=times)
    rotations = clip.rotations.copy()
    foot = names.index("LeftFoot")
    rotations[:, foot] = euler_to_quat(np.stack([np.radians(np.linspace(0, -80, 5)), np.zeros(5), np.zeros(5)], -1),
                                       "XYZ")  # the toes swing from straight down to forward
    clip = Animation(name="c", fps=25, times=times, rotations=rotations, translations=clip.translations)
    target = canonical_skeleton()
    out, _ = retarget(rig, clip, target, mapping=mapping)
    src = forward_kinematics(rig, clip)[..., :3, 3]
    tgt = forward_kinematics(target, out)[..., :3, 3]
    want = src[:, names.index("LeftThing")] - src[:, foot]
    got = tgt[:, target.index("lToe")] - tgt[:, target.index("lFoot")]
    cos = np.sum(want * got, -1) / np.linalg.norm(want, axis=-1) / np.linalg.norm(got, axis=-1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.5
