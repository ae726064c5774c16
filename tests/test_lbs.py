import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rigs import random_quats, random_skeleton, random_skin
from toolkit.model import Animation, Skeleton, Skin
from toolkit.ops.fk import animation_from_euler, forward_kinematics
from toolkit.ops.lbs import skin_points, skinning_matrices
from toolkit.transforms import compose_trs, decompose_trs, transform_points


def arm() -> Skeleton:
    """Shoulder at the origin, elbow 0.3 m along +X, wrist 0.3 m further."""
    local = np.tile(np.eye(4), (3, 1, 1))
    local[1:, 0, 3] = 0.3
    return Skeleton(names=["lShldr", "lForeArm", "lHand"], parents=[-1, 0, 1], rest_local=local)


def test_paper_example_half_half_lands_halfway():
    skel = arm()
    angles = np.zeros((1, 3, 3))
    angles[0, 0, 2] = np.radians(30)   # upper arm raised
    angles[0, 1, 2] = np.radians(60)   # elbow bent
    world = forward_kinematics(skel, animation_from_euler(skel, np.zeros(1), angles, fps=25))[0]
    m = skinning_matrices(skel, world)
    elbow_point = np.array([[0.3, 0.02, 0.0]])
    upper_alone = transform_points(m[0], elbow_point)
    fore_alone = transform_points(m[1], elbow_point)
    skin = Skin(joint_indices=[[0, 1]], weights=[[0.5, 0.5]])
    blended = skin_points(elbow_point, skin, m)
    assert np.allclose(blended, (upper_alone + fore_alone) / 2)
    assert not np.allclose(upper_alone, fore_alone)  # the example is not degenerate


def test_rest_pose_skinning_is_identity(rng):
    skel = random_skeleton(rng, 6, bind_at_rest=True)
    skin = random_skin(rng, 50, 6, 3)
    pts = rng.normal(size=(50, 3))
    out = skin_points(pts, skin, skinning_matrices(skel, forward_kinematics(skel)))
    assert np.allclose(out, pts[None])


@given(seed=st.integers(0, 2**31), joints=st.integers(1, 10), k=st.integers(1, 4))
def test_weights_summing_to_one_under_common_rigid_motion_move_rigidly(seed, joints, k):
    rng = np.random.default_rng(seed)
    k = min(k, joints)
    skel = random_skeleton(rng, joints, bind_at_rest=True)
    skin = random_skin(rng, 30, joints, k)
    pts = rng.normal(size=(30, 3))
    g = compose_trs(rng.normal(size=3), random_quats(rng, ()))
    t, r, s = decompose_trs(skel.rest_local)
    t[0], r[0], _ = decompose_trs(g @ skel.rest_local[0])
    anim = Animation(name="g", fps=25, times=[0.0], rotations=r[None], translations=t[None], scales=s[None])
    out = skin_points(pts, skin, skinning_matrices(skel, forward_kinematics(skel, anim)))[0]
    assert np.allclose(out, transform_points(g, pts), atol=1e-9)


@given(seed=st.integers(0, 2**31), joints=st.integers(1, 10))
def test_one_hot_weights_equal_the_bones_transform(seed, joints):
    rng = np.random.default_rng(seed)
    skel = random_skeleton(rng, joints)
    frames = 3
    anim = Animation(name="r", fps=25, times=np.arange(frames) / 25.0,
                     rotations=random_quats(rng, (frames, joints)),
                     translations=rng.normal(size=(frames, joints, 3)))
    pts = rng.normal(size=(20, 3))
    bone = rng.integers(0, joints, 20)
    skin = Skin(joint_indices=np.stack([bone, np.zeros(20, int)], 1), weights=np.stack([np.ones(20), np.zeros(20)], 1))
    m = skinning_matrices(skel, forward_kinematics(skel, anim))
    out = skin_points(pts, skin, m)
    per_vertex = m[:, bone]
    expected = np.einsum("fvij,vj->fvi", per_vertex[..., :3, :3], pts) + per_vertex[..., :3, 3]
    assert np.allclose(out, expected, atol=1e-12)


