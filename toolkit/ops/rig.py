"""Automatic rigging and LBS weights from a mesh's face groups (an operation, not a format).

:func:`synthesize_weights` turns joints placed on a grouped mesh into dense LBS
weights (see ``docs/poser.md``: face groups, zones, weight maps, or a smooth
fall-off across each joint); :func:`auto_rig` places the canonical joints on a
grouped mesh that has no rig (an OBJ whose groups are body parts). The Poser
reader (:mod:`toolkit.io.poser`) builds its rig with the same weights.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..canonical import CANONICAL_JOINT_NAMES, MIN_CANONICAL_MATCHES, canonical_joints, match_joint_names
from ..errors import ReadError
from ..model import Asset, Mesh, Skeleton, Skin
from .arrays import percentile, sorted_unique
from .weights import compact_influences


def smoothstep(x: np.ndarray) -> np.ndarray:
    """``3x^2 - 2x^3`` of ``x`` clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def sphere_zone(points: np.ndarray, inner: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """1 inside the inner ellipsoid, 0 outside the outer, smoothstep between (shape (N,))."""
    def radius(m: np.ndarray) -> np.ndarray:
        local = (points - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
        return np.linalg.norm(local, axis=1)

    a = radius(inner) - 1.0   # > 0 outside the inner ellipsoid
    b = 1.0 - radius(outer)   # > 0 inside the outer ellipsoid
    t = np.where(a <= 0, 1.0, np.where(b <= 0, 0.0, b / np.maximum(a + b, 1e-12)))
    return smoothstep(t)


@dataclass
class RigJoint:
    """A joint of the rig being built: world head/tail in meters, the group it owns, its zones."""

    name: str
    parent: int
    head: np.ndarray
    tail: np.ndarray
    group: str | None = None
    inner: np.ndarray | None = None
    outer: np.ndarray | None = None
    weight_map: dict[int, float] | None = None   # group-local vertex index -> child weight
    own_weight_map: dict[int, float] | None = None  # the same on the joint's own part (absent: 0)
    zone: "Callable[[np.ndarray], np.ndarray] | None" = None      # points (N, 3) -> child weight, parent side
    own_zone: "Callable[[np.ndarray], np.ndarray] | None" = None  # the same on the joint's own part


def synthesize_weights(mesh: Mesh, joints: list[RigJoint], *, blend: float = 0.25,
                       max_blend: float = 0.04) -> np.ndarray:
    """Dense (V, J) LBS weights of ``mesh`` on ``joints`` (rows sum to 1); see the module docstring."""
    vcount, jcount = mesh.vertex_count, len(joints)
    group_joint = {j.group: i for i, j in enumerate(joints) if j.group}
    lengths = np.array([np.linalg.norm(j.tail - j.head) for j in joints])
    children = [[k for k, c in enumerate(joints) if c.parent == i] for i in range(jcount)]
    # (vertex, group) memberships from the faces.
    if mesh.face_groups is None:
        raise ReadError(f"mesh {mesh.name!r} has no face groups to derive weights from")
    vert = mesh.faces.reshape(-1)
    grp = np.repeat(mesh.face_groups, 3)
    # The distinct (vertex, group) memberships, from one integer key per corner (unique over rows sorts a
    # structured view: 0.03 s on PHF, this 1 ms), split by group (one mask per group scanned them all).
    span = int(grp.max()) + 1 if grp.size else 1
    key = sorted_unique(vert.astype(np.int64) * span + grp)
    part_vertices = _vertices_by_group(key, span, len(mesh.group_names))
    weights = np.zeros((vcount, jcount))
    members = np.zeros(vcount)
    for g_index, g_name in enumerate(mesh.group_names):
        if g_name not in group_joint:
            continue
        j = group_joint[g_name]
        vs = part_vertices[g_index]
        if vs.size == 0:
            continue
        pts = mesh.points[vs]
        # This part's weights on the few joints they can reach (its own, its children, its parent), one
        # column each: the other columns of its (V, J) rows stay zero.
        me = joints[j]
        p = me.parent
        cols = list(dict.fromkeys([j, *children[j], *([p] if p >= 0 else [])]))
        col = {joint: k for k, joint in enumerate(cols)}
        w = np.zeros((vs.size, len(cols)))
        taken = np.zeros(vs.size)
        # Children's zones reaching into this part.
        for c in children[j]:
            child = joints[c]
            if child.weight_map is not None and mesh.source_vertex is not None:
                z = _map_weights(child.weight_map, mesh.source_vertex[vs])
            elif child.zone is not None:
                z = child.zone(pts)
            elif child.inner is not None and child.outer is not None:
                z = sphere_zone(pts, child.inner, child.outer)
            else:
                if lengths[c] <= 0 or not child.group:
                    continue
                axis = (child.tail - child.head) / lengths[c]
                h = min(blend * min(lengths[c], lengths[j] if lengths[j] > 0 else lengths[c]), max_blend)
                s = (pts - child.head) @ axis
                radial = np.linalg.norm((pts - child.head) - np.outer(s, axis), axis=1)
                limit = 1.5 * _part_radius(mesh, child, axis, h, part_vertices)
                z = np.where(radial <= limit, smoothstep((s + h) / (2 * h)), 0.0)
            w[:, col[c]] += z
            taken += z
        over = taken > 1
        if np.any(over):
            w[over] /= taken[over, None]
            taken[over] = 1.0
        own = col[j]
        w[:, own] += 1.0 - taken
        # Blend toward the parent across this part's own joint, when no sphere zone or map says otherwise.
        if p >= 0 and me.own_weight_map is not None and mesh.source_vertex is not None:
            to_parent = (1.0 - _map_weights(me.own_weight_map, mesh.source_vertex[vs])) * w[:, own]
            w[:, own] -= to_parent
            w[:, col[p]] += to_parent
        elif p >= 0 and me.own_zone is not None and me.weight_map is None:
            to_parent = (1.0 - me.own_zone(pts)) * w[:, own]
            w[:, own] -= to_parent
            w[:, col[p]] += to_parent
        elif p >= 0 and me.inner is None and me.weight_map is None and lengths[j] > 0 and joints[p].group:
            axis = (me.tail - me.head) / lengths[j]
            h = min(blend * min(lengths[j], lengths[p] if lengths[p] > 0 else lengths[j]), max_blend)
            s = (pts - me.head) @ axis
            to_parent = (1.0 - smoothstep((s + h) / (2 * h))) * w[:, own]
            w[:, own] -= to_parent
            w[:, col[p]] += to_parent
        weights[vs[:, None], cols] += w
        members[vs] += 1
    orphans = members == 0
    if np.any(orphans):
        raise ReadError(f"{int(orphans.sum())} vertices (first {np.nonzero(orphans)[0][:5].tolist()}) belong to no "
                        f"group that maps to a bone", where=f"mesh {mesh.name!r}")
    if mesh.source_vertex is not None and mesh.source_vertex.size == vcount:
        # The copies of an OBJ vertex split at a UV seam may each sit in one group only: give them all the
        # average over every group the OBJ vertex is in, or the seam tears open when the joint bends.
        source, copy = np.unique(mesh.source_vertex, return_inverse=True)
        copy = copy.reshape(-1)
        # Only the rows of OBJ vertices with several copies change: any other row's average is its own.
        seam = np.flatnonzero(np.bincount(copy, minlength=source.size)[copy] > 1)  # ascending rows
        seam_rows = None
        if seam.size:
            ids, local = np.unique(copy[seam], return_inverse=True)
            local = local.reshape(-1)
            # The rows of each OBJ vertex summed in row order, as np.add.at does (bit for bit), without its
            # per-row dispatch: the k-th copies of all these OBJ vertices at once, k = 0, 1, ... (a vertex
            # has few).
            order = np.argsort(local, kind="stable")
            grouped = local[order]
            starts = np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1]])
            rank = np.arange(order.size) - np.repeat(starts, np.diff(np.r_[starts, order.size]))
            total = np.zeros((ids.size, jcount))
            for k in range(int(rank.max(initial=-1)) + 1):
                rows = order[rank == k]
                total[local[rows]] += weights[seam[rows]]
            count = np.bincount(local, weights=members[seam], minlength=ids.size)
            seam_rows = (total / count[:, None])[local]
        weights /= members[:, None]   # in place: (V, J) is the largest array here
        if seam_rows is not None:
            weights[seam] = seam_rows
        return weights
    return weights / members[:, None]


