"""toolkit batch: the same 20 assets through a process pool and a Dask LocalCluster."""
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from conftest import FIXTURES
from toolkit import io
from toolkit.batch import Job, jobs_from_folder, jobs_from_manifest, run_batch
from toolkit.cli import main
from toolkit.creation import humanoid
from toolkit.model import Asset

MOTION = FIXTURES / "motions" / "wave.csv"


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """20 small figures (10 glb, 10 usda) of different sizes, plus a manifest that puts motions on some."""
    folder = tmp_path_factory.mktemp("library")
    for k in range(20):
        body = humanoid(rings=4 + k % 5, sides=5 + k % 3, small_rings=3, small_sides=3)
        asset = Asset(skeleton=body.skeleton, meshes=body.meshes, skins=body.skins, metadata={"name": f"fig{k}"})
        io.write(asset, folder / f"fig{k:02d}.{'glb' if k % 2 else 'usda'}")
    rows = ["input,motion,formats"] + [f"fig{k:02d}.{'glb' if k % 2 else 'usda'},{MOTION if k % 3 == 0 else ''},glb;usdc"
                                       for k in range(20)]
    (folder / "manifest.csv").write_text("\n".join(rows) + "\n")
    return folder


def _contents(out: Path) -> dict[str, object]:
    """Output files by name: glb bytes (deterministic), USD by content (points and joint data)."""
    result = {}
    for path in sorted(out.iterdir()):
        if path.suffix == ".glb":
            result[path.name] = path.read_bytes()
        elif path.suffix == ".usdc":
            asset = io.read(path)
            result[path.name] = (asset.skeleton.names, np.round(asset.meshes[0].points, 6).tobytes(),
                                 asset.animations[0].frame_count if asset.animations else 0)
    return result


def test_pool_and_local_cluster_give_the_same_outputs_and_reports(library, tmp_path):
    jobs = jobs_from_manifest(library / "manifest.csv")
    assert len(jobs) == 20 and jobs[0].motion and not jobs[1].motion
    pool = run_batch(jobs, tmp_path / "pool", workers=2)
    dask = run_batch(jobs, tmp_path / "dask", workers=2, scheduler="local")
    assert [r.status for r in pool] == [r.status for r in dask] == ["done"] * 20
    assert _contents(tmp_path / "pool") == _contents(tmp_path / "dask")
    assert len(list((tmp_path / "pool").glob("*.glb"))) == 20
    # Run again: everything is up to date.
    again = run_batch(jobs, tmp_path / "pool", workers=2)
    assert [r.status for r in again] == ["skipped"] * 20
    # A changed input is redone, alone.
    changed = library / "fig03.glb"
    asset = io.read(changed)
    io.write(Asset(skeleton=asset.skeleton, meshes=asset.meshes, skins=asset.skins, metadata={"name": "other"}),
             changed)
    third = run_batch(jobs, tmp_path / "pool", workers=2)
    assert [r.input.endswith("fig03.glb") for r in third if r.status == "done"] == [True]


def test_a_broken_asset_fails_alone(library, tmp_path, capsys):
    folder = tmp_path / "lib"
    folder.mkdir()
    for name in ("fig01.glb", "fig02.usda", "fig05.glb"):
        (folder / name).write_bytes((library / name).read_bytes())
    (folder / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00not really")
    report = tmp_path / "report.xml"
    code = main(["batch", str(folder), "--to", "glb", "--out", str(tmp_path / "out"), "--validate",
                 "--workers", "2", "--report", "junit", "-o", str(report)])
    assert code == 1
    tree = ET.parse(report)
    assert tree.getroot().get("failures") == "1" and tree.getroot().get("tests") == "4"
    failed = [c.get("name") for c in tree.iter("testcase") if c.find("failure") is not None]
    assert len(failed) == 1 and failed[0].endswith("broken.glb")
    assert len(list((tmp_path / "out").glob("*.glb"))) == 3
    capsys.readouterr()
    assert main(["batch", str(folder), "--to", "glb", "--out", str(tmp_path / "out"), "--validate",
                 "--report", "json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"] == {**doc["summary"], "skipped": 3, "failed": 1}


def test_manifest_errors(tmp_path):
    bad = tmp_path / "m.json"
    bad.write_text('{"jobs": [{"motion": "x.csv"}]}')
    from toolkit.errors import ReadError

    with pytest.raises(ReadError, match="job 1: every job needs an 'input'"):
        jobs_from_manifest(bad)
    with pytest.raises(Exception, match="unknown output format"):
        jobs_from_folder(tmp_path, formats="fbx")
    dupes = [Job(input="a/x.glb", formats=("glb",)), Job(input="b/x.glb", formats=("glb",))]
    with pytest.raises(Exception, match="same outputs: x"):
        run_batch(dupes, tmp_path / "o")
