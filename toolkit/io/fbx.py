"""Autodesk FBX (binary and ASCII, 6.1 to 7.7), read through ufbx; reading only.

Writing FBX needs Autodesk's proprietary SDK, so the toolkit does not write it.

ufbx (the Python bindings of the ufbx C library) parses the file and does the
FBX-specific evaluation at the border: the scene's unit and axis system is
converted to the toolkit's (meters, +Y up, right-handed) with
``space_conversion=MODIFY_GEOMETRY``; pre/post-rotations, rotation and scaling
pivots and offsets are folded into each node's local transform; segment scale
compensation (Maya's "inherit type") is compensated so a plain
``world = parent_world @ local`` hierarchy reproduces it; geometric transforms
are baked into the vertices. Animation is sampled with ufbx's own evaluator
(``evaluate_transform``) at the file's frame rate or ``fps``.

What the model gets:

- joints: every node that is a bone (``LimbNode``) or a skin cluster's link,
  closed under "lies between two joints"; non-joint ancestors (an armature
  object, the conversion root) are folded into the roots' transforms;
- meshes: triangulated (fan), split per distinct (position, normal, UV)
  corner, with materials (diffuse/base color and its texture: embedded bytes,
  or a file resolved inside the FBX file's folder only);
- skins: clusters' weights and bind matrices (``bind_world`` from each
  cluster's link matrix at bind time, ``geom_bind`` from its mesh matrix);
- blend shapes: each blend channel becomes a :class:`~toolkit.model.BlendShape`
  (its last keyframe the full shape, earlier ones in-betweens at their target
  weights, the channel's static weight its default), and every clip carries the
  channels' weights sampled like the joints;
- every animation stack (take) becomes a clip, or only ``clip`` (name or index).

Bindings note: ufbx 0.0.5 (the release on PyPI) returns its cached element
wrappers as borrowed references from some accessors (list items among them),
so a wrapper fetched twice is freed while the cache still points at it, and
the process crashes later (in the garbage collector, which walks that cache);
releasing a buffer (a numpy copy of a vertex list) also drops one reference
too many on the list, which :func:`_array` makes up for.
:class:`_Elements` takes extra references on every element this module
fetches; the wrappers (a few dozen bytes each) then live until the process
ends, which is harmless, while ``Scene.free`` releases the scene's memory
before :func:`read` returns. Every value is copied into
numpy/Python objects first, and no element is touched after the free.
"""
from __future__ import annotations

import ctypes
import gc
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..ops.mapping import canonicalize_names
from ..conventions import DEFAULT_FPS
from ..errors import MissingDependencyError, ReadError, UsageError
from ..limits import limit
from ..model.skeleton import unique_names
from ..model import Animation, Asset, BlendShape, Material, Mesh, Skeleton, Skin
from ..model.blendshape import Inbetween
from ..ops.geometry import triangulate_polygons, unit_normals, vertex_normals
from ..ops.weights import compact_influences, weight_sum_problem
from ..transforms import compose_trs, decompose_trs, invert_affine, make_sign_continuous
from . import _child, register_format

log = logging.getLogger(__name__)

#: Largest FBX file accepted (bytes).
MAX_FBX_BYTES = 2 * 1024 ** 3
#: Largest number of scene nodes accepted from one file.
MAX_FBX_NODES = 200_000
#: Largest number of samples (frames x animated nodes) taken from one file.
MAX_FBX_SAMPLES = 50_000_000
#: Image files a texture may name (others are ignored: the writers embed PNG/JPEG only).
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def _ufbx():
    try:
        import ufbx
    except ImportError as exc:  # pragma: no cover - ufbx is a dependency
        raise MissingDependencyError("reading FBX needs the 'ufbx' package (pip install ufbx)") from exc
    return ufbx


_incref = ctypes.pythonapi.Py_IncRef
_incref.argtypes = [ctypes.py_object]
_incref.restype = None


class _Elements:
    """Takes the reference ufbx 0.0.5 forgets on each element it returns (see the module's note)."""

    def __call__(self, obj):
        if obj is not None:
            # One reference for the fetch the bindings did not count, one so that no wrapper is ever
            # freed while the scene's cache (which the garbage collector walks) still points at it.
            _incref(obj)
            _incref(obj)
        return obj

    def each(self, elements) -> list:
        return [self(e) for e in elements]


def _matrix(m) -> np.ndarray:
    """A ufbx ``Matrix`` (four column Vec3s) as a 4x4 column-vector matrix."""
    out = np.eye(4)
    out[:3, :] = np.array([tuple(m.c0), tuple(m.c1), tuple(m.c2), tuple(m.c3)], dtype=np.float64).T
    return out


