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


def read_subject(path: Path, *, fps: float = 25.0, size: float = 1.0) -> tuple[Skeleton, Animation]:
    """A BVH in meters (CMU units times ``size``), resampled to ``fps``."""
    asset = io.read(path, scale=CMU_UNIT_M * size)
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


def spine_errors(figure: Skeleton, clip: Animation, subject: Skeleton, motion: Animation) -> dict:
    """Angles (degrees, per frame) of the figure's abdomen and chest bones against the subject's own spine.

    The abdomen bone (abdomen -> chest) against the subject's lower spine (its abdomen to
    chest joints), the chest bone (chest -> neck) against its upper spine (chest to the
    shoulders' midpoint); ``bend``: the difference between the angle the two make on the
    figure and on the subject.
    """
    fig = forward_kinematics(figure, clip)[..., :3, 3]
    sub = forward_kinematics(subject, motion)[..., :3, 3]
    n = min(fig.shape[0], sub.shape[0])
    fig, sub = fig[:n], sub[:n]
    f_low = fig[:, figure.index("chest")] - fig[:, figure.index("abdomen")]
    f_up = fig[:, figure.index("neck")] - fig[:, figure.index("chest")]
    s_low = sub[:, subject.index("chest")] - sub[:, subject.index("abdomen")]
    s_up = (sub[:, subject.index("lShldr")] + sub[:, subject.index("rShldr")]) / 2 - sub[:, subject.index("chest")]
    return {"abdomen": _angle(f_low, s_low), "chest": _angle(f_up, s_up),
            "bend": np.abs(_angle(f_low, f_up) - _angle(s_low, s_up))}
