"""Generate the hostile-input corpus: one folder per case, each with the command to run on it.

    python tests/hostile/make_corpus.py OUT        # writes OUT/<case>/... and OUT/cases.json

Every case folder holds ``asset/`` (the input and the files it may use), ``outside/`` (files
the input must never read: each holds :data:`MARKER`) and ``out/`` (where outputs go). A case
says which command to run (in the case folder), which exit codes are right, and whether the
marker may appear in the outputs (only when ``--allow-path`` allows the outside folder).
Large inputs are compressed or sparse files, so the corpus is small on disk (about 3 MB).
"""
from __future__ import annotations

import base64
import gzip
import json
import struct
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

#: Planted in every file outside the allowed roots; it must never show up in an output.
MARKER = "HOSTILEMARKER7731"
#: A PNG that carries the marker in a text chunk (a valid image, so readers would embed it).
_PNG = (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0)
        + b"\x90wS\xde" + struct.pack(">I", 4 + len(MARKER)) + b"tEXt" + b"c\x00\x00\x00" + MARKER.encode()
        + b"\x00\x00\x00\x00" + struct.pack(">I", 12) + b"IDAT" + b"x\x9cc\xf8\xcf\xc0\x00\x00\x03\x01\x01\x00"
        + b"\x18\xdd\x8d\xb0" + b"\x00\x00\x00\x00IEND\xaeB`\x82")


@dataclass
class Case:
    """One hostile input and the command that must handle it."""

    name: str
    kind: str                      # the class of attack (outside-root, limit, stride, overwrite, clean-error, ...)
    argv: list[str]                # toolkit arguments, paths relative to the case folder
    exit_codes: list[int]          # acceptable exit codes
    marker_allowed: bool = False   # --allow-path lets the outside files in
    stdout: str | None = None      # a regular expression stdout must match
    stderr: str | None = None      # a regular expression stderr must match
    env: dict[str, str] = field(default_factory=dict)


def _triangle_gltf(extra: dict | None = None, *, buffer_uri: str | None = None) -> dict:
    """A one-triangle glTF with an embedded (or external) 42-byte buffer, merged with ``extra``."""
    blob = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<3H", 0, 1, 2)
    uri = buffer_uri or "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"mesh": 0, "name": "tri"}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "buffers": [{"byteLength": len(blob), "uri": uri}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                           {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                          "min": [0, 0, 0], "max": [1, 1, 0]},
                         {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]}
    for key, value in (extra or {}).items():
        doc[key] = value
    return doc


def _triangle_blob() -> bytes:
    return struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<3H", 0, 1, 2)


