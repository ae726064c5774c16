"""Video capture accuracy and speed on synthetic views of the canonical figure doing the wave.

``python bench/capture_bench.py [--out DIR]``: writes the synthetic data (OpenPose folders,
calibrations, ground-truth tracks, marker videos) to DIR, then reports the limb-direction
error (upper arms, forearms, thighs, shins, spine, neck; degrees, by FK) for exact
keypoints, 2 px noise, both camera models, and the marker-video detection speed.

With ../shared/real-assets (or ``TOOLKIT_SHARED_ASSETS``): walk.bvh, and a synthetic jump
(a BVH written by tests/mocap_views.py, not motion capture), as subjects with their own
proportions, two pinhole cameras 4 m away at 25 and 50 fps, exact and 2 px noise, captured
with ``--keyframes all`` and ``auto`` (and, with noise, both again after ``--smooth savgol``)
and baked onto PHF and the canonical figure: limb errors against the subject's keypoints,
abdomen and chest against its own spine (its anatomy taken out, and in world directions,
see ``mocap_views.spine_errors``), the pelvis height at standing frames (walk: the T-pose
first frame; jump: before the crouch and after the landing; no compensation), keyframes
kept, and auto against all (the same solve, same smoothing).
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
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
    parser.add_argument("--real-only", action="store_true", help="only the real footage (../shared)")
    parser.add_argument("--heavy-only", action="store_true",
                        help="only the real footage's figures with BlazePose heavy (--detector blazepose-heavy)")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.heavy_only:
        print(json.dumps({"benchmark": "capture-real-heavy", **heavy_detector(args.out)}))
        return 0
    real = real_footage(args.out)
    if args.real_only:
        print(json.dumps({"benchmark": "capture-real", **real}))
        return 0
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
    rows.update(four_synthetic_views())
    print(json.dumps({"benchmark": "capture", "data": str(args.out), **rows, "real": real}))
    return 0


def walk_on_phf() -> dict:
    """The acceptance cases of the rest-pose retarget (see the module docstring): walk.bvh and a synthetic jump."""
    import os

    from mocap_views import (JUMP_STANDING_S, bone_angles, figure_errors, pinhole_pair, read_subject, render,
                             spine_errors, subject_keypoints, write_jump_bvh)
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
    scratch = Path(tempfile.mkdtemp())
    def gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return bone_angles(phf, a, phf, b).ravel()

    for label in ("walk", "jump (synthetic)"):
        for video_fps in (25.0, 50.0):
            if label == "walk":
                subject, motion = read_subject(shared / "bvh" / "walk.bvh", fps=video_fps)
            else:
                subject, motion = read_subject(write_jump_bvh(scratch / "jump.bvh", video_fps), fps=video_fps,
                                               unit=0.01)
            points = subject_keypoints(subject, motion)
            step = int(round(video_fps / 25))
            truth_points, truth_motion = points[::step], resample(motion, 25)
            times = np.arange(truth_points.shape[0]) / 25
            standing = times < 0.01   # walk.bvh: the T-pose first frame
            if label != "walk":
                standing = np.zeros(times.size, bool)
                for a, b in JUMP_STANDING_S:
                    standing |= (times >= a) & (times <= b)
            cams = pinhole_pair(points)
            for noise, smooth in ((0.0, None), (2.0, None), (2.0, "savgol")):
                front, side = render(cams, points, noise)
                poses = {}
                for mode in ("all", "auto"):
                    start = time.perf_counter()
                    result = capture_tracks(cams, front, side, "body25", video_fps=video_fps, fps=25,
                                            keyframe_mode=mode, smooth=smooth)
                    seconds = time.perf_counter() - start
                    row = {"keyframes": result.report["keyframe_count"], "frames": result.report["frames"],
                           "frame_pairs_per_s": round(points.shape[0] / seconds, 1),
                           "jitter_mm": result.report["keypoint_jitter_mm"], "hint": "hint" in result.report}
                    for name, figure in (("phf", phf), ("canonical", canonical)):
                        clip, _ = bake_motion(figure, result.tracks, fps=25)
                        limbs = figure_errors(figure, clip, truth_points)["limbs"]
                        spine = spine_errors(figure, clip, subject, truth_motion)
                        row[f"{name}_limbs_deg"] = [round(float(np.median(limbs)), 2),
                                                    round(float(np.percentile(limbs, 95)), 2)]
                        for part in ("abdomen", "chest", "abdomen_world", "chest_world"):
                            row[f"{name}_{part}_deg"] = [round(float(np.median(spine[part])), 2),
                                                         round(float(np.percentile(spine[part], 95)), 2)]
                        world = forward_kinematics(figure, clip)[..., :3, 3]
                        if name == "phf":
                            poses[mode] = world
                            hip = figure.index("hip")
                            n = min(world.shape[0], standing.size)
                            dev = world[:n, hip, 1][standing[:n]] - figure.rest_positions()[hip, 1]
                            row["phf_standing_pelvis_cm"] = round(100 * float(dev[np.argmax(np.abs(dev))]), 2)
                    key = f"{label} {video_fps:g} fps, {noise:g} px{', savgol' if smooth else ''}, {mode}"
                    rows[key] = row
                    print(f"{key:44s} keys {row['keyframes']:3d}/{row['frames']}  PHF limbs {row['phf_limbs_deg']} "
                          f"abdomen {row['phf_abdomen_deg']} chest {row['phf_chest_deg']} (world "
                          f"{row['phf_abdomen_world_deg']} "
                          f"{row['phf_chest_world_deg']})  standing pelvis {row['phf_standing_pelvis_cm']:+.1f} cm"
                          f"  canonical limbs {row['canonical_limbs_deg']}  jitter {row['jitter_mm']} mm "
                          f"({row['frame_pairs_per_s']:.0f} frame pairs/s)")
                g = gap(poses["auto"], poses["all"])
                rows[f"{label} {video_fps:g} fps, {noise:g} px{', savgol' if smooth else ''}, auto vs all"] = {
                    "median_deg": round(float(np.median(g)), 3), "p95_deg": round(float(np.percentile(g, 95)), 3)}
                print(f"{'':44s} auto against all on PHF: median {np.median(g):.3f} deg, "
                      f"p95 {np.percentile(g, 95):.3f} deg")
    return rows


DEMO = Path(os.environ.get("TOOLKIT_SHARED_ASSETS", Path(__file__).resolve().parents[2] / "shared" / "real-assets")
            ) / "video" / "pose2sim-demo-single"


def four_synthetic_views() -> dict:
    """The wave seen by 2 and 4 pinhole cameras around the subject (as the demo's), exact and with 2 px noise."""
    from test_capture import limb_errors
    from test_capture_real import observe, ring_cameras
    from toolkit.canonical import canonical_skeleton
    from toolkit.capture.pipeline import capture_views
    from toolkit.capture.sites import keypoint_positions
    from toolkit.creation import wave_motion

    skel, clip = canonical_skeleton(), wave_motion()
    points = keypoint_positions(skel, clip, "body25")
    ring = ring_cameras()
    rows = {}
    for label, cams in (("2 views", [ring[0], ring[3]]), ("4 views", ring)):
        for noise, triangulation in itertools.product((0.0, 2.0), ("dlt", "optimize")):
            result = capture_views(cams, observe(cams, points, noise=noise), "body25", video_fps=25, fps=25,
                                   fix_mirrors=True, triangulation=triangulation)
            errors = limb_errors(skel, clip, result.tracks)
            key = f"ring, {label}, {noise:g} px, {triangulation}"
            rows[key] = {"median_deg": round(float(np.median(errors)), 3),
                         "p95_deg": round(float(np.percentile(errors, 95)), 3)}
            print(f"{key:34s} median {rows[key]['median_deg']:6.3f} deg  p95 {rows[key]['p95_deg']:6.3f} deg")
    return rows


def _flexion(points: np.ndarray, a: str, b: str, c: str) -> np.ndarray:
    from toolkit.model.keypoints import LAYOUTS

    n = LAYOUTS["body25"]
    u = points[:, n.index(a)] - points[:, n.index(b)]
    v = points[:, n.index(c)] - points[:, n.index(b)]
    cos = np.sum(u * v, -1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
    return 180 - np.degrees(np.arccos(np.clip(cos, -1, 1)))


def real_footage(out: Path) -> dict:
    """The Pose2Sim demo (4 real cameras, 100 frames at 60 fps): speed, held-out views, refinement, lifting."""
    import resource

    from toolkit.capture.bones import constant_limb_lengths
    from toolkit.capture.calibration import read_calibration
    from toolkit.capture.detect import detect_video, detect_videos, to_layout
    from toolkit.capture.lift import lifted_points
    from toolkit.capture.mirror import fix_mirrored_views
    from toolkit.capture.optimize import optimize_triangulation, reprojection_of
    from toolkit.capture.pipeline import capture_views
    from toolkit.capture.refine import refine_rotations
    from toolkit.capture.triangulate import polish_points, triangulate_views
    from toolkit.model.keypoints import LAYOUTS

    if not DEMO.is_dir():
        print(f"real footage skipped: {DEMO} not found")
        return {}
    names = LAYOUTS["body25"]
    videos = DEMO / "videos"
    calib = DEMO / "calibration" / "Calib.qca.txt"
    rows: dict = {"load_average_at_start": round(os.getloadavg()[0], 2)}

    def cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    # 1. The two-video run, end to end (start-up, decode, detect, triangulate, solve, write), as a user runs it:
    #    a fresh process each time, so the imports count; CPU time is the child's (all its threads).
    import subprocess

    toolkit_exe = Path(sys.executable).parent / "toolkit"
    for label, extra in (("default (60 fps detected at 30)", []), ("every frame", ["--detect-fps", "0"]),
                         ("flip test (60 fps detected at 30)", ["--flip-test"])):
        load = round(os.getloadavg()[0], 2)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        wall = time.perf_counter()
        done = subprocess.run([str(toolkit_exe), "-q", "track", "--view", str(videos / "cam01.mp4"), "--view",
                               str(videos / "cam04.mp4"), "--calibration", str(calib), "-o", str(out / "tracks.csv"),
                               "--points", str(out / "points.trc"), "--report", str(out / "report.json"), *extra],
                              capture_output=True, text=True)
        wall = time.perf_counter() - wall
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        used = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        assert done.returncode == 0, done.stderr
        report = json.loads((out / "report.json").read_text())
        rows[f"two-video run, {label}"] = {"seconds": round(wall, 2), "frame_pairs_per_s": round(100 / wall, 1),
                                           "cpu_seconds": round(used, 2),
                                           "frame_pairs_per_cpu_s": round(100 / used, 1), "load_average_1min": load,
                                           "detector_fps_per_view": [v.get("detector_fps")
                                                                     for v in report["per_view"]]}
        print(f"two-video run, {label}: {wall:.1f} s = {100 / wall:.1f} frame pairs/s ({used:.1f} CPU s, "
              f"{100 / used:.1f} pairs per CPU second; load average {load})")
    # 2. The detector alone, one video on one thread.
    c0 = cpu()
    one = detect_video(videos / "cam01.mp4")
    rows["detector alone"] = {"frames_per_s": round(100 / one.seconds, 1),
                              "frames_per_cpu_s": round(100 / (cpu() - c0), 1),
                              "load_average_1min": round(os.getloadavg()[0], 2)}
    print(f"detector alone (cam01, 1080x1920): {100 / one.seconds:.1f} frames/s, "
          f"{rows['detector alone']['frames_per_cpu_s']} frames per CPU second")
    c0 = cpu()
    one_flip = detect_video(videos / "cam01.mp4", flip_test=True)
    rows["detector alone, flip test"] = {"frames_per_s": round(100 / one_flip.seconds, 1),
                                         "frames_per_cpu_s": round(100 / (cpu() - c0), 1),
                                         "load_average_1min": round(os.getloadavg()[0], 2)}
    print(f"detector alone with the flip test (cam01, both passes, two threads): {100 / one_flip.seconds:.1f} "
          f"frames/s, {rows['detector alone, flip test']['frames_per_cpu_s']} frames per CPU second")
    # 3. All four views, every frame.
    detections = detect_videos([videos / f"cam0{k}.mp4" for k in range(1, 5)])
    cams = read_calibration(calib)
    order = ["cam01", "cam02", "cam03", "cam04"]
    raw = {n: to_layout(d.keypoints) for n, d in zip(order, detections)}
    rows["frames_with_person"] = {n: int(d.found.sum()) for n, d in zip(order, detections)}
    fixed4, swapped = fix_mirrored_views([cams[n] for n in order], [raw[n] for n in order], "body25")
    fixed = dict(zip(order, fixed4))
    rows["mirrored_frames_fixed"] = {n: int(swapped[:, k].sum()) for k, n in enumerate(order)}
    frames_m = np.nonzero(swapped[:, 1])[0]
    print(f"mirror fixing (4 views): {rows['mirrored_frames_fixed']}; cam02 frames {frames_m.min()}-{frames_m.max()}")

    def held_out(c: dict, points: np.ndarray, raw: dict = raw, fixed: dict = fixed) -> dict:
        out_ = {}
        for against, label in ((raw, "vs_detector"), (fixed, "vs_detector_unmirrored")):
            errs = []
            for n in ("cam02", "cam03"):
                e = np.linalg.norm(c[n].project(points) - against[n][..., :2], axis=-1)
                errs.append(e[(against[n][..., 2] > 0.05) & np.isfinite(e)])
            out_[label] = {"median_px": round(float(np.median(np.concatenate(errs))), 2),
                           "cam02": round(float(np.median(errs[0])), 2), "cam03": round(float(np.median(errs[1])), 2)}
        return out_

    given_used = triangulate_views([cams[n] for n in order], fixed4, names).used

    def four(c: dict) -> tuple[np.ndarray, dict, np.ndarray]:
        cs = [c[n] for n in order]
        tri = triangulate_views(cs, fixed4, names)
        obs = tri.view_error[tri.used]
        plain = triangulate_views(cs, fixed4, names, outlier_px=np.inf)
        unpolished = triangulate_views(cs, fixed4, names, polish=False)
        # Like for like: the observations the calibration as given keeps (its outlier decisions), with these cameras.
        masked = [v.copy() for v in fixed4]
        for k, v in enumerate(masked):
            v[~given_used[..., k], 2] = 0.0
        same = triangulate_views(cs, masked, names, outlier_px=np.inf)
        opt = optimize_triangulation(cs, fixed4, names, tri.points, tri.used, fps=60)
        _, opt_error = reprojection_of(cs, fixed4, opt.points, tri.used, np.isfinite(tri.view_error))
        return tri.points, {"median_px_per_point": round(float(np.nanmedian(tri.error)), 2),
                            "median_px_per_observation": round(float(np.median(obs[np.isfinite(obs)])), 2),
                            "observations_dropped_as_outliers": tri.outliers,
                            "median_px_per_point_on_the_given_calibrations_observations":
                                round(float(np.nanmedian(same.error)), 2),
                            "plain_dlt_median_px_per_point": round(float(np.nanmedian(plain.error)), 2),
                            "unpolished_dlt_median_px_per_point": round(float(np.nanmedian(unpolished.error)), 2),
                            "unpolished_dlt_median_px_per_observation": round(float(np.median(
                                unpolished.view_error[unpolished.used])), 2),
                            "optimized_median_px_per_point": round(float(np.nanmedian(opt_error)), 2)}, opt.points

    def lengths(points: np.ndarray) -> dict:
        spreads = {}
        for a, b in (("LShoulder", "LElbow"), ("RShoulder", "RElbow"), ("LElbow", "LWrist"), ("RElbow", "RWrist"),
                     ("LHip", "LKnee"), ("RHip", "RKnee"), ("LKnee", "LAnkle"), ("RKnee", "RAnkle")):
            d = np.linalg.norm(points[:, names.index(a)] - points[:, names.index(b)], axis=-1)
            d = d[np.isfinite(d)]
            spreads[f"{a}-{b}"] = round(float(np.std(d) / np.mean(d) * 100), 2)
        return spreads

    # The reprojection polish of the DLT alone: its CPU time for the four views' 100 frames x 25 keypoints.
    tri4 = triangulate_views([cams[n] for n in order], fixed4, names, polish=False)
    stack4 = np.stack(fixed4, axis=2)
    weights4 = np.where(tri4.used, stack4[..., 2], 0.0)
    c0 = cpu()
    for _ in range(5):
        polish_points([cams[n] for n in order], stack4[..., :2], weights4, tri4.points)
    rows["polish of 100 frames x 25 keypoints x 4 views"] = {"cpu_seconds": round((cpu() - c0) / 5, 4),
                                                              "points": int(np.isfinite(tri4.points[..., 0]).sum())}
    print(f"reprojection polish (100 frames x 25 keypoints x 4 views): "
          f"{rows['polish of 100 frames x 25 keypoints x 4 views']['cpu_seconds']} CPU s")
    for label, c in (("calibration as given", cams), ("refined (4 views)", None)):
        if c is None:
            refined, info = refine_rotations([cams[n] for n in order], [raw[n] for n in order], "body25")
            c = dict(zip(order, refined))
            rows["refinement"] = info
        X4, rep4, X4_opt = four(c)
        plain = triangulate_views([c["cam01"], c["cam04"]], [raw["cam01"], raw["cam04"]], names)
        # The toolkit's two-view points: optimized over the clip (toolkit track's default) and plain DLT.
        two = capture_views([c["cam01"], c["cam04"]], [raw["cam01"], raw["cam04"]], "body25", video_fps=60, fps=25,
                            fix_mirrors=True, triangulation="optimize")
        two_dlt = capture_views([c["cam01"], c["cam04"]], [raw["cam01"], raw["cam04"]], "body25", video_fps=60,
                                fps=25, fix_mirrors=True, triangulation="dlt")
        entry = {"four_view_reprojection": rep4,
                 "plain_dlt_cam01_cam04_held_out": held_out(c, plain.points),
                 "toolkit_cam01_cam04_held_out": held_out(c, two.points),
                 "toolkit_dlt_cam01_cam04_held_out": held_out(c, two_dlt.points),
                 "two_view_vs_four_view_mm": round(float(np.nanmedian(np.linalg.norm(two.points - X4, axis=-1)))
                                                   * 1000, 1),
                 "two_view_dlt_vs_four_view_mm": round(float(np.nanmedian(np.linalg.norm(two_dlt.points - X4,
                                                                                         axis=-1))) * 1000, 1),
                 "two_view_optimization": two.report["triangulation"],
                 "two_view_reprojection_px": {"optimized": two.report["reprojection_px"],
                                              "dlt": two.report["reprojection_px_dlt"]},
                 "limb_length_spread_pct_two_views": lengths(two.points),
                 "limb_length_spread_pct_two_views_dlt": lengths(two_dlt.points),
                 # --constant-limbs: the spread after it is zero by construction; what it changed is what counts
                 "constant_limbs_frames_more_than_10pct_off_two_views_dlt": {
                     k: v["frames_off"] for k, v in constant_limb_lengths(two_dlt.points, names)[1].items()},
                 "limb_length_spread_pct_four_views": lengths(X4),
                 "limb_length_spread_pct_four_views_optimized": lengths(X4_opt)}
        rows[label] = entry
        print(f"{label}: 4-view reprojection {rep4}; held-out cam02+cam03 from cam01+cam04: plain DLT "
              f"{entry['plain_dlt_cam01_cam04_held_out']}, toolkit {entry['toolkit_cam01_cam04_held_out']}; "
              f"2-view vs 4-view {entry['two_view_vs_four_view_mm']} mm")
        print(f"  held-out from cam01+cam04 as plain DLT in the toolkit: {entry['toolkit_dlt_cam01_cam04_held_out']}")
        print(f"  limb length spread (std/mean %), two views, optimized (the default): "
              f"{entry['limb_length_spread_pct_two_views']}; as a DLT triangulates them: "
              f"{entry['limb_length_spread_pct_two_views_dlt']}; the optimization took "
              f"{entry['two_view_optimization']['seconds']} s")
    # 3b. The same with the flip test (each frame and its mirror image detected, pixels averaged: --flip-test),
    #     the held-out views compared with their own flip-test keypoints.
    flipped = detect_videos([videos / f"cam0{k}.mp4" for k in range(1, 5)], flip_test=True)
    raw_f = {n: to_layout(d.keypoints) for n, d in zip(order, flipped)}
    fixed4_f, swapped_f = fix_mirrored_views([cams[n] for n in order], [raw_f[n] for n in order], "body25")
    fixed_f = dict(zip(order, fixed4_f))
    flip_rows: dict = {"mirrored_frames_fixed": {n: int(swapped_f[:, k].sum()) for k, n in enumerate(order)}}
    given_used_f = None
    for label, c_f in (("calibration as given", cams), ("refined (4 views)", None)):
        if c_f is None:
            refined_f, flip_rows["refinement"] = refine_rotations([cams[n] for n in order],
                                                                  [raw_f[n] for n in order], "body25")
            c_f = dict(zip(order, refined_f))
        cs = [c_f[n] for n in order]
        tri = triangulate_views(cs, fixed4_f, names)
        if given_used_f is None:
            given_used_f = tri.used
        masked = [v.copy() for v in fixed4_f]
        for k, v in enumerate(masked):
            v[~given_used_f[..., k], 2] = 0.0
        same = triangulate_views(cs, masked, names, outlier_px=np.inf)
        obs = tri.view_error[tri.used]
        pair = [raw_f["cam01"], raw_f["cam04"]]
        two = capture_views([c_f["cam01"], c_f["cam04"]], pair, "body25", video_fps=60, fps=25, fix_mirrors=True,
                            triangulation="optimize")
        two_dlt = capture_views([c_f["cam01"], c_f["cam04"]], pair, "body25", video_fps=60, fps=25,
                                fix_mirrors=True, triangulation="dlt")
        flip_rows[label] = {
            "four_view_reprojection": {
                "median_px_per_point": round(float(np.nanmedian(tri.error)), 2),
                "median_px_per_observation": round(float(np.median(obs[np.isfinite(obs)])), 2),
                "observations_dropped_as_outliers": tri.outliers,
                "median_px_per_point_on_the_given_calibrations_observations": round(float(np.nanmedian(same.error)),
                                                                                    2)},
            "toolkit_cam01_cam04_held_out": held_out(c_f, two.points, raw_f, fixed_f),
            "toolkit_dlt_cam01_cam04_held_out": held_out(c_f, two_dlt.points, raw_f, fixed_f),
            "two_view_reprojection_px": {"optimized": two.report["reprojection_px"],
                                         "dlt": two.report["reprojection_px_dlt"]},
            "limb_length_spread_pct_two_views": lengths(two.points)}
        print(f"flip test, {label}: 4-view reprojection {flip_rows[label]['four_view_reprojection']}; held-out "
              f"cam02+cam03 from cam01+cam04: toolkit {flip_rows[label]['toolkit_cam01_cam04_held_out']}, as DLT "
              f"{flip_rows[label]['toolkit_dlt_cam01_cam04_held_out']}")
    rows["flip test"] = flip_rows
    # 4. One camera: BlazePose's own 3D, flexion against the (refined) four-view reconstruction; with the depth
    #    fit to constant limb lengths and the detector's mirror pass (what `toolkit track --view one.mp4` does),
    #    without the mirror pass, and without the fit (rays + BlazePose's relative depths only), and the signed
    #    gap per joint.
    joints = (("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist"), ("LHip", "LKnee", "LAnkle"),
              ("RHip", "RKnee", "RAnkle"))
    # The mirror pass's detections are the flip test's metric landmarks on the first pass's pixels: the two passes
    # are the same to the bit (tests/test_capture_real.py checks it), so they are not detected a third time.
    both_passes = [dataclasses.replace(d, world=f.world, mirror_pass=True) for d, f in zip(detections, flipped)]
    for key, fit, passes in (("one_view_flexion_vs_four_views_median_deg", True, both_passes),
                             ("one_view_flexion_vs_four_views_median_deg_without_mirror_pass", True, detections),
                             ("one_view_flexion_vs_four_views_median_deg_without_length_fit", False, both_passes),
                             ("one_view_flexion_vs_four_views_median_deg_with_flip_test", True, flipped)):
        lift, signed = {}, {}
        for n, d in zip(order, passes):
            P = lifted_points(d, c[n], fit=fit)
            diffs = [_flexion(P, *joint) - _flexion(X4, *joint) for joint in joints]
            lift[n] = round(float(np.nanmedian(np.abs(np.concatenate(diffs)))), 2)
            signed[n] = {joint[1]: round(float(np.nanmedian(x)), 1) for joint, x in zip(joints, diffs)}
        rows[key] = lift
        if passes is both_passes and fit:
            rows["one_view_flexion_signed_median_deg"] = signed
        label = ("" if passes is both_passes and fit else " (flip test: pixels averaged too)" if passes is flipped
                 else " (no mirror pass)" if fit else " (no length fit)")
        print(f"one view lifted{label}: elbow and knee flexion vs four views, "
              f"median |diff| deg: {lift}; signed (lifted minus four views): {signed}")
    # 5. The one-video run as a user runs it (a fresh process: start-up, decode, detect, lift, solve, write).
    load = round(os.getloadavg()[0], 2)
    wall = time.perf_counter()
    done = subprocess.run([str(toolkit_exe), "-q", "track", "--view", str(videos / "cam04.mp4"), "--calibration",
                           str(calib), "-o", str(out / "one.csv"), "--report", str(out / "one.json")],
                          capture_output=True, text=True)
    wall = time.perf_counter() - wall
    assert done.returncode == 0, done.stderr
    rows["one-video run (cam04, 100 frames)"] = {"seconds": round(wall, 2), "load_average_1min": load,
                                                 "detector_fps_both_passes":
                                                     json.loads((out / "one.json").read_text())["detector_fps"]}
    t0 = time.perf_counter()
    lifted_points(both_passes[3], c["cam04"])
    rows["one-video run (cam04, 100 frames)"]["lift_and_fit_seconds"] = round(time.perf_counter() - t0, 3)
    print(f"one-video run (cam04): {wall:.1f} s end to end (load average {load}); lifting with the length fit "
          f"{rows['one-video run (cam04, 100 frames)']['lift_and_fit_seconds']} s")
    # 6. The same four views with the heavy landmark model (`--detector blazepose-heavy`), when it is installed.
    rows["heavy detector"] = heavy_detector(out, (X4, c))
    return rows


def heavy_detector(out: Path, full_reference: tuple[np.ndarray, dict] | None = None) -> dict:
    """The demo's four views detected with BlazePose heavy: the detector's speed, the four-view reprojection
    (calibration as given and refined, computed as for the full model above) and the held-out views, the
    four-view `toolkit track --refine-calibration` run, and one view lifted (mirror pass and length fit, what
    `toolkit track --view one.mp4 --detector blazepose-heavy` does) against heavy's own refined four-view points
    and, given ``full_reference`` (the full model's refined four-view points and cameras), against those, with the
    one-video run of cam04."""
    import subprocess

    from toolkit.capture.calibration import read_calibration
    from toolkit.capture.detect import detect_video, detect_videos, to_layout
    from toolkit.capture.detectors import install_hint, model_folder
    from toolkit.capture.lift import lifted_points
    from toolkit.capture.mirror import fix_mirrored_views
    from toolkit.capture.optimize import optimize_triangulation, reprojection_of
    from toolkit.capture.refine import refine_rotations
    from toolkit.capture.triangulate import triangulate_views
    from toolkit.model.keypoints import LAYOUTS

    folder = model_folder()
    if not DEMO.is_dir() or folder is None or not (folder / "pose_landmark_heavy.tflite").is_file():
        print(f"heavy detector skipped: {DEMO} not found" if not DEMO.is_dir() else
              f"heavy detector skipped: {install_hint('blazepose-heavy')}")
        return {}
    names = LAYOUTS["body25"]
    videos = DEMO / "videos"
    calib = DEMO / "calibration" / "Calib.qca.txt"
    order = ["cam01", "cam02", "cam03", "cam04"]
    rows: dict = {}
    one = detect_video(videos / "cam01.mp4", detector="blazepose-heavy")
    rows["detector alone"] = {"frames_per_s": round(100 / one.seconds, 1),
                              "load_average_1min": round(os.getloadavg()[0], 2)}
    print(f"heavy detector alone (cam01, 1080x1920): {100 / one.seconds:.1f} frames/s")
    # With the mirror pass: its pixels are the plain pass's to the bit (tests/test_capture_real.py), the metric
    # landmarks those a one-view lift uses.
    detections = detect_videos([videos / f"{n}.mp4" for n in order], detector="blazepose-heavy", mirror_pass=True)
    cams = read_calibration(calib)
    raw = [to_layout(d.keypoints) for d in detections]
    fixed4, swapped = fix_mirrored_views([cams[n] for n in order], raw, "body25")
    rows["frames_with_person"] = {n: int(d.found.sum()) for n, d in zip(order, detections)}
    rows["mirrored_frames_fixed"] = {n: int(swapped[:, k].sum()) for k, n in enumerate(order)}
    for label in ("calibration as given", "refined (4 views)"):
        cs = [cams[n] for n in order]
        if label != "calibration as given":
            cs, info = refine_rotations(cs, raw, "body25")
            rows["refinement_deg"] = info["rotation_deg"]
        tri = triangulate_views(cs, fixed4, names)
        obs = tri.view_error[tri.used]
        opt = optimize_triangulation(cs, fixed4, names, tri.points, tri.used, fps=60)
        _, opt_error = reprojection_of(cs, fixed4, opt.points, tri.used, np.isfinite(tri.view_error))
        two = triangulate_views([cs[0], cs[3]], [raw[0], raw[3]], names)
        errs = []
        for k in (1, 2):
            e = np.linalg.norm(cs[k].project(two.points) - raw[k][..., :2], axis=-1)
            errs.append(e[(raw[k][..., 2] > 0.05) & np.isfinite(e)])
        rows[label] = {"four_view_reprojection": {
                           "median_px_per_point": round(float(np.nanmedian(tri.error)), 2),
                           "median_px_per_observation": round(float(np.median(obs[np.isfinite(obs)])), 2),
                           "observations_dropped_as_outliers": tri.outliers,
                           "optimized_median_px_per_point": round(float(np.nanmedian(opt_error)), 2)},
                       "plain_dlt_cam01_cam04_held_out_median_px": round(float(np.median(np.concatenate(errs))), 2)}
        print(f"heavy, {label}: 4-view reprojection {rows[label]['four_view_reprojection']}; held-out cam02+cam03 "
              f"from cam01+cam04, plain DLT: {rows[label]['plain_dlt_cam01_cam04_held_out_median_px']} px")
    # One camera with heavy's landmarks (bench rows as in real_footage's section 4), against heavy's refined
    # four-view points (tri.points, the cameras cs of the last round) and the full model's.
    joints = (("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist"), ("LHip", "LKnee", "LAnkle"),
              ("RHip", "RKnee", "RAnkle"))
    references = [("", tri.points, dict(zip(order, cs)))]
    if full_reference is not None:
        references.append(("_vs_full", *full_reference))
    for suffix, X4, c in references:
        for key, fit in (("one_view_flexion_vs_four_views_median_deg", True),
                         ("one_view_flexion_vs_four_views_median_deg_without_length_fit", False)):
            lift = {}
            for n, d in zip(order, detections):
                P = lifted_points(d, c[n], fit=fit)
                diffs = [_flexion(P, *joint) - _flexion(X4, *joint) for joint in joints]
                lift[n] = round(float(np.nanmedian(np.abs(np.concatenate(diffs)))), 2)
            rows[key + suffix] = lift
            print(f"heavy, one view lifted{'' if fit else ' (no length fit)'}: elbow and knee flexion vs "
                  f"{'the full model' if suffix else 'heavy'}'s four views, median |diff| deg: {lift}")
    toolkit_exe = Path(sys.executable).parent / "toolkit"
    views = [a for n in order for a in ("--view", str(videos / f"{n}.mp4"))]
    wall = time.perf_counter()
    done = subprocess.run([str(toolkit_exe), "-q", "track", *views, "--calibration", str(calib), "--refine-calibration",
                           "--detector", "blazepose-heavy", "-o", str(out / "heavy.csv"), "--report",
                           str(out / "heavy.json")], capture_output=True, text=True)
    wall = time.perf_counter() - wall
    assert done.returncode == 0, done.stderr
    report = json.loads((out / "heavy.json").read_text())
    rows["four-video track --refine-calibration"] = {
        "seconds": round(wall, 2), "reprojection_px": report["reprojection_px"],
        "reprojection_px_dlt": report["reprojection_px_dlt"],
        "detector_fps_per_view": [v.get("detector_fps") for v in report["per_view"]]}
    print(f"heavy, toolkit track of the four videos with --refine-calibration: {wall:.1f} s, reprojection "
          f"{report['reprojection_px']} (DLT {report['reprojection_px_dlt']})")
    load = round(os.getloadavg()[0], 2)
    wall = time.perf_counter()
    done = subprocess.run([str(toolkit_exe), "-q", "track", "--view", str(videos / "cam04.mp4"), "--calibration",
                           str(calib), "--detector", "blazepose-heavy", "-o", str(out / "one-heavy.csv"), "--report",
                           str(out / "one-heavy.json")], capture_output=True, text=True)
    wall = time.perf_counter() - wall
    assert done.returncode == 0, done.stderr
    rows["one-video run (cam04, 100 frames)"] = {"seconds": round(wall, 2), "load_average_1min": load,
                                                 "detector_fps_both_passes":
                                                     json.loads((out / "one-heavy.json").read_text())["detector_fps"]}
    print(f"heavy, one-video run (cam04): {wall:.1f} s end to end (load average {load})")
    return rows


if __name__ == "__main__":
    sys.exit(main())
