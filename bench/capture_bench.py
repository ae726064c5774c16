"""Video capture accuracy and speed on synthetic views of the canonical figure doing the wave.

``python bench/capture_bench.py [--out DIR]``: writes the synthetic data (OpenPose folders,
calibrations, ground-truth tracks, marker videos) to DIR, then reports the limb-direction
error (upper arms, forearms, thighs, shins, spine, neck; degrees, by FK) for exact
keypoints, 2 px noise, both camera models, and the marker-video detection speed.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def main() -> int:
    from test_capture import CAMERAS, MARKED, limb_errors, render_marker_views, views  # the tests' setup
    from toolkit.canonical import canonical_skeleton
    from toolkit.creation import wave_motion, wave_tracks
    from toolkit.capture.calibration import calibration_document
    from toolkit.model.keypoints import LAYOUTS
    from toolkit.capture.keypoints import write_openpose
    from toolkit.capture.markers import read_marker_video
    from toolkit.io.tracks import write_tracks
    from toolkit.capture.pipeline import capture_tracks
    from toolkit.capture.sites import keypoint_positions

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path(tempfile.mkdtemp(prefix="toolkit-capture-")))
    args = parser.parse_args()
    skel, clip = canonical_skeleton(), wave_motion()
    points = keypoint_positions(skel, clip, "body25")
    args.out.mkdir(parents=True, exist_ok=True)
    write_tracks(wave_tracks(), args.out / "ground-truth-wave.csv")
    rows = {}
    for model, cams in CAMERAS.items():
        (args.out / f"calibration-{model}.json").write_text(json.dumps(calibration_document(cams), indent=1))
        for noise in (0.0, 2.0):
            front, side = views(cams, points, noise=noise)
            if noise == 2.0:
                write_openpose(args.out / f"{model}-noise2" / "front", front)
                write_openpose(args.out / f"{model}-noise2" / "side", side)
            start = time.perf_counter()
            result = capture_tracks(cams, front, side, "body25", video_fps=25, fps=25, keyframe_mode="auto")
            seconds = time.perf_counter() - start
            errors = limb_errors(skel, clip, result.tracks)
            key = f"{model}, {noise:g} px"
            rows[key] = {"median_deg": round(float(np.median(errors)), 3),
                         "p95_deg": round(float(np.percentile(errors, 95)), 3), "seconds": round(seconds, 3),
                         "frame_pairs_per_s": round(clip.frame_count / seconds, 1)}
            print(f"{key:20s} median {rows[key]['median_deg']:6.3f} deg  p95 {rows[key]['p95_deg']:6.3f} deg  "
                  f"({rows[key]['frame_pairs_per_s']:.0f} frame pairs/s)")
    cams = CAMERAS["orthographic"]
    names = LAYOUTS["body25"]
    marked = MARKED
    render_marker_views(cams, points, args.out)
    start = time.perf_counter()
    front, fps, _ = read_marker_video(args.out / "front.mp4")
    side, _, _ = read_marker_video(args.out / "side.mp4")
    result = capture_tracks(cams, front, side, "body25", video_fps=fps, fps=25, keyframe_mode="auto")
    seconds = time.perf_counter() - start
    errors = limb_errors(skel, clip, result.tracks)
    rows["markers, orthographic"] = {"median_deg": round(float(np.median(errors)), 3),
                                     "p95_deg": round(float(np.percentile(errors, 95)), 3)}
    print(f"{'markers, orthographic':20s} median {rows['markers, orthographic']['median_deg']:6.3f} deg  "
          f"p95 {rows['markers, orthographic']['p95_deg']:6.3f} deg")
    found = {v: float((k[..., 2] > 0)[:, [names.index(n) for n in marked]].mean()) for v, k in
             (("front", front), ("side", side))}
    rows["marker detection"] = {"frame_pairs_per_s": round(front.shape[0] / seconds, 1),
                                "found_front": round(found["front"], 3), "found_side": round(found["side"], 3)}
    print(f"marker videos 1280x720: {rows['marker detection']['frame_pairs_per_s']:.0f} frame pairs/s (decode, "
          f"detect, triangulate, solve); "
          f"markers found: front {found['front']:.0%}, side {found['side']:.0%} (left and right overlap in the side view)")
    print(json.dumps({"benchmark": "capture", "data": str(args.out), **rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
