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
