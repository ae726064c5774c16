"""Video capture: synthetic front and side views of the canonical figure doing the wave, back to tracks."""
import json

import numpy as np
import pytest

from mocap_views import render
from toolkit.canonical import canonical_skeleton
from toolkit.cli import main
from toolkit.creation import wave_motion
from toolkit.errors import ReadError
from toolkit.model.camera import FRONT_R, SIDE_R, Camera
from toolkit.capture.calibration import calibration_document, read_calibration
from toolkit.model.keypoints import LAYOUTS
from toolkit.capture.keypoints import read_keypoints, write_openpose
from toolkit.io.tracks import read_tracks
from toolkit.ops.bake import bake_tracks
from toolkit.capture.pipeline import capture_tracks
from toolkit.capture.sites import keypoint_positions
from toolkit.capture.triangulate import triangulate
from toolkit.ops.fk import forward_kinematics

LIMBS = [("lShldr", "lForeArm"), ("lForeArm", "lHand"), ("rShldr", "rForeArm"), ("rForeArm", "rHand"),
         ("lThigh", "lShin"), ("lShin", "lFoot"), ("rThigh", "rShin"), ("rShin", "rFoot"), ("hip", "neck"),
         ("neck", "head")]
K = np.array([[1000.0, 0, 640], [0, 1000, 360], [0, 0, 1]])
CAMERAS = {
    "orthographic": {"front": Camera("front", "orthographic", (1280, 720), FRONT_R, np.array([640, 700, 0.0]),
                                     scale=350.0),
                     "side": Camera("side", "orthographic", (1280, 720), SIDE_R, np.array([640, 700, 0.0]),
                                    scale=350.0)},
    "pinhole": {"front": Camera("front", "pinhole", (1280, 720), FRONT_R, -FRONT_R @ np.array([0, 1.0, 5.0]), K=K,
                                dist=np.zeros(5)),
                "side": Camera("side", "pinhole", (1280, 720), SIDE_R, -SIDE_R @ np.array([5.0, 1.0, 0]), K=K,
                               dist=np.zeros(5))},
}


@pytest.fixture(scope="module")
def truth():
    skel = canonical_skeleton()
    clip = wave_motion()
    return skel, clip, keypoint_positions(skel, clip, "body25")


views = render  # front and side keypoints of the cameras, with optional pixel noise


def limb_errors(skel, clip, tracks) -> np.ndarray:
    rec = bake_tracks(skel, tracks, fps=25)
    n = min(rec.frame_count, clip.frame_count)
    a, b = forward_kinematics(skel, rec)[:n], forward_kinematics(skel, clip)[:n]
    out = []
    for x, y in LIMBS:
        i, j = skel.index(x), skel.index(y)
        da, db = a[:, j, :3, 3] - a[:, i, :3, 3], b[:, j, :3, 3] - b[:, i, :3, 3]
        cos = np.sum(da * db, 1) / np.linalg.norm(da, axis=1) / np.linalg.norm(db, axis=1)
        out.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return np.concatenate(out)


@pytest.mark.parametrize("model", ["orthographic", "pinhole"])
def test_exact_keypoints_recover_the_limb_directions(truth, model):
    skel, clip, points = truth
    front, side = views(CAMERAS[model], points)
    result = capture_tracks(CAMERAS[model], front, side, "body25", video_fps=25, fps=25, keyframe_mode="auto")
    errors = limb_errors(skel, clip, result.tracks)
    assert np.median(errors) < 1.0 and np.percentile(errors, 95) < 3.0
    assert result.tracks.times.size == 201 and result.report["reprojection_px"]["median"] < 1e-6


def test_two_pixel_noise(truth):
    skel, clip, points = truth
    cams = CAMERAS["orthographic"]
    front, side = views(cams, points, noise=2.0)
    result = capture_tracks(cams, front, side, "body25", video_fps=25, fps=25, keyframe_mode="auto")
    errors = limb_errors(skel, clip, result.tracks)
    assert np.median(errors) < 3.0 and np.percentile(errors, 95) < 8.0
    assert 0.5 < result.report["reprojection_px"]["median"] < 2.0


