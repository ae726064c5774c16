"""``make demo``: the main job on the bundled fixtures, written to ``out/``.

Imports the bundled Poser figure (``fixtures/poser``), bakes each bundled
motion (``fixtures/motions``) onto it at 25 fps with foot-lock compensation,
writes glTF and UsdSkel through the CLI, validates them, checks that OpenUSD's own skinning of
the USD output and the toolkit's LBS of the glTF output agree, and renders a
contact sheet of the wave and a weight heat map with the inspector.

Usage: ``python -m toolkit.demo [OUT_DIR]``
"""
from __future__ import annotations

import json
import sys
import time
from contextlib import redirect_stdout
from io import StringIO
from pathlib import Path

import numpy as np

from . import io
from .cli import main as cli
from .ops.lbs import skin_asset

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"


def _step(argv: list[str]) -> None:
    print(f"$ toolkit {' '.join(argv)}")
    code = cli(argv)
    if code != 0:
        raise SystemExit(code)


def run(out: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    figure = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"
    buffer = StringIO()
    with redirect_stdout(buffer):
        cli(["skeleton", "--json"])
    (out / "canonical-skeleton.json").write_text(buffer.getvalue())
    print(f"wrote {out / 'canonical-skeleton.json'}")
    _step(["info", str(figure)])
    # The bundled Poser figure with each bundled motion, baked at 25 fps with foot-lock, to glTF and USD.
    for motion in ("wave", "rub-eyes", "walk-in-place"):
        for ext in ("glb", "usdc"):
            target = out / f"{motion}.{ext}"
            buffer = StringIO()
            with redirect_stdout(buffer):
                code = cli(["convert", str(figure), "--motion", str(FIXTURES / "motions" / f"{motion}.csv"),
                            "--fps", "25", "-o", str(target), "--json"])
            if code != 0:
                return code
            summary = json.loads(buffer.getvalue())
            drift = summary["drift"]
            print(f"$ toolkit convert {figure.name} --motion {motion}.csv --fps 25 -o {target}: "
                  f"{summary['animations'][0]['frames']} frames, {summary['bytes']} bytes; foot skate "
                  f"{drift['before']['foot_skate_m']:.3f} m -> {drift['after']['foot_skate_m']:.3f} m (foot-lock)")
    for ext in ("gltf", "usda", "usdz"):
        _step(["convert", str(out / "wave.glb"), "-o", str(out / f"wave.{ext}")])
    # Validate every output with the same checks a CI job runs.
    outputs = sorted(str(p) for p in out.iterdir() if p.suffix in (".glb", ".gltf", ".usdc", ".usda", ".usdz"))
    _step(["validate", *outputs, "--max-influences", "4", "--jobs", "2"])
    # The same animation through both formats must deform identically.
    start = time.perf_counter()
    glb = io.read(out / "wave.glb")
    ours = skin_asset(glb)[0]
    assert ours is not None, "the demo's figure is skinned"
    clip = glb.animations[0]
    frames = list(range(0, clip.frame_count, 10))
    from .io.usd import bake_points, time_codes

    theirs = bake_points(out / "wave.usdc", time_codes(clip.times[frames], clip.fps).tolist())["body"]
    error = float(np.max(np.abs(theirs - ours[frames])))
    agreement = {"frames_checked": len(frames), "max_abs_difference_m": error,
                 "seconds": round(time.perf_counter() - start, 3)}
    (out / "agreement.json").write_text(json.dumps(agreement, indent=2) + "\n")
    print(f"UsdSkel.BakeSkinning (wave.usdc) vs toolkit LBS (wave.glb): max |difference| {error:.2e} m "
          f"over {len(frames)} frames")
    if error > 1e-5:
        print("demo: the two outputs disagree by more than 1e-5 m", file=sys.stderr)
        return 1
    # Pictures: a contact sheet of the wave (front and side, 6 frames) and a weight heat map.
    from .inspector import Inspector

    wave_asset = io.read(out / "wave.glb")
    sheet = Inspector(wave_asset).contact_sheet(out / "wave-contact-sheet.png", times=np.linspace(0, 8, 6),
                                                tile=(240, 280))
    heat = Inspector(io.read(figure)).screenshot(out / "weights-rShldr.png", color="weights", joint="rShldr")
    print(f"wrote {sheet} and {heat}")
    print(f"demo outputs in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(run(Path(sys.argv[1] if len(sys.argv) > 1 else "out")))
