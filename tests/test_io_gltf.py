import base64
import json
import struct
import warnings
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from assets_compare import assert_same_asset
from gltf_validator import assert_valid
from usd_reference import baked_points, validation_errors
from toolkit import io
from toolkit.errors import ReadError, ToolkitError
from toolkit.io import gltf, usd
from toolkit.model import Asset
from toolkit.ops.lbs import skin_asset


def test_written_files_pass_the_khronos_validator(figure, tmp_path):
    io.write(figure, tmp_path / "fig.glb")
    io.write(figure, tmp_path / "fig.gltf")
    gltf.write(figure, tmp_path / "embedded.gltf", embed=True)
    gltf.write(figure, tmp_path / "eight.glb", max_influences=8)
    assert (tmp_path / "fig.bin").is_file() and not (tmp_path / "embedded.bin").exists()
    assert_valid(tmp_path / "fig.glb", tmp_path / "fig.gltf", tmp_path / "embedded.gltf", tmp_path / "eight.glb")


def test_document_follows_engine_rules(figure):
    doc, blob = gltf.to_document(figure)
    assert len(doc.skins) == 1
    skin = doc.skins[0]
    names = [doc.nodes[j].name for j in skin.joints]
    assert names == list(figure.skeleton.names)
    assert skin.skeleton == skin.joints[0] and doc.nodes[skin.skeleton].name == "BODY"
    mesh_nodes = [i for i, n in enumerate(doc.nodes) if n.mesh is not None]
    assert all(i in doc.scenes[0].nodes for i in mesh_nodes)
    assert all(doc.nodes[i].translation is None and doc.nodes[i].matrix is None for i in mesh_nodes)
    ibm = doc.accessors[skin.inverseBindMatrices]
    view = doc.bufferViews[ibm.bufferView]
    assert ibm.type == "MAT4" and ibm.componentType == pygltflib.FLOAT
    assert view.byteStride is None and view.target is None
    attrs = doc.meshes[0].primitives[0].attributes
    joints = doc.accessors[attrs.JOINTS_0]
    assert joints.componentType == pygltflib.UNSIGNED_BYTE
    anim = doc.animations[0]
    assert anim.name == "wave" and all(s.interpolation == "LINEAR" for s in anim.samplers)
    paths = {(doc.nodes[c.target.node].name, c.target.path) for c in anim.channels}
    assert ("hip", "rotation") in paths and ("rForeArm", "rotation") in paths
    times = doc.accessors[anim.samplers[0].input]
    assert times.min == [0.0] and times.max[0] == pytest.approx(1.0)


def test_weights_sorted_and_padded(figure):
    doc, blob = gltf.to_document(figure)
    reader = gltf._Reader(doc, Path("x.glb"), blob, gltf.GltfReadOptions())
    attrs = doc.meshes[0].primitives[0].attributes
    w = reader.accessor(attrs.WEIGHTS_0)
    j = reader.accessor(attrs.JOINTS_0)
    assert np.all(np.diff(w, axis=1) <= 0)  # sorted, largest first
    assert np.all(j[w == 0] == 0)  # unused slots: joint 0 weight 0
    assert np.max(np.abs(w.astype(np.float32).astype(np.float64).sum(axis=1) - 1)) < 1e-7


def test_roundtrip_gltf_and_glb(figure, tmp_path):
    for name in ("rt.glb", "rt.gltf"):
        io.write(figure, tmp_path / name)
        back = io.read(tmp_path / name)
        assert_same_asset(figure, back)
        again = tmp_path / ("again_" + name)
        io.write(back, again)
        assert_same_asset(back, io.read(again))


def test_source_names_survive_in_extras(figure, tmp_path):
    from toolkit.model import Skeleton

    s = figure.skeleton
    renamed = Skeleton(names=s.names, parents=s.parents, rest_local=s.rest_local, bind_world=s.bind_world,
                       source_names=["src_" + n for n in s.names])
    asset = Asset(skeleton=renamed, meshes=figure.meshes, skins=figure.skins)
    io.write(asset, tmp_path / "named.glb")
    assert io.read(tmp_path / "named.glb").skeleton.source_names[3] == "src_chest"


@pytest.mark.parametrize("name", ["RiggedSimple.glb", "RiggedFigure.glb", "SimpleSkin.gltf"])
def test_real_assets_convert_and_deform_the_same(shared_assets, tmp_path, name):
    source = io.read(shared_assets / "gltf" / name)
    out = tmp_path / (Path(name).stem + ".glb")
    io.write(source, out)
    assert_valid(out)
    back = io.read(out)
    assert back.skeleton.names == source.skeleton.names
    for a, b in zip(skin_asset(source), skin_asset(back)):
        assert np.max(np.abs(a - b)) < 1e-5


def test_rigged_figure_weights_are_reported_and_normalized(shared_assets):
    asset = io.read(shared_assets / "gltf" / "RiggedFigure.glb")
    assert any("do not sum to 1" in line for line in asset.metadata["report"])
    assert np.allclose(asset.skins[0].weights.sum(axis=1), 1.0)
    with pytest.raises(ReadError, match=r"RiggedFigure.glb: meshes\[0\]: weights of \d+ vertices do not sum to 1"):
        io.read(shared_assets / "gltf" / "RiggedFigure.glb", strict=True)


def test_unnamed_joints_get_stable_names(shared_assets):
    a = io.read(shared_assets / "gltf" / "RiggedFigure.glb").skeleton.names
    b = io.read(shared_assets / "gltf" / "RiggedFigure.glb").skeleton.names
    assert a == b and all(n for n in a)


def _minimal_gltf(uri: str) -> bytes:
    return json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": uri, "byteLength": 4}]}).encode()


@pytest.mark.parametrize("uri, message", [
    ("/etc/passwd", "refusing absolute URI"),
    ("file:///etc/passwd", "refusing absolute URI"),
    ("http://example.com/a.bin", "refusing absolute URI"),
    ("../outside.bin", "leaves the file's folder"),
    ("sub/../../outside.bin", "leaves the file's folder"),
])
def test_uris_outside_the_folder_are_refused(tmp_path, uri, message):
    (tmp_path / "outside.bin").write_bytes(b"1234")
    inner = tmp_path / "inner"
    inner.mkdir()
    path = inner / "bad.gltf"
    path.write_bytes(_minimal_gltf(uri))
    with pytest.raises(ReadError, match=message):
        io.read(path)


