import numpy as np
import pytest

from toolkit.errors import ReadError
from toolkit.io.poser import read_pose
from toolkit.io.tracks import read_tracks
from toolkit.ops.bake import bake_tracks
from toolkit.canonical import canonical_skeleton
from toolkit.transforms import euler_to_matrix, quat_to_matrix

PZ2 = """{\r
version\r
\t{\r
\tnumber 4.01\r
\t}\r
actor hip:1\r
\t{\r
\tchannels\r
\t\t{\r
\t\trotateY yrot\r
\t\t\t{\r
\t\t\tkeys\r
\t\t\t\t{\r
\t\t\t\tstatic 0\r
\t\t\t\tk 0 10\r
\t\t\t\tk 30 20\r
\t\t\t\t}\r
\t\t\t}\r
\t\trotateZ zrot { keys { k 0 5 } }\r
\t\trotateX xrot { keys {\r
\t\t\tk 0 -3\r
\t\t\tk 15 3\r
\t\t\t} }\r
\t\ttranslateY ytran { keys {\r
\t\t\tk 0 0\r
\t\t\tk 30 0.1\r
\t\t\t} }\r
\t\t}\r
\t}\r
actor lEye:1 { channels { rotateX xrot { keys { k 0 4 } } } }\r
actor lForeArm:1 { channels { rotateX twist { keys { k 0 1 } } rotateZ zrot { keys { k 0 -45 } } rotateY yrot { keys { k 0 30 } } } }\r
}\r
"""


def test_pose_file_keys_orders_and_units(tmp_path):
    path = tmp_path / "pose.pz2"
    path.write_text(PZ2)
    tracks = read_tracks(path)
    assert tracks.times.tolist() == [0.0, 0.5, 1.0]  # union of frames 0, 15, 30 at Poser's 30 fps
    assert tracks.order_of("hip") == "XZY" and tracks.order_of("lForeArm") == "YZX"  # channel order reversed
    assert np.allclose(tracks.channel("hip", "ry"), [10, 15, 20])
    assert np.allclose(tracks.channel("hip", "rx"), [-3, 3, 3])
    assert np.allclose(tracks.channel("hip", "ty"), np.array([0, 0.05, 0.1]) * 2.62128)
    assert "lEye.rotateX" in tracks.metadata["skipped"]  # eyes are fixed joints
    clip = bake_tracks(canonical_skeleton(), tracks, fps=30)
    j = canonical_skeleton().index("lForeArm")
    expected = euler_to_matrix(np.radians([1, 30, -45]), "YZX")  # twist (X) first, then Z, then Y
    assert np.allclose(quat_to_matrix(clip.rotations[0, j]), expected)


def test_empty_pose_is_an_error(tmp_path):
    with pytest.raises(ReadError, match="no rotate/translate channels"):
        read_pose(tmp_path / "x.pz2", text="{ version { number 4 } }")
