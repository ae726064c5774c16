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


def pelvis_bow(skeleton, degrees=20.0):
    """hip.rx 0 -> 20 -> 0 degrees over 2 s, nothing else (Euler tracks: no root height of their own)."""
    from toolkit.model.tracks import EulerTracks
    from toolkit.ops.bake import bake_tracks

    times = np.arange(51) / 25  # a key every frame: the baked angle is the track's
    values = degrees * np.sin(np.pi * times / 2)[:, None]
    tracks = EulerTracks(times=times, columns=("hip.rx",), values=values, fps=25)
    clip = bake_tracks(skeleton, tracks, fps=25)
    theta = np.radians(degrees * np.sin(np.pi * clip.times / 2))
    return clip, theta


def bow_checks(skel):
    clip, theta = pelvis_bow(skel)
    feet = [skel.index("lFoot"), skel.index("rFoot")]
    rest = skel.rest_positions()[feet]
    L = leg_length(skel)
    # none: the ankles swing around the pelvis joint's X axis by 2 r |sin(theta / 2)|, r about L.
    moved = np.linalg.norm(ankles(skel, clip) - rest, axis=-1)
    hip = skel.rest_positions()[skel.index("hip")]
    r = np.linalg.norm((rest - hip)[:, 1:], axis=1)
    assert np.allclose(moved, 2 * r[None] * np.abs(np.sin(theta / 2))[:, None], atol=1e-6)
    assert np.allclose(r, L, rtol=0.03)
    # paper: eq. 9 exactly.
    out, _, _ = compensate(skel, clip, "paper")
    offset = out.translations[:, skel.index("hip")] - clip.translations[:, skel.index("hip")]
    rest_rot = skel.rest_world()[skel.index("hip"), :3, :3]
    assert np.allclose(rest_rot, np.eye(3))  # PHF's pelvis too: offsets are in world axes
    assert np.allclose(offset[:, 2], L * np.sin(theta), atol=1e-9)
    assert np.allclose(offset[:, 1], -2 * L * np.sin(theta / 2) ** 2, atol=1e-9)
    # foot-lock: both ankles within 1 mm of where they stand, horizontally and vertically.
    locked, before, after = compensate(skel, clip, "foot-lock")
    error = np.abs(ankles(skel, locked) - rest)
    assert error[..., [0, 2]].max() < 1e-3 and error[..., 1].max() < 1e-3
    assert before.float_m > 0.04 and after.float_m < 1e-3 and after.vertical_skate_m < 1e-3
    return moved.max(), error.max()


def test_pelvis_bow_on_the_canonical_skeleton():
    moved, error = bow_checks(canonical_skeleton())
    assert moved > 0.3 and error < 1e-9


def test_pelvis_bow_on_phf(shared_assets):
    from toolkit import io

    figure = io.read(shared_assets / "poser" / "PHF-LoRes.cr2")
    moved, error = bow_checks(figure.skeleton)
    assert moved > 0.25


def test_foot_lock_keeps_a_jump_of_a_motion_with_its_own_root_height():
    """Root heights of their own (BVH) stay in the air: a 30 cm jump stays a 30 cm jump."""
    from toolkit.model import Animation

    skel = canonical_skeleton()
    times = np.arange(76) / 25
    clip = Animation.rest(skel, times=times)
    hip = skel.index("hip")
    translations = clip.translations.copy()
    up = np.where((times > 1) & (times < 1.6), 0.3 * np.sin(np.pi * (times - 1) / 0.6), 0.0)
    translations[:, hip, 1] += 0.02 + up  # a 2 cm float overall, and the jump
    clip = Animation(name="jump", fps=25, times=times, rotations=clip.rotations, translations=translations)
    kept, _, after = compensate(skel, clip, "foot-lock", root_height=True)
    y = kept.translations[:, hip, 1] - skel.rest_local[hip, 1, 3]
    assert np.allclose(y, up, atol=1e-9)  # the float is gone, the jump is kept
    flat, _, _ = compensate(skel, clip, "foot-lock")  # without a root height of its own: feet on the floor
    assert np.allclose(flat.translations[:, hip, 1], skel.rest_local[hip, 1, 3], atol=1e-9)
    assert after.float_m < 1e-9
