import numpy as np
import pytest

from toolkit.canonical import canonical_skeleton
from toolkit.errors import UsageError
from toolkit.ops.compensate import compensate, drift_report, leg_length
from toolkit.ops.fk import animation_from_euler, forward_kinematics

THETA = np.radians(np.linspace(-30, 30, 61))


def pelvis_rotation(axis: int):
    skel = canonical_skeleton()
    sweep = np.concatenate([np.linspace(0, THETA[-1], 31), np.linspace(THETA[-1], THETA[0], 61)[1:],
                            np.linspace(THETA[0], 0, 31)[1:]])
    angles = np.zeros((sweep.size, skel.joint_count, 3))
    angles[:, skel.index("hip"), axis] = sweep
    return skel, animation_from_euler(skel, np.arange(sweep.size) / 25, angles, fps=25), sweep


def ankles(skel, clip):
    feet = [skel.index("lFoot"), skel.index("rFoot")]
    return forward_kinematics(skel, clip)[:, feet][..., :3, 3]


def test_paper_about_x_is_eq9_and_keeps_both_ankles():
    skel, clip, theta = pelvis_rotation(0)
    L = leg_length(skel)
    out, before, after = compensate(skel, clip, "paper")
    hip = skel.index("hip")
    offset = out.translations[:, hip] - clip.translations[:, hip]
    assert np.allclose(offset[:, 2], L * np.sin(theta), rtol=1e-9, atol=1e-12)
    assert np.allclose(offset[:, 1], -2 * L * np.sin(theta / 2) ** 2, rtol=1e-9, atol=1e-12)
    assert np.allclose(offset[:, 0], 0, atol=1e-12)
    rest = skel.rest_positions()[[skel.index("lFoot"), skel.index("rFoot")]]
    assert np.max(np.abs(ankles(skel, out) - rest)) < 1e-6
    moved = np.linalg.norm(ankles(skel, clip) - rest, axis=-1)
    assert np.allclose(moved, 2 * L * np.abs(np.sin(theta / 2))[:, None], atol=1e-9)
    assert after.foot_skate_m < 1e-9 < before.foot_skate_m


def test_paper_about_z_is_eq10_and_keeps_the_point_below_the_hip():
    skel, clip, theta = pelvis_rotation(2)
    L = leg_length(skel)
    out, _, _ = compensate(skel, clip, "paper")
    hip = skel.index("hip")
    offset = out.translations[:, hip] - clip.translations[:, hip]
    assert np.allclose(offset[:, 0], -L * np.sin(theta), rtol=1e-9, atol=1e-12)
    assert np.allclose(offset[:, 1], -2 * L * np.sin(theta / 2) ** 2, rtol=1e-9, atol=1e-12)
    world = forward_kinematics(skel, out)[:, hip, :3, :3]
    pelvis = forward_kinematics(skel, out)[:, hip, :3, 3]
    below = pelvis + np.einsum("fij,j->fi", world, [0, -L, 0])
    assert np.max(np.abs(below - (skel.rest_positions()[hip] - [0, L, 0]))) < 1e-9
    # Each ankle sits 9 cm to the side of that point, so it swings by 2 * 0.09 * sin(theta / 2).
    a = ankles(skel, out)
    rest = skel.rest_positions()[[skel.index("lFoot"), skel.index("rFoot")]]
    assert np.allclose(np.linalg.norm(a - rest, axis=-1), 2 * 0.09 * np.abs(np.sin(theta / 2))[:, None], atol=1e-9)


@pytest.mark.parametrize("axis", [0, 2])
def test_foot_lock_keeps_the_supporting_ankle(axis):
    skel, clip, _ = pelvis_rotation(axis)
    out, before, after = compensate(skel, clip, "foot-lock")
    a = ankles(skel, out)
    left_lower = a[:, 0, 1] <= a[:, 1, 1] + 1e-12
    support = np.where(left_lower, 0, 1)
    start = a[0, support[0]]
    steady = support == support[0]
    assert np.max(np.abs(a[steady, support[0]] - start)) < 1e-6 or after.foot_skate_m < 1e-6
    assert after.foot_skate_m < 1e-6 and after.penetration_m < 1e-9


def test_none_changes_nothing_and_bad_method_is_refused():
    skel, clip, _ = pelvis_rotation(0)
    out, before, after = compensate(skel, clip, "none")
    assert out is clip and before == after
    with pytest.raises(UsageError, match="unknown compensation 'drift'"):
        compensate(skel, clip, "drift")


def test_drift_report_of_the_rest_pose_is_zero():
    from toolkit.model import Animation

    skel = canonical_skeleton()
    report = drift_report(skel, Animation.rest(skel, times=np.arange(10) / 25))
    assert report.foot_skate_m == 0 and report.root_path_m == 0 and report.contact_frames == 10