def test_swapped_views_are_reported(truth):
    cams = CAMERAS["orthographic"]
    front, side = views(cams, truth[2])
    result = capture_tracks(cams, side, front, "body25", video_fps=25, keyframe_mode="all")
    assert "swapped" in result.report["warning"]
    pin = CAMERAS["pinhole"]
    front, side = views(pin, truth[2])
    assert "warning" in capture_tracks(pin, side, front, "body25", video_fps=25, keyframe_mode="all").report


def test_triangulation_is_exact_for_both_models(truth):
    for cams in CAMERAS.values():
        front, side = views(cams, truth[2][:5])
        tri = triangulate(cams, front, side, LAYOUTS["body25"])
        assert np.max(np.abs(tri.points - truth[2][:5])) < 1e-9


def test_cli_track_from_openpose_folders_end_to_end(truth, tmp_path, capsys):
    skel, clip, points = truth
    cams = CAMERAS["orthographic"]
    front, side = views(cams, points, noise=1.0)
    write_openpose(tmp_path / "front", front)
    write_openpose(tmp_path / "side", side)
    (tmp_path / "calib.json").write_text(json.dumps(calibration_document(cams)))
    assert set(read_calibration(tmp_path / "calib.json")) == {"front", "side"}
    assert read_keypoints(tmp_path / "front").shape == (201, 25, 3)
    out = tmp_path / "wave.csv"
    assert main(["track", "--front", str(tmp_path / "front"), "--side", str(tmp_path / "side"), "--calibration",
                 str(tmp_path / "calib.json"), "-o", str(out), "--fps", "25", "--report",
                 str(tmp_path / "report.json")]) == 0
    assert "wrote" in capsys.readouterr().out
    tracks = read_tracks(out)
    assert tracks.fps == 25 and tracks.times.size == 201
    assert np.median(limb_errors(skel, clip, tracks)) < 3.0
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["bone_lengths"]["LShoulder-LElbow"]["median_m"] == pytest.approx(0.29, abs=0.01)
    # And it bakes onto a figure.
    glb = tmp_path / "wave.glb"
    from conftest import FIXTURES
    figure = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
    assert main(["convert", str(figure), "--motion", str(out), "-o", str(glb)]) == 0


def test_bad_inputs(truth, tmp_path, capsys):
    cams = CAMERAS["orthographic"]
    front, side = views(cams, truth[2])
    write_openpose(tmp_path / "front", front)
    write_openpose(tmp_path / "short", side[:100])
    write_openpose(tmp_path / "nobody", np.zeros_like(side[:5]))
    (tmp_path / "calib.json").write_text(json.dumps(calibration_document(cams)))
    bad = calibration_document(cams)
    bad["views"]["side"]["R"] = [[1, 0, 0], [0, 1, 0]]
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    base = ["track", "--front", str(tmp_path / "front"), "-o", str(tmp_path / "o.csv")]
    # Views of different lengths: their common span, said in the report.
    assert main(base + ["--side", str(tmp_path / "short"), "--calibration", str(tmp_path / "calib.json"),
                        "--report", str(tmp_path / "span.json")]) == 0
    assert "common span" in json.loads((tmp_path / "span.json").read_text())["notes"][0]
    (tmp_path / "o.csv").unlink()
    capsys.readouterr()
    assert main(base + ["--side", str(tmp_path / "front"), "--calibration", str(tmp_path / "bad.json")]) == 2
    assert "views.side.R" in capsys.readouterr().err
    assert main(base + ["--side", str(tmp_path / "nobody"), "--calibration", str(tmp_path / "calib.json")]) == 2
    assert "has a person" in capsys.readouterr().err
    (tmp_path / "broken.mp4").write_bytes(b"not a video")
    assert main(["track", "--front", str(tmp_path / "broken.mp4"), "--side", str(tmp_path / "broken.mp4"),
                 "--calibration", str(tmp_path / "calib.json"), "-o", str(tmp_path / "o.csv")]) == 2
    assert "cannot open" in capsys.readouterr().err
    assert not (tmp_path / "o.csv").exists()