def _map_weights(weight_map: dict[int, float], sources: np.ndarray) -> np.ndarray:
    """A weight map's values (0 where it has none) at a group's vertices, given their OBJ vertex indices.

    Map indices count the group's OBJ vertices in OBJ order (the rank of the OBJ index in the group).
    """
    ids, local = np.unique(sources, return_inverse=True)
    keys = np.fromiter(weight_map.keys(), dtype=np.int64, count=len(weight_map))
    values = np.fromiter(weight_map.values(), dtype=np.float64, count=len(weight_map))
    table = np.zeros(ids.size)
    inside = (keys >= 0) & (keys < ids.size)
    table[keys[inside]] = values[inside]
    return table[local.reshape(-1)]


def _vertices_by_group(key: np.ndarray, span: int, groups: int) -> list[np.ndarray]:
    """Each group's vertices, ascending, from the sorted distinct keys ``vertex * span + group``."""
    group = key % span
    order = np.argsort(group, kind="stable")  # a group's vertices stay ascending
    bounds = np.searchsorted(group[order], np.arange(groups + 1))
    vertex = (key // span)[order]
    return [vertex[bounds[g]:bounds[g + 1]] for g in range(groups)]


def _part_radius(mesh: Mesh, joint: RigJoint, axis: np.ndarray, h: float,
                 part_vertices: list[np.ndarray]) -> float:
    """Typical distance of a part's vertices from its bone axis near its joint (meters)."""
    vs = part_vertices[mesh.group_names.index(joint.group)]
    rel = mesh.points[vs] - joint.head
    s = rel @ axis
    near = (s >= -h) & (s <= 2 * h)
    sample = rel[near] if np.any(near) else rel
    s = sample @ axis
    radial = np.linalg.norm(sample - np.outer(s, axis), axis=1)
    return percentile(radial, 90) if radial.size else 0.05


def auto_rig(mesh: Mesh, *, source: Path, max_influences: int = 4) -> Asset:
    """Rig a grouped mesh with no CR2: canonical joints at the boundaries between adjacent groups.

    A joint's center is the centroid of the vertices its group shares with its
    parent's group (the boundary loop), else the group's nearest point to the
    parent; a mesh whose groups are not body parts comes back unskinned.
    """
    match = match_joint_names(mesh.group_names)
    report: list[str] = []
    if len(match.mapping) < MIN_CANONICAL_MATCHES:
        report.append(f"groups are not body parts ({len(match.mapping)} match canonical names): read as a static mesh")
        return Asset(meshes=(mesh,), metadata={"source": str(source), "source_format": "obj", "report": report})
    from_canonical = {c: s for s, c in match.mapping.items()}
    canonical_parent = {j.name: j.parent for j in canonical_joints()}
    welded = mesh.source_vertex if mesh.source_vertex is not None else np.arange(mesh.vertex_count)
    group_vertices = {}
    for g_index, g_name in enumerate(mesh.group_names):
        vs = np.unique(mesh.faces[mesh.face_groups == g_index].reshape(-1))
        group_vertices[g_name] = vs
    centroid = {g: mesh.points[v].mean(axis=0) for g, v in group_vertices.items() if v.size}
    rig: list[RigJoint] = []
    index: dict[str, int] = {}
    for name in CANONICAL_JOINT_NAMES:
        parent_name = canonical_parent[name]
        parent = index[parent_name] if parent_name is not None else -1
        group = from_canonical.get(name)
        # The nearest ancestor that has a part (PHF-style meshes have no buttocks between hip and thighs).
        ancestor = parent_name
        while ancestor is not None and ancestor not in from_canonical:
            ancestor = canonical_parent[ancestor]
        parent_group = from_canonical.get(ancestor) if ancestor else None
        head = None
        if group is not None and parent_group is not None:
            shared = np.intersect1d(welded[group_vertices[group]], welded[group_vertices[parent_group]])
            if shared.size:
                lookup = {int(s): int(v) for v, s in zip(range(mesh.vertex_count), welded)}
                head = mesh.points[[lookup[int(s)] for s in shared]].mean(axis=0)
                report.append(f"{name}: boundary with {parent_group} ({shared.size} vertices)")
            else:
                # Separate parts: the centre of the part's end nearest its parent (the closest 5 % of its vertices).
                pts = mesh.points[group_vertices[group]]
                distance = np.linalg.norm(pts - centroid[parent_group], axis=1)
                near = distance <= np.percentile(distance, 5)
                head = (pts[near].min(axis=0) + pts[near].max(axis=0)) / 2
                report.append(f"{name}: no shared boundary with {parent_group}; centre of its end nearest to it")
        elif group is not None:
            pts = mesh.points[group_vertices[group]]
            middle = (pts.min(axis=0) + pts.max(axis=0)) / 2
            head = np.array([middle[0], pts[:, 1].min(), middle[2]])
            report.append(f"{name}: root part; placed at the bottom centre of its bounds")
        if head is None:
            head = rig[parent].head.copy() if parent >= 0 else np.zeros(3)
            report.append(f"{name}: synthesized at its parent")
        rig.append(RigJoint(name=name, parent=parent, head=np.asarray(head, float), tail=np.asarray(head, float),
                            group=group))
        index[name] = len(rig) - 1
    # Tails: the first child's head, or through the group's far end.
    for i, joint in enumerate(rig):
        kids = [k for k, c in enumerate(rig) if c.parent == i and np.linalg.norm(c.head - joint.head) > 1e-9]
        if kids:
            joint.tail = rig[kids[0]].head.copy()
        elif joint.group is not None:
            pts = mesh.points[group_vertices[joint.group]]
            joint.tail = pts[np.argmax(np.linalg.norm(pts - joint.head, axis=1))]
    dense = synthesize_weights(mesh, rig)
    order = np.argsort(-dense, axis=1)[:, :max_influences]
    skin = compact_influences(Skin(joint_indices=order, weights=np.take_along_axis(dense, order, 1)),
                              max_influences=max_influences)
    local = np.tile(np.eye(4), (len(rig), 1, 1))
    for i, j in enumerate(rig):
        local[i, :3, 3] = j.head - (rig[j.parent].head if j.parent >= 0 else 0.0)
    skeleton = Skeleton(names=tuple(j.name for j in rig), parents=np.array([j.parent for j in rig]),
                        rest_local=local, metadata={"tails": np.array([j.tail for j in rig]), "canonical": True})
    return Asset(skeleton=skeleton, meshes=(mesh,), skins=(skin,),
                 metadata={"source": str(source), "source_format": "obj", "units": "m", "up_axis": "Y",
                           "report": report})
