"""Blend shapes: applied before skinning, through inbetweens, driven by name."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rigs import random_skeleton, random_skin
from toolkit.errors import ValidationError
from toolkit.model import Animation, BlendShape, Inbetween, Mesh
from toolkit.ops.blendshapes import add_skinned_offsets, morphed_points, shape_offsets
from toolkit.ops.fk import forward_kinematics
from toolkit.ops.lbs import skin_points, skinning_matrices


def _mesh(rng, vertices=30, shapes=()):
    return Mesh(name="m", points=rng.normal(size=(vertices, 3)), faces=np.zeros((0, 3), int), blend_shapes=shapes)


def test_sparse_and_dense_shapes_sum_by_weight(rng):
    dense = BlendShape("a", offsets=rng.normal(size=(30, 3)))
    sparse = BlendShape("b", offsets=rng.normal(size=(4, 3)), indices=[1, 5, 7, 29])
    mesh = _mesh(rng, shapes=(dense, sparse))
    got = morphed_points(mesh, np.array([[0.5, 2.0]]))[0]
    want = mesh.points + 0.5 * dense.offsets
    want[[1, 5, 7, 29]] += 2.0 * sparse.offsets
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_inbetweens_interpolate_piecewise_and_extrapolate():
    full = np.array([[1.0, 0, 0]])
    mid = np.array([[0.0, 1, 0]])
    shape = BlendShape("s", offsets=full, indices=[0], inbetweens=(Inbetween(0.5, mid),))
    got = shape.offsets_at(np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.5, -0.5]))[:, 0]
    np.testing.assert_allclose(got, [[0, 0, 0], [0, 0.5, 0], [0, 1, 0], [0.5, 0.5, 0], [1, 0, 0],
                                     [2, -1, 0], [0, -1, 0]], atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_shapes_then_skinning_equals_skinning_the_morphed_points(seed):
    rng = np.random.default_rng(seed)
    skel = random_skeleton(rng, 6)
    skin = random_skin(rng, 30, 6, 3)
    shapes = (BlendShape("a", offsets=rng.normal(size=(30, 3)) * 0.1),
              BlendShape("b", offsets=rng.normal(size=(5, 3)) * 0.1, indices=rng.choice(30, 5, replace=False),
                         inbetweens=(Inbetween(0.3, rng.normal(size=(5, 3)) * 0.1),)))
    mesh = _mesh(rng, shapes=shapes)
    frames = 4
    quats = rng.normal(size=(frames, 6, 4))
    from toolkit.transforms import decompose_trs

    t, _, _ = decompose_trs(skel.rest_local)
    clip = Animation(name="c", fps=25, times=np.arange(frames) / 25, rotations=quats,
                     translations=np.broadcast_to(t, (frames, 6, 3)))
    skinning = skinning_matrices(skel, forward_kinematics(skel, clip))
    weights = rng.uniform(-0.5, 1.5, size=(frames, 2))
    posed = add_skinned_offsets(skin_points(mesh.points, skin, skinning).copy(), mesh, skin, skinning, weights)
    morphed = morphed_points(mesh, weights)
    for f in range(frames):
        np.testing.assert_allclose(posed[f], skin_points(morphed[f], skin, skinning[f]), atol=1e-10)


def test_shapes_are_validated():
    with pytest.raises(ValidationError, match="offsets"):
        BlendShape("x", offsets=np.zeros((3, 2)))
    with pytest.raises(ValidationError, match="indexes vertex 9"):
        Mesh(name="m", points=np.zeros((3, 3)), faces=np.zeros((0, 3), int),
             blend_shapes=(BlendShape("x", offsets=np.zeros((1, 3)), indices=[9]),))
    with pytest.raises(ValidationError, match="two blend shapes"):
        Mesh(name="m", points=np.zeros((1, 3)), faces=np.zeros((0, 3), int),
             blend_shapes=(BlendShape("x", offsets=np.zeros((1, 3))), BlendShape("x", offsets=np.zeros((1, 3)))))
    with pytest.raises(ValidationError, match="blend_shape_weights"):
        Animation(name="c", fps=25, times=[0.0], rotations=[[[0, 0, 0, 1]]], translations=[[[0, 0, 0]]],
                  blend_shape_names=("x",), blend_shape_weights=np.zeros((2, 1)))


def test_shape_offsets_of_a_mesh_without_shapes_are_empty(rng):
    touched, offsets = shape_offsets(_mesh(rng), np.zeros((3, 0)))
    assert touched.size == 0 and offsets.shape == (3, 0, 3)


def shaped_figure(figure, rng=None):
    """The test figure with two blend shapes on its first mesh and a clip driving one of them."""
    from dataclasses import replace

    rng = rng or np.random.default_rng(7)
    mesh = figure.meshes[0]
    v = mesh.vertex_count
    head = np.argsort(mesh.points[:, 1])[-200:]          # the top of the figure
    bulge = BlendShape("bulge", offsets=np.tile([0.0, 0.0, 0.03], (head.size, 1)), indices=np.sort(head),
                       default_weight=0.25)
    lean = BlendShape("lean", offsets=np.outer(mesh.points[:, 1] - mesh.points[:, 1].min(), [0.02, 0.0, 0.0]))
    assert lean.count == v
    mesh = replace(mesh, blend_shapes=(bulge, lean))
    clip = figure.animations[0]
    frames = clip.frame_count
    clip = replace(clip, blend_shape_names=("lean",),
                   blend_shape_weights=np.linspace(0.0, 1.0, frames)[:, None])
    return replace(figure, meshes=(mesh,) + figure.meshes[1:], animations=(clip,))


def test_gltf_morph_targets_round_trip_and_validate(figure, tmp_path):
    from gltf_validator import assert_valid
    from toolkit import io
    from toolkit.ops.lbs import skin_asset

    asset = shaped_figure(figure)
    path = tmp_path / "shapes.glb"
    io.write(asset, path)
    assert_valid(path)
    back = io.read(path)
    shapes = back.meshes[0].blend_shapes
    assert [s.name for s in shapes] == ["bulge", "lean"]
    assert [s.default_weight for s in shapes] == [0.25, 0.0]
    clip = back.animations[0]
    # glTF animates all of a mesh's weights at once: the undriven shape holds its default
    assert clip.blend_shape_names == ("bulge", "lean")
    np.testing.assert_allclose(clip.blend_shape_weights[:, 0], 0.25, atol=1e-7)
    np.testing.assert_allclose(clip.blend_shape_weights[:, 1], asset.animations[0].blend_shape_weights[:, 0],
                               atol=1e-6)
    ours, theirs = skin_asset(asset, 0)[0], skin_asset(back, 0)[0]
    np.testing.assert_allclose(theirs, ours, atol=1e-5)
    moved = skin_asset(asset.__class__(**{**asset.__dict__, "meshes": (figure.meshes[0],) + asset.meshes[1:]}), 0)[0]
    assert np.abs(moved - ours).max() > 0.015  # the shapes really move the figure


def test_usd_blend_shapes_deform_as_usdskel_bakes_them(figure, tmp_path):
    """Our USD, baked by UsdSkel.BakeSkinning (which applies blend shapes), equals our LBS of the same asset."""
    from usd_reference import baked_points, validation_errors
    from toolkit import io
    from toolkit.io.usd import time_codes
    from toolkit.ops.lbs import skin_asset

    asset = shaped_figure(figure)
    mesh = asset.meshes[0]
    between = BlendShape("lean", offsets=mesh.blend_shapes[1].offsets,
                         inbetweens=(Inbetween(0.5, mesh.blend_shapes[1].offsets * 0.2),))
    from dataclasses import replace

    asset = replace(asset, meshes=(replace(mesh, blend_shapes=(mesh.blend_shapes[0], between)),) + asset.meshes[1:])
    path = tmp_path / "shapes.usda"
    io.write(asset, path)
    assert validation_errors(path) == []
    clip = asset.animations[0]
    codes = [float(c) for c in time_codes(clip.times, clip.fps)]
    baked = baked_points(path, codes)
    ours = skin_asset(asset, 0)[0]
    theirs = next(iter(baked.values()))
    np.testing.assert_allclose(theirs, ours, atol=1e-5)
    back = io.read(path)
    shapes = back.meshes[0].blend_shapes
    assert [s.name for s in shapes] == ["bulge", "lean"] and len(shapes[1].inbetweens) == 1
    assert shapes[0].default_weight == 0.25
    np.testing.assert_allclose(skin_asset(back, 0)[0], ours, atol=1e-5)
    # USD -> glTF -> USD keeps the shapes and their weights (without inbetweens, which glTF splits)
    glb, again = tmp_path / "shapes.glb", tmp_path / "again.usdc"
    io.write(replace(back, meshes=(replace(back.meshes[0], blend_shapes=(shapes[0], replace(shapes[1], inbetweens=()))),)
                     + back.meshes[1:]), glb)
    io.write(io.read(glb), again)
    final = io.read(again)
    assert [s.name for s in final.meshes[0].blend_shapes] == ["bulge", "lean"]
    np.testing.assert_allclose(final.animations[0].blend_shape_weights[:, 1], clip.blend_shape_weights[:, 0],
                               atol=1e-6)


def test_the_inspector_poses_blend_shapes_like_lbs(figure):
    from toolkit.inspector import Inspector
    from toolkit.ops.lbs import skin_asset

    asset = shaped_figure(figure)
    clip = asset.animations[0]
    frame = clip.frame_count - 1
    np.testing.assert_allclose(Inspector(asset).points(float(clip.times[frame])), skin_asset(asset, 0)[0][frame],
                               atol=1e-9)


def test_re_posing_the_rest_pose_carries_blend_shapes(figure):
    """--rest t-pose turns each offset with its vertex: rigidly carried offsets keep their length and turn."""
    from toolkit.ops.repose import repose_to_t_pose

    asset = shaped_figure(figure)
    reposed, _ = repose_to_t_pose(asset)
    before, after = asset.meshes[0].blend_shapes[1], reposed.meshes[0].blend_shapes[1]
    assert after.count == before.count
    skin = asset.skins[0]
    rigid = skin.weights.max(axis=1) > 1 - 1e-9
    np.testing.assert_allclose(np.linalg.norm(after.offsets[rigid], axis=1),
                               np.linalg.norm(before.offsets[rigid], axis=1), atol=1e-9)
    moved = np.linalg.norm(reposed.meshes[0].points - asset.meshes[0].points, axis=1) > 1e-3
    if np.any(moved & rigid):
        assert np.abs(after.offsets[moved & rigid] - before.offsets[moved & rigid]).max() > 1e-6


def test_dual_quaternions_equal_lbs_for_rigid_vertices_and_keep_a_twisted_tube_round():
    from toolkit.model import Skeleton, Skin
    from toolkit.ops.skinning import dual_quaternion_skin_points
    from toolkit.transforms import compose_trs

    # a tube along +X over two joints; the second twists 170 degrees about X
    x = np.linspace(0, 2, 21)
    angle = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    pts = np.array([[xi, 0.1 * np.cos(a), 0.1 * np.sin(a)] for xi in x for a in angle])
    w1 = np.clip(pts[:, 0] - 0.5, 0, 1)
    skin = Skin(joint_indices=np.tile([0, 1], (len(pts), 1)), weights=np.stack([1 - w1, w1], 1))
    skel = Skeleton(names=["a", "b"], parents=[-1, 0], rest_local=np.stack([np.eye(4), compose_trs(
        np.array([1.0, 0, 0]), np.array([0, 0, 0, 1.0]), np.ones(3))]))
    half = np.radians(170) / 2
    twist = compose_trs(np.zeros(3), np.array([np.sin(half), 0, 0, np.cos(half)]), np.ones(3))
    bind = skel.bind_world
    world = np.stack([bind[0], bind[1] @ twist])
    skinning = world @ np.linalg.inv(bind)
    dq = dual_quaternion_skin_points(pts, skin, skinning)
    lbs = skin_points(pts, skin, skinning)
    rigid = (w1 == 0) | (w1 == 1)
    np.testing.assert_allclose(dq[rigid], lbs[rigid], atol=1e-12)
    radius_dq = np.linalg.norm(dq[:, 1:], axis=1)
    radius_lbs = np.linalg.norm(lbs[:, 1:], axis=1)
    np.testing.assert_allclose(radius_dq, 0.1, atol=1e-9)     # dual quaternions keep the tube round
    assert radius_lbs.min() < 0.02                            # linear blending collapses it (candy wrapper)


def test_split_inbetweens_gives_the_same_offsets_at_any_weight(rng):
    """glTF has no inbetweens: split_inbetweens makes each a shape of its own and maps the weights so the
    summed offsets (and normal offsets) equal offsets_at, knots below 0 and above 1 included."""
    from toolkit.ops.blendshapes import split_inbetweens

    full = rng.normal(size=(3, 3))
    between = BlendShape("b", offsets=full, indices=[0, 4, 7], normal_offsets=rng.normal(size=(3, 3)),
                         inbetweens=(Inbetween(-0.5, rng.normal(size=(3, 3)), rng.normal(size=(3, 3))),
                                     Inbetween(0.3, rng.normal(size=(3, 3))),
                                     Inbetween(1.75, rng.normal(size=(3, 3)), rng.normal(size=(3, 3)))),
                         default_weight=0.6)
    plain = BlendShape("p", offsets=rng.normal(size=(30, 3)), default_weight=-0.2)
    mesh = _mesh(rng, shapes=(plain, between))
    split, to_split = split_inbetweens(mesh)
    assert [s.name for s in split.blend_shapes] == ["p", "b@-0.5", "b@0.3", "b@1.75", "b"]
    assert not any(s.inbetweens for s in split.blend_shapes)
    weights = np.column_stack([rng.uniform(-2, 2, 40), np.r_[rng.uniform(-3, 4, 36), -0.5, 0.0, 0.3, 1.0]])
    for normals in (False, True):
        touched, ours = shape_offsets(mesh, weights, normals=normals)
        touched_split, theirs = shape_offsets(split, to_split(weights), normals=normals)
        np.testing.assert_array_equal(touched, touched_split)
        np.testing.assert_allclose(theirs, ours, atol=1e-12)
    defaults = np.array([[s.default_weight for s in split.blend_shapes]])
    np.testing.assert_allclose(shape_offsets(split, defaults)[1], shape_offsets(mesh, [[-0.2, 0.6]])[1], atol=1e-12)
    assert split_inbetweens(plain_mesh := _mesh(rng, shapes=(plain,)))[0] is plain_mesh