def test_data_uri_larger_than_declared_is_refused(tmp_path):
    payload = base64.b64encode(b"\0" * 4096).decode()
    path = tmp_path / "big.gltf"
    path.write_bytes(_minimal_gltf("data:application/octet-stream;base64," + payload))
    with pytest.raises(ReadError, match=r"buffers\[0\]: data URI holds more than the declared byteLength"):
        io.read(path)


def test_truncated_glb_is_a_read_error(figure, tmp_path):
    io.write(figure, tmp_path / "ok.glb")
    data = (tmp_path / "ok.glb").read_bytes()
    (tmp_path / "cut.glb").write_bytes(data[: len(data) // 2])
    with pytest.raises(ReadError, match="cut.glb: GLB header says"):
        io.read(tmp_path / "cut.glb")
    (tmp_path / "junk.glb").write_bytes(b"glTF" + struct.pack("<II", 2, 28) + b"\0" * 16)
    with pytest.raises(ReadError, match="junk.glb"):
        io.read(tmp_path / "junk.glb")


def test_accessor_past_its_buffer_view_is_a_read_error(figure, tmp_path):
    doc, blob = gltf.to_document(figure)
    doc.accessors[0].count += 10_000
    doc.buffers[0].uri = "x.bin"
    (tmp_path / "x.bin").write_bytes(blob)
    (tmp_path / "x.gltf").write_bytes(gltf._json_bytes(doc))
    with pytest.raises(ReadError, match=r"x.gltf: accessors\[0\]: reads bytes .* past the end"):
        io.read(tmp_path / "x.gltf")


def test_step_is_sampled_at_the_requested_rate(tmp_path, figure):
    doc, blob = gltf.to_document(Asset(skeleton=figure.skeleton, meshes=figure.meshes, skins=figure.skins,
                                       animations=figure.animations))
    # Rewrite the first sampler as STEP: values hold until the next key.
    doc.animations[0].samplers[0].interpolation = "STEP"
    doc.buffers[0].uri = "s.bin"
    (tmp_path / "s.bin").write_bytes(blob)
    (tmp_path / "s.gltf").write_bytes(gltf._json_bytes(doc))
    clip = io.read(tmp_path / "s.gltf", fps=50).animations[0]
    assert clip.frame_count == 51 and clip.fps == 50
    target = doc.nodes[doc.animations[0].channels[0].target.node].name
    j = clip_joint = figure.skeleton.index(target)
    src = figure.animations[0].rotations[:, clip_joint]
    got = clip.rotations[1::2, j]  # times 0.02, 0.06, ... fall between keys: STEP holds the earlier key
    dots = np.abs(np.sum(got * src[:-1], axis=-1))
    assert np.allclose(dots, 1.0, atol=1e-6)


def test_cubicspline_hermite_sampling():
    keys = np.array([0.0, 1.0])
    # (in-tangent, value, out-tangent) per key; zero tangents give a smoothstep between values.
    values = np.array([[0.0], [0.0], [0.0], [0.0], [2.0], [0.0]])
    out = gltf._sample(np.array([0.0, 0.5, 1.0, 2.0]), keys, values, "CUBICSPLINE", False)
    assert np.allclose(out[:, 0], [0.0, 1.0, 2.0, 2.0])
    sloped = np.array([[0.0], [0.0], [2.0], [2.0], [2.0], [0.0]])  # a straight line with matching tangents
    assert np.allclose(gltf._sample(np.array([0.25]), keys, sloped, "CUBICSPLINE", False), 0.5)


def test_mixamo_named_rig_is_mapped_to_canonical_names_on_reading(figure, tmp_path):
    from toolkit.canonical import alias_schemes
    from toolkit.model import Skeleton

    table = next(s for s in alias_schemes() if s.scheme == "mixamo").aliases
    first = {}
    for alias, canonical in table.items():
        first.setdefault(canonical, alias)
    s = figure.skeleton
    names = [("mixamorig:" + first[n]) if n in first else n for n in s.names]
    mixamo = Skeleton(names=names, parents=s.parents, rest_local=s.rest_local, bind_world=s.bind_world)
    io.write(Asset(skeleton=mixamo, meshes=figure.meshes, skins=figure.skins, animations=figure.animations),
             tmp_path / "mixamo.glb")
    back = io.read(tmp_path / "mixamo.glb")
    assert back.skeleton.names == s.names
    assert back.skeleton.source_names[s.index("lThumb1")] == "mixamorig:LeftHandThumb1"
    assert any("(mixamo)" in line for line in back.metadata["report"])


def test_textures_are_embedded(figure, tmp_path):
    import cv2
    from dataclasses import replace

    from gltf_validator import assert_valid
    from toolkit.model import Material

    image = tmp_path / "skin.png"
    assert cv2.imwrite(str(image), np.full((8, 8, 3), (60, 120, 200), np.uint8))
    mesh = replace(figure.meshes[0], materials=(Material(name="skin", base_color_texture=str(image)),))
    asset = Asset(skeleton=figure.skeleton, meshes=(mesh,), skins=figure.skins)
    io.write(asset, tmp_path / "tex.glb")
    io.write(asset, tmp_path / "tex.gltf")
    assert_valid(tmp_path / "tex.glb", tmp_path / "tex.gltf")
    doc = pygltflib.GLTF2.load(str(tmp_path / "tex.glb"))
    assert doc.images[0].mimeType == "image/png" and doc.images[0].bufferView is not None
    assert doc.materials[0].pbrMetallicRoughness.baseColorTexture.index == 0
    io.write(asset, tmp_path / "tex.usdz")
    import zipfile
    assert any(n.endswith("skin.png") for n in zipfile.ZipFile(tmp_path / "tex.usdz").namelist())
    io.write(asset, tmp_path / "tex.usda")
    assert (tmp_path / "textures" / "skin.png").is_file()
    from usd_reference import validation_errors
    assert validation_errors(tmp_path / "tex.usdz") == [] and validation_errors(tmp_path / "tex.usda") == []
    # The image survives reading back from every format, and a glb -> usd -> glb trip.
    png = image.read_bytes()
    for name in ("tex.glb", "tex.gltf", "tex.usdz", "tex.usda"):
        material = io.read(tmp_path / name).meshes[0].materials[0]
        assert material.image_bytes(tmp_path)[0] == png, name
    io.write(io.read(tmp_path / "tex.glb"), tmp_path / "again.usdc")
    io.write(io.read(tmp_path / "again.usdc"), tmp_path / "again.glb")
    assert io.read(tmp_path / "again.glb").meshes[0].materials[0].base_color_image == png


def test_unsupported_required_extensions_are_refused(figure, tmp_path):
    doc, blob = gltf.to_document(figure)
    doc.extensionsRequired = ["EXT_meshopt_compression"]
    doc.extensionsUsed = ["EXT_meshopt_compression"]
    (tmp_path / "meshopt.glb").write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    with pytest.raises(ReadError, match="requires glTF extensions .*EXT_meshopt_compression"):
        io.read(tmp_path / "meshopt.glb")


@pytest.mark.parametrize("name", ["RiggedSimple.glb", "RiggedFigure.glb", "SimpleSkin.gltf"])
def test_real_gltf_assets_to_usd_deform_the_same(shared_assets, tmp_path, name):
    from toolkit.io.usd import bake_points, time_codes
    from usd_reference import validation_errors

    source = io.read(shared_assets / "gltf" / name)
    out = tmp_path / "x.usda"
    io.write(source, out)
    assert validation_errors(out) == []
    clip = source.animations[0]
    baked = bake_points(out, time_codes(clip.times, clip.fps).tolist())
    for mesh, points in zip(source.meshes, skin_asset(source)):
        assert np.max(np.abs(baked[mesh.name] - points)) < 1e-5


def test_an_animated_armature_above_the_joints_keeps_its_motion(figure, tmp_path):
    doc, blob = gltf.to_document(figure)
    # Put the skeleton under an "Armature" node that slides 1 m along X over the clip.
    root = doc.skins[0].skeleton
    doc.nodes.append(pygltflib.Node(name="Armature", children=[root]))
    armature = len(doc.nodes) - 1
    doc.scenes[0].nodes = [n if n != root else armature for n in doc.scenes[0].nodes]
    times = np.array([0.0, 1.0], np.float32)
    moves = np.array([[0, 0, 0], [1, 0, 0]], np.float32)
    extra = times.tobytes() + moves.tobytes()
    offset = len(blob)
    blob = blob + extra
    doc.buffers[0].byteLength = len(blob)
    doc.bufferViews += [pygltflib.BufferView(buffer=0, byteOffset=offset, byteLength=8),
                        pygltflib.BufferView(buffer=0, byteOffset=offset + 8, byteLength=24)]
    doc.accessors += [pygltflib.Accessor(bufferView=len(doc.bufferViews) - 2, componentType=pygltflib.FLOAT, count=2,
                                         type="SCALAR", min=[0.0], max=[1.0]),
                      pygltflib.Accessor(bufferView=len(doc.bufferViews) - 1, componentType=pygltflib.FLOAT, count=2,
                                         type="VEC3")]
    doc.animations.append(pygltflib.Animation(name="slide", samplers=[pygltflib.AnimationSampler(
        input=len(doc.accessors) - 2, output=len(doc.accessors) - 1)], channels=[pygltflib.AnimationChannel(
            sampler=0, target=pygltflib.AnimationChannelTarget(node=armature, path="translation"))]))
    path = tmp_path / "armature.glb"
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    asset = io.read(path)
    assert asset.skeleton.names[0] == "Armature"
    slide = next(c for c in asset.animations if c.name == "slide")
    posed = skin_asset(Asset(skeleton=asset.skeleton, meshes=asset.meshes, skins=asset.skins, animations=(slide,)))[0]
    assert np.allclose(posed[-1] - posed[0], [1.0, 0, 0], atol=1e-5)


def test_signalling_nan_in_positions_is_an_error_naming_the_file(figure, tmp_path):
    doc, blob = gltf.to_document(figure)
    blob = bytearray(blob)
    position = doc.accessors[doc.meshes[0].primitives[0].attributes.POSITION]
    start = (doc.bufferViews[position.bufferView].byteOffset or 0) + (position.byteOffset or 0)
    blob[start:start + 4] = struct.pack("<I", 0x7FA00000)  # a signalling NaN as x of vertex 0
    doc.buffers[0].uri = "nan.bin"
    (tmp_path / "nan.bin").write_bytes(bytes(blob))
    (tmp_path / "nan.gltf").write_bytes(gltf._json_bytes(doc))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ToolkitError, match=r"nan.gltf: .*NaN or Inf at vertices \[0\]"):
            io.read(tmp_path / "nan.gltf")


def test_a_static_mesh_under_a_joint_follows_that_joint(figure, tmp_path):
    from rigs import add_prop_under_joint
    from toolkit.ops.fk import forward_kinematics

    path = tmp_path / "prop.glb"
    in_hand = add_prop_under_joint(figure, "lHand", path)
    asset = io.read(path)
    ring = next(k for k, m in enumerate(asset.meshes) if m.name == "ring")
    assert asset.skins[ring] is not None
    posed = skin_asset(asset)[ring]
    k = asset.skeleton.index("lHand")
    hand_world = forward_kinematics(asset.skeleton, asset.animations[0])[:, k]
    local = np.c_[in_hand, np.ones(3)]
    expected = np.einsum("fij,vj->fvi", hand_world, local)[..., :3]
    assert np.abs(posed - expected).max() < 1e-5
    assert np.abs(posed[-1] - posed[0]).max() > 0.01  # the wave does move the hand
    again = tmp_path / "again.glb"
    io.write(asset, again)
    assert_valid(again)
    assert np.abs(skin_asset(io.read(again))[ring] - posed).max() < 1e-5


def test_a_rigidly_animated_mesh_node_keeps_its_motion_in_both_formats(tmp_path):
    triangle = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    times, moves = np.array([0.0, 1.0], np.float32), np.array([[0, 0, 0], [0, 0, 2]], np.float32)
    blob = triangle.tobytes() + np.array([0, 1, 2], np.uint16).tobytes() + b"\0\0" + times.tobytes() + moves.tobytes()
    views = [(0, 36), (36, 6), (44, 8), (52, 24)]
    doc = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0"), scene=0, scenes=[pygltflib.Scene(nodes=[0])],
        nodes=[pygltflib.Node(name="parent", children=[1], translation=[5, 0, 0]), pygltflib.Node(name="box", mesh=0)],
        meshes=[pygltflib.Mesh(primitives=[pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=0),
                                                               indices=1)])],
        buffers=[pygltflib.Buffer(byteLength=len(blob))],
        bufferViews=[pygltflib.BufferView(buffer=0, byteOffset=o, byteLength=n) for o, n in views],
        accessors=[pygltflib.Accessor(bufferView=0, componentType=pygltflib.FLOAT, count=3, type="VEC3",
                                      min=[0, 0, 0], max=[1, 1, 0]),
                   pygltflib.Accessor(bufferView=1, componentType=pygltflib.UNSIGNED_SHORT, count=3, type="SCALAR"),
                   pygltflib.Accessor(bufferView=2, componentType=pygltflib.FLOAT, count=2, type="SCALAR",
                                      min=[0.0], max=[1.0]),
                   pygltflib.Accessor(bufferView=3, componentType=pygltflib.FLOAT, count=2, type="VEC3")],
        animations=[pygltflib.Animation(name="move", samplers=[pygltflib.AnimationSampler(input=2, output=3)],
                                        channels=[pygltflib.AnimationChannel(sampler=0, target=pygltflib.
                                                  AnimationChannelTarget(node=1, path="translation"))])])
    path = tmp_path / "box.glb"
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    posed = skin_asset(io.read(path))[0]
    assert np.allclose(posed[0], triangle + [5, 0, 0]) and np.allclose(posed[-1], triangle + [5, 0, 2])
    io.write(io.read(path), tmp_path / "box.usda")
    assert np.abs(skin_asset(io.read(tmp_path / "box.usda"))[0] - posed).max() < 1e-6
    assert validation_errors(tmp_path / "box.usda") == []
    clip = io.read(path).animations[0]
    baked = next(iter(baked_points(tmp_path / "box.usda", usd.time_codes(clip.times, clip.fps)).values()))
    assert np.abs(baked - posed).max() < 1e-6


