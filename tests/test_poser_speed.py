"""Issue 16, Poser conversion speed: the faster paths give the same values as the plain ones."""
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import FIXTURES
from obj_parse import parse_outcome
from toolkit.ops.arrays import median, percentile, sorted_unique

FIGURE = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"


def _bits(x: float) -> bytes:
    return np.float64(x).tobytes()


def test_percentile_and_median_known_values():
    assert percentile(np.array([1.0, 2.0, 3.0, 4.0]), 90) == pytest.approx(3.7, abs=1e-15)
    assert percentile(np.array([4.0, 1.0, 3.0, 2.0]), 10) == pytest.approx(1.3, abs=1e-15)
    assert percentile(np.array([5.0]), 5) == 5.0
    assert percentile(np.array([3.0, 1.0, 2.0]), 100) == 3.0
    assert percentile(np.array([3.0, 1.0, 2.0]), 0) == 1.0
    assert np.isnan(percentile(np.array([1.0, np.nan, 2.0]), 50))
    assert median(np.array([3.0, 1.0, 2.0])) == 2.0
    assert median(np.array([4.0, 1.0, 3.0, 2.0])) == 2.5
    assert np.isnan(median(np.array([1.0, np.nan])))
    assert median(np.array([[1.0, 9.0], [2.0, 8.0]])[:, 1]) == 8.5  # a strided column


def test_sorted_unique_known_values():
    got = sorted_unique(np.array([[5, 3], [3, -1]], dtype=np.int32))
    assert got.tolist() == [-1, 3, 5] and got.dtype == np.int32
    assert sorted_unique(np.array([], dtype=np.int64)).tolist() == []
    assert sorted_unique(np.array([True, False, True])).tolist() == [False, True]
    with pytest.raises(TypeError):
        sorted_unique(np.array([1.0, np.nan]))


_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(_floats, st.sampled_from([0.0, -0.0, 1.0, 1.0, 2.5])), min_size=1, max_size=40),
       st.one_of(st.sampled_from([0, 5, 10, 50, 90, 100]), st.floats(0, 100)))
def test_percentile_and_median_match_numpy_bit_for_bit(values, q):
    a = np.array(values, dtype=np.float64)
    with np.errstate(all="ignore"):
        assert _bits(percentile(a, q)) == _bits(np.percentile(a, q)) or (
            np.isnan(percentile(a, q)) and np.isnan(np.percentile(a, q)))
        assert _bits(median(a)) == _bits(np.median(a)) or (np.isnan(median(a)) and np.isnan(np.median(a)))


@given(st.lists(st.integers(-2**40, 2**40), max_size=60))
def test_sorted_unique_matches_numpy(values):
    a = np.array(values, dtype=np.int64)
    assert np.array_equal(sorted_unique(a), np.unique(a))


