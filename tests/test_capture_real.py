"""Capture from real footage: the BlazePose detector on a real clip, calibration formats, N-view triangulation
with outlier views, mirror fixing, rotation refinement, TRC points and the bad-input cases."""
import json
import sys

import numpy as np
import pytest

from conftest import FIXTURES
from toolkit.capture.calibration import (pose2sim_toml, read_calibration,
                                         write_calibration)
from toolkit.capture.mirror import fix_mirrored_views
from toolkit.capture.pipeline import capture_views
from toolkit.capture.sites import keypoint_positions
from toolkit.capture.triangulate import triangulate_views
from toolkit.canonical import canonical_skeleton
from toolkit.cli import main
from toolkit.creation import wave_motion
from toolkit.errors import ReadError
from toolkit.io.trc import MarkerTrajectories, read_trc, write_trc
from toolkit.model.camera import Camera
from toolkit.model.keypoints import LAYOUTS, mirror_order

CLIP = FIXTURES / "video" / "pose2sim-demo"
BODY25 = LAYOUTS["body25"]


def ring_cameras(azimuths=(-53, 15, 145, -159), distance=4.0, f=1400.0) -> list[Camera]:
    """Pinhole cameras 1088x1920 around the origin at 1.2 m height, looking at (0, 1, 0), like the demo's."""
    K = np.array([[f, 0, 544], [0, f, 960], [0, 0, 1]])
    cams = []
    for k, az in enumerate(azimuths):
        a = np.radians(az)
        centre = np.array([distance * np.sin(a), 1.2, distance * np.cos(a)])
        forward = np.array([0, 1.0, 0]) - centre
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0, 1.0, 0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        cams.append(Camera(f"cam{k + 1:02d}", "pinhole", (1088, 1920), R, -R @ centre, K=K, dist=np.zeros(5)))
    return cams


@pytest.fixture(scope="module")
def wave_points():
    skel, clip = canonical_skeleton(), wave_motion()
    return skel, clip, keypoint_positions(skel, clip, "body25")


