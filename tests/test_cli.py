import json
import subprocess
import sys

import pytest

from toolkit import __version__
from toolkit.cli import main


def test_skeleton_json(capsys):
    assert main(["skeleton", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    joints = doc["joints"]
    assert len(joints) == 56 and sum(j["movable"] for j in joints) == 51
    order = [j["name"] for j in joints]
    assert all(j["parent"] is None or order.index(j["parent"]) < i for i, j in enumerate(joints))
    hip = joints[order.index("hip")]
    assert hip["rest_translation"] == [0.0, 0.98, 0.0] and "Hips" in hip["aliases"]["mixamo"]


def test_skeleton_tree(capsys):
    assert main(["skeleton"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("BODY") and "56 joints, 51 movable" in out
    assert "\n          head" in out  # indented by depth


def test_usage_errors_exit_2(capsys):
    assert main(["no-such-command"]) == 2
    assert "invalid choice" in capsys.readouterr().err
    assert main([]) == 2
    assert main(["skeleton", "--bogus"]) == 2


def test_version(capsys):
    assert main(["--version"]) == 0
    assert __version__ in capsys.readouterr().out


def test_python_m_entry_point():
    result = subprocess.run([sys.executable, "-m", "toolkit", "skeleton", "--json"], capture_output=True,
                            text=True, check=False)
    assert result.returncode == 0 and json.loads(result.stdout)["joint_count"] == 56


def test_console_flushes_output_and_keeps_exit_codes(tmp_path, capsys):
    """The command ends with os._exit after main: piped (block-buffered) output must still all arrive."""
    assert main(["skeleton"]) == 0
    expected = capsys.readouterr().out
    done = subprocess.run([sys.executable, "-m", "toolkit", "skeleton"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout == expected and done.stderr == ""
    missing = subprocess.run([sys.executable, "-m", "toolkit", "convert", str(tmp_path / "none.glb"), "-o",
                              str(tmp_path / "out.usda")], capture_output=True, text=True)
    assert missing.returncode == 2 and "no such file" in missing.stderr and not (tmp_path / "out.usda").exists()


_ALLOCATE = """
import resource, sys
import numpy as np
from toolkit.cli import tune_malloc
tuned = tune_malloc() if sys.argv[1] == "tune" else None
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
np.ones(5 * 2**20)
before = faults()
for _ in range(8):   # 40 MiB blocks: by glibc's default each is a fresh mapping, faulted in again
    block = np.ones(5 * 2**20)
    del block
print(tuned, faults() - before)
"""


def test_tune_malloc_keeps_freed_blocks_for_reuse():
    import os

    if not os.confstr("CS_GNU_LIBC_VERSION"):
        pytest.skip("glibc only (mallopt)")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MALLOC_", "GLIBC_TUNABLES"))}
    env["NUMPY_MADVISE_HUGEPAGE"] = "0"   # 4 KiB pages, so the faults count the pages touched

    def run(mode: str, **extra: str) -> tuple[str, int]:
        out = subprocess.run([sys.executable, "-c", _ALLOCATE, mode], capture_output=True, text=True, check=True,
                             env={**env, **extra}).stdout.split()
        return out[0], int(out[1])

    tuned, tuned_faults = run("tune")
    plain, plain_faults = run("plain")
    assert tuned == "True" and plain == "None"
    assert plain_faults > 8 * 5000 and tuned_faults < 1000, (plain_faults, tuned_faults)
    assert run("tune", MALLOC_TRIM_THRESHOLD_="131072")[0] == "False"   # the user's own setting wins


def test_malloc_tuned_commands_are_commands():
    from toolkit.cli import COMMANDS, MALLOC_TUNED_COMMANDS

    assert MALLOC_TUNED_COMMANDS <= set(COMMANDS) and "track" not in MALLOC_TUNED_COMMANDS


def test_convert_writes_and_summarizes(tmp_path, capsys):
    from conftest import FIXTURES

    out = tmp_path / "fig.usdc"
    assert main(["convert", str(FIXTURES / "humanoid-wave.glb"), "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert out.is_file() and summary["joints"] == 56 and summary["animations"][0]["frames"] == 201
    assert summary["canonical"]["mapped"] == 56


def test_convert_errors_exit_2_and_write_nothing(tmp_path, capsys):
    from conftest import FIXTURES

    assert main(["convert", str(tmp_path / "missing.glb"), "-o", str(tmp_path / "x.glb")]) == 2
    assert "missing.glb: no such file" in capsys.readouterr().err
    assert main(["convert", str(FIXTURES / "humanoid-wave.glb"), "-o", str(tmp_path / "x.fbx")]) == 2
    assert "unknown format '.fbx'" in capsys.readouterr().err
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00\xff\xff\x00\x00")
    assert main(["convert", str(bad), "-o", str(tmp_path / "y.usda")]) == 2
    assert not (tmp_path / "x.glb").exists() and not (tmp_path / "y.usda").exists()
    assert list(tmp_path.iterdir()) == [bad]  # no temporary files left behind


def test_convert_strict_rejects_unnormalized_weights(shared_assets, tmp_path, capsys):
    out = tmp_path / "rf.glb"
    assert main(["convert", str(shared_assets / "gltf" / "RiggedFigure.glb"), "-o", str(out), "--strict"]) == 2
    assert "do not sum to 1" in capsys.readouterr().err and not out.exists()
    assert main(["convert", str(shared_assets / "gltf" / "RiggedFigure.glb"), "-o", str(out)]) == 0


def test_info_json(capsys):
    from conftest import FIXTURES

    assert main(["info", str(FIXTURES / "humanoid-wave.glb"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["meshes"][0]["groups"] == 55 and info["meshes"][0]["influences"]["max"] <= 4
    assert main(["info", str(FIXTURES / "humanoid-wave.glb")]) == 0
    assert "canonical mapping" in capsys.readouterr().out