def test_morph_targets_of_a_foreign_file_are_read(figure, tmp_path):
    """Targets on one primitive only, no names, and a weights channel on a node without targets."""
    doc, blob = gltf.to_document(figure)
    primitive = doc.meshes[0].primitives[0]
    primitive.targets = [{"POSITION": primitive.attributes.POSITION}]
    doc.animations[0].channels.append(pygltflib.AnimationChannel(
        sampler=0, target=pygltflib.AnimationChannelTarget(node=doc.skins[0].joints[0], path="weights")))
    path = tmp_path / "morph.glb"
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    asset = io.read(path)
    shapes = [s for m in asset.meshes for s in m.blend_shapes]
    assert [s.name for s in shapes] == ["target_0"] and shapes[0].count > 0
    assert any("animates the weights of node" in r and "no morph targets; ignored" in r
               for r in asset.metadata["report"])


def test_a_skeleton_only_gltf_keeps_its_unanimated_joints(figure, tmp_path):
    """Joints are joints whether or not they are animated or skinned (a rig written from a BVH)."""
    rig = Asset(skeleton=figure.skeleton, animations=figure.animations, metadata={"name": "rig"})
    path = tmp_path / "rig.glb"
    io.write(rig, path)
    assert_valid(path)
    back = io.read(path)
    assert back.skeleton.names == figure.skeleton.names
    np.testing.assert_allclose(back.skeleton.rest_local, figure.skeleton.rest_local, atol=1e-6)


