"""Comparisons of two assets, for round-trip tests."""
from __future__ import annotations

import numpy as np

from toolkit.model import Asset


def dense_weights(asset: Asset, mesh: int) -> np.ndarray:
    return asset.skins[mesh].dense(asset.skeleton.joint_count)


def assert_same_asset(a: Asset, b: Asset, *, atol: float = 1e-6, groups: bool = True) -> None:
    """Joint names and order, weights, bind/rest transforms, animation, points, normals, UVs."""
    assert a.skeleton.names == b.skeleton.names
    assert np.array_equal(a.skeleton.parents, b.skeleton.parents)
    assert np.allclose(a.skeleton.rest_local, b.skeleton.rest_local, atol=atol)
    assert np.allclose(a.skeleton.bind_world, b.skeleton.bind_world, atol=atol)
    assert len(a.meshes) == len(b.meshes)
    for i, (ma, mb) in enumerate(zip(a.meshes, b.meshes)):
        assert ma.vertex_count == mb.vertex_count
        assert np.allclose(ma.points, mb.points, atol=atol)
        assert np.array_equal(np.sort(ma.faces, axis=None), np.sort(mb.faces, axis=None))
        if ma.normals is not None:
            assert np.allclose(ma.normals, mb.normals, atol=atol)
        if ma.uvs is not None:
            assert np.allclose(ma.uvs, mb.uvs, atol=atol)
        if groups and ma.face_groups is not None:
            # Face order may change; compare the group of each face by its vertex set.
            key_a = {tuple(sorted(f)): ma.group_names[g] for f, g in zip(ma.faces.tolist(), ma.face_groups)}
            key_b = {tuple(sorted(f)): mb.group_names[g] for f, g in zip(mb.faces.tolist(), mb.face_groups)}
            assert key_a == key_b
        assert np.allclose(dense_weights(a, i), dense_weights(b, i), atol=atol)
    assert len(a.animations) == len(b.animations)
    for ca, cb in zip(a.animations, b.animations):
        assert ca.name == cb.name and ca.fps == cb.fps
        assert np.allclose(ca.times, cb.times, atol=atol)
        assert np.allclose(ca.translations, cb.translations, atol=atol)
        dots = np.abs(np.sum(ca.rotations * cb.rotations, axis=-1))
        assert np.allclose(dots, 1.0, atol=atol)
        assert np.allclose(ca.scales, cb.scales, atol=1e-3)  # half3 in USD
