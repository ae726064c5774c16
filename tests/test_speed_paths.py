"""The fast paths of issue 16 give the same results as the plain ones: lazy CLI, lazy formats,
chunked bakes (USD saved chunk by chunk, streamed .npz), scipy-free weight compaction."""
import argparse
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, strategies as st

from conftest import FIXTURES
from toolkit import io
from toolkit.cli import COMMANDS, build_parser, main
from toolkit.io.usd import bake_points as usd_bake, time_codes
from toolkit.errors import ValidationError
from toolkit.model import Asset, Skin
from toolkit.ops.lbs import bake_skinning, skin_asset, skin_point_chunks, skin_points
from toolkit.ops.resample import sample_animation
from toolkit.ops.weights import compact_influences


def _imports_after(code: str) -> set[str]:
    probe = code + "\nimport sys; print(' '.join(sorted(sys.modules)))"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(result.stdout.split())


@pytest.mark.parametrize("argv", [["skeleton"], ["--help"], ["skeleton", "--json"]])
def test_light_commands_import_no_heavy_library(argv):
    loaded = _imports_after(f"from toolkit.cli import main\ntry:\n    main({argv!r})\nexcept SystemExit:\n    pass")
    heavy = {"numpy", "pxr", "pygltflib", "scipy", "pyvista", "cv2"} & {m.split(".")[0] for m in loaded}
    assert not heavy
    assert "toolkit.cli.convert" not in loaded and "toolkit.cli.validate" not in loaded


def test_cli_sets_numpy_huge_pages_off_and_one_blas_thread_before_numpy_is_imported():
    code = ("import os, sys\nos.environ.pop('NUMPY_MADVISE_HUGEPAGE', None)\nos.environ.pop('OPENBLAS_NUM_THREADS', None)\n"
            "import toolkit.cli\nassert 'numpy' not in sys.modules\nimport numpy\n"
            "print(os.environ['NUMPY_MADVISE_HUGEPAGE'], numpy._core.multiarray._get_madvise_hugepage(), "
            "os.environ['OPENBLAS_NUM_THREADS'])")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["0", "False", "1"]
    kept = subprocess.run([sys.executable, "-c", "import os, toolkit.cli; print(os.environ['NUMPY_MADVISE_HUGEPAGE'])"],
                          capture_output=True, text=True, check=True, env={**os.environ, "NUMPY_MADVISE_HUGEPAGE": "1"})
    assert kept.stdout.strip() == "1"   # a user's own setting wins


def test_bake_points_without_motion_loads_no_motion_or_poser_module():
    loaded = _imports_after("from toolkit.cli import build_parser\nbuild_parser(only='bake-points')")
    assert "toolkit.cli.bake_points" in loaded
    assert not {"toolkit.pipeline", "toolkit.io.poser", "toolkit.ops.retarget"} & loaded


def test_reading_a_glb_loads_only_the_gltf_module():
    loaded = _imports_after(f"from toolkit import io\nio.read({str(FIXTURES / 'humanoid-wave.glb')!r})")
    assert "toolkit.io.gltf" in loaded
    assert not {"toolkit.io.usd", "toolkit.io.poser", "pxr", "scipy"} & loaded


def test_static_help_table_matches_the_modules(capsys):
    parser = build_parser()   # every module, as before
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {choice.dest: choice.help for choice in sub._choices_actions}
    assert helps == {name: text for name, (_, text) in COMMANDS.items()}
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in COMMANDS)
    assert main(["-q", "convert", "--help"]) == 0 and "--max-influences" in capsys.readouterr().out


def _short_figure(frames: int = 40):
    asset = io.read(FIXTURES / "humanoid-wave.glb")
    clip = asset.animations[0]
    return Asset(skeleton=asset.skeleton, meshes=asset.meshes, skins=asset.skins,
                 animations=(sample_animation(clip, clip.times[:frames]),), metadata=asset.metadata)


