"""FBX through ufbx: the small files Blender wrote (fixtures/fbx/make_fbx_fixtures.py --small) read back."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from conftest import FIXTURES
from gltf_validator import assert_valid
from toolkit import io
from toolkit.cli import main
from toolkit.errors import ReadError, ToolkitError, UsageError
from toolkit.model import local_to_world
from toolkit.ops.lbs import skin_asset
from toolkit.transforms import compose_trs
from usd_reference import baked_points, validation_errors

FBX = FIXTURES / "fbx"
TINY = FBX / "tiny-rig.fbx"
MIXAMO = FBX / "mixamo-wave.fbx"
FIGURE = FIXTURES / "poser" / "Runtime" / "Libraries" / "Character" / "toolkit" / "humanoid.cr2"


def test_tiny_rig_reads_with_skin_uvs_material_and_both_takes():
    asset = io.read(TINY)
    assert asset.metadata["source_format"] == "fbx"
    assert asset.skeleton.names == ("root", "mid", "tip")
    assert asset.skeleton.parents.tolist() == [-1, 0, 1]
    (mesh,), (skin,) = asset.meshes, asset.skins
    assert mesh.name == "tube" and mesh.faces.shape == (96, 3)
    assert mesh.uvs is not None and mesh.normals is not None
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)
    assert np.allclose(skin.weights.sum(axis=1), 1.0)
    # Blender's Z-up 3 m tube stands along +Y in meters; the shape key "bulge" (1.3x radius) sits at 0.25.
    points = mesh.points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    assert np.allclose([points[:, 1].min(), points[:, 1].max()], [0.0, 3.0], atol=1e-6)
    assert np.allclose(np.hypot(points[:, 0], points[:, 2]), 0.3, atol=1e-6)
    (shape,) = mesh.blend_shapes
    assert shape.name == "bulge" and shape.default_weight == 0.25 and not shape.inbetweens
    bulged = points + shape.offsets_at([1.0])[0] @ skin.geom_bind[:3, :3].T
    assert np.allclose(np.hypot(bulged[:, 0], bulged[:, 2]), 0.39, atol=1e-6)
    assert [c.name for c in asset.animations] == ["rig|bend", "rig|twist"]
    assert all(c.blend_shape_names == ("bulge",) and np.allclose(c.blend_shape_weights, 0.25)
               for c in asset.animations)
    assert all(c.fps == 24.0 and c.frame_count == 24 for c in asset.animations)
    (material,) = mesh.materials
    assert material.name == "tube_skin" and material.base_color_texture == "tiny-texture.png"
    assert material.image_bytes(FBX)[1] == ".png"


def test_embedded_texture_comes_back_as_png_bytes():
    (material,) = io.read(FBX / "tiny-rig-embedded.fbx").meshes[0].materials
    assert material.base_color_image[:8] == b"\x89PNG\r\n\x1a\n"
    assert material.base_color_image == (FBX / "tiny-texture.png").read_bytes()


def test_missing_external_texture_is_reported_and_never_looked_for_outside_the_folder(tmp_path):
    shutil.copy(TINY, tmp_path / "rig.fbx")
    (tmp_path.parent / "tiny-texture.png").write_bytes((FBX / "tiny-texture.png").read_bytes())
    asset = io.read(tmp_path / "rig.fbx")
    (material,) = asset.meshes[0].materials
    assert material.base_color_texture is None and material.base_color_image is None
    assert any("tiny-texture.png" in line and "not found" in line for line in asset.metadata["report"])


def test_clip_option_picks_one_take_by_name_or_index():
    assert [c.name for c in io.read(TINY, clip="rig|twist").animations] == ["rig|twist"]
    assert [c.name for c in io.read(TINY, clip=1).animations] == ["rig|twist"]
    assert [c.name for c in io.read(TINY, clip="0").animations] == ["rig|bend"]
    with pytest.raises(UsageError, match="rig\\|bend, rig\\|twist"):
        io.read(TINY, clip="dance")
    with pytest.raises(UsageError, match="2 animation stacks"):
        io.read(TINY, clip=5)


def test_fps_option_resamples_every_take():
    clip = io.read(TINY, fps=48.0).animations[0]
    assert clip.fps == 48.0 and clip.frame_count == 47
    ref = io.read(TINY).animations[0]
    assert np.allclose(clip.rotations[::2], ref.rotations, atol=1e-9) or \
        np.allclose(np.abs(np.sum(clip.rotations[::2] * ref.rotations, axis=-1)), 1.0, atol=1e-9)


def test_mixamo_names_map_onto_the_canonical_skeleton_and_the_motion_matches_its_source():
    asset = io.read(MIXAMO)
    sk = asset.skeleton
    assert "hip" in sk.names and "lForeArm" in sk.names and "mixamorig:LeftForeArm" in sk.source_names
    assert any("mixamo" in line for line in asset.metadata["report"])
    # The same wave as the glTF figure it was made from: keys every second frame, the same joint positions.
    source = io.read(FIXTURES / "humanoid-wave.glb")
    clip, ref = asset.animations[0], source.animations[0]
    world = local_to_world(sk.parents, compose_trs(clip.translations, clip.rotations, clip.scales))
    ref_world = local_to_world(source.skeleton.parents, compose_trs(ref.translations, ref.rotations, ref.scales))
    index = [source.skeleton.names.index(n) for n in sk.names]
    frames = np.arange(0, clip.frame_count, 2)
    error = np.abs(world[frames][:, :, :3, 3] - ref_world[frames][:, index][:, :, :3, 3]).max()
    assert error < 1e-5


def test_convert_fbx_character_to_glb_and_usdc(tmp_path, capsys):
    glb, usdc = tmp_path / "tiny.glb", tmp_path / "tiny.usdc"
    assert main(["convert", str(TINY), "-o", str(glb)]) == 0
    assert main(["convert", str(TINY), "-o", str(usdc), "--clip", "rig|bend"]) == 0
    assert_valid(glb)
    assert validation_errors(usdc) == []
    ours = io.read(TINY, clip="rig|bend")
    posed = skin_asset(ours)[0]
    clip = ours.animations[0]
    times = [float(t) for t in clip.times[[0, 6, 12, 18, 23]] * clip.fps]
    baked = np.concatenate(list(baked_points(usdc, times).values()), axis=1)
    assert np.abs(baked - posed[[0, 6, 12, 18, 23]]).max() < 1e-5
    back = io.read(glb)
    assert [c.name for c in back.animations] == ["rig|bend", "rig|twist"]
    assert np.abs(skin_asset(back)[0] - posed).max() < 1e-5


def test_fbx_motion_is_retargeted_onto_the_poser_figure(tmp_path, capsys):
    out = tmp_path / "wave.glb"
    assert main(["convert", str(FIGURE), "--motion", str(MIXAMO), "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["drift"]["retarget"]["matched"] >= 20
    assert summary["animations"][0]["frames"] == 26
    assert_valid(out)


def test_info_and_validate_accept_fbx(capsys):
    assert main(["info", str(TINY), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["joints"] == 3 and len(info["animations"]) == 2
    assert main(["validate", str(FBX)]) == 0
    assert "5 file(s): 0 error(s), 0 warning(s), 0 unreadable" in capsys.readouterr().out


@pytest.mark.parametrize("data", [b"", b"Kaydara FBX Binary  \x00\x1a\x00", b"; FBX 7.4.0 project file\n{{{{",
                                  b"\x00" * 64, b"not an fbx at all\n" * 10])
def test_broken_files_are_one_line_read_errors(tmp_path, data):
    path = tmp_path / "bad.fbx"
    path.write_bytes(data)
    with pytest.raises(ReadError) as info:
        io.read(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_truncated_file_is_a_read_error_in_the_cli(tmp_path, capsys):
    bad = tmp_path / "cut.fbx"
    bad.write_bytes(TINY.read_bytes()[:5000])
    assert main(["convert", str(bad), "-o", str(tmp_path / "out.glb")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1 and not (tmp_path / "out.glb").exists()


@pytest.mark.parametrize("switch", ["TOOLKIT_FBX_IN_PROCESS", "TOOLKIT_READ_IN_PROCESS"])
def test_in_process_reading_gives_the_same_asset(monkeypatch, switch):
    from toolkit.io import _child

    forked = io.read(TINY)
    monkeypatch.setenv(switch, "1")

    def no_child(*args, **kwargs):
        raise AssertionError(f"{switch}=1 and still a child")

    monkeypatch.setattr(_child, "run", no_child)
    here = io.read(TINY)
    assert np.array_equal(forked.meshes[0].points, here.meshes[0].points)
    assert np.array_equal(forked.animations[1].rotations, here.animations[1].rotations)
    assert not forked.meshes[0].points.flags.writeable


def test_count_limits_apply(monkeypatch):
    monkeypatch.setenv("TOOLKIT_MAX_VERTICES", "10")
    with pytest.raises(ToolkitError, match="limit"):
        io.read(TINY)


def test_ascii_fbx_in_centimeters_and_z_up_becomes_meters_and_y_up():
    asset = io.read(FBX / "quad-ascii.fbx")
    assert asset.skeleton is None and asset.metadata["up_axis"] == "+Z" and asset.metadata["units"] == "0.01 m"
    (mesh,) = asset.meshes
    # Z-up (x, y, z) cm is (x, z, -y) / 100 m with Y up; the node stands 50 cm above the origin.
    assert np.allclose(mesh.points, [[0, 0.5, 0], [1, 0.5, 0], [1, 0.5, -1], [0, 0.5, -1]], atol=1e-9)
    assert mesh.faces.shape == (2, 3) and np.allclose(mesh.normals, [0, 1, 0])


def test_blend_channel_with_an_inbetween_and_a_texture_outside_the_folder(tmp_path):
    inner = tmp_path / "inner"
    inner.mkdir()
    shutil.copy(FBX / "quad-blend-ascii.fbx", inner / "quad.fbx")
    (tmp_path / "outside.png").write_bytes((FBX / "tiny-texture.png").read_bytes())  # exists, but outside
    asset = io.read(inner / "quad.fbx")
    (mesh,) = asset.meshes
    (material,) = mesh.materials
    assert material.base_color[:3] == pytest.approx((0.2, 0.4, 0.6))
    assert material.base_color_texture is None and material.base_color_image is None
    assert any("../outside.png" in line for line in asset.metadata["report"])
    (shape,) = mesh.blend_shapes
    assert shape.name == "lift" and shape.default_weight == pytest.approx(0.25)
    assert shape.indices.tolist() == [2, 3]
    assert np.allclose(shape.offsets, [[0, 1, 0], [0, 0.5, 0]])
    (between,) = shape.inbetweens
    assert between.weight == pytest.approx(0.5) and np.allclose(between.offsets, [[0, 0.3, 0], [0, 0, 0]])
    # Piecewise linear through (0, 0), the in-between at 0.5 and the full shape at 1.
    assert np.allclose(shape.offsets_at([0.25, 0.75])[:, 0], [[0, 0.15, 0], [0, 0.65, 0]])


def _skinned_quad_fbx(bone_translation: tuple[float, float, float], link: np.ndarray, transform: np.ndarray,
                      mesh_translation: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    """An ASCII FBX (Y up, meters) of a 1 m quad bound with weight 1 to one bone: the bone now at
    ``bone_translation``, its cluster's ``TransformLink`` (the bone at bind time) and ``Transform`` (the mesh
    relative to the bone at bind time, as Maya and Blender write it) given as 4x4 column-vector matrices; the
    quad's own node now at ``mesh_translation``."""
    return _quad_fbx([("bone", bone_translation, link, transform, [0, 1, 2, 3])], mesh_translation)