def _array(values, dtype, width: int | None = None) -> np.ndarray:
    """A copy of a ufbx list (buffer protocol) as a numpy array, so nothing points into the scene."""
    if len(values) == 0:
        return np.zeros((0,) if width is None else (0, width), dtype=dtype)
    try:
        view = memoryview(values)
    except TypeError:  # a list without the buffer protocol: numpy reads it item by item
        out = np.array(values, dtype=dtype)
        return out.reshape(-1) if width is None else out.reshape(-1, width)
    try:
        out = np.array(view, dtype=dtype, copy=True)
    finally:
        _incref(values)  # releasing a ufbx 0.0.5 buffer drops one reference too many on its list
        view.release()
    return out.reshape(-1) if width is None else out.reshape(-1, width)


def _load(path: Path, ufbx):
    opts = dict(target_axes=ufbx.axes_right_handed_y_up, target_unit_meters=1.0,
                space_conversion=ufbx.SpaceConversion.MODIFY_GEOMETRY,
                geometry_transform_handling=ufbx.GeometryTransformHandling.MODIFY_GEOMETRY,
                inherit_mode_handling=ufbx.InheritModeHandling.COMPENSATE,
                pivot_handling=ufbx.PivotHandling.RETAIN,
                generate_missing_normals=True, load_external_files=False, ignore_missing_external_files=True,
                clean_skin_weights=True, index_error_handling=ufbx.IndexErrorHandling.CLAMP,
                unicode_error_handling=ufbx.UnicodeErrorHandling.REPLACEMENT_CHARACTER,
                node_depth_limit=4096)
    try:
        return ufbx.load_file(str(path), **opts)
    except ufbx.UfbxError as exc:
        kind = type(exc).__name__.removesuffix("Error")
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else kind
        raise ReadError(f"not a readable FBX file ({kind}: {detail})", path=path) from None


