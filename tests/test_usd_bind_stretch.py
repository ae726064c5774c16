"""A stretch every bind matrix shares (a quantized glTF's dequantization scale) goes into geomBindTransform in USD.

``KHR_mesh_quantization`` files (``gltf-transform quantize``, ``gltfpack``) keep a skinned mesh's
dequantization scale in its inverse bind matrices, so every joint's bind is scaled alike. Skinning
does not mind, but Blender's USD importer drops the scale of ``bindTransforms`` when it builds bones:
our .usd of such a rig deformed 0.9 m off in Blender while BakeSkinning was right (tests/interop).
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from armature_rig import write_armature_rig
from toolkit import io
from toolkit.io.usd import time_codes
from toolkit.ops.binds import binds_with_unused_at_rest, common_bind_stretch, rigid_binds
from toolkit.ops.lbs import skin_asset
from toolkit.transforms import invert_affine
from usd_reference import baked_points, validation_errors


def _rigid(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.tile(np.eye(4), (count, 1, 1))
    out[:, :3, :3] = Rotation.random(count, random_state=seed).as_matrix()
    out[:, :3, 3] = rng.normal(size=(count, 3))
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), joints=st.integers(1, 8), uniform=st.booleans())
def test_a_shared_stretch_moves_into_the_geom_bind_and_skinning_is_unchanged(seed, joints, uniform):
    rng = np.random.default_rng(seed)
    stretch = np.eye(4)
    if uniform:
        stretch[:3, :3] *= rng.uniform(0.01, 100)
    else:
        q = Rotation.random(random_state=seed).as_matrix()
        stretch[:3, :3] = q @ np.diag(rng.uniform(0.1, 10, 3)) @ q.T
    bind = stretch @ _rigid(joints, seed)
    geom = _rigid(1, seed + 1)[0] @ np.diag([*rng.uniform(0.5, 2, 3), 1.0])
    binds, to_geom = rigid_binds(bind)
    linear = binds[:, :3, :3]
    np.testing.assert_allclose(linear @ np.swapaxes(linear, 1, 2), np.tile(np.eye(3), (joints, 1, 1)), atol=1e-9)
    np.testing.assert_allclose(invert_affine(binds) @ (to_geom @ geom), invert_affine(bind) @ geom,
                               rtol=1e-9, atol=1e-9 * float(np.abs(invert_affine(bind) @ geom).max()))


def test_rigid_or_unlike_binds_are_left_alone():
    rigid = _rigid(5, 0)
    binds, to_geom = rigid_binds(rigid)
    assert common_bind_stretch(rigid) is None
    np.testing.assert_array_equal(binds, rigid)
    np.testing.assert_array_equal(to_geom, np.eye(4))
    unlike = rigid.copy()
    unlike[1] = np.diag([2.0, 2.0, 2.0, 1.0]) @ unlike[1]          # one joint scaled, the others not
    assert common_bind_stretch(unlike) is None
    mirrored = np.diag([-2.0, 2.0, 2.0, 1.0]) @ rigid               # a shared stretch that mirrors
    assert common_bind_stretch(mirrored) is None


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
def test_a_quantized_gltf_is_written_with_rigid_binds_and_skins_as_before(tmp_path, ext):
    asset = io.read(write_armature_rig(tmp_path / "rig.glb", quantized=True))
    # the reader keeps the IBMs' scale (the unused node "mid" is bound in another space until the writer's re-bind)
    assert common_bind_stretch(binds_with_unused_at_rest(asset.skeleton, list(asset.skins))) is not None
    out = tmp_path / ("out" + ext)
    io.write(asset, out)
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(out))
    (skel,) = [UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    bind = np.array([np.array(m).T for m in skel.GetBindTransformsAttr().Get()])
    linear = bind[:, :3, :3]
    np.testing.assert_allclose(linear @ np.swapaxes(linear, 1, 2), np.tile(np.eye(3), (len(bind), 1, 1)), atol=1e-6)
    geom = np.array(UsdSkel.BindingAPI(stage.GetPrimAtPath("/" + stage.GetDefaultPrim().GetName() + "/body"))
                    .GetGeomBindTransformAttr().Get()).T
    np.testing.assert_allclose(np.diag(geom)[:3], [4.0, 4.0, 4.0], rtol=1e-6)   # the dequantization scale
    assert validation_errors(out) == []
    clip = asset.animations[0]
    ours = skin_asset(asset)[0]
    baked = baked_points(out, time_codes(clip.times, clip.fps).tolist())["body"]
    np.testing.assert_allclose(baked, ours, atol=1e-5)
    np.testing.assert_allclose(skin_asset(io.read(out))[0], ours, atol=1e-5)   # read back: the same deformation