def test_chunked_kernel_equals_the_whole_product():
    asset = _short_figure(23)
    times, skinning = bake_skinning(asset)
    mesh, skin = asset.meshes[0], asset.skins[0]
    whole = skin_points(mesh.points, skin, skinning, dtype=np.float32)
    parts = [(p.copy(), b.copy()) for p, b in skin_point_chunks(mesh.points, skin, skinning, chunk_frames=5,
                                                               chunk_vertices=1000, bounds=True)]
    assert [p.shape[0] for p, _ in parts] == [5, 5, 5, 5, 3]
    points = np.concatenate([p for p, _ in parts])
    assert points.flags.c_contiguous and np.abs(points - whole).max() < 1e-6
    box = np.concatenate([b for _, b in parts])
    assert np.array_equal(box[:, 0], points.min(axis=1)) and np.array_equal(box[:, 1], points.max(axis=1))


def test_chunked_kernel_into_given_arrays_equals_the_chunk_buffers():
    asset = _short_figure(23)
    _, skinning = bake_skinning(asset)
    mesh, skin = asset.meshes[0], asset.skins[0]
    plain = [(p.copy(), b) for p, b in skin_point_chunks(mesh.points, skin, skinning, chunk_frames=5,
                                                        chunk_vertices=1000, bounds=True)]
    asked = []

    def out(first, count):
        asked.append((first, count))
        return [np.full((skin.vertex_count, 3), np.nan, dtype=np.float32) for _ in range(count)]

    given = list(skin_point_chunks(mesh.points, skin, skinning, chunk_frames=5, chunk_vertices=1000,
                                   bounds=True, out=out))
    assert asked == [(0, 5), (5, 5), (10, 5), (15, 5), (20, 3)]
    for (p, b), (arrays, box) in zip(plain, given):
        assert isinstance(arrays, list) and len(arrays) == len(p)
        assert np.array_equal(np.stack(arrays), p) and np.array_equal(box, b)   # bit for bit, every vertex written
    with pytest.raises(ValidationError, match="writable C-contiguous"):
        next(skin_point_chunks(mesh.points, skin, skinning, chunk_frames=5,
                               out=lambda first, count: [np.zeros((3, 3), np.float32)] * count))


@pytest.mark.parametrize("ext", [".usdc", ".usda"])
def test_usd_bake_filled_in_place_is_the_same_file_as_by_copies(tmp_path, ext):
    from toolkit.io.usd import PointSamples, write_point_cache_chunks
    from toolkit.ops.lbs import pose_point_chunks

    asset = _short_figure(30)
    clip, skinning = bake_skinning(asset)
    fps = asset.animations[0].fps
    samples = PointSamples.create()
    assert samples is not None   # usd-core's arrays expose their storage
    write_point_cache_chunks(asset, tmp_path / f"copies{ext}", clip.times,
                             [pose_point_chunks(m, s, skinning, clip, chunk_frames=7, bounds=True)
                              for m, s in zip(asset.meshes, asset.skins)], fps)
    write_point_cache_chunks(asset, tmp_path / f"in-place{ext}", clip.times,
                             [pose_point_chunks(m, s, skinning, clip, chunk_frames=7, bounds=True,
                                                out=samples.out(m.vertex_count))
                              for m, s in zip(asset.meshes, asset.skins)], fps, samples=samples)
    assert (tmp_path / f"copies{ext}").read_bytes() == (tmp_path / f"in-place{ext}").read_bytes()
    assert not samples._made   # every array it made was taken by the writer


@pytest.mark.parametrize("ext", [".usdc", ".usda"])
def test_every_frame_of_a_chunked_usd_bake_matches_bakeskinning(tmp_path, ext):
    asset = _short_figure(40)
    source = tmp_path / "figure.usdc"
    io.write(asset, source)
    out = tmp_path / f"cache{ext}"
    assert main(["-q", "bake-points", str(source), "-o", str(out), "--chunk-frames", "7"]) == 0
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(stage.GetDefaultPrim().GetPath().AppendChild("body")))
    codes = time_codes(asset.animations[0].times, asset.animations[0].fps).tolist()
    assert mesh.GetPointsAttr().GetTimeSamples() == codes
    reference = usd_bake(source, codes)["body"]
    cached = np.array([mesh.GetPointsAttr().Get(c) for c in codes])
    assert np.max(np.abs(cached - reference), axis=(1, 2)).max() < 1e-5   # every frame
    extent = np.array([mesh.GetExtentAttr().Get(c) for c in codes])
    assert np.array_equal(extent[:, 0], cached.min(axis=1).astype(np.float32))
    assert not mesh.GetNormalsAttr().HasAuthoredValue()
    assert not list(tmp_path.glob(".*"))   # no temporary left behind


