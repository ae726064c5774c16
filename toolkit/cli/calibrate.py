"""``toolkit calibrate``: a calibration file from a chessboard seen by the front and the side camera."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..io import write_files_atomically


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="calibrate the front and side cameras from a chessboard",
                       description="Write schemas/calibration.schema.json from a chessboard seen by each camera. "
                                   "The first image (or frame) of each view must show the board in its world "
                                   "placement: first inner corner at --origin, facing +Z turned --yaw degrees "
                                   "about +Y (see docs/capture.md).")
    p.add_argument("--front", type=Path, required=True, help="image, folder of images, or video")
    p.add_argument("--side", type=Path, required=True)
    p.add_argument("--board", required=True,
                   help="chessboard:COLSxROWS:SQUARE (inner corners) or charuco:COLSxROWS:SQUARE:MARKER[:DICT] "
                        "(squares), meters")
    p.add_argument("--yaw", type=float, default=45.0, help="board turn about +Y in degrees (default 45)")
    p.add_argument("--origin", default="0,0,0", help="world position of the first inner corner, x,y,z meters")
    p.add_argument("-o", "--output", type=Path, required=True)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import UsageError
    from ..capture.calibration import calibration_document
    from ..capture.calibrate import calibrate_view, parse_board, world_from_board

    board_spec = parse_board(args.board)
    try:
        origin = [float(v) for v in args.origin.split(",")]
        assert len(origin) == 3
    except (ValueError, AssertionError):
        raise UsageError(f"--origin must be x,y,z in meters, got {args.origin!r}") from None
    board = world_from_board(args.yaw, origin)
    cameras, errors = {}, {}
    for name, source in (("front", args.front), ("side", args.side)):
        cameras[name], errors[name] = calibrate_view(name, source, board=board_spec, board_to_world=board)
    write_files_atomically({args.output: (json.dumps(calibration_document(cameras), indent=1) + "\n").encode()})
    print(f"wrote {args.output}: RMS reprojection front {errors['front']:.3f} px, side {errors['side']:.3f} px")
    return 0
