"""Optimisation-based triangulation (toolkit/capture/optimize.py): exact data stays exact, noise and a detector's
stretch of wrong frames come out nearer the truth than a DLT, and the two-view demo's limbs hold their lengths."""
import json

import numpy as np
import pytest

from test_capture_real import BODY25, observe, ring_cameras
from toolkit.capture.bones import limb_length_spread
from toolkit.capture.optimize import optimize_triangulation, segments_of
from toolkit.capture.pipeline import capture_views
from toolkit.capture.triangulate import triangulate_views
from toolkit.canonical import canonical_skeleton
from toolkit.capture.sites import keypoint_positions
from toolkit.creation import wave_motion
from toolkit.errors import ValidationError

WRIST, ELBOW = BODY25.index("RWrist"), BODY25.index("RElbow")


@pytest.fixture(scope="module")
def wave():
    return keypoint_positions(canonical_skeleton(), wave_motion(), "body25")[:60]


def two_views():
    ring = ring_cameras()
    return [ring[0], ring[3]]


def solve(cams, views, fps=25.0):
    tri = triangulate_views(cams, views, BODY25)
    return tri, optimize_triangulation(cams, views, BODY25, tri.points, tri.used, fps=fps)


def forearm(points):
    return np.linalg.norm(points[:, WRIST] - points[:, ELBOW], axis=-1)


def test_exact_views_stay_exact(wave):
    cams = two_views()
    tri, opt = solve(cams, observe(cams, wave))
    moved = np.linalg.norm(opt.points - wave, axis=-1)
    # The smoothness prior bends only the wave's sharpest turns (24 m/s^2 at 25 fps), by a millimeter or so.
    assert np.nanmedian(moved) < 1e-4 and np.nanmax(moved) < 3e-3
    assert opt.lengths["RElbow-RWrist"] == pytest.approx(float(forearm(wave)[0]), abs=1e-3)
    names = {f"{BODY25[a]}-{BODY25[b]}" for a, b in segments_of(BODY25)}
    assert {"LShoulder-LElbow", "RKnee-RAnkle", "LHip-RHip"} <= names and set(opt.lengths) <= names
    assert opt.report["method"] == "optimized" and opt.report["points"] == int(np.isfinite(wave[..., 0]).sum())


def test_a_wrong_start_is_solved_back_to_the_exact_points(wave):
    """Exact views, but the solve starts from points 2 cm (median) off and lengths off by as much: the answer
    is known (the true points, up to the smoothness prior's millimeter at the wave's sharpest turns), so a
    solver that returns its start, stops early or minimises something else fails here."""
    cams = two_views()
    views = observe(cams, wave)
    tri = triangulate_views(cams, views, BODY25)
    start = tri.points + np.random.default_rng(3).normal(0.0, 0.012, tri.points.shape)
    assert np.nanmedian(np.linalg.norm(start - wave, axis=-1)) > 0.015
    opt = optimize_triangulation(cams, views, BODY25, start, tri.used, fps=25.0)
    moved = np.linalg.norm(opt.points - wave, axis=-1)
    assert np.nanmedian(moved) < 2e-4 and np.nanmax(moved) < 3e-3
    for a, b in segments_of(BODY25):
        true = float(np.linalg.norm(wave[0, b] - wave[0, a]))
        assert opt.lengths[f"{BODY25[a]}-{BODY25[b]}"] == pytest.approx(true, abs=1e-3)
    report = opt.report
    assert report["cost_after"] < 1e-3 * report["cost_before"] and report["evaluations"] <= 30


def test_noise_comes_out_nearer_the_truth_with_steadier_limbs(wave):
    cams = two_views()
    tri, opt = solve(cams, observe(cams, wave, noise=2.0))
    dlt_err = np.nanmedian(np.linalg.norm(tri.points - wave, axis=-1))
    opt_err = np.nanmedian(np.linalg.norm(opt.points - wave, axis=-1))
    assert opt_err < 0.9 * dlt_err
    before, after = limb_length_spread(tri.points, BODY25), limb_length_spread(opt.points, BODY25)
    assert all(after[k]["spread_pct"] < before[k]["spread_pct"] for k in before)