class _Reader:
    """Copies what the model needs out of one ufbx scene."""

    def __init__(self, scene, path: Path, fps: float | None, clip: str | int | None, strict: bool) -> None:
        self.scene = scene
        self.path = path
        self.fps_option = fps
        self.clip = clip
        self.strict = strict
        self.report: list[str] = []
        self.el = _Elements()

    def warn(self, message: str) -> None:
        self.report.append(message)
        log.warning("%s: %s", self.path, message)

    # -- hierarchy ---------------------------------------------------------------------------------
    def nodes(self) -> None:
        el = self.el
        nodes = el.each(self.scene.nodes)
        if len(nodes) > MAX_FBX_NODES:
            raise ReadError(f"{len(nodes)} nodes is more than the limit of {MAX_FBX_NODES}", path=self.path)
        self.node_list = nodes
        self.index = {n.element_id: i for i, n in enumerate(nodes)}
        parents = [el(n.parent) for n in nodes]
        self.parent = np.array([-1 if p is None else self.index.get(p.element_id, -1) for p in parents],
                               dtype=np.int64).reshape(-1)
        del parents
        self.is_root = np.array([n.is_root for n in nodes])
        self.names = [n.name for n in nodes]
        self.node_to_world = np.array([_matrix(n.node_to_world) for n in nodes])
        self.node_to_parent = np.array([_matrix(n.node_to_parent) for n in nodes])
        self.geometry_to_world = np.array([_matrix(n.geometry_to_world) for n in nodes])

    def joints(self, clusters: list) -> list[int]:
        joint_set = {i for i, n in enumerate(self.node_list) if self.el(n.bone) is not None and not self.is_root[i]}
        for cluster in clusters:
            if cluster["bone"] is not None:
                joint_set.add(cluster["bone"])
        for j in list(joint_set):  # close under "lies between two joints"
            chain, p = [], self.parent[j]
            while p >= 0 and not self.is_root[p]:
                chain.append(int(p))
                if p in joint_set:
                    joint_set.update(chain)
                    break
                p = self.parent[p]
        # Parents first, in the file's node order otherwise (ufbx lists parents before children).
        order, placed = [], set()
        pending = sorted(joint_set)
        while pending:
            rest = []
            for j in pending:
                p = int(self.parent[j])
                if p in joint_set and p not in placed:
                    rest.append(j)
                else:
                    order.append(j)
                    placed.add(j)
            if len(rest) == len(pending):
                raise ReadError("the node hierarchy has a cycle", path=self.path)
            pending = rest
        return order

    # -- geometry ----------------------------------------------------------------------------------
    def mesh(self, node_index: int, node, mesh, mesh_number: int) -> dict | None:
        where = f"mesh {mesh.name or node.name!r}"
        if mesh.num_vertices > limit("vertices"):
            raise ReadError(f"{mesh.num_vertices} vertices is more than the limit of {limit('vertices')} "
                            f"(set TOOLKIT_MAX_VERTICES to raise it)", path=self.path, where=where)
        faces = _array(mesh.faces, np.int64, 2)
        if faces.shape[0] == 0:
            self.warn(f"{where}: no faces; skipped")
            return None
        positions = _array(mesh.vertices, np.float64, 3)
        corner_vertex = _array(mesh.vertex_indices, np.int64)
        keep = faces[:, 1] >= 3
        if not np.all(keep):
            self.warn(f"{where}: {int((~keep).sum())} point or line faces skipped")
        counts = faces[keep, 1]
        starts = faces[keep, 0]
        corner_ids = np.repeat(starts - np.cumsum(np.concatenate([[0], counts[:-1]])), counts) + np.arange(counts.sum())
        if corner_ids.size and (corner_ids.max() >= corner_vertex.size):
            raise ReadError("faces reach past the index list", path=self.path, where=where)
        columns = [corner_vertex[corner_ids]]
        normals = uvs = None
        if mesh.vertex_normal.exists:
            normals = _array(mesh.vertex_normal.values, np.float64, 3)
            columns.append(_array(mesh.vertex_normal.indices, np.int64)[corner_ids])
        if mesh.vertex_uv.exists:
            uvs = _array(mesh.vertex_uv.values, np.float64, 2)
            columns.append(_array(mesh.vertex_uv.indices, np.int64)[corner_ids])
        # One integer per distinct (position, normal, UV) corner: np.unique on scalars, not rows.
        radix = [int(c.max(initial=0)) + 1 for c in columns]
        if float(np.prod(radix, dtype=np.float64)) < 2.0 ** 62:
            key = columns[0].copy()
            for column, base in zip(columns[1:], radix[1:]):
                key = key * base + column
            _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
            unique = np.stack([c[first] for c in columns], axis=1)
        else:
            unique, first, inverse = np.unique(np.stack(columns, axis=1), axis=0, return_index=True,
                                               return_inverse=True)
        inverse = inverse.reshape(-1)
        tris, corners, polygon = triangulate_polygons(counts, inverse)
        src = unique[:, 0]
        points = positions[src]
        vn = unit_normals(normals[unique[:, 1]]) if normals is not None else None
        uv = uvs[unique[:, 2 if normals is not None else 1]] if uvs is not None else None
        # Materials: per face, then per triangle.
        materials = [self.material(m) for m in self.el.each(mesh.materials)]
        face_mat = None
        if materials:
            per_face = _array(mesh.face_material, np.int64)
            per_face = per_face[keep] if per_face.size == faces.shape[0] else np.zeros(counts.size, np.int64)
            face_mat = np.clip(per_face[polygon], 0, len(materials) - 1)
        shapes = self.blend_shapes(mesh, src, where)
        return {"node": node_index, "name": mesh.name or node.name or f"mesh_{mesh_number}", "points": points,
                "blend_shapes": shapes,
                "faces": tris, "normals": vn, "uvs": uv, "face_materials": face_mat, "materials": materials,
                "source_vertex": src, "source_count": positions.shape[0], "skin": self.skin(mesh, where),
                "where": where}

    def blend_shapes(self, mesh, src: np.ndarray, where: str) -> list[dict]:
        """Each blend channel as the model's shape on the split vertices: its full shape (the last
        keyframe), the in-between shapes before it, and its static weight; the channel element is kept
        for sampling its weight animation."""
        count = int(src.max(initial=-1)) + 1
        shapes, names = [], set()
        for deformer in self.el.each(mesh.blend_deformers):
            for channel in self.el.each(deformer.channels):
                keys = []
                for key in list(channel.keyframes):
                    shape = self.el(key.shape)
                    verts = _array(shape.offset_vertices, np.int64)
                    delta = _array(shape.position_offsets, np.float64, 3)
                    weights = _array(shape.offset_weights, np.float64)
                    if weights.size == verts.size:
                        delta = delta * weights[:, None]
                    dense = np.zeros((count, 3))
                    ok = (verts >= 0) & (verts < count)
                    np.add.at(dense, verts[ok], delta[ok])
                    keys.append((float(key.target_weight), dense[src]))
                if not keys:
                    continue
                keys.sort(key=lambda k: k[0])
                full_weight, full = keys[-1]
                if not np.isfinite(full_weight) or full_weight <= 0:
                    self.warn(f"{where}: blend channel {channel.name!r} has no positive target weight; skipped")
                    continue
                touched = np.nonzero(np.any(np.stack([k[1] for k in keys]) != 0, axis=(0, 2)))[0]
                name = channel.name or f"shape_{len(shapes)}"
                while name in names:
                    name += "_"
                names.add(name)
                shapes.append({"name": name, "channel": channel, "indices": touched, "offsets": full[touched],
                               "inbetweens": [(w / full_weight, d[touched]) for w, d in keys[:-1]],
                               "default_weight": float(channel.weight)})
        return shapes

    def material(self, mat) -> Material:
        name = mat.name or "material"
        color = (0.8, 0.8, 0.8, 1.0)
        maps = [mat.pbr.base_color, mat.fbx.diffuse_color]
        for m in maps:
            if m.has_value:
                v = tuple(m.value_vec4)
                color = (v[0], v[1], v[2], 1.0)
                break
        factor = mat.fbx.diffuse_factor
        if not mat.pbr.base_color.has_value and factor.has_value:
            f = float(tuple(factor.value_vec4)[0])
            if 0.0 <= f <= 1.0:
                color = (color[0] * f, color[1] * f, color[2] * f, 1.0)
        texture = None
        for m in maps:
            texture = self.el(m.texture)
            if texture is not None:
                break
        image, texture_path = None, None
        if texture is not None:
            image, texture_path = self.texture(texture, name)
        metallic = mat.pbr.metalness
        roughness = mat.pbr.roughness
        return Material(name=name, base_color=tuple(float(np.clip(c, 0.0, 1.0)) for c in color),
                        base_color_image=image, base_color_texture=texture_path,
                        metallic=float(np.clip(tuple(metallic.value_vec4)[0], 0, 1)) if metallic.has_value else 0.0,
                        roughness=float(np.clip(tuple(roughness.value_vec4)[0], 0, 1)) if roughness.has_value else 0.7)

    def texture(self, texture, material: str) -> tuple[bytes | None, str | None]:
        """Embedded image bytes, or a file inside the FBX's folder (by its relative name, then its base name)."""
        content = bytes(texture.content) if texture.content else b""
        if content:
            if content[:8] == b"\x89PNG\r\n\x1a\n" or content[:3] == b"\xff\xd8\xff":
                return content, None
            self.warn(f"material {material!r}: embedded texture is neither PNG nor JPEG; ignored")
            return None, None
        folder = self.path.resolve().parent
        names = [texture.relative_filename, texture.filename, texture.absolute_filename]
        for raw in names:
            if not raw:
                continue
            raw = raw.replace("\\", "/")
            for candidate in (raw, raw.rsplit("/", 1)[-1]):
                if Path(candidate).is_absolute() and candidate != raw.rsplit("/", 1)[-1]:
                    continue
                try:
                    target = (folder / candidate).resolve()
                except (OSError, RuntimeError, ValueError):
                    continue
                if not target.is_relative_to(folder):
                    continue  # a texture outside the file's folder is never read
                if target.is_file():
                    if target.suffix.lower() not in _IMAGE_SUFFIXES:
                        self.warn(f"material {material!r}: texture {candidate} is not PNG or JPEG; ignored")
                        return None, None
                    return None, str(target.relative_to(folder))
        shown = next((n for n in names if n), "")
        self.warn(f"material {material!r}: texture {shown!r} not found in {folder}; using the base color only")
        return None, None

    def skin(self, mesh, where: str) -> dict | None:
        deformers = self.el.each(mesh.skin_deformers)
        if not deformers:
            return None
        if len(deformers) > 1:
            self.warn(f"{where}: {len(deformers)} skin deformers; only the first is read")
        clusters = []
        for cluster in self.el.each(deformers[0].clusters):
            bone = self.el(cluster.bone_node)
            clusters.append({"bone": None if bone is None else self.index.get(bone.element_id),
                             "name": cluster.name,
                             "vertices": _array(cluster.vertices, np.int64),
                             "weights": _array(cluster.weights, np.float64),
                             "bind_to_world": _matrix(cluster.bind_to_world),
                             "geometry_to_bone": _matrix(cluster.geometry_to_bone)})
        return {"clusters": clusters}

    # -- animation ---------------------------------------------------------------------------------
    def stacks(self) -> list[tuple[str, Any, float, float]]:
        stacks = [(s.name or f"take_{i}", s.anim, float(s.time_begin), float(s.time_end))
                  for i, s in enumerate(self.el.each(self.scene.anim_stacks))]
        if self.clip is None:
            return stacks
        names = [s[0] for s in stacks]
        if isinstance(self.clip, int) or (isinstance(self.clip, str) and self.clip.isdigit()):
            k = int(self.clip)
            if not 0 <= k < len(stacks):
                raise UsageError(f"--clip {k}: the file has {len(stacks)} animation stacks "
                                 f"({', '.join(names) or 'none'})", path=self.path)
            return [stacks[k]]
        if self.clip not in names:
            raise UsageError(f"--clip {self.clip!r}: no such animation stack; stacks are "
                             f"{', '.join(names) or 'none'}", path=self.path)
        return [stacks[names.index(self.clip)]]

    def sample(self, ufbx, anim, nodes: list[int], times: np.ndarray) -> np.ndarray:
        """Local matrices of ``nodes`` at ``times`` through ufbx's evaluator, shape (F, N, 4, 4)."""
        if times.size * max(len(nodes), 1) > MAX_FBX_SAMPLES:
            raise ReadError(f"{times.size} frames of {len(nodes)} nodes is more than the limit of "
                            f"{MAX_FBX_SAMPLES} samples (use a lower --fps)", path=self.path)
        evaluate = ufbx.evaluate_transform
        trs = np.empty((times.size, len(nodes), 10))
        node_objs = [self.node_list[n] for n in nodes]
        for f, t in enumerate(times.tolist()):
            row = trs[f]
            for k, node in enumerate(node_objs):
                x = evaluate(anim, node, t)
                row[k, 0:3] = tuple(x.translation)
                row[k, 3:7] = tuple(x.rotation)
                row[k, 7:10] = tuple(x.scale)
        return compose_trs(trs[..., 0:3], trs[..., 3:7], trs[..., 7:10])


