import json
import subprocess
import sys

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