def test_geom_bind_is_applied_before_skinning(rng):
    skel = random_skeleton(rng, 3)
    geom = compose_trs([0.1, 0.2, 0.3], random_quats(rng, ()), [2.0, 2.0, 2.0])
    skin = Skin(joint_indices=[[1]], weights=[[1.0]], geom_bind=geom)
    m = skinning_matrices(skel, forward_kinematics(skel))[0]
    p = np.array([[0.5, -0.1, 0.4]])
    assert np.allclose(skin_points(p, skin, m), transform_points(m[1] @ geom, p))


def test_chunked_vertices_equal_single_frames_and_the_reference(rng):
    from toolkit.ops.lbs import skin_points_reference

    skel = random_skeleton(rng, 5)
    skin = random_skin(rng, 40, 5, 3)
    skin = Skin(joint_indices=np.hstack([skin.joint_indices, skin.joint_indices[:, :1]]),  # a repeated joint adds up
                weights=np.hstack([skin.weights * 0.75, skin.weights[:, :1] * 0.25]))
    pts = rng.normal(size=(40, 3))
    m = skinning_matrices(skel, np.stack([forward_kinematics(skel)[0]] * 4) @ compose_trs(
        rng.normal(size=(4, 1, 3)), random_quats(rng, (4, 1))))
    whole = skin_points(pts, skin, m)
    assert np.allclose(skin_points(pts, skin, m, chunk_vertices=7), whole, atol=1e-12)
    assert np.allclose(whole, skin_points_reference(pts, skin, m), atol=1e-12)
    assert np.allclose(whole[2], skin_points(pts, skin, m[2]))
    assert np.allclose(skin_points(pts, skin, m, dtype=np.float32), whole, atol=1e-5)


# --- OpenUSD's own LBS as the reference --------------------------------------------------

