"""Bind matrices for writers: joints no mesh vertex uses, bound where their rest pose puts them.

A joint that no vertex uses (a non-joint node between joints that the glTF reader promotes, an end
site) may carry a bind in another space than the used joints' binds: the reader takes such a node's
world transform, which includes an Armature above the root, while a skin's binds are relative to the
mesh. Skinning never reads that matrix (glTF's spec, UsdSkel's BakeSkinning), but Blender's glTF and
USD importers build every bone's rest from the binds, and an unused bone bound in the other space
deforms the bones below it wrongly (0.035..0.13 m from a .glb, 0.88 m from a .usd on a 1 m chain).
"""
from __future__ import annotations

import numpy as np

from ..model import Skeleton, Skin
from ..model.skeleton import local_to_world
from ..transforms import invert_affine


def root_of_joints(parents: np.ndarray) -> np.ndarray:
    """The root joint (J,) each joint hangs from (parents first)."""
    root = np.arange(len(parents))
    for j, p in enumerate(parents):
        if p >= 0:
            root[j] = root[p]
    return root


def binds_with_unused_at_rest(skeleton: Skeleton, skins: list[Skin | None],
                              rest_local: np.ndarray | None = None) -> np.ndarray:
    """The skeleton's bind matrices (J, 4, 4), world space of the skin, with unused joints re-bound.

    An unused joint is bound at its rest relative to the nearest used ancestor (else the first used
    joint of its hierarchy): ``bind(j) = bind(u) @ inv(rest_world(u)) @ rest_world(j)``. Used joints
    keep their binds; a hierarchy without used joints keeps its binds. Vertex results cannot change.

    Parameters
    ----------
    skeleton : Skeleton
    skins : list of Skin or None
        Every mesh's skin; a joint is used when some vertex has a weight > 0 on it.
    rest_local : ndarray (J, 4, 4), optional
        The local rest matrices the writer stores (default ``skeleton.rest_local``).
    """
    bind = np.array(skeleton.bind_world, dtype=np.float64)
    used = np.zeros(skeleton.joint_count, dtype=bool)
    for skin in skins:
        if skin is not None:
            used[skin.joint_indices[skin.weights > 0]] = True
    if used.all() or not used.any():
        return bind
    rest = skeleton.rest_local if rest_local is None else rest_local
    rest_world = local_to_world(skeleton.parents, rest)
    figure_of = root_of_joints(skeleton.parents)
    anchor = np.full(skeleton.joint_count, -1, dtype=np.int64)  # nearest used ancestor-or-self
    for j, p in enumerate(skeleton.parents):  # parents first
        anchor[j] = j if used[j] else (anchor[p] if p >= 0 else -1)
    for j in np.nonzero(~used)[0].tolist():
        u = int(anchor[j])
        if u < 0:
            in_figure = np.nonzero(used & (figure_of == figure_of[j]))[0]
            if in_figure.size == 0:
                continue
            u = int(in_figure[0])
        bind[j] = skeleton.bind_world[u] @ invert_affine(rest_world[u]) @ rest_world[j]
    return bind


def common_bind_stretch(bind_world: np.ndarray, *, tolerance: float = 1e-5) -> np.ndarray | None:
    """The stretch ``S`` (4, 4) that every bind matrix shares, ``bind(j) = S @ B(j)`` with ``B(j)`` rigid.

    A glTF whose positions are quantized (``KHR_mesh_quantization``, as ``gltfpack`` and
    ``gltf-transform quantize`` write them) carries the dequantization scale in its inverse
    bind matrices, so every joint's bind is scaled by the same matrix. Skinning does not mind,
    but Blender's USD importer builds bones from ``bindTransforms`` and drops their scale.
    ``S`` is the left polar factor ``sqrt(L L^T)`` of the binds' linear parts ``L``, with no
    translation. Returns ``None`` when the binds are rigid already (``S`` within ``tolerance``
    of the identity), when their stretches differ, or when a bind mirrors (negative determinant).

    Parameters
    ----------
    bind_world : array_like, shape (J, 4, 4)
        The skeleton's bind matrices (column vectors).
    """
    linear = np.asarray(bind_world, dtype=np.float64)[:, :3, :3]
    if linear.shape[0] == 0 or np.any(np.linalg.det(linear) <= 0):
        return None
    squared = linear @ np.swapaxes(linear, 1, 2)                       # L L^T = S^2, per joint
    size = max(float(np.abs(squared[0]).max()), 1e-300)
    if np.abs(squared - squared[0]).max() > tolerance * size:
        return None
    values, vectors = np.linalg.eigh(squared[0])
    if values.min() <= 0:
        return None
    stretch = np.eye(4)
    stretch[:3, :3] = (vectors * np.sqrt(values)) @ vectors.T
    if np.abs(stretch[:3, :3] - np.eye(3)).max() <= tolerance * max(1.0, float(np.sqrt(values.max()))):
        return None
    return stretch


def rigid_binds(bind_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bind matrices without the stretch they share, and the matrix each skin's geomBind is to be multiplied by.

    ``(binds, to_geom)``: ``binds(j) = inv(S) @ bind(j)`` and ``to_geom = inv(S)`` for
    :func:`common_bind_stretch`'s ``S`` (both unchanged, ``to_geom`` the identity, when
    there is none). Since ``inv(bind(j)) @ G = inv(binds(j)) @ (to_geom @ G)``, a skin whose
    geomBind ``G`` becomes ``to_geom @ G`` deforms exactly as before.
    """
    bind = np.asarray(bind_world, dtype=np.float64)
    stretch = common_bind_stretch(bind)
    if stretch is None:
        return bind, np.eye(4)
    to_geom = invert_affine(stretch)
    return to_geom @ bind, to_geom
