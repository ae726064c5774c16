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
