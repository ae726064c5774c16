"""Reading Draco-compressed glTF (KHR_draco_mesh_compression): copies of the bundled skinned fixture compressed at
test time by glTF-Transform (tests/node/draco.mjs), and files built here with DracoPy's encoder."""
import json
import struct
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from conftest import FIXTURES
from gltf_draco import compress
from gltf_validator import assert_valid
from usd_reference import validation_errors
from toolkit import io
from toolkit.cli import main
from toolkit.errors import ReadError
from toolkit.io import gltf

DracoPy = pytest.importorskip("DracoPy", reason='the Draco decoder is an extra: pip install "toolkit[draco]"')
EXT = "KHR_draco_mesh_compression"


@pytest.fixture(scope="module")
def compressed(tmp_path_factory):
    """The skinned, animated fixture with every primitive Draco-compressed, and the original read."""
    path = compress(FIXTURES / "humanoid-wave.glb", tmp_path_factory.mktemp("draco") / "wave-draco.glb")
    return path, io.read(FIXTURES / "humanoid-wave.glb")


def _split(path):
    data = path.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + length]), data[20 + length + 8:]


def _join(doc, blob, path):
    path.write_bytes(gltf.glb_bytes(json.dumps(doc).encode(), blob))
    return path


def _dense(skin, joints):
    weights = np.zeros((skin.weights.shape[0], joints))
    np.add.at(weights, (np.arange(weights.shape[0])[:, None], skin.joint_indices), skin.weights)
    return weights


def _triangles(faces):
    """Faces as a set of triangles, each rotated to start at its smallest index (winding kept)."""
    start = np.argmin(faces, axis=1)
    rolled = np.take_along_axis(faces, (start[:, None] + np.arange(3)) % 3, axis=1)
    return set(map(tuple, rolled.tolist()))


def test_gltf_transform_draco_file_reads_as_the_original(compressed):
    path, original = compressed
    doc, _ = _split(path)
    assert EXT in doc["extensionsRequired"] and all(EXT in p["extensions"] for p in doc["meshes"][0]["primitives"])
    asset = io.read(path)
    mesh, ref = asset.meshes[0], original.meshes[0]
    assert mesh.vertex_count == ref.vertex_count and mesh.faces.shape == ref.faces.shape
    # Draco reorders the vertices: match each to the original's by position, uv and normal.
    distance, match = cKDTree(np.hstack([ref.points, ref.uvs, ref.normals])).query(
        np.hstack([mesh.points, mesh.uvs, mesh.normals]))
    assert np.unique(match).size == ref.vertex_count
    extent = np.ptp(ref.points, axis=0).max()
    assert np.abs(mesh.points - ref.points[match]).max() <= extent / (2 ** 14 - 1)  # 14-bit positions
    assert np.abs(mesh.uvs - ref.uvs[match]).max() <= 1.0 / (2 ** 12 - 1)  # 12-bit texture coordinates
    assert np.abs(mesh.normals - ref.normals[match]).max() < 0.01  # 10-bit octahedral normals
    assert _triangles(match[mesh.faces]) == _triangles(ref.faces)
    assert mesh.group_names == ref.group_names
    groups = {tuple(sorted(tri)): g for tri, g in zip(ref.faces.tolist(), ref.face_groups)}
    assert all(groups[tuple(sorted(tri))] == g for tri, g in zip(match[mesh.faces].tolist(), mesh.face_groups))
    # Skinning: the same joints influence each vertex, the weights within 12-bit quantization.
    assert asset.skeleton.names == original.skeleton.names
    joints = len(asset.skeleton.names)
    weights, ref_weights = _dense(asset.skins[0], joints), _dense(original.skins[0], joints)[match]
    assert np.array_equal(weights > 0, ref_weights > 0)
    assert np.abs(weights - ref_weights).max() <= 1.0 / (2 ** 12 - 1)
    assert np.allclose(asset.skeleton.rest_local, original.skeleton.rest_local)
    assert len(asset.animations) == len(original.animations) == 1
    assert np.array_equal(asset.animations[0].rotations, original.animations[0].rotations)


def test_convert_a_draco_file_to_valid_glb_and_usd(compressed, tmp_path, capsys):
    path, original = compressed
    for name in ("out.glb", "out.usda"):
        assert main(["convert", str(path), "-o", str(tmp_path / name)]) == 0, capsys.readouterr().err
    assert_valid(tmp_path / "out.glb")
    assert validation_errors(tmp_path / "out.usda") == []
    for name in ("out.glb", "out.usda"):
        back = io.read(tmp_path / name)
        assert back.meshes[0].vertex_count == original.meshes[0].vertex_count
        assert back.skeleton.names == original.skeleton.names