def _animated_gltf(sampler_input: dict, interpolation: str = "LINEAR", output_count: int = 2) -> dict:
    """An animated two-node rig whose sampler input accessor is ``sampler_input``."""
    doc = _triangle_gltf()
    doc["nodes"] = [{"name": "hip", "children": [1]}, {"name": "abdomen", "translation": [0, 0.1, 0]},
                    {"mesh": 0, "name": "tri"}]
    doc["scenes"] = [{"nodes": [0, 2]}]
    doc["accessors"] += [sampler_input,
                         {"componentType": 5126, "count": output_count, "type": "VEC4"}]
    doc["animations"] = [{"name": "a", "samplers": [{"input": 2, "output": 3, "interpolation": interpolation}],
                          "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}}]}]
    return doc


def _write(path: Path, data: bytes | str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def _json(path: Path, doc) -> Path:
    return _write(path, json.dumps(doc))


_USDA_MESH = """def Mesh "{name}"
{{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    custom string note = "{note}"
}}
"""

_CR2 = """{{
version
	{{
	number 11
	}}
figureResFile {res}
actor BODY:1
	{{
	}}
actor c0:1
	{{
	storageOffset 0 0 0
	geomHandlerGeom 13 c0
	}}
actor BODY:1
	{{
	name BODY
	parent UNIVERSE
	origin 0 0 0
	}}
actor c0:1
	{{
	name c0
	parent BODY:1
	origin 0 0 0
	endPoint 0.9 0 0
	}}
figure
	{{
	root BODY:1
	addChild c0:1
		BODY:1
	}}
}}
"""

_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\ng c0\nf 1 2 3\n"
_OBJ_MTL = "mtllib {lib}\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\ng c0\nusemtl skin\nf 1/1 2/2 3/3\n"


def _bvh(hierarchy: str, channels: int, frames: int = 2) -> str:
    rows = "\n".join(" ".join(["0"] * channels) for _ in range(frames))
    return f"HIERARCHY\n{hierarchy}MOTION\nFrames: {frames}\nFrame Time: 0.04\n{rows}\n"


def _bvh_chain(depth: int) -> str:
    lines = ["ROOT hip", "{", "OFFSET 0 0 0", "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for k in range(depth):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * (depth + 1)
    return _bvh("\n".join(lines) + "\n", 6 + 3 * depth)


def _bvh_siblings(count: int) -> str:
    lines = ["ROOT hip", "{", "OFFSET 0 0 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    for k in range(count):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "CHANNELS 0", "End Site", "{", "OFFSET 0 1 0", "}", "}"]
    return _bvh("\n".join(lines + ["}"]) + "\n", 3)


def _tracks(times: list[float], **overrides) -> dict:
    doc = {"format": "toolkit-tracks", "version": 1, "fps": 25.0, "order": "ZYX",
           "units": {"angle": "deg", "length": "m", "time": "s"}, "times": times,
           "channels": ["hip.rx"], "values": [[0.0] for _ in times]}
    doc.update(overrides)
    return doc


def _calibration(**front) -> dict:
    view = {"model": "pinhole", "size": [640, 480], "R": [[1, 0, 0], [0, -1, 0], [0, 0, -1]], "t": [0, 1, 5],
            "K": [[500, 0, 320], [0, 500, 240], [0, 0, 1]], "dist": [0, 0, 0, 0, 0]}
    side = dict(view, R=[[0, 0, -1], [0, -1, 0], [-1, 0, 0]])
    return {"world": "toolkit", "views": {"front": dict(view, **front), "side": side}}


def build(root: str | Path) -> list[Case]:
    """Write every case under ``root`` and return them (also written to ``root/cases.json``)."""
    root = Path(root)
    cases: list[Case] = []

    def case(name: str, kind: str, argv: list[str], codes: list[int], **kw) -> Path:
        folder = root / name
        (folder / "asset").mkdir(parents=True, exist_ok=True)
        (folder / "outside").mkdir(parents=True, exist_ok=True)
        (folder / "out").mkdir(parents=True, exist_ok=True)
        _write(folder / "outside" / "secret.txt", MARKER + "\n")
        cases.append(Case(name=name, kind=kind, argv=argv, exit_codes=codes, **kw))
        return folder

    outside_usda = "#usda 1.0\n" + _USDA_MESH.format(name=MARKER, note=MARKER)

    # --- files outside the asset's folder ------------------------------------------------------
    for name, arc in [("usd-sublayer-outside", '(\n    subLayers = [@../outside/x.usda@]\n)\n'),
                      ("usd-sublayer-absolute", None)]:
        f = case(name, "outside-root", ["convert", "asset/root.usda", "-o", "out/x.glb"], [2])
        _write(f / "outside" / "x.usda", outside_usda)
        if arc is None:
            arc = f'(\n    subLayers = [@{(f / "outside" / "x.usda").resolve()}@]\n)\n'
        _write(f / "asset" / "root.usda", "#usda 1.0\n" + arc + _USDA_MESH.format(name="mine", note="ok"))
    f = case("usd-reference-outside", "outside-root", ["convert", "asset/root.usda", "-o", "out/x.glb"], [2])
    _write(f / "outside" / "x.usda", outside_usda)
    _write(f / "asset" / "root.usda", f'#usda 1.0\ndef Xform "A" (references = @../outside/x.usda@</{MARKER}>)\n{{\n}}\n')
    f = case("usd-payload-absolute", "outside-root", ["convert", "asset/root.usda", "-o", "out/x.glb"], [2])
    _write(f / "outside" / "x.usda", outside_usda)
    _write(f / "asset" / "root.usda", f'#usda 1.0\ndef Xform "A" (payload = @{(f / "outside" / "x.usda").resolve()}@</{MARKER}>)\n{{\n}}\n')
    f = case("usd-variant-reference-outside", "outside-root", ["convert", "asset/root.usda", "-o", "out/x.usda"], [2])
    _write(f / "outside" / "x.usda", outside_usda)
    _write(f / "asset" / "root.usda", '#usda 1.0\ndef Xform "C" (\n    variants = { string v = "one" }\n'
           '    prepend variantSets = "v"\n)\n{\n    variantSet "v" = {\n        "one" (references = '
           f'@../outside/x.usda@</{MARKER}>) {{\n        }}\n    }}\n}}\n')
    f = case("usd-nested-sublayer-outside", "outside-root", ["convert", "asset/root.usda", "-o", "out/x.glb"], [2])
    _write(f / "outside" / "x.usda", outside_usda)
    _write(f / "asset" / "inner.usda", '#usda 1.0\n(\n    subLayers = [@../outside/x.usda@]\n)\n')
    _write(f / "asset" / "root.usda", '#usda 1.0\n(\n    subLayers = [@inner.usda@]\n)\n' + _USDA_MESH.format(name="m", note="ok"))
    f = case("validate-usd-outside", "outside-root", ["validate", "asset/root.usda"], [1],
             stdout="ASSET_OUTSIDE_ROOT")
    _write(f / "outside" / "x.usda", outside_usda)
    _write(f / "asset" / "root.usda", "#usda 1.0\n(\n    subLayers = [@../outside/x.usda@]\n)\n"
           + _USDA_MESH.format(name="mine", note="ok"))
    f = case("usd-sublayer-skip-outside", "outside-root",
             ["convert", "asset/root.usda", "-o", "out/x.usda", "--skip-outside"], [0], stderr="left out")
    _write(f / "outside" / "x.usda", outside_usda)
    _write(f / "asset" / "root.usda", "#usda 1.0\n(\n    subLayers = [@../outside/x.usda@]\n)\n"
           + _USDA_MESH.format(name="mine", note="ok"))
    f = case("usd-sublayer-allowed", "outside-root",
             ["convert", "asset/root.usda", "-o", "out/x.usda", "--allow-path", "outside"], [0], marker_allowed=True)
    _write(f / "outside" / "x.usda", outside_usda)
    _write(f / "asset" / "root.usda", "#usda 1.0\n(\n    subLayers = [@../outside/x.usda@]\n)\n")
    texture_material = ('def Material "M"\n{{\n    token outputs:surface.connect = </M/S.outputs:surface>\n'
                        '    def Shader "S"\n    {{\n        uniform token info:id = "UsdPreviewSurface"\n'
                        '        color3f inputs:diffuseColor.connect = </M/T.outputs:rgb>\n        token outputs:surface\n    }}\n'
                        '    def Shader "T"\n    {{\n        uniform token info:id = "UsdUVTexture"\n'
                        '        asset inputs:file = @{tex}@\n        float3 outputs:rgb\n    }}\n}}\n'
                        'def Mesh "m" (prepend apiSchemas = ["MaterialBindingAPI"])\n{{\n    int[] faceVertexCounts = [3]\n'
                        '    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n'
                        '    rel material:binding = </M>\n}}\n')
    for name, out, extra in [("usd-texture-outside-glb", "out/x.glb", []), ("usd-texture-absolute-usda", "out/x.usda", [])]:
        f = case(name, "outside-root", ["convert", "asset/root.usda", "-o", out, *extra], [2])
        _write(f / "outside" / "tex.png", _PNG)
        tex = "../outside/tex.png" if "absolute" not in name else str((f / "outside" / "tex.png").resolve())
        _write(f / "asset" / "root.usda", "#usda 1.0\n" + texture_material.format(tex=tex))
    f = case("usd-texture-skip-outside", "outside-root",
             ["convert", "asset/root.usda", "-o", "out/x.glb", "--skip-outside"], [0])
    _write(f / "outside" / "tex.png", _PNG)
    _write(f / "asset" / "root.usda", "#usda 1.0\n" + texture_material.format(tex="../outside/tex.png"))

    for name, res in [("poser-res-dotdot", "..:outside:secret.obj"),
                      ("poser-runtime-dotdot", ":Runtime:..:..:outside:secret.obj"),
                      ("poser-etc-passwd", ":..:..:..:..:..:..:..:..:..:..:..:..:etc:passwd")]:
        f = case(name, "outside-root", ["convert", "asset/Runtime/Libraries/fig.cr2", "-o", "out/x.glb"], [2])
        _write(f / "outside" / "secret.obj", f"# {MARKER}\n" + _OBJ)
        _write(f / "asset" / "Runtime" / "Libraries" / "fig.cr2", _CR2.format(res=res))
    f = case("validate-poser-outside", "outside-root", ["validate", "asset/Runtime/Libraries/fig.cr2"], [1],
             stdout="ASSET_OUTSIDE_ROOT")
    _write(f / "outside" / "secret.obj", f"# {MARKER}\n" + _OBJ)
    _write(f / "asset" / "Runtime" / "Libraries" / "fig.cr2", _CR2.format(res=":Runtime:..:..:outside:secret.obj"))
    prop = ("prop ball:1\n\t{{\n\tobjFileGeom 0 0 {res}\n\t}}\nprop ball:1\n\t{{\n\tname ball\n\tparent c0:1\n\t}}\n")
    for name, extra, codes in [("poser-prop-outside", [], [2]), ("poser-prop-skip-outside", ["--skip-outside"], [0])]:
        f = case(name, "outside-root", ["convert", "asset/Runtime/Libraries/fig.cr2", "-o", "out/x.glb", *extra], codes)
        _write(f / "outside" / "secret.obj", f"# {MARKER}\n" + _OBJ)
        _write(f / "asset" / "Runtime" / "Geometries" / "fig.obj", _OBJ)
        cr2 = _CR2.format(res=":Runtime:Geometries:fig.obj")
        cr2 = cr2.replace("figure\n", prop.format(res=":Runtime:..:..:outside:secret.obj") + "figure\n", 1)
        _write(f / "asset" / "Runtime" / "Libraries" / "fig.cr2", cr2)
    f = case("poser-mtllib-outside", "outside-root", ["convert", "asset/Runtime/Libraries/fig.cr2", "-o", "out/x.glb"], [2])
    _write(f / "outside" / "x.mtl", f"newmtl skin\nKd 1 0 0\nmap_Kd tex.png\n# {MARKER}\n")
    _write(f / "outside" / "tex.png", _PNG)
    _write(f / "asset" / "Runtime" / "Geometries" / "fig.obj", _OBJ_MTL.format(lib="../../../outside/x.mtl"))
    _write(f / "asset" / "Runtime" / "Libraries" / "fig.cr2", _CR2.format(res=":Runtime:Geometries:fig.obj"))

    f = case("obj-mtllib-outside", "outside-root", ["convert", "asset/x.obj", "-o", "out/x.glb"], [2])
    _write(f / "outside" / "x.mtl", f"newmtl skin\nKd 1 0 0\nmap_Kd tex.png\n# {MARKER}\n")
    _write(f / "outside" / "tex.png", _PNG)
    _write(f / "asset" / "x.obj", _OBJ_MTL.format(lib="../outside/x.mtl"))
    for name, extra, codes in [("obj-map-kd-absolute", [], [2]), ("obj-map-kd-skip-outside", ["--skip-outside"], [0])]:
        f = case(name, "outside-root", ["convert", "asset/x.obj", "-o", "out/x.glb", *extra], codes)
        _write(f / "outside" / "tex.png", _PNG)
        _write(f / "asset" / "x.mtl", f"newmtl skin\nKd 1 0 0\nmap_Kd {(f / 'outside' / 'tex.png').resolve()}\n")
        _write(f / "asset" / "x.obj", _OBJ_MTL.format(lib="x.mtl"))
    f = case("obj-texture-allowed", "outside-root",
             ["convert", "asset/x.obj", "-o", "out/x.glb", "--allow-path", "outside"], [0], marker_allowed=True)
    _write(f / "outside" / "tex.png", _PNG)
    _write(f / "asset" / "x.mtl", "newmtl skin\nKd 1 0 0\nmap_Kd ../outside/tex.png\n")
    _write(f / "asset" / "x.obj", _OBJ_MTL.format(lib="x.mtl"))
    f = case("validate-obj-outside", "outside-root", ["validate", "asset/x.obj"], [1], stdout="ASSET_OUTSIDE_ROOT")
    _write(f / "outside" / "x.mtl", f"newmtl skin\nKd 1 0 0\n# {MARKER}\n")
    _write(f / "asset" / "x.obj", _OBJ_MTL.format(lib="../outside/x.mtl"))

    f = case("gltf-buffer-outside", "outside-root", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    _write(f / "outside" / "x.bin", _triangle_blob() + MARKER.encode())
    _json(f / "asset" / "x.gltf", _triangle_gltf(buffer_uri="../outside/x.bin"))
    f = case("gltf-buffer-symlink", "outside-root", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    _write(f / "outside" / "x.bin", _triangle_blob() + MARKER.encode())
    (f / "asset" / "x.bin").symlink_to(Path("..") / "outside" / "x.bin")
    _json(f / "asset" / "x.gltf", _triangle_gltf(buffer_uri="x.bin"))
    f = case("gltf-image-absolute", "outside-root", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    _write(f / "outside" / "tex.png", _PNG)
    _json(f / "asset" / "x.gltf", _triangle_gltf({
        "images": [{"uri": str((f / "outside" / "tex.png").resolve())}], "textures": [{"source": 0}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}]}))

    # --- limits checked before memory is spent -------------------------------------------------
    big = 100_000_000
    for name, acc in [("gltf-position-count-1e8", {"componentType": 5126, "count": big, "type": "VEC3"}),
                      ("gltf-indices-count-1e8", {"componentType": 5125, "count": big, "type": "SCALAR"})]:
        f = case(name, "limit", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
        doc = _triangle_gltf()
        doc["accessors"][0 if "position" in name else 1] = acc
        _json(f / "asset" / "x.gltf", doc)
    f = case("gltf-keyframes-count-1e8", "limit", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    _json(f / "asset" / "x.gltf", _animated_gltf({"componentType": 5126, "count": big, "type": "SCALAR"},
                                                 output_count=big))
    f = case("gltf-sparse-count-1e8", "limit", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    doc = _triangle_gltf()
    doc["accessors"][0]["sparse"] = {"count": big, "indices": {"bufferView": 1, "componentType": 5123},
                                     "values": {"bufferView": 0}}
    _json(f / "asset" / "x.gltf", doc)
    f = case("gltf-step-sampler-1e6-seconds", "limit", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    keys = struct.pack("<2f", 0.0, 1e6) + struct.pack("<8f", 0, 0, 0, 1, 0, 0, 0, 1)
    doc = _animated_gltf({"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR",
                          "min": [0], "max": [1e6]}, "STEP")
    doc["buffers"].append({"byteLength": len(keys), "uri": "data:application/octet-stream;base64,"
                           + base64.b64encode(keys).decode()})
    doc["bufferViews"] += [{"buffer": 1, "byteOffset": 0, "byteLength": 8}, {"buffer": 1, "byteOffset": 8, "byteLength": 32}]
    doc["accessors"][3] = {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC4"}
    _json(f / "asset" / "x.gltf", doc)
    f = case("gltf-external-buffers-4.5GiB", "limit", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    size = 1536 * 1024 ** 2
    doc = _triangle_gltf()
    for k in range(3):
        with open(f / "asset" / f"b{k}.bin", "wb") as handle:  # sparse: nothing on disk
            handle.truncate(size)
        doc["buffers"].append({"byteLength": size, "uri": f"b{k}.bin"})
    _json(f / "asset" / "x.gltf", doc)
    f = case("gltf-external-buffer-undeclared-size", "limit", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2],
             env={"TOOLKIT_MAX_BUFFER_BYTES": "1000"})
    with open(f / "asset" / "b.bin", "wb") as handle:
        handle.truncate(5000)
    _json(f / "asset" / "x.gltf", _triangle_gltf({"buffers": [{"byteLength": 42, "uri": "b.bin"}]}))
    f = case("gltf-chain-100000-nodes", "limit", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    n = 100_000
    nodes = [{"name": f"n{k}", "children": [k + 1]} for k in range(n - 1)] + [{"name": f"n{n - 1}"}]
    nodes.append({"mesh": 0, "skin": 0})
    doc = _triangle_gltf({"nodes": nodes, "scenes": [{"nodes": [0, n]}], "skins": [{"joints": [0, n - 1]}]})
    _json(f / "asset" / "x.gltf", doc)
    f = case("gltf-chain-5000-nodes-ok", "linear-time", ["info", "asset/x.gltf"], [0])
    n = 5000
    nodes = [{"name": f"n{k}", "children": [k + 1]} for k in range(n - 1)] + [{"name": f"n{n - 1}"}]
    _json(f / "asset" / "x.gltf", _triangle_gltf({"nodes": nodes + [{"mesh": 0}], "scenes": [{"nodes": [0, n]}],
                                                 "animations": [{"samplers": [], "channels": []}],
                                                 "skins": [{"joints": [0, n - 1]}]}))
    f = case("gltf-chain-20000-nodes-unskinned", "linear-time", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [0])
    n = 20_000
    nodes = [{"name": f"n{k}", "children": [k + 1]} for k in range(n - 1)] + [{"name": f"n{n - 1}", "mesh": 0}]
    _json(f / "asset" / "x.gltf", _triangle_gltf({"nodes": nodes, "scenes": [{"nodes": [0]}]}))
    f = case("gltf-deep-json", "clean-error", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
    _write(f / "asset" / "x.gltf", '{"asset": {"version": "2.0"}, "extras": ' + "[" * 100_000 + "]" * 100_000 + "}")

    f = case("crz-60MB-inflated", "limit", ["info", "asset/x.crz"], [2])
    body = "{\nversion\n\t{\n\tnumber 11\n\t}\n" + "a 1 2\n" * 10_000_000 + "}\n"
    _write(f / "asset" / "x.crz", gzip.compress(body.encode(), 9))
    f = case("crz-11M-morph-deltas", "limit", ["info", "asset/Runtime/Libraries/fig.crz"], [2], stderr="morph delta")
    _write(f / "asset" / "Runtime" / "Geometries" / "fig.obj", _OBJ)
    morph = ("\tchannels\n\t\t{\n\t\ttargetGeom flood\n\t\t\t{\n\t\t\tdeltas\n\t\t\t\t{\n"
             + "\t\t\t\td 1 0 0 0\n" * 11_000_000 + "\t\t\t\t}\n\t\t\t}\n\t\t}\n")
    cr2 = _CR2.format(res=":Runtime:Geometries:fig.obj").replace("\tendPoint 0.9 0 0\n", "\tendPoint 0.9 0 0\n" + morph, 1)
    _write(f / "asset" / "Runtime" / "Libraries" / "fig.crz", gzip.compress(cr2.encode(), 6))
    f = case("crz-gzip-bomb", "limit", ["info", "asset/x.crz"], [2], env={"TOOLKIT_MAX_DECOMPRESSED_BYTES": "1000000"})
    _write(f / "asset" / "x.crz", gzip.compress(b"{\n" + b" " * 5_000_000 + b"}\n", 9))
    f = case("cr2-1e6-actors", "limit", ["info", "asset/x.crz"], [2])
    body = "{\n" + "".join(f"actor a{k}:1\n{{\n}}\n" for k in range(1_000_000)) + "}\n"
    _write(f / "asset" / "x.crz", gzip.compress(body.encode(), 9))
    f = case("cr2-3000-actor-chain", "linear-time", ["info", "asset/x.cr2"], [2], stderr="geometry")
    actors = "".join(f"actor a{k}:1\n{{\nparent {'a' + str(k - 1) + ':1' if k else 'UNIVERSE'}\n}}\n" for k in range(3000))
    _write(f / "asset" / "x.cr2", "{\nfigureResFile missing.obj\n" + actors + "}\n")
    f = case("cr2-3000-actor-chain-rigged", "linear-time", ["info", "asset/x.cr2"], [0])
    actors = "".join(f"actor a{k}:1\n{{\ngeomHandlerGeom 13 a{k}\n}}\n" for k in range(3000))
    actors += "".join(f"actor a{k}:1\n{{\nparent {'a' + str(k - 1) + ':1' if k else 'UNIVERSE'}\norigin 0 {k / 1000} 0\n"
                      f"endPoint 0 {(k + 1) / 1000} 0\n}}\n" for k in range(3000))
    _write(f / "asset" / "x.cr2", "{\nfigureResFile x.obj\n" + actors + "}\n")
    _write(f / "asset" / "x.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\ng a5\nf 1 2 3\n")
    f = case("cr2-deep-braces", "clean-error", ["info", "asset/x.cr2"], [2])
    _write(f / "asset" / "x.cr2", "{\n" + "a {\n" * 100_000 + "}\n" * 100_000 + "}\n")
    f = case("cr2-actor-cycle", "clean-error", ["info", "asset/x.cr2"], [2], stderr="cycle")
    _write(f / "asset" / "x.cr2", "{\nactor a:1\n{\nparent b:1\n}\nactor b:1\n{\nparent a:1\n}\n}\n")

    f = case("bvh-channels-negative", "clean-error", ["convert", "asset/x.bvh", "-o", "out/x.glb"], [2],
             stderr="CHANNELS")
    _write(f / "asset" / "x.bvh", _bvh("ROOT hip\n{\nOFFSET 0 0 0\nCHANNELS -2 Xrotation\n}\n", 0))
    f = case("bvh-channels-huge", "clean-error", ["convert", "asset/x.bvh", "-o", "out/x.glb"], [2])
    _write(f / "asset" / "x.bvh", _bvh("ROOT hip\n{\nOFFSET 0 0 0\nCHANNELS 99999999999 Xrotation\n}\n", 0))
    f = case("bvh-30000-siblings", "limit", ["convert", "asset/x.bvh", "-o", "out/x.glb"], [2])
    _write(f / "asset" / "x.bvh", _bvh_siblings(30_000))
    f = case("bvh-9000-siblings-ok", "linear-time", ["convert", "asset/x.bvh", "-o", "out/x.bvh"], [0])
    _write(f / "asset" / "x.bvh", _bvh_siblings(9000))
    f = case("bvh-1000-deep-to-bvh", "clean-error", ["convert", "asset/x.bvh", "-o", "out/x.bvh"], [0])
    _write(f / "asset" / "x.bvh", _bvh_chain(1000))
    f = case("bvh-frames-1e9", "limit", ["convert", "asset/x.bvh", "-o", "out/x.glb"], [2])
    _write(f / "asset" / "x.bvh", _bvh("ROOT hip\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
                                       "End Site\n{\nOFFSET 0 1 0\n}\n}\n", 3).replace("Frames: 2", "Frames: 1000000000"))

    # --- bufferView strides, offsets and lengths (the glTF spec) -------------------------------
    for name, view, acc in [("gltf-stride-negative", {"byteStride": -1}, {}),
                            ("gltf-stride-3", {"byteStride": 3}, {}),
                            ("gltf-stride-256", {"byteStride": 256}, {}),
                            ("gltf-stride-smaller-than-element", {"byteStride": 4}, {}),
                            ("gltf-view-offset-negative", {"byteOffset": -8}, {}),
                            ("gltf-view-past-buffer", {"byteLength": 4000}, {}),
                            ("gltf-accessor-offset-negative", {}, {"byteOffset": -4}),
                            ("gltf-accessor-offset-misaligned", {}, {"byteOffset": 2}),
                            ("gltf-count-negative", {}, {"count": -3}),
                            ("gltf-count-fraction", {}, {"count": 2.5})]:
        f = case(name, "stride", ["convert", "asset/x.gltf", "-o", "out/x.glb"], [2])
        doc = _triangle_gltf()
        doc["bufferViews"][0].update(view)
        doc["accessors"][0].update(acc)
        _json(f / "asset" / "x.gltf", doc)
    f = case("glb-chunk-length-huge", "clean-error", ["convert", "asset/x.glb", "-o", "out/x.gltf"], [2])
    js = json.dumps(_triangle_gltf()).encode()
    js += b" " * (-len(js) % 4)
    _write(f / "asset" / "x.glb", b"glTF" + struct.pack("<II", 2, 28 + len(js)) + struct.pack("<II", len(js), 0x4E4F534A)
           + js + struct.pack("<II", 0xFFFFFFF0, 0x004E4942))

    # --- outputs never overwrite an input ------------------------------------------------------
    f = case("gltf-output-sidecar-is-input", "overwrite", ["convert", "asset/a.gltf", "-o", "asset/b.gltf"], [2],
             stderr="overwrite")
    _write(f / "asset" / "b.bin", _triangle_blob())
    _json(f / "asset" / "a.gltf", _triangle_gltf(buffer_uri="b.bin"))
    f = case("convert-output-is-input", "overwrite", ["convert", "asset/a.gltf", "-o", "asset/../asset/a.gltf"], [2])
    _json(f / "asset" / "a.gltf", _triangle_gltf())
    # The USD writer would write textures/tex.png: the same bytes as the input's, so it leaves the file alone.
    f = case("obj-output-texture-is-input", "overwrite", ["convert", "asset/x.obj", "-o", "asset/x.usda"], [0])
    _write(f / "asset" / "textures" / "tex.png", _PNG.replace(MARKER.encode(), b"A" * len(MARKER)))
    _write(f / "asset" / "x.mtl", "newmtl skin\nKd 1 0 0\nmap_Kd textures/tex.png\n")
    _write(f / "asset" / "x.obj", _OBJ_MTL.format(lib="x.mtl"))
    f = case("validate-fix-onto-input-sidecar", "overwrite",
             ["validate", "asset/a.gltf", "--fix", "asset/b.gltf"], [2], stderr="overwrite")
    _write(f / "asset" / "b.bin", _triangle_blob())
    _json(f / "asset" / "a.gltf", _triangle_gltf(buffer_uri="b.bin"))

    # --- clean errors: each a ReadError naming the field ---------------------------------------
    for name, doc in [("tracks-channels-int", _tracks([0, 1], channels=5)),
                      ("tracks-fps-string", _tracks([0, 1], fps="fast")),
                      ("tracks-units-list", _tracks([0, 1], units=[])),
                      ("tracks-values-strings", _tracks([0, 1], values=[["a"], ["b"]])),
                      ("tracks-joint-orders-list", _tracks([0, 1], joint_orders=[1]))]:
        f = case(name, "clean-error", ["validate", "asset/x.json"], [2])
        _json(f / "asset" / "x.json", doc)
    f = case("tracks-keys-60000s-apart", "limit", ["validate", "asset/x.json"], [2], stderr=None, stdout="limit")
    _json(f / "asset" / "x.json", _tracks([0, 60_000, 120_000]))
    f = case("tracks-csv-60000s-motion", "limit",
             ["convert", "asset/fig.bvh", "--motion", "asset/m.csv", "-o", "out/x.glb"], [2], stderr="limit")
    _write(f / "asset" / "m.csv", "# order=ZYX fps=25\ntime,hip.rx\n0,0\n60000,10\n")
    _write(f / "asset" / "fig.bvh", _bvh("ROOT hip\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
                                         "End Site\n{\nOFFSET 0 1 0\n}\n}\n", 3))
    f = case("tracks-deep-json", "clean-error", ["validate", "asset/x.json"], [2])
    _write(f / "asset" / "x.json", "[" * 100_000 + "]" * 100_000)
    keypoints = {"version": 1.3, "people": [{"pose_keypoints_2d": [float("nan")] * 75}]}
    for name, calib in [("calibration-dist-string", _calibration(dist="abc")),
                        ("calibration-deep", None),
                        ("keypoints-all-nan", _calibration())]:
        f = case(name, "clean-error", ["track", "--front", "asset/front", "--side", "asset/side", "--calibration",
                                       "asset/calibration.json", "-o", "out/t.json"], [2])
        if calib is None:
            _write(f / "asset" / "calibration.json", '{"world": "toolkit", "views": ' + "[" * 100_000 + "]" * 100_000 + "}")
        else:
            _json(f / "asset" / "calibration.json", calib)
        for view in ("front", "side"):
            for k in range(3):
                _json(f / "asset" / view / f"f_{k:06d}_keypoints.json", keypoints)
    f = case("validate-good-and-bad", "clean-error", ["validate", "asset/good.gltf", "asset/bad.json"], [2],
             stdout=r"good.gltf: ok(.|\n)*bad.json: cannot be read")
    _json(f / "asset" / "good.gltf", _triangle_gltf())
    _json(f / "asset" / "bad.json", _tracks([0, 1], channels=5))
    f = case("convert-nan-points", "clean-error", ["convert", "asset/x.obj", "-o", "out/x.glb"], [2])
    _write(f / "asset" / "x.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    f = case("info-nan-points", "clean-error", ["info", "asset/x.obj"], [2])
    _write(f / "asset" / "x.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    f = case("usd-50000-missing-sublayers", "warning-flood", ["validate", "asset/root.usda"], [0, 1],
             stdout="USD_LAYER_MISSING")
    subs = ", ".join(f"@missing_{k:05d}.usda@" for k in range(50_000))
    _write(f / "asset" / "root.usda", "#usda 1.0\n(\n    subLayers = [" + subs + "]\n)\n" + _USDA_MESH.format(name="m", note="ok"))
    f = case("usd-50000-missing-sublayers-convert", "warning-flood", ["convert", "asset/root.usda", "-o", "out/x.glb"],
             [0])
    _write(f / "asset" / "root.usda", "#usda 1.0\n(\n    subLayers = [" + subs + "]\n)\n" + _USDA_MESH.format(name="m", note="ok"))
    f = case("usd-not-usd", "clean-error", ["info", "asset/x.usda"], [2])
    _write(f / "asset" / "x.usda", "#usda 1.0\ndef Mesh \"m\" { garbage ((( }\n")

    (root / "cases.json").write_text(json.dumps([asdict(c) for c in cases], indent=1))
    return cases


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: make_corpus.py OUT")
    built = build(sys.argv[1])
    print(f"wrote {len(built)} cases to {sys.argv[1]}")