def test_marker_video_round_trip(truth, tmp_path):
    from toolkit.capture.markers import read_marker_video, write_marker_video

    cams = CAMERAS["orthographic"]
    px = cams["front"].project(truth[2][:10])
    visible = np.zeros(px.shape[:2], bool)
    for name in ("Neck", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist", "LHip", "RHip", "LKnee",
                 "RKnee"):
        visible[:, LAYOUTS["body25"].index(name)] = True
    write_marker_video(tmp_path / "m.mp4", px, visible, (1280, 720), 25, marker_pixels=18)
    found, fps, layout = read_marker_video(tmp_path / "m.mp4")
    assert fps == 25 and layout == "body25" and found.shape == (10, 25, 3)
    seen = found[..., 2] > 0
    assert seen[visible].mean() > 0.95 and not seen[~visible].any()
    assert np.max(np.linalg.norm(found[..., :2] - px, axis=-1)[seen]) < 2.0


def test_coco17_file(tmp_path):
    entries = [{"image_id": k, "keypoints": list(np.arange(51, dtype=float) + k), "score": 0.9} for k in range(3)]
    (tmp_path / "a.json").write_text(json.dumps(entries))
    assert read_keypoints(tmp_path / "a.json", "coco17").shape == (3, 17, 3)
    (tmp_path / "b.json").write_text("[]")
    with pytest.raises(ReadError, match="non-empty list"):
        read_keypoints(tmp_path / "b.json", "coco17")


MARKED = {"Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip", "RKnee",
          "RAnkle", "LHip", "LKnee", "LAnkle", "REar", "LEar"}


def render_marker_views(cameras, points, folder) -> None:
    """front.mp4 and side.mp4 with ArUco markers at the MARKED keypoints (1280x720, 25 fps).

    Markers are drawn right side first, so in the side view the near (left) side covers the far
    side where they overlap, as a body would.
    """
    from toolkit.capture.markers import write_marker_video

    names = LAYOUTS["body25"]
    for view in ("front", "side"):
        px = cameras[view].project(points)
        visible = np.array([[n in MARKED for n in names]] * px.shape[0])
        write_marker_video(folder / f"{view}.mp4", px, visible, (1280, 720), 25, marker_pixels=18)


def test_marker_videos_front_and_side(truth, tmp_path):
    """ArUco markers at the joints, the far side hidden behind the near side in the side view."""
    from toolkit.capture.markers import read_marker_video

    skel, clip, points = truth
    cams = CAMERAS["orthographic"]
    names = LAYOUTS["body25"]
    render_marker_views(cams, points, tmp_path)
    front, fps, _ = read_marker_video(tmp_path / "front.mp4")
    side, _, _ = read_marker_video(tmp_path / "side.mp4")
    assert (side[:, names.index("RHip"), 2] == 0).all()  # hidden: completed from the front view
    result = capture_tracks(cams, front, side, "body25", video_fps=fps, fps=25, keyframe_mode="auto")
    assert result.report["completed_from_one_view"] > 0 and "warning" not in result.report
    assert np.median(limb_errors(skel, clip, result.tracks)) < 2.0


def _render_board(camera, board_to_world, columns, rows, square, size=(1280, 720)):
    """A chessboard as ``camera`` sees it (white margin), by a homography of the board plane."""
    import cv2

    cells_x, cells_y = columns + 1, rows + 1
    ppm = 400  # board texture pixels per meter
    margin = square
    tex_w, tex_h = int((cells_x * square + 2 * margin) * ppm), int((cells_y * square + 2 * margin) * ppm)
    texture = np.full((tex_h, tex_w), 255, np.uint8)
    for i in range(cells_x):
        for j in range(cells_y):
            if (i + j) % 2 == 0:
                x0, y0 = int((margin + i * square) * ppm), int((margin + j * square) * ppm)
                texture[y0:y0 + int(square * ppm), x0:x0 + int(square * ppm)] = 0
    # Texture pixel (u, v) -> board point: inner corner (0, 0) is at the first cell's far corner.
    to_board = np.array([[1 / ppm, 0, -(margin + square)], [0, 1 / ppm, -(margin + square)], [0, 0, 1]])
    corners_tex = np.array([[0, 0], [tex_w, 0], [tex_w, tex_h], [0, tex_h]], float)
    board = np.hstack([(np.hstack([corners_tex, np.ones((4, 1))]) @ to_board.T)[:, :2], np.zeros((4, 1))])
    world = board @ board_to_world[:3, :3].T + board_to_world[:3, 3]
    image_pts = camera.project(world).astype(np.float32)
    H = cv2.getPerspectiveTransform(corners_tex.astype(np.float32), image_pts)
    return cv2.warpPerspective(texture, H, size, borderValue=255)


