"""glTF 2.0 (``.gltf`` + ``.bin``, ``.glb``) skins and animations, through pygltflib.

Border conversions (see ``docs/conventions.md``): glTF shares our axes,
units and quaternion order; matrices are stored column-major (``M.T.ravel()``
of a toolkit matrix), texture V is flipped (``v' = 1 - v``), weights and
positions go to float32, joint indices to unsigned byte/short.

Writing: one skin over the whole skeleton; the skinned mesh nodes sit at the
scene root with identity transforms (the skin's ``geomBindTransform`` is baked
into the points); every primitive of a mesh shares its vertex accessors and
has its own indices, one primitive per (material, face group) so body-part
groups survive a round trip (``primitive.extras.group``).
"""
from __future__ import annotations

import json
import logging
import struct
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable

import numpy as np

from .. import __version__, safety
from ..ops.mapping import canonicalize_names
from ..errors import ReadError, UsageError
from ..conventions import DUAL_QUATERNION_SKINNING
from ..limits import check_frames, check_limit, limit
from ..model.skeleton import unique_names
from ..model import Animation, Asset, BlendShape, Material, Mesh, Skeleton, Skin
from ..ops.arrays import sorted_unique
from ..ops.binds import binds_with_unused_at_rest, root_of_joints
from ..ops.geometry import unit_normals
from ..ops.weights import compact_influences, float32_unit_rows, weight_sum_problem
from ..transforms import compose_trs, decompose_trs, invert_affine, make_sign_continuous
from . import register_format
from . import _gltf_elements
from ._atomic import write_files_atomically

if TYPE_CHECKING:  # pragma: no cover (the writer needs neither; the reader imports them where it uses them)
    from ..ops.validate import Finding

log = logging.getLogger(__name__)

GLB_MAGIC = b"glTF"
_JSON_CHUNK = 0x4E4F534A
_BIN_CHUNK = 0x004E4942


class _LazyPygltflib:
    """``pygltflib``, imported when the writer first uses it (reading needs only ``json``)."""

    def __getattr__(self, name: str) -> Any:
        import pygltflib as module

        globals()["pygltflib"] = module
        return getattr(module, name)


pygltflib: Any = _LazyPygltflib()

# glTF's enumerations (the values pygltflib names BYTE, ..., TRIANGLES).
_BYTE, _UNSIGNED_BYTE, _SHORT, _UNSIGNED_SHORT, _UNSIGNED_INT, _FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
_TRIANGLES = 4
_TRIANGLE_STRIP = 5
_TRIANGLE_FAN = 6
_COMPONENT = {_BYTE: np.int8, _UNSIGNED_BYTE: np.uint8, _SHORT: np.int16, _UNSIGNED_SHORT: np.uint16,
              _UNSIGNED_INT: np.uint32, _FLOAT: np.float32}
_COMPONENT_OF = {np.dtype(v): k for k, v in _COMPONENT.items()}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: Largest total size of buffers accepted from one file (bytes); ``TOOLKIT_MAX_BUFFER_BYTES`` overrides it.
MAX_BUFFER_BYTES = 2 * 1024 ** 3


def _max_buffer_bytes() -> int:
    import os

    return limit("buffer_bytes") if os.environ.get("TOOLKIT_MAX_BUFFER_BYTES") else MAX_BUFFER_BYTES


@dataclass(frozen=True)
class GltfWriteOptions:
    """Options of :func:`to_files`.

    Attributes
    ----------
    max_influences : int, default: 4
        4 writes ``JOINTS_0``/``WEIGHTS_0``; 5-8 also ``JOINTS_1``/``WEIGHTS_1``.
        Vertices with more influences keep their largest ones, renormalized.
    embed : bool, default: False
        For ``.gltf``: put the buffer in a data URI instead of a ``.bin`` file.
    """

    max_influences: int = 4
    embed: bool = False


