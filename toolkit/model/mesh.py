"""Mesh: triangle geometry with per-vertex attributes, face groups and materials."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ValidationError
from ..limits import limit
from ._arrays import frozen_array
from .blendshape import BlendShape


@dataclass(frozen=True, eq=False)
class Material:
    """A basic PBR material (glTF metallic-roughness, UsdPreviewSurface).

    Parameters
    ----------
    name : str
    base_color : tuple of 4 floats, default: (0.8, 0.8, 0.8, 1.0)
        Linear RGBA.
    base_color_texture : str, optional
        Path of an image file, absolute or relative to the asset's source file.
    base_color_image : bytes, optional
        The image itself (PNG or JPEG), when it came embedded (a GLB's buffer);
        used instead of ``base_color_texture``.
    metallic, roughness : float
    """

    name: str
    base_color: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    base_color_texture: str | None = None
    base_color_image: bytes | None = None
    metallic: float = 0.0
    roughness: float = 0.7

    def image_bytes(self, base_dir: Path | None = None) -> tuple[bytes, str] | None:
        """The base-color image and its file suffix (``.png``/``.jpg``), from memory or from its file."""
        if self.base_color_image:
            suffix = ".png" if self.base_color_image[:8] == b"\x89PNG\r\n\x1a\n" else ".jpg"
            return self.base_color_image, suffix
        if self.base_color_texture:
            path = Path(self.base_color_texture)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            if path.is_file() and path.suffix.lower() in (".png", ".jpg", ".jpeg"):
                return path.read_bytes(), path.suffix.lower()
        return None


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in the rest (bind) pose.

    Attributes are per vertex: a vertex shared by faces with different UVs is
    split by the reader, and ``source_vertex`` keeps the index it had in the
    source file.

    Parameters
    ----------
    name : str
    points : array_like, shape (V, 3)
        Rest positions, meters.
    faces : array_like of int, shape (F, 3)
        Counter-clockwise triangles (front face by the right-hand rule).
    normals : array_like, shape (V, 3), optional
        Unit vertex normals.
    uvs : array_like, shape (V, 2), optional
        Texture coordinates, origin at the bottom left of the image (OBJ/USD
        convention; glTF's top-left origin is converted at its border).
    face_groups : array_like of int, shape (F,), optional
        Index into ``group_names`` per face (body parts).
    group_names : tuple of str
    face_materials : array_like of int, shape (F,), optional
        Index into ``materials`` per face.
    materials : tuple of Material
    source_vertex : array_like of int, shape (V,), optional
        Vertex index in the source file.
    blend_shapes : tuple of BlendShape
        Morph targets over these vertices, applied before skinning; animations drive
        them by name (``Animation.blend_shape_names``).
    """

    name: str
    points: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    face_groups: np.ndarray | None = None
    group_names: tuple[str, ...] = ()
    face_materials: np.ndarray | None = None
    materials: tuple[Material, ...] = ()
    source_vertex: np.ndarray | None = None
    blend_shapes: tuple[BlendShape, ...] = ()
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"mesh {self.name!r}"
        points = np.asarray(self.points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValidationError(f"points must have shape (V, 3), got {points.shape}", where=where)
        if not np.all(np.isfinite(points)):
            bad = np.nonzero(~np.all(np.isfinite(points), axis=1))[0]
            raise ValidationError(f"points contain NaN or Inf at vertices {bad[:5].tolist()} "
                                  f"({bad.size} in all)", where=where)
        vcount = points.shape[0]
        if vcount > limit("vertices"):
            raise ValidationError(f"{vcount} vertices is more than the limit of {limit('vertices')} "
                                  f"(set TOOLKIT_MAX_VERTICES to raise it)", where=where)
        faces = np.asarray(self.faces)
        if faces.size == 0:
            faces = faces.reshape(0, 3).astype(np.int64)
        if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
            raise ValidationError(f"faces must be integer triangles of shape (F, 3), got "
                                  f"{faces.shape} of {faces.dtype}", where=where)
        if faces.size and (faces.min() < 0 or faces.max() >= vcount):
            bad = np.nonzero(np.any((faces < 0) | (faces >= vcount), axis=1))[0]
            raise ValidationError(f"faces {bad[:5].tolist()} ({bad.size} in all) index vertices "
                                  f"outside 0..{vcount - 1}", where=where)
        fcount = faces.shape[0]
        object.__setattr__(self, "points", frozen_array(points))
        object.__setattr__(self, "faces", frozen_array(faces, np.int64))
        for attr, width in (("normals", 3), ("uvs", 2)):
            value = getattr(self, attr)
            if value is not None:
                value = np.asarray(value, dtype=np.float64)
                if value.shape != (vcount, width):
                    raise ValidationError(f"{attr} must have shape ({vcount}, {width}), got "
                                          f"{value.shape}", where=where)
                object.__setattr__(self, attr, frozen_array(value))
        object.__setattr__(self, "group_names", tuple(self.group_names))
        object.__setattr__(self, "materials", tuple(self.materials))
        for attr, names in (("face_groups", self.group_names), ("face_materials", self.materials)):
            value = getattr(self, attr)
            if value is not None:
                value = np.asarray(value)
                if value.shape != (fcount,) or not np.issubdtype(value.dtype, np.integer):
                    raise ValidationError(f"{attr} must be {fcount} integers, got shape "
                                          f"{value.shape}", where=where)
                if value.size and (value.min() < 0 or value.max() >= len(names)):
                    raise ValidationError(f"{attr} index outside 0..{len(names) - 1}", where=where)
                object.__setattr__(self, attr, frozen_array(value, np.int32))
        if self.source_vertex is not None:
            src = np.asarray(self.source_vertex)
            if src.shape != (vcount,):
                raise ValidationError(f"source_vertex must have shape ({vcount},), got {src.shape}",
                                      where=where)
            object.__setattr__(self, "source_vertex", frozen_array(src, np.int64))
        shapes = tuple(self.blend_shapes)
        seen: set[str] = set()
        for shape in shapes:
            if shape.name in seen:
                raise ValidationError(f"two blend shapes are named {shape.name!r}", where=where)
            seen.add(shape.name)
            if shape.indices is None and shape.count != vcount:
                raise ValidationError(f"blend shape {shape.name!r} has {shape.count} offsets for {vcount} "
                                      f"vertices and no indices", where=where)
            if shape.indices is not None and shape.count and shape.indices.max() >= vcount:
                raise ValidationError(f"blend shape {shape.name!r} indexes vertex {int(shape.indices.max())} "
                                      f"of {vcount}", where=where)
        object.__setattr__(self, "blend_shapes", shapes)

    @property
    def vertex_count(self) -> int:
        """Number of vertices V."""
        return int(self.points.shape[0])

    @property
    def face_count(self) -> int:
        """Number of triangles F."""
        return int(self.faces.shape[0])

    def vertex_groups(self) -> np.ndarray:
        """Group index of each vertex (of the first face that uses it; -1 if unused), shape (V,)."""
        groups = np.full(self.vertex_count, -1, dtype=np.int32)
        if self.face_groups is None:
            return groups
        corner_groups = np.repeat(self.face_groups, 3)
        corners = self.faces.reshape(-1)
        # Write in reverse so the first face wins.
        groups[corners[::-1]] = corner_groups[::-1]
        return groups