@pytest.mark.parametrize("change", [-0.06, 0.06])
def test_a_wrist_detected_off_along_the_forearm_is_pulled_back_not_forced(wave, change):
    """The wrist placed 6 cm toward (or away from) the elbow in both views for 15 frames: the DLT's forearm
    shrinks (stretches) by that much; the optimisation takes most of it back (a soft prior: the views still
    count, no 0 %)."""
    cams = two_views()
    views = observe(cams, wave, noise=1.0)
    moved = wave.copy()
    d = wave[20:35, WRIST] - wave[20:35, ELBOW]
    moved[20:35, WRIST] += change * d / np.linalg.norm(d, axis=-1, keepdims=True)
    for cam, v in zip(cams, views):
        v[20:35, WRIST, :2] = cam.project(moved[20:35, WRIST])
    tri, opt = solve(cams, views)
    true = float(forearm(wave)[0])
    assert limb_length_spread(tri.points, BODY25)["RElbow-RWrist"]["spread_pct"] > 8
    spread = limb_length_spread(opt.points, BODY25)["RElbow-RWrist"]["spread_pct"]
    assert 0.5 < spread < 5
    worst_dlt = np.max(np.abs(forearm(tri.points) - true))
    worst_opt = np.max(np.abs(forearm(opt.points) - true))
    assert worst_dlt > 0.05 and worst_opt < 0.04
    # The limbs it did not touch keep their lengths, and the rest of the body does not move for it.
    assert limb_length_spread(opt.points, BODY25)["LElbow-LWrist"]["spread_pct"] < 1
    assert np.nanmedian(np.linalg.norm(opt.points - wave, axis=-1)) < 0.01


def test_one_views_wrong_wrist_counts_less(wave):
    """25 px off in one of two views for 15 frames (no third view to drop it by): the robust loss and the
    priors bring the wrist nearer the truth than the DLT puts it."""
    cams = two_views()
    views = observe(cams, wave, noise=1.0)
    views[1][20:35, WRIST, 1] += 25
    tri, opt = solve(cams, views)
    dlt_err = np.mean(np.linalg.norm(tri.points[20:35, WRIST] - wave[20:35, WRIST], axis=-1))
    opt_err = np.mean(np.linalg.norm(opt.points[20:35, WRIST] - wave[20:35, WRIST], axis=-1))
    assert opt_err < 0.75 * dlt_err


def test_missing_points_stay_missing_and_the_rest_is_solved(wave):
    cams = two_views()
    views = observe(cams, wave, noise=1.0)
    views[1][10:20, WRIST, 2] = 0.0                     # the wrist seen by one view: not triangulated
    tri, opt = solve(cams, views)
    assert np.isnan(opt.points[10:20, WRIST]).all() and np.isfinite(opt.points[:10, WRIST]).all()
    assert np.array_equal(np.isnan(opt.points), np.isnan(tri.points))
    empty = optimize_triangulation(cams, views, BODY25, np.full_like(wave, np.nan), tri.used, fps=25)
    assert empty.report["points"] == 0 and np.isnan(empty.points).all()


def test_capture_views_reports_the_dlt_beside_the_optimized_points(wave):
    cams = two_views()
    views = observe(cams, wave, noise=2.0)
    result = capture_views(cams, views, "body25", video_fps=25, fps=25, triangulation="optimize")
    report = result.report
    assert report["triangulation"]["method"] == "optimized" and report["triangulation"]["evaluations"] >= 2
    assert set(report["limb_lengths_dlt"]) >= {"RElbow-RWrist", "LKnee-LAnkle"}
    assert report["reprojection_px_dlt"]["median"] < report["reprojection_px"]["median"] < 3
    plain = capture_views(cams, views, "body25", video_fps=25, fps=25)
    assert "triangulation" not in plain.report and "limb_lengths_dlt" not in plain.report
    assert report["limb_lengths_dlt"] == limb_length_spread(
        triangulate_views(cams, views, BODY25).points, BODY25)
    with pytest.raises(ValidationError, match="dlt or optimize"):
        capture_views(cams, views, "body25", video_fps=25, triangulation="bundle")


