"""Procedural test content: a skinned humanoid on the canonical skeleton, and a demo motion.

The figure is deterministic: one closed tube per body part (55 parts, all
canonical joints but ``BODY``), fingers separated, face groups named after
the parts, LBS weights blended smoothly across each joint. It is what the
bundled fixtures and the demo are made from, and a convenient rig for tests.
"""
from __future__ import annotations

import numpy as np

from .canonical import canonical_skeleton
from .conventions import DEFAULT_FPS
from .model import Animation, Asset, Material, Mesh, Skin
from .ops.fk import animation_from_euler
from .ops.geometry import vertex_normals

# Cross-section radii (m) at the head and tail of each bone: (a0, b0, a1, b1); a is the
# half-width across the body's main plane, b the half-depth.
_RADII = {
    "hip": (0.15, 0.11, 0.14, 0.10), "abdomen": (0.13, 0.095, 0.14, 0.10),
    "chest": (0.15, 0.105, 0.12, 0.09), "neck": (0.05, 0.05, 0.045, 0.045),
    "head": (0.08, 0.09, 0.07, 0.08), "leftEye": (0.012, 0.012, 0.012, 0.012),
    "Collar": (0.05, 0.05, 0.055, 0.05), "Shldr": (0.052, 0.05, 0.04, 0.04),
    "ForeArm": (0.04, 0.038, 0.03, 0.025), "Hand": (0.045, 0.016, 0.045, 0.013),
    "Thumb": (0.011, 0.011, 0.009, 0.009), "finger": (0.009, 0.008, 0.007, 0.006),
    "Buttock": (0.075, 0.06, 0.065, 0.05), "Thigh": (0.08, 0.08, 0.055, 0.055),
    "Shin": (0.05, 0.05, 0.035, 0.035), "Foot": (0.04, 0.03, 0.042, 0.022),
    "Toe": (0.04, 0.02, 0.035, 0.015),
}
_SMALL = ("Thumb", "Index", "Mid", "Ring", "Pinky", "Eye")


def _radii(name: str) -> tuple[float, float, float, float]:
    if name in _RADII:
        return _RADII[name]
    if name.endswith("Eye"):
        return _RADII["leftEye"]
    for part in ("Collar", "Shldr", "ForeArm", "Hand", "Thumb", "Buttock", "Thigh", "Shin", "Foot", "Toe"):
        if name[1:].startswith(part):
            return _RADII[part]
    return _RADII["finger"]


def part_radius(name: str) -> float:
    """Half-width (m) of a canonical body part's cross-section at its joint."""
    a0, b0, _, _ = _radii(name)
    return max(a0, b0)


