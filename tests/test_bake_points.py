import numpy as np
import pytest

from conftest import FIXTURES
from toolkit import io
from toolkit.cli import main
from toolkit.errors import ValidationError
from toolkit.io.usd import bake_points as usd_bake
from toolkit.ops.lbs import bake_points, skin_asset
from usd_reference import validation_errors


def test_usd_point_cache_matches_bakeskinning_and_has_no_skeleton(tmp_path, capsys):
    glb = FIXTURES / "humanoid-wave.glb"
    cache = tmp_path / "cache.usda"
    assert main(["bake-points", str(glb), "-o", str(cache), "--frames", "0:201:25"]) == 0
    assert "9 frames" in capsys.readouterr().out
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(cache))
    assert not [p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton) or p.HasAPI(UsdSkel.BindingAPI)]
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(stage.GetDefaultPrim().GetPath().AppendChild("body")))
    codes = mesh.GetPointsAttr().GetTimeSamples()
    assert codes == [float(c) for c in range(0, 201, 25)]
    asset = io.read(glb)
    io.write(asset, tmp_path / "skinned.usdc")
    reference = usd_bake(tmp_path / "skinned.usdc", codes)["body"]
    cached = np.array([mesh.GetPointsAttr().Get(c) for c in codes])
    assert np.max(np.abs(cached - reference)) < 1e-5
    assert validation_errors(cache) == []


def test_npz_point_cache_and_api(tmp_path):
    glb = FIXTURES / "humanoid-wave.glb"
    out = tmp_path / "cache.npz"
    assert main(["bake-points", str(glb), "-o", str(out)]) == 0
    data = np.load(out)
    assert data["body"].shape == (201, 12418, 3) and data["body"].dtype == np.float32
    asset = io.read(glb)
    times, points = bake_points(asset, frames=slice(10, 20, 5))
    assert np.allclose(times, [0.4, 0.6])
    assert np.allclose(points[0], skin_asset(asset)[0][[10, 15]], atol=1e-5)
    with pytest.raises(ValidationError, match="selects none"):
        bake_points(asset, frames=slice(500, 600))
    assert main(["bake-points", str(glb), "-o", str(tmp_path / "x.glb")]) == 2