@pytest.mark.parametrize("damage", ["magic", "noise", "truncated"])
def test_a_corrupt_draco_buffer_is_one_line_and_exit_2(compressed, tmp_path, capsys, damage):
    path, _ = compressed
    doc, blob = _split(path)
    view = doc["bufferViews"][doc["meshes"][0]["primitives"][3]["extensions"][EXT]["bufferView"]]
    start, length = view.get("byteOffset", 0), view["byteLength"]
    blob = bytearray(blob)
    if damage == "magic":
        blob[start] ^= 0xFF
    elif damage == "noise":
        blob[start + 8:start + length] = np.random.default_rng(0).integers(0, 256, length - 8, np.uint8).tobytes()
    else:
        blob[start + length // 2:start + length] = bytes(length - length // 2)
    bad = _join(doc, bytes(blob), tmp_path / "bad.glb")
    with pytest.raises(ReadError, match=r"meshes\[0\]\.primitives\[3\]"):
        io.read(bad)
    assert main(["convert", str(bad), "-o", str(tmp_path / "out.glb")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.glb" in err and "primitives[3]" in err and "Traceback" not in err
    assert not (tmp_path / "out.glb").exists()


def test_decoded_counts_must_match_the_accessors(compressed, tmp_path):
    path, _ = compressed
    doc, blob = _split(path)
    prim = doc["meshes"][0]["primitives"][2]
    doc["accessors"][prim["attributes"]["WEIGHTS_0"]]["count"] += 1
    with pytest.raises(ReadError, match=r"primitives\[2\].*WEIGHTS_0 .*accessor \d+ declares"):
        io.read(_join(doc, blob, tmp_path / "count.glb"))
    doc, blob = _split(path)
    doc["accessors"][doc["meshes"][0]["primitives"][0]["indices"]]["count"] -= 3
    with pytest.raises(ReadError, match=r"primitives\[0\].*Draco header declares (\d+) triangles, the indices "
                                        r"accessor (?!\1)\d+"):
        io.read(_join(doc, blob, tmp_path / "indices.glb"))
    doc, blob = _split(path)
    prim = doc["meshes"][0]["primitives"][5]
    prim["targets"] = [{"POSITION": prim["attributes"]["NORMAL"]}]
    with pytest.raises(ReadError, match=r"primitives\[5\].*morph targets is supported only with Draco.s "
                                        r"sequential encoding"):
        io.read(_join(doc, blob, tmp_path / "targets.glb"))
    doc, blob = _split(path)
    doc["meshes"][0]["primitives"][1]["extensions"][EXT]["attributes"]["JOINTS_0"] = 17
    with pytest.raises(ReadError, match=r"primitives\[1\].*JOINTS_0: the Draco data has no attribute with id 17"):
        io.read(_join(doc, blob, tmp_path / "id.glb"))


def test_a_header_promising_more_than_the_accessors_is_refused_before_decoding(compressed, tmp_path,
                                                                               monkeypatch):
    path, _ = compressed
    doc, blob = _split(path)
    for index in doc["meshes"][0]["primitives"][4]["attributes"].values():
        doc["accessors"][index]["count"] = 3
    bad = _join(doc, blob, tmp_path / "few.glb")
    view = doc["bufferViews"][doc["meshes"][0]["primitives"][4]["extensions"][EXT]["bufferView"]]
    refused = blob[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]]
    decode = DracoPy.decode

    def must_not_decode(data):
        assert data != refused, "decoded a buffer whose header promises more vertices than the accessors declare"
        return decode(data)

    monkeypatch.setattr(DracoPy, "decode", must_not_decode)
    with pytest.raises(ReadError, match=r"primitives\[4\].*Draco header declares \d+ vertices, the accessors 3"):
        io.read(bad)


def test_without_dracopy_the_error_says_how_to_install(compressed, tmp_path, monkeypatch, capsys):
    path, _ = compressed
    monkeypatch.setitem(sys.modules, "DracoPy", None)  # `import DracoPy` raises ImportError
    with pytest.raises(ReadError, match=r'wave-draco\.glb: .*DracoPy.*pip install "toolkit\[draco\]"'):
        io.read(path)
    assert main(["convert", str(path), "-o", str(tmp_path / "out.glb")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'pip install "toolkit[draco]"' in err


def _skinned_quad_glb(path, *, draco, fallback=False, index_component=5125, float_weights=None,
                      target=None, preserve_order=True):
    """Two triangles skinned to two joints: JOINTS_0 unsigned short, WEIGHTS_0 normalized unsigned byte; the
    primitive Draco-compressed by DracoPy's encoder (generic attributes by unique id) or stored plainly, or
    both (``fallback``: the extension used, not required, the accessors holding the uncompressed data too)."""
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    joints = np.array([[0, 1, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]], np.uint16)
    weights = np.array([[255, 0, 0, 0], [128, 127, 0, 0], [200, 55, 0, 0], [255, 0, 0, 0]], np.uint8)
    if float_weights is not None:
        weights = np.asarray(float_weights, np.float32)
    ibm = np.tile(np.eye(4, dtype=np.float32).ravel(), 2).copy()
    ibm[16 + 13] = -1.0  # joint 1 at y = 1 (column-major translation)
    views, accessors, blob = [], [], b""

    def view(data):
        nonlocal blob
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        blob += data + b"\0" * (-len(data) % 4)
        return len(views) - 1

    def accessor(array, component, kind, **extra):
        entry = {"componentType": component, "count": len(array), "type": kind, **extra}
        if not draco or fallback:
            entry["bufferView"] = view(np.ascontiguousarray(array).tobytes())
        accessors.append(entry)
        return len(accessors) - 1

    attributes = {"POSITION": accessor(points, 5126, "VEC3", min=[0, 0, 0], max=[1, 1, 0]),
                  "JOINTS_0": accessor(joints, 5123, "VEC4"),
                  "WEIGHTS_0": (accessor(weights, 5121, "VEC4", normalized=True) if float_weights is None
                                else accessor(weights, 5126, "VEC4"))}
    primitive = {"attributes": attributes, "indices": accessor(faces.reshape(-1), index_component, "SCALAR")}
    if target is not None:   # a morph target, never compressed by the extension: in the original vertex order
        offsets = np.asarray(target, np.float32)
        entry = {"bufferView": view(offsets.tobytes()), "componentType": 5126, "count": 4, "type": "VEC3",
                 "min": offsets.min(axis=0).tolist(), "max": offsets.max(axis=0).tolist()}
        accessors.append(entry)
        primitive["targets"] = [{"POSITION": len(accessors) - 1}]
    if draco:
        data = DracoPy.encode(points, faces, quantization_bits=16, preserve_order=preserve_order,
                              generic_attributes={7: joints, 9: weights})
        position = DracoPy.decode(data).get_attribute_by_type(DracoPy.AttributeType.POSITION)["unique_id"]
        primitive["extensions"] = {EXT: {"bufferView": view(data),
                                         "attributes": {"POSITION": position, "JOINTS_0": 7, "WEIGHTS_0": 9}}}
    ibm_accessor = len(accessors)
    accessors.append({"bufferView": view(ibm.tobytes()), "componentType": 5126, "count": 2, "type": "MAT4"})
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 2]}],
           "nodes": [{"name": "root", "children": [1]}, {"name": "tip", "translation": [0, 1, 0]},
                     {"name": "quad", "mesh": 0, "skin": 0}],
           "skins": [{"joints": [0, 1], "inverseBindMatrices": ibm_accessor}],
           "meshes": [{"primitives": [primitive]}], "accessors": accessors, "bufferViews": views,
           "buffers": [{"byteLength": len(blob)}]}
    if draco:
        doc["extensionsUsed"] = [EXT]
        if not fallback:
            doc["extensionsRequired"] = [EXT]
    path.write_bytes(gltf.glb_bytes(json.dumps(doc).encode(), blob))
    return path


