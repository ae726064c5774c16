"""The glTF writer binds joints no vertex uses where their rest pose puts them relative to the used ones.

Blender's importer builds every bone's rest from the joint's inverse bind matrix; an unused joint bound
in another space (the reader's world transform of a non-joint node between joints, under a scaled and
rotated Armature) made it mis-convert a child joint's scale animation (tests/interop checks Blender).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pygltflib

from armature_rig import write_armature_rig
from gltf_validator import assert_valid
from toolkit import io
from toolkit.io import gltf
from toolkit.ops.lbs import skin_asset
from toolkit.transforms import compose_trs, invert_affine


def _written_binds(asset) -> tuple[pygltflib.GLTF2, np.ndarray]:
    """The document and the bind matrices (inverses of its inverseBindMatrices) of its one skin."""
    doc, blob = gltf.to_document(asset)
    (skin,) = doc.skins
    accessor = doc.accessors[skin.inverseBindMatrices]
    start = (doc.bufferViews[accessor.bufferView].byteOffset or 0) + (accessor.byteOffset or 0)
    ibm = np.frombuffer(blob, np.float32, accessor.count * 16, start).reshape(-1, 4, 4).swapaxes(1, 2)
    assert skin.joints == list(range(asset.skeleton.joint_count))
    return doc, np.linalg.inv(ibm.astype(np.float64))


def _node_local(node: pygltflib.Node) -> np.ndarray:
    return compose_trs(np.array(node.translation or [0.0] * 3), np.array(node.rotation or [0.0, 0.0, 0.0, 1.0]),
                       np.array(node.scale or [1.0] * 3))


def test_a_node_between_joints_is_bound_at_its_rest_below_its_parent(tmp_path):
    source = write_armature_rig(tmp_path / "rig.glb")
    asset = io.read(source)
    mid = asset.skeleton.index("mid")
    doc, bind = _written_binds(asset)
    parents = asset.skeleton.parents
    # bind pose == rest pose in this rig: every joint's bind is its parent's times its node's TRS
    for j in range(1, asset.skeleton.joint_count):
        np.testing.assert_allclose(bind[j], bind[parents[j]] @ _node_local(doc.nodes[j]), atol=1e-5,
                                   err_msg=asset.skeleton.names[j])
    used = [j for j in range(asset.skeleton.joint_count) if j != mid]
    np.testing.assert_allclose(bind[used], asset.skeleton.bind_world[used], atol=1e-6)  # used ones kept
    # and the file stays spec-exact and validator-clean
    out = tmp_path / "out.glb"
    io.write(asset, out)
    assert_valid(out)
    np.testing.assert_allclose(np.concatenate(skin_asset(io.read(out)), axis=1),
                               np.concatenate(skin_asset(asset), axis=1), atol=1e-5)


def test_an_unused_root_is_bound_from_the_first_used_joint_of_its_hierarchy(tmp_path):
    asset = io.read(write_armature_rig(tmp_path / "rig.glb"))
    skeleton, skin = asset.skeleton, asset.skins[0]
    root, j1 = skeleton.index("root"), skeleton.index("j1")
    # move the root's weight onto j1 and bind the root in another space (its world), as a reader may
    indices = np.where(skin.joint_indices == root, j1, skin.joint_indices)
    rest_world = skeleton.rest_world()
    bind = np.array(skeleton.bind_world)
    bind[root] = rest_world[root]
    asset = replace(asset, skeleton=replace(skeleton, bind_world=bind),
                    skins=(replace(skin, joint_indices=indices),))
    assert not np.allclose(bind[root], bind[j1] @ invert_affine(rest_world[j1]) @ rest_world[root], atol=1e-3)
    _, written = _written_binds(asset)
    np.testing.assert_allclose(written[root], bind[j1] @ invert_affine(rest_world[j1]) @ rest_world[root],
                               atol=1e-5)
    np.testing.assert_allclose(written[j1], bind[j1], atol=1e-6)

