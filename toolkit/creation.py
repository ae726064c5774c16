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
from .model.tracks import EulerTracks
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


def _keyed(channels: dict[str, np.ndarray], times: np.ndarray, fps: float, name: str) -> EulerTracks:
    columns = tuple(channels)
    values = np.stack([np.round(channels[c], 4) for c in columns], axis=1) + 0.0  # no "-0"
    return EulerTracks(times=times, columns=columns, values=values, fps=fps, order="ZYX",
                       metadata={"name": name})


def _key_times(seconds: float, key_step: float) -> np.ndarray:
    return np.round(np.arange(0.0, seconds + 1e-9, key_step), 6)


def wave_tracks(*, seconds: float = 8.0, fps: float = DEFAULT_FPS, key_step: float = 0.2) -> EulerTracks:
    """"Wave and smile", hand-keyed: the right arm rises and waves from the elbow.

    Keys every ``key_step`` seconds (degrees, order ZYX); the pelvis sways
    about Z and X, so the feet drift without compensation.
    """
    t = _key_times(seconds, key_step)
    ramp = _smoothstep(t / 1.0)
    wave = np.sin(2 * np.pi * 1.0 * t)
    ch: dict[str, np.ndarray] = {
        "hip.rx": 3 * np.sin(2 * np.pi * 0.25 * t) * ramp,
        "hip.rz": 4 * np.sin(2 * np.pi * 0.5 * t) * ramp,
        "chest.ry": 6 * np.sin(2 * np.pi * 0.25 * t) * ramp,
        "neck.ry": 10 * np.sin(2 * np.pi * 0.25 * t) * ramp,
        "head.rx": 8 * np.sin(2 * np.pi * 0.5 * t) * ramp,
        "lShldr.rz": -70 * ramp,
        "lForeArm.ry": -20 * ramp,
        "rShldr.ry": 25 * ramp,
        "rShldr.rz": -(60 * ramp + 15 * _smoothstep(t - 1)),
        "rForeArm.rz": -(45 + 30 * wave) * ramp,
        "rHand.rz": -10 * wave * ramp,
    }
    for side, sign in (("l", 1), ("r", -1)):
        ch[f"{side}Thigh.rz"] = -sign * 4 * np.sin(2 * np.pi * 0.5 * t) * ramp
        for finger in ("Index", "Mid", "Ring", "Pinky"):
            for k in (1, 2, 3):
                curl = 25 * (k / 3 + 0.3) * (ramp if side == "l" else ramp * 0.3)
                ch[f"{side}{finger}{k}.rz"] = -sign * curl
    return _keyed(ch, t, fps, "wave")


def _reach(skeleton, shoulder: str, target: np.ndarray, forearm_twist: float = 0.0) -> np.ndarray:
    """Shoulder (ry, rz) and elbow (ry, rz) angles in degrees that put the hand at ``target`` (least squares)."""
    from scipy.optimize import least_squares

    side = shoulder[0]
    joints = [skeleton.index(f"{side}Shldr"), skeleton.index(f"{side}ForeArm")]

    def residual(x: np.ndarray) -> np.ndarray:
        angles = np.zeros((1, skeleton.joint_count, 3))
        angles[0, joints[0], 1:] = np.radians(x[:2])
        angles[0, joints[1], 1:] = np.radians(x[2:])
        clip = animation_from_euler(skeleton, np.zeros(1), angles, fps=DEFAULT_FPS)
        from .ops.fk import forward_kinematics

        world = forward_kinematics(skeleton, clip)[0]
        # Reach with the hand's far end (the middle knuckle), and prefer small angles.
        tip = world[skeleton.index(f"{side}Mid1"), :3, 3]
        return np.concatenate([(tip - target) * 100.0, x * 1e-3])

    sign = 1.0 if side == "l" else -1.0
    start = np.array([-40.0 * sign, -60.0 * sign, -90.0 * sign, -20.0 * sign])
    return least_squares(residual, start).x