def test_dracopy_encoded_generic_attributes_decode_as_their_accessors_declare(tmp_path):
    plain = gltf.read(_skinned_quad_glb(tmp_path / "plain.glb", draco=False), strict=True)
    packed = gltf.read(_skinned_quad_glb(tmp_path / "draco.glb", draco=True), strict=True)  # weights scaled by 255
    assert np.abs(packed.meshes[0].points - plain.meshes[0].points).max() < 1e-4
    assert np.array_equal(packed.meshes[0].faces, plain.meshes[0].faces)
    assert np.array_equal(packed.skins[0].joint_indices, plain.skins[0].joint_indices)
    assert np.array_equal(packed.skins[0].weights, plain.skins[0].weights)
    assert np.allclose(plain.skins[0].weights.sum(axis=1), 1.0)


def test_decoded_draco_indices_must_be_unsigned_as_any_others(tmp_path):
    path = _skinned_quad_glb(tmp_path / "signed.glb", draco=True, index_component=5122)   # SHORT
    with pytest.raises(ReadError, match=r"accessors\[3\]: indices must be unsigned integers, not componentType 5122"):
        gltf.read(path)


def test_an_optional_draco_extension_reads_the_fallback_without_dracopy(tmp_path, monkeypatch):
    path = _skinned_quad_glb(tmp_path / "both.glb", draco=True, fallback=True)
    calls, decode = [], DracoPy.decode
    monkeypatch.setattr(DracoPy, "decode", lambda data: calls.append(len(data)) or decode(data))
    decoded = gltf.read(path, strict=True)
    assert len(calls) == 1  # with DracoPy the compressed data is read
    monkeypatch.setitem(sys.modules, "DracoPy", None)
    fallback = gltf.read(path, strict=True)
    assert np.abs(decoded.meshes[0].points - fallback.meshes[0].points).max() < 1e-4
    assert np.array_equal(decoded.skins[0].joint_indices, fallback.skins[0].joint_indices)
    assert np.array_equal(decoded.skins[0].weights, fallback.skins[0].weights)
    with pytest.raises(ReadError, match="toolkit\\[draco\\]"):
        gltf.read(_skinned_quad_glb(tmp_path / "required.glb", draco=True))


