"""Capture: from views of a real person to joint-angle tracks.

Modules, in the order the data flows:

- :mod:`.calibration` reads and writes camera calibration files (the toolkit's JSON,
  Pose2Sim / AniPose TOML, Qualisys); :mod:`.calibrate` makes them from a chessboard or
  ChArUco board; :mod:`.refine` refines the cameras' rotations from the subject's keypoints;
- :mod:`.detect` finds a person's keypoints in plain video (BlazePose);
  :mod:`.keypoints` reads 2D keypoints other detectors wrote (OpenPose, COCO);
  :mod:`.markers` finds ArUco markers or colored blobs in videos;
  :mod:`.views` names the views, matches them to cameras and to each other's frames;
- :mod:`.mirror` swaps back views the detector mirrored (left <-> right);
- :mod:`.triangulate` turns the views into 3D keypoints (N views, outlier views dropped);
  :mod:`.lift` takes one view's metric landmarks instead;
- :mod:`.filters` smooths them over time; :mod:`.keyframes` picks the frames to solve;
- :mod:`.solve` gives the canonical joints' rotations;
- :mod:`.pipeline` runs the whole chain and reports on its quality.

The camera model (:class:`toolkit.model.camera.Camera`) and the keypoint layouts
(:data:`toolkit.model.keypoints.LAYOUTS`) are model concepts.
"""
from .pipeline import CaptureResult, capture_tracks, capture_views

__all__ = ["CaptureResult", "capture_tracks", "capture_views"]
