"""The one conversion pipeline (toolkit.convert) and the packaging's error paths."""
import subprocess
import sys
from dataclasses import replace

import pytest

import toolkit
from conftest import REPO
from toolkit.batch import Job, run_batch
from toolkit.creation import humanoid, wave_motion
from toolkit.errors import MissingDependencyError, UsageError
from toolkit.pipeline import clip_first

WAVE = REPO / "fixtures" / "humanoid-wave.glb"
FIGURE = REPO / "fixtures" / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"


def test_convert_writes_every_output_and_validates_them(tmp_path):
    outputs = [tmp_path / "wave.usda", tmp_path / "wave.glb"]
    report = toolkit.convert(WAVE, outputs, validate=True)
    assert report.outputs == outputs and report.validation_errors == 0
    assert report.sizes == [p.stat().st_size for p in outputs]
    back = toolkit.read(outputs[0])
    assert back.skeleton.joint_count == 56 and back.animations[0].frame_count == report.asset.animations[0].frame_count


def test_convert_with_a_motion_reports_the_drift(tmp_path):
    report = toolkit.convert(FIGURE, tmp_path / "wave.glb", motion=REPO / "fixtures" / "motions" / "wave.csv", fps=25)
    assert report.drift["compensation"] == "foot-lock"
    assert report.drift["after"]["foot_skate_m"] <= report.drift["before"]["foot_skate_m"]
    assert [c.name for c in toolkit.read(report.output).animations] == ["wave"]


def test_clip_first_binds_the_chosen_clip_and_keeps_the_others(tmp_path):
    two = replace(humanoid(), animations=(wave_motion(seconds=0.5), replace(wave_motion(seconds=1.0), name="long")))
    assert [c.name for c in clip_first(two, "long").animations] == ["long", "wave"]
    assert [c.name for c in clip_first(two, "0").animations] == ["wave", "long"]
    with pytest.raises(UsageError, match="--clip 'run'"):
        clip_first(two, "run")
    toolkit.write(two, tmp_path / "two.glb")
    report = toolkit.convert(tmp_path / "two.glb", tmp_path / "two.usda", clip="long")
    assert report.asset.animations[0].name == "long" and len(report.asset.animations) == 2


def test_convert_rejects_bad_calls(tmp_path):
    with pytest.raises(UsageError, match="same file"):
        toolkit.convert(WAVE, WAVE)
    with pytest.raises(UsageError, match="--compensation needs --motion"):
        toolkit.convert(WAVE, tmp_path / "x.glb", compensation="paper")
    with pytest.raises(UsageError, match="no output"):
        toolkit.convert(WAVE, [])
    assert not (tmp_path / "x.glb").exists()


def test_dask_scheduler_without_dask_names_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if not installed
    with pytest.raises(MissingDependencyError, match=r"toolkit\[dask\]"):
        run_batch([Job(input=str(WAVE), formats=("glb",))], tmp_path, scheduler="local")


def test_a_missing_data_file_is_one_internal_error_line(tmp_path):
    """A broken installation (no schemas): exit 2, one line that says 'internal', no traceback."""
    env = {"TOOLKIT_SCHEMAS": str(tmp_path / "nowhere"), "PATH": "/usr/bin:/bin"}
    for command in (["skeleton"], ["convert", str(WAVE), "-o", str(tmp_path / "x.usda")]):
        run = subprocess.run([sys.executable, "-m", "toolkit", *command], capture_output=True, text=True, env=env,
                             cwd=tmp_path)
        assert run.returncode == 2, run.stderr
        assert "Traceback" not in run.stderr and "internal" in run.stderr
        assert len(run.stderr.strip().splitlines()) == 1, run.stderr
        assert "canonical-skeleton.json" in run.stderr and "TOOLKIT_SCHEMAS" in run.stderr


def test_import_toolkit_is_light():
    run = subprocess.run([sys.executable, "-c", "import sys, toolkit; print(sorted(m for m in sys.modules "
                          "if m.startswith(('toolkit', 'numpy'))))"], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "['toolkit']"