class _BufferBuilder:
    """Accumulates binary data, buffer views and accessors."""

    def __init__(self, gltf: pygltflib.GLTF2, lib: Any) -> None:
        self.gltf = gltf
        self.lib = lib  # the element classes: pygltflib's or toolkit.io._gltf_elements
        self.chunks: list[bytes] = []
        self.size = 0

    def view(self, data: bytes, *, target: int | None = None, stride: int | None = None) -> int:
        pad = (-self.size) % 4
        if pad:
            self.chunks.append(b"\x00" * pad)
            self.size += pad
        self.gltf.bufferViews.append(self.lib.BufferView(buffer=0, byteOffset=self.size,
                                                          byteLength=len(data), target=target,
                                                          byteStride=stride))
        self.chunks.append(data)
        self.size += len(data)
        return len(self.gltf.bufferViews) - 1

    def accessor(self, array: np.ndarray, kind: str, *, target: int | None = None,
                 minmax: bool = False, view: int | None = None, offset: int = 0,
                 normalized: bool = False) -> int:
        array = np.ascontiguousarray(array)
        component = {np.dtype(v): k for k, v in _COMPONENT.items()}[array.dtype]
        count = array.shape[0]
        if view is None:
            view = self.view(array.tobytes(), target=target)
        acc = self.lib.Accessor(bufferView=view, byteOffset=offset or None, componentType=component,
                                 count=count, type=kind, normalized=normalized or None)
        if minmax:
            flat = array.reshape(count, -1)
            cast = float if array.dtype.kind == "f" else int
            acc.min = [cast(x) for x in flat.min(axis=0)]
            acc.max = [cast(x) for x in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def blob(self) -> bytes:
        pad = (-self.size) % 4
        return b"".join(self.chunks) + b"\x00" * pad


def _column_major(matrices: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.swapaxes(np.asarray(matrices), -1, -2)).astype(np.float32)


def _unit_float32(vectors: np.ndarray) -> np.ndarray:
    v = np.asarray(vectors, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return (v / np.where(n > 0, n, 1.0)).astype(np.float32)


def _material(gltf: pygltflib.GLTF2, buffers: _BufferBuilder, material: Material,
              base_dir: Path | None) -> int:
    gl = buffers.lib
    pbr = gl.PbrMetallicRoughness(baseColorFactor=[float(c) for c in material.base_color],
                                          metallicFactor=float(material.metallic),
                                          roughnessFactor=float(material.roughness))
    image = material.image_bytes(base_dir)
    if image is not None:
        data, suffix = image
        view = buffers.view(data)
        mime = "image/png" if suffix == ".png" else "image/jpeg"
        gltf.images.append(gl.Image(bufferView=view, mimeType=mime, name=material.name))
        if not gltf.samplers:
            gltf.samplers.append(gl.Sampler(magFilter=gl.LINEAR, minFilter=gl.LINEAR_MIPMAP_LINEAR))
        gltf.textures.append(gl.Texture(sampler=0, source=len(gltf.images) - 1))
        pbr.baseColorTexture = gl.TextureInfo(index=len(gltf.textures) - 1)
    elif material.base_color_texture:
        log.warning("material %r: texture %s is missing or not PNG/JPEG; using its base color only",
                    material.name, material.base_color_texture)
    gltf.materials.append(gl.Material(name=material.name, pbrMetallicRoughness=pbr,
                                             doubleSided=False))
    return len(gltf.materials) - 1


def _skin_of_mesh(skin: Skin, tables: list[np.ndarray], figure_of: np.ndarray, roots: list[int],
                  name: str) -> int:
    """The glTF skin (one per group of joint hierarchies, :func:`_root_groups`) whose joints a mesh uses."""
    used = sorted_unique(skin.joint_indices[skin.weights > 0])
    figures = sorted({int(figure_of[j]) for j in used}) or [int(figure_of[0])]
    found = {k for k, table in enumerate(tables) for r in figures if table[r] >= 0}
    if len(found) != 1:  # not reached: _root_groups put every mesh's roots into one group
        raise UsageError(f"mesh {name!r} is skinned to joints of {len(figures)} separate hierarchies "
                         f"(roots {figures}); a glTF skin's joints need one common root")
    return found.pop()


def _root_groups(skins: Iterable[Skin | None], figure_of: np.ndarray, roots: list[int]) -> list[list[int]]:
    """The skeleton's roots grouped so that every mesh's joints lie in one group, in root order.

    A glTF skin's joints need one common root. A mesh whose influences reach joints of several
    hierarchies (Blender's exporter adds a ``neutral_bone`` root for vertices without weights) gets
    one skin over all of them, below a plain node the writer adds as their common parent.
    """
    group = {r: r for r in roots}

    def find(r: int) -> int:
        while group[r] != r:
            r = group[r]
        return r

    for skin in skins:
        if skin is None:
            continue
        used = sorted_unique(skin.joint_indices[skin.weights > 0])
        figures = sorted({int(figure_of[j]) for j in used})
        for other in figures[1:]:
            a, b = find(figures[0]), find(other)
            if a != b:
                group[max(a, b)] = min(a, b)
    out: dict[int, list[int]] = {}
    for r in roots:
        out.setdefault(find(r), []).append(r)
    return list(out.values())


def _write_mesh(gltf: pygltflib.GLTF2, buffers: _BufferBuilder, mesh: Mesh, skin: Skin | None,
                joint_count: int, options: GltfWriteOptions, material_ids: list[int],
                joint_table: np.ndarray | None = None) -> int:
    points = mesh.points
    normals = mesh.normals
    if skin is not None and not np.allclose(skin.geom_bind, np.eye(4)):
        g = skin.geom_bind
        points = points @ g[:3, :3].T + g[:3, 3]
        if normals is not None:
            normals = normals @ np.linalg.inv(g[:3, :3])  # inverse transpose, row vectors
    gl = buffers.lib
    target = gl.ARRAY_BUFFER
    attributes = gl.Attributes()
    attributes.POSITION = buffers.accessor(points.astype(np.float32), "VEC3", target=target, minmax=True)
    if normals is not None:
        attributes.NORMAL = buffers.accessor(_unit_float32(normals), "VEC3", target=target)
    if mesh.uvs is not None:
        uv = mesh.uvs.astype(np.float64).copy()
        uv[:, 1] = 1.0 - uv[:, 1]
        attributes.TEXCOORD_0 = buffers.accessor(uv.astype(np.float32), "VEC2", target=target)
    if skin is not None:
        if skin.method == DUAL_QUATERNION_SKINNING:
            log.warning("mesh %r is skinned with dual quaternions; glTF has linear blend skinning only, "
                        "so viewers will deform it differently (UsdSkel keeps the method)", mesh.name)
        limit = options.max_influences
        # More influences than the limit only if the skin has more slots (merging never adds any).
        compact = compact_influences(skin, max_influences=None, normalize=False) if skin.influences > limit else None
        if compact is not None and compact.influences > limit:
            # A warning, not a note: the dropped weights move those vertices (0.012 m on a 6-influence Blender rig).
            log.warning("mesh %r: %d vertices have more than %d influences; keeping the largest %d, renormalized "
                        "(--max-influences 8 keeps up to 8 in JOINTS_1/WEIGHTS_1)", mesh.name,
                        int(np.sum(np.count_nonzero(compact.weights, axis=1) > limit)), limit, limit)
        slots = 4 if limit <= 4 else 8
        compact = compact_influences(skin, max_influences=min(limit, slots), normalize=True)
        idx = np.zeros((mesh.vertex_count, slots), dtype=np.int64)
        w = np.zeros((mesh.vertex_count, slots))
        idx[:, :compact.influences] = compact.joint_indices
        w[:, :compact.influences] = compact.weights
        if joint_table is not None:  # skeleton joints -> the indices of this mesh's glTF skin
            idx = np.where(w > 0, joint_table[idx], 0)
            joint_count = int(np.count_nonzero(joint_table >= 0))
        w32 = float32_unit_rows(w)
        idx_type = np.uint8 if joint_count <= 256 else np.uint16
        for set_index in range(slots // 4):
            cols = slice(4 * set_index, 4 * set_index + 4)
            setattr(attributes, f"JOINTS_{set_index}",
                    buffers.accessor(idx[:, cols].astype(idx_type), "VEC4", target=target))
            setattr(attributes, f"WEIGHTS_{set_index}",
                    buffers.accessor(np.ascontiguousarray(w32[:, cols]), "VEC4", target=target))
    g_linear = skin.geom_bind[:3, :3] if skin is not None else np.eye(3)
    targets = _write_targets(buffers, mesh, g_linear, with_normals=normals is not None)
    # One primitive per (material, group) run of faces, all sharing the attributes above.
    mat = mesh.face_materials if mesh.face_materials is not None else np.zeros(mesh.face_count, np.int32)
    grp = mesh.face_groups if mesh.face_groups is not None else np.full(mesh.face_count, -1, np.int32)
    key = mat.astype(np.int64) * (len(mesh.group_names) + 1) + (grp + 1)
    order = np.argsort(key, kind="stable")
    keys, starts = np.unique(key[order], return_index=True)
    ends = np.append(starts[1:], order.size)
    index_type = np.uint16 if mesh.vertex_count < 65535 else np.uint32
    all_indices = mesh.faces[order].astype(index_type)
    view = buffers.view(all_indices.tobytes(), target=gl.ELEMENT_ARRAY_BUFFER)
    primitives = []
    item = all_indices.dtype.itemsize * 3
    for k, start, end in zip(keys, starts, ends):
        m, g = divmod(int(k), len(mesh.group_names) + 1)
        indices = buffers.accessor(all_indices[start:end].reshape(-1), "SCALAR",
                                   view=view, offset=int(start) * item)
        prim = gl.Primitive(attributes=attributes, indices=indices, mode=gl.TRIANGLES,
                                   targets=list(targets))
        if mesh.materials:
            prim.material = material_ids[m]
        if g > 0:
            prim.extras = {"group": mesh.group_names[g - 1]}
        primitives.append(prim)
    if not primitives:
        raise UsageError(f"mesh {mesh.name!r} has no faces; glTF needs at least one primitive")
    gmesh = gl.Mesh(name=mesh.name, primitives=primitives)
    if mesh.blend_shapes:
        gmesh.weights = [float(s.default_weight) for s in mesh.blend_shapes]
        gmesh.extras = {"targetNames": [s.name for s in mesh.blend_shapes]}
    gltf.meshes.append(gmesh)
    return len(gltf.meshes) - 1


def _target_accessor(buffers: _BufferBuilder, vertex_count: int, rows: np.ndarray, values: np.ndarray) -> int:
    """A VEC3 float accessor of ``vertex_count`` deltas, zero but at ``rows``: sparse when that is smaller."""
    gl = buffers.lib
    dense = np.zeros((vertex_count, 3), dtype=np.float32)
    dense[rows] = values
    # Only ``rows`` can be non-zero: the kept rows and the bounds come from them, not from all vertices
    # (PHF's 61 targets over 18k vertices: 0.07 s of reductions before). Same rows, same bounds.
    rows = sorted_unique(np.asarray(rows, dtype=np.int64))
    touched = dense[rows]
    keep = rows[np.any(touched != 0, axis=1)]
    if keep.size * 2 >= vertex_count:
        return buffers.accessor(dense, "VEC3", target=gl.ARRAY_BUFFER, minmax=True)
    acc = gl.Accessor(componentType=gl.FLOAT, count=vertex_count, type="VEC3", byteOffset=None,
                             min=[float(x) for x in np.minimum(touched.min(axis=0), 0.0)] if keep.size else [0.0] * 3,
                             max=[float(x) for x in np.maximum(touched.max(axis=0), 0.0)] if keep.size else [0.0] * 3)
    if keep.size:
        index_type = np.uint16 if vertex_count <= 65535 else np.uint32
        acc.sparse = gl.Sparse(
            count=int(keep.size),
            indices=gl.AccessorSparseIndices(bufferView=buffers.view(keep.astype(index_type).tobytes()),
                                                    componentType=_COMPONENT_OF[np.dtype(index_type)]),
            values=gl.AccessorSparseValues(bufferView=buffers.view(dense[keep].tobytes())))
    buffers.gltf.accessors.append(acc)
    return len(buffers.gltf.accessors) - 1


def _write_targets(buffers: _BufferBuilder, mesh: Mesh, g_linear: np.ndarray, *,
                   with_normals: bool) -> list[pygltflib.Attributes]:
    """Morph targets (POSITION and, where any shape has them, NORMAL deltas) of the mesh's blend shapes."""
    gl = buffers.lib
    targets = []
    normals = with_normals and any(s.normal_offsets is not None for s in mesh.blend_shapes)
    normal_linear = np.linalg.inv(g_linear)  # inverse transpose, row vectors
    for shape in mesh.blend_shapes:  # no inbetweens here: _document split them into targets of their own
        rows = shape.vertex_indices(mesh.vertex_count)
        target = gl.Attributes(POSITION=_target_accessor(buffers, mesh.vertex_count, rows,
                                                                shape.offsets @ g_linear.T))
        if normals:
            deltas = np.zeros((rows.size, 3)) if shape.normal_offsets is None else shape.normal_offsets @ normal_linear
            target.NORMAL = _target_accessor(buffers, mesh.vertex_count, rows, deltas)
        targets.append(target)
    return targets


def _differs(track: np.ndarray, rest: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.max(np.abs(track - rest[None]), initial=0.0) > tol)


def _write_animation(gltf: pygltflib.GLTF2, buffers: _BufferBuilder, clip: Animation,
                     skeleton: Skeleton, joint_nodes: list[int],
                     shape_nodes: list[tuple[int, Mesh, Callable[[np.ndarray], np.ndarray]]] = ()) -> None:
    gl = buffers.lib
    rest_t, rest_r, rest_s = decompose_trs(skeleton.rest_local)
    times = buffers.accessor(clip.times.astype(np.float32), "SCALAR", minmax=True)
    samplers, channels = [], []
    rotations = make_sign_continuous(clip.rotations, axis=0)
    for j in range(skeleton.joint_count):
        tracks = []
        rot = rotations[:, j]
        same_sign_rest = np.where(np.sum(rot * rest_r[j], axis=-1, keepdims=True) < 0, -rot, rot)
        if _differs(same_sign_rest, rest_r[j]):
            tracks.append(("rotation", _unit_float32(rot), "VEC4"))
        if _differs(clip.translations[:, j], rest_t[j]):
            tracks.append(("translation", clip.translations[:, j].astype(np.float32), "VEC3"))
        if _differs(clip.scales[:, j], rest_s[j]):
            tracks.append(("scale", clip.scales[:, j].astype(np.float32), "VEC3"))
        for path, values, kind in tracks:
            output = buffers.accessor(values, kind)
            samplers.append(gl.AnimationSampler(input=times, output=output, interpolation="LINEAR"))
            channels.append(gl.AnimationChannel(
                sampler=len(samplers) - 1, target=gl.AnimationChannelTarget(node=joint_nodes[j],
                                                                                   path=path)))
    for node, mesh, to_targets in shape_nodes:
        if not set(clip.blend_shape_names) & {s.name for s in mesh.blend_shapes}:
            continue
        from ..ops.blendshapes import mesh_blend_weights

        weights = to_targets(mesh_blend_weights(mesh, clip, clip.frame_count)).astype(np.float32).reshape(-1)
        output = buffers.accessor(weights, "SCALAR")
        samplers.append(gl.AnimationSampler(input=times, output=output, interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(
            sampler=len(samplers) - 1, target=gl.AnimationChannelTarget(node=node, path="weights")))
    if not channels:  # a clip that holds the rest pose still needs one channel
        output = buffers.accessor(_unit_float32(rotations[:, 0]), "VEC4")
        samplers.append(gl.AnimationSampler(input=times, output=output, interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(
            sampler=0, target=gl.AnimationChannelTarget(node=joint_nodes[0], path="rotation")))
    gltf.animations.append(gl.Animation(name=clip.name, samplers=samplers, channels=channels,
                                               extras={"fps": clip.fps}))


def to_document(asset: Asset, options: GltfWriteOptions = GltfWriteOptions(), *,
                base_dir: Path | None = None) -> tuple[pygltflib.GLTF2, bytes]:
    """The glTF JSON document and its binary buffer for ``asset``.

    Parameters
    ----------
    asset : Asset
    options : GltfWriteOptions
    base_dir : Path, optional
        Folder against which relative texture paths are resolved.

    Returns
    -------
    (pygltflib.GLTF2, bytes)
        The document (buffer 0 has no URI yet) and the buffer's bytes.
    """
    return _document(asset, options, base_dir, pygltflib)


def _document(asset: Asset, options: GltfWriteOptions, base_dir: Path | None, gl: Any) -> tuple[Any, bytes]:
    """:func:`to_document` with the element classes ``gl`` (pygltflib, or ``_gltf_elements`` for writing)."""
    if options.max_influences < 1 or options.max_influences > 8:
        raise UsageError(f"max_influences must be between 1 and 8, got {options.max_influences}")
    gltf = gl.GLTF2(asset=gl.Asset(version="2.0", generator=f"toolkit {__version__}"))
    buffers = _BufferBuilder(gltf, gl)
    scene_nodes: list[int] = []
    skeleton = asset.skeleton
    joint_nodes: list[int] = []
    skin_tables: list[np.ndarray] = []  # per glTF skin: skeleton joint -> index in its joints (-1: not in it)
    figure_of = np.zeros(0, dtype=np.int64)
    roots: list[int] = []
    if skeleton is not None:
        t, r, s = decompose_trs(skeleton.rest_local)
        recomposed = compose_trs(t, r, s)
        if not np.allclose(recomposed, skeleton.rest_local, atol=1e-6):
            log.warning("skeleton rest transforms have shear; glTF nodes keep only their TRS part")
        joint_nodes = list(range(skeleton.joint_count))
        for j, name in enumerate(skeleton.names):
            node = gl.Node(name=name, translation=[float(x) for x in t[j]],
                                  rotation=[float(x) for x in r[j]])
            if not np.allclose(s[j], 1.0):
                node.scale = [float(x) for x in s[j]]
            if skeleton.source_names and skeleton.source_names[j] != name:
                node.extras = {"source_name": skeleton.source_names[j]}
            gltf.nodes.append(node)
        for j, p in enumerate(skeleton.parents):
            if p >= 0:
                gltf.nodes[p].children.append(j)
            else:
                scene_nodes.append(j)
        skinned = any(skin is not None for skin in asset.skins)
        # One glTF skin per joint hierarchy: a skeleton with several roots is several figures, and a
        # skin's joints must share a root (its ``skeleton``).
        figure_of = root_of_joints(skeleton.parents)
        roots = skeleton.roots()
        if skinned:
            binds = binds_with_unused_at_rest(skeleton, asset.skins, recomposed)
            inverse_bind = _column_major(invert_affine(binds))
            groups = _root_groups(asset.skins, figure_of, roots)
            for k, members_roots in enumerate(groups):
                members = np.nonzero(np.isin(figure_of, members_roots))[0]
                top = int(members_roots[0])
                if len(members_roots) > 1:  # their common root: a plain node at identity above them
                    gltf.nodes.append(gl.Node(name="skeleton" if len(groups) == 1 else f"skeleton_{k}",
                                              children=[int(r) for r in members_roots]))
                    top = len(gltf.nodes) - 1
                    scene_nodes[:] = [n for n in scene_nodes if n not in members_roots] + [top]
                ibm = buffers.accessor(np.ascontiguousarray(inverse_bind[members]), "MAT4")
                gltf.skins.append(gl.Skin(name="skeleton" if len(groups) == 1 else f"skeleton_{k}",
                                                 inverseBindMatrices=ibm, skeleton=top,
                                                 joints=[joint_nodes[j] for j in members]))
                local = np.full(skeleton.joint_count, -1, dtype=np.int64)
                local[members] = np.arange(members.size)
                skin_tables.append(local)
    material_cache: dict[int, int] = {}
    shape_nodes: list[tuple[int, Mesh, Callable[[np.ndarray], np.ndarray]]] = []
    from ..ops.blendshapes import split_inbetweens

    for mesh, skin in zip(asset.meshes, asset.skins):
        # glTF has no inbetweens: each becomes a morph target of its own, its weight the share of its knot
        # (exact at every sample; OpenUSD's blendshapes.usda was metres off with the full shape alone).
        targets_mesh, to_targets = split_inbetweens(mesh)
        ids = []
        for material in mesh.materials:
            if id(material) not in material_cache:
                material_cache[id(material)] = _material(gltf, buffers, material, base_dir)
            ids.append(material_cache[id(material)])
        skin_index = _skin_of_mesh(skin, skin_tables, figure_of, roots, mesh.name) if skin is not None else None
        mesh_index = _write_mesh(gltf, buffers, targets_mesh, skin,
                                 skeleton.joint_count if skeleton else 0, options, ids,
                                 skin_tables[skin_index] if skin_index is not None else None)
        node = gl.Node(name=mesh.name, mesh=mesh_index)
        if skin is not None:
            node.skin = skin_index
        gltf.nodes.append(node)
        scene_nodes.append(len(gltf.nodes) - 1)
        if mesh.blend_shapes:
            shape_nodes.append((len(gltf.nodes) - 1, mesh, to_targets))
    if skeleton is not None:
        for clip in asset.animations:
            _write_animation(gltf, buffers, clip, skeleton, joint_nodes, shape_nodes)
    gltf.scenes.append(gl.Scene(name=str(asset.metadata.get("name", "scene")), nodes=scene_nodes))
    gltf.scene = 0
    blob = buffers.blob()
    if blob:  # an asset without geometry or animation has no data: a buffer of 0 bytes is invalid glTF
        gltf.buffers.append(gl.Buffer(byteLength=len(blob)))
    return gltf, blob


def _json_bytes(gltf: pygltflib.GLTF2) -> bytes:
    """The document's JSON: what ``json.loads(gltf.to_json())`` pruned by :func:`_prune` dumps, compactly.

    pygltflib's ``to_json`` deep-copies every leaf through ``dataclasses``-style recursion and
    then dumps; :func:`_plain` builds the same plain structure directly (a third of the time of
    writing the PHF figure), :func:`_cleaned` does pygltflib's ``delete_empty_keys`` and
    :func:`_prune` in one pass, and pygltflib's encoder is kept for values JSON cannot hold.
    ``gltf`` is pygltflib's document or the writer's own (``_gltf_elements``, which is what
    :func:`to_files` uses: no pygltflib import).
    """
    # One memo per document: the primitives of a mesh share their attributes and morph targets
    # (PHF: 81 primitives x 61 targets), each converted and cleaned once, then the same dict reused.
    doc = _cleaned(_plain(gltf, {}), True, {})
    return json.dumps(doc, separators=(",", ":"), cls=_JsonEncoder).encode("utf-8")


def _cleaned(value: Any, reached: bool, memo: dict[tuple[int, bool], dict] | None = None) -> Any:
    """``_prune(delete_empty_keys(value))`` of a plain structure in one pass (a new structure).

    ``reached``: ``delete_empty_keys`` visits this dict (or a list's dict items): it drops keys whose
    value is None or empty (a string too) before looking inside; it does not enter ``extensions``
    or lists nested in lists. :func:`_prune` then drops None, ``[]`` and ``{}`` everywhere, after
    pruning the value. ``memo``: a dict met again (the same object, as :func:`_plain` gives shared
    elements) comes back as the same cleaned dict; the structure must not change meanwhile.
    """
    if type(value) is dict:
        if memo is not None:
            done = memo.get((id(value), reached))
            if done is not None:
                return done
        out = {}
        for key, item in value.items():
            if reached and (item is None or (hasattr(item, "__iter__") and len(item) == 0)):
                continue
            kind = type(item)
            if kind is dict:
                item = _cleaned(item, reached and key != "extensions", memo)
            elif kind is list:
                item = _cleaned(item, reached, memo)
            if item is None or item == [] or item == {}:
                continue
            out[key] = item
        if memo is not None:
            memo[(id(value), reached)] = out
        return out
    if type(value) is list:
        return [_cleaned(item, reached, memo) if type(item) is dict else _cleaned(item, False, memo)
                if type(item) is list else item for item in value]
    return value


class _JsonEncoder(json.JSONEncoder):
    """pygltflib's encoder (dataclasses_json's), imported only for a value JSON cannot hold as it is
    (the writer's are plain numbers, strings, lists and dicts)."""

    def default(self, o: Any) -> Any:
        from pygltflib import JsonEncoder

        return JsonEncoder.default(self, o)


_FIELD_NAMES: dict[type, tuple[str, ...]] = {}
#: Values :func:`_plain` returns as they are.
_AS_IS = frozenset({float, int, str, type(None)})


def _plain(value: Any, memo: dict[int, dict] | None = None) -> Any:
    """pygltflib's ``gltf_asdict`` without its deep copies: dataclasses and ``Attributes`` as dicts,
    tuples and lists as lists (as JSON gives them back), numpy values as Python ones.

    ``memo``: an ``Attributes`` met again (primitives share their attributes and morph targets)
    comes back as the same dict (its objects must stay alive and unchanged meanwhile).
    """
    cls = type(value)
    if cls is float or cls is int or cls is str or value is None:
        return value
    if isinstance(value, _gltf_elements.Element):  # most fields are numbers, strings or None: kept as they are
        return {name: v if type(v) in _AS_IS else _plain(v, memo) for name, v in value.items()}
    if cls is list or cls is tuple:
        return [_plain(v, memo) for v in value]
    if cls is dict:  # extensions, extras
        return {_plain(k, memo): _plain(v, memo) for k, v in value.items()}
    if cls is _gltf_elements.Attributes or (cls.__name__ == "Attributes" and cls.__module__ == "pygltflib"):
        if memo is None:
            return dict(value.__dict__)
        done = memo.get(id(value))
        if done is None:
            done = memo[id(value)] = dict(value.__dict__)
        return done
    import dataclasses

    if dataclasses.is_dataclass(cls):
        names = _FIELD_NAMES.get(cls)
        if names is None:
            names = _FIELD_NAMES[cls] = tuple(f.name for f in dataclasses.fields(cls))
        return {name: _plain(getattr(value, name), memo) for name in names}
    if isinstance(value, (list, tuple)):
        return [_plain(v, memo) for v in value]
    if isinstance(value, dict):
        return {_plain(k, memo): _plain(v, memo) for k, v in value.items()}
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    return value


def _prune(value: Any) -> Any:
    """Drop null fields and empty lists/dicts that pygltflib leaves in, which validators flag."""
    if isinstance(value, dict):
        out = {k: _prune(v) for k, v in value.items()}
        return {k: v for k, v in out.items() if v is not None and v != [] and v != {}}
    if isinstance(value, list):
        return [_prune(v) for v in value]
    return value


def glb_bytes(json_chunk: bytes, blob: bytes) -> bytes:
    """A binary glTF container from a JSON chunk and a binary chunk."""
    json_chunk = json_chunk + b" " * ((-len(json_chunk)) % 4)
    blob = blob + b"\x00" * ((-len(blob)) % 4)
    length = 12 + 8 + len(json_chunk) + (8 + len(blob) if blob else 0)
    out = [GLB_MAGIC, struct.pack("<II", 2, length), struct.pack("<II", len(json_chunk), _JSON_CHUNK),
           json_chunk]
    if blob:
        out += [struct.pack("<II", len(blob), _BIN_CHUNK), blob]
    return b"".join(out)


def to_files(asset: Asset, path: str | Path, options: GltfWriteOptions = GltfWriteOptions()
             ) -> dict[Path, bytes]:
    """The files that writing ``asset`` to ``path`` produces, as ``{path: bytes}``, main file first."""
    path = Path(path)
    source = asset.metadata.get("source")
    base_dir = Path(source).parent if isinstance(source, str) and Path(source).exists() else None
    # The toolkit's own element classes: the same JSON as pygltflib's objects give, without importing it.
    gltf, blob = _document(asset, options, base_dir, _gltf_elements)
    if path.suffix.lower() == ".glb":
        return {path: glb_bytes(_json_bytes(gltf), blob)}
    if not gltf.buffers:
        return {path: _json_bytes(gltf)}
    if options.embed:
        import base64

        gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        return {path: _json_bytes(gltf)}
    bin_path = path.with_suffix(".bin")
    gltf.buffers[0].uri = bin_path.name
    return {path: _json_bytes(gltf), bin_path: blob}


def write(asset: Asset, path: str | Path, *, max_influences: int = 4, embed: bool = False,
          **_: Any) -> None:
    """Write ``asset`` as ``.glb`` or ``.gltf`` (+ ``.bin``, or embedded), atomically."""
    files = to_files(asset, path, GltfWriteOptions(max_influences=max_influences, embed=embed))
    write_files_atomically(files)


# --- reading -------------------------------------------------------------------------------

@dataclass(frozen=True)
class GltfReadOptions:
    """Options of :func:`from_bytes`.

    Attributes
    ----------
    fps : float, optional
        Sample rate for animations whose channels do not share one set of key
        times (and for STEP/CUBICSPLINE channels). Default: the clip's
        ``extras.fps``, else the common rate (25, 24, 30, ...) whose grid every key
        lies on (:func:`key_rate`), else 25.
    strict : bool, default: False
        Weights that do not sum to 1 are an error instead of being normalized.
    raw : bool, default: False
        For validation: keep weights as stored (not normalized, merged or
        sorted) and record what is wrong as findings in
        ``asset.metadata["findings"]`` instead of repairing or refusing it.
    """

    fps: float | None = None
    strict: bool = False
    raw: bool = False


# Frame rates a clip's keys are tried on when the file names none: the default first, then the common ones.
KEY_RATES = (25.0, 24.0, 30.0, 48.0, 50.0, 60.0, 100.0, 120.0)


def key_rate(key_times: list[np.ndarray]) -> float:
    """The frame rate (frames/s) whose grid every key time (seconds) lies on, else 25.

    glTF stores seconds, not frames: Blender's exporter samples a 24 fps scene at k/24 s
    and, optimizing, keeps different keys per channel. Resampling such a clip at 25 fps
    would interpolate between its samples; on its own grid every key is kept as written.
    The tolerance (1e-3 frame plus float32 rounding of the time) accepts float32 times.
    """
    times = np.concatenate([np.asarray(k, dtype=np.float64).ravel() for k in key_times]) if key_times else np.zeros(0)
    if times.size == 0 or not np.all(np.isfinite(times)):
        return 25.0
    for rate in KEY_RATES:
        frames = times * rate
        if np.all(np.abs(frames - np.round(frames)) < 1e-3 + np.abs(frames) * 2e-7):
            return rate
    return 25.0


class _Reader:
    def __init__(self, doc: "_Json", path: Path, glb_blob: bytes | None,
                 options: GltfReadOptions) -> None:
        self.doc = doc
        self.path = path
        self.options = options
        self.report: list[str] = []
        self.findings: list[Finding] = []
        self._check_structure()
        self.external_bytes = len(glb_blob) if glb_blob else 0  # the GLB chunk counts toward the total too
        self.buffers = [self._buffer(i, b, glb_blob) for i, b in enumerate(doc.buffers)]
        #: Values of the accessors of the Draco-compressed primitive being read, by accessor index.
        self.decoded: dict[int, np.ndarray] = {}

    def find(self, code: str, severity: str, message: str, where: str, indices=(), count: int = 0) -> None:
        from ..ops.validate import Finding

        self.findings.append(Finding(code=code, severity=severity, message=message, location=where,
                                     indices=tuple(int(i) for i in list(indices)[:5]), count=count or len(indices)))

    def error(self, message: str, where: str) -> ReadError:
        return ReadError(message, path=self.path, where=where)

    def _check_structure(self) -> None:
        """Buffers, buffer views and accessor counts against the glTF spec and the limits, before any
        byte is read or allocated."""
        doc = self.doc
        cap = _max_buffer_bytes()
        check_limit("nodes", len(doc.nodes or []), "node count", path=self.path, where="nodes")
        declared = 0
        for i, b in enumerate(doc.buffers or []):
            if not _is_int(b.byteLength) or b.byteLength < 1:
                raise self.error(f"byteLength must be a positive integer, got {b.byteLength!r}", f"buffers[{i}]")
            declared += b.byteLength
        if declared > cap:
            raise self.error(f"the buffers declare {declared} bytes in all, more than the limit of {cap} "
                             f"(TOOLKIT_MAX_BUFFER_BYTES)", "buffers")
        buffers = doc.buffers or []
        for i, v in enumerate(doc.bufferViews or []):
            where = f"bufferViews[{i}]"
            if not _is_int(v.buffer) or not 0 <= v.buffer < len(buffers):
                raise self.error(f"buffer {v.buffer!r} does not exist", where)
            offset = 0 if v.byteOffset is None else v.byteOffset
            if not _is_int(offset) or offset < 0:
                raise self.error(f"byteOffset must be a non-negative integer, got {v.byteOffset!r}", where)
            if not _is_int(v.byteLength) or v.byteLength < 1:
                raise self.error(f"byteLength must be a positive integer, got {v.byteLength!r}", where)
            if offset + v.byteLength > buffers[v.buffer].byteLength:
                raise self.error(f"bytes {offset}..{offset + v.byteLength} reach past buffer {v.buffer} "
                                 f"({buffers[v.buffer].byteLength} bytes)", where)
            if v.byteStride is not None and (not _is_int(v.byteStride) or not 4 <= v.byteStride <= 252
                                             or v.byteStride % 4):
                raise self.error(f"byteStride must be a multiple of 4 from 4 to 252, got {v.byteStride!r}", where)
        for i, a in enumerate(doc.accessors or []):
            where = f"accessors[{i}]"
            if not _is_int(a.count) or a.count < 1:
                raise self.error(f"count must be a positive integer, got {a.count!r}", where)
            check_limit("vertices", a.count, "accessor count", path=self.path, where=where)
            if a.sparse is not None:
                if not _is_int(a.sparse.count) or not 1 <= a.sparse.count <= a.count:
                    raise self.error(f"sparse count must be 1..{a.count}, got {a.sparse.count!r}", where)
        self._check_packed_views(doc)

    def _check_packed_views(self, doc: Any) -> None:
        """Findings for animation sampler and inverse-bind-matrix accessors in a bufferView with a byteStride,
        which the spec forbids (the Khronos validator's ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE and
        SKIN_IBM_ACCESSOR_WITH_BYTESTRIDE errors); such data still reads, the stride is honoured."""
        views, accessors = doc.bufferViews or [], doc.accessors or []

        def stride_of(index: Any) -> int | None:
            if not _is_int(index) or not 0 <= index < len(accessors):
                return None
            view = accessors[index].bufferView
            return views[view].byteStride if _is_int(view) and 0 <= view < len(views) else None

        for a, animation in enumerate(doc.animations or []):
            for k, sampler in enumerate(animation.samplers or []):
                for role in ("input", "output"):
                    stride = stride_of(getattr(sampler, role))
                    if stride is not None:
                        self.find("GLTF_ACCESSOR_STRIDE", "error",
                                  f"{role} accessor {getattr(sampler, role)} lies in a bufferView with byteStride "
                                  f"{stride}; animation sampler accessors must be tightly packed",
                                  f"animations[{a}].samplers[{k}]")
        for k, skin in enumerate(doc.skins or []):
            stride = stride_of(skin.inverseBindMatrices)
            if stride is not None:
                self.find("GLTF_ACCESSOR_STRIDE", "error",
                          f"inverseBindMatrices accessor {skin.inverseBindMatrices} lies in a bufferView with "
                          f"byteStride {stride}; inverse bind matrices must be tightly packed", f"skins[{k}]")

    def _buffer(self, i: int, buffer: pygltflib.Buffer, glb_blob: bytes | None) -> bytes:
        where = f"buffers[{i}]"
        uri = buffer.uri
        if uri is None:
            if glb_blob is None:
                raise self.error("buffer has no uri and the file has no GLB binary chunk", where)
            data = glb_blob
        elif uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            if ";base64" not in head:
                raise self.error("data URI is not base64-encoded", where)
            if len(payload) * 3 // 4 > (buffer.byteLength or 0) + 3:
                raise self.error(f"data URI holds more than the declared byteLength "
                                 f"{buffer.byteLength}", where)
            import base64

            try:
                data = base64.b64decode(payload, validate=True)
            except ValueError as exc:
                raise self.error(f"invalid base64 in data URI ({exc})", where) from exc
        else:
            data = _external(self.path, uri, where, budget=_max_buffer_bytes() - self.external_bytes)
            if data is None:
                raise safety.OutsideRootError(f"buffer {uri!r} is outside the file's folder; the meshes need it",
                                              path=self.path, where=where)
            self.external_bytes += len(data)
        if buffer.byteLength is None or buffer.byteLength > len(data):
            raise self.error(f"declared byteLength {buffer.byteLength} but {len(data)} bytes are there",
                             where)
        return data

    def accessor(self, index: int) -> np.ndarray:
        """An accessor's values as float64 (normalized integers scaled to 0..1) or int64."""
        if self.decoded and _is_int(index) and index in self.decoded:
            return self.decoded[index].copy()
        where = f"accessors[{index}]"
        try:
            acc = self.doc.accessors[index]
        except (IndexError, TypeError):
            raise self.error("no such accessor", where) from None
        dtype = np.dtype(_COMPONENT.get(acc.componentType, np.float32)).newbyteorder("<")
        if acc.componentType not in _COMPONENT:
            raise self.error(f"unknown componentType {acc.componentType}", where)
        width = _WIDTH.get(acc.type)
        if width is None:
            raise self.error(f"unknown accessor type {acc.type!r}", where)
        count = acc.count
        if not _is_int(count) or count < 1:
            raise self.error(f"count must be a positive integer, got {count!r}", where)
        check_limit("vertices", count, "accessor count", path=self.path, where=where)
        if acc.bufferView is None:
            # Zeros (then sparse values) from no bytes at all: bounded on its own, 3 values per vertex at most.
            check_limit("vertices", count * width / 3, "elements / 3 of an accessor without a bufferView",
                        path=self.path, where=where)
            values = np.zeros((count, width), dtype=dtype)
        else:
            if not _is_int(acc.bufferView) or not 0 <= acc.bufferView < len(self.doc.bufferViews or []):
                raise self.error(f"bufferView {acc.bufferView!r} does not exist", where)
            view = self.doc.bufferViews[acc.bufferView]
            data = self.buffers[view.buffer]
            offset = 0 if acc.byteOffset is None else acc.byteOffset
            if not _is_int(offset) or offset < 0 or offset % dtype.itemsize:
                raise self.error(f"byteOffset must be a non-negative multiple of {dtype.itemsize}, got "
                                 f"{acc.byteOffset!r}", where)
            start = (view.byteOffset or 0) + offset
            element = dtype.itemsize * width
            stride = view.byteStride or element
            if stride < element:
                raise self.error(f"byteStride {stride} of bufferView {acc.bufferView} is smaller than one "
                                 f"element ({element} bytes)", where)
            end = start + stride * (count - 1) + element if count else start
            if end > (view.byteOffset or 0) + view.byteLength or end > len(data):
                raise self.error(f"reads bytes {start}..{end} past the end of bufferView "
                                 f"{acc.bufferView}", where)
            raw = np.frombuffer(data, dtype=np.uint8, count=end - start, offset=start)
            if stride == element:
                values = raw.view(dtype).reshape(count, width).copy()
            else:
                rows = np.lib.stride_tricks.as_strided(raw, shape=(count, element), strides=(stride, 1))
                values = np.ascontiguousarray(rows).view(dtype).reshape(count, width)
        if acc.sparse is not None and acc.sparse.count:
            sp = acc.sparse
            idx_acc = _Json({"bufferView": sp.indices.bufferView, "byteOffset": sp.indices.byteOffset,
                             "componentType": sp.indices.componentType, "count": sp.count, "type": "SCALAR"})
            val_acc = _Json({"bufferView": sp.values.bufferView, "byteOffset": sp.values.byteOffset,
                             "componentType": acc.componentType, "count": sp.count, "type": acc.type})
            self.doc.accessors.extend([idx_acc, val_acc])
            try:
                idx = self.accessor(len(self.doc.accessors) - 2)[:, 0].astype(np.int64)
                vals = self.accessor(len(self.doc.accessors) - 1)
            finally:
                del self.doc.accessors[-2:]
            if idx.size and (idx.min() < 0 or idx.max() >= count):
                raise self.error("sparse indices out of range", where)
            values = values.astype(vals.dtype)
            values[idx] = vals
            return values
        return _widened(values, dtype, bool(acc.normalized))


def _widened(values: np.ndarray, dtype: np.dtype, normalized: bool) -> np.ndarray:
    """Values of an accessor of componentType ``dtype`` as :meth:`_Reader.accessor` gives them: normalized
    integers scaled to 0..1 (-1..1 signed), floats as float64, other integers as int64."""
    if normalized and dtype.kind in "iu":
        return np.maximum(values.astype(np.float64) / float(np.iinfo(dtype).max), -1.0)
    if dtype.kind == "f":
        # A signalling NaN in the file raises the FP "invalid" flag on widening; the
        # non-finite values are reported by the checks downstream, not here.
        with np.errstate(invalid="ignore"):
            return values.astype(np.float64)
    return values.astype(np.int64)


def _int_accessor(rd: "_Reader", index: int, what: str) -> np.ndarray:
    """An accessor that must hold unsigned integers (indices, JOINTS_n), as int64."""
    try:
        component = rd.doc.accessors[index].componentType
    except (IndexError, TypeError):
        raise rd.error("no such accessor", f"accessors[{index}]") from None
    if component not in (_UNSIGNED_BYTE, _UNSIGNED_SHORT, _UNSIGNED_INT):
        raise rd.error(f"{what} must be unsigned integers, not componentType {component}", f"accessors[{index}]")
    return rd.accessor(index).astype(np.int64)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _external(gltf_path: Path, uri: str, where: str, *, budget: int | None = None) -> bytes | None:
    """Bytes of a relative URI inside the glTF file's folder (or an allowed one); absolute URIs are refused.

    ``None`` when the URI leaves the folder and the session skips such references.
    ``budget``: how many bytes the file may still hold (the buffers' total cap).
    """
    from urllib.parse import unquote, urlparse

    parsed = urlparse(uri)
    decoded = unquote(parsed.path)
    absolute = bool(parsed.scheme) or decoded.startswith(("/", "\\")) or Path(decoded).is_absolute()
    if (parsed.scheme and parsed.scheme != "file") or parsed.netloc:
        raise safety.OutsideRootError(f"refusing absolute URI {uri!r}: only paths relative to the file's folder "
                                      f"are read", path=gltf_path, where=where)
    folder = gltf_path.resolve().parent
    # An absolute path is outside the folder unless --allow-path allows its folder.
    reason = (f"refusing absolute URI {uri!r}: only paths relative to the file's folder are read" if absolute
              else f"refusing URI {uri!r}: it leaves the file's folder")
    target = safety.confine(folder / ("/" + decoded.lstrip("/\\") if absolute else decoded), root=folder,
                            source=gltf_path, where=f"{where}: uri {uri!r}", reason=reason)
    if target is None:
        return None
    if not target.is_file():
        raise ReadError(f"referenced file {uri!r} does not exist", path=gltf_path, where=where)
    cap = _max_buffer_bytes() if budget is None else budget
    if target.stat().st_size > cap:
        raise ReadError(f"referenced file {uri!r} holds {target.stat().st_size} bytes, more than the "
                        f"{max(cap, 0)} left under the limit of {_max_buffer_bytes()} for all buffers "
                        f"(TOOLKIT_MAX_BUFFER_BYTES)", path=gltf_path, where=where)
    safety.note_read(target)
    return target.read_bytes()


def _node_local(node: pygltflib.Node) -> np.ndarray:
    if node.matrix is not None and len(node.matrix) == 16:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    t = node.translation if node.translation is not None else [0.0, 0.0, 0.0]
    r = node.rotation if node.rotation is not None else [0.0, 0.0, 0.0, 1.0]
    s = node.scale if node.scale is not None else [1.0, 1.0, 1.0]
    return compose_trs(np.asarray(t, float), np.asarray(r, float), np.asarray(s, float))


def _split_glb(data: bytes, path: Path) -> tuple[bytes, bytes | None]:
    if len(data) < 20:
        raise ReadError("file is too short to be a GLB", path=path)
    magic, version, length = data[:4], *struct.unpack_from("<II", data, 4)
    if magic != GLB_MAGIC:
        raise ReadError("not a GLB file (bad magic)", path=path)
    if version != 2:
        raise ReadError(f"GLB version {version}; only 2 is supported", path=path)
    if length > len(data):
        raise ReadError(f"GLB header says {length} bytes but the file has {len(data)}", path=path)
    offset, json_chunk, blob = 12, None, None
    while offset + 8 <= length:
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        body = data[offset + 8: offset + 8 + chunk_len]
        if len(body) != chunk_len:
            raise ReadError(f"GLB chunk at byte {offset} is truncated", path=path)
        if chunk_type == _JSON_CHUNK and json_chunk is None:
            json_chunk = body
        elif chunk_type == _BIN_CHUNK and blob is None:
            blob = body
        offset += 8 + chunk_len + ((-chunk_len) % 4 if chunk_type == _BIN_CHUNK else 0)
    if json_chunk is None:
        raise ReadError("GLB has no JSON chunk", path=path)
    return json_chunk, blob


def _parse_json(text: bytes, path: Path) -> "_Json":
    try:
        raw = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        where = f"line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else None
        raise ReadError(f"invalid glTF JSON: {exc}", path=path, where=where) from exc
    except RecursionError:
        raise ReadError("invalid glTF JSON: nested too deeply", path=path) from None
    if (not isinstance(raw, dict) or not isinstance(raw.get("asset"), dict)
            or str(raw["asset"].get("version", "")).split(".")[0] != "2"):
        raise ReadError("not a glTF 2.0 document (asset.version must be 2.x)", path=path)
    for key in ("nodes", "accessors", "bufferViews", "meshes", "materials", "animations", "skins", "images",
                "textures", "buffers", "scenes"):
        if key in raw and not isinstance(raw[key], list):
            raise ReadError(f"{key!r} must be a list", path=path, where=key)
        check_limit("nodes", len(raw.get(key) or []), f"the number of {key}", path=path, where=key)
    return _Json(raw)


#: pygltflib's defaults for properties a document leaves out, by property name (its dataclasses' fields).
_LIST_DEFAULTS = frozenset({"accessors", "animations", "bufferViews", "buffers", "cameras", "channels", "children",
                            "extensionsRequired", "extensionsUsed", "images", "joints", "materials", "max", "min",
                            "meshes", "nodes", "primitives", "samplers", "scenes", "skins", "targets", "textures",
                            "weights"})
_SCALAR_DEFAULTS = {"alphaMode": "OPAQUE", "byteOffset": 0, "doubleSided": False, "interpolation": "LINEAR",
                    "metallicFactor": 1.0, "mode": _TRIANGLES, "normalized": False, "roughnessFactor": 1.0,
                    "strength": 1.0, "texCoord": 0, "version": "2.0", "wrapS": 10497, "wrapT": 10497}
_VECTOR_DEFAULTS = {"baseColorFactor": (1.0, 1.0, 1.0, 1.0), "emissiveFactor": (0.0, 0.0, 0.0)}
#: Properties whose objects stay plain dicts (free-form).
_FREE_FORM = frozenset({"extras", "extensions"})


class _Json:
    """A glTF JSON object read as pygltflib's objects are: ``doc.nodes[0].children``, absent properties at
    pygltflib's defaults (lists ``[]``, ``extras``/``extensions`` ``{}``, ``mode`` 4, others None).

    Decoding the JSON through pygltflib's dataclasses cost more than the rest of reading a
    50k-vertex file, and importing it a tenth of a second; the reader only reads properties.
    """

    def __init__(self, data: dict) -> None:
        self.__dict__.update({k: (v if k in _FREE_FORM else _json_value(v)) for k, v in data.items()})

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        if name in _LIST_DEFAULTS:
            return []
        if name in _FREE_FORM:
            return {}
        if name in _VECTOR_DEFAULTS:
            return list(_VECTOR_DEFAULTS[name])
        if name == "attributes":
            return _Json({})
        return _SCALAR_DEFAULTS.get(name)


def _json_value(value: Any) -> Any:
    if isinstance(value, dict):
        return _Json(value)
    if isinstance(value, list):
        return [_json_value(v) for v in value]
    return value


def _sample(times: np.ndarray, keys: np.ndarray, values: np.ndarray, interpolation: str,
            is_rotation: bool) -> np.ndarray:
    """Evaluate one sampler at ``times`` (clamped at both ends)."""
    from ..transforms import quat_slerp

    n = keys.size
    if interpolation == "CUBICSPLINE":
        in_tan, vals, out_tan = values[0::3], values[1::3], values[2::3]
    else:
        vals = values
    if n == 1:
        return np.repeat(vals[:1], times.size, axis=0)
    i = np.clip(np.searchsorted(keys, times, side="right") - 1, 0, n - 2)
    t0, t1 = keys[i], keys[i + 1]
    dt = t1 - t0
    u = np.clip((times - t0) / np.where(dt > 0, dt, 1.0), 0.0, 1.0)
    if interpolation == "STEP":
        out = np.where((u >= 1.0)[:, None], vals[i + 1], vals[i])
    elif interpolation == "CUBICSPLINE":
        u2, u3 = u * u, u * u * u
        h00, h10 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u
        h01, h11 = -2 * u3 + 3 * u2, u3 - u2
        d = dt[:, None]
        out = (h00[:, None] * vals[i] + h10[:, None] * d * out_tan[i]
               + h01[:, None] * vals[i + 1] + h11[:, None] * d * in_tan[i + 1])
    elif is_rotation:
        out = quat_slerp(vals[i], vals[i + 1], u)
    else:
        out = vals[i] + u[:, None] * (vals[i + 1] - vals[i])
    if is_rotation:
        out = out / np.linalg.norm(out, axis=1, keepdims=True)
    return out


def from_bytes(data: bytes, path: str | Path = "<memory>.glb",
               options: GltfReadOptions = GltfReadOptions()) -> Asset:
    """Read a glTF or GLB from bytes; ``path`` names it in errors and anchors relative URIs."""
    path = Path(path)
    if data[:4] == GLB_MAGIC:
        json_chunk, blob = _split_glb(data, path)
    else:
        json_chunk, blob = data, None
    doc = _parse_json(json_chunk, path)
    return _build_asset(_Reader(doc, path, blob, options))


def _is_ancestor(parent_of: np.ndarray, ancestor: int, node: int) -> bool:
    p = parent_of[node]
    while p >= 0:
        if p == ancestor:
            return True
        p = parent_of[p]
    return False


def _parents_first_order(joint_set: set[int], parent_of: np.ndarray, preferred: list[int]) -> list[int]:
    """Joint nodes parents first, otherwise in the order the skins list them (then by node index)."""
    import heapq

    rank = {}
    for n in preferred:
        rank.setdefault(n, len(rank))
    priority = {n: rank.get(n, len(preferred) + n) for n in joint_set}
    children: dict[int, list[int]] = {}
    ready = []
    for n in joint_set:
        p = int(parent_of[n])
        if p in joint_set:
            children.setdefault(p, []).append(n)
        else:
            heapq.heappush(ready, (priority[n], n))
    order = []
    while ready:
        _, n = heapq.heappop(ready)
        order.append(n)
        for c in children.get(n, []):
            heapq.heappush(ready, (priority[c], c))
    return order


#: Extensions a file may require that this reader handles (quantized accessors decode like any other).
#: ``KHR_draco_mesh_compression`` is handled too when DracoPy is installed (``toolkit[draco]``).
SUPPORTED_REQUIRED_EXTENSIONS = {"KHR_mesh_quantization", "KHR_texture_transform", "KHR_materials_unlit",
                                 "KHR_materials_emissive_strength"}


def _build_asset(rd: _Reader) -> Asset:
    from . import _draco

    doc = rd.doc
    required = set(doc.extensionsRequired or [])
    if _draco.EXTENSION in required:
        if not _draco.available():
            raise _draco.missing_error(rd.path, "extensionsRequired")
        required.discard(_draco.EXTENSION)
    unsupported = sorted(required - SUPPORTED_REQUIRED_EXTENSIONS)
    if unsupported:
        raise ReadError(f"the file requires glTF extensions this reader does not support: {', '.join(unsupported)} "
                        f"(decompress it first, e.g. with gltf-transform)", path=rd.path, where="extensionsRequired")
    nodes = doc.nodes or []
    parent_of = np.full(len(nodes), -1)
    for i, node in enumerate(nodes):
        for c in node.children or []:
            if not 0 <= c < len(nodes) or parent_of[c] >= 0 or c == i:
                raise rd.error(f"child {c} is not a valid node or has two parents", f"nodes[{i}]")
            parent_of[c] = i
    # Parents-first traversal from the roots.
    order: list[int] = []
    stack = [i for i in range(len(nodes)) if parent_of[i] < 0][::-1]
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(nodes[i].children or []))
    if len(order) != len(nodes):
        raise rd.error("the node hierarchy has a cycle", "nodes")

    skins = doc.skins or []
    joint_set: set[int] = set()
    for k, skin in enumerate(skins):
        for j in skin.joints or []:
            if not 0 <= j < len(nodes):
                raise rd.error(f"joint {j} is not a node", f"skins[{k}]")
            joint_set.add(j)
    check_limit("joints", len(joint_set), "skin joint count", path=rd.path, where="skins")
    # Close the set under "lies between two joints" so the hierarchy has no gaps (each node walked once:
    # ``above[n]`` says whether a joint lies above the non-joint node n).
    above: dict[int, bool] = {}
    for j in list(joint_set):
        chain, p = [], int(parent_of[j])
        while p >= 0 and p not in joint_set and p not in above:
            chain.append(p)
            p = int(parent_of[p])
        hit = p >= 0 and (p in joint_set or above[p])
        if hit:
            joint_set.update(chain)
            if p not in joint_set:  # a memoized node with a joint above it joins, and so does its chain up
                while p >= 0 and p not in joint_set:
                    joint_set.add(p)
                    p = int(parent_of[p])
        for n in chain:
            above[n] = hit
    animated = {ch.target.node for a in (doc.animations or []) for ch in a.channels
                if ch.target is not None and ch.target.node is not None and ch.target.path != "weights"}
    # Nodes whose morph weights are animated: without a skin they become a rig's joints too (a one-joint
    # rig for a morph-only file), or the clip would have no skeleton to carry it and be lost.
    morphed = {ch.target.node for a in (doc.animations or []) for ch in a.channels
               if ch.target is not None and ch.target.path == "weights" and isinstance(ch.target.node, int)
               and 0 <= ch.target.node < len(nodes) and nodes[ch.target.node].mesh is not None}
    if not skins and (animated or morphed):  # an animated node hierarchy without a skin: keep it as a rig
        for n in animated | morphed:
            joint_set.add(n)
            p = parent_of[n]
            while p >= 0 and nodes[p].mesh is None:
                joint_set.add(p)
                p = parent_of[p]
        # Joints are joints whether animated or not: the rig's unanimated leaves (a head, an end site)
        # belong to it too. Descend from the rig's nodes through nodes that carry no mesh or camera.
        stack = list(joint_set)
        while stack:
            for c in nodes[stack.pop()].children or []:
                if c not in joint_set and nodes[c].mesh is None and nodes[c].camera is None:
                    joint_set.add(c)
                    stack.append(c)
    # Animated nodes above the joints (an "Armature" that moves the whole rig) become joints too,
    # so their motion is not lost when the ancestors are folded into the root's rest transform.
    if any(isinstance(n, int) and 0 <= n < len(nodes) and n not in joint_set for n in animated):
        # ``has_joint_below`` in one pass, children before parents; then each animated ancestor adds the
        # nodes between it and the joints below it (linear in the node count).
        has_joint_below = np.zeros(len(nodes), dtype=bool)
        for i in reversed(order):
            p = parent_of[i]
            if p >= 0 and (has_joint_below[i] or i in joint_set):
                has_joint_below[p] = True
        for n in sorted(n for n in animated if isinstance(n, int) and 0 <= n < len(nodes)):
            if n in joint_set or not has_joint_below[n]:
                continue
            stack = [n]
            while stack:
                m = stack.pop()
                joint_set.add(m)
                stack.extend(c for c in (nodes[m].children or []) if c not in joint_set and has_joint_below[c])
    check_limit("joints", len(joint_set), "joint count", path=rd.path, where="nodes")
    # World transforms (after the joint count is known to be within the limit).
    local = np.array([_node_local(n) for n in nodes]) if nodes else np.zeros((0, 4, 4))
    world = np.zeros_like(local)
    for i in order:
        world[i] = local[i] if parent_of[i] < 0 else world[parent_of[i]] @ local[i]
    joints = _parents_first_order(joint_set, parent_of, [j for skin in skins for j in skin.joints or []])
    skeleton = None
    node_to_joint = {n: k for k, n in enumerate(joints)}
    skin_binds: dict[int, dict[int, np.ndarray]] = {}  # skin -> joint -> that skin's bind matrix
    if joints:
        names = unique_names([nodes[n].name or f"joint_{n}" for n in joints])
        parents = np.array([node_to_joint.get(int(parent_of[n]), -1) for n in joints])
        rest = np.array([local[n] if parents[k] >= 0 else world[n] for k, n in enumerate(joints)])
        bind = np.array([world[n] for n in joints])
        for k, skin in enumerate(skins):
            if skin.inverseBindMatrices is None:
                ibm = np.tile(np.eye(4), (len(skin.joints), 1, 1))
            else:
                ibm = rd.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).swapaxes(1, 2)
                if ibm.shape[0] != len(skin.joints):
                    raise rd.error(f"{ibm.shape[0]} inverse bind matrices for {len(skin.joints)} joints",
                                   f"skins[{k}]")
            bind_k = np.linalg.inv(ibm)
            for j, m in zip(skin.joints, bind_k):
                if not any(node_to_joint[j] in other for other in skin_binds.values()):
                    bind[node_to_joint[j]] = m  # the first skin that lists a joint binds it
            skin_binds[k] = {node_to_joint[j]: m for j, m in zip(skin.joints, bind_k)}
        source = [(nodes[n].extras or {}).get("source_name") if isinstance(nodes[n].extras, dict) else None
                  for n in joints]
        skeleton = Skeleton(names=names, parents=parents, rest_local=rest, bind_world=bind,
                            source_names=[s or n for s, n in zip(source, names)])
        skeleton, mapped = canonicalize_names(skeleton)
        if mapped:
            rd.report.append(mapped)

    meshes, mesh_skins = [], []
    mesh_nodes = [i for i in order if nodes[i].mesh is not None]
    if rd.options.raw:
        _check_skinned_nodes(rd, nodes, parent_of, local, world, joints)
    shape_meshes: dict[int, int] = {}  # node -> index into meshes, for meshes with blend shapes
    for i in mesh_nodes:
        node = nodes[i]
        skin_index = node.skin
        mesh, skin = _read_mesh(rd, node.mesh, skin_index, node_to_joint, getattr(node, "weights", None) or None)
        if mesh.blend_shapes:
            shape_meshes[i] = len(meshes)
        if skin is not None and skeleton is not None and skin_index in skin_binds:
            skin = _skin_geom_bind(rd, skeleton, skin, skin_binds[skin_index], f"nodes[{i}] (skins[{skin_index}])")
        if skin is None:  # static mesh: bake its node's world transform
            m = world[i]
            pts = mesh.points @ m[:3, :3].T + m[:3, 3]
            nrm = None if mesh.normals is None else unit_normals(mesh.normals @ np.linalg.inv(m[:3, :3]))
            shapes = tuple(replace(s, offsets=s.offsets @ m[:3, :3].T,
                                   normal_offsets=None if s.normal_offsets is None else
                                   s.normal_offsets @ np.linalg.inv(m[:3, :3])) for s in mesh.blend_shapes)
            mesh = Mesh(name=mesh.name, points=pts, faces=mesh.faces, normals=nrm, uvs=mesh.uvs,
                        face_groups=mesh.face_groups, group_names=mesh.group_names,
                        face_materials=mesh.face_materials, materials=mesh.materials, blend_shapes=shapes)
            skin = _rigid_skin(i, parent_of, node_to_joint, skeleton, world, mesh.points.shape[0])
        meshes.append(mesh)
        mesh_skins.append(skin)
    names = unique_names([m.name for m in meshes])
    meshes = [m if m.name == n else Mesh(**{**m.__dict__, "name": n}) for m, n in zip(meshes, names)]
    animations = []
    if skeleton is not None:
        top_parent = {k: (world[parent_of[n]] if parent_of[n] >= 0 else np.eye(4))
                      for k, n in enumerate(joints) if skeleton.parents[k] < 0}
        for a_index, anim in _merged_animations(rd, doc.animations or []):
            clip = _read_animation(rd, a_index, anim, joints, local, skeleton, top_parent,
                                   {n: meshes[k] for n, k in shape_meshes.items()})
            if clip is not None:
                animations.append(clip)
    return Asset(skeleton=skeleton, meshes=tuple(meshes), skins=tuple(mesh_skins),
                 animations=tuple(animations),
                 metadata={"source": str(rd.path), "source_format": "gltf", "units": "m", "up_axis": "Y",
                           "generator": doc.asset.generator if doc.asset else None, "report": rd.report,
                           "findings": rd.findings, **_scene_name(doc)})


def _skin_geom_bind(rd: _Reader, skeleton: Skeleton, skin: Skin, own_bind: dict[int, np.ndarray],
                    where: str) -> Skin:
    """The skin with the geomBindTransform that makes the skeleton's bind matrices (one per joint, from
    the first skin listing it) reproduce this mesh's own skin's inverse bind matrices: two skins may bind
    the same joint differently (a garment authored in its own space, RecursiveSkeletons). glTF skins with
    ``world(j) @ IBM_k(j)``, the model with ``world(j) @ inv(bind(j)) @ G``, so ``G = bind(j) @ IBM_k(j)``
    for every joint the mesh uses. When no single G fits, the mesh follows its most weighted joint's and
    the report says so."""
    weighted = skin.joint_indices[skin.weights > 0]
    # The joints with weight, ascending: a count per joint is a single pass where np.unique sorts.
    present = (np.flatnonzero(np.bincount(weighted, minlength=skeleton.joint_count))
               if weighted.size and weighted.min() >= 0 else np.unique(weighted))
    used = [int(j) for j in present if int(j) in own_bind]
    if not used:
        return skin
    g = np.array([skeleton.bind_world[j] @ invert_affine(own_bind[j]) for j in used])
    if np.allclose(g, np.eye(4), atol=1e-6):
        return skin
    totals = np.bincount(skin.joint_indices.ravel(), weights=skin.weights.ravel(),
                         minlength=skeleton.joint_count)
    main = int(np.argmax(totals[used]))
    scale = max(1.0, float(np.abs(g[:, :3, 3]).max()))
    off = [skeleton.names[j] for j, m in zip(used, g) if not np.allclose(m, g[main], atol=1e-6 * scale)]
    if off:
        rd.report.append(f"{where}: the skin binds joints {', '.join(off[:5])}{' ...' if len(off) > 5 else ''} "
                         f"at other poses than another skin does; the mesh is bound as joint "
                         f"{skeleton.names[used[main]]} says, and deforms approximately")
    return replace(skin, geom_bind=g[main] @ skin.geom_bind)


def _rigid_skin(node: int, parent_of: np.ndarray, node_to_joint: dict[int, int], skeleton: Skeleton | None,
                world: np.ndarray, n_points: int) -> Skin | None:
    """A static mesh on a joint node or below one follows that joint rigidly (as Blender parents it to
    the bone); the mesh's points are already in world space at rest, so the skin only maps the joint's
    rest world to its bind world."""
    n = node
    while n >= 0 and n not in node_to_joint:
        n = int(parent_of[n])
    if n < 0 or skeleton is None:
        return None
    k = node_to_joint[n]
    return Skin(joint_indices=np.full((n_points, 1), k), weights=np.ones((n_points, 1)),
                geom_bind=skeleton.bind_world[k] @ invert_affine(world[n]))


def _scene_name(doc: pygltflib.GLTF2) -> dict:
    scenes = doc.scenes or []
    index = doc.scene if doc.scene is not None else 0
    name = scenes[index].name if 0 <= index < len(scenes) else None
    return {"name": name} if name and name != "scene" else {}


def _check_skinned_nodes(rd: _Reader, nodes: list, parent_of: np.ndarray, local: np.ndarray, world: np.ndarray,
                         joints: list[int]) -> None:
    """glTF specifics of skinned mesh nodes and inverse bind matrices, as findings."""
    for i, node in enumerate(nodes):
        if node.mesh is None or node.skin is None:
            continue
        where = f"nodes[{i}]"
        if parent_of[i] >= 0:
            rd.find("GLTF_SKINNED_MESH_NOT_ROOT", "warning", "skinned mesh node is not at the scene root (its "
                    "parents' transforms are ignored by skinning)", where)
        if not np.allclose(local[i], np.eye(4), atol=1e-9):
            rd.find("GLTF_SKINNED_MESH_TRANSFORM", "warning", "skinned mesh node has a transform of its own "
                    "(skinning ignores it)", where)
    for k, skin in enumerate(rd.doc.skins or []):
        if skin.inverseBindMatrices is None:
            continue
        ibm = rd.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).swapaxes(1, 2)
        if ibm.shape[0] != len(skin.joints):
            continue
        if not np.allclose(ibm[:, 3], [0, 0, 0, 1], atol=1e-6):
            rows = np.nonzero(~np.all(np.isclose(ibm[:, 3], [0, 0, 0, 1], atol=1e-6), axis=1))[0]
            rd.find("GLTF_IBM_NOT_AFFINE", "error", "inverse bind matrix is not affine (last row not 0 0 0 1)",
                    f"skins[{k}]", rows, rows.size)
            continue
        product = world[list(skin.joints)] @ ibm
        off = np.nonzero(~np.all(np.isclose(product, np.eye(4), atol=1e-4), axis=(1, 2)))[0]
        if off.size:
            rd.find("GLTF_IBM_REST_MISMATCH", "info", "inverse bind matrices do not undo the joints' rest "
                    "transforms: the default pose is not the bind pose (joint indices listed)", f"skins[{k}]",
                    off, off.size)


def _strip_or_fan_triangles(idx: np.ndarray, mode: int) -> np.ndarray:
    """A TRIANGLE_STRIP's or TRIANGLE_FAN's vertex indices, shape (N,), as a triangle list, shape (3T,).

    The glTF 2.0 topologies (spec 3.7.2.1): strip triangle ``i`` is ``(i, i + 1 + i % 2, i + 2 - i % 2)``,
    keeping every triangle's winding; fan triangle ``i`` is ``(i + 1, i + 2, 0)``. Degenerate triangles (a
    repeated index, as strips use to join runs) are dropped.
    """
    n = idx.size - 2
    if n <= 0:
        return idx[:0]
    i = np.arange(n)
    if mode == _TRIANGLE_STRIP:
        tris = np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], axis=1)
    else:
        tris = np.stack([idx[i + 1], idx[i + 2], np.full(n, idx[0])], axis=1)
    keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    return tris[keep].reshape(-1)


