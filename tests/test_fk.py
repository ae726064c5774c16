import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from rigs import random_quats, random_skeleton
from toolkit.canonical import canonical_skeleton
from toolkit.model import Animation, Skeleton
from toolkit.ops.fk import animation_from_euler, forward_kinematics
from toolkit.transforms import euler_to_matrix

Q = np.pi / 2


def three_joint_chain() -> Skeleton:
    """j0 at the origin, j1 one meter up, j2 one more meter up (rest rotations identity)."""
    local = np.tile(np.eye(4), (3, 1, 1))
    local[1:, 1, 3] = 1.0
    return Skeleton(names=["j0", "j1", "j2"], parents=[-1, 0, 1], rest_local=local)


def pose(angles_deg, translations=None):
    skel = three_joint_chain()
    angles = np.radians(np.asarray(angles_deg, dtype=float))[None]
    anim = animation_from_euler(skel, np.zeros(1), angles, fps=25,
                                translations=None if translations is None else np.asarray(translations)[None])
    return forward_kinematics(skel, anim)[0]


def test_rest_chain():
    world = pose([[0, 0, 0]] * 3)
    assert np.allclose(world[:, :3, 3], [[0, 0, 0], [0, 1, 0], [0, 2, 0]])


def test_root_about_z_swings_chain_to_minus_x():
    world = pose([[0, 0, 90], [0, 0, 0], [0, 0, 0]])
    assert np.allclose(world[:, :3, 3], [[0, 0, 0], [-1, 0, 0], [-2, 0, 0]])


def test_child_about_x_after_root_about_z():
    # j1's offset to j2 (0,1,0) turns to (0,0,1) about X, which Z then leaves alone.
    world = pose([[0, 0, 90], [90, 0, 0], [0, 0, 0]])
    assert np.allclose(world[:, :3, 3], [[0, 0, 0], [-1, 0, 0], [-1, 0, 1]])


def test_about_y_leaves_a_vertical_chain_in_place_but_turns_frames():
    world = pose([[0, 90, 0], [90, 0, 0], [0, 0, 0]])
    # Rx(90) on j1 sends (0,1,0) to (0,0,1); Ry(90) on j0 then sends it to (1,0,0).
    assert np.allclose(world[:, :3, 3], [[0, 0, 0], [0, 1, 0], [1, 1, 0]])
    assert np.allclose(world[0, :3, :3], euler_to_matrix(np.radians([0, 90, 0])))


def test_euler_order_is_z_y_x_with_x_applied_first():
    world = pose([[90, 90, 0], [0, 0, 0], [0, 0, 0]])
    # Ry(90) @ Rx(90) @ (0,1,0): X first gives (0,0,1), then Y gives (1,0,0).
    assert np.allclose(world[1, :3, 3], [1, 0, 0])


def test_root_translation_moves_everything():
    world = pose([[0, 0, 0]] * 3, translations=[[0.5, 0, -1], [0, 0, 0], [0, 0, 0]])
    assert np.allclose(world[:, :3, 3], [[0.5, 0, -1], [0.5, 1, -1], [0.5, 2, -1]])


def test_motion_of_a_bone_affects_only_descendants():
    skel = canonical_skeleton()
    angles = np.zeros((1, skel.joint_count, 3))
    angles[0, skel.index("lForeArm"), 2] = 1.0
    world = forward_kinematics(skel, animation_from_euler(skel, np.zeros(1), angles, fps=25))[0]
    moved = ~np.all(np.isclose(world, skel.rest_world()), axis=(1, 2))
    expected = {n for n in skel.names if n.startswith(("lForeArm", "lHand", "lThumb", "lIndex", "lMid",
                                                        "lRing", "lPinky"))}
    assert {skel.names[i] for i in np.nonzero(moved)[0]} == expected


@given(seed=st.integers(0, 2**31), joints=st.integers(1, 12), frames=st.integers(1, 5))
def test_fk_of_identity_tracks_is_the_rest_pose(seed, joints, frames):
    rng = np.random.default_rng(seed)
    skel = random_skeleton(rng, joints)
    anim = animation_from_euler(skel, np.arange(frames) / 25.0, np.zeros((frames, joints, 3)), fps=25)
    world = forward_kinematics(skel, anim)
    assert np.allclose(world, skel.rest_world()[None], atol=1e-12)


def test_fk_vectorized_equals_per_frame_recursion(rng):
    skel = random_skeleton(rng, 9)
    frames = 7
    anim = Animation(name="r", fps=25, times=np.arange(frames) / 25, rotations=random_quats(rng, (frames, 9)),
                     translations=rng.normal(size=(frames, 9, 3)))
    world = forward_kinematics(skel, anim)
    from toolkit.transforms import compose_trs
    for f in range(frames):
        for j in range(9):
            chain = []
            k = j
            while k >= 0:
                chain.append(compose_trs(anim.translations[f, k], anim.rotations[f, k]))
                k = skel.parents[k]
            expected = np.eye(4)
            for m in reversed(chain):
                expected = expected @ m
            assert np.allclose(world[f, j], expected)
