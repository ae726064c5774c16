"""Where detector keypoints sit on the canonical figure, and their positions on a posed figure."""
from __future__ import annotations

import numpy as np

from ..model import Animation, Skeleton
from ..model.keypoints import LAYOUTS
from ..ops.fk import forward_kinematics


#: Where each keypoint sits on the canonical figure: a joint and an offset in that joint's frame (meters).
KEYPOINT_SITES: dict[str, tuple[str, tuple[float, float, float]]] = {
    "Nose": ("head", (0.0, 0.075, 0.1)), "Neck": ("neck", (0, 0, 0)),
    "RShoulder": ("rShldr", (0, 0, 0)), "RElbow": ("rForeArm", (0, 0, 0)), "RWrist": ("rHand", (0, 0, 0)),
    "LShoulder": ("lShldr", (0, 0, 0)), "LElbow": ("lForeArm", (0, 0, 0)), "LWrist": ("lHand", (0, 0, 0)),
    "RHip": ("rThigh", (0, 0, 0)), "RKnee": ("rShin", (0, 0, 0)), "RAnkle": ("rFoot", (0, 0, 0)),
    "LHip": ("lThigh", (0, 0, 0)), "LKnee": ("lShin", (0, 0, 0)), "LAnkle": ("lFoot", (0, 0, 0)),
    "REye": ("rightEye", (0, 0, 0.02)), "LEye": ("leftEye", (0, 0, 0.02)),
    "REar": ("head", (-0.075, 0.075, 0.0)), "LEar": ("head", (0.075, 0.075, 0.0)),
    "LBigToe": ("lToe", (0.01, -0.01, 0.07)), "RBigToe": ("rToe", (-0.01, -0.01, 0.07)),
    "LSmallToe": ("lToe", (0.04, -0.01, 0.05)), "RSmallToe": ("rToe", (-0.04, -0.01, 0.05)),
    "LHeel": ("lFoot", (0.0, -0.06, -0.05)), "RHeel": ("rFoot", (0.0, -0.06, -0.05)),
}


def keypoint_positions(skeleton: Skeleton, animation: Animation, layout: str = "body25") -> np.ndarray:
    """World positions (F, K, 3) of a layout's keypoints on a posed canonical figure (for synthetic views)."""
    world = forward_kinematics(skeleton, animation)
    names = LAYOUTS[layout]
    out = np.empty((animation.frame_count, len(names), 3))
    for k, name in enumerate(names):
        if name == "MidHip":
            out[:, k] = (world[:, skeleton.index("lThigh"), :3, 3] + world[:, skeleton.index("rThigh"), :3, 3]) / 2
            continue
        joint, offset = KEYPOINT_SITES[name]
        m = world[:, skeleton.index(joint)]
        out[:, k] = m[:, :3, 3] + m[:, :3, :3] @ np.asarray(offset)
    return out



def rest_target(skel: Skeleton, keypoint: str) -> np.ndarray:
    """Rest position (3,) of a keypoint on ``skel`` (meters)."""
    joint, offset = KEYPOINT_SITES[keypoint]
    return skel.rest_positions()[skel.index(joint)] + np.asarray(offset)