def _frame_times(begin: float, end: float, fps: float) -> np.ndarray:
    count = int(np.floor((end - begin) * fps + 1e-6)) + 1
    if count > limit("frames"):
        raise ReadError(f"{count} frames is more than the limit of {limit('frames')} (set TOOLKIT_MAX_FRAMES "
                        f"to raise it)")
    return begin + np.arange(max(count, 1)) / fps


def _build(rd: _Reader, ufbx) -> Asset:
    scene = rd.scene
    settings = scene.settings
    source_units = float(settings.unit_meters)
    up = settings.axes.up.name
    file_fps = float(settings.frames_per_second) if settings.frames_per_second > 0 else DEFAULT_FPS
    rd.nodes()
    mesh_data = []
    for i, node in enumerate(rd.node_list):
        mesh = rd.el(node.mesh)
        if mesh is None:
            continue
        data = rd.mesh(i, node, mesh, len(mesh_data))
        if data is not None:
            mesh_data.append(data)
    clusters = [c for d in mesh_data if d["skin"] for c in d["skin"]["clusters"]]
    joints = rd.joints(clusters)
    node_to_joint = {n: k for k, n in enumerate(joints)}
    skeleton = None
    if joints:
        parents = np.array([node_to_joint.get(int(rd.parent[n]), -1) for n in joints])
        rest = np.array([rd.node_to_parent[n] if parents[k] >= 0 else rd.node_to_world[n]
                         for k, n in enumerate(joints)])
        bind = np.array([rd.node_to_world[n] for n in joints])
        _bind_matrices(rd, mesh_data, node_to_joint, bind)
        names = unique_names([rd.names[n] or f"joint_{n}" for n in joints])
        skeleton = Skeleton(names=names, parents=parents, rest_local=rest, bind_world=bind,
                            source_names=[rd.names[n] or f"joint_{n}" for n in joints])
        skeleton, mapped = canonicalize_names(skeleton)
        if mapped:
            rd.report.append(mapped)
    meshes, skins = [], []
    deformed: list[tuple[dict, np.ndarray]] = []  # skinned meshes with their bind-time geometry matrix
    for d in mesh_data:
        skin = None
        points, normals, faces = d["points"], d["normals"], d["faces"]
        linear = np.eye(3)
        if d["skin"] is not None and skeleton is not None:
            skin = _skin(rd, d, node_to_joint)
            if skin is not None:
                deformed.append((d, skin.geom_bind))
                if np.linalg.det(skin.geom_bind[:3, :3]) < 0:
                    # Bound while mirrored (a negative scale on the mesh's node at bind time): skinning takes
                    # the points through geom_bind, which turns every triangle over; reverse the winding so
                    # the skinned faces keep facing where their normals point.
                    faces = faces[:, ::-1]
        if skin is None:
            m = rd.geometry_to_world[d["node"]]
            linear = m[:3, :3]
            points = points @ m[:3, :3].T + m[:3, 3]
            if normals is not None:
                normals = unit_normals(normals @ np.linalg.inv(m[:3, :3]))
            if np.linalg.det(linear) < 0:
                # A mirroring node (a negative scale): its baked points turn every triangle over, so the
                # winding is reversed to keep the front faces where the normals point.
                faces = faces[:, ::-1]
            skin = _rigid_skin(rd, d["node"], node_to_joint, skeleton, points.shape[0])
        if normals is None:
            normals = vertex_normals(points, faces)
        shapes = tuple(BlendShape(name=b["name"], indices=b["indices"], offsets=b["offsets"] @ linear.T,
                                  inbetweens=tuple(Inbetween(w, o @ linear.T) for w, o in b["inbetweens"]),
                                  default_weight=b["default_weight"]) for b in d["blend_shapes"])
        meshes.append(Mesh(name=d["name"], points=points, faces=faces, normals=normals, uvs=d["uvs"],
                           blend_shapes=shapes,
                           face_materials=d["face_materials"], materials=tuple(d["materials"]),
                           source_vertex=d["source_vertex"]))
        skins.append(skin)
    mesh_names = unique_names([m.name for m in meshes])
    meshes = [m if m.name == n else Mesh(**{**m.__dict__, "name": n}) for m, n in zip(meshes, mesh_names)]
    animations = []
    stacks = rd.stacks()
    if skeleton is not None:
        fps = rd.fps_option or file_fps
        # Nodes to evaluate: the joints and every ancestor of a root joint (folded into the root).
        ancestors: dict[int, list[int]] = {}
        for k, n in enumerate(joints):
            if skeleton.parents[k] < 0:
                chain, p = [], int(rd.parent[n])
                while p >= 0:
                    chain.append(p)
                    p = int(rd.parent[p])
                ancestors[k] = chain[::-1]  # top first
        # And each skinned mesh's node with its ancestors, to report a node that leaves its bind pose.
        mesh_chains = {}
        for d, _ in deformed:
            chain, p = [], d["node"]
            while p >= 0:
                chain.append(p)
                p = int(rd.parent[p])
            mesh_chains[d["node"]] = chain[::-1]
        extra = sorted({p for chain in ancestors.values() for p in chain}
                       | {p for chain in mesh_chains.values() for p in chain} - set(joints))
        evaluated = list(joints) + extra
        moved = {d["node"]: _bind_offset(d, geom, rd.geometry_to_world[d["node"]][None]) for d, geom in deformed}
        moved_in = {d["node"]: "at rest" for d, _ in deformed}
        channels: dict[str, Any] = {}
        for d in mesh_data:
            for b in d["blend_shapes"]:
                channels.setdefault(b["name"], b["channel"])
        column = {n: i for i, n in enumerate(evaluated)}
        for name, anim, begin, end in stacks:
            times = _frame_times(begin, max(end, begin), fps)
            local = rd.sample(ufbx, anim, evaluated, times)
            mats = local[:, :len(joints)].copy()
            for k, chain in ancestors.items():
                world = np.broadcast_to(np.eye(4), (times.size, 4, 4))
                for p in chain:
                    world = world @ local[:, column[p]]
                mats[:, k] = world @ mats[:, k]
            for d, geom in deformed:
                node = d["node"]
                world = np.broadcast_to(np.eye(4), (times.size, 4, 4))
                for p in mesh_chains[node]:
                    world = world @ local[:, column[p]]
                # The node's geometry transform (baked into the vertices, so usually the identity) after it.
                to_node = invert_affine(rd.node_to_world[node]) @ rd.geometry_to_world[node]
                offset = _bind_offset(d, geom, world @ to_node)
                if offset > moved[node]:
                    moved[node], moved_in[node] = offset, f"in clip {name!r}"
            t, r, s = decompose_trs(mats)
            shape_names, shape_weights = _blend_weights(ufbx, anim, channels, times)
            animations.append(Animation(name=name, fps=fps, times=times - times[0],
                                        rotations=make_sign_continuous(r, axis=0), translations=t, scales=s,
                                        blend_shape_names=shape_names, blend_shape_weights=shape_weights,
                                        metadata={"start": float(times[0])}))
        for d, _ in deformed:
            if moved[d["node"]] > 1e-6:
                rd.warn(f"{d['where']}: its node leaves its bind pose {moved_in[d['node']]} (up to "
                        f"{moved[d['node']]:.3g} m at a corner of the mesh); the skinned mesh follows its joints "
                        f"only, as the FBX SDK, glTF and UsdSkel skin it (Maya draws the node's move on top)")
    elif stacks:
        rd.warn(f"{len(stacks)} animation stacks, but no skeleton to carry them; dropped")
    if len(animations) > 1:
        rd.report.append(f"{len(animations)} animation stacks read as clips: "
                         f"{', '.join(a.name for a in animations)} (pick one with --clip NAME|INDEX)")
    return Asset(skeleton=skeleton, meshes=tuple(meshes), skins=tuple(skins), animations=tuple(animations),
                 metadata={"source": str(rd.path), "source_format": "fbx",
                           "units": f"{source_units:g} m", "up_axis": up.replace("POSITIVE_", "+").replace("NEGATIVE_", "-"),
                           "fps": file_fps, "report": rd.report,
                           "clips": [s[0] for s in stacks]})