def test_calibrate_from_a_rendered_chessboard(tmp_path, capsys):
    import cv2

    from toolkit.capture.calibrate import world_from_board

    pin = CAMERAS["pinhole"]
    board = world_from_board(45.0, (-0.6, 1.6, 0.0))
    for name in ("front", "side"):
        image = _render_board(pin[name], board, 8, 5, 0.15)
        assert cv2.imwrite(str(tmp_path / f"{name}.png"), image)
    out = tmp_path / "calib.json"
    assert main(["calibrate", "--front", str(tmp_path / "front.png"), "--side", str(tmp_path / "side.png"),
                 "--board", "chessboard:8x5:0.15", "--origin=-0.6,1.6,0", "-o", str(out)]) == 0
    assert "RMS reprojection" in capsys.readouterr().out
    cams = read_calibration(out)
    for name in ("front", "side"):
        got, want = cams[name], pin[name]
        assert abs(got.K[0, 0] - want.K[0, 0]) / want.K[0, 0] < 0.03
        centre = -got.R.T @ got.t
        assert np.linalg.norm(centre - (-want.R.T @ want.t)) < 0.15   # camera ~5 m away: within 3 %
        angle = np.degrees(np.arccos(np.clip((np.trace(got.R @ want.R.T) - 1) / 2, -1, 1)))
        assert angle < 1.0
    assert main(["calibrate", "--front", str(tmp_path / "front.png"), "--side", str(tmp_path / "side.png"),
                 "--board", "chess:8x5", "-o", str(tmp_path / "x.json")]) == 2


def test_upper_arm_twist_puts_the_elbow_bend_on_its_hinge(truth):
    """With the elbow plane setting the upper arm's twist, the forearm turns about one hinge axis."""
    from toolkit.transforms import euler_to_matrix

    skel, clip, points = truth
    cams = CAMERAS["orthographic"]
    front, side = views(cams, points)
    tracks = capture_tracks(cams, front, side, "body25", video_fps=25, keyframe_mode="all").tracks
    rot = euler_to_matrix(tracks.angles("rForeArm"), "ZYX")
    angle = np.arccos(np.clip((np.trace(rot, axis1=1, axis2=2) - 1) / 2, -1, 1))
    bent = np.degrees(angle) > 20
    assert bent.sum() > 50
    axis = np.stack([rot[:, 2, 1] - rot[:, 1, 2], rot[:, 0, 2] - rot[:, 2, 0], rot[:, 1, 0] - rot[:, 0, 1]], 1)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    hinge = np.cross([-1.0, 0, 0], [0, 0, 1.0])  # the right upper arm's bone x its bend direction
    assert np.degrees(np.arccos(np.abs(axis[bent] @ hinge))).max() < 5.0


def test_one_euro_smoothing_reduces_jitter(truth):
    from toolkit.capture.filters import one_euro

    rng = np.random.default_rng(3)
    still = np.zeros((200, 1))
    noisy = still + rng.normal(scale=0.05, size=still.shape)
    assert np.std(one_euro(noisy, 25.0)) < 0.6 * np.std(noisy)  # jitter at rest is filtered hard
    skel, clip, points = truth
    cams = CAMERAS["orthographic"]
    front, side = views(cams, points, noise=2.0)
    plain = capture_tracks(cams, front, side, "body25", video_fps=25, keyframe_mode="all")
    filtered = capture_tracks(cams, front, side, "body25", video_fps=25, keyframe_mode="all", smooth="one-euro")
    assert np.median(limb_errors(skel, clip, filtered.tracks)) < np.median(limb_errors(skel, clip, plain.tracks))


