"""Regenerate the pictures in docs/ and the README with the inspector: ``python docs/images/make_images.py``.

- ``wave-contact-sheet.png``: the bundled Poser figure with the bundled wave motion (foot-lock),
  front and side, 6 frames over 8 s.
- ``phf-lShldr-weights.png``: PHF-LoRes's weights on lShldr (needs ../shared/real-assets).
- ``phf-elbow-before-after.png``: PHF-LoRes's left elbow, the weights of lForeArm seen from above and the arm
  bent 90 degrees forward, with the falloff along the bone (before) and with PHF's own ``angles`` zones (after).
- ``walk-feet.png``: walk.bvh retargeted onto the bundled figure, ankle paths and contacts.
- ``phf-captured-walk.png``: walk.bvh as seen by a side camera (OpenPose keypoints, 2 px
  noise) and PHF-LoRes doing what ``toolkit track`` made of it (needs ../shared/real-assets).
- ``foot-lock.png``: ankle paths before and after foot-lock: walk.bvh on PHF (or the bundled
  figure) and the pelvis bow (hip.rx 0 -> 20 -> 0) (matplotlib, which pyvista brings).
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from toolkit import io
from toolkit.pipeline import apply_motion
from toolkit.inspector import Inspector

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
FIGURE = REPO / "fixtures" / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
SHARED = Path(os.environ.get("TOOLKIT_SHARED_ASSETS", REPO.parent / "shared" / "real-assets"))
#: BODY_25 keypoint pairs drawn as the stick figure of the keypoints.
BODY25_EDGES = [("Nose", "Neck"), ("Neck", "RShoulder"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"),
                ("Neck", "LShoulder"), ("LShoulder", "LElbow"), ("LElbow", "LWrist"), ("Neck", "MidHip"),
                ("MidHip", "RHip"), ("RHip", "RKnee"), ("RKnee", "RAnkle"), ("RAnkle", "RBigToe"),
                ("MidHip", "LHip"), ("LHip", "LKnee"), ("LKnee", "LAnkle"), ("LAnkle", "LBigToe"),
                ("Nose", "REar"), ("Nose", "LEar")]


def captured_walk(path: Path, tile: tuple[int, int] = (384, 216), count: int = 5) -> None:
    """Top: the side camera's keypoints of walk.bvh (2 px noise); bottom: PHF doing the captured tracks."""
    import cv2

    sys.path.insert(0, str(REPO / "tests"))
    from mocap_views import pinhole_pair, read_subject, render, subject_keypoints
    from toolkit.capture.pipeline import capture_tracks
    from toolkit.io.tracks import write_tracks
    from toolkit.model.keypoints import LAYOUTS

    subject, motion = read_subject(SHARED / "bvh" / "walk.bvh", fps=50)
    points = subject_keypoints(subject, motion)
    cams = pinhole_pair(points)
    front, side = render(cams, points, noise=2.0)
    result = capture_tracks(cams, front, side, "body25", video_fps=50, fps=25, keyframe_mode="auto")
    with tempfile.TemporaryDirectory() as folder:
        tracks = Path(folder) / "walk.csv"
        write_tracks(result.tracks, tracks)
        posed, _ = apply_motion(io.read(SHARED / "poser" / "PHF-LoRes.cr2"), tracks, fps=25,
                                compensation="foot-lock")
    names = LAYOUTS["body25"]
    inspector = Inspector(posed)
    times = np.linspace(0.0, inspector.duration, count)
    top, bottom = [], []
    for t in times:
        canvas = np.full((720, 1280, 3), 255, np.uint8)
        px = side[min(int(round(t * 50)), side.shape[0] - 1)]
        for a, b in BODY25_EDGES:
            pa, pb = px[names.index(a), :2], px[names.index(b), :2]
            left = a[0] == "L" or b[0] == "L"
            cv2.line(canvas, tuple(int(v) for v in pa), tuple(int(v) for v in pb),
                     (40, 140, 40) if left else (30, 90, 220), 5, cv2.LINE_AA)
        for p in px[:, :2]:
            cv2.circle(canvas, tuple(int(v) for v in p), 6, (20, 20, 20), -1, cv2.LINE_AA)
        image = np.ascontiguousarray(cv2.resize(canvas, tile, interpolation=cv2.INTER_AREA))
        cv2.putText(image, f"keypoints t={t:.2f}s", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (40, 40, 40), 1,
                    cv2.LINE_AA)
        top.append(image)
        render_ = np.ascontiguousarray(inspector.image(float(t), camera="side", window_size=tile)[..., ::-1])
        cv2.putText(render_, f"PHF t={t:.2f}s", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (40, 40, 40), 1,
                    cv2.LINE_AA)
        bottom.append(render_)
    if not cv2.imwrite(str(path), np.vstack([np.hstack(top), np.hstack(bottom)])):
        raise OSError(f"could not write {path}")


