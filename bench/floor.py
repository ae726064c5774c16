"""The floor of a 50k-vertex, 250-frame bake: what any tool pays to read and write the same data.

``python bench/floor.py [--runs 5]``

Each run is one fresh process doing only the steps a bake cannot avoid, with the same libraries
the toolkit and the ``UsdSkel.BakeSkinning`` script use, and timing each step (wall and CPU):
starting the interpreter (``python -c pass``), importing numpy and OpenUSD, parsing the input ``.usda``
(``Sdf.Layer.FindOrOpen``), and writing 250 frames x 49,962 points as ``Vec3f`` time samples to a
``.usdc`` (``SetTimeSample`` in a change block, one ``Save``), or as an uncompressed ``.npz``
(``zipfile`` + ``crc32``, 1 MiB writes). No skinning: the points are a fixed array. Medians of
``--runs`` runs; NUMPY_MADVISE_HUGEPAGE=0 and OPENBLAS_NUM_THREADS=1, as the toolkit's CLI sets.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

import assets  # noqa: E402

CHILD = r"""
import json, os, sys, time
t0 = time.perf_counter(); c0 = time.process_time()
steps = {}
def mark(name):
    global t0, c0
    t, c = time.perf_counter(), time.process_time()
    steps[name] = (t - t0, c - c0)
    t0, c0 = t, c
import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt
mark("import numpy + pxr")
layer = Sdf.Layer.FindOrOpen(sys.argv[1])
stage = Usd.Stage.Open(layer)
mark("parse + open the .usda")
frames, vertices = 250, 49962
points = np.random.default_rng(0).random((frames, vertices, 3), dtype=np.float32)
mark("(making the points: not part of the floor)")
out = sys.argv[2]
if out.endswith(".usdc"):
    dst = Sdf.Layer.CreateNew(out)
    prim = Sdf.CreatePrimInLayer(dst, "/Mesh")
    prim.specifier = Sdf.SpecifierDef
    path = Sdf.AttributeSpec(prim, "points", Sdf.ValueTypeNames.Point3fArray).path
    import ctypes
    with Sdf.ChangeBlock():
        for f in range(frames):   # filled by memmove, as toolkit.io.usd.vt_array does (FromNumpy: +0.15-0.3 s)
            value = Vt.Vec3fArray(vertices)
            ctypes.memmove(np.asarray(value).ctypes.data, points[f].ctypes.data, points[f].nbytes)
            dst.SetTimeSample(path, float(f), value)
    mark("author 250 samples")
    dst.Save()
    mark("save the .usdc")
else:
    import zipfile
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED, allowZip64=True) as archive:
        with archive.open("body.npy", "w", force_zip64=True) as member:
            np.lib.format.write_array_header_1_0(member, {"descr": "<f4", "fortran_order": False,
                                                          "shape": points.shape})
            data = memoryview(points.reshape(-1)).cast("B")
            for start in range(0, len(data), 2**20):
                member.write(data[start:start + 2**20])
    mark("write the .npz")
print(json.dumps(steps))
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--out", type=Path, default=REPO / "out" / "bench")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    figure = assets.figure(args.out)
    env = {**os.environ, "NUMPY_MADVISE_HUGEPAGE": "0", "OPENBLAS_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory(dir=args.out) as tmp:
        script = Path(tmp) / "floor.py"
        script.write_text(CHILD)
        results: dict[str, list[tuple[float, float]]] = {}
        for _ in range(args.runs):
            start = os.times()
            subprocess.run([sys.executable, "-c", "pass"], env=env, check=True)
            whole = os.times()
            cpu = (whole.children_user - start.children_user) + (whole.children_system - start.children_system)
            results.setdefault("interpreter start and exit (CPU)", []).append((cpu, cpu))
            for ext in ("usdc", "npz"):
                start = os.times()
                done = subprocess.run([sys.executable, str(script), str(figure["usda"]),
                                       str(Path(tmp) / f"floor.{ext}")], env=env, capture_output=True,
                                      text=True, check=True)
                whole = os.times()
                steps = json.loads(done.stdout)
                for name, value in steps.items():
                    results.setdefault(f"{ext}: {name}", []).append(tuple(value))
                cpu = (whole.children_user - start.children_user) + (whole.children_system - start.children_system)
                results.setdefault(f"{ext}: whole process (CPU)", []).append((cpu, cpu))
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}, {args.runs} runs, medians")
    print("| step | wall | CPU |")
    print("|---|---:|---:|")
    medians = {name: (statistics.median(v[0] for v in values), statistics.median(v[1] for v in values))
               for name, values in results.items()}
    for name, (wall, cpu) in medians.items():
        print(f"| {name} | {wall:.3f} s | {cpu:.3f} s |")
    for ext in ("usdc", "npz"):
        counted = [v for k, v in medians.items() if k.startswith(f"{ext}: ") and "(" not in k]
        start = medians["interpreter start and exit (CPU)"][1]
        print(f"| **floor to .{ext}** (interpreter + the steps above) | {start + sum(v[0] for v in counted):.3f} s | "
              f"{start + sum(v[1] for v in counted):.3f} s |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
