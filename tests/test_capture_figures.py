"""Captured tracks on any figure: rest-pose retarget, direction-only spine, root scaling, facing, auto keyframes.

The acceptance cases: walk.bvh (CMU), and a synthetic jump written as a BVH here, as the subject, with its own proportions (hip to neck
38 cm against the canonical 58), filmed at 50 fps by two pinhole cameras 4 m away, exact
and with 2 px noise, captured, and baked onto PHF, the real Poser figure (A-pose arms,
its own spine curve and size).
"""
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mocap_views import (BONE_PAIRS, bone_angles, figure_errors, pinhole_pair, read_subject, render, spine_errors,
                         subject_keypoints)
from test_capture import CAMERAS, views
from toolkit import io
from toolkit.canonical import canonical_skeleton
from toolkit.capture.keyframes import keyframes_within, parse_keyframe_mode, select_keyframes
from toolkit.capture.pipeline import capture_tracks, check_facing
from toolkit.capture.sites import keypoint_positions
from toolkit.cli import main
from toolkit.cli.convert import apply_motion
from toolkit.creation import wave_tracks
from toolkit.errors import UsageError, ValidationError
from toolkit.model import Skeleton
from toolkit.model.keypoints import LAYOUTS
from toolkit.ops.bake import bake_motion, bake_tracks, has_canonical_rest
from toolkit.ops.fk import forward_kinematics
from toolkit.transforms import axis_rotation, euler_to_matrix

VIDEO_FPS = 50.0


@pytest.fixture(scope="module")
def walk(request):
    from conftest import SHARED_ASSETS

    if not SHARED_ASSETS.is_dir():
        pytest.skip(f"real third-party assets not found at {SHARED_ASSETS} (the team's shared/ folder)")
    subject, motion = read_subject(SHARED_ASSETS / "bvh" / "walk.bvh", fps=VIDEO_FPS)
    points = subject_keypoints(subject, motion)
    phf = io.read(SHARED_ASSETS / "poser" / "PHF-LoRes.cr2")
    return {"subject": subject, "motion": motion, "points": points, "cameras": pinhole_pair(points), "phf": phf,
            "captures": {}}


def captured(walk, noise: float, mode: str):
    key = (noise, mode)
    if key not in walk["captures"]:
        front, side = render(walk["cameras"], walk["points"], noise)
        walk["captures"][key] = capture_tracks(walk["cameras"], front, side, "body25", video_fps=VIDEO_FPS, fps=25,
                                               keyframe_mode=mode)
    return walk["captures"][key]


def output_frames(walk) -> tuple:
    """The subject's keypoints and motion at the tracks' 25 fps."""
    from toolkit.ops.resample import resample

    return walk["points"][::2], resample(walk["motion"], 25)


@pytest.mark.parametrize("noise, median, p95", [(0.0, 2.0, 10.0), (2.0, 4.0, 15.0)])
def test_a_captured_walk_drives_phf_like_the_canonical_figure(walk, noise, median, p95):
    result = captured(walk, noise, "auto")
    points, motion = output_frames(walk)
    canonical = canonical_skeleton()
    for figure in (walk["phf"].skeleton, canonical):
        clip, _ = bake_motion(figure, result.tracks, fps=25)
        errors = figure_errors(figure, clip, points)["limbs"]
        assert np.median(errors) < median and np.percentile(errors, 95) < p95, figure.names[:3]
    assert "warning" not in result.report


