import numpy as np
import pytest
from hypothesis import given, strategies as st

from obj_parse import parse_outcome
from toolkit import io
from toolkit.errors import ReadError
from toolkit.io.obj import parse_obj, to_mesh, write_obj

CUBE = """mtllib cube.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
g front
usemtl red
f 5/1 6/2 7/3 8/4
g back
usemtl textured
f 1/1 4/4 3/3 2/2
f 1/1 2/2 6/2 5/1
"""
MTL = "newmtl red\nKd 1 0 0\nnewmtl textured\nKd 1 1 1\nmap_Kd tex.png\n"


def test_groups_materials_uv_splits_and_mtl(tmp_path):
    import cv2

    (tmp_path / "cube.obj").write_text(CUBE)
    (tmp_path / "cube.mtl").write_text(MTL)
    assert cv2.imwrite(str(tmp_path / "tex.png"), np.zeros((4, 4, 3), np.uint8))
    mesh = to_mesh(parse_obj(tmp_path / "cube.obj"), scale=2.0)
    assert mesh.group_names == ("front", "back") and mesh.face_count == 6
    assert [m.name for m in mesh.materials] == ["red", "textured"]
    assert mesh.materials[0].base_color[:3] == (1.0, 0.0, 0.0)
    assert mesh.materials[1].base_color_texture.endswith("tex.png")
    # Vertex 1 (index 0) is used with two texcoords: it is split, and source_vertex says where it came from.
    assert np.allclose(mesh.points, parse_obj(tmp_path / "cube.obj").positions[mesh.source_vertex] * 2.0)
    assert mesh.vertex_count > 8 - 1
    asset = io.read(tmp_path / "cube.obj")  # not a body: a static mesh
    assert asset.skeleton is None and any("static mesh" in line for line in asset.metadata["report"])
    io.write(asset, tmp_path / "cube.glb")
    from gltf_validator import assert_valid
    assert_valid(tmp_path / "cube.glb")


@pytest.mark.parametrize("text, message", [
    ("v 0 0\n", r"line 1: a vertex needs 3 coordinates"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", r"line 4: malformed face corner"),
    ("v 0 0 0\nf 1 2 3\n", r"refers to vertex 2, but there are only 1"),
])
def test_bad_obj(tmp_path, text, message):
    path = tmp_path / "bad.obj"
    path.write_text(text)
    with pytest.raises(ReadError, match=message):
        parse_obj(path)


def test_write_obj_round_trip(figure, tmp_path):
    mesh = figure.meshes[0]
    path = tmp_path / "body.obj"
    path.write_bytes(write_obj(mesh, path))
    back = to_mesh(parse_obj(path))
    assert back.vertex_count == mesh.vertex_count and back.group_names == mesh.group_names
    assert np.allclose(back.points, mesh.points[back.source_vertex], atol=1e-6)


@given(st.lists(st.tuples(st.integers(3, 5), st.sampled_from(["v", "v/t", "v/t/n", "v//n"]), st.booleans()),
                min_size=1, max_size=12),
       st.booleans(), st.integers(0, 2**32 - 1))
def test_face_corners_of_every_form_and_sign(faces, mixed, seed):
    """Corners parsed all at once (one form throughout) or one by one (mixed forms) give the same
    0-based indices; a negative index counts back from the vertices read before its face."""
    rng = np.random.default_rng(seed)
    lines, want_v, want_t = [], [], []
    positions = texcoords = 0
    for k, (count, form, negative) in enumerate(faces):
        for _ in range(count):
            lines += [f"v {rng.normal():.6f} 0 1", f"vt {rng.random():.6f} 0.5"]
        positions += count
        texcoords += count
        this = form if mixed else faces[0][1]
        corners = []
        for c in range(count):
            v, t = (rng.integers(-positions, 0), rng.integers(-texcoords, 0)) if negative else \
                   (rng.integers(1, positions + 1), rng.integers(1, texcoords + 1))
            corners.append(this.replace("v", str(v)).replace("t", str(t)).replace("n", "1"))
            want_v.append(v - 1 if v > 0 else positions + v)
            want_t.append(-1 if "t" not in this else (t - 1 if t > 0 else texcoords + t))
        lines.append("f " + "  ".join(corners))
    lines.append("vn 0 0 1")
    data = parse_obj("mem.obj", text="\n".join(lines) + "\n")
    assert data.corner_v.tolist() == want_v and data.corner_vt.tolist() == want_t
    assert data.counts.tolist() == [count for count, _, _ in faces]


@pytest.mark.parametrize("face, texcoords", [
    ("f 1/1 2/x 3/1", None), ("f 1.5/1 2/1 3/1", None), ("f 1/1 2/1 3/", [0, 0, 0, 0, 0, -1]),
    ("f 1/1/1 2/1 -1/1/1", [0, 0, 0, 0, 0, 0])])
def test_corners_out_of_the_common_form_are_read_one_by_one(face, texcoords):
    """An empty texture index or a mixed form is read as before; a malformed corner names its line."""
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n" + face + "\n"
    if texcoords is None:
        with pytest.raises(ReadError, match="line 6: malformed face corner"):
            parse_obj("mem.obj", text=text)
    else:
        assert parse_obj("mem.obj", text=text).corner_vt.tolist() == texcoords


_OBJ_LINES = ["v 0 0 0", "v 1 2 3", "vt 0.5 0.5", "vt 0.1", "vn 0 0 1", "g arm", "g", "usemtl red", "usemtl",
              "f 1/1 2/2 3/1", "f 1 2 3", "f 1/1/1 2/2/1 3/1/1 1/2/1", "f 1//1 2//1 3//1", "f -1/-1 -2/1 1/1",
              "f 0/1 1/1 2/1", "f 1/1 2/1", " f 1/1 2/2 3/1", "f\t1/1\t2/2\t3/1 ", "f 1/1 2/1 3/1 # c", "# note",
              "", "s off", "mtllib x.mtl", "f 1/1 2/2 9/1", "f 1/3 2/2 3/1", "f 1/1 2/1 3/1 4"]


@given(st.lists(st.sampled_from(_OBJ_LINES), max_size=25))
def test_faces_read_in_bulk_equal_the_line_by_line_pass(lines):
    """Whatever the lines, parse_obj (faces of one plain form in bulk) gives the line-by-line pass's
    data, or its error."""
    from toolkit.io import obj


    text = "\n".join(["v 0 1 0", "v 1 0 0", "v 0 0 1", "v 1 1 1", "vt 1 1", "vt 0 1", "vt 0 0"] + lines) + "\n"
    exact = parse_outcome(lambda: obj._parse_lines(obj.Path("mem.obj"), text.splitlines(), bulk_faces=False))
    assert parse_outcome(lambda: parse_obj("mem.obj", text=text)) == exact
