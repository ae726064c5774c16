import numpy as np

from toolkit.canonical import canonical_skeleton
from toolkit.creation import humanoid, wave_motion
from toolkit.ops.fk import forward_kinematics
from toolkit.ops.geometry import face_normals
from toolkit.ops.lbs import skin_asset
from toolkit.model import Asset


def test_humanoid_has_55_groups_and_about_12k_vertices():
    asset = humanoid()
    mesh = asset.meshes[0]
    assert 10_000 <= mesh.vertex_count <= 20_000
    assert set(mesh.group_names) == set(canonical_skeleton().names) - {"BODY"}
    assert np.allclose(asset.skins[0].weights.sum(axis=1), 1.0)
    # Faces point outward: away from their own part's centroid.
    fn = face_normals(mesh.points, mesh.faces)
    centers = np.array([mesh.points[mesh.faces[mesh.face_groups == g]].reshape(-1, 3).mean(0)
                        for g in range(len(mesh.group_names))])
    outward = np.sum(fn * (mesh.points[mesh.faces].mean(1) - centers[mesh.face_groups]), axis=1)
    assert np.all(outward > 0)
    used = np.zeros(mesh.vertex_count, bool)
    used[mesh.faces.reshape(-1)] = True
    assert used.all()


def test_humanoid_is_deterministic():
    a, b = humanoid(), humanoid()
    assert np.array_equal(a.meshes[0].points, b.meshes[0].points)
    assert np.array_equal(a.skins[0].weights, b.skins[0].weights)


def test_bending_the_left_forearm_moves_only_the_left_arm_below_the_elbow():
    body = humanoid()
    skel = body.skeleton
    from toolkit.ops.fk import animation_from_euler
    angles = np.zeros((1, skel.joint_count, 3))
    angles[0, skel.index("lForeArm"), 1] = np.radians(90)
    clip = animation_from_euler(skel, np.zeros(1), angles, fps=25)
    posed = skin_asset(Asset(skeleton=skel, meshes=body.meshes, skins=body.skins, animations=(clip,)))[0][0]
    mesh = body.meshes[0]
    moved = np.linalg.norm(posed - mesh.points, axis=1) > 1e-9
    groups = np.array(mesh.group_names)[mesh.vertex_groups()]
    allowed = {"lShldr", "lForeArm", "lHand"} | {g for g in mesh.group_names if g[0] == "l" and
                                                 any(f in g for f in ("Thumb", "Index", "Mid", "Ring", "Pinky"))}
    assert set(groups[moved]) <= allowed
    assert moved[groups == "lHand"].all() and not moved[groups == "rHand"].any()


def test_wave_motion_is_8_seconds_at_25_fps():
    clip = wave_motion()
    assert clip.fps == 25 and clip.frame_count == 201 and np.allclose(np.diff(clip.times), 0.04)
    world = forward_kinematics(canonical_skeleton(), clip)
    r_hand = world[:, canonical_skeleton().index("rHand"), :3, 3]
    assert np.ptp(r_hand[25:], axis=0).max() > 0.1  # the hand actually waves