def observe(cams, points, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for cam in cams:
        px = cam.project(points)
        if noise:
            px = px + rng.normal(scale=noise, size=px.shape)
        out.append(np.concatenate([px, np.ones(px.shape[:2] + (1,))], axis=-1))
    return out


# --- N-view triangulation -------------------------------------------------------------------------------------

def test_n_view_triangulation_is_exact_and_drops_an_outlier_view(wave_points):
    points = wave_points[2][:20]
    cams = ring_cameras()
    views = observe(cams, points)
    tri = triangulate_views(cams, views, BODY25)
    assert np.nanmax(np.abs(tri.points - points)) < 1e-6 and tri.outliers == 0
    # One view's wrists are 80 px off in every frame: dropped there, the rest untouched.
    bad = [v.copy() for v in views]
    wrists = [BODY25.index("LWrist"), BODY25.index("RWrist")]
    bad[1][:, wrists, 1] += 80
    tri = triangulate_views(cams, bad, BODY25)
    assert np.nanmax(np.abs(tri.points - points)) < 1e-6
    assert not tri.used[:, wrists, 1].any() and tri.used[:, wrists][..., [0, 2, 3]].all()
    assert tri.outliers == 40
    # With only two views nothing can be told apart: kept, and the error shows.
    two = triangulate_views(cams[:2], bad[:2], BODY25)
    assert two.used[:, wrists].all() and np.nanmedian(two.error[:, wrists]) > 10


def test_confidence_weights_and_missing_views(wave_points):
    points = wave_points[2][:10]
    cams = ring_cameras()
    views = observe(cams, points, noise=1.0)
    views[3][..., 2] = 0.0                   # an empty view adds nothing
    tri3 = triangulate_views(cams, views, BODY25)
    ref = triangulate_views(cams[:3], views[:3], BODY25)
    assert np.allclose(tri3.points, ref.points, equal_nan=True)
    one = [v.copy() for v in views]
    for v in one[1:]:
        v[:, 0, 2] = 0.0                     # the nose seen by one view only: not triangulated
    assert np.isnan(triangulate_views(cams, one, BODY25).points[:, 0]).all()


@pytest.mark.parametrize("triangulation", ["dlt", "optimize"])
@pytest.mark.parametrize("count", [2, 4])
@pytest.mark.parametrize("noise", [0.0, 2.0])
def test_synthetic_accuracy_for_two_and_four_views(wave_points, count, noise, triangulation):
    from test_capture import limb_errors

    skel, clip, points = wave_points
    cams = ring_cameras()[:count] if count == 4 else [ring_cameras()[0], ring_cameras()[3]]
    result = capture_views(cams, observe(cams, points, noise=noise), "body25", video_fps=25, fps=25,
                           fix_mirrors=True, triangulation=triangulation)
    errors = limb_errors(skel, clip, result.tracks)
    assert np.median(errors) < (1.0 if noise == 0 else 3.0)
    assert all(v["mirrored_frames"] == 0 for v in result.report["per_view"])


def test_a_calibration_that_does_not_match_the_views_is_warned_of(wave_points):
    skel, clip, points = wave_points
    cams = [ring_cameras()[0], ring_cameras()[3]]
    views = observe(cams, points)
    assert "calibration does not match" not in capture_views(cams, views, "body25", video_fps=25,
                                                             fps=25).report.get("warning", "")
    from dataclasses import replace

    shifted = replace(cams[1], K=cams[1].K + [[0, 0, 0], [0, 0, 100], [0, 0, 0]])    # principal point 100 px off
    result = capture_views([cams[0], shifted], views, "body25", video_fps=25, fps=25)
    assert result.report["reprojection_px"]["median"] > 20
    assert "calibration does not match the views" in result.report["warning"]


# --- mirror fixing --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("count", [2, 3])
def test_a_mirrored_stretch_in_one_view_is_swapped_back(wave_points, count):
    points = wave_points[2][:60]
    cams = ring_cameras()[:count]
    views = observe(cams, points, noise=1.0)
    mirrored = [v.copy() for v in views]
    order = list(mirror_order("body25"))
    mirrored[1][20:45] = views[1][20:45][:, order]
    fixed, swapped = fix_mirrored_views(cams, mirrored, "body25")
    assert swapped[:, 1].sum() == 25 and swapped[20:45, 1].all() and not swapped[:, [0] + list(range(2, count))].any()
    assert all(np.array_equal(a, b) for a, b in zip(fixed, views))


# --- calibration formats --------------------------------------------------------------------------------------

def _qualisys_xml(cams: list[Camera]) -> str:
    """A Qualisys .qca.txt for OpenCV cameras of the toolkit's Y-up world (positions in mm, Z up, 1/64 px)."""
    to_z_up = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])            # (x, y, z)_Y-up -> Z-up
    parts = ['<?xml version="1.0"?>', "<calibration>", "<cameras>"]
    for cam in cams:
        R_z = cam.R @ to_z_up.T                                          # world Z-up -> OpenCV camera
        rows = np.diag([1.0, -1, -1]) @ R_z                              # Qualisys camera axes
        pos = to_z_up @ (-cam.R.T @ cam.t) * 1000
        r = {f"r{i + 1}{j + 1}": float(rows[i, j]) for i in range(3) for j in range(3)}
        pos = [float(p) for p in pos]
        w, h = cam.size
        parts += [f'<camera serial="{cam.name}">',
                  f'<fov_video left="0" top="0" right="{w - 1}" bottom="{h - 1}"/>',
                  "<transform " + " ".join(f'{k}="{v!r}"' for k, v in r.items()) +
                  f' x="{pos[0]!r}" y="{pos[1]!r}" z="{pos[2]!r}"/>',
                  f'<intrinsic focalLengthU="{cam.K[0, 0] * 64}" focalLengthV="{cam.K[1, 1] * 64}" '
                  f'centerPointU="{cam.K[0, 2] * 64}" centerPointV="{cam.K[1, 2] * 64}" radialDistortion1="0" '
                  f'radialDistortion2="0" radialDistortion3="0" tangentalDistortion1="0" '
                  f'tangentalDistortion2="0"/>', "</camera>"]
    return "\n".join(parts + ["</cameras>", "</calibration>"])


