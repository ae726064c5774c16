"""Flip test-time augmentation (``merge_flip_test``): a pass on the mirrored frames turned back and averaged with
the first pass, pixels, visibilities and metric landmarks; ``merge_mirror_pass`` is its world part."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from toolkit.capture.detect import merge_flip_test, merge_mirror_pass
from toolkit.model.keypoints import LAYOUTS, mirror_order

ORDER = list(mirror_order("blazepose33"))
NAMES = LAYOUTS["blazepose33"]
WIDTH = 1080.0


def mirror_image_pass(keypoints: np.ndarray, world: np.ndarray, width: float = WIDTH) -> tuple[np.ndarray, np.ndarray]:
    """What an exact detector gives on the frames mirrored left to right: x at ``width - x`` pixels and ``-x``
    meters, left and right swapped (the person's left in the mirror image is where their right was)."""
    k, w = keypoints[:, ORDER].copy(), world[:, ORDER].copy()
    k[..., 0] = width - k[..., 0]
    w[..., 0] *= -1
    return k, w


def person(frames: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(F, 33, 3) pixels and visibilities of a person facing the camera (each left landmark right of its right
    one in the image, 60 px apart and more) and (F, 33, 3) metric landmarks."""
    rng = np.random.default_rng(seed)
    keypoints = np.zeros((frames, 33, 3))
    keypoints[..., 0] = rng.uniform(400, 680, (frames, 33))
    keypoints[..., 1] = rng.uniform(200, 1700, (frames, 33))
    keypoints[..., 2] = rng.uniform(0.3, 1.0, (frames, 33))
    left = [k for k, n in enumerate(NAMES) if n.startswith("L")]
    keypoints[:, left, 0] = keypoints[:, [ORDER[k] for k in left], 0] + rng.uniform(60, 120, (frames, len(left)))
    world = rng.normal(scale=0.3, size=(frames, 33, 3))
    return keypoints, world


def test_a_pass_merged_with_its_exact_mirror_image_is_unchanged():
    keypoints, world = person(30, seed=1)
    before = keypoints.copy(), world.copy()
    merged, merged_world = merge_flip_test(keypoints, world, *mirror_image_pass(keypoints, world), WIDTH)
    np.testing.assert_allclose(merged, keypoints, atol=1e-9)
    np.testing.assert_allclose(merged_world, world, atol=1e-12)
    np.testing.assert_array_equal(keypoints, before[0])       # nothing changed in place
    np.testing.assert_array_equal(world, before[1])


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, (4, 33, 3), elements=st.floats(0.0, 2000.0)),
       arrays(np.float64, (4, 33, 3), elements=st.floats(-2.0, 2.0)))
def test_an_exact_mirror_image_changes_nothing_whatever_the_pose(keypoints, world):
    # Any pose whose left and right landmarks are apart in the image (else the pixels cannot tell the labels
    # apart and which way round the mirrored pass's go is a coin toss, as for the detector itself).
    left = [k for k, n in enumerate(NAMES) if n.startswith("L")]
    keypoints[:, left, 0] = keypoints[:, [ORDER[k] for k in left], 0] + 5.0 + keypoints[:, left, 0] % 100
    keypoints[..., 2] = np.clip(keypoints[..., 2] / 2000.0, 0.01, 1.0)    # visibilities
    merged, merged_world = merge_flip_test(keypoints, world, *mirror_image_pass(keypoints, world), WIDTH)
    np.testing.assert_allclose(merged, keypoints, atol=1e-9)
    np.testing.assert_allclose(merged_world, world, atol=1e-12)


def test_pixels_visibilities_and_landmarks_are_the_mean_of_both_passes():
    keypoints, world = person(30, seed=2)
    other, other_world = person(30, seed=3)
    second = keypoints + np.concatenate([np.random.default_rng(4).normal(scale=3.0, size=(30, 33, 2)),
                                         np.zeros((30, 33, 1))], axis=-1)
    second[..., 2] = other[..., 2]                                 # another visibility for every landmark
    merged, merged_world = merge_flip_test(keypoints, world, *mirror_image_pass(second, other_world), WIDTH)
    np.testing.assert_allclose(merged, (keypoints + second) / 2, atol=1e-9)
    np.testing.assert_allclose(merged_world, (world + other_world) / 2, atol=1e-12)
    # the world part is merge_mirror_pass's, to the bit
    assert np.array_equal(merged_world, merge_mirror_pass(keypoints, world, *mirror_image_pass(second, other_world),
                                                          WIDTH))


def test_the_label_order_follows_the_first_pass():
    keypoints, world = person(40, seed=5)
    mirrored, mirrored_world = mirror_image_pass(keypoints, world)
    expected = merge_flip_test(keypoints, world, mirrored, mirrored_world, WIDTH)
    # The mirrored pass swapped left and right by itself in frames 10-19: put back the first pass's way round.
    wrong, wrong_world = mirrored.copy(), mirrored_world.copy()
    wrong[10:20], wrong_world[10:20] = mirrored[10:20][:, ORDER], mirrored_world[10:20][:, ORDER]
    merged, merged_world = merge_flip_test(keypoints, world, wrong, wrong_world, WIDTH)
    np.testing.assert_allclose(merged, expected[0], atol=1e-9)
    np.testing.assert_allclose(merged_world, expected[1], atol=1e-12)
    # The first pass swapped them in frames 25-29 (the mirrored pass did not): the merged labels are the first
    # pass's, so a later mirror fix sees the same swap it would have seen without the second pass.
    first = keypoints.copy()
    first[25:30] = keypoints[25:30][:, ORDER]
    merged, _ = merge_flip_test(first, world, mirrored, mirrored_world, WIDTH)
    lhip, rhip = NAMES.index("LHip"), NAMES.index("RHip")
    assert np.all(np.abs(merged[:, lhip, 0] - first[:, lhip, 0]) < np.abs(merged[:, lhip, 0] - first[:, rhip, 0]))


def test_a_frame_where_either_pass_found_nobody_keeps_the_first_pass():
    keypoints, world = person(20, seed=6)
    other, other_world = person(20, seed=7)
    mirrored, mirrored_world = mirror_image_pass(other, other_world)
    mirrored[4], mirrored_world[4] = 0.0, np.nan                   # the mirrored pass lost the person
    first, first_world = keypoints.copy(), world.copy()
    first[9], first_world[9] = 0.0, np.nan                         # the first pass did
    merged, merged_world = merge_flip_test(first, first_world, mirrored, mirrored_world, WIDTH)
    np.testing.assert_array_equal(merged[4], first[4])
    np.testing.assert_array_equal(merged_world[4], first_world[4])
    np.testing.assert_array_equal(merged[9], np.zeros((33, 3)))    # still nobody: found stays as it was
    assert np.isnan(merged_world[9]).all()
    rest = np.setdiff1d(np.arange(20), [4, 9])
    assert np.all(np.abs(merged[rest] - first[rest]).max(axis=(1, 2)) > 1.0)   # the others are averaged
