"""The real-footage contact sheet in docs/capture.md: ``python docs/images/make_capture_sheet.py``.

Runs ``toolkit track`` on cam01 + cam04 of the Pose2Sim demo (../shared/real-assets), plays the tracks
on the bundled figure (``toolkit convert --motion``) and puts, per column (a time), the video frame of
cam01 above the figure rendered from cam01's direction, and the same for cam04.
Writes ``capture-demo-sheet.jpg`` beside this file.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
FIGURE = REPO / "fixtures" / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
DEMO = REPO.parent / "shared" / "real-assets" / "video" / "pose2sim-demo-single"


def main() -> int:
    from toolkit import io
    from toolkit.capture.calibration import read_calibration
    from toolkit.cli import main as cli
    from toolkit.inspector import Inspector

    if not DEMO.is_dir():
        print(f"needs {DEMO}")
        return 1
    out = Path(tempfile.mkdtemp(prefix="capture-sheet-"))
    calib = DEMO / "calibration" / "Calib.qca.txt"
    assert cli(["track", "--view", str(DEMO / "videos" / "cam01.mp4"), "--view", str(DEMO / "videos" / "cam04.mp4"),
                "--calibration", str(calib), "-o", str(out / "tracks.csv"), "--points", str(out / "p.trc")]) == 0
    assert cli(["convert", str(FIGURE), "--motion", str(out / "tracks.csv"), "-o", str(out / "figure.glb")]) == 0
    ins = Inspector(io.read(out / "figure.glb"))
    from toolkit.io.trc import read_trc

    points = read_trc(out / "p.trc").points
    subject = np.nanmedian(points.reshape(-1, 3), axis=0)
    cams = read_calibration(calib)
    times = np.linspace(0.0, ins.duration, 6)
    tile = (180, 320)
    rows = []
    for name in ("cam01", "cam04"):
        capture = cv2.VideoCapture(str(DEMO / "videos" / f"{name}.mp4"))
        fps = capture.get(cv2.CAP_PROP_FPS)
        frames, renders = [], []
        for t in times:
            capture.set(cv2.CAP_PROP_POS_FRAMES, int(round(t * fps)))
            ok, image = capture.read()
            image = cv2.resize(image, tile)[..., ::-1]
            cv2.putText(image := np.ascontiguousarray(image), f"{name} t={t:.2f}s", (6, 18),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
            frames.append(image)
            cam = cams[name]
            centre = -cam.R.T @ cam.t
            p = ins.plot(float(t), off_screen=True, camera="front", window_size=tile)
            focal = np.asarray(p.camera.focal_point)
            distance = np.linalg.norm(np.asarray(p.camera.position) - focal)
            direction = (centre - subject) / np.linalg.norm(centre - subject)
            p.camera.position = tuple(focal + direction * distance * 1.2)
            p.camera.up = (0.0, 1.0, 0.0)
            renders.append(np.asarray(p.screenshot(return_img=True))[..., :3].copy())
            p.close()
        rows += [np.hstack(frames), np.hstack(renders)]
    sheet = np.vstack(rows)
    cv2.imwrite(str(HERE / "capture-demo-sheet.jpg"), sheet[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 80])
    print(f"wrote {HERE / 'capture-demo-sheet.jpg'}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    raise SystemExit(main())