@pytest.mark.parametrize("ext", ["glb", "usdc"])
def test_poser_conversion_does_not_import_numpy_ma(tmp_path, ext):
    """numpy 2's plain np.unique / np.percentile / float np.median import numpy.ma (~10 ms) on first use."""
    code = ("import sys\nfrom toolkit.cli import main\n"
            f"main(['-q', 'convert', {str(FIGURE)!r}, '--motion', {str(FIXTURES / 'motions' / 'wave.csv')!r}, "
            f"'--fps', '25', '-o', {str(tmp_path / ('out.' + ext))!r}])\n"
            "print('numpy.ma' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[-1] == "False"


@given(st.lists(st.tuples(st.integers(0, 30), st.integers(0, 30), st.integers(0, 30), st.integers(0, 6)),
                min_size=1, max_size=40))
def test_vertices_by_group_are_each_groups_face_vertices_ascending(faces_and_groups):
    from toolkit.ops.rig import _vertices_by_group

    faces = np.array([f[:3] for f in faces_and_groups], dtype=np.int64)
    groups = np.array([f[3] for f in faces_and_groups], dtype=np.int64)
    span = int(groups.max()) + 1
    key = sorted_unique(faces.reshape(-1) * span + np.repeat(groups, 3))
    got = _vertices_by_group(key, span, 8)   # more groups than used: the last are empty
    assert len(got) == 8
    for g in range(8):
        assert got[g].tolist() == sorted({int(v) for v in faces[groups == g].reshape(-1)})


def test_cli_collects_again_after_loading_and_freezes_only_as_the_program():
    code = ("import gc, sys\nfrom toolkit.cli import main\n"
            "main(['skeleton', '--json'])\nlibrary = (gc.isenabled(), gc.get_freeze_count())\n"
            "sys.argv = ['toolkit', 'skeleton', '--json']\nmain()\n"
            "print(library, (gc.isenabled(), gc.get_freeze_count() > 0), file=sys.stderr)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stderr.split("\n")[-2] == "(True, 0) (True, True)"
    off = subprocess.run([sys.executable, "-c", "import gc, sys\nfrom toolkit.cli import main\ngc.disable()\n"
                          "sys.argv = ['toolkit', 'skeleton']\nmain()\nprint(gc.isenabled(), file=sys.stderr)"],
                         capture_output=True, text=True)
    assert off.stderr.split("\n")[-2] == "False"   # a collector the caller turned off stays off


def test_gltf_json_of_primitives_sharing_morph_targets_is_pygltflibs():
    """The writer converts the attributes and targets its primitives share once (a memo by object):
    the JSON stays that of pygltflib's own to_json."""
    import dataclasses
    import json

    from toolkit import io
    from toolkit.io import gltf
    from toolkit.model import BlendShape

    asset = io.read(FIGURE)
    mesh = asset.meshes[0]
    n = mesh.vertex_count
    shapes = (BlendShape(name="sparse", offsets=np.full((3, 3), 0.01), indices=np.array([0, 5, 9])),
              BlendShape(name="dense", offsets=np.linspace(0, 0.02, n * 3).reshape(n, 3), default_weight=0.5))
    asset = dataclasses.replace(asset, meshes=(dataclasses.replace(mesh, blend_shapes=shapes),))
    document, _ = gltf.to_document(asset)
    primitives = document.meshes[0].primitives
    assert len(primitives) > 2 and primitives[0].targets[1] is primitives[1].targets[1]
    expected = json.dumps(gltf._prune(json.loads(document.to_json())), separators=(",", ":")).encode()
    assert gltf._json_bytes(document) == expected


_VERTEX_LINES = ["v 1 2 3", "v -0.5 1e3 +.25", "v\t1\t2\t3", "v 1 2 3 1", "v 1 2", "v", "v nan 0 0", "v inf 1 -inf",
                 " v 1 2 3", "v 1_0 2 3", "v 1 2 3v", "v 0x1 2 3", "v 1,5 2 3", "v 1 2 3 # c", "vt 0.5 0.25",
                 "vt 0.5", "vt 0.5 0.5 0", "vt\t1\t0", "vt 1 2t", "vt", " vt 1 1", "vt nan 1", "vn 0 0 1",
                 "f 1/1 2/2 3/3", "f 1 2 3", "g part", "# v 9 9 9", "v 1 2 3\x0b", "v 1\xa02 3"]


@given(st.lists(st.sampled_from(_VERTEX_LINES), max_size=25))
def test_vertex_lines_read_in_bulk_equal_the_line_by_line_pass(lines):
    """parse_obj reads v/vt lines of exactly 3/2 numbers in bulk: the same data (or error) as line by line."""
    from toolkit.io import obj


    text = "\n".join(["v 0 1 0", "v 1 0 0", "v 0 0 1", "vt 1 1", "vt 0 1", "vt 0 0"] + lines) + "\n"
    exact = parse_outcome(lambda: obj._parse_lines(obj.Path("mem.obj"), text.splitlines(), bulk_faces=False))
    assert parse_outcome(lambda: obj.parse_obj("mem.obj", text=text)) == exact


def test_vertex_lines_in_bulk_known_values():
    from toolkit.io import obj

    text = "v 1 2 3\nv -0.5 1e3 +.25\nvt 0.5 0.25\nvt\t1\t0\nf 1/1 2/2 1/1\n"
    data = obj._parse_lines(obj.Path("mem.obj"), text.splitlines(), bulk_faces=True)
    assert data is not None   # read in bulk, not left to the line-by-line pass
    assert data.positions.tolist() == [[1.0, 2.0, 3.0], [-0.5, 1000.0, 0.25]]
    assert data.texcoords.tolist() == [[0.5, 0.25], [1.0, 0.0]]
    assert obj._parse_lines(obj.Path("mem.obj"), ["v 1 2 3 1"], bulk_faces=True) is None  # a 4th number: line by line
    assert obj._bulk_numbers(["v 1 2", "v 3 4 5 6"], 3) is None   # as many numbers in all, not per line


def test_synthesized_weights_average_the_copies_of_a_split_vertex_known_values():
    """Vertex 1 is in both parts; vertices 2 and 4 are copies of OBJ vertex 2 (a UV seam), one per part."""
    from toolkit.model import Mesh
    from toolkit.ops.rig import RigJoint, synthesize_weights

    mesh = Mesh(name="m", points=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 1, 0]], float),
                faces=np.array([[0, 1, 2], [3, 1, 4]]), face_groups=np.array([0, 1]), group_names=("A", "B"),
                source_vertex=np.array([0, 1, 2, 3, 2]))
    joints = [RigJoint(name="root", parent=-1, head=np.zeros(3), tail=np.array([0, 1.0, 0]), group="A"),
              RigJoint(name="kid", parent=0, head=np.array([0, 1.0, 0]), tail=np.array([0, 2.0, 0]), group="B",
                       zone=lambda p: np.full(len(p), 0.25), own_zone=lambda p: np.full(len(p), 0.5))]
    weights = synthesize_weights(mesh, joints)
    # Part A: the kid's zone reaches in with 0.25; part B: half its weight goes to the parent.
    assert weights.tolist() == [[0.75, 0.25], [0.625, 0.375], [0.625, 0.375], [0.5, 0.5], [0.625, 0.375]]
    single = synthesize_weights(Mesh(name="m", points=mesh.points, faces=mesh.faces, face_groups=mesh.face_groups,
                                     group_names=mesh.group_names), joints)   # no OBJ indices: no averaging
    assert single.tolist() == [[0.75, 0.25], [0.625, 0.375], [0.75, 0.25], [0.5, 0.5], [0.5, 0.5]]


