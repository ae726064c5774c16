"""Regenerate the pictures in docs/ and the README with the inspector: ``python docs/images/make_images.py``.

- ``wave-contact-sheet.png``: the bundled Poser figure with the bundled wave motion (foot-lock),
  front and side, 6 frames over 8 s.
- ``phf-lShldr-weights.png``: PHF-LoRes's weights on lShldr (needs ../shared/real-assets).
- ``walk-feet.png``: walk.bvh retargeted onto the bundled figure, ankle paths and contacts.
- ``foot-lock.png``: ankle paths before and after foot-lock: walk.bvh on PHF (or the bundled
  figure) and the pelvis bow (hip.rx 0 -> 20 -> 0) (matplotlib, which pyvista brings).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from toolkit import io
from toolkit.cli.convert import apply_motion
from toolkit.inspector import Inspector

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
FIGURE = REPO / "fixtures" / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
SHARED = REPO.parent / "shared" / "real-assets"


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
    walk = SHARED / "bvh" / "walk.bvh"
    if walk.is_file():
        walking, _ = apply_motion(figure, walk, fps=25, compensation="foot-lock")
        Inspector(walking).screenshot(HERE / "walk-feet.png", time=1.4, feet=True, camera="iso",
                                      window_size=(480, 400))
        print("wrote walk-feet.png")
        foot_lock_picture(io.read(phf) if phf.is_file() else figure, walk, HERE / "foot-lock.png")
        print("wrote foot-lock.png")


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