@pytest.mark.parametrize("noise", [0.0, 2.0])
def test_abdomen_and_chest_follow_the_subjects_spine(walk, noise):
    """Within 10 degrees (median and p95) of the subject's own lumbar and thoracic segments, on PHF.

    As :func:`mocap_views.spine_errors` measures them: in the trunk's frame (the hips-to-shoulders
    line the keypoints show, whose direction the limb test compares), each skeleton's anatomy
    taken out (measured 2.0/2.7 abdomen, 2.7/4.1 chest exact). In world directions the abdomen is
    a constant 8 degrees off: walk.bvh's hip joints sit 3.5 cm ahead of and 10 cm below its spine,
    so its hip-to-shoulders line leans back of its spine, which no keypoint shows (the canonical
    figure's hips are under its spine).
    """
    points, motion = output_frames(walk)
    phf = walk["phf"].skeleton
    for mode in ("all", "auto"):
        tracks = captured(walk, noise, mode).tracks
        spine = spine_errors(phf, bake_motion(phf, tracks, fps=25)[0], walk["subject"], motion)
        for part in ("abdomen", "chest"):
            assert np.median(spine[part]) < 10.0 and np.percentile(spine[part], 95) < 10.0, (mode, part)
        assert 6.0 < np.median(spine["abdomen_world"]) < 10.0    # the subject's anatomy
    # The measure sees a spine that bends otherwise: the figure's abdomen bent 30 degrees more.
    c = tracks.columns.index("abdomen.rx")
    values = tracks.values.copy()
    values[:, c] += 30.0
    bent = spine_errors(phf, bake_motion(phf, replace(tracks, values=values), fps=25)[0], walk["subject"], motion)
    assert np.median(bent["abdomen"]) > 12.0 and np.median(bent["chest"]) > 12.0


def test_phf_limbs_match_the_canonical_figure_exactly(walk):
    """The same tracks give the same bone directions on PHF (A-pose rest) as on the canonical T-pose."""
    tracks = captured(walk, 0.0, "all").tracks
    phf = walk["phf"].skeleton
    canonical = canonical_skeleton()
    a = forward_kinematics(phf, bake_motion(phf, tracks, fps=25)[0])[..., :3, 3]
    b = forward_kinematics(canonical, bake_tracks(canonical, tracks, fps=25))[..., :3, 3]
    for (x, _), angles in zip(BONE_PAIRS, bone_angles(phf, a, canonical, b)):
        assert angles.max() < 1e-3, x


@pytest.mark.parametrize("noise, mode", [(0.0, "auto"), (2.0, "all"), (2.0, "auto")])
def test_pelvis_height_at_the_standing_frame_is_the_figures_own(walk, noise, mode, tmp_path):
    """Frame 0 of walk.bvh is a T-pose: with --compensation none PHF's pelvis is at its rest height."""
    from toolkit.io.tracks import write_tracks

    result = captured(walk, noise, mode)
    path = tmp_path / "walk.csv"
    write_tracks(result.tracks, path)
    posed, report = apply_motion(walk["phf"], path, fps=25, compensation="none")
    skel = posed.skeleton
    hip = forward_kinematics(skel, posed.animations[0])[:, skel.index("hip"), :3, 3]
    assert abs(hip[0, 1] - skel.rest_positions()[skel.index("hip"), 1]) < 0.03
    assert report["retarget"]["translation_scale"] == pytest.approx(1.08, abs=0.01)  # PHF's legs over 0.84 m
    # The walk covers 3.3 m along +Z; on PHF, scaled by its legs over the subject's.
    travelled = hip[-1, 2] - hip[0, 2]
    subject = walk["points"][-1, 8, 2] - walk["points"][0, 8, 2]
    assert travelled == pytest.approx(subject * 0.91 / 0.84, rel=0.03)


def _bone_angles(figure: Skeleton, a, b) -> np.ndarray:
    """Angles (degrees) between the bones of BONE_PAIRS of two posed copies of ``figure`` (F, J, 3) each."""
    return bone_angles(figure, a, figure, b).ravel()


