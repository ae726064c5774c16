"""The reprojection polish of the DLT triangulation (``triangulate.polish_points``): each point at the minimum of
its confidence-weighted reprojection error, exact where the views are, untouched where fewer than two see it."""
import numpy as np
import pytest
from scipy.optimize import minimize

from test_capture_real import BODY25, observe, ring_cameras
from toolkit.canonical import canonical_skeleton
from toolkit.capture.sites import keypoint_positions
from toolkit.capture.triangulate import polish_points, triangulate_views
from toolkit.creation import wave_motion
from toolkit.model.camera import FRONT_R, SIDE_R, Camera


@pytest.fixture(scope="module")
def points():
    skel, clip = canonical_skeleton(), wave_motion()
    return keypoint_positions(skel, clip, "body25")[:12]


def distorted_ring():
    """The demo-like ring, with radial and tangential distortion of the demo's order (so it takes part)."""
    dist = np.array([-0.05, 0.02, 0.001, -0.001, 0.0])
    return [Camera(c.name, c.model, c.size, c.R, c.t, K=c.K, dist=dist) for c in ring_cameras()]


def orthographic_pair():
    return [Camera("front", "orthographic", (1280, 720), FRONT_R, np.array([640.0, 600.0, 0.0]), scale=300.0),
            Camera("side", "orthographic", (1280, 720), SIDE_R, np.array([640.0, 600.0, 0.0]), scale=300.0)]


def weighted_cost(cams, views, used, pts):
    err = np.stack([np.sum((c.project(np.nan_to_num(pts)) - v[..., :2]) ** 2, axis=-1) for c, v in zip(cams, views)],
                   axis=-1)
    conf = np.stack([v[..., 2] for v in views], axis=-1)
    return np.sum(np.where(used, conf * err, 0.0), axis=-1)


@pytest.mark.parametrize("rig", ["distorted ring", "ring, two views", "orthographic"])
def test_polished_points_reproject_no_worse_than_the_dlt_and_are_the_minimum(points, rig):
    cams = {"distorted ring": distorted_ring(), "ring, two views": ring_cameras()[::3],
            "orthographic": orthographic_pair()}[rig]
    views = observe(cams, points, noise=3.0, seed=4)
    rng = np.random.default_rng(1)
    for v in views:
        v[..., 2] = rng.uniform(0.3, 1.0, v.shape[:2])          # confidences differ, so the weights matter
    dlt = triangulate_views(cams, views, BODY25, polish=False)
    polished = triangulate_views(cams, views, BODY25)
    assert np.array_equal(dlt.used, polished.used)              # the outlier decisions are the DLT's
    ok = np.isfinite(dlt.points[..., 0])
    before = weighted_cost(cams, views, dlt.used, dlt.points)[ok]
    after = weighted_cost(cams, views, polished.used, polished.points)[ok]
    assert np.all(after <= before * (1 + 1e-9) + 1e-9)
    assert np.median(after) < np.median(before)
    # The minimum, found independently of the polish's least_squares: a derivative-free simplex search
    # (Nelder-Mead) on the same point's cost from the DLT's point, and no point 1 micrometer around
    # (26 directions) is lower.
    directions = np.array([d for d in np.ndindex(3, 3, 3) if d != (1, 1, 1)], float) - 1
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    for f, k in [(0, 0), (5, BODY25.index("RWrist")), (11, BODY25.index("LAnkle"))]:
        conf = np.array([v[f, k, 2] for v in views])

        def cost(x):
            return sum(w * np.sum((c.project(x) - v[f, k, :2]) ** 2) for c, v, w in zip(cams, views, conf))

        best = minimize(cost, dlt.points[f, k], method="Nelder-Mead",
                        options={"xatol": 1e-9, "fatol": 1e-12}).x
        assert np.linalg.norm(polished.points[f, k] - best) < 1e-6
        around = [cost(polished.points[f, k] + 1e-6 * d) for d in directions]
        assert min(around) >= cost(polished.points[f, k]) - 1e-12


@pytest.mark.parametrize("rig", ["distorted ring", "orthographic"])
def test_exact_views_give_exact_points(points, rig):
    cams = distorted_ring() if rig == "distorted ring" else orthographic_pair()
    tri = triangulate_views(cams, observe(cams, points), BODY25)
    assert np.nanmax(np.abs(tri.points - points)) < 1e-7 and np.nanmax(tri.error) < 1e-4


def test_points_seen_by_fewer_than_two_views_are_untouched(points):
    cams = ring_cameras()
    views = observe(cams, points, noise=2.0)
    pixels = np.stack([v[..., :2] for v in views], axis=2)
    start = points + 0.05                                      # finite and off, so a polish would move them
    weights = np.ones(pixels.shape[:3])
    weights[:, 0, 1:] = 0.0                                    # the nose seen by one view only
    weights[:, 1, :] = 0.0                                     # the neck by none
    start[:, 2] = np.nan                                       # the right shoulder has no starting point
    start[:, 3] = -cams[0].R.T @ cams[0].t                     # the right elbow at a camera's center: no pixel there
    out = polish_points(cams, pixels, weights, start)
    assert np.array_equal(out[:, :2], start[:, :2]) and np.isnan(out[:, 2]).all()
    assert np.array_equal(out[:, 3], start[:, 3])
    # The rest pulled back the 5 cm, to the same minimum as from the DLT.
    dlt = triangulate_views(cams, views, BODY25, polish=False).points
    assert np.abs(out[:, 4:] - polish_points(cams, pixels, weights, dlt)[:, 4:]).max() < 1e-6


def test_points_behind_a_camera_they_use_are_untouched(points):
    cams = ring_cameras()
    views = observe(cams, points, noise=2.0)
    pixels = np.stack([v[..., :2] for v in views], axis=2)
    start = points + 0.05
    weights = np.ones(pixels.shape[:3])
    center = -cams[0].R.T @ cams[0].t
    start[:, 3] = center - 0.5 * cams[0].R[2]            # half a meter behind camera 0: a mirrored pixel
    start[:, 4] = center + 1e-9 * cams[0].R[0]           # beside its center, in its center plane
    assert not cams[0].in_front(start[:, 3:5]).any() and cams[1].in_front(start[:, 3]).all()
    out = polish_points(cams, pixels, weights, start)
    assert np.array_equal(out[:, 3:5], start[:, 3:5])
    assert np.abs(out[:, 5:] - points[:, 5:]).max() < np.abs(start[:, 5:] - points[:, 5:]).max()
