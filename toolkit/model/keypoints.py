"""2D/3D keypoint layouts: the joint names, in order, that detectors write (OpenPose BODY_25, COCO-18, COCO-17,
BlazePose's 33 landmarks)."""
from __future__ import annotations

LAYOUTS: dict[str, tuple[str, ...]] = {
    "body25": ("Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip", "RHip",
               "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar", "LBigToe",
               "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel"),
    "coco18": ("Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip", "RKnee",
               "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar"),
    "coco17": ("Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist",
               "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle"),
    "blazepose33": ("Nose", "LEyeInner", "LEye", "LEyeOuter", "REyeInner", "REye", "REyeOuter", "LEar", "REar",
                    "MouthLeft", "MouthRight", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist",
                    "LPinky", "RPinky", "LIndex", "RIndex", "LThumb", "RThumb", "LHip", "RHip", "LKnee", "RKnee",
                    "LAnkle", "RAnkle", "LHeel", "RHeel", "LFootIndex", "RFootIndex"),
}


def mirror_name(name: str) -> str:
    """The keypoint on the other side (``LKnee`` <-> ``RKnee``, ``MouthLeft`` <-> ``MouthRight``); a midline one itself."""
    if name.endswith("Left"):
        return name[:-4] + "Right"
    if name.endswith("Right"):
        return name[:-5] + "Left"
    if len(name) > 1 and name[0] in "LR" and name[1].isupper():
        return ("R" if name[0] == "L" else "L") + name[1:]
    return name


def mirror_order(layout: str) -> tuple[int, ...]:
    """Indices that swap a layout's left and right keypoints: ``keypoints[..., mirror_order(layout), :]``."""
    names = LAYOUTS[layout]
    return tuple(names.index(mirror_name(n)) for n in names)
