"""Video capture accuracy and speed on synthetic views of the canonical figure doing the wave.

``python bench/capture_bench.py [--out DIR]``: writes the synthetic data (OpenPose folders,
calibrations, ground-truth tracks, marker videos) to DIR, then reports the limb-direction
error (upper arms, forearms, thighs, shins, spine, neck; degrees, by FK) for exact
keypoints, 2 px noise, both camera models, and the marker-video detection speed.

With ../shared/real-assets (or ``TOOLKIT_SHARED_ASSETS``): walk.bvh as a subject with its
own proportions, two pinhole cameras 4 m away at 25 and 50 fps, exact and 2 px noise,
captured with ``--keyframes all`` and ``auto`` and baked onto PHF and the canonical figure:
limb errors against the subject's keypoints, abdomen and chest against its own spine, the
pelvis height at the standing first frame (``--compensation none``), keyframes kept, and
auto against all.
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
    rows.update(walk_on_phf())
    print(json.dumps({"benchmark": "capture", "data": str(args.out), **rows}))
    return 0


def walk_on_phf() -> dict:
    """The acceptance case of the rest-pose retarget (see the module docstring)."""
    import os

    from mocap_views import figure_errors, pinhole_pair, read_subject, render, spine_errors, subject_keypoints
    from toolkit import io
    from toolkit.canonical import canonical_skeleton
    from toolkit.capture.pipeline import capture_tracks
    from toolkit.ops.bake import bake_motion
    from toolkit.ops.fk import forward_kinematics
    from toolkit.ops.resample import resample

    shared = Path(os.environ.get("TOOLKIT_SHARED_ASSETS", Path(__file__).resolve().parent.parent.parent / "shared"
                                 / "real-assets"))
    if not (shared / "bvh" / "walk.bvh").is_file():
        print(f"walk on PHF: skipped, no real assets at {shared}")
        return {}
    phf = io.read(shared / "poser" / "PHF-LoRes.cr2").skeleton
    canonical = canonical_skeleton()
    rows = {}
    for video_fps in (25.0, 50.0):
        subject, motion = read_subject(shared / "bvh" / "walk.bvh", fps=video_fps)
        points = subject_keypoints(subject, motion)
        step = int(round(video_fps / 25))
        truth_points, truth_motion = points[::step], resample(motion, 25)
        cams = pinhole_pair(points)
        for noise in (0.0, 2.0):
            front, side = render(cams, points, noise)
            poses = {}
            for mode in ("all", "auto"):
                start = time.perf_counter()
                result = capture_tracks(cams, front, side, "body25", video_fps=video_fps, fps=25, keyframe_mode=mode)
                seconds = time.perf_counter() - start
                row = {"keyframes": result.report["keyframe_count"], "frames": result.report["frames"],
                       "frame_pairs_per_s": round(points.shape[0] / seconds, 1)}
                for name, figure in (("phf", phf), ("canonical", canonical)):
                    clip, _ = bake_motion(figure, result.tracks, fps=25)
                    limbs = figure_errors(figure, clip, truth_points)["limbs"]
                    spine = spine_errors(figure, clip, subject, truth_motion)
                    row[f"{name}_limbs_deg"] = [round(float(np.median(limbs)), 2),
                                                round(float(np.percentile(limbs, 95)), 2)]
                    for part in ("abdomen", "chest"):
                        row[f"{name}_{part}_deg"] = [round(float(np.median(spine[part])), 2),
                                                     round(float(np.percentile(spine[part], 95)), 2)]
                    world = forward_kinematics(figure, clip)[..., :3, 3]
                    if name == "phf":
                        poses[mode] = world
                        hip = figure.index("hip")
                        row["phf_pelvis_frame0_cm"] = round(100 * float(world[0, hip, 1]
                                                                          - figure.rest_positions()[hip, 1]), 2)
                key = f"walk {video_fps:g} fps, {noise:g} px, {mode}"
                rows[key] = row
                print(f"{key:28s} keys {row['keyframes']:3d}/{row['frames']}  PHF limbs {row['phf_limbs_deg']} "
                      f"abdomen {row['phf_abdomen_deg']} chest {row['phf_chest_deg']}  "
                      f"pelvis {row['phf_pelvis_frame0_cm']:+.1f} cm"
                      f"  canonical limbs {row['canonical_limbs_deg']}  ({row['frame_pairs_per_s']:.0f} frame pairs/s)")
            angles = []
            for x, y in (("lShldr", "lForeArm"), ("lForeArm", "lHand"), ("rShldr", "rForeArm"), ("rForeArm", "rHand"),
                         ("lThigh", "lShin"), ("lShin", "lFoot"), ("rThigh", "rShin"), ("rShin", "rFoot"),
                         ("abdomen", "chest"), ("chest", "neck")):
                da = poses["auto"][:, phf.index(y)] - poses["auto"][:, phf.index(x)]
                db = poses["all"][:, phf.index(y)] - poses["all"][:, phf.index(x)]
                cos = np.sum(da * db, 1) / np.linalg.norm(da, axis=1) / np.linalg.norm(db, axis=1)
                angles.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
            gap = np.concatenate(angles)
            rows[f"walk {video_fps:g} fps, {noise:g} px, auto vs all"] = {
                "median_deg": round(float(np.median(gap)), 3), "p95_deg": round(float(np.percentile(gap, 95)), 3)}
            print(f"{'':28s} auto against all on PHF: median {np.median(gap):.3f} deg, "
                  f"p95 {np.percentile(gap, 95):.3f} deg")
    return rows


if __name__ == "__main__":
    sys.exit(main())
