"""FBX to .glb, whole process: ``toolkit convert`` against Blender's FBX import + glTF export.

``python bench/fbx_bench.py [--runs N]`` (needs the ``make interop`` venv, or ``TOOLKIT_BPY_PYTHON``).
Blender first writes the test file: the bundled figure subdivided once (about 50k vertices,
skinned on 56 joints) with its wave stretched to 250 frames. Then the two conversions run
alternately, each as a fresh process timed from launch to exit (interpreter start-up and
imports included on both sides); the result is the median of the per-pair ratios.
Prints a table and a JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FIGURE = REPO / "fixtures" / "humanoid-wave.glb"
BPY = Path(os.environ.get("TOOLKIT_BPY_PYTHON", REPO / ".interop-venv" / "bin" / "python"))

MAKE = """
import sys, bpy
out = sys.argv[-1]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = 25
bpy.ops.import_scene.gltf(filepath=sys.argv[-2])
for obj in [o for o in scene.objects if o.type == "MESH" and o.parent is None and not o.modifiers]:
    bpy.data.objects.remove(obj)
body = next(o for o in scene.objects if o.type == "MESH")
bpy.context.view_layer.objects.active = body
mod = body.modifiers.new("subdivide", "SUBSURF")
mod.levels = 1
mod.subdivision_type = "SIMPLE"
bpy.ops.object.modifier_apply(modifier=mod.name)
arm = next(o for o in scene.objects if o.type == "ARMATURE")
action = arm.animation_data.action
start, end = action.frame_range
for curve in action.fcurves:  # stretch the wave to 250 frames
    for key in curve.keyframe_points:
        key.co.x = start + (key.co.x - start) * 249.0 / (end - start)
        key.handle_left.x = key.co.x
        key.handle_right.x = key.co.x
scene.frame_start, scene.frame_end = int(start), int(start) + 249
print("vertices", len(body.data.vertices))
bpy.ops.export_scene.fbx(filepath=out, object_types={"ARMATURE", "MESH"}, add_leaf_bones=False, bake_anim=True,
                         bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False,
                         bake_anim_simplify_factor=0.0, apply_scale_options="FBX_SCALE_ALL")
"""

BLENDER = """
import sys, bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.fbx(filepath=sys.argv[-2])
bpy.ops.export_scene.gltf(filepath=sys.argv[-1], export_format="GLB")
"""


def timed(command: list[str]) -> float:
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"{command[:3]} failed:\n{result.stdout[-2000:]}{result.stderr[-2000:]}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    if not BPY.is_file():
        raise SystemExit(f"Blender (bpy) not found at {BPY}: run `make interop` or set TOOLKIT_BPY_PYTHON")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        big = tmp / "figure-50k-250.fbx"
        made = subprocess.run([str(BPY), "-c", MAKE, str(FIGURE), str(big)], capture_output=True, text=True,
                              check=True)
        vertices = int(next(line.split()[1] for line in made.stdout.splitlines() if line.startswith("vertices")))
        ours_cmd = [sys.executable, "-m", "toolkit", "convert", str(big), "-o", str(tmp / "ours.glb")]
        blender_cmd = [str(BPY), "-c", BLENDER, str(big), str(tmp / "blender.glb")]
        ours, blender = [], []
        for _ in range(args.runs):
            ours.append(timed(ours_cmd))
            blender.append(timed(blender_cmd))
        ratios = [o / b for o, b in zip(ours, blender)]
        result = {"vertices": vertices, "frames": 250, "fbx_bytes": big.stat().st_size, "runs": args.runs,
                  "toolkit_s": [round(s, 3) for s in ours], "blender_s": [round(s, 3) for s in blender],
                  "median_ratio": round(statistics.median(ratios), 3),
                  "glb_bytes": {"toolkit": (tmp / "ours.glb").stat().st_size,
                                "blender": (tmp / "blender.glb").stat().st_size}}
    print(f"{'run':>4} {'toolkit s':>10} {'Blender s':>10} {'ratio':>6}")
    for i, (o, b) in enumerate(zip(ours, blender)):
        print(f"{i:>4} {o:>10.2f} {b:>10.2f} {o / b:>6.3f}")
    print(f"median ratio {result['median_ratio']} ({vertices} vertices, 250 frames; target <= 0.3)")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