@pytest.mark.parametrize("video_fps", [50.0, 25.0])
def test_auto_keyframes_stay_within_a_degree_of_all(walk, video_fps):
    """``auto`` within 1 degree (p95) of ``all``, the same per-frame solve, with fewer keyframes, exact and 2 px.

    No hidden smoothing: with noise every solved frame jitters (neck and head twist 10-14 degrees
    from the slerp of their neighbours), so ``auto`` drops only the 5 % of frames the p95 allows
    and the report hints at ``--smooth``. Measured keyframes: 87/144 exact, 137/144 with 2 px
    (50 fps); 64/72 and 69/72 (25 fps).
    """
    phf = walk["phf"].skeleton
    if video_fps == VIDEO_FPS:
        points, cams = walk["points"], walk["cameras"]
    else:
        from conftest import SHARED_ASSETS

        subject, motion = read_subject(SHARED_ASSETS / "bvh" / "walk.bvh", fps=video_fps)
        points = subject_keypoints(subject, motion)
        cams = pinhole_pair(points)
    frames = points.shape[0]

    def posed(tracks):
        return forward_kinematics(phf, bake_motion(phf, tracks, fps=25)[0])[..., :3, 3]

    for noise in (0.0, 2.0):
        front, side = render(cams, points, noise)
        auto, every = (capture_tracks(cams, front, side, "body25", video_fps=video_fps, fps=25, keyframe_mode=mode)
                       for mode in ("auto", "all"))
        assert every.report["keyframe_count"] == frames
        assert auto.report["keyframe_count"] < frames, (video_fps, noise)
        assert np.percentile(_bone_angles(phf, posed(auto.tracks), posed(every.tracks)), 95) < 1.0, (video_fps, noise)
        if noise:
            assert auto.report["keypoint_jitter_mm"] > 3.0 and "--smooth" in auto.report["hint"]
        else:
            assert auto.report["keypoint_jitter_mm"] < 3.0 and "hint" not in auto.report
            assert auto.report["keyframe_count"] < 0.9 * frames