def joint_zones(names: tuple[str, ...] = ("neck", "head", "abdomen", "chest", "Shldr", "ForeArm", "Hand",
                                          "Thigh", "Shin", "Foot")) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Poser-style spherical falloff zones for the main joints of the canonical skeleton.

    Returns joint name -> (inner, outer) 4x4 matrices (meters, column vectors)
    mapping the unit sphere to each ellipsoid: the inner sphere sits just past
    the joint inside the child part, the outer one reaches about two part
    radii back into the parent.
    """
    skel = canonical_skeleton()
    heads = skel.rest_positions()
    tails = skel.metadata["tails"]
    zones = {}
    for i, name in enumerate(skel.names):
        if not any(name == n or name[1:] == n for n in names):
            continue
        axis = (tails[i] - heads[i]) / np.linalg.norm(tails[i] - heads[i])
        r = part_radius(name)
        inner = np.eye(4)
        inner[:3, :3] *= 1.4 * r
        inner[:3, 3] = heads[i] + 0.5 * r * axis
        outer = np.eye(4)
        outer[:3, :3] *= 2.2 * r
        outer[:3, 3] = heads[i] - 0.3 * r * axis
        zones[name] = (inner, outer)
    return zones


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors across ``axis``: ``a`` in the body's frontal plane where possible, ``b`` toward +Z."""
    ref = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(ref, axis)
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    return a, b


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def humanoid(*, rings: int = 16, sides: int = 24, small_rings: int = 8, small_sides: int = 12,
             blend: float = 0.25) -> Asset:
    """A skinned humanoid on the canonical skeleton, bound in the rest T-pose.

    Parameters
    ----------
    rings, sides : int, default: 16, 24
        Resolution of the tube of each large body part.
    small_rings, small_sides : int, default: 8, 12
        Resolution of fingers and eyes.
    blend : float, default: 0.25
        Half-width of the blend zone at each joint, as a fraction of the
        shorter of the two bones (capped at 4 cm). Weights go from 0.5/0.5 at
        the joint to 1 on one bone over that distance (smoothstep).

    Returns
    -------
    Asset
        One mesh ``"body"`` (12,418 vertices, 20,064 triangles, 55 face groups named after
        the canonical joints, UVs in a per-part atlas, one material), its
        skin (at most 3 influences, rows summing to 1) and the canonical
        skeleton. No animation.
    """
    skel = canonical_skeleton()
    heads = skel.rest_positions()
    tails = skel.metadata["tails"]
    lengths = np.linalg.norm(tails - heads, axis=1)
    parents = skel.parents
    # The child that continues each bone: the one whose head is nearest the bone's tail.
    main_child = np.full(skel.joint_count, -1)
    for i in range(skel.joint_count):
        kids = skel.children(i)
        if kids:
            d = [np.linalg.norm(heads[k] - tails[i]) for k in kids]
            if min(d) < 1e-6 + 0.02:
                main_child[i] = kids[int(np.argmin(d))]

    parts = [i for i, n in enumerate(skel.names) if n != "BODY"]
    atlas = int(np.ceil(np.sqrt(len(parts))))
    points, uvs, faces, face_groups = [], [], [], []
    joint_idx, joint_w = [], []
    offset = 0
    for g, j in enumerate(parts):
        name = skel.names[j]
        small = any(s in name for s in _SMALL)
        nr, ns = (small_rings, small_sides) if small else (rings, sides)
        axis = (tails[j] - heads[j]) / lengths[j]
        a_dir, b_dir = _frame(axis)
        a0, b0, a1, b1 = _radii(name)
        overhang = min(a0, b0) * 0.6
        # Ring parameters s along the bone (0 = joint, 1 = tail), extended past both ends.
        s = np.linspace(-overhang / lengths[j], 1 + overhang / lengths[j], nr)
        u = np.clip((s - s[0]) / (s[-1] - s[0]), 0, 1)
        taper = np.sqrt(np.clip(1 - (2 * u - 1) ** 8, 0, 1)) ** 0.5
        taper[[0, -1]] = 0.0
        ra = (a0 + (a1 - a0) * np.clip(s, 0, 1)) * taper
        rb = (b0 + (b1 - b0) * np.clip(s, 0, 1)) * taper
        theta = np.linspace(0, 2 * np.pi, ns + 1)  # seam column duplicated for UVs
        centers = heads[j] + np.outer(s * lengths[j], axis)
        ring = (centers[:, None, :] + (ra[:, None, None] * np.cos(theta)[None, :, None]) * a_dir
                + (rb[:, None, None] * np.sin(theta)[None, :, None]) * b_dir)
        points.append(ring.reshape(-1, 3))
        tile = np.array([g % atlas, g // atlas], dtype=float)
        uv = np.stack(np.meshgrid(theta / (2 * np.pi), u, indexing="xy"), axis=-1).reshape(-1, 2)
        uvs.append((tile + 0.05 + 0.9 * uv) / atlas)
        r_idx, c_idx = np.meshgrid(np.arange(nr - 1), np.arange(ns), indexing="ij")
        v00 = offset + r_idx * (ns + 1) + c_idx
        v01, v10 = v00 + 1, v00 + (ns + 1)
        v11 = v10 + 1
        # Counter-clockwise seen from outside (a x b = axis, columns turn from a toward b).
        quads = np.stack([np.stack([v00, v11, v10], -1), np.stack([v00, v01, v11], -1)], axis=2)
        faces.append(quads.reshape(-1, 3))
        face_groups.append(np.full(quads.reshape(-1, 3).shape[0], g))

        # Weights along the bone: blend with the parent at the joint and with the continuing child at the tail.
        x = np.repeat(s * lengths[j], ns + 1)
        wj = np.ones_like(x)
        idx = np.stack([np.full_like(x, j, dtype=np.int64)] * 3, axis=1)
        w = np.zeros((x.size, 3))
        p = parents[j]
        if p > 0:  # not BODY
            h = min(blend * min(lengths[j], lengths[p]), 0.04)
            w_parent = 1 - _smoothstep((x + h) / (2 * h))
            idx[:, 1] = p
            w[:, 1] = w_parent
            wj -= w_parent
        c = main_child[j]
        if c >= 0:
            h = min(blend * min(lengths[j], lengths[c]), 0.04)
            w_child = _smoothstep((x - lengths[j] + h) / (2 * h))
            idx[:, 2] = c
            w[:, 2] = w_child
            wj -= w_child
        w[:, 0] = wj
        joint_idx.append(idx)
        joint_w.append(w)
        offset += nr * (ns + 1)

    pts = np.concatenate(points)
    tri = np.concatenate(faces)
    groups = np.concatenate(face_groups)
    # The rings at both ends collapse to a point: drop the zero-area triangles there.
    keep = np.linalg.norm(np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]]), axis=1) > 1e-12
    tri, groups = tri[keep], groups[keep]
    used = np.zeros(pts.shape[0], dtype=bool)
    used[tri.reshape(-1)] = True
    renumber = np.cumsum(used) - 1
    tri = renumber[tri]
    pts = pts[used]
    uv_all = np.concatenate(uvs)[used]
    idx = np.concatenate(joint_idx)[used]
    w = np.concatenate(joint_w)[used]
    unused = w <= 0
    idx[unused], w[unused] = 0, 0.0
    order = np.argsort(-w, axis=1, kind="stable")
    idx = np.take_along_axis(idx, order, 1)
    w = np.take_along_axis(w, order, 1)
    w /= w.sum(axis=1, keepdims=True)
    mesh = Mesh(name="body", points=pts, faces=tri, normals=vertex_normals(pts, tri),
                uvs=uv_all, face_groups=groups,
                group_names=tuple(skel.names[j] for j in parts),
                face_materials=np.zeros(tri.shape[0], dtype=np.int32),
                materials=(Material(name="skin", base_color=(0.8, 0.62, 0.5, 1.0), roughness=0.6),))
    skin = Skin(joint_indices=idx, weights=w)
    return Asset(skeleton=skel, meshes=(mesh,), skins=(skin,),
                 metadata={"source": "toolkit.creation.humanoid", "units": "m", "up_axis": "Y"})