def test_streamed_npz_is_what_savez_writes(tmp_path):
    asset = _short_figure(30)
    source = tmp_path / "figure.glb"
    io.write(asset, source)
    out = tmp_path / "cache.npz"
    assert main(["-q", "bake-points", str(source), "-o", str(out), "--chunk-frames", "4"]) == 0
    data = np.load(out)
    assert sorted(data.files) == ["body", "times"]
    reread = io.read(source)
    expected = skin_asset(reread, dtype=np.float32)[0]
    assert data["body"].dtype == np.float32 and data["body"].shape == expected.shape
    assert np.abs(data["body"] - expected).max() < 1e-6
    assert np.allclose(data["times"], reread.animations[0].times)
    assert main(["-q", "bake-points", str(source), "-o", str(out), "--chunk-frames", "0"]) == 2


def _compact_reference(skin: Skin):
    """compact_influences as it was, on scipy.sparse (the oracle of the numpy version)."""
    from scipy import sparse

    v = skin.vertex_count
    rows = np.repeat(np.arange(v), skin.influences)
    w = sparse.csr_matrix((skin.weights.reshape(-1), (rows, skin.joint_indices.reshape(-1))),
                          shape=(v, int(skin.joint_indices.max(initial=0)) + 1))
    w.sum_duplicates()
    w.data[w.data < 0] = 0.0
    w.eliminate_zeros()
    counts = np.diff(w.indptr)
    width = max(int(counts.max(initial=0)), 1)
    col = np.arange(w.data.size) - np.repeat(w.indptr[:-1], counts)
    idx, val = np.zeros((v, width), dtype=np.int64), np.zeros((v, width))
    row_of = np.repeat(np.arange(v), counts)
    idx[row_of, col], val[row_of, col] = w.indices, w.data
    order = np.argsort(-val, axis=1, kind="stable")
    val = np.take_along_axis(val, order, 1)
    idx = np.take_along_axis(idx, order, 1)
    val = val / val.sum(axis=1, keepdims=True)
    idx[val <= 0] = 0
    return idx, val


@given(st.integers(0, 2**31), st.integers(1, 6), st.integers(1, 9))
def test_numpy_compaction_equals_the_sparse_one(seed, k, joints):
    rng = np.random.default_rng(seed)
    v = int(rng.integers(1, 40))
    idx = rng.integers(0, joints, (v, k))
    w = rng.choice([0.0, 0.125, 0.25, 0.5, 1.0, -0.25], (v, k))
    w[:, 0] = np.abs(w[:, 0]) + 2.0     # every vertex keeps a positive weight, whatever else its joint has
    skin = Skin(joint_indices=idx, weights=w)
    got = compact_influences(skin)
    ref_idx, ref_val = _compact_reference(skin)
    assert np.array_equal(got.joint_indices, ref_idx)
    assert np.allclose(got.weights, ref_val, rtol=0, atol=1e-15)


def _cached_points(path, mesh_name: str):
    """A point cache's points (F, V, 3) and, for USD, its extents (F, 2, 3); ``.npz`` has no extents (None)."""
    if path.suffix == ".npz":
        return np.load(path)[mesh_name], None
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
    codes = mesh.GetPointsAttr().GetTimeSamples()
    return (np.array([mesh.GetPointsAttr().Get(c) for c in codes]),
            np.array([mesh.GetExtentAttr().Get(c) for c in codes]))


