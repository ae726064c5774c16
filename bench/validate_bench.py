"""Time ``toolkit validate`` against the Khronos glTF-Validator on the same files.

``python bench/validate_bench.py``: PHF as .glb (needs ../shared/real-assets) and a
generated 50k-vertex, 250-frame asset; each tool's best of three whole runs.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
NODE_SCRIPT = REPO / "tests" / "node" / "validate.mjs"


def best(cmd: list[str], runs: int = 3) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=False)
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> int:
    from toolkit import io
    from toolkit.creation import humanoid, wave_motion
    from toolkit.model import Asset

    out = Path(tempfile.mkdtemp(prefix="toolkit-validate-bench-"))
    files = []
    phf = REPO.parent / "shared" / "real-assets" / "poser" / "PHF-LoRes.cr2"
    if phf.is_file():
        io.write(io.read(phf), out / "phf.glb")
        files.append(out / "phf.glb")
    body = humanoid(rings=38, sides=56, small_rings=12, small_sides=16)
    big = Asset(skeleton=body.skeleton, meshes=body.meshes, skins=body.skins,
                animations=(wave_motion(seconds=10.0),))
    io.write(big, out / "big.glb")
    files.append(out / "big.glb")
    print(f"big.glb: {body.meshes[0].vertex_count} vertices, {big.animations[0].frame_count} frames")
    for path in files:
        ours = best([sys.executable, "-m", "toolkit", "validate", str(path), "--jobs", "1"])
        theirs = best(["node", str(NODE_SCRIPT), str(path)])
        print(f"{path.name:8s} toolkit validate {ours:6.2f} s   Khronos glTF-Validator {theirs:6.2f} s "
              f"({path.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
