"""One camera: the depth fit that holds the limbs at constant lengths, on a synthetic jump seen from the front.

The jump (knees to 100 degrees of flexion) is filmed by a pinhole camera 4 m in front of
the subject, so the crouch happens mostly in depth, the direction one view cannot measure.
The detector's depths are the true ones plus per-frame noise; the fit must bring the elbow
and knee flexion back toward the truth without moving any point off its pixel's ray.
"""
import numpy as np
import pytest

from mocap_views import pinhole_pair, read_subject, subject_keypoints, write_jump_bvh
from toolkit.capture.detect import Detection, merge_mirror_pass
from toolkit.capture.lift import fit_segment_depths, lifted_points
from toolkit.model.keypoints import LAYOUTS, mirror_order

BODY25 = LAYOUTS["body25"]
FLEXION = (("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist"), ("LHip", "LKnee", "LAnkle"),
           ("RHip", "RKnee", "RAnkle"))


def flexion(points: np.ndarray, names, a: str, b: str, c: str) -> np.ndarray:
    """(F,) degrees, 0 for a straight limb."""
    u = points[:, names.index(a)] - points[:, names.index(b)]
    v = points[:, names.index(c)] - points[:, names.index(b)]
    cos = np.sum(u * v, -1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
    return 180 - np.degrees(np.arccos(np.clip(cos, -1, 1)))


def flexion_error(points: np.ndarray, truth: np.ndarray, names=BODY25) -> float:
    """Median |difference| of the four elbow and knee flexions, degrees."""
    return float(np.nanmedian(np.abs(np.concatenate([flexion(points, names, *j) - flexion(truth, names, *j)
                                                     for j in FLEXION]))))


@pytest.fixture(scope="module")
def jump(tmp_path_factory):
    """World keypoints (F, 25, 3) of the jump at 30 fps, and the front camera."""
    path = write_jump_bvh(tmp_path_factory.mktemp("jump") / "jump.bvh", 30.0)
    subject, motion = read_subject(path, fps=30.0, unit=0.01)
    points = subject_keypoints(subject, motion)
    return points, pinhole_pair(points)["front"]


def camera_frame(points, camera):
    """Rays (F, K, 3) scaled to z = 1 and depths (F, K) of world points in a camera."""
    local = points @ camera.R.T + camera.t
    return local / local[..., 2:], local[..., 2]


def test_exact_depths_stay_nearly_where_they_are(jump):
    points, camera = jump
    rays, depth = camera_frame(points, camera)
    fitted = fit_segment_depths(rays, depth, depth, np.ones(depth.shape), BODY25)
    # The limbs are rigid; the torso's sides are not quite (the spine bends in the crouch): a few cm at most.
    assert np.abs(fitted - depth).max() < 0.03
    assert flexion_error(rays * fitted[..., None], rays * depth[..., None]) < 0.5



def test_a_rigid_figure_comes_back_to_its_exact_depths(jump):
    # A rigid figure (the jump's first frame, turned and moved per frame) whose detector depths are exact, fitted to
    # its true segment lengths from depths 2 cm off (noise of mean zero per frame over the fitted keypoints, so the
    # mean depth is the truth's too): every residual is zero at the truth, and only there (the depth differences
    # along the connected segments and the mean fix every depth), so the fit must come back to it.
    from scipy.spatial.transform import Rotation

    from toolkit.capture.lift import FIT_SEGMENTS

    points, camera = jump
    local0 = points[0] @ camera.R.T + camera.t                       # (K, 3) camera axes
    centre = local0.mean(axis=0)
    rng = np.random.default_rng(8)
    turns = Rotation.from_euler("yx", np.c_[rng.uniform(-60, 60, 40), rng.uniform(-15, 15, 40)], degrees=True)
    local = (local0 - centre) @ turns.as_matrix().transpose(0, 2, 1) + centre + rng.normal(scale=0.2, size=(40, 1, 3))
    rays, depth = local / local[..., 2:], local[..., 2]
    keys = sorted({BODY25.index(n) for seg in FIT_SEGMENTS for n in seg})
    noise = rng.normal(scale=0.02, size=(40, len(keys)))
    start = depth.copy()
    start[:, keys] += noise - noise.mean(axis=1, keepdims=True)
    lengths = np.array([np.linalg.norm(local0[BODY25.index(p)] - local0[BODY25.index(q)]) for p, q in FIT_SEGMENTS])
    confidence = rng.uniform(0.5, 1.0, size=depth.shape)
    fitted = fit_segment_depths(rays, start, depth, confidence, BODY25, lengths=lengths)
    assert np.abs(start[:, keys] - depth[:, keys]).max() > 0.04
    assert np.abs(fitted[:, keys] - depth[:, keys]).max() < 1e-6

@pytest.mark.parametrize("noise_m, before_at_least, after_at_most", [(0.03, 6.0, 4.0), (0.05, 9.0, 7.0)])
def test_noisy_detector_depths_are_pulled_to_constant_limbs(jump, noise_m, before_at_least, after_at_most):
    points, camera = jump
    rays, depth = camera_frame(points, camera)
    noisy = depth + np.random.default_rng(1).normal(scale=noise_m, size=depth.shape)
    fitted = fit_segment_depths(rays, noisy, noisy, np.ones(depth.shape), BODY25)
    truth = rays * depth[..., None]
    before = flexion_error(rays * noisy[..., None], truth)
    after = flexion_error(rays * fitted[..., None], truth)
    assert before > before_at_least and after < after_at_most and after < 0.65 * before
    # The mean depth (the scale) of each frame stays; head, neck and feet move with what they hang from.
    fitted_keys = [BODY25.index(n) for n in ("LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist",
                                             "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle")]
    assert np.allclose(fitted[:, fitted_keys].mean(1), noisy[:, fitted_keys].mean(1), atol=2e-3)
    shoulders = [BODY25.index("LShoulder"), BODY25.index("RShoulder")]
    moved = (fitted - noisy)[:, shoulders].mean(1)
    for name in ("Nose", "Neck", "LEar"):
        assert np.allclose(fitted[:, BODY25.index(name)] - noisy[:, BODY25.index(name)], moved)
    ankle = BODY25.index("LAnkle")
    for name in ("LHeel", "LBigToe"):
        assert np.allclose(fitted[:, BODY25.index(name)] - noisy[:, BODY25.index(name)], (fitted - noisy)[:, ankle])


def test_frames_with_a_missing_limb_keypoint_are_left_alone(jump):
    points, camera = jump
    rays, depth = camera_frame(points, camera)
    noisy = depth + np.random.default_rng(2).normal(scale=0.05, size=depth.shape)
    noisy[3, BODY25.index("RKnee")] = np.nan
    fitted = fit_segment_depths(rays, noisy, noisy, np.ones(depth.shape), BODY25)
    assert np.array_equal(fitted[3], noisy[3], equal_nan=True)
    assert np.all(np.isfinite(fitted[4])) and not np.allclose(fitted[4], noisy[4])


def _detection(points33, camera, depth_noise_m, seed=0):
    """A BlazePose-like detection of world points: exact pixels, camera-axis metric landmarks around the hips
    with noisy depths."""
    names = LAYOUTS["blazepose33"]
    local = points33 @ camera.R.T + camera.t
    pixels = camera.project(points33)
    hips = (local[:, names.index("LHip")] + local[:, names.index("RHip")]) / 2
    world = local - hips[:, None]
    world[..., 2] += np.random.default_rng(seed).normal(scale=depth_noise_m, size=world.shape[:2])
    keypoints = np.concatenate([pixels, np.ones(pixels.shape[:2] + (1,))], axis=-1)
    return Detection(path=None, keypoints=keypoints, world=world, fps=30.0, size=camera.size, seconds=1.0)


def _as_blazepose33(points25: np.ndarray) -> np.ndarray:
    """BODY_25 points (F, 25, 3) as BlazePose's 33 landmarks: the same point where both have it, the nearest
    one where BODY_25 lacks it (inner and outer eyes at the eye, mouth at the nose, hands at the wrist, foot
    index at the big toe)."""
    nearest = {"EyeInner": "Eye", "EyeOuter": "Eye", "Pinky": "Wrist", "Index": "Wrist", "Thumb": "Wrist",
               "FootIndex": "BigToe"}
    out = []
    for name in LAYOUTS["blazepose33"]:
        if name.startswith("Mouth"):
            name = "Nose"
        elif name[1:] in nearest:
            name = name[0] + nearest[name[1:]]
        out.append(points25[:, BODY25.index(name)])
    return np.stack(out, axis=1)


def test_lifted_points_from_one_camera_recover_the_flexion(jump):
    truth25, camera = jump
    truth33 = _as_blazepose33(truth25)
    detection = _detection(truth33, camera, 0.05)
    plain = lifted_points(detection, camera, fit=False)
    fitted = lifted_points(detection, camera)
    assert flexion_error(fitted, truth25) < 0.75 * flexion_error(plain, truth25)
    # Every point stays on its pixel's ray: the image is matched exactly.
    assert np.nanmax(np.abs(camera.project(fitted) - camera.project(truth25))) < 0.01


def test_thigh_and_shin_are_held_at_one_common_length(jump):
    # A knee placed 4 cm up the leg: the thigh looks shorter and the shin longer, by as much. The fit holds both
    # at their common mean (as far as the image allows: a segment cannot be shorter than it looks), unless told
    # not to.
    points, camera = jump
    hip, knee, ankle = (BODY25.index(n) for n in ("LHip", "LKnee", "LAnkle"))
    moved = points.copy()
    thigh = points[:, hip] - points[:, knee]
    moved[:, knee] += 0.04 * thigh / np.linalg.norm(thigh, axis=-1, keepdims=True)
    rays, depth = camera_frame(moved, camera)
    noisy = depth + np.random.default_rng(3).normal(scale=0.03, size=depth.shape)

    def gap(z):
        lengths = [np.median(np.linalg.norm(rays[:, a] * z[:, a, None] - rays[:, b] * z[:, b, None], axis=-1))
                   for a, b in ((hip, knee), (knee, ankle))]
        return lengths[1] - lengths[0]

    separate = gap(fit_segment_depths(rays, noisy, noisy, np.ones(depth.shape), BODY25, equal=()))
    pooled = gap(fit_segment_depths(rays, noisy, noisy, np.ones(depth.shape), BODY25))
    assert separate > 0.06 and abs(pooled) < 0.5 * separate


def _mirrored_pass(detection, width, depth_noise_m, seed):
    """What BlazePose gives on the frames mirrored left to right: pixels at width - x, world x negated, left and
    right swapped (the person in the mirrored frame has their left where the right was), its own depth noise."""
    order = list(mirror_order("blazepose33"))
    keypoints = detection.keypoints[:, order].copy()
    keypoints[..., 0] = width - keypoints[..., 0]
    world = detection.world[:, order].copy()
    world[..., 0] *= -1
    world[..., 2] += np.random.default_rng(seed).normal(scale=depth_noise_m, size=world.shape[:2])
    return keypoints, world


def test_the_mirror_pass_is_turned_back_and_averaged(jump):
    truth25, camera = jump
    truth33 = _as_blazepose33(truth25)
    exact = _detection(truth33, camera, 0.0)
    first = _detection(truth33, camera, 0.05, seed=4)
    width = camera.size[0]
    keypoints, world = _mirrored_pass(exact, width, 0.05, seed=5)
    merged = merge_mirror_pass(first.keypoints, first.world, keypoints, world, width)
    # x and y agree exactly after turning back; the depth noise of two independent passes averages down.
    assert np.allclose(merged[..., :2], exact.world[..., :2])
    before = np.std(first.world[..., 2] - exact.world[..., 2])
    after = np.std(merged[..., 2] - exact.world[..., 2])
    assert 0.6 * before < after < 0.8 * before                  # 1 / sqrt(2) of it
    # The mirrored pass labelling a stretch of frames the wrong way round by itself changes nothing; frames where
    # it found nobody keep the first pass's landmarks.
    order = list(mirror_order("blazepose33"))
    keypoints2, world2 = keypoints.copy(), world.copy()
    keypoints2[10:20], world2[10:20] = keypoints[10:20][:, order], world[10:20][:, order]
    keypoints2[30], world2[30] = 0.0, np.nan
    again = merge_mirror_pass(first.keypoints, first.world, keypoints2, world2, width)
    assert np.allclose(np.delete(again, 30, axis=0), np.delete(merged, 30, axis=0))
    assert np.array_equal(again[30], first.world[30])


def test_lifting_from_both_passes_is_closer_than_from_one(jump):
    truth25, camera = jump
    truth33 = _as_blazepose33(truth25)
    first = _detection(truth33, camera, 0.05, seed=6)
    keypoints, world = _mirrored_pass(_detection(truth33, camera, 0.0), camera.size[0], 0.05, seed=7)
    both = Detection(path=None, keypoints=first.keypoints, mirror_pass=True, fps=30.0, size=camera.size, seconds=1.0,
                     world=merge_mirror_pass(first.keypoints, first.world, keypoints, world, camera.size[0]))
    assert flexion_error(lifted_points(both, camera), truth25) < 0.85 * flexion_error(lifted_points(first, camera),
                                                                                        truth25)