def wave_motion(*, seconds: float = 8.0, fps: float = DEFAULT_FPS, name: str = "wave") -> Animation:
    """The paper's demo clip, re-made procedurally: wave with the right hand while swaying.

    Both arms come down from the T-pose, the right arm rises and waves from
    the elbow, the head nods, the pelvis sways about Z and X (so the feet
    would drift without translation compensation). ``seconds`` at ``fps``
    frames per second, Euler order ZYX.

    Returns
    -------
    Animation
        On the canonical skeleton, frames at ``t = j / fps``.
    """
    skel = canonical_skeleton()
    frames = int(round(seconds * fps)) + 1
    t = np.arange(frames) / fps
    angles = np.zeros((frames, skel.joint_count, 3))
    ramp = _smoothstep(t / 1.0)

    def set_angle(joint: str, axis: int, degrees: np.ndarray) -> None:
        angles[:, skel.index(joint), axis] = np.radians(degrees)

    set_angle("lShldr", 2, -70 * ramp)                           # left arm down
    set_angle("rShldr", 2, 40 * ramp + 20 * _smoothstep(t - 1))  # right arm up
    set_angle("rShldr", 1, -30 * ramp)                            # and forward
    set_angle("rForeArm", 1, -(60 + 35 * np.sin(2 * np.pi * 1.5 * t)) * ramp)  # wave
    set_angle("rHand", 2, 15 * np.sin(2 * np.pi * 1.5 * t + 0.6) * ramp)
    set_angle("lForeArm", 1, 20 * ramp)
    set_angle("head", 0, 8 * np.sin(2 * np.pi * 0.5 * t) * ramp)
    set_angle("neck", 1, 10 * np.sin(2 * np.pi * 0.25 * t) * ramp)
    set_angle("chest", 1, 6 * np.sin(2 * np.pi * 0.25 * t) * ramp)
    set_angle("hip", 2, 4 * np.sin(2 * np.pi * 0.5 * t) * ramp)
    set_angle("hip", 0, 3 * np.sin(2 * np.pi * 0.25 * t) * ramp)
    for side, sign in (("l", 1), ("r", -1)):
        set_angle(f"{side}Thigh", 2, -sign * 4 * np.sin(2 * np.pi * 0.5 * t) * ramp)
        for finger in ("Index", "Mid", "Ring", "Pinky"):
            for k in (1, 2, 3):
                set_angle(f"{side}{finger}{k}", 2, -sign * 25 * ramp * (k / 3 + 0.3))
    return animation_from_euler(skel, t, angles, fps=fps, name=name)
