"""Small random rigs built in code, for tests (import as ``from rigs import ...``)."""
from __future__ import annotations

import numpy as np

from toolkit.model import Skeleton, Skin
from toolkit.transforms import compose_trs


def random_quats(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def random_skeleton(rng: np.random.Generator, joints: int, *, bind_at_rest: bool = False) -> Skeleton:
    """A random parents-first hierarchy with random rest (and, unless told, bind) transforms."""
    parents = np.array([-1] + [int(rng.integers(0, i)) for i in range(1, joints)])
    rest = compose_trs(rng.uniform(-0.5, 0.5, (joints, 3)), random_quats(rng, (joints,)))
    skeleton = Skeleton(names=[f"j{i}" for i in range(joints)], parents=parents, rest_local=rest)
    if bind_at_rest:
        return skeleton
    bind_local = compose_trs(rng.uniform(-0.5, 0.5, (joints, 3)), random_quats(rng, (joints,)))
    bind = Skeleton(names=skeleton.names, parents=parents, rest_local=bind_local).rest_world()
    return Skeleton(names=skeleton.names, parents=parents, rest_local=rest, bind_world=bind)


def random_skin(rng: np.random.Generator, vertices: int, joints: int, influences: int) -> Skin:
    """Random distinct joints per vertex, weights summing to 1."""
    idx = np.argsort(rng.random((vertices, joints)), axis=1)[:, :influences]
    w = rng.random((vertices, influences)) + 1e-3
    return Skin(joint_indices=idx, weights=w / w.sum(axis=1, keepdims=True))


def add_prop_under_joint(asset, joint: str, path, *, offset=(0.1, 0.0, 0.0)) -> np.ndarray:
    """Write ``asset`` as a .glb with an unskinned triangle mesh "ring" as a child node of ``joint``.

    Returns the triangle's points, shape (3, 3), in the joint's space (the node's ``offset`` applied).
    """
    import pygltflib

    from toolkit.io import gltf

    doc, blob = gltf.to_document(asset)
    node = next(i for i, n in enumerate(doc.nodes) if n.name == joint)
    triangle = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]], np.float32)
    start = len(blob)
    blob = blob + triangle.tobytes() + np.array([0, 1, 2], np.uint16).tobytes() + b"\0\0"
    doc.buffers[0].byteLength = len(blob)
    doc.bufferViews += [pygltflib.BufferView(buffer=0, byteOffset=start, byteLength=36),
                        pygltflib.BufferView(buffer=0, byteOffset=start + 36, byteLength=6)]
    doc.accessors += [pygltflib.Accessor(bufferView=len(doc.bufferViews) - 2, componentType=pygltflib.FLOAT,
                                         count=3, type="VEC3", min=[0.0, 0.0, 0.0], max=[0.05, 0.05, 0.0]),
                      pygltflib.Accessor(bufferView=len(doc.bufferViews) - 1,
                                         componentType=pygltflib.UNSIGNED_SHORT, count=3, type="SCALAR")]
    doc.meshes.append(pygltflib.Mesh(name="ring", primitives=[pygltflib.Primitive(
        attributes=pygltflib.Attributes(POSITION=len(doc.accessors) - 2), indices=len(doc.accessors) - 1)]))
    doc.nodes.append(pygltflib.Node(name="ring", mesh=len(doc.meshes) - 1, translation=list(offset)))
    doc.nodes[node].children = [*(doc.nodes[node].children or []), len(doc.nodes) - 1]
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    return triangle + np.asarray(offset)


def two_figure_glb(asset, path, *, offset: float = 1.0) -> None:
    """A .glb of two copies of ``asset`` side by side: two skins over two separate node hierarchies."""
    import copy

    from toolkit.io import gltf

    doc, blob = gltf.to_document(asset)
    count = len(doc.nodes)
    copies = copy.deepcopy(doc.nodes)
    for node in copies:
        node.children = [c + count for c in (node.children or [])]
        if node.skin is not None:
            node.skin = 1
        node.name = (node.name or "") + "_b"
    doc.nodes += copies
    roots = list(doc.scenes[0].nodes)
    doc.scenes[0].nodes = roots + [r + count for r in roots]
    second = copy.deepcopy(doc.skins[0])
    second.joints = [j + count for j in second.joints]
    second.skeleton = second.skeleton + count
    doc.skins.append(second)
    moved = doc.nodes[roots[0] + count]
    moved.translation = [offset, *(moved.translation or [0.0, 0.0, 0.0])[1:]]
    for animation in doc.animations:  # the second figure does the same motion
        for channel in list(animation.channels):
            twin = copy.deepcopy(channel)
            twin.target.node += count
            if twin.target.node != roots[0] + count:
                animation.channels.append(twin)
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))


def two_figure_asset(asset, *, offset: float = 1.0):
    """``asset`` twice, the copy ``offset`` meters along +X: one skeleton with two root hierarchies."""
    import numpy as np

    from toolkit.model import Animation, Asset, Mesh, Skeleton, Skin

    skel = asset.skeleton
    count = skel.joint_count
    shift = np.eye(4)
    shift[0, 3] = offset
    rest = skel.rest_local.copy()
    moved_rest = rest.copy()
    roots = skel.parents < 0
    moved_rest[roots] = shift @ rest[roots]
    parents = np.concatenate([skel.parents, np.where(skel.parents >= 0, skel.parents + count, -1)])
    both = Skeleton(names=list(skel.names) + [n + "_b" for n in skel.names], parents=parents,
                    rest_local=np.concatenate([rest, moved_rest]),
                    bind_world=np.concatenate([skel.bind_world, shift @ skel.bind_world]))
    meshes, skins = list(asset.meshes), list(asset.skins)
    for mesh, skin in zip(asset.meshes, asset.skins):
        meshes.append(Mesh(name=mesh.name + "_b", points=mesh.points + [offset, 0, 0], faces=mesh.faces,
                           normals=mesh.normals, uvs=mesh.uvs))
        skins.append(None if skin is None else Skin(joint_indices=skin.joint_indices + count, weights=skin.weights))
    clips = []
    for clip in asset.animations:
        translations = clip.translations.copy()
        translations[:, roots] += [offset, 0, 0]
        clips.append(Animation(name=clip.name, fps=clip.fps, times=clip.times,
                               rotations=np.concatenate([clip.rotations, clip.rotations], axis=1),
                               translations=np.concatenate([clip.translations, translations], axis=1),
                               scales=np.concatenate([clip.scales, clip.scales], axis=1)))
    return Asset(skeleton=both, meshes=tuple(meshes), skins=tuple(skins), animations=tuple(clips),
                 metadata={"name": "two"})