def test_a_second_life_bvh_round_trips_every_joint_through_glb(shared_assets, tmp_path):
    bvh = io.read(shared_assets / "bvh" / "qavimator_TPose.bvh")
    path = tmp_path / "tpose.glb"
    io.write(bvh, path)
    back = io.read(path)
    assert back.skeleton.joint_count == bvh.skeleton.joint_count
    assert set(back.skeleton.names) == set(bvh.skeleton.names)


def test_two_figures_with_separate_skins_survive_glb_and_usd(figure, tmp_path):
    """Two skins over separate hierarchies: both figures read, one glTF skin each on writing, UsdSkel agrees."""
    from rigs import two_figure_glb

    source = tmp_path / "two.glb"
    two_figure_glb(figure, source)
    asset = io.read(source)
    assert len(asset.skeleton.roots()) == 2 and len(asset.meshes) == 2
    out = tmp_path / "back.glb"
    io.write(asset, out)
    assert_valid(out)
    doc = pygltflib.GLTF2().load(str(out))
    assert len(doc.skins) == 2 and {n.skin for n in doc.nodes if n.mesh is not None} == {0, 1}
    ours = skin_asset(asset, 0)
    np.testing.assert_allclose(np.concatenate(skin_asset(io.read(out), 0), axis=1),
                               np.concatenate(ours, axis=1), atol=1e-6)
    first, second = ours
    assert np.abs((second - first)[..., 0] - 1.0).max() < 1e-6  # side by side, the same motion
    usd_path = tmp_path / "two.usda"
    io.write(asset, usd_path)
    assert validation_errors(usd_path) == []
    clip = asset.animations[0]
    baked = baked_points(usd_path, [float(c) for c in usd.time_codes(clip.times, clip.fps)])
    np.testing.assert_allclose(np.concatenate(list(baked.values()), axis=1), np.concatenate(ours, axis=1),
                               atol=1e-5)