def test_chunked_bake_of_a_figure_with_blend_shapes_equals_the_whole_bake(figure, tmp_path):
    from test_blendshapes import shaped_figure
    from toolkit.ops.lbs import bake_points

    asset = shaped_figure(figure)
    source = tmp_path / "shapes.usdc"
    io.write(asset, source)
    reread = io.read(source)
    assert len(reread.meshes[0].blend_shapes) == 2
    times, (expected, *_) = bake_points(reread)
    for ext in (".npz", ".usdc"):
        out = tmp_path / f"cache{ext}"
        assert main(["-q", "bake-points", str(source), "-o", str(out), "--chunk-frames", "6"]) == 0
        got, extent = _cached_points(out, reread.meshes[0].name)
        if extent is not None:
            assert np.array_equal(extent[:, 1], got.max(axis=1))
        assert got.shape == expected.shape and np.abs(got - expected).max() < 1e-5


def test_chunked_bake_of_a_dual_quaternion_skin_equals_the_whole_bake(figure, tmp_path):
    from dataclasses import replace

    from test_blendshapes import shaped_figure
    from toolkit.conventions import DUAL_QUATERNION_SKINNING
    from toolkit.ops.lbs import bake_points

    asset = shaped_figure(figure)
    asset = replace(asset, skins=(replace(asset.skins[0], method=DUAL_QUATERNION_SKINNING),) + asset.skins[1:])
    source = tmp_path / "dq.usdc"
    io.write(asset, source)
    reread = io.read(source)
    assert reread.skins[0].method == DUAL_QUATERNION_SKINNING
    times, (expected, *_) = bake_points(reread)
    for ext in (".npz", ".usdc"):
        out = tmp_path / f"cache{ext}"
        assert main(["-q", "bake-points", str(source), "-o", str(out), "--chunk-frames", "5"]) == 0
        got, _ = _cached_points(out, reread.meshes[0].name)
        assert got.shape == expected.shape and np.abs(got - expected).max() < 1e-5


def test_the_extension_table_names_the_module_of_every_built_in_format():
    from toolkit.io import BUILTIN_EXTENSIONS, BUILTIN_FORMAT_MODULES

    registered = {ext: fmt.reader.__module__ if fmt.reader else fmt.writer.__module__
                  for ext, fmt in io.formats().items()}
    builtin = {ext: module for ext, module in registered.items() if module in BUILTIN_FORMAT_MODULES}
    assert builtin == {ext: m for ext, m in BUILTIN_EXTENSIONS.items() if ext in builtin}
    assert set(builtin) == set(BUILTIN_EXTENSIONS) - {e for e, m in BUILTIN_EXTENSIONS.items()
                                                      if m not in {*registered.values()}}


def test_vt_arrays_by_memory_copy_equal_from_numpy():
    from pxr import Vt

    from toolkit.io.usd import vt_array

    rng = np.random.default_rng(3)
    cases = [(Vt.Vec3fArray, rng.normal(size=(5000, 3)).astype(np.float32)),
             (Vt.Vec3fArray, rng.normal(size=(5000, 3))),                      # float64: converted by FromNumpy
             (Vt.Vec3fArray, rng.normal(size=(3, 9000)).astype(np.float32).T),  # not contiguous
             (Vt.Vec2fArray, rng.normal(size=(4096, 2)).astype(np.float32)),
             (Vt.IntArray, rng.integers(-5, 10**6, size=9999).astype(np.int32)),
             (Vt.FloatArray, rng.normal(size=4096).astype(np.float32)),
             (Vt.Vec3fArray, np.zeros((0, 3), np.float32)), (Vt.Vec3fArray, np.ones((2, 3), np.float32))]
    for vt_type, values in cases:
        made = vt_array(vt_type, values)
        assert type(made) is vt_type and made == vt_type.FromNumpy(np.ascontiguousarray(values))


@pytest.mark.parametrize("name", ["humanoid-wave.glb", "poser/Runtime/Libraries/Character/toolkit/humanoid.cr2"])
def test_gltf_json_without_pygltflib_to_json_is_the_same_bytes(name):
    import json

    from toolkit.io import gltf

    asset = io.read(FIXTURES / name)
    for options in (gltf.GltfWriteOptions(), gltf.GltfWriteOptions(max_influences=8)):
        document, _ = gltf.to_document(asset, options)
        expected = json.dumps(gltf._prune(json.loads(document.to_json())), separators=(",", ":")).encode()
        assert gltf._json_bytes(document) == expected