def test_demo_two_views_hold_their_limb_lengths(shared_assets):
    """The demo's cam01 + cam04 as `toolkit track` triangulates them: the optimized points' limbs within 5 %,
    the DLT's spread still given (above 5 % there), held-out views cam02/cam03 no worse than the DLT's."""
    from toolkit.capture.calibration import read_calibration
    from toolkit.capture.detect import detect_videos, to_layout
    from toolkit.capture.mirror import fix_mirrored_views

    demo = shared_assets / "video" / "pose2sim-demo-single"
    cams = read_calibration(demo / "calibration" / "Calib.qca.txt")
    order = ("cam01", "cam02", "cam03", "cam04")
    detections = detect_videos([demo / "videos" / f"{n}.mp4" for n in order], max_fps=30)
    views = [to_layout(d.keypoints) for d in detections]
    pair = [cams["cam01"], cams["cam04"]]
    result = capture_views(pair, [views[0], views[3]], "body25", video_fps=30, fps=25, fix_mirrors=True,
                           triangulation="optimize")
    report = result.report
    limbs = ("LShoulder-LElbow", "LElbow-LWrist", "RShoulder-RElbow", "RElbow-RWrist", "LHip-LKnee", "LKnee-LAnkle",
             "RHip-RKnee", "RKnee-RAnkle")
    spread = limb_length_spread(result.points, BODY25)
    assert max(spread[k]["spread_pct"] for k in limbs) <= 5.0
    assert max(report["limb_lengths_dlt"][k]["spread_pct"] for k in limbs) > 5.0
    assert report["reprojection_px"]["median"] < report["reprojection_px_dlt"]["median"] + 1.0
    fixed, _ = fix_mirrored_views([cams[n] for n in order], views, "body25")
    dlt = triangulate_views(pair, [fixed[0], fixed[3]], BODY25)

    def held_out(points):
        errs = [np.linalg.norm(cams[order[v]].project(points) - views[v][..., :2], axis=-1)[views[v][..., 2] > 0.05]
                for v in (1, 2)]
        e = np.concatenate(errs)
        return float(np.median(e[np.isfinite(e)]))

    assert held_out(result.points) < held_out(dlt.points) + 1.0 < 30


# --- refining the rotations: rounds, and a like-for-like reprojection -------------------------------------------

def test_refinement_recovers_nudged_cameras_and_reports_like_for_like(wave):
    import cv2

    from toolkit.capture.refine import refine_rotations
    from toolkit.model.camera import Camera

    truth = ring_cameras()
    views = observe(truth, wave, noise=1.0)
    nudged = []
    for k, cam in enumerate(truth):
        turn = cv2.Rodrigues(np.radians([0.0, 0.8, 0.3]) * (k % 2))[0]      # cam02 and cam04 off by 0.85 deg
        centre = -cam.R.T @ cam.t
        R = turn @ cam.R
        nudged.append(Camera(cam.name, cam.model, cam.size, R, -R @ centre, K=cam.K, dist=cam.dist))
    worst = {}
    for rounds in (1, 2):
        refined, info = refine_rotations(nudged, views, "body25", rounds=rounds)
        assert info["rounds"] == rounds and info["rotation_deg"][1] == pytest.approx(0.85, abs=0.2)
        worst[rounds] = max(np.degrees(np.arccos(np.clip((np.trace(cam.R @ true.R.T) - 1) / 2, -1, 1)))
                            for cam, true in zip(refined, truth))
        assert info["reprojection_px_after"] < info["reprojection_px_before"]
        assert info["reprojection_px_after_same_observations"] < info["reprojection_px_before"]
        assert info["observations_dropped_after"] <= info["observations_dropped_before"]
    # The second round, on the observations the first round's cameras no longer drop, gets nearer still.
    assert worst[1] < 0.25 and worst[2] < 0.1 and worst[2] < worst[1]