def _blend_weights(ufbx, anim, channels: dict[str, Any], times: np.ndarray) -> tuple[tuple[str, ...], np.ndarray | None]:
    """Each blend channel's weight (0..1) at ``times`` through ufbx's evaluator, shape (F, S)."""
    if not channels:
        return (), None
    evaluate = ufbx.evaluate_blend_weight
    weights = np.array([[evaluate(anim, channel, t) for channel in channels.values()] for t in times.tolist()],
                       dtype=np.float64).reshape(times.size, len(channels))
    return tuple(channels), weights


def _skin(rd: _Reader, d: dict, node_to_joint: dict[int, int]) -> Skin | None:
    clusters = [c for c in d["skin"]["clusters"] if c["bone"] is not None and c["bone"] in node_to_joint]
    if not clusters:
        return None
    count = d["source_count"]
    rows, cols, vals = [], [], []
    for c in clusters:
        v, w = c["vertices"], c["weights"]
        n = min(v.size, w.size)
        v, w = v[:n], w[:n]
        ok = (v >= 0) & (v < count)
        rows.append(v[ok])
        cols.append(np.full(int(ok.sum()), node_to_joint[c["bone"]]))
        vals.append(w[ok])
    rows, cols, vals = (np.concatenate(a) for a in (rows, cols, vals))
    # Influences per source vertex, padded to the largest count.
    order = np.lexsort((-vals, rows))
    rows, cols, vals = rows[order], cols[order], vals[order]
    per_vertex = np.bincount(rows, minlength=count)
    width = max(int(per_vertex.max(initial=0)), 1)
    slot = np.arange(rows.size) - np.repeat(np.cumsum(per_vertex) - per_vertex, per_vertex)
    joint_idx = np.zeros((count, width), np.int64)
    weights = np.zeros((count, width))
    joint_idx[rows, slot] = cols
    weights[rows, slot] = vals
    src = d["source_vertex"]
    joint_idx, weights = joint_idx[src], weights[src]
    weights = np.where(weights < 0, 0.0, weights)
    unweighted = ~np.any(weights > 0, axis=1)
    if np.any(unweighted):
        # Vertices no cluster reaches follow the first cluster's joint (as Blender leaves them rigid).
        joint_idx[unweighted, 0] = node_to_joint[clusters[0]["bone"]]
        weights[unweighted, 0] = 1.0
        rd.warn(f"{d['where']}: {int(unweighted.sum())} vertices have no skin weight; bound to "
                f"{rd.names[clusters[0]['bone']]!r}")
    message = weight_sum_problem(weights, 2e-3)
    if message:
        if rd.strict:
            raise ReadError(message, path=rd.path, where=d["where"])
        rd.warn(f"{d['where']}: {message}; normalized")
    skin = compact_influences(Skin(joint_indices=joint_idx, weights=weights), normalize=True)
    return Skin(joint_indices=skin.joint_indices, weights=skin.weights, geom_bind=_geom_bind(clusters[0]))