def _read_mesh(rd: _Reader, mesh_index: int, skin_index: int | None,
               node_to_joint: dict[int, int], node_weights: list | None = None) -> tuple[Mesh, Skin | None]:
    doc = rd.doc
    gmesh = doc.meshes[mesh_index]
    where = f"meshes[{mesh_index}]"
    materials: list[Material] = []
    material_slot: dict[int, int] = {}
    group_names: list[str] = []
    pieces = []  # (attribute key, indices, material slot, group)
    vertex_sets: dict[tuple, dict[str, np.ndarray]] = {}
    _note_dropped_attributes(rd, gmesh, where)
    for p_index, prim in enumerate(gmesh.primitives):
        mode = 4 if prim.mode is None else prim.mode
        if mode not in (_TRIANGLES, _TRIANGLE_STRIP, _TRIANGLE_FAN):
            rd.report.append(f"{where}.primitives[{p_index}]: mode {mode} is not triangles; skipped")
            continue
        attrs = prim.attributes
        if attrs.POSITION is None:
            raise rd.error("primitive has no POSITION", f"{where}.primitives[{p_index}]")
        targets = _target_attributes(prim)
        draco_faces, draco_view = _draco_primitive(rd, prim, f"{where}.primitives[{p_index}]")
        key = (tuple(sorted((k, v) for k, v in attrs.__dict__.items() if v is not None)), targets, draco_view)
        if key not in vertex_sets:
            data = {"points": rd.accessor(attrs.POSITION)}
            for k, (position, normal) in enumerate(targets):
                if position is not None:
                    data[f"target{k}"] = rd.accessor(position)
                if normal is not None:
                    data[f"target_normal{k}"] = rd.accessor(normal)
            if attrs.NORMAL is not None:
                data["normals"] = rd.accessor(attrs.NORMAL)
            if attrs.TEXCOORD_0 is not None:
                uv = rd.accessor(attrs.TEXCOORD_0).copy()
                uv[:, 1] = 1.0 - uv[:, 1]
                data["uvs"] = uv
            joints_sets, weight_sets = [], []
            n = 0
            while getattr(attrs, f"JOINTS_{n}", None) is not None and getattr(attrs, f"WEIGHTS_{n}", None) is not None:
                joints_sets.append(_int_accessor(rd, getattr(attrs, f"JOINTS_{n}"), f"JOINTS_{n}"))
                weight_sets.append(rd.accessor(getattr(attrs, f"WEIGHTS_{n}")))
                n += 1
            if joints_sets:
                data["joints"] = np.hstack(joints_sets)
                data["weights"] = np.hstack(weight_sets)
            vertex_sets[key] = data
        count = vertex_sets[key]["points"].shape[0]
        if prim.indices is not None:   # a Draco primitive's decoded ones too (rd.decoded)
            idx = _int_accessor(rd, prim.indices, "indices")[:, 0]
        elif draco_faces is not None:
            idx = draco_faces
        else:
            idx = np.arange(count)
        rd.decoded = {}
        if mode != _TRIANGLES:
            idx = _strip_or_fan_triangles(idx, mode)
        if idx.size % 3:
            raise rd.error(f"{idx.size} indices is not a multiple of 3", f"{where}.primitives[{p_index}]")
        if idx.size and (idx.min() < 0 or idx.max() >= count):
            raise rd.error(f"indices reach vertex {int(idx.max())} of {count}", f"{where}.primitives[{p_index}]")
        slot = -1
        if prim.material is not None:
            if prim.material not in material_slot:
                material_slot[prim.material] = len(materials)
                materials.append(_read_material(rd, prim.material))
            slot = material_slot[prim.material]
        group = (prim.extras or {}).get("group") if isinstance(prim.extras, dict) else None
        if group is not None and group not in group_names:
            group_names.append(group)
        pieces.append((key, idx.reshape(-1, 3), slot, group))
    if not pieces:
        raise rd.error("mesh has no triangle primitives", where)
    # Vertex sets in first-use order; faces offset into the concatenation.
    offsets, total, keys = {}, 0, []
    for key, *_ in pieces:
        if key not in offsets:
            offsets[key] = total
            total += vertex_sets[key]["points"].shape[0]
            keys.append(key)
    def gather(name: str, width: int | None) -> np.ndarray | None:
        arrays = [vertex_sets[k].get(name) for k in keys]
        if all(a is None for a in arrays):
            return None
        return np.concatenate([a if a is not None else np.zeros((vertex_sets[k]["points"].shape[0], width or a.shape[1]))  # type: ignore[attr-defined]  # a is None here: only safe while width > 0
                               for a, k in zip(arrays, keys)])
    points = gather("points", 3)
    normals = gather("normals", 3)
    uvs = gather("uvs", 2)
    faces = np.concatenate([f + offsets[k] for k, f, _, _ in pieces])
    face_mat = np.concatenate([np.full(len(f), max(s, 0)) for _, f, s, _ in pieces])
    has_groups = bool(group_names)
    face_grp = np.concatenate([np.full(len(f), group_names.index(g) if g in group_names else 0)
                               for _, f, _, g in pieces]) if has_groups else None
    if normals is not None:
        normals = unit_normals(normals)
    target_count = max(len(k[1]) for k in keys)
    shapes = []
    if target_count:
        extras = gmesh.extras if isinstance(gmesh.extras, dict) else {}
        names = extras.get("targetNames")
        names = [str(n) for n in names] if isinstance(names, list) and len(names) == target_count else \
            [f"target_{k}" for k in range(target_count)]
        names = unique_names(names)
        defaults = list(node_weights if node_weights is not None else (gmesh.weights or []))
        defaults = [float(w) for w in defaults] if len(defaults) == target_count else [0.0] * target_count
        for k in range(target_count):
            deltas = gather(f"target{k}", 3)
            normal_deltas = gather(f"target_normal{k}", 3)
            if deltas is None:
                deltas = np.zeros_like(points)
            rows = np.nonzero(np.any(deltas != 0, axis=1) | (np.any(normal_deltas != 0, axis=1)
                                                           if normal_deltas is not None else False))[0]
            shapes.append(BlendShape(name=names[k], offsets=deltas[rows], indices=rows,
                                     normal_offsets=None if normal_deltas is None else normal_deltas[rows],
                                     default_weight=defaults[k]))
    mesh = Mesh(name=gmesh.name or f"mesh_{mesh_index}", points=points, faces=faces, normals=normals,
                uvs=uvs, face_groups=face_grp, group_names=tuple(group_names),
                face_materials=face_mat if materials else None, materials=tuple(materials),
                blend_shapes=tuple(shapes))
    if skin_index is None:
        return mesh, None
    skin_def = doc.skins[skin_index]
    joints = [vertex_sets[k].get("joints") for k in keys]
    weights = [vertex_sets[k].get("weights") for k in keys]
    if any(j is None for j in joints):
        raise rd.error("skinned mesh primitive lacks JOINTS_0/WEIGHTS_0", where)
    width = max(j.shape[1] for j in joints)
    jj = np.concatenate([np.pad(j, ((0, 0), (0, width - j.shape[1]))) for j in joints])
    ww = np.concatenate([np.pad(w, ((0, 0), (0, width - w.shape[1]))) for w in weights])
    skin_joints = np.asarray(skin_def.joints)
    bad = (jj < 0) | (jj >= skin_joints.size)
    if np.any(bad & (ww != 0)):
        v = np.nonzero(np.any(bad & (ww != 0), axis=1))[0]
        message = f"JOINTS index outside the skin's {skin_joints.size} joints"
        if not rd.options.raw:
            raise rd.error(f"{message} at vertices {v[:5].tolist()} ({v.size} in all)", where)
        rd.find("SKIN_JOINT_OUT_OF_RANGE", "error", message, where, v, v.size)
        ww = np.where(bad, 0.0, ww)
    jj = np.where(bad, 0, jj)
    mapped = np.array([node_to_joint[int(n)] for n in skin_joints])[jj]
    if rd.options.raw:
        return mesh, Skin(joint_indices=mapped, weights=ww)
    ww = np.where(ww < 0, 0.0, ww)
    empty = np.nonzero(np.isfinite(ww).all(axis=1) & ~(ww > 0).any(axis=1))[0]
    if empty.size:
        raise rd.error(f"vertices {empty[:5].tolist()} ({empty.size} in all) have no positive weight, so they "
                       f"follow no joint (the spec wants weights summing to 1); `toolkit validate FILE --fix "
                       f"OUT` gives each fully to its first listed joint", where)
    message = weight_sum_problem(ww, 2e-3)
    if message:
        if rd.options.strict:
            raise ReadError(message, path=rd.path, where=where)
        rd.report.append(f"{where}: {message}; normalized")
        log.warning("%s: %s: %s; normalized", rd.path, where, message)
    skin = compact_influences(Skin(joint_indices=mapped, weights=ww), normalize=True)
    return mesh, skin