def _usd_skinned_points(skel: Skeleton, skin: Skin, points: np.ndarray, pose_local: np.ndarray):
    """Skin through UsdSkel on an in-memory stage: the pose is authored as rest transforms."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    def gf(m):  # column-vector numpy -> row-vector Gf
        return Gf.Matrix4d(*np.asarray(m).T.reshape(-1).tolist())

    stage = Usd.Stage.CreateInMemory()
    root = UsdSkel.Root.Define(stage, "/Root")
    usd_skel = UsdSkel.Skeleton.Define(stage, "/Root/Skel")
    paths = skel.paths()
    assert usd_skel.CreateJointsAttr(Vt.TokenArray(paths))
    assert usd_skel.CreateBindTransformsAttr(Vt.Matrix4dArray([gf(m) for m in skel.bind_world]))
    assert usd_skel.CreateRestTransformsAttr(Vt.Matrix4dArray([gf(m) for m in pose_local]))
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Mesh")
    assert mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points.tolist()]))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    assert binding.CreateSkeletonRel().SetTargets([usd_skel.GetPath()])
    k = skin.influences
    assert binding.CreateJointIndicesPrimvar(False, k).Set(Vt.IntArray(skin.joint_indices.reshape(-1).tolist()))
    assert binding.CreateJointWeightsPrimvar(False, k).Set(Vt.FloatArray(skin.weights.reshape(-1).tolist()))
    assert binding.CreateGeomBindTransformAttr(gf(skin.geom_bind))
    cache = UsdSkel.Cache()
    skel_query = cache.GetSkelQuery(usd_skel)
    assert cache.Populate(root, Usd.TraverseInstanceProxies())
    skinning_query = cache.GetSkinningQuery(mesh.GetPrim())
    xforms = skel_query.ComputeSkinningTransforms(Usd.TimeCode.Default())
    out = Vt.Vec3fArray([Gf.Vec3f(*p) for p in points.tolist()])
    assert skinning_query.ComputeSkinnedPoints(xforms, out, Usd.TimeCode.Default())
    return np.array(out, dtype=np.float64)


@pytest.mark.parametrize("seed", range(8))
def test_lbs_equals_usdskel(seed):
    rng = np.random.default_rng(seed)
    joints = int(rng.integers(2, 12))
    skel = random_skeleton(rng, joints)
    skin = random_skin(rng, 60, joints, int(rng.integers(1, min(joints, 4) + 1)))
    # Float32-representable inputs, as USD stores them.
    skin = Skin(joint_indices=skin.joint_indices, weights=skin.weights.astype(np.float32),
                geom_bind=compose_trs(rng.uniform(-0.2, 0.2, 3), random_quats(rng, ())))
    points = rng.uniform(-1, 1, (60, 3)).astype(np.float32).astype(np.float64)
    pose_local = compose_trs(rng.uniform(-0.5, 0.5, (joints, 3)), random_quats(rng, (joints,)))
    ours = skin_points(points, skin, skinning_matrices(skel, forward_kinematics(
        Skeleton(names=skel.names, parents=skel.parents, rest_local=pose_local))[0]))
    theirs = _usd_skinned_points(skel, skin, points, pose_local)
    assert np.max(np.abs(ours - theirs)) < 1e-6


@given(st.integers(1, 60), st.integers(1, 5), st.integers(1, 17), st.integers(0, 2**32 - 1))
def test_products_over_each_blocks_own_joints_equal_the_reference(vertices, influences, block, seed):
    """Each vertex block multiplies only the joints it names (sorted by body part here, so blocks
    see a few of the skeleton's joints, some none of another's); the result is the dense one's."""
    from toolkit.ops.lbs import skin_point_chunks, skin_points_reference

    rng = np.random.default_rng(seed)
    skel = random_skeleton(rng, 9)
    skin = random_skin(rng, vertices, 9, influences)
    order = np.argsort(skin.joint_indices[:, 0], kind="stable")        # neighbouring vertices share joints
    skin = Skin(joint_indices=skin.joint_indices[order], weights=skin.weights[order])
    pts = rng.normal(size=(vertices, 3))
    m = skinning_matrices(skel, np.stack([forward_kinematics(skel)[0]] * 3) @ compose_trs(
        rng.normal(size=(3, 1, 3)), random_quats(rng, (3, 1))))
    reference = skin_points_reference(pts, skin, m)
    assert np.allclose(skin_points(pts, skin, m, chunk_vertices=block), reference, atol=1e-12)
    chunks = [c.copy() for c in skin_point_chunks(pts, skin, m, dtype=np.float64, chunk_frames=2, chunk_vertices=block)]
    assert np.allclose(np.concatenate(chunks), reference, atol=1e-12)


def test_threads_over_vertex_blocks_give_the_single_threaded_result_to_the_bit(rng):
    """Large products run over the vertex blocks on several threads (each writes its own rows)."""
    from toolkit.ops.lbs import THREADED_WORK, kernel_threads, skin_points_reference

    skel = random_skeleton(rng, 6)
    skin = random_skin(rng, 300, 6, 3)
    pts = rng.normal(size=(300, 3))
    frames = 5
    m = skinning_matrices(skel, np.stack([forward_kinematics(skel)[0]] * frames) @ compose_trs(
        rng.normal(size=(frames, 1, 3)), random_quats(rng, (frames, 1))))
    one = skin_points(pts, skin, m, chunk_vertices=16, threads=1)
    for threads in (2, 3, 8):
        np.testing.assert_array_equal(skin_points(pts, skin, m, chunk_vertices=16, threads=threads), one)
    np.testing.assert_allclose(one, skin_points_reference(pts, skin, m), atol=1e-12)
    assert kernel_threads(1, 10 * THREADED_WORK) == 1            # one block: no thread pool
    assert kernel_threads(50, THREADED_WORK - 1) == 1            # too little work
    assert 1 <= kernel_threads(50, THREADED_WORK) <= 8