def _same_cameras(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for name in a:
        assert a[name].size == b[name].size
        assert np.allclose(a[name].R, b[name].R, atol=1e-9) and np.allclose(a[name].t, b[name].t, atol=1e-9)
        assert np.allclose(a[name].K, b[name].K) and np.allclose(a[name].dist, b[name].dist)


def test_qualisys_toml_and_json_give_the_same_cameras(tmp_path, wave_points):
    cams = ring_cameras()
    (tmp_path / "Calib.qca.txt").write_text(_qualisys_xml(cams))
    qca = read_calibration(tmp_path / "Calib.qca.txt")
    points = wave_points[2][:5]
    for cam in cams:          # Z-up millimeters became the toolkit's Y-up meters: the same projections
        assert np.allclose(qca[cam.name].project(points), cam.project(points), atol=1e-6)
    (tmp_path / "c.toml").write_bytes(write_calibration(tmp_path / "c.toml", qca))
    (tmp_path / "c.json").write_bytes(write_calibration(tmp_path / "c.json", qca))
    _same_cameras(qca, read_calibration(tmp_path / "c.toml"))
    _same_cameras(qca, read_calibration(tmp_path / "c.json"))
    assert "rotation = [" in pose2sim_toml(qca) and "[cam01]" in pose2sim_toml(qca)


def test_the_demo_calibration_in_three_formats(shared_assets, tmp_path):
    demo = shared_assets / "video" / "pose2sim-demo-single" / "calibration" / "Calib.qca.txt"
    qca = read_calibration(demo)
    assert list(qca) == ["cam01", "cam02", "cam03", "cam04"] and qca["cam01"].size == (1088, 1920)
    # Cameras stand about 1.9 m above the floor (Z-up 1896 mm became Y), looking at the subject near the origin.
    centres = {n: -c.R.T @ c.t for n, c in qca.items()}
    assert all(1.6 < c[1] < 2.2 for c in centres.values())
    assert all((c.R @ np.array([0, 1.0, 0]) + c.t)[2] > 2 for c in qca.values())
    for kind in ("json", "toml"):
        (tmp_path / f"c.{kind}").write_bytes(write_calibration(tmp_path / f"c.{kind}", qca))
        _same_cameras(qca, read_calibration(tmp_path / f"c.{kind}"))


@pytest.mark.parametrize("text, suffix, message", [
    ("hello", ".txt", "unknown kind of calibration"),
    ("<svg></svg>", ".qca.txt", "unknown kind of calibration"),
    ('[cam]\nname = "a"\nsize = [1, 1]\n', ".toml", "missing matrix, rotation, translation"),
    ("[cam", ".toml", "invalid TOML"),
])
def test_calibration_errors(tmp_path, text, suffix, message):
    (tmp_path / f"c{suffix}").write_text(text)
    with pytest.raises(ReadError, match=message):
        read_calibration(tmp_path / f"c{suffix}")


def test_a_singular_rotation_is_an_error(tmp_path):
    xml = _qualisys_xml(ring_cameras()[:1]).replace('r11="', 'r11="0" r11x="')
    (tmp_path / "c.qca.txt").write_text(xml)
    with pytest.raises(ReadError, match="camera 'cam01': transform: the rotation must be orthonormal"):
        read_calibration(tmp_path / "c.qca.txt")
    # entries so large that R @ R.T overflows: the same error, not a numpy warning on the way
    import warnings

    (tmp_path / "big.qca.txt").write_text(_qualisys_xml(ring_cameras()[:1]).replace('r11="', 'r11="1e300" r11x="'))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ReadError, match="camera 'cam01': transform: the rotation must be orthonormal"):
            read_calibration(tmp_path / "big.qca.txt")


# --- TRC ------------------------------------------------------------------------------------------------------

def test_trc_round_trip(tmp_path, wave_points):
    points = wave_points[2][:12].copy()
    points[3, 5] = np.nan
    markers = MarkerTrajectories(BODY25, points, 60.0)
    write_trc(tmp_path / "p.trc", markers)
    back = read_trc(tmp_path / "p.trc")
    assert back.names == BODY25 and back.rate == 60.0 and back.units == "m"
    assert np.allclose(back.points, points, atol=1e-6, equal_nan=True) and np.isnan(back.points[3, 5]).all()
    lines = (tmp_path / "p.trc").read_text().splitlines()
    assert lines[0].startswith("PathFileType\t4\t(X/Y/Z)") and lines[3].startswith("Frame#\tTime\tNose\t\t\tNeck")
    assert lines[4].startswith("\t\tX1\tY1\tZ1\tX2")


# --- the detector on real frames ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def clip_detections():
    from toolkit.capture.detect import detect_videos

    return detect_videos([CLIP / f"{c}.mp4" for c in ("cam01", "cam02", "cam04")])


def test_detector_on_a_real_clip(clip_detections):
    from toolkit.capture.detect import to_layout

    cams = read_calibration(CLIP / "calibration.json")
    assert [d.size for d in clip_detections] == [(540, 960), (540, 960), (544, 960)]
    assert all(d.fps == 60 and d.found.all() and d.keypoints.shape == (16, 33, 3) for d in clip_detections)
    views = [to_layout(d.keypoints, "body25") for d in clip_detections]
    cam_list = [cams[c] for c in ("cam01", "cam02", "cam04")]
    fixed, swapped = fix_mirrored_views(cam_list, views, "body25")
    assert swapped[:, [0, 2]].sum() == 0 and swapped[5:, 1].all() and not swapped[:5, 1].any()   # frame 41 on
    tri = triangulate_views([cam_list[0], cam_list[2]], [fixed[0], fixed[2]], BODY25)
    assert np.nanmedian(tri.error) < 6                      # half-size frames
    held_out = np.linalg.norm(cam_list[1].project(tri.points) - fixed[1][..., :2], axis=-1)
    assert np.nanmedian(held_out) < 12
    # BlazePose's metric landmarks: an adult's thighs and shins (the subject crouches in these frames).
    world = clip_detections[0].world
    thigh = np.linalg.norm(world[:, 23] - world[:, 25], axis=-1)
    shin = np.linalg.norm(world[:, 25] - world[:, 27], axis=-1)
    assert 0.3 < np.median(thigh) < 0.55 and 0.3 < np.median(shin) < 0.55