def _fbx_matrix(m: np.ndarray) -> str:
    return ",".join(f"{v:.17g}" for v in np.asarray(m, dtype=np.float64).T.reshape(-1))  # FBX: column-major


def _fbx_quad_geometry(geometry: int, name: str) -> str:
    """The unit quad's Geometry object (ASCII FBX), id ``geometry``."""
    return f"""	Geometry: {geometry}, "Geometry::{name}", "Mesh" {{
		Vertices: *12 {{
			a: 0,0,0,1,0,0,1,1,0,0,1,0
		}}
		PolygonVertexIndex: *4 {{
			a: 0,1,2,-4
		}}
		GeometryVersion: 124
	}}
"""


def _fbx_cluster(cluster: int, name: str, indices: list[int], link: np.ndarray, transform: np.ndarray) -> str:
    """A skin cluster (ASCII FBX), id ``cluster``: ``indices`` with weight 1, its Transform and TransformLink."""
    return f"""	Deformer: {cluster}, "SubDeformer::{name}", "Cluster" {{
		Version: 100
		Indexes: *{len(indices)} {{
			a: {",".join(str(i) for i in indices)}
		}}
		Weights: *{len(indices)} {{
			a: {",".join("1" for _ in indices)}
		}}
		Transform: *16 {{
			a: {_fbx_matrix(transform)}
		}}
		TransformLink: *16 {{
			a: {_fbx_matrix(link)}
		}}
	}}
"""


