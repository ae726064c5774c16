"""Root confinement and the same-file check, at the library level (the CLI cases are in tests/hostile/)."""
from pathlib import Path

import pytest

from toolkit import io, safety
from toolkit.errors import WriteError
from toolkit.safety import OutsideRootError

MESH = '#usda 1.0\ndef Mesh "{name}"\n{{\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n' \
       '    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n}}\n'


def _stage(tmp_path: Path) -> Path:
    (tmp_path / "asset").mkdir()
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x.usda").write_text(MESH.format(name="outsider"))
    root = tmp_path / "asset" / "root.usda"
    root.write_text('#usda 1.0\n(\n    subLayers = [@../other/x.usda@]\n)\n' + MESH.format(name="mine")[10:])
    return root


def test_usd_layer_outside_is_refused_skipped_or_allowed(tmp_path):
    pytest.importorskip("pxr")
    from pxr import Sdf

    root = _stage(tmp_path)
    with pytest.raises(OutsideRootError, match=r"composition arc @\.\./other/x\.usda@.*outside"):
        io.read(root)
    with safety.session(skip_outside=True) as s:
        asset = io.read(root)
    assert [m.name for m in asset.meshes] == ["mine"] and len(s.outside) == 1
    assert not Sdf.Layer.GetMutedLayers()  # muting is global: it is undone after reading
    with safety.session([tmp_path / "other"]) as s:
        asset = io.read(root)
    assert sorted(m.name for m in asset.meshes) == ["mine", "outsider"]
    assert (tmp_path / "other" / "x.usda").resolve() in s.read


def test_outputs_may_not_overwrite_what_the_input_read(tmp_path):
    fixture = Path(__file__).parent.parent / "fixtures" / "humanoid-wave.glb"
    io.write(io.read(fixture), tmp_path / "b.gltf")  # b.gltf + b.bin
    (tmp_path / "b.gltf").rename(tmp_path / "x.gltf")  # x.gltf whose buffer is b.bin
    before = (tmp_path / "b.bin").read_bytes()
    with safety.session():
        asset = io.read(tmp_path / "x.gltf")
        with pytest.raises(WriteError, match=r"overwrite .*b\.bin"):
            io.write(asset, tmp_path / "b.gltf")  # its sidecar would be b.bin
        with pytest.raises(WriteError, match=r"overwrite .*x\.gltf"):
            io.write(asset, tmp_path / "sub" / ".." / "x.gltf")
        io.write(asset, tmp_path / "c.gltf")  # other names: fine
    assert (tmp_path / "b.bin").read_bytes() == before and not (tmp_path / "b.gltf").exists()
    # Outside a session (plain library use) nothing is recorded, so rewriting a file is allowed.
    io.write(io.read(tmp_path / "c.gltf"), tmp_path / "c.gltf")
