"""Bounded fuzzing of every reader: mutated valid files may only ever raise ToolkitError."""
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import FIXTURES
from toolkit import io
from toolkit.errors import ToolkitError
from toolkit.io.tracks import read_tracks

@st.composite
def mutations(draw, data: bytes):
    """Truncations, byte flips, insertions, deletions and duplicated ranges of ``data``."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "duplicate", "digit"]))
        if not out:
            break
        at = draw(st.integers(0, len(out) - 1))
        if kind == "truncate":
            out = out[:at]
        elif kind == "flip":
            out[at] = draw(st.integers(0, 255))
        elif kind == "insert":
            out[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif kind == "delete":
            del out[at:at + draw(st.integers(1, 64))]
        elif kind == "duplicate":
            out[at:at] = out[at:at + draw(st.integers(1, 256))]
        else:  # a number made absurd
            out[at:at] = draw(st.sampled_from([b"1e308", b"-1", b"nan", b"99999999", b"0", b"{", b"}"]))
    return bytes(out)


def _fuzz(tmp_path: Path, name: str, reader, data: bytes) -> None:
    path = tmp_path / name
    path.write_bytes(data)
    try:
        reader(path)
    except ToolkitError:
        pass


FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                       HealthCheck.too_slow])


def _seed(path: Path) -> bytes:
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return path.read_bytes()


SEEDS = {
    "cr2": lambda: _seed(FIXTURES / "fuzz" / "cubes.cr2"),
    "obj": lambda: _seed(FIXTURES / "fuzz" / "cubes.obj"),
    "bvh": lambda: _seed(FIXTURES / "fuzz" / "tiny.bvh"),
    "csv": lambda: b"\n".join(_seed(FIXTURES / "motions" / "walk-in-place.csv").splitlines()[:20]) + b"\n",
    "json": lambda: _seed(FIXTURES / "fuzz" / "tiny-tracks.json"),
    "glb": lambda: _seed(FIXTURES / "fuzz" / "tiny.glb"),
    "gltf": lambda: _seed(FIXTURES / "fuzz" / "tiny.gltf"),
    "usda": lambda: _seed(FIXTURES / "fuzz" / "tiny.usda"),
    "fbx": lambda: _seed(FIXTURES / "fbx" / "tiny-rig.fbx"),
    "calibration": lambda: _seed(FIXTURES / "fuzz" / "calibration.json"),
    "keypoints": lambda: _seed(FIXTURES / "fuzz" / "frame_000000_keypoints.json"),
}


def _reader(ext: str):
    if ext == "calibration":
        from toolkit.capture.calibration import read_calibration

        return read_calibration
    if ext == "keypoints":
        from toolkit.capture.keypoints import read_openpose

        return lambda p: read_openpose(p.parent)
    if ext in ("csv", "json"):
        return read_tracks
    if ext == "cr2":
        return lambda p: io.read(p, geometry=FIXTURES / "fuzz" / "cubes.obj", scale=1.0)
    return io.read


@pytest.mark.parametrize("ext", sorted(SEEDS))
def test_fuzz_reader(ext, tmp_path):
    seed = SEEDS[ext]()
    reader = _reader(ext)
    name = "a_keypoints.json" if ext == "keypoints" else f"seed.{ext}"
    folder = tmp_path / "seed"
    folder.mkdir()
    reader_path = folder / name
    reader_path.write_bytes(seed)
    reader(reader_path)  # the seed itself is valid
    mutated = tmp_path / "mutated"
    mutated.mkdir()

    @FUZZ
    @given(data=mutations(seed))
    def run(data):
        _fuzz(mutated, name, reader, data)

    run()


@pytest.mark.parametrize("ext", ["json", "gltf"])
def test_deeply_nested_json_is_a_read_error(tmp_path, ext):
    path = tmp_path / f"deep.{ext}"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ToolkitError):
        (read_tracks if ext == "json" else io.read)(path)


def test_cli_never_prints_a_traceback_for_malformed_input(tmp_path, capsys):
    from toolkit.cli import main

    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00" + b"\xff" * 40)
    assert main(["convert", str(bad), "-o", str(tmp_path / "out.usda")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1 and not (tmp_path / "out.usda").exists()


# --- the hostile corpus's classes as strategies (tests/hostile/ holds one fixed case of each) ---------

def _gltf_with(view: dict, accessor: dict) -> bytes:
    import base64
    import json
    import struct

    blob = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<3H", 0, 1, 2) + b"\0\0"
    doc = {"asset": {"version": "2.0"}, "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                        + base64.b64encode(blob).decode()}],
           "bufferViews": [dict({"buffer": 0, "byteOffset": 0, "byteLength": 36}, **view),
                           {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
           "accessors": [dict({"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}, **accessor),
                         {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]}
    return json.dumps(doc).encode()


_INTS = st.one_of(st.integers(-2 ** 40, 2 ** 40), st.sampled_from([-1, 0, 1, 2, 3, 4, 12, 252, 256, 2 ** 31]))


@FUZZ
@given(stride=st.one_of(st.none(), _INTS), view_offset=_INTS, length=_INTS, acc_offset=_INTS, count=_INTS)
def test_gltf_strides_offsets_and_counts_never_read_outside_the_view(tmp_path, stride, view_offset, length,
                                                                      acc_offset, count):
    """Any bufferView stride/offset/length and accessor offset/count: an error, or points from the view only."""
    import numpy as np

    view = {"byteOffset": view_offset, "byteLength": length}
    if stride is not None:
        view["byteStride"] = stride
    path = tmp_path / "x.gltf"
    path.write_bytes(_gltf_with(view, {"byteOffset": acc_offset, "count": count}))
    try:
        asset = io.read(path)
    except ToolkitError:
        return
    points = asset.meshes[0].points
    # The only bytes there are three float32 points 0..1 and the indices: nothing else can appear.
    assert np.all(np.isfinite(points)) and points.shape[0] <= 3


_SEGMENTS = st.lists(st.sampled_from(["..", ".", "a", "b", "Runtime", "", "/", "secret"]), min_size=1, max_size=8)


@FUZZ
@given(segments=_SEGMENTS)
def test_confined_paths_stay_inside_the_root(tmp_path, segments):
    """However a reference is spelled, confine() returns a path inside the root or refuses it."""
    from toolkit.safety import OutsideRootError, confine

    root = tmp_path / "root"
    root.mkdir(exist_ok=True)
    target = root.joinpath(*segments) if segments[0] != "/" else Path("/").joinpath(*segments[1:])
    try:
        resolved = confine(target, root=root, source=root / "x", where="test")
    except OutsideRootError:
        assert not str(target.resolve()).startswith(str(root.resolve()) + "/") and target.resolve() != root.resolve()
        return
    assert resolved == root.resolve() or root.resolve() in resolved.parents


_JSON_VALUES = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=5)),
                            lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                    st.dictionaries(st.text(max_size=4), inner, max_size=3)),
                            max_leaves=8)


@FUZZ
@given(field=st.sampled_from(["fps", "order", "units", "joints", "joint_orders", "times", "channels", "values"]),
       value=_JSON_VALUES)
def test_track_fields_of_any_json_type_are_read_errors(tmp_path, field, value):
    import json

    doc = json.loads(SEEDS["json"]())
    doc[field] = value
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    try:
        read_tracks(path)
    except ToolkitError:
        pass


@FUZZ
@given(count=st.one_of(st.integers(-10, 20), st.sampled_from(["-2", "1e9", "3.5", "x", "99999999999"])))
def test_bvh_channel_counts(tmp_path, count):
    path = tmp_path / "x.bvh"
    path.write_text(f"HIERARCHY\nROOT hip\n{{\nOFFSET 0 0 0\nCHANNELS {count} Xrotation Yrotation Zrotation\n}}\n"
                    "MOTION\nFrames: 1\nFrame Time: 0.04\n0 0 0\n")
    try:
        io.read(path)
    except ToolkitError:
        pass