def _quad_fbx(bones: list, mesh_translation: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    """The quad of :func:`_skinned_quad_fbx` bound to root-level bones, each ``(name, translation now,
    TransformLink, Transform, vertex indices)``, every listed vertex with weight 1."""
    mx, my, mz = mesh_translation
    objects, connections = [], []
    for k, (name, (x, y, z), link, transform, indices) in enumerate(bones):
        model, attribute, cluster = 400 + 10 * k, 300 + 10 * k, 600 + 10 * k
        objects.append(f"""	NodeAttribute: {attribute}, "NodeAttribute::{name}", "LimbNode" {{
		TypeFlags: "Skeleton"
	}}
	Model: {model}, "Model::{name}", "LimbNode" {{
		Version: 232
		Properties70:  {{
			P: "Lcl Translation", "Lcl Translation", "", "A",{x},{y},{z}
		}}
	}}
""" + _fbx_cluster(cluster, name, indices, link, transform))
        connections.append(f"""	C: "OO",{model},0
	C: "OO",{attribute},{model}
	C: "OO",{cluster},500
	C: "OO",{model},{cluster}
""")
    return f"""; FBX 7.4.0 project file
FBXHeaderExtension:  {{
	FBXHeaderVersion: 1003
	FBXVersion: 7400
}}
GlobalSettings:  {{
	Version: 1000
	Properties70:  {{
		P: "UpAxis", "int", "Integer", "",1
		P: "UpAxisSign", "int", "Integer", "",1
		P: "FrontAxis", "int", "Integer", "",2
		P: "FrontAxisSign", "int", "Integer", "",1
		P: "CoordAxis", "int", "Integer", "",0
		P: "CoordAxisSign", "int", "Integer", "",1
		P: "UnitScaleFactor", "double", "Number", "",100
	}}
}}
Objects:  {{
{_fbx_quad_geometry(100, "quad")}	Model: 200, "Model::quad", "Mesh" {{
		Version: 232
		Properties70:  {{
			P: "Lcl Translation", "Lcl Translation", "", "A",{mx},{my},{mz}
		}}
	}}
	Deformer: 500, "Deformer::skin", "Skin" {{
		Version: 101
	}}
{"".join(objects)}}}
Connections:  {{
	C: "OO",200,0
	C: "OO",100,200
	C: "OO",500,100
{"".join(connections)}}}
"""


def test_a_bone_moved_after_binding_moves_its_mesh_once(tmp_path):
    # Maya's maya_skinned_pivot / maya_transformed_skin files (ufbx's test data): the joints' current pose is
    # not their bind pose. The mesh sat at the origin at bind time with the bone at (0, 1, 0); the bone now
    # stands at (2, 1, 0), so the quad is 2 m along +x. ufbx's cluster.geometry_to_world is the bone's current
    # matrix times geometry-to-bone; read as the bind-time geometry matrix, it put the quad 4 m along +x.
    link = np.eye(4)
    link[1, 3] = 1.0
    path = tmp_path / "moved.fbx"
    path.write_text(_skinned_quad_fbx((2.0, 1.0, 0.0), link, np.linalg.inv(link)))
    asset = io.read(path)
    (skin,) = asset.skins
    assert np.allclose(skin.geom_bind, np.eye(4), atol=1e-12)
    assert np.allclose(asset.skeleton.bind_world[0], link, atol=1e-12)
    (posed,) = skin_asset(asset, clip=None)
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    mesh = asset.meshes[0]
    assert np.allclose(posed[0], quad[mesh.source_vertex] + [2.0, 0.0, 0.0], atol=1e-9)
    assert asset.metadata["report"] == []


def test_a_skinned_mesh_whose_own_node_moved_after_binding_is_reported(tmp_path):
    # Maya's maya_transformed_skin: the skinned mesh's node is moved (and animated) after binding. Maya draws
    # that move on top of the skinning; the FBX SDK, glTF and UsdSkel skin the mesh by its joints only, as the
    # toolkit does, so the difference (here 0.5 m) is reported instead of passing silently.
    path = tmp_path / "moved-mesh.fbx"
    path.write_text(_skinned_quad_fbx((0.0, 0.0, 0.0), np.eye(4), np.eye(4), mesh_translation=(0.0, 0.0, 0.5)))
    asset = io.read(path)
    (posed,) = skin_asset(asset, clip=None)
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    assert np.allclose(posed[0], quad[asset.meshes[0].source_vertex], atol=1e-9)
    (line,) = asset.metadata["report"]
    assert "mesh 'quad'" in line and "bind pose at rest" in line and "0.5 m" in line


def test_a_joint_added_to_the_skin_after_the_rig_moved_skins_from_its_own_bind_pose(tmp_path):
    # Two clusters that disagree on where the mesh was at bind time (TransformLink x Transform): "a" bound
    # the quad at the origin; "b" was added later, its link then 1 m up but its Transform the identity, so
    # ufbx (and the FBX SDK) skin b's vertices as b_world @ Transform. The model's single geom_bind per mesh
    # is a's; b's bind matrix has to make up the difference (it was b's TransformLink: b's vertices 1 m low).
    up = np.eye(4)
    up[1, 3] = 1.0
    path = tmp_path / "added.fbx"
    path.write_text(_quad_fbx([("a", (0.0, 0.0, 0.0), np.eye(4), np.eye(4), [0, 1]),
                               ("b", (0.0, 1.0, 0.0), up, np.eye(4), [2, 3])]))
    asset = io.read(path)
    assert np.allclose(asset.skins[0].geom_bind, np.eye(4), atol=1e-12)
    (posed,) = skin_asset(asset, clip=None)
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    expected = quad + np.array([[0, 0, 0], [0, 0, 0], [0, 1, 0], [0, 1, 0]])  # b's vertices ride 1 m up
    assert np.allclose(posed[0], expected[asset.meshes[0].source_vertex], atol=1e-9)
    assert asset.metadata["report"] == []


def test_a_joint_two_meshes_bind_at_different_poses_is_reported_and_keeps_the_first(tmp_path):
    # A second quad ("late") bound to the same bone later, after the bone had moved 1 m up: the model holds one
    # bind matrix per joint, so the second mesh cannot follow both; the first keeps its pose and it is said.
    up = np.eye(4)
    up[1, 3] = 1.0
    text = _quad_fbx([("a", (0.0, 0.0, 0.0), np.eye(4), np.eye(4), [0, 1, 2, 3])])
    late = _fbx_quad_geometry(101, "late") + """	Model: 201, "Model::late", "Mesh" {
		Version: 232
	}
	Deformer: 501, "Deformer::skin2", "Skin" {
		Version: 101
	}
""" + _fbx_cluster(601, "late", [0, 1, 2, 3], up, np.linalg.inv(up))
    text = text.replace("}\nConnections:  {\n", late + "}\nConnections:  {\n" + """	C: "OO",201,0
	C: "OO",101,201
	C: "OO",501,101
	C: "OO",601,501
	C: "OO",400,601
""")
    path = tmp_path / "two.fbx"
    path.write_text(text)
    asset = io.read(path)
    assert [m.name for m in asset.meshes] == ["quad", "late"]
    assert np.allclose(asset.skeleton.bind_world[0], np.eye(4), atol=1e-12)
    first, _ = skin_asset(asset, clip=None)
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    assert np.allclose(first[0], quad[asset.meshes[0].source_vertex], atol=1e-9)
    (line,) = asset.metadata["report"]
    assert "mesh 'late'" in line and "joint 'a'" in line and "mesh 'quad'" in line


def test_a_static_mesh_under_a_mirroring_node_keeps_its_faces_toward_its_normals(tmp_path):
    # assimp's cubes_with_mirroring_and_pivot.fbx trait: a node scaled -1 on x. Its points are baked to world
    # space; each triangle's winding has to be reversed with them, or every face turns its back to its normal
    # (culled from the front in glTF, lit from behind).
    text = (FBX / "quad-ascii.fbx").read_text()
    translation = 'P: "Lcl Translation", "Lcl Translation", "", "A",0,0,50\n'
    assert translation in text
    path = tmp_path / "mirrored.fbx"
    path.write_text(text.replace(translation, translation + '\t\t\tP: "Lcl Scaling", "Lcl Scaling", "", "A",-1,1,1\n'))
    (mesh,) = io.read(path).meshes
    assert np.allclose(mesh.points[:, 0].min(), -1.0) and np.allclose(mesh.points[:, 0].max(), 0.0)
    p, f = mesh.points, mesh.faces
    facing = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    assert np.allclose(mesh.normals, [0, 1, 0]) and np.all(facing[:, 1] > 0)


def test_a_mesh_bound_while_mirrored_keeps_its_skinned_faces_toward_its_normals(tmp_path):
    # The skinned variant: the quad's node was scaled -1 on x when it was bound (Transform mirrors), so
    # geom_bind has a negative determinant; the skinned (and glTF, UsdSkel) faces must still face +z with
    # their normals. The node is at the identity now, which the report notes.
    path = tmp_path / "bound-mirrored.fbx"
    path.write_text(_skinned_quad_fbx((0.0, 0.0, 0.0), np.eye(4), np.diag([-1.0, 1.0, 1.0, 1.0])))
    asset = io.read(path)
    (mesh,), (skin,) = asset.meshes, asset.skins
    assert np.linalg.det(skin.geom_bind[:3, :3]) < 0
    (posed,) = skin_asset(asset, clip=None)
    p, f = posed[0], mesh.faces
    facing = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    normals = mesh.normals @ np.linalg.inv(skin.geom_bind[:3, :3])
    assert np.all(normals[:, 2] > 0) and np.all(facing[:, 2] > 0)
    assert np.allclose(p[:, 0].min(), -1.0)
    glb = tmp_path / "bound-mirrored.glb"
    io.write(asset, glb)
    back = io.read(glb).meshes[0]
    q, g = back.points, back.faces
    assert np.all(np.cross(q[g[:, 1]] - q[g[:, 0]], q[g[:, 2]] - q[g[:, 0]])[:, 2] > 0) and np.all(back.normals[:, 2] > 0)
