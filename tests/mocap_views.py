"""A motion-capture subject (a BVH skeleton with its own proportions) filmed by two pinhole cameras.

Shared by tests/test_capture_figures.py and bench/capture_bench.py: keypoints sit on the
subject's own joints (OpenPose's Neck between the shoulders, MidHip between the hips, the
face and toe points at the canonical offsets from the head and toes), so the subject's
segment lengths are its own, not the canonical figure's.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from toolkit import io
from toolkit.canonical import canonical_skeleton
from toolkit.capture.sites import KEYPOINT_SITES
from toolkit.model import Animation, Skeleton
from toolkit.model.camera import FRONT_R, SIDE_R, Camera
from toolkit.model.keypoints import LAYOUTS
from toolkit.ops.fk import forward_kinematics
from toolkit.ops.resample import resample

#: CMU BVH units (1/0.45 inch) in meters.
CMU_UNIT_M = 0.0254 / 0.45
K = np.array([[1000.0, 0, 640], [0, 1000, 360], [0, 0, 1]])
#: Limbs compared on the figure: bone (joint -> child joint) and the subject's keypoints along it.
LIMB_KEYPOINTS = {("lShldr", "lForeArm"): ("LShoulder", "LElbow"), ("lForeArm", "lHand"): ("LElbow", "LWrist"),
                  ("rShldr", "rForeArm"): ("RShoulder", "RElbow"), ("rForeArm", "rHand"): ("RElbow", "RWrist"),
                  ("lThigh", "lShin"): ("LHip", "LKnee"), ("lShin", "lFoot"): ("LKnee", "LAnkle"),
                  ("rThigh", "rShin"): ("RHip", "RKnee"), ("rShin", "rFoot"): ("RKnee", "RAnkle")}


def read_subject(path: Path, *, fps: float = 25.0, size: float = 1.0,
                 unit: float = CMU_UNIT_M) -> tuple[Skeleton, Animation]:
    """A BVH in meters (``unit``, CMU's by default, times ``size``), resampled to ``fps``."""
    asset = io.read(path, scale=unit * size)
    return asset.skeleton, resample(asset.animations[0], fps)


def subject_keypoints(skeleton: Skeleton, clip: Animation, layout: str = "body25", *,
                      site_scale: float = 1.0) -> np.ndarray:
    """World keypoints (F, K, 3) on the subject's own joints (canonical names); the face and toe
    points at the canonical offsets times ``site_scale``."""
    world = forward_kinematics(skeleton, clip)
    canonical = canonical_skeleton()
    rest = canonical.rest_positions()
    names = LAYOUTS[layout]
    out = np.empty((clip.frame_count, len(names), 3))

    def joint(name: str) -> np.ndarray:
        return world[:, skeleton.index(name), :3, 3]

    for k, name in enumerate(names):
        if name == "MidHip":
            out[:, k] = (joint("lThigh") + joint("rThigh")) / 2
            continue
        if name == "Neck":
            out[:, k] = (joint("lShldr") + joint("rShldr")) / 2
            continue
        site, offset = KEYPOINT_SITES[name]
        c = canonical.index(site)
        offset = np.asarray(offset, dtype=np.float64)
        while canonical.names[c] not in skeleton.names:  # an eye: from the head, at the canonical offset
            p = canonical.parents[c]
            offset = offset + rest[c] - rest[p]
            c = p
        m = world[:, skeleton.index(canonical.names[c])]
        out[:, k] = m[:, :3, 3] + m[:, :3, :3] @ (site_scale * offset)
    return out


def pinhole_pair(points: np.ndarray, distance: float = 4.0) -> dict[str, Camera]:
    """A front camera on +Z and a side camera on +X, ``distance`` m from the middle of the subject's path."""
    centre = np.nanmean(points.reshape(-1, 3), axis=0)
    centre[1] = 0.9
    front_at = centre + np.array([0.0, 0.0, distance])
    side_at = centre + np.array([distance, 0.0, 0.0])
    return {"front": Camera("front", "pinhole", (1280, 720), FRONT_R, -FRONT_R @ front_at, K=K, dist=np.zeros(5)),
            "side": Camera("side", "pinhole", (1280, 720), SIDE_R, -SIDE_R @ side_at, K=K, dist=np.zeros(5))}


def render(cameras: dict[str, Camera], points: np.ndarray, noise: float = 0.0, seed: int = 0) -> list[np.ndarray]:
    """Front and side keypoints (F, K, 3): pixels plus confidence 1, with Gaussian pixel noise."""
    rng = np.random.default_rng(seed)
    out = []
    for name in ("front", "side"):
        px = cameras[name].project(points)
        if noise:
            px = px + rng.normal(scale=noise, size=px.shape)
        out.append(np.concatenate([px, np.ones(px.shape[:2] + (1,))], axis=-1))
    return out


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


#: The bones (joint -> child joint) compared between posed figures: limbs, then the spine.
BONE_PAIRS = [("lShldr", "lForeArm"), ("lForeArm", "lHand"), ("rShldr", "rForeArm"), ("rForeArm", "rHand"),
              ("lThigh", "lShin"), ("lShin", "lFoot"), ("rThigh", "rShin"), ("rShin", "rFoot"),
              ("abdomen", "chest"), ("chest", "neck")]


def bone_angles(skel_a: Skeleton, a: np.ndarray, skel_b: Skeleton, b: np.ndarray) -> np.ndarray:
    """Angles (degrees) between the same bones (``BONE_PAIRS``) of two posed figures, shape (pairs, F).

    ``a`` and ``b`` are joint positions (F, J, 3) of ``skel_a`` and ``skel_b``; the shorter clip sets F.
    """
    n = min(a.shape[0], b.shape[0])
    return np.array([_angle(a[:n, skel_a.index(y)] - a[:n, skel_a.index(x)],
                            b[:n, skel_b.index(y)] - b[:n, skel_b.index(x)]) for x, y in BONE_PAIRS])


def figure_errors(figure: Skeleton, clip: Animation, points: np.ndarray, layout: str = "body25") -> dict:
    """Per-frame angles (degrees) between the figure's posed bones and the subject's keypoints.

    ``limbs``: upper arms, forearms, thighs, shins and the spine (the figure's mid-thighs to
    neck against MidHip to Neck), all frames, concatenated.
    """
    names = LAYOUTS[layout]
    world = forward_kinematics(figure, clip)
    n = min(clip.frame_count, points.shape[0])
    pos = world[:n, :, :3, 3]

    def kp(name: str) -> np.ndarray:
        return points[:n, names.index(name)]

    out = []
    for (a, b), (ka, kb) in LIMB_KEYPOINTS.items():
        out.append(_angle(pos[:, figure.index(b)] - pos[:, figure.index(a)], kp(kb) - kp(ka)))
    mid = (pos[:, figure.index("lThigh")] + pos[:, figure.index("rThigh")]) / 2
    out.append(_angle(pos[:, figure.index("neck")] - mid, kp("Neck") - kp("MidHip")))
    return {"limbs": np.concatenate(out), "frames": n}


def _trunk_directions(skeleton: Skeleton, pos: np.ndarray, top: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trunk's frame (F, 3, 3; columns X, Y, Z: Y from the hip joints' midpoint to ``top`` (F, 3), the
    line the keypoints MidHip and Neck show; X along the hips, orthogonalized) and, in it, the lumbar
    (abdomen -> chest joints) and thoracic (chest joint -> ``top``) unit directions (F, 3)."""
    mid_hips = (pos[:, skeleton.index("lThigh")] + pos[:, skeleton.index("rThigh")]) / 2
    y = _unit(top - mid_hips)
    x = pos[:, skeleton.index("lThigh")] - pos[:, skeleton.index("rThigh")]
    x = _unit(x - np.sum(x * y, axis=1, keepdims=True) * y)
    frame = np.stack([x, y, np.cross(x, y)], axis=-1)
    low = pos[:, skeleton.index("chest")] - pos[:, skeleton.index("abdomen")]
    up = top - pos[:, skeleton.index("chest")]
    return frame, np.einsum("fji,fj->fi", frame, _unit(low)), np.einsum("fji,fj->fi", frame, _unit(up))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _turn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking unit ``a`` onto unit ``b``."""
    v, c = np.cross(a, b), float(np.dot(a, b))
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def spine_errors(figure: Skeleton, clip: Animation, subject: Skeleton, motion: Animation) -> dict:
    """Angles (degrees, per frame) of the figure's lumbar and thoracic spine against the subject's own.

    ``abdomen`` (the figure's abdomen -> chest joints) and ``chest`` (chest -> neck joints)
    in world directions, against the subject's lumbar (abdomen -> chest joints) and
    thoracic (chest joint -> the shoulders' midpoint) segments with the subject's anatomy
    between its hip joints and its spine taken out: in the subject's trunk frame (Y from
    the hip joints' midpoint to the shoulders', the line the keypoints show; X along the
    hips) its segment is turned by the rotation taking it, at the subject's rest pose, onto
    the canonical figure's at rest in its trunk frame (to the neck joint, where the solve
    puts the Neck keypoint): the subject's spine as a trunk of the canonical build, which
    the tracks are solved on and every figure's bones follow, would hold it. Standing
    straight, both are straight. (walk.bvh's hip joints sit 3.5 cm ahead of and 10 cm below its spine, the
    jumper's 4 cm and 11 cm: their trunk lines lean 6 to 9 degrees back of their spines;
    the canonical figure's hips are under its spine. No keypoint shows the difference: a
    subject built so and one leaning back with its hips under its spine give the same
    keypoints.)

    ``abdomen_world`` and ``chest_world``: the same segments' world directions against the
    subject's (the anatomy included). ``bend``: the difference between the angle the two
    segments make on the figure and on the subject.
    """
    fig = forward_kinematics(figure, clip)[..., :3, 3]
    sub = forward_kinematics(subject, motion)[..., :3, 3]
    n = min(fig.shape[0], sub.shape[0])
    fig, sub = fig[:n], sub[:n]
    canonical = canonical_skeleton()
    rest = canonical.rest_positions()[None]

    def shoulders(skeleton: Skeleton, pos: np.ndarray) -> np.ndarray:
        return (pos[:, skeleton.index("lShldr")] + pos[:, skeleton.index("rShldr")]) / 2

    _, *c0 = _trunk_directions(canonical, rest, rest[:, canonical.index("neck")])
    _, *s0 = _trunk_directions(subject, subject.rest_positions()[None], shoulders(subject, subject.rest_positions()[None]))
    frame, *s_dirs = _trunk_directions(subject, sub, shoulders(subject, sub))
    figure_dirs = (fig[:, figure.index("chest")] - fig[:, figure.index("abdomen")],
                   fig[:, figure.index("neck")] - fig[:, figure.index("chest")])
    out = {}
    for part, f, s, s_rest, c_rest in zip(("abdomen", "chest"), figure_dirs, s_dirs, s0, c0):
        # The subject's segment as its trunk would hold it with the canonical build, in world coordinates.
        seen = np.einsum("fij,fj->fi", frame, s @ _turn(s_rest[0], c_rest[0]).T)
        out[part] = _angle(f, seen)
    f_low = fig[:, figure.index("chest")] - fig[:, figure.index("abdomen")]
    f_up = fig[:, figure.index("neck")] - fig[:, figure.index("chest")]
    s_low = sub[:, subject.index("chest")] - sub[:, subject.index("abdomen")]
    s_up = (sub[:, subject.index("lShldr")] + sub[:, subject.index("rShldr")]) / 2 - sub[:, subject.index("chest")]
    out.update(abdomen_world=_angle(f_low, s_low), chest_world=_angle(f_up, s_up),
               bend=np.abs(_angle(f_low, f_up) - _angle(s_low, s_up)))
    return out


#: The synthetic jumper's skeleton (centimeters, canonical joint names; its own proportions:
#: legs 0.78 m, hip to neck 0.33 m, hip joints 2 cm ahead of the spine): joint -> (parent, offset).
JUMPER = {"hip": (None, (0, 0, 0)),
          "lThigh": ("hip", (9, -5, 2)), "lShin": ("lThigh", (0, -39, 0)), "lFoot": ("lShin", (0, -39, 0)),
          "lToe": ("lFoot", (0, -6, 12)),
          "rThigh": ("hip", (-9, -5, 2)), "rShin": ("rThigh", (0, -39, 0)), "rFoot": ("rShin", (0, -39, 0)),
          "rToe": ("rFoot", (0, -6, 12)),
          "abdomen": ("hip", (0, 6, -2)), "chest": ("abdomen", (0, 13, 0)), "neck": ("chest", (0, 17, 0)),
          "head": ("neck", (0, 9, 0)),
          "lCollar": ("chest", (3, 13, 0)), "lShldr": ("lCollar", (14, 2, 0)), "lForeArm": ("lShldr", (27, 0, 0)),
          "lHand": ("lForeArm", (24, 0, 0)),
          "rCollar": ("chest", (-3, 13, 0)), "rShldr": ("rCollar", (-14, 2, 0)),
          "rForeArm": ("rShldr", (-27, 0, 0)), "rHand": ("rForeArm", (-24, 0, 0))}
#: Its pelvis height standing (cm): ankles 6 cm above the floor, legs 78 cm, hip joints 5 cm below the pelvis.
JUMPER_PELVIS_CM = 89.0
#: Standing (before the crouch and after the landing), seconds; flight from 1.5 s to 1.95 s.
JUMP_STANDING_S = ((0.0, 0.75), (2.85, 3.2))


def jump_channels(fps: float = 50.0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A synthetic countermovement jump (not motion capture): times (F,) and per joint (F, 3) ZYX degrees.

    Stand, crouch (knees to 100 degrees of flexion, trunk leaning forward, arms swinging back),
    take off, 0.45 s of flight (the pelvis 25 cm up, toes pointed, arms up front), land into a
    smaller crouch, stand. The feet stay flat under the hips while on the floor (thigh -a, shin
    +2a, foot -a with equal thigh and shin), so the pelvis height is exact. Returns the pelvis
    height in cm on the side as ``channels["hip_y"]`` (F,).
    """
    t = np.arange(int(round(3.2 * fps))) / fps

    def ramp(t0: float, t1: float) -> np.ndarray:
        x = np.clip((t - t0) / (t1 - t0), 0, 1)
        return (1 - np.cos(np.pi * x)) / 2

    a = np.radians(50) * (ramp(0.8, 1.3) - ramp(1.3, 1.5)) + np.radians(35) * (ramp(1.95, 2.2) - ramp(2.2, 2.8))
    flight = (t > 1.5) & (t < 1.95)
    lift = np.where(flight, 0.5 * 981 * (t - 1.5) * (1.95 - t), 0.0)
    point = np.radians(25) * (ramp(1.45, 1.6) - ramp(1.85, 1.97))
    swing = np.radians(60) * ramp(0.8, 1.3) - np.radians(150) * ramp(1.3, 1.6) + np.radians(90) * ramp(1.9, 2.6)
    zero = np.zeros_like(t)
    deg = np.degrees
    ch = {"hip": np.stack([zero, zero, zero], 1),
          "abdomen": np.stack([zero, zero, deg(0.35 * a)], 1), "chest": np.stack([zero, zero, deg(0.2 * a)], 1),
          "neck": np.stack([zero, zero, deg(-0.3 * a)], 1)}
    for s in "lr":
        ch[f"{s}Thigh"] = np.stack([zero, zero, deg(-a)], 1)
        ch[f"{s}Shin"] = np.stack([zero, zero, deg(2 * a)], 1)
        ch[f"{s}Foot"] = np.stack([zero, zero, deg(-a + point)], 1)
        sign = 1 if s == "l" else -1
        ch[f"{s}Shldr"] = np.stack([np.full_like(t, -72.0 * sign), deg(sign * swing), zero], 1)
        ch[f"{s}ForeArm"] = np.stack([zero, np.full_like(t, -25.0 * sign), zero], 1)
    ch["hip_y"] = JUMPER_PELVIS_CM - 78 * (1 - np.cos(a)) + lift
    return t, ch


def write_jump_bvh(path: Path, fps: float = 50.0) -> Path:
    """Write :func:`jump_channels` as a BVH (centimeters; read it with ``unit=0.01``)."""
    t, ch = jump_channels(fps)
    children: dict = {}
    for name, (parent, _) in JUMPER.items():
        children.setdefault(parent, []).append(name)
    lines, order = ["HIERARCHY"], []

    def emit(name: str, depth: int) -> None:
        pad = "\t" * depth
        parent, offset = JUMPER[name]
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET {offset[0]} {offset[1]} {offset[2]}")
        lines.append(f"{pad}\tCHANNELS " + ("6 Xposition Yposition Zposition " if parent is None else "3 ")
                     + "Zrotation Yrotation Xrotation")
        order.append(name)
        for child in children.get(name, []):
            emit(child, depth + 1)
        if name not in children:
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET 0 0 5", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    emit("hip", 0)
    lines += ["MOTION", f"Frames: {t.size}", f"Frame Time: {1 / fps:.6f}"]
    zero = np.zeros((t.size, 3))
    cols = [np.stack([zero[:, 0], ch["hip_y"], zero[:, 0]], 1)]
    cols += [ch.get(name, zero) for name in order]
    table = np.hstack(cols)
    lines += [" ".join(f"{v:.5f}" for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    return path