def test_the_mirror_pass_keeps_the_pixels_and_averages_the_depths(clip_detections):
    """One-view lifting's second, mirrored detector pass on real frames: the same person in every frame, the
    first pass's pixels unchanged, metric landmarks moved by averaging (not replaced, not mirrored)."""
    from toolkit.capture.detect import detect_video

    first = clip_detections[0]                                        # cam01, the plain pass
    both = detect_video(CLIP / "cam01.mp4", mirror_pass=True)
    assert both.mirror_pass and not first.mirror_pass and both.found.all()
    np.testing.assert_array_equal(both.keypoints, first.keypoints)
    moved = np.linalg.norm(both.world - first.world, axis=-1)           # (F, 33) meters
    assert 0.001 < np.median(moved) < 0.05                              # averaged with a close second estimate
    # the left and right of the metric landmarks stay the first pass's: the left hip is still its own hip
    left, right = first.world[:, 23], first.world[:, 24]
    merged_left = both.world[:, 23]
    assert np.all(np.linalg.norm(merged_left - left, axis=-1) < np.linalg.norm(merged_left - right, axis=-1))


def test_the_flip_test_averages_the_pixels_of_both_passes(clip_detections):
    """Flip test-time augmentation on real frames: the same person in every frame, the pixels moved by a pixel or
    two towards the mirrored pass's (not replaced, not mirrored), the metric landmarks the mirror pass's to the
    bit, and the detection says how it was made."""
    from toolkit.capture.detect import detect_video

    first = clip_detections[0]                                        # cam01, the plain pass
    flipped = detect_video(CLIP / "cam01.mp4", flip_test=True)
    mirror = detect_video(CLIP / "cam01.mp4", mirror_pass=True)
    assert flipped.flip_test and flipped.mirror_pass and not mirror.flip_test and not first.flip_test
    assert flipped.found.all() and flipped.keypoints.shape == first.keypoints.shape
    np.testing.assert_array_equal(flipped.world, mirror.world)       # the world part is the mirror pass's
    np.testing.assert_array_equal(mirror.keypoints, first.keypoints)  # and that pass keeps the pixels
    moved = np.linalg.norm(flipped.keypoints[..., :2] - first.keypoints[..., :2], axis=-1)   # (F, 33) px, 540x960
    assert 0.2 < np.median(moved) < 5
    assert not np.array_equal(flipped.keypoints[..., 2], first.keypoints[..., 2])   # visibilities averaged too
    assert np.all((flipped.keypoints[..., 2] >= 0) & (flipped.keypoints[..., 2] <= 1))
    lhip, rhip = first.keypoints[:, 23, :2], first.keypoints[:, 24, :2]
    merged = flipped.keypoints[:, 23, :2]                              # the left hip is still the left hip
    assert np.all(np.linalg.norm(merged - lhip, axis=-1) < np.linalg.norm(merged - rhip, axis=-1))


