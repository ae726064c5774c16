"""A small glTF rig built in code with pygltflib (import as ``from armature_rig import ...``).

A column of 4 rings (16 points, 1 m apart along +Y) skinned to a chain root -> j1 -> mid -> j2 below a
rotated (-90 degrees about X), scaled (0.5) and translated "Armature" node; "mid" is a plain node between
two joints (not in the skin), and the clip rotates j1, moves root and scales j2. This is the combination
that Blender's importer converted wrongly from our .glb before the writer bound unused joints at rest.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from toolkit.transforms import compose_trs


def _quat(axis, degrees: float) -> list[float]:
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    h = np.radians(degrees) / 2
    return [*(a * np.sin(h)).tolist(), float(np.cos(h))]


def _local(node) -> np.ndarray:
    return compose_trs(np.array(node.translation or [0.0, 0.0, 0.0]),
                       np.array(node.rotation or [0.0, 0.0, 0.0, 1.0]),
                       np.array(node.scale or [1.0, 1.0, 1.0]))


def write_armature_rig(path: Path, *, j2_scale=(1.5, 1.0, 1.0), armature_scale: float = 0.5,
                       quantized: bool = False) -> Path:
    """Write the rig as a .glb at ``path`` (spec-valid, Khronos-clean) and return ``path``.

    ``j2_scale`` is j2's scale at the clip's middle key (1 at the ends); ``armature_scale`` is the
    Armature node's uniform scale. ``quantized`` stores the positions as normalized shorts
    (``KHR_mesh_quantization``) with the dequantization scale (4) in the inverse bind matrices, as
    ``gltf-transform quantize`` and ``gltfpack`` do for skinned meshes (a node's transform does not
    apply to a skinned mesh).
    """
    import pygltflib

    nodes = [pygltflib.Node(name="Armature", translation=[1.0, 0.0, 0.0], rotation=_quat([1, 0, 0], -90),
                            scale=[armature_scale] * 3, children=[1, 5]),
             pygltflib.Node(name="root", translation=[0.0, 0.0, 0.0], children=[2]),
             pygltflib.Node(name="j1", translation=[0.0, 1.0, 0.0], rotation=_quat([0, 0, 1], 10), children=[3]),
             pygltflib.Node(name="mid", translation=[0.0, 0.5, 0.0], rotation=_quat([1, 0, 0], 15), children=[4]),
             pygltflib.Node(name="j2", translation=[0.0, 0.5, 0.0]),
             pygltflib.Node(name="body", mesh=0, skin=0)]
    parent = {c: i for i, n in enumerate(nodes) for c in n.children or []}

    def world(i: int) -> np.ndarray:
        return _local(nodes[i]) if i not in parent else world(parent[i]) @ _local(nodes[i])

    joints = [1, 2, 4]
    # The mesh node's transform is ignored for skinning: points are in the Armature's space at bind.
    ibm = np.stack([np.linalg.inv(world(j)) @ world(0) for j in joints])
    angles = np.arange(4) * np.pi / 2
    points = np.array([[np.cos(t) * 0.2, y, np.sin(t) * 0.2] for y in (0, 1, 2, 3) for t in angles],
                      dtype=np.float32)
    position = (points, pygltflib.FLOAT)
    if quantized:
        extent = 4.0
        padded = np.zeros((points.shape[0], 4), dtype=np.int16)  # vertex elements align to 4 bytes: stride 8
        padded[:, :3] = np.round(points / extent * 32767)
        position = (padded, pygltflib.SHORT)
        ibm = ibm @ np.diag([extent, extent, extent, 1.0])
    faces = [i for r in range(3) for k in range(4)
             for a, c in [(r * 4 + k, r * 4 + (k + 1) % 4)] for i in (a, c, c + 4, a, c + 4, a + 4)]
    ring_joints = np.zeros((16, 4), dtype=np.uint8)
    weights = np.zeros((16, 4), dtype=np.float32)
    for v in range(16):
        r = v // 4
        ring_joints[v, :2] = [[0, 1], [1, 2], [2, 2], [2, 2]][r]
        weights[v, :2] = [0.6, 0.4] if r < 2 else [1.0, 0.0]
    times = np.array([0.0, 0.5, 1.0], dtype=np.float32)
    arrays = [  # (data, componentType, type, target, minmax)
        (position[0], position[1], "VEC3", pygltflib.ARRAY_BUFFER, True),
        (ring_joints, pygltflib.UNSIGNED_BYTE, "VEC4", pygltflib.ARRAY_BUFFER, False),
        (weights, pygltflib.FLOAT, "VEC4", pygltflib.ARRAY_BUFFER, False),
        (np.array(faces, dtype=np.uint16), pygltflib.UNSIGNED_SHORT, "SCALAR", pygltflib.ELEMENT_ARRAY_BUFFER, False),
        (ibm.transpose(0, 2, 1).astype(np.float32).reshape(-1, 16), pygltflib.FLOAT, "MAT4", None, False),
        (times, pygltflib.FLOAT, "SCALAR", None, True),
        (np.array([_quat([0, 0, 1], 10), _quat([0, 0, 1], 50), _quat([1, 0, 0], 40)], dtype=np.float32),
         pygltflib.FLOAT, "VEC4", None, False),
        (np.array([[0, 0, 0], [0.3, 0, 0], [0.3, 0.2, 0]], dtype=np.float32), pygltflib.FLOAT, "VEC3", None, False),
        (np.array([[1, 1, 1], j2_scale, [1, 1, 1]], dtype=np.float32), pygltflib.FLOAT, "VEC3", None, False),
    ]
    blob = bytearray()
    views, accessors = [], []
    for data, ctype, kind, target, minmax in arrays:
        while len(blob) % 4:
            blob += b"\0"
        data = np.ascontiguousarray(data)
        padded = ctype == pygltflib.SHORT
        views.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=data.nbytes, target=target,
                                          byteStride=8 if padded else None))
        blob += data.tobytes()
        rows = data.reshape(data.shape[0], -1)[:, :3] if padded else data.reshape(data.shape[0], -1)
        accessors.append(pygltflib.Accessor(bufferView=len(views) - 1, componentType=ctype, count=rows.shape[0],
                                            type=kind, normalized=True if ctype == pygltflib.SHORT else None, min=rows.min(0).tolist() if minmax else None,
                                            max=rows.max(0).tolist() if minmax else None))
    sampler = [pygltflib.AnimationSampler(input=5, output=o, interpolation="LINEAR") for o in (6, 7, 8)]
    channels = [pygltflib.AnimationChannel(sampler=k, target=pygltflib.AnimationChannelTarget(node=n, path=p))
                for k, (n, p) in enumerate([(2, "rotation"), (1, "translation"), (4, "scale")])]
    doc = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0", generator="tests/armature_rig.py"), scene=0,
        scenes=[pygltflib.Scene(nodes=[0])], nodes=nodes,
        meshes=[pygltflib.Mesh(name="body", primitives=[pygltflib.Primitive(
            attributes=pygltflib.Attributes(POSITION=0, JOINTS_0=1, WEIGHTS_0=2), indices=3)])],
        skins=[pygltflib.Skin(joints=joints, inverseBindMatrices=4)],
        animations=[pygltflib.Animation(name="take", samplers=sampler, channels=channels)],
        buffers=[pygltflib.Buffer(byteLength=len(blob))], bufferViews=views, accessors=accessors)
    if quantized:
        doc.extensionsUsed = doc.extensionsRequired = ["KHR_mesh_quantization"]
    doc.set_binary_blob(bytes(blob))
    doc.save_binary(str(path))
    return path