def _bind_matrices(rd: _Reader, mesh_data: list[dict], node_to_joint: dict[int, int], bind: np.ndarray) -> None:
    """Each skin cluster's joint bind matrix into ``bind`` (J, 4, 4), in place.

    ufbx (like the FBX SDK) skins a vertex with ``bone_world @ geometry_to_bone`` per cluster; the model
    skins with ``joint_world @ inv(bind_world) @ geom_bind`` with one ``geom_bind`` per mesh (its first
    cluster's, :func:`_geom_bind`). A cluster whose link matrix at bind time (``TransformLink``) and
    ``Transform`` agree on where the mesh was (every cluster of a mesh bound in one go) gives its link
    matrix; one that does not (a joint added to the skin after the rig moved) gets the bind matrix that
    skins like ufbx, ``geom_bind @ inv(geometry_to_bone)``, instead of being skinned from the wrong place.
    A joint that two meshes bind at different poses keeps the first mesh's, with a report line.
    """
    owner: dict[int, str] = {}
    for d in mesh_data:
        clusters = [c for c in (d["skin"] or {}).get("clusters", []) if c["bone"] is not None]
        if not clusters:
            continue
        geom = _geom_bind(clusters[0])
        for c in clusters:
            matrix = c["bind_to_world"]
            if not np.allclose(matrix @ c["geometry_to_bone"], geom, rtol=0.0, atol=1e-6):
                matrix = geom @ invert_affine(c["geometry_to_bone"])
            k = node_to_joint[c["bone"]]
            if k in owner and not np.allclose(bind[k], matrix, rtol=0.0, atol=1e-5):
                rd.warn(f"{d['where']}: joint {rd.names[c['bone']]!r} was bound to it at another pose than to "
                        f"{owner[k]}; its skinning uses the pose of {owner[k]}")
                continue
            bind[k] = matrix
            owner.setdefault(k, d["where"])