def test_writer_elements_mirror_pygltflib_dataclasses():
    import dataclasses

    import pygltflib

    from toolkit.io import _gltf_elements

    for name, element in _gltf_elements.ELEMENTS.items():
        ours = [(field, default() if callable(default) else default) for field, default in element.FIELDS]
        theirs = [(f.name, f.default if f.default is not dataclasses.MISSING else f.default_factory())
                  for f in dataclasses.fields(getattr(pygltflib, name))]
        if name == "Asset":  # pygltflib names itself as the generator; the writer always sets one
            theirs = [(f, None if f == "generator" else d) for f, d in theirs]
        ours = [(f, d() if isinstance(d, type) and issubclass(d, _gltf_elements.Element) else d) for f, d in ours]
        assert [f for f, _ in ours] == [f for f, _ in theirs], name
        for (field, mine), (_, default) in zip(ours, theirs):
            if dataclasses.is_dataclass(default) or isinstance(default, pygltflib.Attributes):
                continue  # GLTF2.asset, Primitive.attributes: compared as elements above
            assert mine == default and type(mine) is type(default), (name, field)
    for constant in ("FLOAT", "TRIANGLES", "ARRAY_BUFFER", "ELEMENT_ARRAY_BUFFER", "LINEAR", "LINEAR_MIPMAP_LINEAR"):
        assert getattr(_gltf_elements, constant) == getattr(pygltflib, constant)


@pytest.mark.parametrize("name", ["humanoid-wave.glb", "poser/Runtime/Libraries/Character/toolkit/humanoid.cr2",
                                  "fbx/tiny-rig-embedded.fbx", "fbx/quad-blend-ascii.fbx", "fuzz/tiny.gltf"])
def test_gltf_writer_without_pygltflib_writes_the_bytes_of_pygltflib_documents(name, tmp_path):
    from toolkit.io import gltf

    asset = io.read(FIXTURES / name)
    for options in (gltf.GltfWriteOptions(), gltf.GltfWriteOptions(max_influences=8),
                    gltf.GltfWriteOptions(embed=True)):
        document, blob = gltf.to_document(asset, options)   # pygltflib's objects
        for suffix in (".glb", ".gltf"):
            files = gltf.to_files(asset, tmp_path / f"out{suffix}", options)
            if suffix == ".glb":
                assert files == {tmp_path / "out.glb": gltf.glb_bytes(gltf._json_bytes(document), blob)}
            elif options.embed:
                import base64

                document.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
                assert files == {tmp_path / "out.gltf": gltf._json_bytes(document)}
                document.buffers[0].uri = None
            else:
                document.buffers[0].uri = "out.bin"
                assert files == {tmp_path / "out.gltf": gltf._json_bytes(document), tmp_path / "out.bin": blob}
                document.buffers[0].uri = None


def test_writing_gltf_imports_no_pygltflib(tmp_path):
    loaded = _imports_after(f"from toolkit import io\nio.write(io.read({str(FIXTURES / 'humanoid-wave.glb')!r}), "
                            f"{str(tmp_path / 'out.glb')!r})")
    assert "toolkit.io.gltf" in loaded and "pygltflib" not in loaded


_JSON_LEAVES = st.one_of(st.none(), st.sampled_from(["", "a", 0, 1.5, True, False]))
_JSON_TREES = st.recursive(_JSON_LEAVES, lambda children: st.one_of(
    st.lists(children, max_size=3),
    st.dictionaries(st.sampled_from(["extensions", "extras", "name", "nodes", "a"]), children, max_size=4)),
    max_leaves=20)


@given(st.dictionaries(st.sampled_from(["extensions", "extras", "accessors", "x"]), _JSON_TREES, max_size=4))
def test_one_pass_json_cleaning_equals_delete_empty_keys_then_prune(tree):
    import copy

    from pygltflib import delete_empty_keys

    from toolkit.io import gltf

    import json

    ours = gltf._cleaned(copy.deepcopy(tree), True)
    assert json.dumps(ours) == json.dumps(gltf._prune(delete_empty_keys(copy.deepcopy(tree))))  # order too
