"""Benchmarks (not timed tests): ``make bench`` or ``python bench/run.py [--repeat N]``.

Each task runs in a fresh subprocess so its peak memory (max RSS) is its own.
Tasks: read the bundled figure (12.4k vertices, 56 joints, 8 s at 25 fps) and
write it as .glb and .usdc; FK of the clip; LBS of every frame; import PHF and
convert it with the 8 s wave motion to .glb and .usdc (whole CLI runs); bake
51 joints x 10,000 frames of tracks (with FK); retarget walk.bvh.
"""
from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FIGURE = REPO / "fixtures" / "humanoid-wave.glb"

PHF = REPO.parent / "shared" / "real-assets" / "poser" / "PHF-LoRes.cr2"
WAVE = REPO / "fixtures" / "motions" / "wave.csv"
WALK = REPO.parent / "shared" / "real-assets" / "bvh" / "walk.bvh"

TASKS = {
    "convert_glb": """
from toolkit import io
asset = io.read(FIGURE)
t0 = time.perf_counter(); io.write(asset, OUT / "bench.glb"); result = time.perf_counter() - t0
""",
    "convert_usdc": """
from toolkit import io
asset = io.read(FIGURE)
import toolkit.io.usd
t0 = time.perf_counter(); io.write(asset, OUT / "bench.usdc"); result = time.perf_counter() - t0
""",
    "read_glb": """
from toolkit import io
io.read(FIGURE)
t0 = time.perf_counter(); io.read(FIGURE); result = time.perf_counter() - t0
""",
    "fk_201_frames": """
from toolkit import io
from toolkit.ops.fk import forward_kinematics
asset = io.read(FIGURE)
t0 = time.perf_counter(); forward_kinematics(asset.skeleton, asset.animations[0]); result = time.perf_counter() - t0
""",
    "import_phf": """
from toolkit import io
t0 = time.perf_counter(); io.read(PHF); result = time.perf_counter() - t0
""",
    "phf_wave_to_glb": """
from toolkit.cli import main
t0 = time.perf_counter()
assert main(["-q", "convert", str(PHF), "--motion", str(WAVE), "--fps", "25", "-o", str(OUT / "phf.glb")]) == 0
result = time.perf_counter() - t0
""",
    "phf_wave_to_usdc": """
from toolkit.cli import main
t0 = time.perf_counter()
assert main(["-q", "convert", str(PHF), "--motion", str(WAVE), "--fps", "25", "-o", str(OUT / "phf.usdc")]) == 0
result = time.perf_counter() - t0
""",
    "bake_51x10000": """
import numpy as np
from toolkit.canonical import MOVABLE_JOINT_NAMES, canonical_skeleton
from toolkit.model.tracks import EulerTracks
from toolkit.ops.bake import bake_tracks
from toolkit.ops.fk import forward_kinematics
cols = tuple(f"{j}.{c}" for j in MOVABLE_JOINT_NAMES for c in ("rx", "ry", "rz"))
rng = np.random.default_rng(0)
tracks = EulerTracks(times=np.arange(10000) / 25, columns=cols, values=rng.uniform(-30, 30, (10000, len(cols))))
t0 = time.perf_counter()
clip = bake_tracks(canonical_skeleton(), tracks, fps=25)
forward_kinematics(canonical_skeleton(), clip)
result = time.perf_counter() - t0
""",
    "retarget_walk_bvh": """
from toolkit import io
from toolkit.canonical import canonical_skeleton
from toolkit.ops.retarget import retarget
src = io.read(WALK)
t0 = time.perf_counter(); retarget(src.skeleton, src.animations[0], canonical_skeleton()); result = time.perf_counter() - t0
""",
    "lbs_201_frames": """
from toolkit import io
from toolkit.ops.lbs import skin_asset
asset = io.read(FIGURE)
t0 = time.perf_counter(); skin_asset(asset); result = time.perf_counter() - t0
""",
}

RUNNER = """
import json, resource, sys, time
from pathlib import Path
FIGURE = Path({figure!r}); OUT = Path({out!r}); PHF = Path({phf!r}); WAVE = Path({wave!r}); WALK = Path({walk!r})
t_start = time.perf_counter()
{body}
total = time.perf_counter() - t_start
print(json.dumps({{"seconds": result, "total_seconds": total,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""


def run_task(name: str, out: Path) -> dict:
    code = RUNNER.format(figure=str(FIGURE), out=str(out), phf=str(PHF), wave=str(WAVE), walk=str(WALK),
                         body=TASKS[name])
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=Path, default=REPO / "out" / "bench")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = {}
    for name in TASKS:
        if ("phf" in name and not PHF.is_file()) or ("walk" in name and not WALK.is_file()):
            print(f"{name:16s} skipped: ../shared/real-assets not found")
            continue
        runs = [run_task(name, args.out) for _ in range(args.repeat)]
        best = min(runs, key=lambda r: r["seconds"])
        rows[name] = {"best_seconds": round(best["seconds"], 4),
                      "median_seconds": round(sorted(r["seconds"] for r in runs)[len(runs) // 2], 4),
                      "peak_rss_mb": round(max(r["peak_rss_mb"] for r in runs), 1)}
        print(f"{name:18s} best {best['seconds'] * 1000:8.1f} ms   peak RSS {rows[name]['peak_rss_mb']:7.1f} MB")
    sizes = {p.name: p.stat().st_size for p in sorted(args.out.glob("bench.*"))}
    report = {"machine": {"python": platform.python_version(), "cpu": platform.processor() or platform.machine(),
                          "cores": __import__("os").cpu_count()}, "tasks": rows, "output_bytes": sizes}
    (args.out / "results.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(sizes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
