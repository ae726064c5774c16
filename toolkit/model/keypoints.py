"""2D/3D keypoint layouts: the joint names, in order, that detectors write (OpenPose BODY_25, COCO-18, COCO-17)."""
from __future__ import annotations

LAYOUTS: dict[str, tuple[str, ...]] = {
    "body25": ("Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip", "RHip",
               "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar", "LBigToe",
               "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel"),
    "coco18": ("Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip", "RKnee",
               "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar"),
    "coco17": ("Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist",
               "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle"),
}