def _morph_only_gltf(path: Path) -> np.ndarray:
    """A triangle with two morph targets, animated by a weights channel on its node; no skin, no joint
    (the shape of Khronos' SimpleMorph sample). Returns the expected points per key, (keys, 3, 3)."""
    base = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0.5, 0]], np.float32)
    deltas = np.array([[[0, 0, 0], [0, 0, 0], [-1, 0.5, 0]], [[0, 0, 0], [0, 0, 0], [0.5, 0.5, 0]]], np.float32)
    times = np.array([0, 1, 2, 3, 4], np.float32)
    weights = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0, 0]], np.float32)
    blob = (base.tobytes() + deltas[0].tobytes() + deltas[1].tobytes() + np.array([0, 1, 2], np.uint16).tobytes()
            + b"\0\0" + times.tobytes() + weights.tobytes())
    views = [(0, 36), (36, 36), (72, 36), (108, 6), (116, 20), (136, 40)]
    vec3 = dict(componentType=pygltflib.FLOAT, count=3, type="VEC3")
    doc = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0"), scene=0, scenes=[pygltflib.Scene(nodes=[0])],
        nodes=[pygltflib.Node(mesh=0, translation=[0, 0, 1])],
        meshes=[pygltflib.Mesh(weights=[0.5, 0.5], primitives=[pygltflib.Primitive(
            attributes=pygltflib.Attributes(POSITION=0), indices=3, targets=[{"POSITION": 1}, {"POSITION": 2}])])],
        buffers=[pygltflib.Buffer(byteLength=len(blob))],
        bufferViews=[pygltflib.BufferView(buffer=0, byteOffset=o, byteLength=n) for o, n in views],
        accessors=[pygltflib.Accessor(bufferView=0, min=[0, 0, 0], max=[1, 0.5, 0], **vec3),
                   pygltflib.Accessor(bufferView=1, min=[-1, 0, 0], max=[0, 0.5, 0], **vec3),
                   pygltflib.Accessor(bufferView=2, min=[0, 0, 0], max=[0.5, 0.5, 0], **vec3),
                   pygltflib.Accessor(bufferView=3, componentType=pygltflib.UNSIGNED_SHORT, count=3, type="SCALAR"),
                   pygltflib.Accessor(bufferView=4, componentType=pygltflib.FLOAT, count=5, type="SCALAR",
                                      min=[0.0], max=[4.0]),
                   pygltflib.Accessor(bufferView=5, componentType=pygltflib.FLOAT, count=10, type="SCALAR")],
        animations=[pygltflib.Animation(samplers=[pygltflib.AnimationSampler(input=4, output=5)],
                                        channels=[pygltflib.AnimationChannel(sampler=0, target=pygltflib.
                                                  AnimationChannelTarget(node=0, path="weights"))])])
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    return base + np.einsum("ks,svc->kvc", weights, deltas) + [0, 0, 1]


def test_a_morph_only_animation_without_a_skin_is_kept(tmp_path):
    """A weights channel on an unskinned mesh node used to be dropped with the clip (no skeleton to carry it);
    the node now becomes a one-joint rig, and glb, UsdSkel and our LBS all play the morph."""
    source = tmp_path / "morph.glb"
    expected = _morph_only_gltf(source)
    asset = io.read(source)
    assert len(asset.animations) == 1 and asset.animations[0].frame_count == 5
    assert np.abs(skin_asset(asset)[0] - expected).max() < 1e-6
    out = tmp_path / "back.glb"
    io.write(asset, out)
    assert_valid(out)
    assert np.abs(skin_asset(io.read(out))[0] - expected).max() < 1e-6
    usd_path = tmp_path / "morph.usda"
    io.write(asset, usd_path)
    assert validation_errors(usd_path) == []
    clip = asset.animations[0]
    baked = next(iter(baked_points(usd_path, [float(c) for c in usd.time_codes(clip.times, clip.fps)]).values()))
    assert np.abs(baked - expected).max() < 1e-5


def _split_per_node(doc: pygltflib.GLTF2, *, names: bool) -> None:
    """Rewrite the document's first animation as one animation per target node, as COLLADA2GLTF does."""
    anim = doc.animations[0]
    by_node: dict[int, list] = {}
    for ch in anim.channels:
        by_node.setdefault(ch.target.node, []).append(ch)
    split = []
    for node, channels in by_node.items():
        samplers = [anim.samplers[ch.sampler] for ch in channels]
        split.append(pygltflib.Animation(
            name=f"take_{node}" if names else None, samplers=samplers,
            channels=[pygltflib.AnimationChannel(sampler=k, target=ch.target) for k, ch in enumerate(channels)]))
    doc.animations = split


def test_unnamed_per_node_animations_are_one_clip(figure, tmp_path):
    """Khronos' CesiumMan (COLLADA2GLTF) keeps each joint's channels in an unnamed animation of its own;
    read as separate clips, converting it to USD bound a clip that moved the hip only. They are one clip
    now, deforming like the single-animation original; named takes stay separate clips."""
    doc, blob = gltf.to_document(figure)
    original = tmp_path / "one.glb"
    original.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    _split_per_node(doc, names=False)
    assert len(doc.animations) > 2
    split = tmp_path / "split.glb"
    split.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    asset = io.read(split)
    assert len(asset.animations) == 1
    np.testing.assert_allclose(np.concatenate(skin_asset(asset), axis=1),
                               np.concatenate(skin_asset(io.read(original)), axis=1), atol=1e-9)
    usd_path = tmp_path / "split.usda"
    io.write(asset, usd_path)
    clip = asset.animations[0]
    baked = baked_points(usd_path, [float(c) for c in usd.time_codes(clip.times, clip.fps)])
    np.testing.assert_allclose(np.concatenate(list(baked.values()), axis=1),
                               np.concatenate(skin_asset(asset), axis=1), atol=1e-5)
    doc, blob = gltf.to_document(figure)
    _split_per_node(doc, names=True)
    named = tmp_path / "named.glb"
    named.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    assert len(io.read(named).animations) == len(doc.animations)