def test_colored_blob_markers_and_keyframe_thumbnails(truth, tmp_path, capsys):
    import cv2

    from toolkit.capture.markers import read_marker_config, read_marker_video

    skel, clip, points = truth
    cams = CAMERAS["orthographic"]
    colors = {"LWrist": (0, 255, 255), "RWrist": (60, 255, 255)}   # HSV: red, green
    for view in ("front", "side"):
        px = cams[view].project(points[:12])
        writer = cv2.VideoWriter(str(tmp_path / f"{view}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 25, (1280, 720))
        for f in range(12):
            image = np.full((720, 1280, 3), 255, np.uint8)
            for name, hsv in colors.items():
                bgr = cv2.cvtColor(np.uint8([[hsv]]), cv2.COLOR_HSV2BGR)[0, 0].tolist()
                cv2.circle(image, tuple(int(v) for v in px[f, LAYOUTS["body25"].index(name)]), 8, bgr, -1)
            writer.write(image)
        writer.release()
    (tmp_path / "blobs.json").write_text(json.dumps({"blobs": {"LWrist": [[0, 150, 150], [8, 255, 255]],
                                                               "RWrist": [[50, 150, 150], [70, 255, 255]]}}))
    config = read_marker_config(tmp_path / "blobs.json")
    found, fps, _ = read_marker_video(tmp_path / "front.mp4", config)
    k = LAYOUTS["body25"].index("LWrist")
    assert (found[:, k, 2] == 1).all()
    assert np.max(np.linalg.norm(found[:, k, :2] - cams["front"].project(points[:12])[:, k], axis=1)) < 2.0
    from toolkit.capture.markers import write_keyframe_thumbnails
    written = write_keyframe_thumbnails(tmp_path / "front.mp4", tmp_path / "side.mp4", np.array([0, 5, 11]),
                                        tmp_path / "keys")
    assert [p.name for p in written] == ["keyframe_000000.png", "keyframe_000005.png", "keyframe_000011.png"]
    assert cv2.imread(str(written[0])).shape[0] == 240


def test_a_motion_from_bvh_round_trips_through_two_views(shared_assets):
    """walk.bvh retargeted onto the canonical figure, seen by two cameras, recovered."""
    from toolkit import io
    from toolkit.ops.resample import resample
    from toolkit.ops.retarget import retarget

    skel = canonical_skeleton()
    source = io.read(shared_assets / "bvh" / "walk.bvh")
    clip, _ = retarget(source.skeleton, source.animations[0], skel)
    clip = resample(clip, 25)
    points = keypoint_positions(skel, clip, "body25")
    cams = {"front": Camera("front", "orthographic", (1280, 720), FRONT_R, np.array([640, 700, 0.0]), scale=150.0),
            "side": Camera("side", "orthographic", (1280, 720), SIDE_R, np.array([640, 700, 0.0]), scale=150.0)}
    front, side = views(cams, points)
    result = capture_tracks(cams, front, side, "body25", video_fps=25, fps=25, keyframe_mode="all")
    errors = limb_errors(skel, clip, result.tracks)
    # Limbs come back exactly; the spine (hip to neck) is off by about 3.5 degrees: this walk leans
    # forward from the abdomen, and the pelvis's own tilt cannot be seen from the hips and the neck alone.
    assert np.median(errors) < 1.0 and np.percentile(errors, 95) < 5.0


def test_calibrate_from_a_rendered_charuco_board(tmp_path):
    import cv2

    from toolkit.capture.calibrate import _charuco, parse_board, world_from_board
    from toolkit.transforms import euler_to_matrix

    spec = parse_board("charuco:7x5:0.15:0.11")
    ppm = 600
    texture = _charuco(spec).generateImage((int(7 * 0.15 * ppm), int(5 * 0.15 * ppm)), marginSize=0)
    pin = CAMERAS["pinhole"]
    h, w = texture.shape
    # Texture pixel (u, v) -> board point with the first inner corner (one square in) at the origin.
    tex = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    board_pts = np.hstack([tex / ppm - 0.15, np.zeros((4, 1))])
    # Three poses per camera: the first (sorted by name) is the world placement, the others tighten the focal length.
    poses = [(45.0, (-0.6, 1.6, 0.0)), (25.0, (-0.4, 1.3, 0.3)), (65.0, (-0.7, 1.8, -0.2))]
    for name in ("front", "side"):
        (tmp_path / name).mkdir()
        for k, (yaw, origin) in enumerate(poses):
            board = world_from_board(90.0 - yaw if (k and name == "side") else yaw, origin)
            if k:  # tilt the extra poses too: views differing in tilt are what fix the focal length
                tilt = np.eye(4)
                tilt[:3, :3] = euler_to_matrix(np.radians([25.0 if k == 1 else -25.0, 0, 0]))
                board = board @ tilt
            world = board_pts @ board[:3, :3].T + board[:3, 3]
            H = cv2.getPerspectiveTransform(tex.astype(np.float32), pin[name].project(world).astype(np.float32))
            cv2.imwrite(str(tmp_path / name / f"{k}.png"),
                        cv2.warpPerspective(texture, H, (1280, 720), borderValue=255))
    out = tmp_path / "calib.json"
    assert main(["calibrate", "--front", str(tmp_path / "front"), "--side", str(tmp_path / "side"),
                 "--board", "charuco:7x5:0.15:0.11", "--origin=-0.6,1.6,0", "-o", str(out)]) == 0
    cams = read_calibration(out)
    for name in ("front", "side"):
        got, want = cams[name], pin[name]
        angle = np.degrees(np.arccos(np.clip((np.trace(got.R @ want.R.T) - 1) / 2, -1, 1)))
        # Measured on these renders: orientation within 0.2 deg, focal length within 6 % (from exact corners
        # the same solve gives 1000.0 px, so the rest is corner localisation on warped markers).
        assert angle < 1.0 and abs(got.K[0, 0] - 1000) < 80
        assert np.linalg.norm(-got.R.T @ got.t - (-want.R.T @ want.t)) < 0.4


def test_joint_limits_are_respected(truth, tmp_path, shared_assets):
    from toolkit.capture.solve import read_limits

    skel, clip, points = truth
    cams = CAMERAS["orthographic"]
    front, side = views(cams, points)
    free = capture_tracks(cams, front, side, "body25", video_fps=25, keyframe_mode="all")
    rz = free.tracks.channel("rShldr", "rz")
    assert rz.min() < -30
    limited = capture_tracks(cams, front, side, "body25", video_fps=25, keyframe_mode="all",
                             limits={"rShldr": {"rz": (-30.0, 30.0)}})
    assert limited.tracks.channel("rShldr", "rz").min() >= -30.0
    assert limited.report["clamped_to_limits"]["rShldr.rz"] == int(np.sum((rz < -30) | (rz > 30)))
    (tmp_path / "limits.json").write_text(json.dumps({"rShldr": {"rz": [-30, 30]}}))
    assert read_limits(tmp_path / "limits.json") == {"rShldr": {"rz": (-30.0, 30.0)}}
    phf = read_limits(shared_assets / "poser" / "PHF-LoRes.cr2")
    assert phf["lShldr"]["rx"] == (-60.0, 60.0)


def test_dropped_keypoints_are_filled(truth):
    skel, clip, points = truth
    cams = CAMERAS["orthographic"]
    front, side = views(cams, points, noise=1.0)
    rng = np.random.default_rng(7)
    for view in (front, side):
        view[rng.random(view.shape[:2]) < 0.1, 2] = 0.0  # a detector that misses 10 % of the joints
    result = capture_tracks(cams, front, side, "body25", video_fps=25, keyframe_mode="auto")
    assert sum(result.report["missing"].values()) > 0
    errors = limb_errors(skel, clip, result.tracks)
    assert np.median(errors) < 3.0 and np.percentile(errors, 95) < 10.0
