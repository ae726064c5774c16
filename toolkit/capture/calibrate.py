"""Camera calibration from a chessboard or ChArUco board seen by each camera (OpenCV), in the toolkit's world frame.

The board defines the world: its first inner corner is at ``origin`` (default the
world origin, on the floor under the subject), its rows run along +X, down the board is
-Y, and it faces +Z like the subject, turned by ``yaw`` degrees about +Y (45 by default,
so that a front camera on +Z and a side camera on +X both see it). Each camera's
intrinsics come from ``cv2.calibrateCamera`` over its images (principal point fixed at the
image centre and no lens distortion with fewer than eight); its pose from
``cv2.solvePnP`` on the first image, which must show the board in that placement.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import ReadError, UsageError
from ..model.camera import Camera
from ..transforms import axis_rotation


def board_points(columns: int, rows: int, square: float) -> np.ndarray:
    """Inner-corner positions (N, 3) in the board frame (x along rows, y down the board, z = 0), meters."""
    grid = np.mgrid[0:columns, 0:rows].T.reshape(-1, 2).astype(np.float64)
    return np.hstack([grid * square, np.zeros((grid.shape[0], 1))])


def world_from_board(yaw_degrees: float = 45.0, origin: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """The 4x4 transform from board coordinates to world coordinates (see the module docstring)."""
    m = np.eye(4)
    m[:3, :3] = axis_rotation("Y", np.radians(yaw_degrees)) @ np.diag([1.0, -1.0, -1.0])
    m[:3, 3] = origin
    return m


def _load_images(source: str | Path, max_frames: int = 20) -> list[np.ndarray]:
    import cv2

    source = Path(source)
    if source.is_dir():
        files = sorted(p for p in source.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif"))
        read = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in files]
        images = [i for i in read if i is not None]
    elif source.is_file() and source.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif"):
        image = cv2.imread(str(source), cv2.IMREAD_GRAYSCALE)
        images = [] if image is None else [image]
    elif source.is_file():
        capture = cv2.VideoCapture(str(source))
        if not capture.isOpened():
            raise ReadError("OpenCV cannot open this video", path=source)
        images = []
        while len(images) < max_frames:
            ok, frame = capture.read()
            if not ok:
                break
            images.append(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
        capture.release()
    else:
        raise ReadError("no such image, folder or video", path=source)
    if not images:
        raise ReadError("no readable images", path=source)
    return images


def _find_chessboard(image: np.ndarray, board: dict):
    import cv2

    ok, corners = cv2.findChessboardCorners(image, (board["columns"], board["rows"]),
                                            flags=cv2.CALIB_CB_ADAPTIVE_THRESH)
    if not ok:
        return None
    corners = cv2.cornerSubPix(image, corners, (5, 5), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4))
    return board_points(board["columns"], board["rows"], board["square"]).astype(np.float32), corners


def _charuco(board: dict):
    import cv2

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board["dictionary"]))
    return cv2.aruco.CharucoBoard((board["columns"], board["rows"]), board["square"], board["marker"], dictionary)


def _find_charuco(image: np.ndarray, board: dict):
    import cv2

    charuco = _charuco(board)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(charuco).detectBoard(image)
    if corners is None or ids is None or len(ids) < 6:
        return None
    all_corners = charuco.getChessboardCorners()
    objects = (all_corners[ids.reshape(-1)] - all_corners[0]).astype(np.float32)  # first inner corner at 0
    return objects, corners.astype(np.float32)


def calibrate_view(name: str, source: str | Path, *, board: dict, board_to_world: np.ndarray) -> tuple[Camera, float]:
    """One pinhole camera from board images; returns it and the RMS reprojection error (pixels).

    ``board``: from :func:`parse_board` (a chessboard, or a ChArUco board, which may be
    partly hidden).
    """
    import cv2

    images = _load_images(source)
    height, width = images[0].shape[:2]
    objects, corners_found = [], []
    find = _find_charuco if board["kind"] == "charuco" else _find_chessboard
    for k, image in enumerate(images):
        found = find(image, board)
        if found is None:
            if k == 0:
                raise ReadError(f"no {board['text']} board found in the first image (it fixes the world frame)",
                                path=source)
            continue
        objects.append(found[0])
        corners_found.append(found[1])
    guess = np.array([[float(width), 0, width / 2], [0, float(width), height / 2], [0, 0, 1]])
    # Few views cannot pin down lens distortion or the principal point: estimate them only from 8
    # images on (square pixels always).
    flags = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    if len(objects) < 8:
        flags |= cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_PRINCIPAL_POINT
    rms, K, dist, _, _ = cv2.calibrateCamera(objects, corners_found, (width, height), guess, np.zeros(5),
                                             flags=flags)
    ok, rvec, tvec = cv2.solvePnP(objects[0], corners_found[0], K, dist)
    if not ok:
        raise ReadError("solvePnP failed on the first image", path=source)
    cam_from_board = np.eye(4)
    cam_from_board[:3, :3] = cv2.Rodrigues(rvec)[0]
    cam_from_board[:3, 3] = tvec.reshape(3)
    cam_from_world = cam_from_board @ np.linalg.inv(board_to_world)
    camera = Camera(name=name, model="pinhole", size=(width, height), R=cam_from_world[:3, :3],
                    t=cam_from_world[:3, 3], K=K, dist=dist.reshape(-1))
    return camera, float(rms)


def parse_board(text: str) -> dict:
    """``chessboard:COLSxROWS:SQUARE`` (inner corners, meters) or ``charuco:COLSxROWS:SQUARE:MARKER[:DICT]``
    (squares, meters; dictionary default DICT_4X4_50)."""
    try:
        parts = text.split(":")
        kind = parts[0]
        columns, rows = (int(v) for v in parts[1].lower().split("x"))
        square = float(parts[2])
        if kind == "chessboard" and len(parts) == 3 and columns >= 2 and rows >= 2 and square > 0:
            return {"kind": kind, "columns": columns, "rows": rows, "square": square, "text": text}
        if kind == "charuco" and len(parts) in (4, 5) and columns >= 3 and rows >= 3 and 0 < float(parts[3]) < square:
            dictionary = parts[4] if len(parts) == 5 else "DICT_4X4_50"
            import cv2

            if not hasattr(cv2.aruco, dictionary):
                raise ValueError
            return {"kind": kind, "columns": columns, "rows": rows, "square": square, "marker": float(parts[3]),
                    "dictionary": dictionary, "text": text}
        raise ValueError
    except (ValueError, IndexError):
        raise UsageError(f"--board must be chessboard:COLSxROWS:SQUARE (inner corners) or "
                         f"charuco:COLSxROWS:SQUARE:MARKER[:DICT] (squares), meters; got {text!r}") from None