def _bind_offset(d: dict, geom_bind: np.ndarray, geometry_to_world: np.ndarray) -> float:
    """How far (meters) the corners of a mesh's box move between its bind-time geometry matrix ``geom_bind``
    (4x4) and ``geometry_to_world`` (shape (F, 4, 4), the node's matrices at rest or at a clip's frames)."""
    points = d["points"]
    if not len(points):
        return 0.0
    lo, hi = points.min(axis=0), points.max(axis=0)
    corners = np.stack(np.meshgrid(*zip(lo, hi), indexing="ij"), axis=-1).reshape(-1, 3)
    corners = np.concatenate([corners, np.ones((8, 1))], axis=1)
    moved = np.einsum("fij,cj->fci", geometry_to_world - geom_bind, corners)[..., :3]
    return float(np.linalg.norm(moved, axis=-1).max(initial=0.0))


def _geom_bind(cluster: dict) -> np.ndarray:
    """The skinned geometry's world matrix at bind time, 4x4: the cluster's link matrix at bind time
    (``TransformLink``) times its geometry-to-bone matrix (``Transform`` with the geometric transform).

    Not ufbx's ``cluster.geometry_to_world``: that is the bone's *current* world matrix times
    geometry-to-bone, which equals the bind-time matrix only when the file's rest pose is its bind pose
    (a Maya joint moved after binding put the mesh off by that move twice).
    """
    return cluster["bind_to_world"] @ cluster["geometry_to_bone"]


