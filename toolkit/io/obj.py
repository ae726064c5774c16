"""Wavefront OBJ (``.obj`` + ``.mtl``): grouped polygon meshes, the geometry of Poser figures.

Border conversions: positions are multiplied by ``scale`` (1 for plain OBJ
files, 1 PNU = 2.62128 m for Poser geometry); polygons are fan-triangulated;
a vertex used with several texture coordinates is split (``Mesh.source_vertex``
keeps its OBJ index, 0-based); ``g`` groups become face groups, ``usemtl``
names materials (colors and ``map_Kd`` from ``mtllib`` files when present).

A plain ``.obj`` whose groups are canonical body parts is auto-rigged by
:func:`toolkit.ops.rig.auto_rig` when read through the registry.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import safety
from ..errors import ReadError
from ..model import Asset, Material, Mesh
from ..ops.geometry import triangulate_polygons, vertex_normals
from ..ops.rig import auto_rig
from . import register_format

log = logging.getLogger(__name__)

#: Largest OBJ file accepted, bytes.
MAX_OBJ_BYTES = 1024 ** 3


@dataclass
class ObjData:
    """The raw content of an OBJ file, 0-based indices, in file units."""

    path: Path
    positions: np.ndarray            # (P, 3)
    texcoords: np.ndarray            # (T, 2)
    counts: np.ndarray               # (N,) corners per polygon
    corner_v: np.ndarray             # (sum counts,) position index per corner
    corner_vt: np.ndarray            # (sum counts,) texcoord index per corner, -1 if none
    polygon_group: np.ndarray        # (N,) index into group_names
    polygon_material: np.ndarray     # (N,) index into material_names
    group_names: list[str] = field(default_factory=list)
    material_names: list[str] = field(default_factory=list)
    mtllibs: list[str] = field(default_factory=list)


def parse_obj(path: str | Path, text: str | None = None) -> ObjData:
    """Parse an OBJ file (or its ``text``); errors name the file and line."""
    path = Path(path)
    if text is None:
        try:
            if path.stat().st_size > MAX_OBJ_BYTES:
                raise ReadError(f"file is larger than {MAX_OBJ_BYTES} bytes", path=path)
            text = path.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    from ..limits import check_limit

    # Counted before the per-line lists are built (a few fast scans of the text).
    check_limit("vertices", text.count("\nv ") + text.startswith("v "), "vertex count", path=path)
    check_limit("vertices", text.count("\nf ") + text.startswith("f "), "face count", path=path)
    lines = text.splitlines()
    try:
        data = _parse_lines(path, lines, bulk_faces=True)
    except ReadError:
        data = None   # the line-by-line pass names the first fault in file order
    if data is None:
        data = _parse_lines(path, lines, bulk_faces=False)
    assert data is not None  # the line-by-line pass returns the data or raises
    return data


def _parse_lines(path: Path, lines: list[str], *, bulk_faces: bool) -> ObjData | None:
    """:func:`parse_obj` of the text's lines.

    ``bulk_faces``: the ``f`` lines (those starting with ``f`` and a blank) are kept aside and
    converted together by :func:`_bulk_faces` (a Python step per face corner was most of
    reading PHF's OBJ), the ``v`` and ``vt`` lines by :func:`_bulk_numbers`; None when they are
    not all of one plain form, for a line-by-line pass.
    """
    face_lines: list[str] = []
    vertex_lines: list[str] = []
    uv_lines: list[str] = []
    positions: list[list[str]] = []
    texcoords: list[list[str]] = []
    counts: list[int] = []
    corner_v: list[int] = []
    corner_vt: list[int] = []
    poly_group: list[int] = []
    poly_mat: list[int] = []
    groups: dict[str, int] = {}
    materials: dict[str, int] = {}
    mtllibs: list[str] = []
    group, material = -1, -1
    for number, line in enumerate(lines, start=1):
        if bulk_faces:
            head = line[:2]
            if head == "v " or head == "v\t":
                vertex_lines.append(line)
                continue
            if head == "f " or head == "f\t":
                face_lines.append(line)
                if group < 0:
                    group = groups.setdefault("default", len(groups))
                poly_group.append(group)
                poly_mat.append(material)
                continue
            if head == "vt" and line[2:3] in (" ", "\t"):
                uv_lines.append(line)
                continue
        if not line or line[0] == "#":
            continue
        parts = line.split()
        if not parts:
            continue
        key = parts[0]
        if bulk_faces and key in ("v", "vt"):
            return None  # a vertex line that does not start the line: the line-by-line pass
        if key == "v":
            if len(parts) < 4:
                raise ReadError("a vertex needs 3 coordinates", path=path, where=f"line {number}")
            positions.append(parts[1:4])
        elif key == "vt":
            texcoords.append((parts[1:3] + ["0"])[:2])
        elif key == "f":
            if bulk_faces:
                return None  # a face line that does not start the line: the line-by-line pass
            if len(parts) < 4:
                raise ReadError("a face needs at least 3 corners", path=path, where=f"line {number}")
            try:
                for corner in parts[1:]:
                    fields = corner.split("/")
                    v = int(fields[0])
                    corner_v.append(v - 1 if v > 0 else len(positions) + v)
                    if len(fields) > 1 and fields[1]:
                        t = int(fields[1])
                        corner_vt.append(t - 1 if t > 0 else len(texcoords) + t)
                    else:
                        corner_vt.append(-1)
            except ValueError:
                raise ReadError(f"malformed face corner in {line.strip()!r}", path=path,
                                where=f"line {number}") from None
            counts.append(len(parts) - 1)
            if group < 0:
                group = groups.setdefault("default", len(groups))
            poly_group.append(group)
            poly_mat.append(material)
        elif key == "g":
            name = parts[1] if len(parts) > 1 else "default"
            group = groups.setdefault(name, len(groups))
        elif key == "usemtl":
            name = parts[1] if len(parts) > 1 else "default"
            material = materials.setdefault(name, len(materials))
        elif key == "mtllib":
            mtllibs.extend(parts[1:])
    if bulk_faces:
        bulk_pos, bulk_uv = _bulk_numbers(vertex_lines, 3), _bulk_numbers(uv_lines, 2)
        if bulk_pos is None or bulk_uv is None:
            return None
        pos, uv = bulk_pos, bulk_uv
    else:
        try:
            pos = np.array(positions, dtype=np.float64).reshape(-1, 3)
            uv = np.array(texcoords, dtype=np.float64).reshape(-1, 2)
        except ValueError as exc:
            raise ReadError(f"non-numeric vertex data ({exc})", path=path) from None
    if bulk_faces:
        faces = _bulk_faces(face_lines)
        if faces is None:
            return None
        face_counts, cv, ct = faces
    else:
        face_counts = np.array(counts, dtype=np.int64)
        cv = np.array(corner_v, dtype=np.int64)
        ct = np.array(corner_vt, dtype=np.int64)
    if cv.size and (cv.min() < 0 or cv.max() >= len(pos)):
        bad = int(np.nonzero((cv < 0) | (cv >= len(pos)))[0][0])
        raise ReadError(f"face corner {bad} refers to vertex {int(cv[bad]) + 1}, but there are only "
                        f"{len(pos)} vertices", path=path)
    if ct.size and ct.max() >= len(uv):
        raise ReadError(f"a face refers to texture vertex {int(ct.max()) + 1}, but there are only "
                        f"{len(uv)}", path=path)
    mat = np.array(poly_mat, dtype=np.int64)
    if np.any(mat < 0):
        materials.setdefault("default", len(materials))
        mat[mat < 0] = materials["default"]
    return ObjData(path=path, positions=pos, texcoords=uv, counts=face_counts,
                   corner_v=cv, corner_vt=ct, polygon_group=np.array(poly_group, dtype=np.int64),
                   polygon_material=mat, group_names=list(groups), material_names=list(materials),
                   mtllibs=mtllibs)


#: Face corners of one form throughout (``v``, ``v/vt``, ``v/vt/vn``, ``v//vn``), by the slashes of the first
#: corner: the corner's pattern, the numbers it holds and which of them is the texture vertex (None: none).
#: At most 18 digits, so that indices stay int64 (a longer one is for the line-by-line pass to report).
_INDEX = "[0-9]{1,18}"
_CORNER_FORMS = {"": (_INDEX, 1, None), "/": (f"{_INDEX}/{_INDEX}", 2, 1),
                 "//": (f"{_INDEX}/{_INDEX}/{_INDEX}", 3, 1), "/ /": (f"{_INDEX}//{_INDEX}", 2, None)}


def _bulk_numbers(lines: list[str], width: int) -> np.ndarray | None:
    """The ``(len(lines), width)`` numbers of ``v`` (width 3) or ``vt`` (width 2) lines, all at once.

    Only when every line holds exactly ``width`` numbers after its keyword (NaN not among them), else
    None (for the line-by-line pass, which reads a ``v`` line's first three and a ``vt`` line's first
    two). One numpy text parse of the joined lines, each followed by a NaN that marks where it ends:
    a line with more or fewer numbers moves a marker out of its column. Same values as the
    line-by-line pass (both parse each number to the nearest double; numpy refuses more forms).
    """
    import warnings

    if not lines:
        return np.zeros((0, width))
    text = " nan\n".join(lines) + " nan"
    # The keyword is each line's only "v" (and "t"): blanked out, only the numbers and the markers remain.
    if text.count("v") != len(lines) or (width == 2 and text.count("t") != len(lines)):
        return None
    text = text.replace("v", " ") if width == 3 else text.replace("v", " ").replace("t", " ")
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        try:
            values = np.fromstring(text, dtype=np.float64, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    if values.size != len(lines) * (width + 1):
        return None
    values = values.reshape(-1, width + 1)
    if not np.all(np.isnan(values[:, width])) or np.any(np.isnan(values[:, :width])):
        return None
    return np.ascontiguousarray(values[:, :width])


def _face_pattern(slashes: str) -> str:
    """The regular expression the joined ``f`` lines (each ending in a newline) of one corner form match."""
    return rf"(?:f(?:[ \t]+{_CORNER_FORMS[slashes][0]}){{3,}}[ \t]*\n)*"


def _plain_face_corners(text: str, slashes: str) -> np.ndarray | None:
    """The corner count of each line of ``text`` when it matches :func:`_face_pattern` (``slashes``'s
    form), else None: the regular expression's test as array operations on the characters (the
    expression itself took 8 ms on PHF's 16k faces).

    Each line is ``f``, then at least three corners each after spaces or tabs, then maybe spaces or
    tabs; a corner is runs of 1 to 18 digits joined by the form's slashes.
    """
    if not text.isascii():
        return None
    b = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
    digit = (b >= 48) & (b <= 57)
    slash = b == 47
    blank = (b == 32) | (b == 9)
    newline = b == 10
    f = b == 102
    if not np.all(digit | slash | blank | newline | f) or not newline[-1]:
        return None
    ends_of_lines = np.flatnonzero(newline)
    at_f = np.flatnonzero(f)
    # "f" starts each line, and only there, with a blank after it (so no corner touches the text's ends).
    if (at_f.size != ends_of_lines.size or at_f[0] != 0 or not np.array_equal(at_f[1:], ends_of_lines[:-1] + 1)
            or not np.all(blank[at_f + 1])):
        return None
    # Corners: the runs of digits and slashes, each with digits at both ends and the form's slashes.
    token = digit | slash
    first = np.flatnonzero(token[1:] > token[:-1]) + 1
    last = np.flatnonzero(token[:-1] > token[1:])
    if not (np.all(digit[first]) and np.all(digit[last])):
        return None
    want_slashes, want_pairs = {"": (0, 0), "/": (1, 0), "//": (2, 0), "/ /": (2, 1)}[slashes]
    for marks, want in ((slash, want_slashes), (slash[:-1] & slash[1:], want_pairs)):  # slashes, "//" pairs
        per_corner = np.bincount(np.searchsorted(first, np.flatnonzero(marks), side="right") - 1,
                                 minlength=first.size)
        if per_corner.size != first.size or np.any(per_corner != want):
            return None
    # Digit runs of at most 18 (int64 indices).
    if np.any(np.flatnonzero(digit[:-1] > digit[1:]) - np.flatnonzero(digit[1:] > digit[:-1]) > 18):
        return None
    corners = np.bincount(np.searchsorted(ends_of_lines, first), minlength=ends_of_lines.size)
    if np.any(corners < 3):
        return None
    return corners.astype(np.int64)


def _bulk_faces(lines: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Corner counts, 0-based position and texture indices (-1: none) of ``f`` lines, all at once.

    Only when every corner has the first corner's form with positive indices and every face at
    least three corners (:func:`_plain_face_corners`, the regular expression :func:`_face_pattern`
    checked with numpy); else None. The indices are read by one numpy text parse. Same values as
    the line-by-line pass.
    """
    import warnings

    if not lines:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    words = lines[0].split()
    first = words[1] if len(words) > 1 else ""
    slashes = "/ /" if "//" in first else "/" * first.count("/")
    if slashes not in _CORNER_FORMS:
        return None
    corner, width, vt_at = _CORNER_FORMS[slashes]
    text = "\n".join(lines) + "\n"
    corners = _plain_face_corners(text, slashes)
    if corners is None:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        try:
            values = np.fromstring(text.replace("f", " ").replace("/", " "), dtype=np.int64, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    if values.size % width:
        return None
    values = values.reshape(-1, width)
    if np.any(values[:, 0] == 0) or (vt_at is not None and np.any(values[:, vt_at] == 0)):
        return None  # index 0 is no vertex: for the line-by-line pass to report
    counts = corners
    if int(counts.sum()) != values.shape[0]:
        return None
    ct = values[:, vt_at] - 1 if vt_at is not None else np.full(values.shape[0], -1, dtype=np.int64)
    return counts, values[:, 0] - 1, ct


def _read_mtl(obj_path: Path, libraries: list[str], root: Path | None = None) -> dict[str, Material]:
    """Materials defined in the ``mtllib`` files beside the OBJ (missing files are skipped).

    Libraries and their ``map_Kd`` textures must lie inside ``root`` (default: the OBJ's folder) or a
    folder the :mod:`toolkit.safety` session allows.
    """
    found: dict[str, Material] = {}
    root = obj_path.parent if root is None else root
    for lib in libraries:
        mtl = safety.confine(obj_path.parent / lib, root=root, source=obj_path, where=f"mtllib {lib}")
        if mtl is None:
            continue
        if not mtl.is_file():
            log.info("%s: material library %s not found; using default colors", obj_path, lib)
            continue
        if mtl.stat().st_size > MAX_OBJ_BYTES:
            raise ReadError(f"material library is larger than {MAX_OBJ_BYTES} bytes", path=mtl)
        safety.note_read(mtl)
        name: str | None = None
        props: dict[str, Any] = {}

        def flush() -> None:
            if name is not None:
                kd = props.get("Kd", (0.8, 0.8, 0.8))
                alpha = props.get("d", 1.0)
                texture = props.get("map_Kd")
                if texture:
                    texture = safety.confine(mtl.parent / texture, root=root, source=mtl,
                                             where=f"newmtl {name}: map_Kd {texture}")
                    if texture is not None:
                        safety.note_read(texture)
                found[name] = Material(name=name, base_color=(*kd, alpha),
                                       base_color_texture=str(texture) if texture else None)

        for line in mtl.read_text(encoding="utf-8", errors="replace").splitlines():
            parts = line.split()
            if not parts or parts[0].startswith("#"):
                continue
            if parts[0] == "newmtl":
                flush()
                name, props = (parts[1] if len(parts) > 1 else "default"), {}
            elif parts[0] == "Kd" and len(parts) >= 4:
                props["Kd"] = tuple(float(x) for x in parts[1:4])
            elif parts[0] == "d" and len(parts) >= 2:
                props["d"] = float(parts[1])
            elif parts[0] == "map_Kd" and len(parts) >= 2:
                props["map_Kd"] = parts[-1]
        flush()
    return found


def to_mesh(data: ObjData, *, scale: float = 1.0, name: str | None = None, root: Path | None = None) -> Mesh:
    """A triangle :class:`Mesh` in meters from parsed OBJ data.

    Normals are computed on the welded polygon mesh (so UV seams do not show)
    and carried to the split vertices. Material libraries and textures are read
    from inside ``root`` only (default: the OBJ's folder; see :mod:`toolkit.safety`).
    """
    tris, corners, polygon = triangulate_polygons(data.counts, data.corner_v)
    points = data.positions * scale
    normals_welded = vertex_normals(points, tris)
    corner_vt = data.corner_vt
    if data.texcoords.size and np.all(corner_vt >= 0):
        # One vertex per distinct (position, texcoord) pair, in first-use order.
        flat = corners.reshape(-1)
        pairs = data.corner_v[flat] * (len(data.texcoords) + 1) + corner_vt[flat]
        unique, first, inverse = np.unique(pairs, return_index=True, return_inverse=True)
        order = np.argsort(first)
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        faces = rank[inverse].reshape(-1, 3)
        chosen = first[order]
        source = data.corner_v[flat][chosen]
        uvs = data.texcoords[corner_vt[flat][chosen]]
    else:
        used = np.unique(tris)
        source = used
        remap = np.full(len(points), -1)
        remap[used] = np.arange(used.size)
        faces = remap[tris]
        uvs = None
    library = _read_mtl(data.path, data.mtllibs, root)
    materials = tuple(library.get(n, Material(name=n)) for n in data.material_names)
    return Mesh(name=name or data.path.stem, points=points[source], faces=faces,
                normals=normals_welded[source], uvs=uvs, face_groups=data.polygon_group[polygon],
                group_names=tuple(data.group_names), face_materials=data.polygon_material[polygon],
                materials=materials, source_vertex=source)


def read(path: str | Path, *, scale: float = 1.0, max_influences: int = 4, **_: Any) -> Asset:
    """Read an OBJ (meters unless ``scale``): auto-rigged when its groups are canonical body parts."""
    path = Path(path)
    mesh = to_mesh(parse_obj(path), scale=scale)
    return auto_rig(mesh, source=path, max_influences=max_influences)


def write_obj(mesh: Mesh, path: str | Path, *, scale: float = 1.0) -> bytes:
    """OBJ text (as bytes) for ``mesh``: ``g`` per face group, positions divided by ``scale``."""
    lines = ["# written by toolkit"]
    pts = mesh.points / scale
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in pts]
    has_uv = mesh.uvs is not None
    if mesh.uvs is not None:
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in mesh.uvs]
    groups = mesh.face_groups if mesh.face_groups is not None else np.zeros(mesh.face_count, int)
    names = mesh.group_names or ("default",)
    order = np.argsort(groups, kind="stable")
    current = -1
    for f in order:
        if groups[f] != current:
            current = groups[f]
            lines.append(f"g {names[current]}")
        a, b, c = mesh.faces[f] + 1
        lines.append(f"f {a}/{a} {b}/{b} {c}/{c}" if has_uv else f"f {a} {b} {c}")
    return ("\n".join(lines) + "\n").encode()


register_format("obj", (".obj",), reader=read)