def rub_eyes_tracks(*, seconds: float = 8.0, fps: float = DEFAULT_FPS, key_step: float = 0.2) -> EulerTracks:
    """"Rub eyes and cry", hand-keyed: both hands come up to the eyes and rub; the chest sobs."""
    skel = canonical_skeleton()
    t = _key_times(seconds, key_step)
    ramp = _smoothstep((t - 0.2) / 1.3)
    eyes = {side: skel.rest_positions()[skel.index(name)] for side, name in (("l", "leftEye"), ("r", "rightEye"))}
    ch: dict[str, np.ndarray] = {}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        reached = []
        for k, time in enumerate(t):
            rub = 0.012 * np.array([np.sin(2 * np.pi * 2.0 * time + (0 if side == "l" else np.pi)), 0.5 * np.cos(
                2 * np.pi * 2.0 * time), 0.0])
            target = eyes[side] + np.array([sign * 0.02, -0.01, 0.09]) + rub
            reached.append(_reach(skel, f"{side}Shldr", target))
        solved = np.array(reached)
        rest_down = np.array([0.0, -75.0 * sign, 0.0, 0.0])
        blend = rest_down[None] + ramp[:, None] * (solved - rest_down[None])
        ch[f"{side}Shldr.ry"], ch[f"{side}Shldr.rz"] = blend[:, 0], blend[:, 1]
        ch[f"{side}ForeArm.ry"], ch[f"{side}ForeArm.rz"] = blend[:, 2], blend[:, 3]
        for finger in ("Index", "Mid", "Ring", "Pinky"):
            ch[f"{side}{finger}1.rz"] = -sign * 20 * ramp
    sob = np.sin(2 * np.pi * 1.2 * t) * ramp
    ch.update({"head.rx": 14 * ramp + 2 * sob, "neck.rx": 8 * ramp, "chest.rx": 4 * ramp + 2.5 * sob,
               "abdomen.rx": 3 * ramp, "hip.rx": 2 * sob})
    return _keyed(ch, t, fps, "rub_eyes")


def walk_in_place_tracks(*, seconds: float = 8.0, fps: float = DEFAULT_FPS, key_step: float = 0.1,
                         cadence: float = 0.9) -> EulerTracks:
    """A walk in place, hand-keyed: knees lift in turn, arms swing, the pelvis rolls (foot-lock test)."""
    t = _key_times(seconds, key_step)
    ramp = _smoothstep(t / 0.8)
    phase = 2 * np.pi * cadence * t
    ch: dict[str, np.ndarray] = {}
    for side, sign, shift in (("l", 1.0, 0.0), ("r", -1.0, np.pi)):
        lift = np.maximum(0.0, np.sin(phase + shift)) * ramp
        ch[f"{side}Thigh.rx"] = -40 * lift
        ch[f"{side}Shin.rx"] = 70 * lift
        ch[f"{side}Foot.rx"] = -20 * lift
        ch[f"{side}Shldr.rz"] = -sign * 75 * ramp
        ch[f"{side}Shldr.ry"] = sign * 18 * np.sin(phase + shift + np.pi) * ramp
        ch[f"{side}ForeArm.ry"] = -sign * 25 * ramp
    ch["hip.rz"] = 5 * np.sin(phase) * ramp
    ch["hip.ry"] = 6 * np.sin(phase) * ramp
    ch["chest.ry"] = -5 * np.sin(phase) * ramp
    return _keyed(ch, t, fps, "walk_in_place")


def wave_motion(*, seconds: float = 8.0, fps: float = DEFAULT_FPS, name: str = "wave") -> Animation:
    """The wave clip of :func:`wave_tracks` baked on the canonical skeleton at ``fps`` (8 s: 201 frames)."""
    from .ops.bake import bake_tracks

    return bake_tracks(canonical_skeleton(), wave_tracks(seconds=seconds, fps=fps), fps=fps, name=name)