def _append(doc: pygltflib.GLTF2, blob: bytes, array: np.ndarray, kind: str) -> tuple[bytes, int]:
    """Add a float32 accessor (at the end of the single buffer) and return the new blob and its index."""
    pad = b"\0" * (-len(blob) % 4)
    data = np.ascontiguousarray(array, np.float32).tobytes()
    doc.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob) + len(pad), byteLength=len(data)))
    width = {"VEC3": 3, "MAT4": 16}[kind]
    extra = {"min": array.min(axis=0).tolist(), "max": array.max(axis=0).tolist()} if kind == "VEC3" else {}
    doc.accessors.append(pygltflib.Accessor(bufferView=len(doc.bufferViews) - 1, componentType=pygltflib.FLOAT,
                                            count=array.size // width, type=kind, **extra))
    blob = blob + pad + data
    doc.buffers[0].byteLength = len(blob)
    return blob, len(doc.accessors) - 1


def test_a_second_skin_binding_the_same_joints_differently_deforms_by_its_own_matrices(figure, tmp_path):
    """Two skins over the same joints with different inverse bind matrices (a garment authored in its own
    space; RecursiveSkeletons): the model has one bind matrix per joint, and the reader used the last
    skin's for every mesh, so the first mesh deformed wrongly with no word. The second mesh now gets the
    geomBindTransform that turns the joints' bind into its own skin's (the first skin's binds are kept).
    Reference: the same garment with its points moved into the first skin's space instead."""
    offset = np.eye(4)
    offset[:3, 3] = [0.05, -0.02, 0.1]
    doc, blob = gltf.to_document(figure)
    node = next(n for n in doc.nodes if n.mesh is not None)
    skin = doc.skins[node.skin]
    ibm = gltf_accessor(doc, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).swapaxes(1, 2)
    points = gltf_accessor(doc, blob, doc.meshes[node.mesh].primitives[0].attributes.POSITION)

    blob_a, ibm_a = _append(doc, blob, (ibm @ offset).swapaxes(1, 2).reshape(-1, 16), "MAT4")
    doc.skins.append(pygltflib.Skin(joints=list(skin.joints), inverseBindMatrices=ibm_a, skeleton=skin.skeleton))
    doc.nodes.append(pygltflib.Node(name="garment", mesh=node.mesh, skin=len(doc.skins) - 1))
    doc.scenes[0].nodes.append(len(doc.nodes) - 1)
    own = tmp_path / "own_space.glb"
    own.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob_a))

    doc, blob = gltf.to_document(figure)
    node = next(n for n in doc.nodes if n.mesh is not None)
    moved = points @ offset[:3, :3].T + offset[:3, 3]
    blob_b, position = _append(doc, blob, moved, "VEC3")
    primitive = doc.meshes[node.mesh].primitives[0]
    garment = pygltflib.Mesh(name="garment", primitives=[pygltflib.Primitive(
        attributes=pygltflib.Attributes(POSITION=position, JOINTS_0=primitive.attributes.JOINTS_0,
                                        WEIGHTS_0=primitive.attributes.WEIGHTS_0), indices=primitive.indices)])
    doc.meshes.append(garment)
    doc.nodes.append(pygltflib.Node(name="garment", mesh=len(doc.meshes) - 1, skin=node.skin))
    doc.scenes[0].nodes.append(len(doc.nodes) - 1)
    shared = tmp_path / "shared_space.glb"
    shared.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob_b))

    got, want = io.read(own), io.read(shared)
    assert not any("deforms approximately" in r for r in got.metadata["report"])
    np.testing.assert_allclose(np.concatenate(skin_asset(got), axis=1), np.concatenate(skin_asset(want), axis=1),
                               atol=1e-5)
    np.testing.assert_allclose(skin_asset(got)[0], skin_asset(io.read(tmp_path / "shared_space.glb"))[0],
                               atol=1e-9)
    usd_path = tmp_path / "own_space.usda"
    io.write(got, usd_path)
    assert validation_errors(usd_path) == []
    clip = got.animations[0]
    baked = baked_points(usd_path, [float(c) for c in usd.time_codes(clip.times, clip.fps)])
    np.testing.assert_allclose(np.concatenate(list(baked.values()), axis=1),
                               np.concatenate(skin_asset(got), axis=1), atol=1e-5)


def gltf_accessor(doc: pygltflib.GLTF2, blob: bytes, index: int) -> np.ndarray:
    """A float32 accessor of a document written by the toolkit (tightly packed), as (count, width)."""
    accessor = doc.accessors[index]
    view = doc.bufferViews[accessor.bufferView]
    width = {"VEC3": 3, "MAT4": 16}[accessor.type]
    start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    return np.frombuffer(blob, np.float32, accessor.count * width, start).reshape(accessor.count, width).astype(float)


def test_a_clip_without_extras_fps_keeps_the_frame_rate_of_its_keys(tmp_path, figure):
    """Blender's exporter writes a 24 fps scene's keys at k/24 s, no ``extras.fps``, and different keys per
    channel (or STEP): the reader resampled such clips at 25 fps, between the file's own samples."""
    import dataclasses

    clip24 = dataclasses.replace(figure.animations[0], fps=24.0,
                                 times=np.arange(figure.animations[0].frame_count) / 24.0)
    doc, blob = gltf.to_document(Asset(skeleton=figure.skeleton, meshes=figure.meshes, skins=figure.skins,
                                       animations=(clip24,)))
    doc.animations[0].extras = {}
    doc.animations[0].samplers[0].interpolation = "STEP"  # the channels no longer share one LINEAR key set
    doc.buffers[0].uri = "s.bin"
    (tmp_path / "s.bin").write_bytes(blob)
    (tmp_path / "s.gltf").write_bytes(gltf._json_bytes(doc))
    clip = io.read(tmp_path / "s.gltf").animations[0]
    assert clip.fps == 24.0 and clip.frame_count == clip24.frame_count
    assert np.allclose(clip.times, clip24.times)
    j = figure.skeleton.index(doc.nodes[doc.animations[0].channels[1].target.node].name)
    assert np.allclose(np.abs(np.sum(clip.rotations[:, j] * clip24.rotations[:, j], axis=-1)), 1.0, atol=1e-6)
    assert gltf.key_rate([np.array([0.0, 0.4, 1.0])]) == 25.0  # on the default grid: unchanged
    assert gltf.key_rate([np.array([0.0, 1 / 30, 0.5])]) == 30.0
    assert gltf.key_rate([np.array([0.0, 0.0123])]) == 25.0  # on no common grid: the default


