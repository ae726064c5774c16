"""Validation of skins (and, through them, assets): findings with stable codes.

Skin weights, spatial sanity, skeleton and animation checks. Each :class:`Finding` has a stable
``code``, a ``severity`` (``"error"``, ``"warning"``, ``"info"``), the mesh, the
first few vertex or joint indices and how many there are in all.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model import Animation, Asset, Mesh, Skeleton, Skin

#: Default tolerance on ``|sum of weights - 1|`` (float64 data).
DEFAULT_WEIGHT_TOLERANCE = 1e-5
#: How many indices a finding lists before "... N in all".
SHOWN_INDICES = 5


@dataclass(frozen=True)
class Finding:
    """One problem found by a check.

    Attributes
    ----------
    code : str
        Stable identifier, e.g. ``"SKIN_WEIGHT_SUM"``.
    severity : {"error", "warning", "info"}
    message : str
        One line explaining what is wrong and what was expected.
    location : str
        ``"mesh 'body'"`` and the like.
    indices : tuple of int
        The first few offending vertex (or joint) indices.
    count : int
        How many there are in all.
    """

    code: str
    severity: str
    message: str
    location: str = ""
    indices: tuple[int, ...] = ()
    count: int = 0

    def __str__(self) -> str:
        where = f"{self.location}: " if self.location else ""
        shown = ""
        if self.indices:
            more = f", {self.count} in all" if self.count > len(self.indices) else ""
            shown = f" (at {list(self.indices)}{more})"
        return f"{self.severity}: {self.code}: {where}{self.message}{shown}"


@dataclass(frozen=True)
class Report:
    """Findings of one validation run."""

    findings: tuple[Finding, ...] = field(default_factory=tuple)

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == "error"]

    @property
    def ok(self) -> bool:
        """True when there is no error (warnings and infos allowed)."""
        return not self.errors


def _finding(code: str, severity: str, message: str, location: str, mask: np.ndarray) -> Finding | None:
    hits = np.nonzero(mask)[0]
    if hits.size == 0:
        return None
    return Finding(code=code, severity=severity, message=message, location=location,
                   indices=tuple(int(i) for i in hits[:SHOWN_INDICES]), count=int(hits.size))


def _khronos_order(width: int) -> list[int]:
    """The order the Khronos validator adds a vertex's weights in: component 0 of every
    ``WEIGHTS_n`` set, then component 1, ... (our columns hold set 0's four, then set 1's)."""
    sets = max(1, -(-width // 4))
    return [s * 4 + c for c in range(4) for s in range(sets) if s * 4 + c < width]


def validate_skin(skin: Skin, joint_count: int, *, max_influences: int | None = None,
                  tolerance: float = DEFAULT_WEIGHT_TOLERANCE, location: str = "",
                  per_influence: bool = False) -> list[Finding]:
    """Check one skin's weights.

    Parameters
    ----------
    skin : Skin
    joint_count : int
        Joints in the skeleton the skin refers to.
    max_influences : int, optional
        Flag vertices with more non-zero influences than this.
    tolerance : float, default: 1e-5
        Allowed ``|sum(w) - 1|`` per vertex.
    location : str
        Prefix for the findings (``"mesh 'body'"``).
    per_influence : bool, default: False
        The Khronos glTF-Validator's rule: the weights are summed in float32, slot by slot,
        and ``tolerance`` is allowed per non-zero weight (2e-7 each there), so a vertex with 6
        influences (Blender's ``export_all_influences``) may be off by 1.2e-6.

    Returns
    -------
    list of Finding
        Codes: ``SKIN_WEIGHT_NOT_FINITE``, ``SKIN_WEIGHT_NEGATIVE``,
        ``SKIN_WEIGHT_SUM``, ``SKIN_NO_INFLUENCE``, ``SKIN_JOINT_OUT_OF_RANGE``,
        ``SKIN_DUPLICATE_JOINT``, ``SKIN_TOO_MANY_INFLUENCES``,
        ``SKIN_UNUSED_JOINT``.
    """
    w = skin.weights
    idx = skin.joint_indices
    finite = np.isfinite(w)
    wf = np.where(finite, w, 0.0)
    nonzero = wf != 0
    sums = wf.sum(axis=1)
    allowed: float | np.ndarray = tolerance
    if per_influence:
        acc = np.zeros(wf.shape[0], dtype=np.float32)
        for column in _khronos_order(wf.shape[1]):
            acc = (acc + wf[:, column].astype(np.float32)).astype(np.float32)
        sums = acc.astype(np.float64)
        allowed = tolerance * np.count_nonzero(wf > 0, axis=1)
    out_of_range = (idx < 0) | (idx >= joint_count)
    # Duplicates: the same joint in two non-zero slots of one vertex.
    keyed = np.where(nonzero, idx, -1 - np.arange(idx.shape[1])[None, :])
    ordered = np.sort(keyed, axis=1)
    duplicate = np.any((ordered[:, 1:] == ordered[:, :-1]) & (ordered[:, 1:] >= 0), axis=1)
    counts = nonzero.sum(axis=1)
    used = np.zeros(joint_count, dtype=bool)
    valid_slot = nonzero & ~out_of_range
    used[idx[valid_slot]] = True
    checks = [
        _finding("SKIN_WEIGHT_NOT_FINITE", "error", "weight is NaN or infinite", location,
                 ~np.all(finite, axis=1)),
        _finding("SKIN_WEIGHT_NEGATIVE", "error", "weight is negative", location, np.any(wf < 0, axis=1)),
        _finding("SKIN_WEIGHT_SUM", "error",
                 f"weights do not sum to 1 within {tolerance:g} (LBS eq. 2); sums "
                 f"{float(sums.min()):.6g}..{float(sums.max()):.6g}", location,
                 (np.abs(sums - 1.0) > allowed) & (counts > 0)),
        _finding("SKIN_NO_INFLUENCE", "error", "vertex has no non-zero influence", location, counts == 0),
        _finding("SKIN_JOINT_OUT_OF_RANGE", "error",
                 f"joint index outside 0..{joint_count - 1}", location, np.any(out_of_range & nonzero, axis=1)),
        _finding("SKIN_DUPLICATE_JOINT", "error", "the same joint appears twice on one vertex",
                 location, duplicate),
        _finding("SKIN_ZERO_WEIGHT_JOINT", "info", "an unused influence slot names a joint other than 0 "
                 "(glTF and UsdSkel expect joint 0 with weight 0)", location, np.any((wf == 0) & (idx != 0), axis=1)),
    ]
    if max_influences is not None:
        checks.append(_finding("SKIN_TOO_MANY_INFLUENCES", "warning",
                               f"more than {max_influences} non-zero influences", location,
                               counts > max_influences))
    checks.append(_finding("SKIN_UNUSED_JOINT", "info", "joints influence no vertex (indices are joints)",
                           location, ~used))
    return [c for c in checks if c is not None]


#: A vertex weighted to a joint farther than this many bone lengths (plus the floor) from its bone is suspect.
FAR_BONE_LENGTHS = 3.0
#: Floor of that distance, meters.
FAR_FLOOR = 0.15
#: Weights below this are ignored by the spatial checks.
SPATIAL_MIN_WEIGHT = 0.05
#: Largest difference between a vertex's weights and its mirror vertex's (sides swapped) before it is flagged.
ASYMMETRY_TOLERANCE = 0.1
#: Foot skate above this many meters in a clip is worth a warning.
FOOT_SKATE_WARNING = 0.05


def _segment_distance(points: np.ndarray, heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
    axis = tails - heads
    length2 = np.maximum(np.sum(axis * axis, axis=-1), 1e-18)
    t = np.clip(np.sum((points - heads) * axis, axis=-1) / length2, 0.0, 1.0)
    return np.linalg.norm(points - (heads + t[..., None] * axis), axis=-1)


#: A vertex's mirror image must land this close (meters) to another vertex for the two to be partners.
MIRROR_RADIUS = 1e-4


def nearest_within(points: np.ndarray, queries: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """For each query, the nearest of ``points`` if it is closer than ``radius``.

    Parameters
    ----------
    points : array_like, shape (N, 3)
    queries : array_like, shape (Q, 3)
    radius : float

    Returns
    -------
    (distance, index)
        Shapes (Q,): the distance to and index of the nearest point where it
        is under ``radius``; ``inf`` and an arbitrary index elsewhere. A hash
        grid of cells ``radius`` wide (the 27 cells around a query hold every
        point that close) replaces a k-d tree, so validation does not import
        scipy; far-flung or non-finite coordinates fall back to
        ``scipy.spatial.cKDTree``.
    """
    points = np.asarray(points, dtype=np.float64)
    queries = np.asarray(queries, dtype=np.float64)
    best = np.full(len(queries), np.inf)
    index = np.zeros(len(queries), dtype=np.int64)
    if len(points) == 0 or len(queries) == 0:
        return best, index
    both = np.concatenate([points, queries])
    low = both.min(axis=0) if np.isfinite(both).all() else None
    span = None if low is None else np.floor((both.max(axis=0) - low) / radius).astype(np.float64) + 3
    if span is None or float(np.prod(span)) >= 2.0 ** 62:
        from scipy.spatial import cKDTree

        dist, nearest = cKDTree(points).query(queries)
        return np.where(dist < radius, dist, np.inf), nearest.astype(np.int64)
    ny, nz = int(span[1]), int(span[2])
    cell_p = np.floor((points - low) / radius).astype(np.int64) + 1
    cell_q = np.floor((queries - low) / radius).astype(np.int64) + 1
    key_p = (cell_p[:, 0] * ny + cell_p[:, 1]) * nz + cell_p[:, 2]
    order = np.argsort(key_p, kind="stable")
    sorted_keys = key_p[order]
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                key = ((cell_q[:, 0] + dx) * ny + cell_q[:, 1] + dy) * nz + cell_q[:, 2] + dz
                lo = np.searchsorted(sorted_keys, key, side="left")
                hi = np.searchsorted(sorted_keys, key, side="right")
                for k in range(int((hi - lo).max(initial=0))):
                    has = np.nonzero(lo + k < hi)[0]
                    candidate = order[lo[has] + k]
                    d = np.linalg.norm(points[candidate] - queries[has], axis=1)
                    closer = (d < best[has]) | ((d == best[has]) & (candidate < index[has]))
                    best[has[closer]] = d[closer]
                    index[has[closer]] = candidate[closer]
    return np.where(best < radius, best, np.inf), index


def bone_segments(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """Bind-pose bone segments (heads, tails), shape (J, 3) each: joint to its (first) child or stored tail."""
    heads = skeleton.bind_world[:, :3, 3]
    tails = heads.copy()
    stored = skeleton.metadata.get("tails")
    for j in range(skeleton.joint_count):
        kids = skeleton.children(j)
        if kids:
            tails[j] = heads[kids[0]]
        elif stored is not None and len(stored) == skeleton.joint_count:
            tails[j] = np.asarray(stored)[j]
    return heads, tails


def _leaf_reach(skeleton: Skeleton, bound: np.ndarray, heads: np.ndarray, idx: np.ndarray, w: np.ndarray,
                lengths: np.ndarray) -> dict[int, float]:
    """Per joint without a bone (zero length), the median distance (m) from it of the vertices whose
    largest weight, at least 0.5, is its own; joints that carry no vertex so are left out."""
    from .arrays import median

    if not len(w):
        return {}
    top = np.argmax(w, axis=1)
    rows = np.arange(len(w))
    carried = idx[rows, top]
    mine = (w[rows, top] >= 0.5) & (lengths[carried] < 1e-9)
    if not np.any(mine):
        return {}
    joints, vertices = carried[mine], np.nonzero(mine)[0]
    reach = np.linalg.norm(bound[vertices] - heads[joints], axis=1)
    order = np.argsort(joints, kind="stable")
    ordered = joints[order]
    starts = np.flatnonzero(np.diff(ordered)) + 1
    found = ordered[np.concatenate([[0], starts])]
    return {int(j): median(part) for j, part in zip(found, np.split(reach[order], starts))}


def validate_spatial(skeleton: Skeleton, mesh: Mesh, skin: Skin, *, location: str = "") -> list[Finding]:
    """Vertices weighted to joints far from them, and left/right asymmetry on a symmetric figure."""
    from ..canonical import mirror_name

    findings: list[Finding] = []
    idx = np.clip(skin.joint_indices, 0, skeleton.joint_count - 1)
    w = np.nan_to_num(skin.weights)
    bound = mesh.points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    heads, tails = bone_segments(skeleton)
    lengths = np.linalg.norm(tails - heads, axis=1)
    # A leaf with no known tail: its bone is as long as its parent's, in an unknown direction, or as the
    # median reach of the vertices it carries most, where that is longer (a head above a short neck:
    # CesiumMan's crown is 0.34 m from its head joint, on a 0.05 m neck).
    leaf_reach = _leaf_reach(skeleton, bound, heads, idx, w, lengths)
    for j in range(skeleton.joint_count):
        p = skeleton.parents[j]
        if lengths[j] < 1e-9 and p >= 0:
            lengths[j] = max(lengths[p], leaf_reach.get(j, 0.0))
    distance = _segment_distance(bound[:, None, :], heads[idx], tails[idx])
    # Joints with no measurable bone (zero length all the way up) are not judged.
    limit = np.where(lengths[idx] > 1e-9, FAR_BONE_LENGTHS * lengths[idx] + FAR_FLOOR, np.inf)
    far = np.any((w > SPATIAL_MIN_WEIGHT) & (distance > limit), axis=1)
    f = _finding("SKIN_FAR_JOINT", "warning",
                 f"vertex weighted (> {SPATIAL_MIN_WEIGHT}) to a joint more than {FAR_BONE_LENGTHS:g} bone lengths "
                 f"+ {FAR_FLOOR:g} m from its bone", location, far)
    if f is not None:
        worst = np.argmax(np.where((w > SPATIAL_MIN_WEIGHT) & (distance > limit), distance - limit, -np.inf), axis=1)
        v = int(np.nonzero(far)[0][0])
        joint = skeleton.names[int(idx[v, worst[v]])]
        findings.append(Finding(code=f.code, severity=f.severity, message=f.message + f" (first: vertex {v} on "
                                f"{joint!r}, {distance[v, worst[v]]:.2f} m away)", location=location,
                                indices=f.indices, count=f.count))
    # Asymmetry: only meaningful when the mesh mirrors onto itself and the skeleton has l/r joints.
    names = list(skeleton.names)
    mirror = np.array([names.index(mirror_name(n)) if mirror_name(n) in names else i for i, n in enumerate(names)])
    if np.any(mirror != np.arange(len(names))):
        flipped = bound * [-1.0, 1.0, 1.0]
        dist, partner = nearest_within(bound, flipped, MIRROR_RADIUS)
        matched = dist < MIRROR_RADIUS
        if matched.mean() > 0.9:
            dense = skin.dense(skeleton.joint_count)
            swapped = dense[partner][:, np.argsort(mirror)]
            diff = np.abs(dense - swapped[:, :]).max(axis=1)
            f = _finding("SKIN_ASYMMETRIC", "warning",
                         f"weights differ from the mirror vertex's (sides swapped) by more than {ASYMMETRY_TOLERANCE:g}",
                         location, matched & (diff > ASYMMETRY_TOLERANCE))
            if f is not None:
                findings.append(f)
    return findings


def validate_skeleton(skeleton: Skeleton) -> list[Finding]:
    """One root, bone lengths, bind matrices, canonical coverage."""
    from ..canonical import MIN_CANONICAL_MATCHES, match_joint_names

    findings: list[Finding] = []
    roots = skeleton.roots()
    if len(roots) != 1:
        findings.append(Finding("SKEL_ROOTS", "warning", f"{len(roots)} root joints; one was expected "
                                f"({', '.join(skeleton.names[r] for r in roots[:5])})", "skeleton",
                                tuple(roots[:SHOWN_INDICES]), len(roots)))
    heads, tails = bone_segments(skeleton)
    lengths = np.linalg.norm(tails - heads, axis=1)
    leaves = np.array([not skeleton.children(j) for j in range(skeleton.joint_count)])
    zero = (lengths < 1e-9) & ~leaves
    f = _finding("SKEL_ZERO_LENGTH_BONE", "info", "bone of zero length (joint on top of its child)", "skeleton", zero)
    if f is not None:
        findings.append(Finding(f.code, f.severity, f.message + ": " + ", ".join(
            skeleton.names[i] for i in f.indices), f.location, f.indices, f.count))
    det = np.linalg.det(skeleton.bind_world[:, :3, :3])
    f = _finding("SKEL_BIND_NOT_INVERTIBLE", "error", "bind matrix is not invertible", "skeleton",
                 np.abs(det) < 1e-12)
    if f is not None:
        findings.append(f)
    match = match_joint_names(skeleton.names)
    if len(match.mapping) >= MIN_CANONICAL_MATCHES:
        findings.append(Finding("SKEL_CANONICAL_COVERAGE", "info",
                                f"{len(match.mapping)} of 56 canonical joints mapped ({match.scheme}); missing: "
                                f"{', '.join(match.missing[:8]) or 'none'}; extra: {', '.join(match.unmatched[:8]) or 'none'}",
                                "skeleton", (), len(match.missing)))
    return findings


def validate_animation(skeleton: Skeleton, clip: Animation, *, video_fps: bool = False) -> list[Finding]:
    """Sign continuity, frame rate, foot skate of one clip (its times and unit quaternions the model enforces)."""
    from .compensate import drift_report, missing_drift_joints

    where = f"animation {clip.name!r}"
    findings: list[Finding] = []
    dots = np.sum(clip.rotations[1:] * clip.rotations[:-1], axis=-1)
    flips = np.any(dots < 0, axis=1)
    f = _finding("ANIM_QUAT_SIGN_FLIP", "warning", "a joint's quaternion changes sign between samples (linear "
                 "interpolation would take the long way round)", where, np.concatenate([[False], flips]))
    if f is not None:
        findings.append(f)
    if video_fps and not 24 <= clip.fps <= 30:
        findings.append(Finding("ANIM_FPS_RANGE", "warning", f"{clip.fps:g} fps is outside 24..30 for a "
                                f"video-derived clip", where))
    if not missing_drift_joints(skeleton) and clip.frame_count > 1:
        drift = drift_report(skeleton, clip)
        if drift.foot_skate_m > FOOT_SKATE_WARNING:
            findings.append(Finding("ANIM_FOOT_SKATE", "warning", f"the supporting foot slides {drift.foot_skate_m:.3f} m "
                                    f"while in contact (more than {FOOT_SKATE_WARNING:g} m); try --compensation "
                                    f"foot-lock", where))
    return findings


def validate_asset(asset: Asset, *, max_influences: int | None = None,
                   tolerance: float = DEFAULT_WEIGHT_TOLERANCE, spatial: bool = True,
                   per_influence: bool = False) -> Report:
    """Every check on ``asset``: skins, spatial sanity, skeleton, animations, and the reader's own findings.

    Parameters
    ----------
    asset : Asset
    max_influences : int, optional
        Flag vertices with more influences than this.
    tolerance : float
        Allowed ``|sum of weights - 1|``.
    spatial : bool
        Also check that vertices lie near the bones that move them.
    per_influence : bool
        ``tolerance`` per non-zero weight, summed in float32 (the Khronos rule; see
        :func:`validate_skin`).

    Returns
    -------
    Report
        ``ok`` is false when any finding is an error.

    Example
    -------
    >>> import toolkit
    >>> report = toolkit.validate(toolkit.read("fixtures/humanoid-wave.glb"))
    >>> report.ok, len(report.errors)
    (True, 0)
    """
    findings: list[Finding] = list(asset.metadata.get("findings", []))
    skel = asset.skeleton
    if skel is None:
        return Report(tuple(findings))
    findings += validate_skeleton(skel)
    joint_count = skel.joint_count
    used = np.zeros(joint_count, dtype=bool)
    for mesh, skin in zip(asset.meshes, asset.skins):
        if skin is None:
            continue
        location = f"mesh {mesh.name!r}"
        for f in validate_skin(skin, joint_count, max_influences=max_influences, tolerance=tolerance,
                               location=location, per_influence=per_influence):
            if f.code != "SKIN_UNUSED_JOINT":
                findings.append(f)
        if spatial:
            findings += validate_spatial(skel, mesh, skin, location=location)
        valid = (np.nan_to_num(skin.weights) != 0) & (skin.joint_indices >= 0) & (skin.joint_indices < joint_count)
        used[skin.joint_indices[valid]] = True
    if any(s is not None for s in asset.skins):
        unused = _finding("SKIN_UNUSED_JOINT", "info", "joints influence no vertex: "
                          + ", ".join(n for n, u in zip(skel.names, used) if not u)[:200],
                          "skeleton", ~used)
        if unused is not None:
            findings.append(unused)
    video = bool(asset.metadata.get("video_capture"))
    for clip in asset.animations:
        findings += validate_animation(skel, clip, video_fps=video)
    return Report(tuple(findings))
