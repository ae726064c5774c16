"""Camera calibration files (``schemas/calibration.schema.json``) and the projection they define.

World = the toolkit's conventions (meters, +Y up, the subject facing +Z). ``R``, ``t``
map world to camera as in OpenCV (``x_cam = R X + t``; camera x right, y down, z forward).

- ``pinhole``: pixels = ``K (x_cam / z_cam)`` with OpenCV distortion ``dist``;
- ``orthographic``: pixels = ``scale * (R X)[:2] + t[:2]`` (``t`` holds the pixel of the
  world origin; the paper's idealized orthogonal setup).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Nearest distance in front of a pinhole camera's center plane at which a point has a pixel (meters).
MIN_DEPTH = 1e-6

#: The paper's two orthogonal views, world -> camera rotations.
FRONT_R = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])   # at +Z looking back along -Z
SIDE_R = np.array([[0.0, 0, -1], [0, -1, 0], [-1, 0, 0]])   # at +X looking along -X


@dataclass(frozen=True)
class Camera:
    """One view's camera."""

    name: str
    model: str                 # "pinhole" or "orthographic"
    size: tuple[int, int]      # width, height in pixels
    R: np.ndarray              # (3, 3) world -> camera
    t: np.ndarray              # (3,)
    K: np.ndarray | None = None
    dist: np.ndarray | None = None
    scale: float | None = None

    def in_front(self, points: np.ndarray) -> np.ndarray:
        """Whether world points (..., 3) have a pixel in this view: (...,) bool.

        A pinhole camera sees only points more than :data:`MIN_DEPTH` in front of its center plane
        (behind it, or at its center, the projection is a mirrored or an unbounded pixel whose value
        depends on rounding); an orthographic one sees every point.
        """
        p = np.asarray(points, dtype=np.float64)
        if self.model == "orthographic":
            return np.ones(p.shape[:-1], dtype=bool)
        return (p @ self.R[2] + self.t[2]) > MIN_DEPTH

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) of world points (..., 3)."""
        p = np.asarray(points, dtype=np.float64)
        cam = p @ self.R.T
        if self.model == "orthographic":
            return self.scale * cam[..., :2] + self.t[:2]
        cam = cam + self.t
        assert self.K is not None, "a pinhole camera has K"
        if self.dist is not None and np.any(self.dist):
            import cv2

            flat = cam.reshape(-1, 3)
            pixels, _ = cv2.projectPoints(flat, np.zeros(3), np.zeros(3), self.K, self.dist)
            return pixels.reshape(p.shape[:-1] + (2,))
        uvw = cam @ self.K.T
        return uvw[..., :2] / uvw[..., 2:3]

    def equations(self, pixels: np.ndarray) -> np.ndarray:
        """Two linear equations ``A @ [X, 1] = 0`` per pixel, shape (..., 2, 4), for triangulation."""
        uv = np.asarray(pixels, dtype=np.float64)
        if self.model == "orthographic":
            rows = np.zeros(uv.shape[:-1] + (2, 4))
            rows[..., 0, :3] = self.scale * self.R[0]
            rows[..., 1, :3] = self.scale * self.R[1]
            rows[..., 0, 3] = self.t[0] - uv[..., 0]
            rows[..., 1, 3] = self.t[1] - uv[..., 1]
            return rows
        assert self.K is not None, "a pinhole camera has K"
        if self.dist is not None and np.any(self.dist):
            import cv2

            flat = uv.reshape(-1, 1, 2)
            uv = np.asarray(cv2.undistortPoints(flat, self.K, self.dist, P=self.K), dtype=np.float64).reshape(uv.shape)
        P = self.K @ np.hstack([self.R, self.t[:, None]])
        rows = np.empty(uv.shape[:-1] + (2, 4))
        rows[..., 0, :] = uv[..., 0, None] * P[2] - P[0]
        rows[..., 1, :] = uv[..., 1, None] * P[2] - P[1]
        return rows