_FACE_PIECES = [" ", "\t", "  ", "1", "23", "0", "7", "/", "//", "///", "9" * 18, "9" * 19, "x", "f", "é", "-", "\r"]


@settings(max_examples=500, deadline=None)
@given(st.lists(st.lists(st.sampled_from(_FACE_PIECES), max_size=14), min_size=1, max_size=6),
       st.sampled_from(["", "/", "//", "/ /"]))
def test_face_corner_check_is_the_regular_expression(lines, slashes):
    """The numpy check of the bulk face lines accepts exactly what their regular expression matches,
    and counts each line's corners."""
    import re

    from toolkit.io import obj

    text = "".join("f" + "".join(pieces) + "\n" for pieces in lines)
    matched = re.fullmatch(obj._face_pattern(slashes), text) is not None
    corners = obj._plain_face_corners(text, slashes)
    assert (corners is not None) == matched
    if matched:
        assert corners.tolist() == [len(line.split()) - 1 for line in text.splitlines()]


def test_face_corner_check_known_values():
    from toolkit.io import obj

    assert obj._plain_face_corners("f 1/2 3/4\t5/6 \nf 1/1 2/2 3/3 4/4\n", "/").tolist() == [3, 4]
    assert obj._plain_face_corners("f 1//2 3//4 5//6\n", "/ /").tolist() == [3]
    assert obj._plain_face_corners("f 1/2/3 4/5/6 7/8/9\n", "//").tolist() == [3]
    assert obj._plain_face_corners("f 1 2 3\n", "").tolist() == [3]
    for bad, form in [("f 1/2 3/4\n", "/"), ("f 1/2 3 5/6\n", "/"), ("f1/2 3/4 5/6\n", "/"), ("f 1/2 3/4 5//6\n", "/"),
                      ("f 1//2 3/4/5 6//7\n", "/ /"), (" f 1 2 3\n", ""), ("f 1 2 3\n\n", ""),
                      ("f 1 2 " + "9" * 19 + "\n", ""), ("f 1 2 3", "")]:
        assert obj._plain_face_corners(bad, form) is None, bad