@pytest.mark.parametrize("name", ["empty.glb", "empty.gltf"])
def test_an_asset_without_data_writes_a_valid_gltf(tmp_path, name):
    """Nothing to store (a USD stage of placeholders, as OpenUSD's populate.usda): no buffer at all. A
    buffer of byteLength 0 was written, which the Khronos validator reports as VALUE_NOT_IN_RANGE."""
    from toolkit.model import Asset

    path = tmp_path / name
    io.write(Asset(), path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no .bin beside a .gltf either
    assert "buffers" not in json.loads(path.read_bytes()[20:] if name.endswith(".glb") else path.read_bytes()
                                       .decode())
    assert_valid(path)
    back = io.read(path)
    assert back.meshes == () and back.skeleton is None


def test_triangle_strips_and_fans_are_read_as_triangles(tmp_path):
    """TRIANGLE_STRIP (mode 5) and TRIANGLE_FAN (mode 6) primitives, as in Khronos' MeshPrimitiveModes sample,
    were skipped like points and lines, and a mesh made only of them was refused ("no triangle primitives").
    They are triangles by the glTF spec: a strip alternates the winding of every other triangle (3.7.2.1), a
    strip's repeated index (joining two runs) only makes degenerate triangles, which are dropped."""
    points = np.array([[0, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0], [2, 0, 0], [2, 1, 0]], np.float32)
    strip = np.array([0, 1, 2, 3, 3, 4, 5], np.uint16)       # (0,1,2) (1,3,2), 2 degenerate, (3,4,5)
    fan = np.array([2, 3, 5, 4], np.uint16)                  # (3,5,2) (5,4,2)
    blob = points.tobytes() + strip.tobytes() + b"\0\0" + fan.tobytes()
    doc = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0"), scene=0, scenes=[pygltflib.Scene(nodes=[0])],
        nodes=[pygltflib.Node(mesh=0)],
        meshes=[pygltflib.Mesh(primitives=[
            pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=0), indices=1, mode=5),
            pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=0), indices=2, mode=6)])],
        buffers=[pygltflib.Buffer(byteLength=len(blob))],
        bufferViews=[pygltflib.BufferView(buffer=0, byteOffset=0, byteLength=72, target=pygltflib.ARRAY_BUFFER),
                     pygltflib.BufferView(buffer=0, byteOffset=72, byteLength=24,
                                          target=pygltflib.ELEMENT_ARRAY_BUFFER)],
        accessors=[pygltflib.Accessor(bufferView=0, componentType=pygltflib.FLOAT, count=6, type="VEC3",
                                      min=[0, 0, 0], max=[2, 1, 0]),
                   pygltflib.Accessor(bufferView=1, componentType=pygltflib.UNSIGNED_SHORT, count=7, type="SCALAR"),
                   pygltflib.Accessor(bufferView=1, byteOffset=16, componentType=pygltflib.UNSIGNED_SHORT, count=4,
                                      type="SCALAR")])
    source = tmp_path / "modes.glb"
    source.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    assert_valid(source)
    mesh = io.read(source).meshes[0]
    def winding(face):  # the same triangle, same winding, from its smallest index
        k = face.index(min(face))
        return face[k:] + face[:k]
    expected = [(0, 1, 2), (1, 3, 2), (3, 4, 5), (3, 5, 2), (5, 4, 2)]
    got = [tuple(int(np.flatnonzero((points == mesh.points[v]).all(axis=1))[0]) for v in face) for face in mesh.faces]
    assert sorted(map(winding, got)) == sorted(map(winding, expected))
    out = tmp_path / "back.glb"
    io.write(io.read(source), out)
    assert_valid(out)


def _two_joint_clip(path: Path, points: np.ndarray, bind1: np.ndarray, j1: dict, channel: str,
                    values: np.ndarray) -> Path:
    """A .glb of three points, the first two bound to joint j1 (bind matrix ``bind1``, node properties ``j1``),
    the third to its parent j0 at the origin, and one clip animating j1's ``channel`` with ``values`` at 0 and 1 s."""
    joints = np.array([[1, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]], np.uint16)
    weights = np.array([[1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]], np.float32)
    ibm = np.stack([np.eye(4), np.linalg.inv(bind1)]).astype(np.float32)
    times = np.array([0, 1], np.float32)
    values = np.asarray(values, np.float32)
    parts = [points, joints, weights, ibm.transpose(0, 2, 1), times, values]   # matrices column-major
    blob, views = b"", []
    for part in parts:
        views.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=part.nbytes))
        blob += np.ascontiguousarray(part).tobytes()
    doc = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0"), scene=0, scenes=[pygltflib.Scene(nodes=[0, 2])],
        nodes=[pygltflib.Node(name="j0", children=[1]), pygltflib.Node(name="j1", **j1),
               pygltflib.Node(name="mesh", mesh=0, skin=0)],
        skins=[pygltflib.Skin(joints=[0, 1], inverseBindMatrices=3)],
        meshes=[pygltflib.Mesh(primitives=[pygltflib.Primitive(
            attributes=pygltflib.Attributes(POSITION=0, JOINTS_0=1, WEIGHTS_0=2))])],
        buffers=[pygltflib.Buffer(byteLength=len(blob))], bufferViews=views,
        accessors=[pygltflib.Accessor(bufferView=0, componentType=pygltflib.FLOAT, count=3, type="VEC3",
                                      min=points.min(0).tolist(), max=points.max(0).tolist()),
                   pygltflib.Accessor(bufferView=1, componentType=pygltflib.UNSIGNED_SHORT, count=3, type="VEC4"),
                   pygltflib.Accessor(bufferView=2, componentType=pygltflib.FLOAT, count=3, type="VEC4"),
                   pygltflib.Accessor(bufferView=3, componentType=pygltflib.FLOAT, count=2, type="MAT4"),
                   pygltflib.Accessor(bufferView=4, componentType=pygltflib.FLOAT, count=2, type="SCALAR",
                                      min=[0.0], max=[1.0]),
                   pygltflib.Accessor(bufferView=5, componentType=pygltflib.FLOAT, count=2,
                                      type=f"VEC{values.shape[1]}")],
        animations=[pygltflib.Animation(name="clip", samplers=[pygltflib.AnimationSampler(input=4, output=5)],
                                        channels=[pygltflib.AnimationChannel(sampler=0, target=pygltflib.
                                                  AnimationChannelTarget(node=1, path=channel))])])
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    return path