def _rigid_skin(rd: _Reader, node: int, node_to_joint: dict[int, int], skeleton: Skeleton | None,
                n_points: int) -> Skin | None:
    """A static mesh below a joint follows it rigidly; its points are already in world space at rest."""
    n = node
    while n >= 0 and n not in node_to_joint:
        n = int(rd.parent[n])
    if n < 0 or skeleton is None:
        return None
    k = node_to_joint[n]
    return Skin(joint_indices=np.full((n_points, 1), k), weights=np.ones((n_points, 1)),
                geom_bind=skeleton.bind_world[k] @ invert_affine(rd.node_to_world[n]))


def read(path: str | Path, *, fps: float | None = None, clip: str | int | None = None, strict: bool = False,
         **_: Any) -> Asset:
    """Read a binary or ASCII ``.fbx`` into an :class:`Asset` (meters, +Y up, every take as a clip).

    Where the platform can fork, ufbx runs in a child process that sends the
    asset back, so a fault in the native bindings on a hostile file is a
    :class:`ReadError`, never a crash of the caller (set
    ``TOOLKIT_FBX_IN_PROCESS=1``, or ``TOOLKIT_READ_IN_PROCESS=1`` for every reader, to read in the
    calling process, which then calls
    :func:`gc.freeze` once per file so the collector never walks the bindings' objects).

    Parameters
    ----------
    path : str or Path
    fps : float, optional
        Sample rate of the clips, frames per second; default: the file's own.
    clip : str or int, optional
        Read only the animation stack with this name (or index).
    strict : bool
        Fail on skin weights that do not sum to 1 instead of normalizing them.
    """
    path = Path(path)
    if fps is not None and not (np.isfinite(fps) and 0 < fps <= 1000):
        raise UsageError(f"--fps {fps:g} must be a positive rate up to 1000", path=path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    if size > MAX_FBX_BYTES:
        raise ReadError(f"file is larger than {MAX_FBX_BYTES} bytes", path=path)
    if size == 0:
        raise ReadError("empty file, not FBX", path=path)
    _ufbx()
    in_process = "1" in (os.environ.get("TOOLKIT_FBX_IN_PROCESS"), os.environ.get(_child.IN_PROCESS_ENV))
    if hasattr(os, "fork") and not in_process and not _child.in_child():
        _warm()
        result = _child.run(_read_here, path, fps, clip, strict, disable_gc=True)
        if isinstance(result, _child.ChildDied):
            raise ReadError(f"the FBX reader (ufbx) failed on this file ({result.cause}); it is malformed or not FBX",
                            path=path)
        return result
    return _read_here(path, fps, clip, strict)


def _warm() -> None:
    """Load in the parent what a child would otherwise load afresh for every file (lazy imports, tables)."""
    import scipy.sparse  # noqa: F401  (compact_influences imports it on first use)

    from ..canonical import alias_schemes, canonical_joints

    alias_schemes()
    canonical_joints()


def _read_here(path: Path, fps: float | None, clip: str | int | None, strict: bool) -> Asset:
    ufbx = _ufbx()
    enabled = gc.isenabled()
    gc.disable()  # the collector must not walk the bindings' element cache (see the module's note)
    try:
        scene = _load(path, ufbx)
        try:
            return _build(_Reader(scene, path, fps, clip, strict), ufbx)
        finally:
            try:
                scene.free()
            except ufbx.UfbxError:  # pragma: no cover - every array above is a copy
                pass
            del scene
    finally:
        if enabled:
            # The pinned wrappers stay alive: move them (and everything else alive now) out of the
            # collector's reach for good, then collect again as before.
            gc.freeze()
            gc.enable()


register_format("fbx", (".fbx",), reader=read)