@st.composite
def _face_texts(draw):
    """Face lines of one corner form, valid but for at most one flaw (a number too long or missing, a
    corner of another form, two corners only, no blank, a stray character at the end)."""
    slashes = draw(st.sampled_from(["", "/", "//", "/ /"]))
    parts = {"": 1, "/": 2, "//": 3, "/ /": 2}[slashes]
    join = "//" if slashes == "/ /" else "/"
    numbers = st.sampled_from(["1", "42", "0", "9" * 18])
    lines = []
    for _ in range(draw(st.integers(1, 4))):
        corners = [join.join(draw(numbers) for _ in range(parts)) for _ in range(draw(st.integers(3, 5)))]
        gaps = [draw(st.sampled_from([" ", "\t", "  ", " \t"])) for _ in corners]
        lines.append(["f", *[g + c for g, c in zip(gaps, corners)], draw(st.sampled_from(["", " ", "\t"]))])
    flaw = draw(st.sampled_from([None, None, "long", "empty", "form", "two", "glued", "stray"]))
    line = draw(st.sampled_from(lines))
    if flaw == "long":
        line[1] = line[1].replace(line[1].strip().split("/")[0], "9" * 19, 1)
    elif flaw == "empty":
        line[2] = line[2].rstrip("0123456789") if parts > 1 else line[2]
    elif flaw == "form":
        line[2] = line[2] + ("/7" if slashes != "/ /" else "/7/8")
    elif flaw == "two":
        del line[3:-1]
    elif flaw == "glued":
        line[1] = line[1].lstrip(" \t")
    elif flaw == "stray":
        line[-1] += "x"
    return "".join("".join(parts_) + "\n" for parts_ in lines), slashes


@settings(max_examples=500, deadline=None)
@given(_face_texts())
def test_face_corner_check_is_the_regular_expression_near_valid_lines(case):
    import re

    from toolkit.io import obj

    text, slashes = case
    matched = re.fullmatch(obj._face_pattern(slashes), text) is not None
    corners = obj._plain_face_corners(text, slashes)
    assert (corners is not None) == matched
    if matched:
        assert corners.tolist() == [len(line.split()) - 1 for line in text.splitlines()]


def test_vertex_normals_known_values_and_add_at_order():
    from toolkit.ops.geometry import face_normals, unit_normals, vertex_normals

    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 5, 5]], float)
    normals = vertex_normals(square, np.array([[0, 1, 2], [0, 2, 3]]))
    assert normals.tolist() == [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 1, 0]]  # unused: +Y
    # Sums in np.add.at's order (corner 0 of every face, then 1, then 2), bit for bit: magnitudes far apart.
    rng = np.random.default_rng(7)
    points = rng.normal(size=(30, 3)) * 10.0 ** rng.integers(-8, 8, size=(30, 1))
    faces = rng.integers(0, 30, size=(400, 3))
    fn = face_normals(points, faces)
    summed = np.zeros_like(points)
    for corner in range(3):
        np.add.at(summed, faces[:, corner], fn)
    assert vertex_normals(points, faces).tobytes() == unit_normals(summed, min_length=1e-20).tobytes()
    # Negative indices (add.at counts them from the end) and out-of-range ones (add.at refuses) as before.
    assert vertex_normals(square, np.array([[-5, -4, -3]])).tolist()[0] == [0, 0, 1]
    with pytest.raises(IndexError):
        vertex_normals(square, np.array([[0, 1, 9]]))