def main() -> None:
    figure = io.read(FIGURE)
    wave, _ = apply_motion(figure, REPO / "fixtures" / "motions" / "wave.csv", fps=25, compensation="foot-lock")
    Inspector(wave).contact_sheet(HERE / "wave-contact-sheet.png", times=np.linspace(0, 8, 6), tile=(200, 240))
    print("wrote wave-contact-sheet.png")
    phf = SHARED / "poser" / "PHF-LoRes.cr2"
    if phf.is_file():
        ins = Inspector(io.read(phf))
        start = time.perf_counter()
        ins.screenshot(HERE / "phf-lShldr-weights.png", color="weights", joint="lShldr", window_size=(480, 540))
        print(f"wrote phf-lShldr-weights.png in {time.perf_counter() - start:.2f} s")
    if phf.is_file():
        elbow_before_after(phf, HERE / "phf-elbow-before-after.png")
        print("wrote phf-elbow-before-after.png")
    walk = SHARED / "bvh" / "walk.bvh"
    if walk.is_file():
        walking, _ = apply_motion(figure, walk, fps=25, compensation="foot-lock")
        Inspector(walking).screenshot(HERE / "walk-feet.png", time=1.4, feet=True, camera="iso",
                                      window_size=(480, 400))
        print("wrote walk-feet.png")
        foot_lock_picture(io.read(phf) if phf.is_file() else figure, walk, HERE / "foot-lock.png")
        print("wrote foot-lock.png")
    if walk.is_file() and phf.is_file():
        captured_walk(HERE / "phf-captured-walk.png")
        print("wrote phf-captured-walk.png")


def elbow_before_after(phf: Path, out: Path, tile: tuple[int, int] = (360, 300)) -> None:
    """A 2 x 2 sheet: rows falloff along the bone / angles zones; columns lForeArm's weights, the elbow at 90 deg."""
    import cv2

    from toolkit.model import Asset
    from toolkit.ops.fk import animation_from_euler

    rows = []
    for angles, title in ((False, "before: falloff along the bone"), (True, "after: PHF's angles zones")):
        asset = io.read(phf, angles=angles)
        skel = asset.skeleton
        bend = np.zeros((1, skel.joint_count, 3))
        bend[0, skel.index("lForeArm"), 1] = np.radians(-90)  # the elbow bends the forearm forward (+Z)
        bent = Asset(skeleton=skel, meshes=asset.meshes[:1], skins=asset.skins[:1],
                     animations=(animation_from_euler(skel, np.zeros(1), bend, fps=25),))
        elbow = skel.rest_positions()[skel.index("lForeArm")]
        tiles = []
        for ins, options in ((Inspector(Asset(skeleton=skel, meshes=asset.meshes[:1], skins=asset.skins[:1])),
                              {"color": "weights", "joint": "lForeArm"}), (Inspector(bent), {"time": 0.0})):
            p = ins.plot(camera="top", window_size=tile, off_screen=True, **options)
            p.camera_position = [tuple(elbow + [0, 0.45, 0.0]), tuple(elbow), (0, 0, -1)]
            p.camera.view_angle = 30.0
            p.add_text(title, position="upper_left", font_size=9)
            image = np.asarray(p.screenshot(return_img=True))[..., :3].copy()
            p.close()
            tiles.append(image)
        rows.append(np.concatenate(tiles, axis=1))
    sheet = np.concatenate(rows, axis=0)
    cv2.imwrite(str(out), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))


def foot_lock_picture(figure, walk: Path, path: Path) -> None:
    """Ankle paths (side view and height over time) with each compensation, for docs/motion.md."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from toolkit.model.tracks import EulerTracks
    from toolkit.ops.bake import bake_tracks
    from toolkit.ops.compensate import compensate
    from toolkit.ops.fk import forward_kinematics

    skel = figure.skeleton
    feet = [skel.index("lFoot"), skel.index("rFoot")]
    floor = skel.rest_positions()[feet, 1]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    clips = {m: apply_motion(figure, walk, fps=25, compensation=m)[0].animations[0] for m in ("none", "foot-lock")}
    for method, style in (("none", ":"), ("foot-lock", "-")):
        ankles = forward_kinematics(skel, clips[method])[1:, feet][..., :3, 3]  # frame 0 is CMU's T-pose
        for k, (side, color) in enumerate((("left", "tab:blue"), ("right", "tab:red"))):
            axes[0].plot(ankles[:, k, 2], ankles[:, k, 1] - floor[k], style, color=color, label=f"{side}, {method}")
            axes[1].plot(clips[method].times[1:], ankles[:, k, 1] - floor[k], style, color=color)
    axes[0].set(title="walk.bvh: ankle paths, side view", xlabel="forward z (m)", ylabel="ankle above its rest height (m)")
    axes[1].set(title="walk.bvh: ankle heights", xlabel="time (s)", ylabel="m")
    axes[0].legend(fontsize=7)
    times = np.arange(51) / 25
    tracks = EulerTracks(times=times, columns=("hip.rx",), values=20 * np.sin(np.pi * times / 2)[:, None], fps=25)
    bow = bake_tracks(skel, tracks, fps=25)
    for method, style in (("none", ":"), ("paper", "--"), ("foot-lock", "-")):
        clip, _, _ = compensate(skel, bow, method)
        ankle = forward_kinematics(skel, clip)[:, feet[0], :3, 3]
        axes[2].plot(ankle[:, 2] - ankle[0, 2], ankle[:, 1] - floor[0], style, marker=".", label=method)
    axes[2].set(title="pelvis bow 0-20-0 deg: left ankle", xlabel="forward z (m)", ylabel="m")
    axes[2].set_aspect("equal", adjustable="datalim")
    axes[2].legend(fontsize=7)
    for ax in axes:
        ax.axhline(0, color="0.6", lw=0.8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main()