def test_an_animated_joint_with_a_negative_scale_keeps_its_mirror(tmp_path):
    """A joint node with a negative scale (a mirrored limb) and an animated rotation: the clip's unanimated
    scale came from decomposing the node's matrix, which puts the reflection on another axis (scale
    (-1, 1, 1) with the rotation turned 180 degrees, the same matrix); the file's own rotation keys then met
    that scale and mirrored the joint the wrong way (57 m off on a Fox with one mirrored leg). The node's
    own scale is kept now. Reference: the glTF spec's skinning by hand for a point bound to the joint."""
    half = np.sqrt(0.5)
    points = np.array([[1, 2, 0], [0.5, 1.5, 0.2], [0, 0, 0]], np.float32)
    rest1 = np.diag([1.0, -1.0, 1.0, 1.0])
    rest1[1, 3] = 1.0                                        # T(0, 1, 0) S(1, -1, 1)
    rotations = np.array([[0, 0, 0, 1], [0, 0, half, half]], np.float32)
    source = _two_joint_clip(tmp_path / "mirrored.glb", points, rest1,
                             {"translation": [0, 1, 0], "scale": [1, -1, 1]}, "rotation", rotations)
    turned = np.array([[0, -1, 0, 0], [1, 0, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1.0]]) @ np.diag([1.0, -1.0, 1.0, 1.0])
    h = np.c_[points, np.ones(3)]
    ibm1 = np.linalg.inv(rest1).astype(np.float32)
    expected = np.stack([h @ (rest1 @ ibm1).T, h @ (turned @ ibm1).T])[:, :2, :3]   # the two bound points
    assert np.allclose(expected[1, 0], [-1, 2, 0])
    asset = io.read(source)
    clip = asset.animations[0]
    at = [int(np.argmin(np.abs(clip.times - t))) for t in (0.0, 1.0)]
    np.testing.assert_allclose(skin_asset(asset)[0][at][:, :2], expected, atol=1e-6)
    out = tmp_path / "back.glb"
    io.write(asset, out)
    assert_valid(out)
    back = io.read(out)
    np.testing.assert_allclose(skin_asset(back)[0][at][:, :2], expected, atol=1e-6)
    usd_path = tmp_path / "mirrored.usda"
    io.write(asset, usd_path)
    baked = next(iter(baked_points(usd_path, [float(c) for c in usd.time_codes(clip.times, clip.fps)]).values()))
    np.testing.assert_allclose(baked[at][:, :2], expected, atol=1e-5)


def test_a_rotation_channel_with_vec3_outputs_is_a_read_error_naming_it(figure, tmp_path):
    """A rotation channel whose sampler outputs VEC3 values (a translation accessor, as a hand-edited or
    broken exporter file has; the Khronos validator's ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT) failed
    as 'malformed gltf file (ValueError: could not broadcast ...)'; it names the channel and what it needs."""
    doc, blob = gltf.to_document(figure)
    anim = doc.animations[0]
    rotation = next(ch for ch in anim.channels if ch.target.path == "rotation")
    keys = doc.accessors[anim.samplers[rotation.sampler].input].count
    blob, vec3 = _append(doc, blob, np.zeros((keys, 3)), "VEC3")
    anim.samplers[rotation.sampler].output = vec3
    path = tmp_path / "vec3.glb"
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    with pytest.raises(ReadError, match=r"animations\[0\].*animates rotation.*3 components.*VEC4") as info:
        io.read(path)
    assert "malformed" not in str(info.value)


def test_a_joint_growing_from_zero_scale_keeps_its_rest_rotation(tmp_path):
    """A joint at scale 0 (hidden) whose scale channel grows it back, a pop-in effect, with a rest rotation of
    its own and no rotation channel: the rotation came from decomposing the node's singular matrix, which
    loses it, so the grown part came back turned (4.7 m off on a Fox foot). The node's own rotation is kept."""
    half = np.sqrt(0.5)
    points = np.array([[0.5, 1.5, 0.0], [0.0, 2.0, 0.3], [0.0, 0.0, 0.0]], np.float32)
    bind1 = np.array([[0, -1, 0, 0], [1, 0, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1.0]])   # T(0, 1, 0) Rz(90)
    scales = np.array([[0, 0, 0], [1, 1, 1]], np.float32)
    source = _two_joint_clip(tmp_path / "grow.glb", points, bind1,
                             {"translation": [0, 1, 0], "rotation": [0, 0, half, half], "scale": [0, 0, 0]},
                             "scale", scales)
    asset = io.read(source)
    clip = asset.animations[0]
    at = [int(np.argmin(np.abs(clip.times - t))) for t in (0.0, 1.0)]
    posed = skin_asset(asset)[0][at][:, :2]
    np.testing.assert_allclose(posed[0], [[0, 1, 0], [0, 1, 0]], atol=1e-6)   # collapsed onto the joint
    np.testing.assert_allclose(posed[1], points[:2], atol=1e-6)                # grown back into the bind pose
    out = tmp_path / "back.glb"
    io.write(asset, out)
    assert_valid(out)
    np.testing.assert_allclose(skin_asset(io.read(out))[0][at][:, :2], posed, atol=1e-6)


def test_vertices_without_weight_are_refused_naming_the_mesh_and_the_repair(figure, tmp_path):
    """A glTF whose skinned vertices have all-zero weights (invalid, but some exporters write them) failed with
    only 'vertices [...] have no positive weight to normalize', naming neither the mesh nor a way out; it names
    the mesh and points at `toolkit validate --fix`, which gives such a vertex to its first listed joint."""
    doc, blob = gltf.to_document(figure)
    primitive = doc.meshes[0].primitives[0]
    accessor = doc.accessors[primitive.attributes.WEIGHTS_0]
    view = doc.bufferViews[accessor.bufferView]
    start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    assert accessor.componentType == pygltflib.FLOAT and accessor.type == "VEC4"
    blob = blob[:start] + bytes(3 * 16) + blob[start + 3 * 16:]          # vertices 0..2 weigh nothing
    path = tmp_path / "unweighted.glb"
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), blob))
    with pytest.raises(ToolkitError, match=r"meshes\[0\]: vertices \[0, 1, 2\] \(3 in all\) have no positive "
                                           r"weight.*toolkit validate FILE --fix OUT"):
        io.read(path)