def test_draco_quantized_weights_are_renormalized_and_validate_passes(tmp_path, capsys):
    """Blender's Draco export quantizes weights to 12 bits, so rows that summed to 1 decode to 1.00012: a
    compression loss, which Blender's armature deform normalizes away. Read, they sum to 1, and `validate`
    does not call Blender's default Draco output a SKIN_WEIGHT_SUM error; a truly wrong row is still one."""
    exact = np.array([[1, 0, 0, 0], [0.3, 0.7, 0, 0], [0.123456, 0.876544, 0, 0], [1, 0, 0, 0]])
    quantized = np.round(exact * 4095) / 4095 + np.array([0, 0.0001, 0.00012, 0])[:, None] * [1, 0, 0, 0]
    assert np.abs(quantized.sum(axis=1) - 1).max() > 1e-4  # as Blender's 12-bit file decodes
    path = _skinned_quad_glb(tmp_path / "quantized.glb", draco=True, float_weights=quantized)
    for strict in (False, True):
        skin = gltf.read(path, strict=strict).skins[0]
        assert np.abs(skin.weights.sum(axis=1) - 1).max() < 1e-6
        assert np.abs(np.sort(skin.weights, axis=1) - np.sort(exact[:, :2], axis=1)).max() < 3e-4
    assert main(["validate", str(path)]) == 0, capsys.readouterr().out
    wrong = quantized.copy()
    wrong[1, 1] = 0.9   # sums to 1.2: not quantization, still reported
    bad = _skinned_quad_glb(tmp_path / "wrong.glb", draco=True, float_weights=wrong)
    capsys.readouterr()
    assert main(["validate", str(bad)]) == 1
    assert "SKIN_WEIGHT_SUM" in capsys.readouterr().out


def test_a_draco_primitive_with_morph_targets_reads_when_its_encoding_keeps_the_vertex_order(tmp_path):
    """Blender's Draco export of a mesh with shape keys uses Draco's sequential encoding, which keeps the
    vertex order the uncompressed targets rely on; it used to be refused. Edgebreaker still is."""
    offsets = np.array([[0, 0, 0], [0, 0, 0.5], [0, 0, 1], [0, 0, 0]])
    plain = gltf.read(_skinned_quad_glb(tmp_path / "plain.glb", draco=False, target=offsets))
    packed = gltf.read(_skinned_quad_glb(tmp_path / "seq.glb", draco=True, target=offsets))
    assert np.abs(packed.meshes[0].points - plain.meshes[0].points).max() < 1e-4
    assert np.abs(packed.meshes[0].blend_shapes[0].offsets - plain.meshes[0].blend_shapes[0].offsets).max() < 1e-6
    with pytest.raises(ReadError, match="morph targets is supported only with Draco's sequential encoding"):
        gltf.read(_skinned_quad_glb(tmp_path / "eb.glb", draco=True, target=offsets, preserve_order=False))