def test_the_subjects_size_never_bends_the_spine(walk):
    """Scaled subjects (0.6x: hip to neck 23 cm) give the same rotations and, scaled to the figure, the same path."""
    from conftest import SHARED_ASSETS

    base = captured(walk, 0.0, "all").tracks
    for size in (0.6, 1.4):
        subject, motion = read_subject(SHARED_ASSETS / "bvh" / "walk.bvh", fps=VIDEO_FPS, size=size)
        points = subject_keypoints(subject, motion, site_scale=size)
        cams = pinhole_pair(points, distance=4.0 * size)
        front, side = render(cams, points)
        tracks = capture_tracks(cams, front, side, "body25", video_fps=VIDEO_FPS, fps=25,
                                keyframe_mode="all").tracks
        assert np.max(np.abs(tracks.values - base.values)) < 1e-4
    abdomen = euler_to_matrix(np.radians(base.angles("abdomen")), "ZYX")
    bend = np.degrees(np.arccos(np.clip((np.trace(abdomen, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert bend.max() < 20.0   # never folded (the issue saw 176 degrees)


def _a_pose(skeleton: Skeleton, degrees: float = 40.0, frame_turn: float = 25.0) -> Skeleton:
    """The canonical skeleton with its arms turned down, legs 10 % longer and the upper arms' frames rolled."""
    pos = skeleton.rest_positions().copy()
    for side, sign in (("l", -1.0), ("r", 1.0)):
        turn = axis_rotation("Z", np.radians(sign * degrees))
        shoulder = pos[skeleton.index(f"{side}Shldr")]
        for j, name in enumerate(skeleton.names):
            chain = j
            while chain >= 0 and skeleton.names[chain] != f"{side}Shldr":
                chain = skeleton.parents[chain]
            if chain >= 0 and name != f"{side}Shldr":
                pos[j] = shoulder + turn @ (pos[j] - shoulder)
    for name in ("lShin", "rShin", "lFoot", "rFoot", "lToe", "rToe"):
        pos[skeleton.index(name), 1] -= 0.05 if "Shin" in name else 0.09
    pos[:, 1] += 0.09
    local = np.tile(np.eye(4), (skeleton.joint_count, 1, 1))
    world_rot = np.tile(np.eye(3), (skeleton.joint_count, 1, 1))
    for j, p in enumerate(skeleton.parents):
        if skeleton.names[j] in ("lShldr", "rShldr"):
            world_rot[j] = axis_rotation("X", np.radians(frame_turn))
        elif p >= 0:
            world_rot[j] = world_rot[p]
        parent_rot = world_rot[p] if p >= 0 else np.eye(3)
        local[j, :3, :3] = parent_rot.T @ world_rot[j]
        local[j, :3, 3] = parent_rot.T @ (pos[j] - (pos[p] if p >= 0 else 0.0))
    return Skeleton(names=skeleton.names, parents=skeleton.parents, rest_local=local)


def test_tracks_mean_the_same_motion_on_an_a_pose_figure():
    canonical = canonical_skeleton()
    figure = _a_pose(canonical)
    assert has_canonical_rest(canonical) and not has_canonical_rest(figure)
    tracks = wave_tracks(seconds=2.0)
    reference = bake_tracks(canonical, tracks, fps=25)
    moved, report = bake_motion(figure, tracks, fps=25)
    assert report is not None and report["synthesized"] == ["BODY"]   # the root: whole-figure channels only
    a, b = forward_kinematics(figure, moved)[..., :3, 3], forward_kinematics(canonical, reference)[..., :3, 3]
    for (x, _), angles in zip(BONE_PAIRS, bone_angles(figure, a, canonical, b)):
        assert angles.max() < 1e-4, x
    # The pelvis moves as on the canonical figure, scaled by leg length (0.99 m against 0.90 m).
    pelvis = canonical.index("hip")
    scale = report["translation_scale"]
    assert scale == pytest.approx(0.99 / 0.90, abs=1e-3)
    shift = a[:, pelvis] - figure.rest_positions()[pelvis]
    assert np.allclose(shift, scale * (b[:, pelvis] - canonical.rest_positions()[pelvis]), atol=1e-9)
    # Applied on top of the figure's own rest (a Poser pose's meaning) the arms would point elsewhere.
    direct = forward_kinematics(figure, bake_motion(figure, tracks, fps=25, relative_to="figure")[0])[..., :3, 3]
    arm = figure.index("lForeArm"), figure.index("lShldr")
    d = direct[:, arm[0]] - direct[:, arm[1]]
    e = b[:, canonical.index("lForeArm")] - b[:, canonical.index("lShldr")]
    cos = np.sum(d * e, 1) / np.linalg.norm(d, axis=1) / np.linalg.norm(e, axis=1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).min() > 30
    with pytest.raises(ValidationError, match="relative_to"):
        bake_motion(figure, tracks, relative_to="rest")


def test_the_canonical_figure_bakes_tracks_as_they_are(figure):
    tracks = wave_tracks(seconds=1.0)
    direct = bake_tracks(figure.skeleton, tracks)
    moved, report = bake_motion(figure.skeleton, tracks)
    assert report is None and np.array_equal(moved.rotations, direct.rotations)


def test_body_channels_move_the_whole_figure():
    canonical = canonical_skeleton()
    figure = _a_pose(canonical)
    tracks = wave_tracks(seconds=1.0)
    turned = replace(tracks, columns=tracks.columns + ("BODY.ry", "BODY.tx"),
                     values=np.hstack([tracks.values, np.full((tracks.times.size, 1), 90.0),
                                       np.full((tracks.times.size, 1), 0.5)]))
    still = forward_kinematics(figure, bake_motion(figure, tracks)[0])[..., :3, 3]
    moved = forward_kinematics(figure, bake_motion(figure, turned)[0])[..., :3, 3]
    expected = still @ axis_rotation("Y", np.pi / 2).T + np.array([0.5, 0, 0])
    assert np.allclose(moved, expected, atol=1e-9)


@pytest.fixture(scope="module")
def turning():
    """The canonical figure waving while it turns round (0 to 180 degrees about +Y), orthographic views."""
    tracks = wave_tracks(seconds=4.0)
    turned = replace(tracks, columns=tracks.columns + ("hip.ry",),
                     values=np.hstack([tracks.values, 180.0 * tracks.times[:, None] / tracks.times[-1]]))
    skel = canonical_skeleton()
    points = keypoint_positions(skel, bake_tracks(skel, turned, fps=25), "body25")
    return points


def test_a_turn_is_a_turn_and_swapped_views_are_still_caught(turning):
    cams = CAMERAS["orthographic"]
    front, side = views(cams, turning)
    result = capture_tracks(cams, front, side, "body25", video_fps=25, keyframe_mode="auto")
    assert "warning" not in result.report
    facing = result.report["facing"]
    assert facing["mirrored_keyframes"] == [] and facing["turned_deg"] == pytest.approx(180, abs=3)
    assert abs(facing["yaw_deg"][0]) < 3 and abs(abs(facing["yaw_deg"][-1]) - 180) < 3
    swapped = capture_tracks(cams, side, front, "body25", video_fps=25, keyframe_mode="auto")
    assert "swapped" in swapped.report["warning"]
    assert len(swapped.report["facing"]["mirrored_keyframes"]) == swapped.report["facing"]["checked_keyframes"]


def test_a_detector_left_right_swap_is_reported_at_its_frames(turning):
    names = LAYOUTS["body25"]
    points = turning.copy()
    for a in ("Hip", "Shoulder", "Elbow", "Wrist", "Knee", "Ankle", "BigToe", "SmallToe", "Heel", "Eye", "Ear"):
        left, right = names.index("L" + a), names.index("R" + a)
        points[40:43, [left, right]] = points[40:43, [right, left]]
    report, warnings = check_facing(points, names, np.arange(points.shape[0]))
    assert report["mirrored_keyframes"] == [40, 41, 42]
    assert len(warnings) == 1 and "left and right keypoints swapped" in warnings[0]


def test_keyframe_modes():
    assert parse_keyframe_mode("auto") == ("auto", 1.0) and parse_keyframe_mode("auto:2.5") == ("auto", 2.5)
    assert parse_keyframe_mode("every:4") == ("every", 4.0) and parse_keyframe_mode("all") == ("all", 0.0)
    for bad in ("auto:0", "auto:-1", "auto:x", "every:0", "every:", "some"):
        with pytest.raises(UsageError, match="--keyframes"):
            parse_keyframe_mode(bad)
    assert select_keyframes(10, "every:4").tolist() == [0, 4, 8, 9]
    # A rotation at constant rate is reproduced by slerp exactly: its two ends suffice.
    angles = np.linspace(0, np.radians(150), 40)
    steady = np.stack([axis_rotation("X", a) for a in angles])[:, None]
    assert keyframes_within(steady, None, 0.1).tolist() == [0, 39]
    # A pelvis that stops and goes needs its corner.
    path = np.zeros((40, 3))
    path[20:, 0] = np.linspace(0, 1, 20)
    assert 19 in keyframes_within(steady, path, 1.0).tolist() or 20 in keyframes_within(steady, path, 1.0).tolist()


def test_auto_keyframes_bound_the_slerp_error(rng):
    """Any solved motion: slerp between the kept keyframes keeps every joint within the tolerance at p95 (local
    rotations, or world ones down a chain), none beyond 3x; and jitter that no slerp follows still lets frames go."""
    from toolkit.ops.resample import sample_quaternions
    from toolkit.transforms import matrix_to_quat, quat_to_matrix

    t = np.linspace(0, 2, 100)
    freq = rng.uniform(0.2, 1.0, size=(5, 3))
    angles = np.sin(t[:, None, None] * freq * 2 * np.pi) * np.radians(40)
    rotations = euler_to_matrix(angles.reshape(-1, 3), "ZYX").reshape(100, 5, 3, 3)
    chain = [-1, 0, 1, 2, 3]

    def world(local):
        out = local.copy()
        for j in range(1, 5):
            out[:, j] = out[:, j - 1] @ local[:, j]
        return out

    for tolerance in (0.5, 2.0, 5.0):
        for share in (0.0, 0.05):
            for parents in (None, chain):
                keys = keyframes_within(rotations, None, tolerance, share=share, parents=parents)
                assert keys[0] == 0 and keys[-1] == 99 and keys.size < 100
                back = quat_to_matrix(sample_quaternions(t[keys], matrix_to_quat(rotations[keys]), t))
                local = np.degrees(np.arccos(np.clip((np.trace(np.swapaxes(back, -1, -2) @ rotations, axis1=-2,
                                                               axis2=-1) - 1) / 2, -1, 1)))
                seen = world(back) if parents else back
                truth = world(rotations) if parents else rotations
                error = np.degrees(np.arccos(np.clip((np.trace(np.swapaxes(seen, -1, -2) @ truth, axis1=-2,
                                                               axis2=-1) - 1) / 2, -1, 1)))
                # Per joint at most ``share`` of the frames beyond the tolerance (its p95 within it); no local
                # rotation beyond 3 times it.
                assert np.all(np.mean(error > tolerance + 1e-6, axis=0) <= share), (tolerance, share, parents)
                assert local.max() <= 3 * tolerance + 1e-6
    assert keyframes_within(rotations, None, 5.0).size < keyframes_within(rotations, None, 0.5).size
    assert keyframes_within(rotations, None, 0.5).size <= keyframes_within(rotations, None, 0.5, share=0).size
    assert keyframes_within(rotations, None, 0.5, parents=chain).size >= keyframes_within(rotations, None, 0.5).size
    # 5 degrees of jitter on every frame: no two keys slerp within a degree of the frames between them,
    # yet the p95 allows 5 % of the frames to go (the cap grows to the jitter's own size).
    noisy = rotations @ euler_to_matrix(rng.normal(scale=np.radians(5), size=(500, 3)), "ZYX").reshape(100, 5, 3, 3)
    keys = keyframes_within(noisy, None, 1.0)
    assert 90 <= keys.size < 100
    assert keyframes_within(noisy, None, 1.0, share=0).size == 100


@given(seed=st.integers(0, 2**31), frames=st.integers(3, 60), joints=st.integers(1, 6),
       tolerance=st.floats(0.2, 5.0), jitter=st.sampled_from([0.0, 0.5, 3.0]), share=st.sampled_from([0.0, 0.05]),
       chain=st.booleans())
def test_auto_keyframes_hold_their_bounds_on_any_motion(seed, frames, joints, tolerance, jitter, share, chain):
    """The rule of ``--keyframes auto``, on any motion: the ends kept; per joint at most ``share`` of the frames
    beyond the tolerance (world rotations down a chain, or local ones); no local rotation beyond 3x the
    tolerance or 3x the joint's median difference from the slerp of its neighbours."""
    from toolkit.ops.resample import sample_quaternions
    from toolkit.transforms import matrix_to_quat, quat_to_matrix

    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 25
    angles = np.sin(t[:, None, None] * rng.uniform(0.1, 2.0, (joints, 3)) * 2 * np.pi + rng.uniform(0, 6, (joints, 3)))
    angles = angles * np.radians(60) + rng.normal(scale=np.radians(jitter) + 1e-12, size=angles.shape)
    rotations = euler_to_matrix(angles.reshape(-1, 3), "ZYX").reshape(frames, joints, 3, 3)
    parents = list(range(-1, joints - 1)) if chain else None
    keys = keyframes_within(rotations, None, tolerance, share=share, parents=parents)
    assert keys[0] == 0 and keys[-1] == frames - 1 and np.all(np.diff(keys) > 0)

    def angle(a, b):
        return np.degrees(np.arccos(np.clip((np.trace(np.swapaxes(a, -1, -2) @ b, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))

    def world(local):
        out = local.copy()
        for j in range(1, joints):
            out[:, j] = out[:, j - 1] @ local[:, j]
        return out

    back = quat_to_matrix(sample_quaternions(t[keys], matrix_to_quat(rotations[keys]), t))
    seen = angle(world(back), world(rotations)) if chain else angle(back, rotations)
    assert np.all(np.sum(seen > tolerance + 1e-6, axis=0) <= np.floor(share * frames))
    q = matrix_to_quat(rotations)
    middle = quat_to_matrix(sample_quaternions(np.array([0.0, 2.0]), np.stack([q[:-2], q[2:]]), np.array([1.0]))[0]) \
        if frames > 2 else rotations[1:-1]
    own = np.median(angle(middle, rotations[1:-1]), axis=0) if frames > 2 else np.zeros(joints)
    assert np.all(angle(back, rotations) <= 3 * np.maximum(tolerance, own) + 1e-6)


def test_cli_keyframes_auto_with_a_tolerance(tmp_path, capsys):
    import json

    from toolkit.capture.calibration import calibration_document
    from toolkit.capture.keypoints import write_openpose
    from toolkit.creation import wave_motion

    skel = canonical_skeleton()
    points = keypoint_positions(skel, wave_motion(seconds=2.0), "body25")
    cams = CAMERAS["orthographic"]
    front, side = views(cams, points)
    write_openpose(tmp_path / "front", front)
    write_openpose(tmp_path / "side", side)
    (tmp_path / "calib.json").write_text(json.dumps(calibration_document(cams)))
    base = ["track", "--front", str(tmp_path / "front"), "--side", str(tmp_path / "side"), "--calibration",
            str(tmp_path / "calib.json"), "-o", str(tmp_path / "wave.csv")]
    counts = {}
    for mode in ("auto", "auto:5"):
        assert main(base + ["--keyframes", mode, "--report", str(tmp_path / "r.json")]) == 0
        counts[mode] = json.loads((tmp_path / "r.json").read_text())["keyframe_count"]
    assert counts["auto:5"] < counts["auto"] < 51
    capsys.readouterr()
    assert main(base + ["--keyframes", "auto:none"]) == 2
    assert "--keyframes must be auto[:DEGREES]" in capsys.readouterr().err


def test_rest_only_decides_the_output_rest_pose(walk, tmp_path):
    """PHF read with --rest t-pose moves its limbs exactly as with its own rest pose."""
    from conftest import SHARED_ASSETS
    from toolkit.io.tracks import write_tracks

    path = tmp_path / "walk.csv"
    write_tracks(captured(walk, 0.0, "auto").tracks, path)
    poses = []
    for rest in ("figure", "t-pose"):
        figure = walk["phf"] if rest == "figure" else io.read(SHARED_ASSETS / "poser" / "PHF-LoRes.cr2", rest=rest)
        posed, _ = apply_motion(figure, path, fps=25, compensation="none")
        poses.append((posed.skeleton, forward_kinematics(posed.skeleton, posed.animations[0])[..., :3, 3]))
    (sa, a), (sb, b) = poses
    for (x, _), angles in zip(BONE_PAIRS, bone_angles(sa, a, sb, b)):
        assert angles.max() < 1e-3, x


@pytest.mark.parametrize("size", [0.8, 1.25])
def test_root_is_scaled_to_the_figure_and_a_jump_leaves_the_floor(size):
    """A smaller or larger subject jumping 30 cm: the tracks' pelvis path is the canonical figure's own."""
    tracks = wave_tracks(seconds=4.0)
    jump = np.clip(np.sin((tracks.times - 1.5) * np.pi / 0.8), 0, None) * (np.abs(tracks.times - 1.9) < 0.4)
    jumping = replace(tracks, columns=tracks.columns + ("hip.ty",),
                      values=np.hstack([tracks.values, 0.3 * jump[:, None]]))
    skel = canonical_skeleton()
    truth = bake_tracks(skel, jumping, fps=25)
    points = keypoint_positions(skel, truth, "body25") * size   # the subject, on the floor y = 0
    cams = CAMERAS["orthographic"]
    front, side = views(cams, points)
    result = capture_tracks(cams, front, side, "body25", video_fps=25, fps=25, keyframe_mode="all")
    assert result.report["body"]["root_scale"] == pytest.approx(1 / size, rel=1e-3)
    height = truth.translations[:, skel.index("hip"), 1] - skel.rest_local[skel.index("hip"), 1, 3]
    assert np.max(np.abs(result.tracks.channel("hip", "ty") - height)) < 0.005
    assert np.max(np.abs(result.tracks.channel("hip", "tx"))) < 0.005


@pytest.fixture(scope="module")
def jump(tmp_path_factory):
    """A synthetic countermovement jump (written as a BVH here, not motion capture) by a subject with its own
    proportions (legs 0.78 m), two pinhole cameras at 50 fps, exact and with 2 px noise, auto and all."""
    from mocap_views import JUMP_STANDING_S, write_jump_bvh

    subject, motion = read_subject(write_jump_bvh(tmp_path_factory.mktemp("jump") / "jump.bvh", VIDEO_FPS),
                                   fps=VIDEO_FPS, unit=0.01)
    points = subject_keypoints(subject, motion)
    cams = pinhole_pair(points)
    runs = {}
    for noise in (0.0, 2.0):
        front, side = render(cams, points, noise)
        for mode in ("all", "auto"):
            runs[noise, mode] = capture_tracks(cams, front, side, "body25", video_fps=VIDEO_FPS, fps=25,
                                               keyframe_mode=mode)
    times = np.arange(points[::2].shape[0]) / 25
    standing = np.zeros(times.size, bool)
    for a, b in JUMP_STANDING_S:
        standing |= (times >= a) & (times <= b)
    from toolkit.ops.resample import resample

    return {"subject": subject, "motion": resample(motion, 25), "points": points[::2], "runs": runs,
            "standing": standing}


def _jump_figures():
    """The A-pose figure always; PHF when the real assets are there."""
    from conftest import SHARED_ASSETS

    figures = [("a-pose", _a_pose(canonical_skeleton()))]
    if SHARED_ASSETS.is_dir():
        figures.append(("PHF", io.read(SHARED_ASSETS / "poser" / "PHF-LoRes.cr2").skeleton))
    return figures


@pytest.mark.parametrize("noise, median, p95", [(0.0, 2.0, 10.0), (2.0, 4.0, 15.0)])
def test_a_jump_drives_any_figure_and_lands_it_on_its_feet(jump, noise, median, p95):
    """Limbs within the bounds, pelvis at the figure's own standing height before the crouch and after the
    landing (no compensation: the tracks' hip height, scaled by leg length), the flight 25 cm scaled to the figure.

    Measured on PHF (50 fps): limbs 0.00/0.24 deg (all), 0.10/0.93 (auto, 31 of 160 keyframes) exact;
    2.10/5.14 (all), 2.07/5.10 (auto, 152 of 160) with 2 px; standing pelvis within 0.0 / 2.1 / 2.1 cm.
    """
    for label, figure in _jump_figures():
        rest_hip = figure.rest_positions()[figure.index("hip")]
        for mode in ("all", "auto"):
            result = jump["runs"][noise, mode]
            clip, report = bake_motion(figure, result.tracks, fps=25)
            errors = figure_errors(figure, clip, jump["points"])["limbs"]
            assert np.median(errors) < median and np.percentile(errors, 95) < p95, (label, mode)
            hip = forward_kinematics(figure, clip)[:, figure.index("hip"), :3, 3]
            n = min(hip.shape[0], jump["standing"].size)
            assert np.max(np.abs(hip[:n][jump["standing"][:n], 1] - rest_hip[1])) < 0.03, (label, mode)
            flight = hip[:, 1].max() - rest_hip[1]
            leg = report["translation_scale"] * 0.84 / 0.78   # the figure's leg over the subject's
            assert flight == pytest.approx(0.248 * leg, abs=0.03), (label, mode)
            spine = spine_errors(figure, clip, jump["subject"], jump["motion"])
            # The subject bends its lumbar and thoracic spine 17.5 and 10 degrees in the crouch with its pelvis
            # upright; the figure's spine follows the trunk line straight (measured chest p95 9.1 degrees at the
            # deepest crouch, median 0.0; in world directions 15 and 5.9, the 5.9 its anatomy, see spine_errors).
            for part in ("abdomen", "chest"):
                assert np.median(spine[part]) < 10 and np.percentile(spine[part], 95) < 10, (label, mode, part)
            assert "warning" not in result.report


def test_auto_keyframes_on_the_jump(jump):
    """Fewer keyframes than frames and within 1 degree (p95) of ``all``, exact and with 2 px."""
    frames = 160
    assert jump["runs"][0.0, "auto"].report["keyframe_count"] < 50       # measured 31 of 160
    assert jump["runs"][2.0, "auto"].report["keyframe_count"] < frames   # measured 152 of 160
    for label, figure in _jump_figures():
        for noise in (0.0, 2.0):
            posed = [forward_kinematics(figure, bake_motion(figure, jump["runs"][noise, m].tracks, fps=25)[0])[..., :3, 3]
                     for m in ("auto", "all")]
            assert np.percentile(_bone_angles(figure, *posed), 95) < 1.0, (label, noise)
