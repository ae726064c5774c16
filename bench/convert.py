"""Conversion speed: PHF + the 8 s wave motion to .glb and .usdc, against Blender's exporters.

``python bench/convert.py``. Each toolkit task runs in a fresh process (so its peak RSS is
its own); times exclude interpreter start-up and imports. With the ``make interop`` venv
(bpy 4.5), Blender imports our .glb and exports it again as .glb and as USD, timed inside
Blender the same way. Prints a table and a JSON line.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PHF = REPO.parent / "shared" / "real-assets" / "poser" / "PHF-LoRes.cr2"
WAVE = REPO / "fixtures" / "motions" / "wave.csv"
BPY = REPO / ".interop-venv" / "bin" / "python"

TOOLKIT = """
import json, resource, sys, time
from pathlib import Path
import toolkit.io.gltf, toolkit.io.usd, toolkit.io.poser, toolkit.io.tracks  # imports are not timed
import scipy.sparse, scipy.spatial
if sys.argv[2].endswith(("usd", "usda", "usdc", "usdz")):
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, UsdUtils, Vt
from toolkit import io
from toolkit.pipeline import apply_motion
out = Path(sys.argv[2])
start = time.perf_counter()
asset = io.read(sys.argv[1])
asset, _ = apply_motion(asset, Path(sys.argv[3]), fps=25, compensation="foot-lock")
io.write(asset, out)
seconds = time.perf_counter() - start
print(json.dumps({"seconds": seconds, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "bytes": out.stat().st_size}))
"""

REWRITE = """
import json, resource, sys, time
from pathlib import Path
import toolkit.io.gltf, toolkit.io.usd  # imports are not timed
import scipy.sparse
if sys.argv[2].endswith(("usd", "usda", "usdc", "usdz")):
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, UsdUtils, Vt
from toolkit import io
start = time.perf_counter()
io.write(io.read(sys.argv[1]), sys.argv[2])
seconds = time.perf_counter() - start
print(json.dumps({"seconds": seconds, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "bytes": Path(sys.argv[2]).stat().st_size}))
"""

BLENDER = """
import json, sys, time
import bpy
src, glb, usd = sys.argv[1:4]
bpy.ops.wm.read_factory_settings(use_empty=True)
t0 = time.perf_counter(); bpy.ops.import_scene.gltf(filepath=src); t1 = time.perf_counter()
bpy.ops.export_scene.gltf(filepath=glb, export_format="GLB"); t2 = time.perf_counter()
bpy.ops.wm.usd_export(filepath=usd, export_animation=True); t3 = time.perf_counter()
print(json.dumps({"import_glb": t1 - t0, "export_glb": t2 - t1, "export_usd": t3 - t2}))
"""


def run(cmd: list[str]) -> dict:
    result = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> int:
    if not PHF.is_file():
        print(f"skipped: {PHF} not found")
        return 0
    out = Path(tempfile.mkdtemp(prefix="toolkit-convert-bench-"))
    rows = {}
    for ext in ("glb", "usdc"):
        runs = [run([sys.executable, "-c", TOOLKIT, str(PHF), str(out / f"phf.{ext}"), str(WAVE)]) for _ in range(3)]
        best = min(runs, key=lambda r: r["seconds"])
        rows[f"toolkit_to_{ext}"] = {"seconds": round(best["seconds"], 3),
                                     "peak_rss_mb": round(max(r["peak_rss_mb"] for r in runs), 1),
                                     "bytes": best["bytes"]}
        print(f"toolkit PHF + wave -> .{ext:5s} {best['seconds']:6.3f} s   peak RSS {rows[f'toolkit_to_{ext}']['peak_rss_mb']:6.1f} MB"
              f"   {best['bytes'] / 1e6:.2f} MB")
    # The same work as Blender's row below: read our .glb and write it again.
    for ext in ("glb", "usdc"):
        runs = [run([sys.executable, "-c", REWRITE, str(out / "phf.glb"), str(out / f"again.{ext}")]) for _ in range(3)]
        best = min(runs, key=lambda r: r["seconds"])
        rows[f"toolkit_glb_to_{ext}"] = {"seconds": round(best["seconds"], 3),
                                         "peak_rss_mb": round(max(r["peak_rss_mb"] for r in runs), 1)}
        print(f"toolkit .glb -> .{ext:5s}        {best['seconds']:6.3f} s   peak RSS {best['peak_rss_mb']:6.1f} MB")
    if BPY.is_file():
        runs = [run([str(BPY), "-c", BLENDER, str(out / "phf.glb"), str(out / "blender.glb"),
                     str(out / "blender.usdc")]) for _ in range(3)]
        best = {k: round(min(r[k] for r in runs), 3) for k in runs[0]}
        rows["blender"] = best
        print(f"Blender 4.5: import .glb {best['import_glb']:.3f} s, then export .glb {best['export_glb']:.3f} s, "
              f"export USD with animation {best['export_usd']:.3f} s")
    else:
        print("Blender: skipped (run `make interop` to create .interop-venv with bpy)")
    print(json.dumps({"benchmark": "convert", **rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