def _draco_primitive(rd: _Reader, prim: Any, where: str) -> tuple[np.ndarray | None, int | None]:
    """A ``KHR_draco_mesh_compression`` primitive decoded: its attributes' values go to ``rd.decoded``
    under their accessors (converted as their accessors declare, so the reader sees what an uncompressed
    file gives), and the result is its flat triangle indices and the Draco bufferView. ``(None, None)``
    for a primitive without the extension (or with it, not required, and DracoPy missing: its
    accessors then hold uncompressed data as the extension demands)."""
    from . import _draco

    ext = prim.extensions.get(_draco.EXTENSION) if isinstance(prim.extensions, dict) else None
    if ext is None:
        return None, None
    where = f"{where}.extensions.{_draco.EXTENSION}"
    if not _draco.available():
        if _draco.EXTENSION not in (rd.doc.extensionsRequired or []):
            return None, None
        raise _draco.missing_error(rd.path, where)
    names = ext.get("attributes") if isinstance(ext, dict) else None
    view_index = ext.get("bufferView") if isinstance(ext, dict) else None
    views = rd.doc.bufferViews or []
    if not _is_int(view_index) or not 0 <= view_index < len(views) or not isinstance(names, dict):
        raise rd.error("needs a bufferView that exists and an attributes object", where)
    view = views[view_index]
    start = view.byteOffset or 0
    if prim.targets and not _draco_keeps_vertex_order(rd.buffers[view.buffer][start:start + view.byteLength]):
        raise rd.error("a Draco-compressed primitive with morph targets is supported only with Draco's "
                       "sequential encoding (edgebreaker reorders the vertices, the extension leaves the "
                       "targets in the original order)", where)
    counts = [rd.doc.accessors[i].count for n, i in prim.attributes.__dict__.items()
              if n in names and _is_int(i) and 0 <= i < len(rd.doc.accessors or [])]
    index_count = None
    if _is_int(prim.indices) and 0 <= prim.indices < len(rd.doc.accessors or []):
        index_count = rd.doc.accessors[prim.indices].count
        if index_count % 3:
            raise rd.error(f"{index_count} indices is not a multiple of 3", where)
    mesh = _draco.decode(memoryview(rd.buffers[view.buffer])[start:start + view.byteLength], rd.path, where,
                         points=max(counts, default=0), faces=None if index_count is None else index_count // 3)
    decoded: dict[int, np.ndarray] = {}
    for name, index in prim.attributes.__dict__.items():
        if index is None or name not in names:
            continue  # an attribute the extension leaves uncompressed is read from its bufferView
        uid = names[name]
        if not _is_int(uid) or uid not in mesh.attributes:
            raise rd.error(f"{name}: the Draco data has no attribute with id {uid!r}", where)
        decoded[index] = _draco_values(rd, index, mesh.attributes[uid], f"{name} (Draco attribute {uid})", where)
    faces = mesh.faces.reshape(-1)
    if prim.indices is not None:   # read back through _int_accessor, which checks they are unsigned
        decoded[prim.indices] = _draco_values(rd, prim.indices, faces.reshape(-1, 1), "indices", where)
    _renormalize_draco_weights(prim, names, decoded)
    rd.decoded = decoded
    return faces, view_index


def _note_dropped_attributes(rd: _Reader, gmesh: Any, where: str) -> None:
    """A warning (and a report line) naming the vertex attributes of a mesh that the canonical model does not
    hold, so a conversion drops them: ``TEXCOORD_1`` and up (a second UV set) and ``COLOR_n`` (vertex colors;
    Blender writes its color attributes so)."""
    dropped: set[str] = set()
    for prim in gmesh.primitives or []:
        for name, index in prim.attributes.__dict__.items():
            if index is not None and (name.startswith("COLOR_") or
                                      (name.startswith("TEXCOORD_") and name != "TEXCOORD_0")):
                dropped.add(name)
    if dropped:
        note = (f"{where} ({gmesh.name or 'unnamed'}): {', '.join(sorted(dropped))} not kept (the toolkit holds "
                f"one UV set and no vertex colors)")
        rd.report.append(note)
        log.warning("%s: %s", rd.path, note)


def _draco_keeps_vertex_order(data: Any) -> bool:
    """Whether a Draco buffer uses the sequential mesh encoding, which keeps the vertices in their order (the
    header counts are checked against the accessors when decoding). Blender's and glTF-Transform's
    encoders choose it for primitives with morph targets, whose uncompressed targets rely on that order."""
    from . import _draco
    try:
        header = _draco.header_counts(bytes(data))
    except ValueError:
        return True   # not a Draco header: decoding reports that error
    return header is not None and header[1] == 0


#: The largest weight-sum error that is taken as Draco's quantization of weights summing to 1: 4 weights of
#: 8 bits (the coarsest quantization Blender's exporter offers) are off by at most 4 * 0.5 / 255 = 0.0078.
DRACO_WEIGHT_QUANTIZATION = 0.01


def _renormalize_draco_weights(prim: Any, names: dict[str, Any], decoded: dict[int, np.ndarray]) -> None:
    """Draco-decoded ``WEIGHTS_n`` rows scaled to sum to 1, in ``decoded`` (accessor index -> (N, 4) values).

    Draco quantizes generic attributes (Blender's exporter: 12 bits by default), so weights that summed to 1
    decode to sums such as 1.00012: a compression loss, not the author's weights, and Blender's own armature
    deform normalizes them. Only when every weight set of the primitive is Draco-compressed, and only rows
    whose sum is within :data:`DRACO_WEIGHT_QUANTIZATION` of 1 (others stay as stored, for ``validate``)."""
    attrs = prim.attributes.__dict__
    sets = [attrs.get(f"WEIGHTS_{n}") for n in range(8) if attrs.get(f"WEIGHTS_{n}") is not None]
    if not sets or not all(f"WEIGHTS_{n}" in names and index in decoded for n, index in enumerate(sets)):
        return
    values = [decoded[index] for index in sets]
    if not all(v.dtype.kind == "f" and v.ndim == 2 for v in values):
        return
    total = np.sum([v.sum(axis=1) for v in values], axis=0)
    fix = (total > 0) & (np.abs(total - 1.0) <= DRACO_WEIGHT_QUANTIZATION)
    scale = np.where(fix, 1.0 / np.where(total > 0, total, 1.0), 1.0)
    for index, v in zip(sets, values):
        decoded[index] = v * scale[:, None]


def _draco_values(rd: _Reader, index: int, values: np.ndarray, what: str, where: str) -> np.ndarray:
    """Decoded Draco values as :meth:`_Reader.accessor` gives accessor ``index``'s: its count, width and
    componentType are checked, normalized integers scaled to 0..1, others float64 or int64."""
    if not _is_int(index) or not 0 <= index < len(rd.doc.accessors or []):
        raise rd.error(f"{what}: no such accessor {index!r}", where)
    acc = rd.doc.accessors[index]
    if acc.componentType not in _COMPONENT or acc.type not in _WIDTH:
        raise rd.error(f"{what}: accessor {index} has componentType {acc.componentType!r} and type "
                       f"{acc.type!r}", where)
    dtype = np.dtype(_COMPONENT[acc.componentType])
    shape = (acc.count, _WIDTH[acc.type])
    if values.shape != shape:
        raise rd.error(f"{what}: decoded {values.shape[0]} values of {values.shape[1]} components, accessor "
                       f"{index} declares {shape[0]} of {shape[1]}", where)
    if dtype.kind == "i" or dtype.kind == "u":
        if values.dtype.kind == "f" and not np.all(np.isfinite(values) & (values == np.round(values))):
            raise rd.error(f"{what}: decoded non-integer values for integer accessor {index}", where)
        info = np.iinfo(dtype)
        if values.size and (values.min() < info.min or values.max() > info.max):
            raise rd.error(f"{what}: decoded values {values.min()}..{values.max()} do not fit accessor {index}'s "
                           f"{dtype.name}", where)
    return _widened(values, dtype, bool(acc.normalized))


def _target_attributes(prim: pygltflib.Primitive) -> tuple[tuple[int | None, int | None], ...]:
    """(POSITION, NORMAL) accessor indices of a primitive's morph targets."""
    out = []
    for target in prim.targets or []:
        get = target.get if isinstance(target, dict) else (lambda name, t=target: getattr(t, name, None))
        out.append((get("POSITION"), get("NORMAL")))
    return tuple(out)


def _read_image(rd: _Reader, texture_index: int) -> bytes | None:
    """A texture's image bytes (buffer view, data URI or a file beside the glTF); None if unusable."""
    try:
        source = rd.doc.textures[texture_index].source
        image = rd.doc.images[source]
    except (IndexError, TypeError):
        rd.report.append(f"textures[{texture_index}]: no such texture or image; ignored")
        return None
    where = f"images[{source}]"
    if image.bufferView is not None:
        view = rd.doc.bufferViews[image.bufferView]
        data = rd.buffers[view.buffer]
        start = view.byteOffset or 0
        if start + view.byteLength > len(data):
            raise rd.error("image bufferView reaches past its buffer", where)
        return bytes(data[start:start + view.byteLength])
    if image.uri and image.uri.startswith("data:"):
        head, _, payload = image.uri.partition(",")
        try:
            import base64

            return base64.b64decode(payload, validate=True) if ";base64" in head else None
        except ValueError as exc:
            raise rd.error(f"invalid base64 in image data URI ({exc})", where) from exc
    if image.uri:
        return _external(rd.path, image.uri, where)
    return None


def _read_material(rd: _Reader, index: int) -> Material:
    mat = rd.doc.materials[index]
    pbr = mat.pbrMetallicRoughness
    color = tuple(pbr.baseColorFactor) if pbr and pbr.baseColorFactor else (1.0, 1.0, 1.0, 1.0)
    image = None
    if pbr and pbr.baseColorTexture is not None and pbr.baseColorTexture.index is not None:
        image = _read_image(rd, pbr.baseColorTexture.index)
        if image is not None and not (image[:8] == b"\x89PNG\r\n\x1a\n" or image[:3] == b"\xff\xd8\xff"):
            rd.report.append(f"materials[{index}]: base color texture is neither PNG nor JPEG; ignored")
            image = None
    return Material(name=mat.name or f"material_{index}", base_color=color, base_color_image=image,
                    metallic=float(pbr.metallicFactor if pbr and pbr.metallicFactor is not None else 1.0),
                    roughness=float(pbr.roughnessFactor if pbr and pbr.roughnessFactor is not None else 1.0))


class _Channel:
    def __init__(self, sampler: int, target: Any) -> None:
        self.sampler, self.target = sampler, target


class _MergedAnimation:
    """Several glTF animations read as one: their samplers end to end, channels re-indexed."""

    def __init__(self, animations: list) -> None:
        self.name, self.extras = None, None
        self.samplers: list = []
        self.channels: list = []
        for anim in animations:
            base = len(self.samplers)
            self.samplers.extend(anim.samplers or [])
            self.channels.extend(_Channel(base + ch.sampler, ch.target) for ch in anim.channels or [])


def _merged_animations(rd: _Reader, animations: list) -> list[tuple[int, Any]]:
    """The animations to read as clips, with their indices. Exporters such as COLLADA2GLTF (Khronos'
    CesiumMan, RiggedFigure) write each node's channels as an unnamed animation of its own, meant to play
    together; read one by one, every clip would move a single joint. Unnamed animations whose channels
    target disjoint (node, path) pairs are therefore one clip; named ones (takes: Fox's Survey, Walk, Run)
    or overlapping ones stay separate."""
    if len(animations) < 2 or any(a.name for a in animations) or \
            any(isinstance(a.extras, dict) and a.extras.get("fps") for a in animations):
        return list(enumerate(animations))
    seen: set[tuple[Any, Any]] = set()
    for anim in animations:
        count = len(anim.samplers or [])
        if any(not _is_int(ch.sampler) or not 0 <= ch.sampler < count for ch in anim.channels or []):
            return list(enumerate(animations))  # a bad sampler index is reported against its own animation
        targets = {(ch.target.node, ch.target.path) for ch in anim.channels or [] if ch.target is not None}
        if targets & seen:
            return list(enumerate(animations))
        seen |= targets
    rd.report.append(f"{len(animations)} unnamed animations over distinct nodes are read as one clip "
                     f"(an exporter's one-animation-per-node layout)")
    return [(0, _MergedAnimation(animations))]


def _rest_trs(rd: _Reader, joints: list[int], local: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The joints' rest translation (J, 3), rotation quaternion (J, 4, x y z w) and scale (J, 3) that a
    clip's unanimated channels keep: the nodes' own TRS properties as written, not a decomposition of
    their matrices. A matrix with a reflection (a negative scale) decomposes into a rotation and scale
    that compose to it but put the negative sign on another axis; an animated rotation combined with
    that scale mirrors the joint the wrong way. ``local`` is indexed by node; a node given as a
    ``matrix`` (which no channel may animate) is decomposed."""
    t, r, s = decompose_trs(np.array([local[n] for n in joints]))
    for k, n in enumerate(joints):
        node = rd.doc.nodes[n]
        if node.matrix is not None and len(node.matrix) == 16:
            continue
        t[k] = node.translation if node.translation is not None else (0.0, 0.0, 0.0)
        s[k] = node.scale if node.scale is not None else (1.0, 1.0, 1.0)
        q = np.asarray(node.rotation if node.rotation is not None else (0.0, 0.0, 0.0, 1.0), dtype=np.float64)
        r[k] = q / np.linalg.norm(q) if np.linalg.norm(q) > 0 else (0.0, 0.0, 0.0, 1.0)
    return t, r, s


def _read_animation(rd: _Reader, a_index: int, anim: pygltflib.Animation, joints: list[int],
                    local: np.ndarray, skeleton: Skeleton, top_parent: dict[int, np.ndarray],
                    shape_meshes: dict[int, Mesh] | None = None) -> Animation | None:
    where = f"animations[{a_index}]"
    node_to_joint = {n: k for k, n in enumerate(joints)}
    shape_meshes = shape_meshes or {}
    channels = []
    for c_index, ch in enumerate(anim.channels):
        target = ch.target
        if target is not None and target.path == "weights":
            if target.node not in shape_meshes:
                rd.report.append(f"{where}: channel {c_index} animates the weights of node {target.node}, "
                                 f"which has no morph targets; ignored")
                continue
        elif target is None or target.node not in node_to_joint or target.path not in ("rotation", "translation", "scale"):
            continue
        sampler = anim.samplers[ch.sampler]
        keys = rd.accessor(sampler.input)[:, 0]
        values = rd.accessor(sampler.output)
        interp = sampler.interpolation or "LINEAR"
        expected = keys.size * (3 if interp == "CUBICSPLINE" else 1)
        if target.path == "weights":
            width = len(shape_meshes[target.node].blend_shapes)
            if values.size != expected * width:
                raise rd.error(f"sampler {ch.sampler} has {values.size} weights for {keys.size} keys of "
                               f"{width} morph targets", where)
            values = values.reshape(expected, width)
        if values.shape[0] != expected:
            raise rd.error(f"sampler {ch.sampler} has {values.shape[0]} outputs for {keys.size} keys",
                           where)
        width = {"rotation": 4, "translation": 3, "scale": 3}.get(target.path)
        if width is not None and values.shape[1] != width:
            raise rd.error(f"channel {c_index} animates {target.path} with sampler {ch.sampler}, whose output "
                           f"has {values.shape[1]} components per key; {target.path} needs "
                           f"{'VEC4 (quaternions)' if width == 4 else 'VEC3'}", where)
        problem = None
        if not (np.all(np.isfinite(keys)) and np.all(np.isfinite(values))):
            problem = ("ANIM_NOT_FINITE", f"sampler {ch.sampler} holds NaN or infinite values")
        elif np.any(np.diff(keys) <= 0):
            problem = ("ANIM_TIMES_NOT_INCREASING", f"sampler {ch.sampler} input times do not increase strictly")
        if problem is not None:
            if not rd.options.raw:
                raise rd.error(problem[1], where)
            rd.find(problem[0], "error", problem[1], where)
            return None
        if rd.options.raw and target.path == "rotation":
            # CUBICSPLINE outputs interleave in-tangent, value, out-tangent: only the values are rotations.
            norms = np.linalg.norm(values[1::3] if interp == "CUBICSPLINE" else values, axis=1)
            off = np.nonzero(np.abs(norms - 1.0) > 2e-3)[0]
            if off.size:
                rd.find("ANIM_QUAT_NOT_UNIT", "error", f"sampler {ch.sampler}: rotation quaternions are not unit "
                        f"length (norms {norms.min():.4g}..{norms.max():.4g}; keys listed)", where, off, off.size)
        channels.append((node_to_joint.get(target.node, target.node), target.path, keys, values, interp))
    if not channels:
        return None
    extras = anim.extras if isinstance(anim.extras, dict) else {}
    fps = rd.options.fps or extras.get("fps") or key_rate([c[2] for c in channels])
    if not isinstance(fps, (int, float)) or isinstance(fps, bool) or not 0 < fps <= 1000:
        raise rd.error(f"extras.fps must be a number of frames per second in 0..1000, got {fps!r}", where)
    fps = float(fps)
    key_sets = {c[2].tobytes() for c in channels}
    if rd.options.fps is None and len(key_sets) == 1 and all(c[4] == "LINEAR" for c in channels):
        times = channels[0][2].astype(np.float64)
        # Float32 key times written on a frame grid come back exactly on it.
        frames = np.round(times * fps)
        if np.all(np.abs(times * fps - frames) < 1e-4):
            times = frames / fps
    else:
        start = min(c[2][0] for c in channels)
        stop = max(c[2][-1] for c in channels)
        check_frames(start, stop, fps, path=rd.path, where=where)
        count = int(np.floor((stop - start) * fps + 1e-6)) + 1
        times = start + np.arange(count) / fps
        if stop - times[-1] > 1e-6:
            times = np.append(times, stop)
    rest_t, rest_r, rest_s = _rest_trs(rd, joints, local)
    frames = times.size
    tra = np.broadcast_to(rest_t, (frames,) + rest_t.shape).copy()
    rot = np.broadcast_to(rest_r, (frames,) + rest_r.shape).copy()
    scl = np.broadcast_to(rest_s, (frames,) + rest_s.shape).copy()
    shape_names: list[str] = []
    shape_weights: list[np.ndarray] = []
    for j, path, keys, values, interp in channels:
        sampled = _sample(times, keys, values, interp, path == "rotation")
        if path == "weights":
            for s, shape in enumerate(shape_meshes[j].blend_shapes):
                if shape.name in shape_names:  # two meshes, one channel name: the later one wins
                    shape_weights[shape_names.index(shape.name)] = sampled[:, s]
                else:
                    shape_names.append(shape.name)
                    shape_weights.append(sampled[:, s])
            continue
        {"rotation": rot, "translation": tra, "scale": scl}[path][:, j] = sampled
    for j, parent_world in top_parent.items():
        if not np.allclose(parent_world, np.eye(4)):
            m = parent_world[None] @ compose_trs(tra[:, j], rot[:, j], scl[:, j])
            tra[:, j], rot[:, j], scl[:, j] = decompose_trs(m)
    return Animation(name=anim.name or f"animation_{a_index}", fps=fps, times=times,
                     rotations=make_sign_continuous(rot, axis=0), translations=tra, scales=scl,
                     blend_shape_names=tuple(shape_names),
                     blend_shape_weights=np.stack(shape_weights, axis=1) if shape_weights else None)


def read(path: str | Path, *, fps: float | None = None, strict: bool = False, raw: bool = False,
         **_: Any) -> Asset:
    """Read a ``.gltf`` or ``.glb`` file into an :class:`Asset` (``raw``: see :class:`GltfReadOptions`)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_BUFFER_BYTES:
            raise ReadError(f"file is larger than {MAX_BUFFER_BYTES} bytes", path=path)
        data = path.read_bytes()
    except OSError as exc:
        raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    return from_bytes(data, path, GltfReadOptions(fps=fps, strict=strict, raw=raw))


register_format("gltf", (".gltf", ".glb"), reader=read, writer=write)