def test_detect_command_writes_openpose_json_that_track_reads(tmp_path, capsys):
    out = tmp_path / "kp"
    assert main(["detect", str(CLIP / "cam01.mp4"), str(CLIP / "cam04.mp4"), "-o", str(out)]) == 0
    assert "a person in 16 of 16 frames" in capsys.readouterr().out
    files = sorted((out / "cam01").glob("*.json"))
    assert len(files) == 16 and files[0].name == "cam01_000000000000_keypoints.json"
    person = json.loads(files[0].read_text())["people"][0]
    assert len(person["pose_keypoints_2d"]) == 75
    assert main(["track", "--view", str(out / "cam01"), "--view", str(out / "cam04"), "--calibration",
                 str(CLIP / "calibration.json"), "--fps", "60", "-o", str(tmp_path / "t.csv"), "--triangulation",
                 "dlt", "--report", str(tmp_path / "r.json")]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["points_limbs"] == "as triangulated (DLT)" and "triangulation" not in report
    assert main(["detect", str(CLIP / "cam01.mp4"), "-o", str(tmp_path / "b"), "--layout", "blazepose33"]) == 0
    first = json.loads(sorted((tmp_path / "b" / "cam01").glob("*.json"))[0].read_text())
    assert len(first["people"][0]["pose_keypoints_2d"]) == 99


def test_track_from_videos_with_points_and_report(tmp_path, capsys):
    from toolkit.io.tracks import read_tracks

    out = tmp_path / "t.csv"
    assert main(["track", "--detect-fps", "0", "--view", str(CLIP / "cam01.mp4"), "--view", str(CLIP / "cam04.mp4"), "--view",
                 str(CLIP / "cam02.mp4"), "--calibration", str(CLIP / "calibration.json"), "-o", str(out),
                 "--points", str(tmp_path / "p.trc"), "--report", str(tmp_path / "r.json"), "--refine-calibration",
                 "--write-calibration", str(tmp_path / "refined.toml"), "--constant-limbs",
                 "--detector", "blazepose-full"]) == 0      # full, the model that mirrors cam02 here (heavy does not)
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["points_limbs"].startswith("constant") and set(report["limb_lengths"]) >= {"RElbow-RWrist"}
    assert report["triangulation"]["method"] == "optimized" and "RElbow-RWrist" in report["limb_lengths_dlt"]
    assert report["video_fps"] == 60 and report["views"] == 3
    names = [v["name"] for v in report["per_view"]]
    assert names == ["cam01", "cam04", "cam02"] and report["per_view"][2]["mirrored_frames"] == 11
    assert all(v["people_in_view"] == 1 and v["other_person_dropped"] == 0 for v in report["per_view"])
    assert not any(v["flip_test"] for v in report["per_view"])          # not the default
    assert "the calibration 544x960" in report["per_view"][0]["notes"][0]
    assert report["refine_calibration"]["reprojection_px_after"] < report["refine_calibration"][
        "reprojection_px_before"]
    tracks = read_tracks(out)
    assert tracks.fps == 25 and tracks.times[-1] == pytest.approx(15 / 60, abs=1 / 25)    # 60 fps -> 25 fps
    points = read_trc(tmp_path / "p.trc")
    assert points.rate == 60 and points.points.shape == (16, 25, 3) and "LShoulder" in points.names
    assert set(read_calibration(tmp_path / "refined.toml")) == {"cam01", "cam04", "cam02"}
    forearm = np.linalg.norm(points.points[:, BODY25.index("RWrist")] - points.points[:, BODY25.index("RElbow")],
                             axis=-1)
    assert np.nanmax(forearm) - np.nanmin(forearm) < 1e-3 and np.isfinite(forearm).any()   # TRC: 3 decimals
    assert forearm[0] == pytest.approx(report["limb_lengths"]["RElbow-RWrist"]["median_m"], abs=1e-3)


def test_the_flip_test_options_of_detect_and_track(clip_detections, tmp_path, capsys):
    """`toolkit detect --flip-test` writes the averaged pixels (and says so); `toolkit track --flip-test` detects
    every view that way, says so per view, and its views agree at least as well as without it on the clip."""
    from toolkit.capture.detect import detect_video, to_layout

    assert main(["detect", "--flip-test", str(CLIP / "cam04.mp4"), "-o", str(tmp_path / "kp")]) == 0
    assert "flip test: each frame and its mirror image" in capsys.readouterr().out
    files = sorted((tmp_path / "kp" / "cam04").glob("*.json"))
    written = np.array([json.loads(f.read_text())["people"][0]["pose_keypoints_2d"] for f in files]).reshape(16, 25, 3)
    flipped = to_layout(detect_video(CLIP / "cam04.mp4", flip_test=True).keypoints)
    plain = to_layout(clip_detections[2].keypoints)                   # cam04 without the flip test
    np.testing.assert_allclose(written, flipped, atol=6e-4)             # 3 decimals in the files
    assert np.abs(written - plain).max() > 0.1
    reports = {}
    for label, extra in (("plain", []), ("flip", ["--flip-test"])):
        assert main(["track", "--detect-fps", "0", "--view", str(CLIP / "cam01.mp4"), "--view", str(CLIP / "cam04.mp4"),
                     "--calibration", str(CLIP / "calibration.json"), "--triangulation", "dlt", "-o",
                     str(tmp_path / f"{label}.csv"), "--report", str(tmp_path / f"{label}.json"), *extra]) == 0
        reports[label] = json.loads((tmp_path / f"{label}.json").read_text())
    assert [v["flip_test"] for v in reports["flip"]["per_view"]] == [True, True]
    assert [v["flip_test"] for v in reports["plain"]["per_view"]] == [False, False]
    assert reports["flip"]["reprojection_px"]["median"] < reports["plain"]["reprojection_px"]["median"]


def test_constant_limb_lengths_keep_directions_and_list_the_frames_off(wave_points):
    from toolkit.capture.bones import constant_limb_lengths, limb_length_spread

    _, _, points = wave_points
    i = {n: k for k, n in enumerate(BODY25)}
    held, report = constant_limb_lengths(points, BODY25)
    assert np.allclose(held, points, atol=1e-9)                 # a rigid figure's limbs are constant already
    assert all(r["frames_off"] == 0 and r["spread_pct"] < 1e-6 for r in report.values())
    bad = points.copy()
    bad[10:14, i["RWrist"]] = bad[10:14, i["RElbow"]] + 0.6 * (bad[10:14, i["RWrist"]] - bad[10:14, i["RElbow"]])
    bad[20, i["LKnee"]] += [0.0, 0.08, 0.0]
    bad[5, i["LAnkle"]] = np.nan
    spread = limb_length_spread(bad, BODY25)
    assert spread["RElbow-RWrist"]["spread_pct"] > 5 and spread["LShoulder-LElbow"]["spread_pct"] < 1e-6
    held, report = constant_limb_lengths(bad, BODY25)
    assert report["RElbow-RWrist"]["off_frames"] == [10, 11, 12, 13] and report["RElbow-RWrist"]["spread_pct"] > 5
    assert report["LHip-LKnee"]["frames_off"] == 1 and 20 in report["LKnee-LAnkle"]["off_frames"]
    after = limb_length_spread(held, BODY25)
    assert all(r["spread_pct"] < 1e-6 for r in after.values())
    for a, b in (("RElbow", "RWrist"), ("LHip", "LKnee"), ("LKnee", "LAnkle")):
        u, v = bad[:, i[b]] - bad[:, i[a]], held[:, i[b]] - held[:, i[a]]
        cos = np.sum(u * v, -1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
        assert np.allclose(cos[np.isfinite(cos)], 1.0)          # directions kept
    assert np.isnan(held[5, i["LAnkle"]]).all() and np.allclose(held[:, i["RElbow"]], bad[:, i["RElbow"]])


def test_one_video_is_lifted(tmp_path, capsys):
    out = tmp_path / "one.csv"
    assert main(["track", "--view", str(CLIP / "cam04.mp4"), "--calibration", str(CLIP / "calibration.json"),
                 "-o", str(out), "--points", str(tmp_path / "one.trc"), "--report", str(tmp_path / "r.json")]) == 0
    assert "lifted from one view (cam04, 60 fps)" in capsys.readouterr().out   # one view: every frame detected
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["views"] == 1 and "cannot resolve depth" in report["limitation"] and report["frames"] == 16
    assert "limb and torso lengths" in report["depth"] and "mirrored frames" in report["depth"]
    assert report["flip_test"] is False           # the one-view lift averages the landmarks, not the pixels
    assert report["points_limbs"] == "as lifted" and "LKnee-LAnkle" in report["limb_lengths"]
    points = read_trc(tmp_path / "one.trc").points
    legs = np.linalg.norm(points[:, BODY25.index("LHip")] - points[:, BODY25.index("LAnkle")], axis=-1)
    assert 0.6 < np.median(legs) < 1.1


# --- one person per video: composites of the clip with a second person -----------------------------------------

def _clip_frames(name: str) -> list:
    import cv2

    capture = cv2.VideoCapture(str(CLIP / f"{name}.mp4"))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            return frames
        frames.append(image)


def _composite(frame, second: bool, subject_scale=1.0, second_scale=0.9, hidden=False):
    """The subject (``frame``) on the left and, with ``second``, a mirrored copy scaled by ``second_scale`` on the
    right, on black; ``hidden`` covers the subject with grey. The canvas is the same with or without the copy."""
    import cv2

    a = cv2.resize(frame, None, fx=subject_scale, fy=subject_scale, interpolation=cv2.INTER_AREA)
    b = cv2.resize(frame[:, ::-1], None, fx=second_scale, fy=second_scale, interpolation=cv2.INTER_AREA)
    canvas = np.zeros((frame.shape[0], a.shape[1] + b.shape[1], 3), np.uint8)
    y = (frame.shape[0] - a.shape[0]) // 2
    canvas[y:y + a.shape[0], :a.shape[1]] = 90 if hidden else a
    if second:
        y = (frame.shape[0] - b.shape[0]) // 2
        canvas[y:y + b.shape[0], a.shape[1]:] = b
    return canvas


@pytest.fixture(scope="module")
def two_people(tmp_path_factory):
    """Detections of composites (lossless FFV1, 10 fps: the detector counts people every 10 frames) and of the same
    pixels without the second person."""
    import cv2

    from toolkit.capture.detect import detect_videos

    frames = _clip_frames("cam01")[:12]
    folder = tmp_path_factory.mktemp("two_people")
    hidden = (7, 8)
    cases = {
        "alone": [_composite(f, False) for f in frames],
        "beside": [_composite(f, True) for f in frames],                          # from the start, smaller
        "walks_in": [_composite(f, k >= 6) for k, f in enumerate(frames)],
        "alone_small_hidden": [_composite(f, False, 0.85, 1.0, k in hidden) for k, f in enumerate(frames)],
        # larger than the subject for frames 4-10, while the subject is hidden for two frames
        "larger_while_hidden": [_composite(f, 4 <= k <= 10, 0.85, 1.0, k in hidden) for k, f in enumerate(frames)],
    }
    for name, images in cases.items():
        writer = cv2.VideoWriter(str(folder / f"{name}.avi"), cv2.VideoWriter_fourcc(*"FFV1"), 10,
                                 images[0].shape[1::-1])
        for image in images:
            writer.write(image)
        writer.release()
    return dict(zip(cases, detect_videos([folder / f"{name}.avi" for name in cases])))


def _per_frame_px(a, b) -> np.ndarray:
    """(F,) median distance between two detections' keypoints, pixels."""
    return np.median(np.linalg.norm(a.keypoints[..., :2] - b.keypoints[..., :2], axis=-1), axis=1)


def test_one_person_video_gives_mediapipes_own_keypoints(clip_detections):
    """The graph cut in two gives, on a video with one person, what `solutions.pose.Pose` gives, to the bit."""
    import cv2

    from toolkit.capture.detect import require_mediapipe

    mediapipe = require_mediapipe()
    keypoints, world = [], []
    with mediapipe.solutions.pose.Pose(static_image_mode=False, model_complexity=1, smooth_landmarks=False,
                                       min_detection_confidence=0.5, min_tracking_confidence=0.5) as pose:
        for image in _clip_frames("cam01"):
            result = pose.process(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
            keypoints.append([(p.x * 540, p.y * 960, p.visibility) for p in result.pose_landmarks.landmark])
            world.append([(p.x, p.y, p.z) for p in result.pose_world_landmarks.landmark])
    assert np.array_equal(clip_detections[0].keypoints, np.array(keypoints))
    assert np.array_equal(clip_detections[0].world, np.array(world))
    assert all(d.people == 1 and d.dropped == 0 for d in clip_detections)


def test_a_smaller_second_person_from_the_start_is_not_followed(two_people):
    # MediaPipe's own choice (its detector's best score) is the smaller copy here: 465-546 px off in every frame.
    alone, beside = two_people["alone"], two_people["beside"]
    assert beside.found.all() and beside.people == 2 and beside.dropped == 0
    assert np.all(_per_frame_px(beside, alone) < 4)          # the subject in every frame (measured: 1.2-2.5 px)


def test_a_second_person_walking_in_changes_nothing(two_people):
    walks_in = two_people["walks_in"]
    assert walks_in.found.all() and walks_in.people == 2 and walks_in.dropped == 0
    assert np.all(_per_frame_px(walks_in, two_people["alone"]) < 1)


def test_the_subject_hidden_beside_a_larger_person_is_found_again(two_people):
    # Hidden in frames 7-8: MediaPipe's landmark model loses them at 7; at 8 its detector finds only the other
    # person (larger than the subject), which the followed one must not become; at 9 the subject is back.
    alone, other = two_people["alone_small_hidden"], two_people["larger_while_hidden"]
    assert np.array_equal(other.found, alone.found) and not other.found[[7, 8]].any() and alone.found.sum() == 10
    assert other.dropped == 1 and other.people == 2 and alone.people == 1
    assert np.all(_per_frame_px(other, alone)[other.found] < 4)


def test_detect_says_how_many_people_were_in_view(two_people, tmp_path, capsys):
    path = two_people["beside"].path
    assert main(["detect", str(path), "-o", str(tmp_path / "kp")]) == 0
    assert "2 people in view: followed the largest, 0 frames with only someone else" in capsys.readouterr().out


# --- bad input: exit 2, one line, no output -------------------------------------------------------------------

def _blank_video(path, fps, frames=4, size=(160, 120)):
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
    for _ in range(frames):
        writer.write(np.full((size[1], size[0], 3), 128, np.uint8))
    writer.release()


def test_bad_video_inputs(tmp_path, capsys):
    calib = str(CLIP / "calibration.json")
    out = tmp_path / "o.csv"

    def track(*views, calibration=calib):
        code = main(["track", *sum((["--view", str(v)] for v in views), []), "--calibration", calibration,
                     "-o", str(out), "--points", str(tmp_path / "p.trc")])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and not out.exists() and not (tmp_path / "p.trc").exists()
        return err

    (tmp_path / "cam01.mp4").write_bytes(b"not a video")
    assert "cannot open this video" in track(tmp_path / "cam01.mp4", CLIP / "cam04.mp4")
    assert "no camera of that name" in track(CLIP / "cam01.mp4", CLIP / "cam04.mp4", f"cam09={CLIP / 'cam02.mp4'}")
    (tmp_path / "c.yaml").write_text("a: 1\n")
    assert "unknown kind of calibration" in track(CLIP / "cam01.mp4", CLIP / "cam04.mp4",
                                                  calibration=str(tmp_path / "c.yaml"))
    bad = json.loads((CLIP / "calibration.json").read_text())
    bad["views"]["cam04"]["R"] = [[1, 0, 0], [0, 1, 0], [0, 0, 0]]
    (tmp_path / "singular.json").write_text(json.dumps(bad))
    assert "views.cam04.R" in track(CLIP / "cam01.mp4", CLIP / "cam04.mp4", calibration=str(tmp_path / "singular.json"))
    (tmp_path / "blank").mkdir()
    _blank_video(tmp_path / "blank" / "cam02.mp4", 60)
    assert "no person found" in track(CLIP / "cam01.mp4", tmp_path / "blank" / "cam02.mp4")
    _blank_video(tmp_path / "blank" / "cam04.mp4", 30)
    assert "frame rates differ" in track(CLIP / "cam01.mp4", tmp_path / "blank" / "cam04.mp4")


def test_without_mediapipe_a_video_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    for name in [m for m in sys.modules if m == "mediapipe" or m.startswith("mediapipe.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "mediapipe", None)       # what `import mediapipe` meets when it is absent
    code = main(["detect", str(CLIP / "cam01.mp4"), "-o", str(tmp_path / "kp")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "pip install --no-deps mediapipe==0.10.14" in err
    assert not (tmp_path / "kp").exists()


def test_the_detector_loads_only_pose_and_mediapipe_stays_whole():
    """require_mediapipe skips mediapipe/__init__ (matplotlib, Tasks); a later `import mediapipe` still has it all."""
    import subprocess

    pytest.importorskip("mediapipe.python.solutions.pose")
    code = ("import sys\n"
            "from toolkit.capture.detect import require_mediapipe\n"
            "pose = require_mediapipe().solutions.pose\n"
            "assert 'matplotlib' not in sys.modules and 'mediapipe.tasks' not in sys.modules\n"
            "import mediapipe\n"
            "assert mediapipe.solutions.pose is pose and mediapipe.__version__ == '0.10.14'\n"
            "assert mediapipe.solutions.drawing_utils.DrawingSpec and mediapipe.tasks.vision.PoseLandmarker\n"
            "from mediapipe.python.solutions import hands\n"
            "assert hands.Hands\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]


def test_views_match_cameras_by_name_else_in_order_and_fit_their_frames():
    from toolkit.capture.views import fit_camera, match_cameras, view_name
    from toolkit.errors import UsageError

    cams = {c.name: c for c in ring_cameras()[:2]}
    assert match_cameras(["cam02", "cam01"], cams, "c.json")[0] == ["cam02", "cam01"]
    names, notes = match_cameras(["left", "right"], cams, "c.json")
    assert names == ["cam01", "cam02"] and "by order" in notes[0]
    with pytest.raises(UsageError, match="view 'cam09'.*cameras: cam01, cam02"):
        match_cameras(["cam01", "cam09"], cams, "c.json")
    with pytest.raises(UsageError, match="two views are of camera 'cam01'"):
        match_cameras(["cam01", "cam01"], cams, "c.json")
    cam = cams["cam01"]
    same, note = fit_camera(cam, (1080, 1920), "v.mp4")
    assert same is cam and "1080x1920" in note
    half, note = fit_camera(cam, (544, 960), "v.mp4")
    assert np.allclose(half.K[:2], cam.K[:2] / 2) and "scaled by 0.5" in note
    points = np.array([[0.1, 1.0, 0.2]])
    assert np.allclose(half.project(points), cam.project(points) / 2)
    with pytest.raises(UsageError, match="calibrated for 1088x1920"):
        fit_camera(cam, (1920, 1080), "v.mp4")
    assert view_name(CLIP / "cam01.mp4") == "cam01"
