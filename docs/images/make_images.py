"""Regenerate the pictures in docs/ and the README with the inspector: ``python docs/images/make_images.py``.

- ``wave-contact-sheet.png``: the bundled Poser figure with the bundled wave motion (foot-lock),
  front and side, 6 frames over 8 s.
- ``phf-lShldr-weights.png``: PHF-LoRes's weights on lShldr (needs ../shared/real-assets).
- ``walk-feet.png``: walk.bvh retargeted onto the bundled figure, ankle paths and contacts.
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


if __name__ == "__main__":
    main()
