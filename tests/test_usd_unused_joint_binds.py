"""The USD writer binds joints no vertex uses where their rest pose puts them relative to the used ones.

Blender's USD importer builds every bone's rest from ``bindTransforms``; the glTF reader's world bind of
a non-joint node between joints (under a scaled, rotated Armature) made Blender deform the joints below
it 0.88 m off, though BakeSkinning and the validators never read an unused joint's bind (tests/interop).
"""
from __future__ import annotations

import numpy as np
import pytest

from armature_rig import write_armature_rig
from toolkit import io
from toolkit.io.usd import time_codes
from toolkit.ops.lbs import skin_asset
from usd_reference import baked_points, validation_errors


def _binds_and_rest(path):
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(path))
    (skel,) = [UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    as_numpy = lambda attr: np.array([np.array(m).T for m in attr.Get()])  # row-vector Gf -> ours
    return as_numpy(skel.GetBindTransformsAttr()), as_numpy(skel.GetRestTransformsAttr())


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
def test_a_node_between_joints_is_bound_at_its_rest_below_its_parent_in_usd(tmp_path, ext):
    asset = io.read(write_armature_rig(tmp_path / "rig.glb"))
    skeleton = asset.skeleton
    mid = skeleton.index("mid")
    assert not np.allclose(skeleton.bind_world[mid],  # the reader's bind of mid is in another space
                           skeleton.bind_world[skeleton.parents[mid]] @ skeleton.rest_local[mid], atol=1e-3)
    out = tmp_path / ("out" + ext)
    io.write(asset, out)
    bind, rest = _binds_and_rest(out)
    # bind pose == rest pose in this rig: every joint's bind is its parent's times its local rest
    for j in range(1, skeleton.joint_count):
        np.testing.assert_allclose(bind[j], bind[skeleton.parents[j]] @ rest[j], atol=1e-6,
                                   err_msg=skeleton.names[j])
    used = [j for j in range(skeleton.joint_count) if j != mid]
    np.testing.assert_allclose(bind[used], skeleton.bind_world[used], atol=1e-9)  # used ones kept
    # still validator-clean, and OpenUSD skins it like our LBS of the source
    assert validation_errors(out) == []
    clip = asset.animations[0]
    baked = baked_points(out, time_codes(clip.times, clip.fps).tolist())["body"]
    np.testing.assert_allclose(baked, skin_asset(asset)[0], atol=1e-5)
