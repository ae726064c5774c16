"""UsdSkel (``.usda``, ``.usdc``, ``.usd``, ``.usdz``) through usd-core.

Border conversions (see ``docs/conventions.md``): Gf matrices are row-vector,
so a toolkit matrix ``M`` is authored as ``Gf.Matrix4d(M.T)`` and read back
transposed; Gf quaternions are ``(real, i, j, k)``; time codes are frames at
``timeCodesPerSecond`` = the clip's fps (``t = code / fps``). Stages that are
Z-up or not in meters are converted on reading by a similarity transform
``A = s * R`` (``M -> A M A^-1``, points ``-> A p``).

Writing: ``SkelRoot`` default prim; one ``Skeleton`` with parents-first joint
paths, world ``bindTransforms`` and local ``restTransforms``; one
``SkelAnimation`` per stage (the first clip; more clips are written as
sibling ``SkelAnimation`` prims, not bound) with translations, rotations and
scales all sampled at the same time codes; each skinned ``Mesh`` with
``SkelBindingAPI``, vertex-interpolated joint influences (``elementSize`` K)
and ``geomBindTransform``; body-part face groups as ``GeomSubset`` prims of
family ``"part"``; ``UsdPreviewSurface`` materials.
"""
from __future__ import annotations

import logging
from dataclasses import replace
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .. import safety
from ..ops.mapping import canonicalize_names
from ..conventions import DUAL_QUATERNION_SKINNING, LINEAR_BLEND_SKINNING
from ..errors import ReadError, UsageError, WriteError
from ..model import Animation, Asset, BlendShape, Inbetween, Material, Mesh, Skeleton, Skin
from ..ops.binds import binds_with_unused_at_rest, rigid_binds
from ..ops.arrays import sorted_unique
from ..ops.geometry import triangulate_polygons, unit_normals
from ..ops.validate import Finding
from ..limits import limit
from ..ops.weights import compact_influences, weight_sum_problem
from ..transforms import compose_trs, decompose_trs, make_sign_continuous
from . import register_format
from ._atomic import replace_file, write_files_atomically

log = logging.getLogger(__name__)

#: UsdSkel's skinningMethod tokens.
USD_LINEAR = "classicLinear"
USD_DUAL_QUATERNION = "dualQuaternion"

#: Family name of the GeomSubsets that carry body-part face groups.
PART_FAMILY = "part"


def _pxr():
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt  # noqa: F401

    return Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt


def _prim_name(name: str, fallback: str) -> str:
    """A valid USD prim name from any string."""
    clean = re.sub(r"[^A-Za-z0-9_]", "_", name or "")
    if not clean or clean[0].isdigit():
        clean = f"{fallback}_{clean}" if clean else fallback
    return clean


#: Elements from which :func:`vt_array` copies memory instead of calling ``FromNumpy``.
DIRECT_COPY_ELEMENTS = 4096
_direct_copy: dict[tuple, bool] = {}


def vt_array(vt_type: Any, values: np.ndarray) -> Any:
    """``vt_type.FromNumpy(values)`` (e.g. ``Vt.Vec3fArray`` from (N, 3) float32), by one memory copy.

    usd-core's ``FromNumpy`` converts element by element (about 10 ns per float: 0.3 s for the
    points of a 50k-vertex, 250-frame cache). When the array's buffer is the VtArray's own storage
    with ``values``' dtype and shape, a freshly sized (so unshared) array is filled with
    ``memmove`` instead; whether that holds is probed once per type (write a pattern, compare with
    ``FromNumpy``'s array) and anything else goes through ``FromNumpy``. Small arrays too.
    """
    import ctypes

    values = np.asarray(values)
    if values.size < DIRECT_COPY_ELEMENTS or not values.flags.c_contiguous:
        return vt_type.FromNumpy(np.ascontiguousarray(values))
    if not _fills_in_place(vt_type, values.dtype, values.shape[1:]):
        return vt_type.FromNumpy(values)
    array = vt_type(len(values))
    ctypes.memmove(np.asarray(array).ctypes.data, values.ctypes.data, values.nbytes)
    return array


def _fills_in_place(vt_type: Any, dtype: np.dtype, shape: tuple) -> bool:
    """:func:`_copies_directly`, probed once per VtArray type, element dtype and shape."""
    key = (vt_type, dtype.str, shape)
    if key not in _direct_copy:
        _direct_copy[key] = _copies_directly(vt_type, dtype, shape)
    return _direct_copy[key]


def _copies_directly(vt_type: Any, dtype: np.dtype, shape: tuple) -> bool:
    """Whether filling ``np.asarray(vt_type(n))``'s memory fills the VtArray itself (see :func:`vt_array`)."""
    import ctypes

    try:
        pattern = (np.arange(3 * int(np.prod(shape, dtype=np.int64)), dtype=np.float64) + 1).astype(dtype)
        pattern = pattern.reshape((3,) + tuple(shape))
        array = vt_type(3)
        view = np.asarray(array)
        if view.dtype != dtype or view.shape != pattern.shape or not view.flags.c_contiguous:
            return False
        ctypes.memmove(view.ctypes.data, pattern.ctypes.data, pattern.nbytes)
        return bool(array == vt_type.FromNumpy(pattern)) and bool(np.array_equal(np.asarray(array), pattern))
    except Exception:  # any other binding: the plain conversion
        return False


class PointSamples:
    """``Vt.Vec3fArray`` samples whose storage a producer fills in place, for :func:`write_point_cache_chunks`.

    :meth:`out` gives a mesh's ``out`` for :func:`toolkit.ops.lbs.skin_point_chunks`: asked for
    ``count`` frames, it makes that many arrays of the mesh's points and returns writable (V, 3)
    float32 numpy views of their storage; the writer takes the VtArray behind each view
    (:meth:`take`) instead of copying the points into a new one (:func:`vt_array`: about 0.03 s per
    100 frames of 50k points, and one pass less over them). Use :meth:`create`, which gives None
    where a VtArray's buffer is not its storage (the same probe as :func:`vt_array`).
    """

    def __init__(self) -> None:
        self._made: dict[int, tuple[Any, np.ndarray]] = {}

    @classmethod
    def create(cls) -> "PointSamples | None":
        """An allocator, or None where this usd-core's arrays cannot be filled in place."""
        _, _, _, _, _, _, Vt = _pxr()
        return cls() if _fills_in_place(Vt.Vec3fArray, np.dtype(np.float32), (3,)) else None

    def out(self, vertices: int) -> Callable[[int, int], list[np.ndarray]]:
        """``out(first_frame, count)`` for a mesh of ``vertices`` points (see the class)."""
        import ctypes

        _, _, _, _, _, _, Vt = _pxr()

        def make(first: int, count: int) -> list[np.ndarray]:
            views = []
            for _ in range(count):
                array = Vt.Vec3fArray(vertices)
                if not vertices:
                    view = np.empty((0, 3), dtype=np.float32)
                else:
                    raw = (ctypes.c_float * (vertices * 3)).from_address(np.asarray(array).ctypes.data)
                    view = np.ctypeslib.as_array(raw).reshape(vertices, 3)
                self._made[id(view)] = (array, view)   # the view is kept too, so its id stays unique
                views.append(view)
            return views

        return make

    def take(self, view: Any) -> Any:
        """The VtArray whose storage ``view`` is (forgotten here from now on), else None."""
        found = self._made.pop(id(view), None)
        return None if found is None or found[1] is not view else found[0]


def _matrices(values: np.ndarray):
    Gf, _, _, _, _, _, Vt = _pxr()
    return Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(np.swapaxes(values, -1, -2)))


def _check(ok: Any, what: str, path: Path) -> None:
    if not ok:
        raise WriteError(f"OpenUSD refused to {what}", path=path)


def _author_material(stage, path: str, material: Material, texture: str | None, target: Path):
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, path + "/PreviewSurface")
    _check(shader.CreateIdAttr("UsdPreviewSurface"), "create a UsdPreviewSurface", target)
    color = material.base_color
    diffuse = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(float(material.metallic))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(material.roughness))
    if color[3] < 1.0:
        shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(color[3]))
    if texture:
        reader = UsdShade.Shader.Define(stage, path + "/stReader")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
        tex = UsdShade.Shader.Define(stage, path + "/BaseColorTexture")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(texture)
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader.ConnectableAPI(), "result")
        tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        rgb = tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        diffuse.ConnectToSource(rgb)
    else:
        diffuse.Set(Gf.Vec3f(*(float(c) for c in color[:3])))
    surface = mat.CreateSurfaceOutput()
    surface.ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def build_stage(asset: Asset, path: Path, *, max_influences: int | None = None,
                textures: dict[str, str] | None = None):
    """An in-memory ``Usd.Stage`` holding ``asset`` (not saved).

    Parameters
    ----------
    asset : Asset
    path : Path
        Used in error messages only.
    max_influences : int, optional
        Cap on influences per vertex (largest kept, renormalized); default: all.
    textures : dict, optional
        Material name -> asset path to author for its base-color texture.
    """
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    stage = Usd.Stage.CreateInMemory()
    root_name = _prim_name(str(asset.metadata.get("name", "Figure")), "Figure")
    root_path = f"/{root_name}"
    skel_root = UsdSkel.Root.Define(stage, root_path)
    stage.SetDefaultPrim(skel_root.GetPrim())
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    skeleton = asset.skeleton
    clips = list(asset.animations)
    fps = clips[0].fps if clips else 24.0
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    if clips:
        codes = time_codes(clips[0].times, fps)
        stage.SetStartTimeCode(float(codes[0]))
        stage.SetEndTimeCode(float(codes[-1]))
    skel_path = None
    root_scale = None
    to_geom_bind = np.eye(4)
    anim_paths: list[str] = []
    if skeleton is not None:
        skel_path = f"{root_path}/Skel"
        usd_skel = UsdSkel.Skeleton.Define(stage, skel_path)
        joint_paths = Vt.TokenArray([_joint_path(p) for p in skeleton.paths()])
        _check(usd_skel.CreateJointsAttr(joint_paths), "author Skeleton.joints", path)
        # Unused joints bound at their rest relative to the used ones, and a stretch all binds share (quantized
        # glTF) moved into every geomBindTransform: Blender builds bones from these and drops their scale.
        world_binds = binds_with_unused_at_rest(skeleton, asset.skins)
        rest_local = skeleton.rest_local
        root_scale = _inexact_root_scale(skeleton, clips)
        unscale = np.eye(4)
        if root_scale is not None:
            # SkelAnimation.scales are half precision: a root scale such as 0.01 (a centimeter rig below a
            # scaled armature) would be stored 5.5e-4 off. Held by the SkelRoot's double-precision xformOp
            # (where Blender's exporter puts an armature object's transform, and its importer reads it), the
            # joints (bind, rest, animation) are unscaled in skeleton space, unskinned meshes divided back.
            unscale = np.diag([1.0 / root_scale] * 3 + [1.0])
            UsdGeom.Xformable(skel_root.GetPrim()).AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(
                Gf.Vec3d(root_scale, root_scale, root_scale))
            world_binds = unscale @ world_binds  # world -> skeleton space
            roots = skeleton.parents < 0
            rest_local = rest_local.copy()
            rest_local[roots] = unscale @ rest_local[roots]
            clips = [_unscaled_roots(clip, roots, root_scale) for clip in clips]
        binds, to_geom_bind = rigid_binds(world_binds)
        to_geom_bind = to_geom_bind @ unscale  # a mesh's points go to skeleton space too
        _check(usd_skel.CreateBindTransformsAttr(_matrices(binds)),
               "author bindTransforms", path)
        _check(usd_skel.CreateRestTransformsAttr(_matrices(rest_local)),
               "author restTransforms", path)
        if skeleton.source_names and list(skeleton.source_names) != list(skeleton.names):
            usd_skel.GetPrim().SetCustomDataByKey("toolkit:sourceNames", Vt.StringArray(list(skeleton.source_names)))
        skel_binding = UsdSkel.BindingAPI.Apply(usd_skel.GetPrim())
        for k, clip in enumerate(clips):
            anim_path = f"{skel_path}/{_prim_name(clip.name, 'Anim')}"
            if stage.GetPrimAtPath(anim_path):
                anim_path += f"_{k}"
            anim_paths.append(anim_path)
            _author_animation(stage, anim_path, clip, joint_paths, fps, path,
                              keep=_animated_joints(clip, rest_local))
            if k == 0:
                _check(skel_binding.CreateAnimationSourceRel().SetTargets([Sdf.Path(anim_path)]),
                       "bind skel:animationSource", path)
    material_prims: dict[int, Any] = {}
    used_names: set[str] = set()
    for m_index, (mesh, skin) in enumerate(zip(asset.meshes, asset.skins)):
        name = _prim_name(mesh.name, "Mesh")
        while name in used_names or name in ("Skel", "Materials"):
            name += "_"
        used_names.add(name)
        mesh_path = f"{root_path}/{name}"
        usd_mesh = UsdGeom.Mesh.Define(stage, mesh_path)
        if root_scale is not None and (skin is None or skel_path is None):  # static below the scaled SkelRoot
            mesh = replace(mesh, points=mesh.points / root_scale)
        pts = vt_array(Vt.Vec3fArray, mesh.points.astype(np.float32))
        _check(usd_mesh.CreatePointsAttr(pts), "author points", path)
        _check(usd_mesh.CreateFaceVertexCountsAttr(vt_array(Vt.IntArray,
            np.full(mesh.face_count, 3, dtype=np.int32))), "author faceVertexCounts", path)
        _check(usd_mesh.CreateFaceVertexIndicesAttr(vt_array(Vt.IntArray,
            mesh.faces.reshape(-1).astype(np.int32))), "author faceVertexIndices", path)
        usd_mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        usd_mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        usd_mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*mesh.points.min(0).tolist()),
                                                 Gf.Vec3f(*mesh.points.max(0).tolist())]))
        if mesh.normals is not None:
            usd_mesh.CreateNormalsAttr(vt_array(Vt.Vec3fArray, mesh.normals.astype(np.float32)))
            usd_mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        if mesh.uvs is not None:
            st = UsdGeom.PrimvarsAPI(usd_mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                            UsdGeom.Tokens.vertex)
            _check(st.Set(vt_array(Vt.Vec2fArray, mesh.uvs.astype(np.float32))), "author primvars:st", path)
        if mesh.face_groups is not None and mesh.group_names:
            for g, gname in enumerate(mesh.group_names):
                faces = np.nonzero(mesh.face_groups == g)[0].astype(np.int32)
                if faces.size == 0:
                    continue
                subset = UsdGeom.Subset.Define(stage, f"{mesh_path}/{_prim_name(gname, 'part')}")
                subset.CreateElementTypeAttr(UsdGeom.Tokens.face)
                subset.CreateFamilyNameAttr(PART_FAMILY)
                subset.CreateIndicesAttr(vt_array(Vt.IntArray, faces))
                subset.GetPrim().SetCustomDataByKey("toolkit:group", gname)
            UsdGeom.Subset.SetFamilyType(usd_mesh, PART_FAMILY, UsdGeom.Tokens.partition)
        if mesh.materials:
            for material in mesh.materials:
                if id(material) not in material_prims:
                    mpath = f"{root_path}/Materials/{_prim_name(material.name, 'Material')}"
                    while stage.GetPrimAtPath(mpath):
                        mpath += "_"
                    texture = (textures or {}).get(material.name)
                    material_prims[id(material)] = _author_material(stage, mpath, material, texture, path)
            face_mat = mesh.face_materials if mesh.face_materials is not None else np.zeros(mesh.face_count, int)
            used = sorted_unique(face_mat)
            binding = UsdShade.MaterialBindingAPI.Apply(usd_mesh.GetPrim())
            if used.size == 1:
                binding.Bind(material_prims[id(mesh.materials[int(used[0])])])
            else:
                for mi in used:
                    material = mesh.materials[int(mi)]
                    subset = UsdShade.MaterialBindingAPI(usd_mesh).CreateMaterialBindSubset(
                        _prim_name("mat_" + material.name, "mat"),
                        vt_array(Vt.IntArray, np.nonzero(face_mat == mi)[0].astype(np.int32)))
                    UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(material_prims[id(material)])
        if skin is not None and skel_path is not None:
            compact = compact_influences(skin, max_influences=max_influences, normalize=True)
            k = compact.influences
            binding = UsdSkel.BindingAPI.Apply(usd_mesh.GetPrim())
            _check(binding.CreateSkeletonRel().SetTargets([Sdf.Path(skel_path)]), "bind skel:skeleton", path)
            idx = binding.CreateJointIndicesPrimvar(False, k)
            wts = binding.CreateJointWeightsPrimvar(False, k)
            _check(idx.Set(vt_array(Vt.IntArray, compact.joint_indices.reshape(-1).astype(np.int32))),
                   "author jointIndices", path)
            _check(wts.Set(vt_array(Vt.FloatArray, compact.weights.reshape(-1).astype(np.float32))),
                   "author jointWeights", path)
            geom_bind = to_geom_bind @ compact.geom_bind
            _check(binding.CreateGeomBindTransformAttr(Gf.Matrix4d(*geom_bind.T.reshape(-1).tolist())),
                   "author geomBindTransform", path)
            if skin.method == DUAL_QUATERNION_SKINNING:
                binding.CreateSkinningMethodAttr(USD_DUAL_QUATERNION)
            if mesh.blend_shapes:
                _author_blend_shapes(stage, usd_mesh.GetPrim(), binding, mesh, path)
        elif mesh.blend_shapes:
            log.warning("mesh %r: blend shapes need a skeleton in UsdSkel; %d dropped", mesh.name,
                        len(mesh.blend_shapes))
    shape_defaults: dict[str, float] = {}
    for mesh, skin in zip(asset.meshes, asset.skins):
        if skin is not None:
            for shape in mesh.blend_shapes:
                shape_defaults.setdefault(shape.name, shape.default_weight)
    if shape_defaults and skel_path is not None:
        for k, clip in enumerate(clips):
            _author_blend_weights(stage, anim_paths[k], clip, shape_defaults, fps, path)
    return stage


def _inexact_root_scale(skeleton: Skeleton, clips: list[Animation]) -> float | None:
    """The uniform scale every root joint has at rest and in every frame of every clip, when half
    precision (SkelAnimation.scales) cannot hold it exactly; else ``None``."""
    roots = skeleton.parents < 0
    found = [decompose_trs(skeleton.rest_local[roots])[2].reshape(-1)]
    for clip in clips:
        found.append((clip.scales[:, roots] if clip.scales is not None else np.ones((1, 3))).reshape(-1))
    values = np.concatenate(found)
    scale = float(values[0])
    if not np.isfinite(scale) or scale <= 0 or np.any(np.abs(values - scale) > 1e-6 * scale):
        return None
    return None if float(np.float16(scale)) == scale else scale


def _unscaled_roots(clip: Animation, roots: np.ndarray, scale: float) -> Animation:
    """``clip`` with its root joints' translations and (uniform) scales divided by ``scale``."""
    translations = clip.translations.copy()
    translations[:, roots] /= scale
    scales = clip.scales.copy()
    scales[:, roots] /= scale
    return replace(clip, translations=translations, scales=scales)


def _author_blend_shapes(stage, mesh_prim, binding, mesh: Mesh, path: Path) -> None:
    """``BlendShape`` prims under the mesh, with ``skel:blendShapes`` and ``skel:blendShapeTargets``."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    targets, used = [], {child.GetName() for child in mesh_prim.GetChildren()}
    for shape in mesh.blend_shapes:
        name = _prim_name(shape.name, "shape")
        while name in used:
            name += "_"
        used.add(name)
        usd_shape = UsdSkel.BlendShape.Define(stage, mesh_prim.GetPath().AppendChild(name))
        _check(usd_shape.CreateOffsetsAttr(vt_array(Vt.Vec3fArray, shape.offsets.astype(np.float32))),
               "author BlendShape.offsets", path)
        if shape.indices is not None:
            usd_shape.CreatePointIndicesAttr(vt_array(Vt.IntArray, shape.indices.astype(np.int32)))
        if shape.normal_offsets is not None:
            usd_shape.CreateNormalOffsetsAttr(vt_array(Vt.Vec3fArray, shape.normal_offsets.astype(np.float32)))
        for b, between in enumerate(shape.inbetweens):
            inbetween = usd_shape.CreateInbetween(f"inbetween{b}")
            inbetween.SetWeight(float(between.weight))
            inbetween.SetOffsets(vt_array(Vt.Vec3fArray, between.offsets.astype(np.float32)))
            if between.normal_offsets is not None:
                inbetween.SetNormalOffsets(vt_array(Vt.Vec3fArray, between.normal_offsets.astype(np.float32)))
        usd_shape.GetPrim().SetCustomDataByKey("toolkit:defaultWeight", float(shape.default_weight))
        targets.append(usd_shape.GetPath())
    _check(binding.CreateBlendShapesAttr(Vt.TokenArray([s.name for s in mesh.blend_shapes])),
           "author skel:blendShapes", path)
    _check(binding.CreateBlendShapeTargetsRel().SetTargets(targets), "bind skel:blendShapeTargets", path)


def _author_blend_weights(stage, anim_path: str, clip: Animation, defaults: dict[str, float], fps: float,
                          path: Path) -> None:
    """``blendShapes``/``blendShapeWeights`` of a SkelAnimation: the clip's channels, else the defaults."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    anim = UsdSkel.Animation(stage.GetPrimAtPath(anim_path))
    names = list(defaults)
    weights = np.tile([defaults[n] for n in names], (clip.frame_count, 1))
    column = {n: c for c, n in enumerate(clip.blend_shape_names)}
    for s, name in enumerate(names):
        if name in column:
            weights[:, s] = clip.blend_shape_weights[:, column[name]]
    _check(anim.CreateBlendShapesAttr(Vt.TokenArray(names)), "author SkelAnimation.blendShapes", path)
    attr = anim.CreateBlendShapeWeightsAttr()
    for f, value in enumerate(time_codes(clip.times, fps)):
        _check(attr.Set(Vt.FloatArray.FromNumpy(weights[f].astype(np.float32)), Usd.TimeCode(float(value))),
               "author blendShapeWeights", path)


def time_codes(times: np.ndarray, fps: float) -> np.ndarray:
    """USD time codes of sample times: ``t * fps``, snapped to whole frames within 1e-4 frame.

    ``4.4 * 25`` is ``110.00000000000001`` in floating point, and float32 times
    read from glTF are further off; a sample authored there is missed by tools
    asking for frame 110.
    """
    codes = np.asarray(times, dtype=np.float64) * fps
    whole = np.round(codes)
    return np.where(np.abs(codes - whole) < 1e-4, whole, codes)


def _joint_path(path: str) -> str:
    return "/".join(_prim_name(part, "joint") for part in path.split("/"))


def _animated_joints(clip: Animation, rest_local: np.ndarray) -> np.ndarray:
    """Indices of the joints a SkelAnimation of ``clip`` names: all but those that hold their rest
    transform through the clip with a scale half precision (``SkelAnimation.scales``) cannot hold, such as a
    nested rig's 0.3 or a centimeter joint's 0.01 below the roots. Those would be stored 1e-4 relative off
    (2 cm on a 24 m nested fox); left out of the animation, UsdSkel (and our reader) takes their
    double-precision ``restTransforms``. At least one joint stays named (an empty animation is no clip).
    ``rest_local``: (J, 4, 4), as authored in ``restTransforms``."""
    scales = clip.scales if clip.scales is not None else np.ones(clip.translations.shape)
    inexact = np.any(scales.astype(np.float16).astype(np.float64) != scales, axis=(0, 2))
    held = np.all(np.abs(compose_trs(clip.translations, clip.rotations, scales) - rest_local[None])
                  <= 1e-9 * np.maximum(1.0, np.abs(rest_local[None])), axis=(0, 2, 3))
    keep = np.flatnonzero(~(inexact & held))
    return keep if keep.size else np.arange(min(1, rest_local.shape[0]))


def _author_animation(stage, anim_path: str, clip: Animation, joint_paths, fps: float, path: Path,
                      keep: np.ndarray | None = None) -> None:
    """A SkelAnimation of ``clip``, naming the joints ``keep`` (indices into ``joint_paths``; default all)."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    anim = UsdSkel.Animation.Define(stage, anim_path)
    if keep is not None and len(keep) < len(joint_paths):
        joint_paths = Vt.TokenArray([joint_paths[int(k)] for k in keep])
        clip = replace(clip, rotations=clip.rotations[:, keep], translations=clip.translations[:, keep],
                       scales=None if clip.scales is None else clip.scales[:, keep])
    _check(anim.CreateJointsAttr(joint_paths), "author SkelAnimation.joints", path)
    t_attr = anim.CreateTranslationsAttr()
    r_attr = anim.CreateRotationsAttr()
    s_attr = anim.CreateScalesAttr()
    rotations = make_sign_continuous(clip.rotations, axis=0)
    # Gf.Quatf's constructor takes (real, i, j, k), but its memory (and so FromNumpy) is (i, j, k, real),
    # which is our (x, y, z, w).
    xyzw = rotations.astype(np.float32)
    for f, value in enumerate(time_codes(clip.times, fps)):
        code = Usd.TimeCode(float(value))
        _check(t_attr.Set(Vt.Vec3fArray.FromNumpy(clip.translations[f].astype(np.float32)), code),
               "author translations", path)
        _check(r_attr.Set(Vt.QuatfArray.FromNumpy(xyzw[f]), code), "author rotations", path)
        _check(s_attr.Set(Vt.Vec3hArray.FromNumpy(clip.scales[f].astype(np.float16)), code),
               "author scales", path)
    anim.GetPrim().SetCustomDataByKey("toolkit:fps", float(clip.fps))
    anim.GetPrim().SetCustomDataByKey("toolkit:name", clip.name)


def write(asset: Asset, path: str | Path, *, max_influences: int | None = None, **_: Any) -> None:
    """Write ``asset`` as ``.usda``, ``.usdc``, ``.usd`` (crate) or ``.usdz``, atomically."""
    path = Path(path)
    textures, files = _collect_textures(asset, path)
    _save(build_stage(asset, path, max_influences=max_influences, textures=textures), path, files)


def write_point_cache(asset: Asset, path: str | Path, times: np.ndarray, points: list[np.ndarray | None],
                      fps: float) -> None:
    """Write skinned meshes as time-sampled ``points`` with no skeleton (like ``UsdSkel.BakeSkinning``'s result).

    Parameters
    ----------
    asset : Asset
        Its meshes give topology, normals at rest, UVs, groups and materials.
    times : array_like, shape (F,)
        Seconds of each sample.
    points : list of (numpy.ndarray of shape (F, V, 3) or None)
        Posed points per mesh (None: the mesh is static).
    fps : float
    """
    write_point_cache_chunks(asset, path, times, [None if p is None else (p,) for p in points], fps)


def write_point_cache_chunks(asset: Asset, path: str | Path, times: np.ndarray,
                             chunks: list[Iterable[np.ndarray] | None], fps: float, *,
                             samples: PointSamples | None = None) -> None:
    """:func:`write_point_cache` from consecutive chunks of frames, holding one chunk in memory at a time.

    ``.usdc`` and ``.usd`` (crate) files are saved after every chunk: the crate
    format appends the new samples to the file and drops them from memory, so
    peak memory is one chunk (plus OpenUSD), not the whole cache, and the
    result is one ordinary layer (no value clips; any UsdGeom/UsdSkel consumer
    reads it as one animation). ``.usda`` and ``.usdz`` are built in memory
    and written at the end.

    Parameters
    ----------
    asset : Asset
    path : path
    times : array_like, shape (F,)
        Seconds of each sample.
    chunks : list of (iterable of numpy.ndarray of shape (F_chunk, V, 3)) or None
        Per mesh of ``asset``: its posed points, consecutive chunks covering all F
        frames (None: the mesh is static). A chunk is consumed before the next is asked for.
        An item may also be ``(points, box)`` with the frames' bounding boxes, shape
        (F_chunk, 2, 3), when the producer has them (:func:`toolkit.ops.lbs.skin_point_chunks`).
        A chunk may also be a sequence of (V, 3) arrays, one per frame.
    fps : float
    samples : PointSamples, optional
        The allocator the producers filled (their ``out``): its arrays are written as they are.
    """
    path = Path(path)
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    static = replace(asset, skeleton=None, skins=(None,) * len(asset.meshes), animations=())
    textures, files = _collect_textures(asset, path)
    stage = build_stage(static, path, textures=textures)
    codes = time_codes(np.asarray(times), fps)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(float(codes[0]))
    stage.SetEndTimeCode(float(codes[-1]))
    meshes = [p for p in stage.GetDefaultPrim().GetChildren() if p.IsA(UsdGeom.Mesh)]
    targets = []
    for prim, posed in zip(meshes, chunks):
        if posed is None:
            continue
        UsdGeom.Mesh(prim).GetNormalsAttr().Clear()  # rest normals would be wrong once posed; consumers recompute
        targets.append((prim.GetPath(), posed))
    ext = path.suffix.lower()
    if ext not in (".usdc", ".usd"):
        _author_point_samples(stage.GetRootLayer(), targets, codes, path, save=False, samples=samples)
        _save(stage, path, files)
        return
    folder = _output_folder(path)
    with tempfile.TemporaryDirectory(prefix=".toolkit-usd-", dir=folder) as tmp:
        layer_path = Path(tmp) / (path.stem + ".usdc")
        layer = Sdf.Layer.CreateNew(str(layer_path))
        _check(layer is not None, "create a crate layer", path)
        layer.TransferContent(stage.GetRootLayer())
        del stage
        _author_point_samples(layer, targets, codes, path, save=True, samples=samples)
        _check(layer.Save(), "save the layer", path)
        del layer
        _install(layer_path, path, folder, files)


def _author_point_samples(layer, targets, codes: np.ndarray, path: Path, *, save: bool,
                          samples: PointSamples | None = None) -> None:
    """``points`` and ``extent`` time samples per mesh, chunk by chunk (saving ``layer`` after each when ``save``)."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    for prim_path, posed in targets:
        points_path = prim_path.AppendProperty("points")
        extent_path = prim_path.AppendProperty("extent")
        f = 0
        for item in posed:
            chunk, bounds = item if isinstance(item, tuple) else (item, None)
            given = samples is not None and isinstance(chunk, (list, tuple))   # one (V, 3) array per frame
            frames: list[np.ndarray] | np.ndarray
            if isinstance(chunk, (list, tuple)):
                frames = [p if isinstance(p, np.ndarray) and p.dtype == np.float32 else np.asarray(p, dtype=np.float32)
                          for p in chunk]   # the same objects when float32 (PointSamples.take knows them)
            else:
                array = np.asarray(chunk)
                frames = array if array.dtype == np.float32 else array.astype(np.float32)
            if f + len(frames) > codes.size:
                raise WriteError(f"more frames of points than the {codes.size} times", path=path)
            if bounds is None:
                if isinstance(frames, list):
                    bounds = np.array([[p.min(axis=0), p.max(axis=0)] for p in frames]).reshape(-1, 2, 3)
                else:
                    bounds = np.stack([frames.min(axis=1), frames.max(axis=1)], axis=1)   # (frames, 2, 3)
            bounds = np.ascontiguousarray(bounds, dtype=np.float32)
            with Sdf.ChangeBlock():
                for i in range(len(frames)):
                    code = float(codes[f])
                    value = samples.take(frames[i]) if given else None   # type: ignore[union-attr]
                    if value is None:
                        value = vt_array(Vt.Vec3fArray, frames[i])
                    layer.SetTimeSample(points_path, code, value)
                    layer.SetTimeSample(extent_path, code, vt_array(Vt.Vec3fArray, bounds[i]))
                    f += 1
            if save:
                _check(layer.Save(), "save the layer", path)   # crate appends the chunk and frees it
        if f != codes.size:
            raise WriteError(f"{f} frames of points for {codes.size} times", path=path, where=str(prim_path))


def _output_folder(path: Path) -> Path:
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise WriteError(f"folder {str(folder)!r} does not exist", path=path)
    return folder


def _install(final: Path, path: Path, folder: Path, files: dict[str, bytes]) -> None:
    """Move the finished file ``final`` onto ``path`` atomically, then the texture files next to it."""
    staged = folder / f".{path.name}.{os.getpid()}.tmp"
    shutil.move(str(final), staged)
    try:
        replace_file(staged, path)
    except OSError as exc:
        staged.unlink(missing_ok=True)
        raise WriteError(f"cannot write: {exc.strerror}", path=path) from exc
    if path.suffix.lower() != ".usdz":
        for rel, data in files.items():
            dest = folder / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            if not dest.exists() or dest.read_bytes() != data:
                write_files_atomically({dest: data})


def _save(stage, path: Path, files: dict[str, bytes]) -> None:
    """Export ``stage`` to ``path`` (format by extension; ``.usdz`` packaged) through a temporary file."""
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise WriteError(f"folder {str(folder)!r} does not exist", path=path)
    ext = path.suffix.lower()
    # A texture already there with the same bytes is left as it is (not written, so not checked).
    rewritten = [folder / rel for rel, data in files.items()
                 if ext != ".usdz" and not ((folder / rel).is_file() and (folder / rel).read_bytes() == data)]
    safety.check_outputs([path] + rewritten)
    with tempfile.TemporaryDirectory(prefix=".toolkit-usd-", dir=folder) as tmp:
        tmp_dir = Path(tmp)
        layer_name = path.stem + (".usdc" if ext in (".usdz", ".usd") else ext)
        layer_path = tmp_dir / layer_name
        for rel, data in files.items():
            (tmp_dir / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp_dir / rel).write_bytes(data)
        if not stage.GetRootLayer().Export(str(layer_path)):
            raise WriteError("OpenUSD could not export the layer", path=path)
        if ext == ".usdz":
            from pxr import UsdUtils

            package = tmp_dir / (path.stem + ".usdz")
            if not UsdUtils.CreateNewUsdzPackage(str(layer_path), str(package)):
                raise WriteError("OpenUSD could not create the usdz package", path=path)
            final = package
        elif ext == ".usd":
            final = tmp_dir / (path.stem + ".usd")
            os.replace(layer_path, final)
        else:
            final = layer_path
        _install(final, path, folder, files)


def _collect_textures(asset: Asset, output: Path | None = None) -> tuple[dict[str, str], dict[str, bytes]]:
    """Material name -> relative texture path, and relative path -> image bytes to write.

    Beside a ``.usda``/``.usdc``/``.usd`` ``output``, a texture file already there with other bytes is
    another output's (two assets converted into one folder whose materials share a name, as ``toolkit
    batch`` does): the new one takes another name instead of overwriting it, which silently changed the
    first file's look. A ``.usdz`` packages its textures, so nothing beside it is in the way."""
    source = asset.metadata.get("source")
    base = Path(source).parent if isinstance(source, str) else Path(".")
    folder = None if output is None or output.suffix.lower() == ".usdz" else output.parent
    textures: dict[str, str] = {}
    files: dict[str, bytes] = {}
    for mesh in asset.meshes:
        for material in mesh.materials:
            image = material.image_bytes(base)
            if image is not None and material.name not in textures:
                data, suffix = image
                stem = Path(material.base_color_texture).stem if material.base_color_texture else _prim_name(
                    material.name, "texture")
                rel = f"textures/{stem}{suffix}"
                while (rel in files and files[rel] != data) or _taken(folder, rel, data):
                    stem += "_"
                    rel = f"textures/{stem}{suffix}"
                textures[material.name] = rel
                files[rel] = data
    return textures, files


def _taken(folder: Path | None, rel: str, data: bytes) -> bool:
    """Whether ``folder/rel`` is a file holding other bytes than ``data``."""
    if folder is None:
        return False
    target = folder / rel
    try:
        return target.is_file() and target.read_bytes() != data
    except OSError:
        return True


# --- reading -------------------------------------------------------------------------------

def _to_numpy_matrices(values) -> np.ndarray:
    return np.swapaxes(np.array(values, dtype=np.float64).reshape(-1, 4, 4), -1, -2)


def _conversion(stage) -> np.ndarray:
    """The similarity ``A`` that takes the stage's space to ours (meters, +Y up)."""
    _, _, _, UsdGeom, _, _, _ = _pxr()
    scale = UsdGeom.GetStageMetersPerUnit(stage) or 1.0
    a = np.eye(4) * scale
    a[3, 3] = 1.0
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        rx = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=float)
        a = rx @ a
    return a


def _unsupported_up_axis(stage) -> str | None:
    """What to say of an authored ``upAxis`` other than Y or Z (the only values UsdGeom allows;
    OpenUSD hands back "X" or "invalid" as authored), which is read as Y; ``None`` when it is fine."""
    _, _, _, UsdGeom, _, _, _ = _pxr()
    axis = UsdGeom.GetStageUpAxis(stage)
    if axis in (UsdGeom.Tokens.y, UsdGeom.Tokens.z):
        return None
    return f"upAxis {str(axis)!r} is neither 'Y' nor 'Z' (the only values UsdGeom allows); the stage is read as Y-up"


def read(path: str | Path, *, fps: float | None = None, strict: bool = False, raw: bool = False,
         figure: str | int | None = None, **_: Any) -> Asset:
    """Read a UsdSkel stage (see :func:`_read`); OpenUSD's own errors become :class:`ReadError`.

    A stage with several skeletons (several characters) gives one asset holding every figure
    (:func:`toolkit.ops.scene.merge_figures`: one root hierarchy each); ``figure`` picks one
    instead (its prim path, its name or a 0-based index in :func:`figures` order).
    """
    from pxr import Tf

    try:
        first = _read(path, fps=fps, strict=strict, raw=raw, figure=figure)
        count = first.metadata.pop("skeleton_count", 1)
        if figure is not None or count <= 1:
            return first
        from ..ops.scene import merge_figures

        others = []
        for k in range(1, count):
            part = _read(path, fps=fps, strict=strict, raw=raw, figure=k)
            keep = [i for i, s in enumerate(part.skins) if s is not None]  # unbound meshes came with the first
            others.append(replace(part, meshes=tuple(part.meshes[i] for i in keep),
                                  skins=tuple(part.skins[i] for i in keep),
                                  metadata={**part.metadata, "report": []}))
        merged = merge_figures([first, *others])
        merged.metadata["report"].append(f"{count} figures (skeletons) read into one asset, one root each: "
                                         f"{', '.join(figures(path)[:5])}{' ...' if count > 5 else ''}")
        return merged
    except Tf.ErrorException as exc:
        raise ReadError(f"OpenUSD: {_last_line(exc)}", path=path) from exc


def _pick_figure(skeletons: list, figure: str | int | None, path: Path):
    """The skeleton prim ``figure`` names (path, name or index) among a stage's skeletons."""
    if figure is None:
        return skeletons[0] if skeletons else None
    paths = [str(s.GetPath()) for s in skeletons]
    names = [s.GetPrim().GetName() for s in skeletons]
    text = str(figure)
    if text in paths:
        return skeletons[paths.index(text)]
    if names.count(text) == 1:
        return skeletons[names.index(text)]
    if text.isdigit() and int(text) < len(skeletons):
        return skeletons[int(text)]
    listed = ", ".join(f"{i}: {p}" for i, p in enumerate(paths)) or "none"
    raise UsageError(f"--figure {figure!r}: the stage's skeletons are {listed}", path=path)


def figures(path: str | Path) -> list[str]:
    """Prim paths of a stage's skeletons, bound ones first: the choices of ``read(..., figure=)``."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    layers = _StageLayers(Path(path))
    try:
        stage = Usd.Stage.Open(layers.layers[0])
        layers.check_used(stage)
        return [str(s.GetPath()) for s in _stage_skeletons(stage, UsdSkel.Cache())[0]]
    finally:
        layers.release()


def _stage_skeletons(stage, cache) -> tuple[list, dict]:
    """Every skeleton of a stage (those bound under a SkelRoot first) and each one's bindings."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    skel_roots = [p for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    for r in skel_roots:
        cache.Populate(UsdSkel.Root(r), Usd.TraverseInstanceProxies())
    skeletons: list = []
    bindings: dict[str, list] = {}
    for r in skel_roots:
        for binding in cache.ComputeSkelBindings(UsdSkel.Root(r), Usd.TraverseInstanceProxies()):
            key = str(binding.GetSkeleton().GetPath())
            if key not in bindings:
                skeletons.append(binding.GetSkeleton())
                bindings[key] = []
            bindings[key].append(binding)
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Skeleton) and str(prim.GetPath()) not in bindings:
            skeletons.append(UsdSkel.Skeleton(prim))
            bindings[str(prim.GetPath())] = []
    return skeletons, bindings


def _package_file(identifier: str) -> str:
    """The file itself of a layer or asset path inside a package (``a.usdz[b.usda]`` -> ``a.usdz``)."""
    return identifier.split("[", 1)[0]


class _StageLayers:
    """The layers a stage will compose, checked before any of them is read.

    Walks sublayers, references and payloads (in every variant) from the root layer. A layer outside
    the stage's folder (or the folders :mod:`toolkit.safety` allows) is refused, or with
    ``skip_outside`` muted so it is never read; missing layers are muted too, and collected into one
    warning instead of one OpenUSD warning each.
    """

    def __init__(self, path: Path) -> None:
        from pxr import Sdf

        self.path = path
        self.root = path.resolve().parent
        self.layers: list = []        # kept alive so the stage reuses them
        self.muted: list[str] = []
        self._muted: set[str] = set()
        self.missing: list[str] = []
        try:
            top = Sdf.Layer.FindOrOpen(str(path))
        except Exception as exc:  # pxr raises Tf.ErrorException
            raise ReadError(f"OpenUSD cannot open the file: {_last_line(exc)}", path=path) from exc
        if top is None:
            raise ReadError("OpenUSD cannot open the file", path=path)
        seen = {top.identifier}
        queue = [top]
        self.layers.append(top)
        while queue:
            layer = queue.pop()
            source = _package_file(layer.realPath or "") or str(path)
            for asset in sorted(layer.GetCompositionAssetDependencies()):
                if not asset:
                    continue
                where = f"composition arc @{asset}@"
                if asset.startswith("`"):
                    raise ReadError(f"asset path expressions are not followed ({asset[:80]})", path=source,
                                    where=where)
                anchored = layer.ComputeAbsolutePath(asset)
                if not os.path.isabs(_package_file(anchored)):
                    anchored = os.path.join(os.path.dirname(_package_file(layer.realPath or str(path))), asset)
                if anchored in seen:
                    continue
                seen.add(anchored)
                outer = _package_file(anchored)
                if not os.path.isfile(outer):  # OpenUSD warns about it; the warnings are collected
                    self.missing.append(asset)
                    continue
                if safety.confine(outer, root=self.root, source=source, where=where) is None:
                    self._mute(anchored, asset)
                    continue
                if len(self.layers) >= limit("layers"):
                    raise ReadError(f"more than {limit('layers')} layers (set TOOLKIT_MAX_LAYERS to raise the "
                                    f"limit)", path=path, where=where)
                safety.note_read(outer)
                try:
                    child = Sdf.Layer.FindOrOpen(anchored)
                except Exception as exc:
                    raise ReadError(f"OpenUSD cannot open layer @{asset}@: {_last_line(exc)}", path=source,
                                    where=where) from exc
                if child is not None and child.identifier not in seen:
                    seen.add(child.identifier)
                    self.layers.append(child)
                    queue.append(child)

    def _mute(self, *identifiers: str) -> None:
        from pxr import Sdf

        for identifier in identifiers:
            if identifier not in self._muted:
                Sdf.Layer.AddToMutedLayers(identifier)
                self.muted.append(identifier)
                self._muted.add(identifier)

    def release(self) -> None:
        """Unmute what was muted (muting is global to the process)."""
        from pxr import Sdf

        for identifier in self.muted:
            Sdf.Layer.RemoveFromMutedLayers(identifier)
        self.muted.clear()
        self._muted.clear()

    def check_used(self, stage) -> None:
        """After composing: every layer used is one that was checked (or the session layer)."""
        muted = set(self.muted)
        for layer in stage.GetUsedLayers():
            ident = layer.identifier
            if layer.anonymous or ident in muted:
                continue
            outer = _package_file(layer.realPath or ident)
            if outer and os.path.isabs(outer):
                safety.confine(outer, root=self.root, source=self.path, where=f"layer @{ident}@")

    def findings(self) -> list[Finding]:
        if not self.missing:
            return []
        shown = ", ".join(f"@{m}@" for m in self.missing[:5])
        return [Finding("USD_LAYER_MISSING", "warning", f"{len(self.missing)} layers the stage refers to do not "
                        f"exist: {shown}{' ...' if len(self.missing) > 5 else ''}", "stage",
                        count=len(self.missing))]


def _last_line(exc: BaseException) -> str:
    """What went wrong, in OpenUSD's words: the first error's own message (a Tf.ErrorException holds
    Tf.Error objects; the first is the cause, e.g. the text parser's 'file:line:column: Expected ...'),
    else the last line of the exception's text. The last line of a parse error's text is a lone quote."""
    for error in getattr(exc, "args", ()):
        commentary = str(getattr(error, "commentary", "") or "").strip()
        if commentary:
            return commentary
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1] if lines else type(exc).__name__


class _CapturedStderr:
    """OpenUSD prints its warnings straight to file descriptor 2: collect them instead (one summary)."""

    def __enter__(self) -> "_CapturedStderr":
        import sys

        sys.stderr.flush()
        self.file = tempfile.TemporaryFile()
        try:
            self.saved = os.dup(2)
            os.dup2(self.file.fileno(), 2)
        except OSError:
            self.saved = None
        return self

    def __exit__(self, *exc_info: Any) -> None:
        if self.saved is not None:
            os.dup2(self.saved, 2)
            os.close(self.saved)
        self.file.seek(0)
        self.count, self.first, others = 0, None, []
        for raw in self.file:  # line by line: a flood of warnings can be megabytes
            line = raw.decode("utf-8", "replace").rstrip("\n")
            if line.startswith(_USD_DIAGNOSTICS):
                self.count += 1
                self.first = self.first or line
            elif line.strip() and not line.startswith("\t") and len(others) < 100:
                others.append(line)
        self.file.close()
        if others:  # what others printed meanwhile (our own log lines) goes out as it was
            try:
                os.write(2, ("\n".join(others) + "\n").encode("utf-8", "replace"))
            except OSError:
                pass

    def summary(self) -> str | None:
        if not self.count:
            return None
        first = self.first.split(" -- ", 1)[-1][:300]
        return f"OpenUSD reported {self.count} problems; the first: {first}"


_USD_DIAGNOSTICS = ("Warning:", "Error:", "Coding Error:", "Runtime Error:", "Error in ", "Warning in ")


def _read(path: str | Path, *, fps: float | None, strict: bool, raw: bool,
          figure: str | int | None = None) -> Asset:
    """Read the first skeleton of a UsdSkel stage, the meshes bound to it, and its animation.

    ``raw=True`` (for validation) keeps the weights as authored and records
    UsdSkel-specific problems as findings in ``asset.metadata["findings"]``.

    Unskinned meshes are read too (their world transform baked in). Polygons
    are fan-triangulated; face-varying normals and UVs split vertices
    (``Mesh.source_vertex`` keeps the USD point index).
    """
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    path = Path(path)
    captured = _CapturedStderr()
    with captured:
        layers = _StageLayers(path)
        try:
            try:
                stage = Usd.Stage.Open(layers.layers[0])
            except Exception as exc:  # pxr raises Tf.ErrorException
                raise ReadError(f"OpenUSD cannot open the file: {_last_line(exc)}", path=path) from exc
            if stage is None:
                raise ReadError("OpenUSD cannot open the file", path=path)
            layers.check_used(stage)
            asset = _read_stage(stage, path, fps=fps, strict=strict, raw=raw, figure=figure)
        finally:
            layers.release()
    extra = layers.findings()
    note = captured.summary()
    if note:
        log.warning("%s: %s", path, note)
        asset.metadata.setdefault("report", []).append(note)
        extra.append(Finding("USD_WARNINGS", "warning", note, "stage", count=captured.count))
    if raw and extra:
        asset.metadata["findings"] = list(asset.metadata.get("findings") or []) + extra
    return asset


def _read_stage(stage, path: Path, *, fps: float | None, strict: bool, raw: bool,
                figure: str | int | None = None) -> Asset:
    """The asset of an opened (and checked) stage; see :func:`_read`."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    conv = _conversion(stage)
    conv_inv = np.linalg.inv(conv)
    findings = _stage_findings(stage) if raw else []
    tcps = stage.GetTimeCodesPerSecond()
    cache = UsdSkel.Cache()
    report: list[str] = []
    if tcps <= 0:
        # usd-wg's timeCodesPerSecond_0/-1.usda: OpenUSD takes them as authored; times would divide by zero or
        # run backwards (a clip failed with "times must increase strictly").
        report.append(f"timeCodesPerSecond {tcps:g} is not positive; time codes are read at 24 per second "
                      f"(OpenUSD's fallback rate)")
        log.warning("%s: %s", path, report[-1])
        tcps = 24.0
    bad_axis = _unsupported_up_axis(stage)
    if bad_axis:
        report.append(bad_axis)
        log.warning("%s: %s", path, bad_axis)
    skeletons, all_bindings = _stage_skeletons(stage, cache)
    placeholders: set[str] = set()
    if figure is None:  # a Skeleton prim with no joints (a placeholder) is not the figure: skip it
        # ... unless it drives blend shapes (OpenUSD's own blend-shape tests bind their meshes so): that one is
        # read as a figure with one static joint, or its meshes and their weights' animation would be lost.
        empty = [str(s.GetPath()) for s in skeletons if not s.GetJointsAttr().Get()
                 and not _drives_blend_shapes(all_bindings[str(s.GetPath())])]
        if empty:
            report.append(f"{len(empty)} skeletons have no joints and are not read: {', '.join(empty[:5])}"
                          f"{' ...' if len(empty) > 5 else ''}")
            skeletons = [s for s in skeletons if str(s.GetPath()) not in empty]
            placeholders = set(empty)
    skel_prim = _pick_figure(skeletons, figure, path)
    bindings = all_bindings[str(skel_prim.GetPath())] if skel_prim is not None else []
    if skel_prim is not None and figure is not None:
        others = [str(s.GetPath()) for s in skeletons if s.GetPath() != skel_prim.GetPath()]
        if others:
            report.append(f"{len(others)} other skeletons are not read (--figure picked "
                          f"{skel_prim.GetPath()}): {', '.join(others[:5])}{' ...' if len(others) > 5 else ''}")
    skeleton = None
    animations: list[Animation] = []
    skel_world = np.eye(4)
    to_world = conv
    moving = None
    # Exporters (Blender's) author every xformOp as time samples only, with no default value: at the
    # Default time code those ops are absent (identity). Static transforms are read at the earliest time,
    # the first sample of a sampled op and the default of any other, as a consumer showing frame 0 does.
    xcache = UsdGeom.XformCache(Usd.TimeCode.EarliestTime())
    jointless = skel_prim is not None and not skel_prim.GetJointsAttr().Get()
    if jointless:
        skel_query = cache.GetSkelQuery(skel_prim)
        perm = np.zeros(0, dtype=np.int64)  # no USD joints: meshes without influences bind to joint 0
        skel_world = _to_numpy_matrices([xcache.GetLocalToWorldTransform(skel_prim.GetPrim())])[0]
        to_world = conv @ skel_world
        skeleton, animations = _jointless_figure(skel_prim, skel_query.GetAnimQuery(), conv @ skel_world @ conv_inv,
                                                 fps or stage.GetFramesPerSecond() or tcps, tcps)
        report.append(f"{skel_prim.GetPath()}: a skeleton without joints that drives blend shapes; read with one "
                      f"static joint {skeleton.names[0]!r} at its transform")
    elif skel_prim is not None:
        skel_query = cache.GetSkelQuery(skel_prim)
        topology = skel_query.GetTopology()
        ok, why = topology.Validate()
        if not ok:
            raise ReadError(f"invalid skeleton topology: {why}", path=path, where=str(skel_prim.GetPath()))
        order = [str(j) for j in skel_query.GetJointOrder()]
        parents_usd = np.array(topology.GetParentIndices(), dtype=np.int64)
        skel_world = _to_numpy_matrices([xcache.GetLocalToWorldTransform(skel_prim.GetPrim())])[0]
        # Parents-first reorder (UsdSkel allows any order where parents come before children already,
        # but be safe).
        perm = _parents_first(parents_usd)
        inv_perm = np.argsort(perm)
        parents = np.array([-1 if parents_usd[i] < 0 else inv_perm[parents_usd[i]] for i in perm])
        names_full = [order[i] for i in perm]
        short = [n.rsplit("/", 1)[-1] for n in names_full]
        names = short if len(set(short)) == len(short) else [n.replace("/", "_") for n in names_full]
        bind_attr = skel_prim.GetBindTransformsAttr().Get()
        rest_attr = skel_prim.GetRestTransformsAttr().Get()
        bind = _to_numpy_matrices(bind_attr)[perm] if bind_attr and len(bind_attr) == len(order) else None
        rest_local = None
        if rest_attr and len(rest_attr) == len(order):
            rest_local = _to_numpy_matrices(rest_attr)[perm]
        elif bind is not None:
            rest_local = _local_from_world(parents, bind)
            report.append("skeleton has no restTransforms; rest pose taken from the bind pose")
        else:
            # UsdSkel poses such a skeleton from its animation alone: take the rest pose from the
            # animation's first sample (or its default values), else identity joints.
            rest_local = _animation_rest(skel_query, perm, len(order))
            report.append("skeleton has neither restTransforms nor bindTransforms; rest pose taken from "
                          + ("its animation" if rest_local is not None else "identity joint transforms"))
            if rest_local is None:
                rest_local = np.tile(np.eye(4), (len(order), 1, 1))
        if bind is None:
            report.append("skeleton has no bindTransforms; bound at the rest pose")
        # Our joint frames are the stage's conjugated by A (units, up axis): L' = A L A^-1; the roots
        # also take the skeleton prim's world transform W, and so do the bind transforms.
        with np.errstate(over="ignore", invalid="ignore"):  # absurd values overflow; Skeleton reports Inf
            to_world = conv @ skel_world
            roots_mask = parents < 0
            rest_local = conv @ rest_local @ conv_inv
            rest_local[roots_mask] = to_world @ (conv_inv @ rest_local[roots_mask] @ conv) @ conv_inv
            bind_world = None if bind is None else to_world @ bind @ conv_inv
        sheared = [_shear_lost(rest_local[roots_mask])]
        source = skel_prim.GetPrim().GetCustomDataByKey("toolkit:sourceNames")
        skeleton = Skeleton(names=names, parents=parents, rest_local=rest_local, bind_world=bind_world,
                            source_names=list(source) if source and len(source) == len(names) else None)
        skeleton, mapped = canonicalize_names(skeleton)
        if mapped:
            report.append(mapped)
        moving = _skeleton_world_samples(skel_prim.GetPrim())

        def to_clip(anim_prim, samples: list[float], locals_usd: np.ndarray,
                    shapes: tuple[tuple[str, ...], np.ndarray | None] = ((), None)) -> Animation:
            """A clip from joint-local matrices (F, J, 4, 4) in the stage's space and skeleton order."""
            locals_ = conv @ locals_usd[:, perm] @ conv_inv
            # An animated transform above the Skeleton (an armature object's keys) moves the roots per frame.
            frame_world = (conv @ moving(samples))[:, None] if moving is not None else to_world
            locals_[:, roots_mask] = frame_world @ (conv_inv @ locals_[:, roots_mask] @ conv) @ conv_inv
            sheared.append(_shear_lost(locals_[:, roots_mask]))
            tra, rot, scl = decompose_trs(locals_)
            name = anim_prim.GetCustomDataByKey("toolkit:name") if anim_prim else None
            custom_fps = anim_prim.GetCustomDataByKey("toolkit:fps") if anim_prim else None
            clip_fps = float(fps or custom_fps or stage.GetFramesPerSecond() or tcps)
            return Animation(name=str(name or (anim_prim.GetName() if anim_prim else "anim")),
                             fps=clip_fps, times=np.asarray(samples, float) / tcps,
                             rotations=make_sign_continuous(rot, axis=0), translations=tra, scales=scl,
                             blend_shape_names=shapes[0], blend_shape_weights=shapes[1])

        anim_query = skel_query.GetAnimQuery()
        bound_anim = anim_query.GetPrim() if anim_query else None
        if anim_query:
            samples = sorted(set(anim_query.GetJointTransformTimeSamples())
                             | set(anim_query.GetBlendShapeWeightTimeSamples()))
            codes = [Usd.TimeCode(t) for t in samples]
            if not samples and _has_default_pose(anim_query):
                # a posed skeleton without time samples: a one-frame clip at time 0 (docs/formats.md)
                codes, samples = [Usd.TimeCode.Default()], [0.0]
                report.append(f"{bound_anim.GetPath()}: the animation holds default values only; read as a "
                              f"one-frame clip (a static pose)")
            if samples:
                animations.append(to_clip(bound_anim, samples, np.array(
                    [_to_numpy_matrices(skel_query.ComputeJointLocalTransforms(code)) for code in codes]),
                    _blend_weights(anim_query, codes)))
        # Further SkelAnimations over this skeleton's joints (clips a writer left unbound) are clips too.
        usd_rest = rest_attr if rest_attr and len(rest_attr) == len(order) else None
        for prim in stage.Traverse():
            if not prim.IsA(UsdSkel.Animation) or (bound_anim and prim == bound_anim) or usd_rest is None:
                continue
            clip = _read_other_animation(cache, prim, order, _to_numpy_matrices(usd_rest))
            if clip is not None:
                query = cache.GetAnimQuery(UsdSkel.Animation(prim))
                animations.append(to_clip(prim, *clip, _blend_weights(
                    query, [Usd.TimeCode(s) for s in clip[0]] if query.GetJointTransformTimeSamples() or
                    query.GetBlendShapeWeightTimeSamples() else [Usd.TimeCode.Default()])))
        if max(sheared) > 1e-6:
            # usd-wg's complex_transform.usda ops (a shear, or a non-uniform scale under which a root joint
            # rotates) on the SkelRoot or above: joints are translation/rotation/scale and hold no shear.
            report.append(f"{skel_prim.GetPath()}: the transform above the skeleton (a shear, or a non-uniform "
                          f"scale its root joints rotate under) makes sheared root joints, which translation/"
                          f"rotation/scale joints cannot hold; the shear is dropped (up to {max(sheared):.2g} of "
                          f"each axis), so the figure deforms differently from UsdSkel. Freeze that transform "
                          f"into the geometry and skeleton, or keep it a similarity")
            log.warning("%s: %s", path, report[-1])
    meshes, skins = [], []
    bound_paths = set()
    for binding in bindings:
        for skinning_query in binding.GetSkinningTargets():
            prim = skinning_query.GetPrim()
            if not prim.IsA(UsdGeom.Mesh):
                report.append(f"{prim.GetPath()}: skinned prim is not a Mesh; skipped")
                bound_paths.add(prim.GetPath())  # not static geometry either: UsdSkel moves it
                continue
            method = str(skinning_query.GetSkinningMethod() or USD_LINEAR)
            if method not in (USD_LINEAR, USD_DUAL_QUATERNION):
                report.append(f"{prim.GetPath()}: unknown skinningMethod {method!r}; read as {USD_LINEAR}")
                log.warning("%s: %s", path, report[-1])
            try:
                mesh, skin = _read_skinned_mesh(prim, skinning_query, skel_query, perm, conv, conv @ skel_world,
                                                path, strict, report, raw=raw)
            except _UnskinnedByUsdSkel as exc:
                if raw or strict:
                    if not raw:
                        raise
                    findings.append(Finding("USD_INFLUENCES_INVALID", "error", exc.message, str(prim.GetPath())))
                    continue
                # UsdSkel warns and leaves such a mesh as authored: the static-geometry pass below reads it so.
                report.append(f"{prim.GetPath()}: {exc.message}; not skinned (UsdSkel leaves it unskinned too), "
                              f"read as static geometry")
                log.warning("%s: %s", path, report[-1])
                continue
            except ReadError as exc:
                if not raw:
                    raise
                findings.append(Finding("USD_INFLUENCES_INVALID", "error", exc.message, str(prim.GetPath())))
                continue
            if skinning_query.HasBlendShapes():
                mesh = replace(mesh, blend_shapes=_read_blend_shapes(stage, prim, skinning_query, mesh, conv,
                                                                     path, report))
            meshes.append(mesh)
            skins.append(skin)
            bound_paths.add(prim.GetPath())
    if skeleton is not None and any(k is not None and np.any(k.joint_indices == skeleton.joint_count) for k in skins):
        skeleton, animations = _with_neutral_joint(skeleton, animations, to_world,
                                                   None if moving is None else (lambda t: conv @ moving(t)), tcps)
        report.append(f"points bound to no joint (vertices without weights, meshes bound for their blend shapes "
                      f"only) are bound to a joint {skeleton.names[-1]!r} added at the skeleton's own transform: "
                      f"they stay where they are, as in Blender (UsdSkel would collapse vertices without weights "
                      f"onto the skeleton's origin)")
    # Meshes another figure's skeleton skins belong to that figure (read with it), not static geometry here.
    # Those a placeholder skeleton (no joints, no blend shapes) binds are static geometry: UsdSkel leaves them so.
    other_figures = {q.GetPrim().GetPath() for key, found in all_bindings.items()
                     if (skel_prim is None or key != str(skel_prim.GetPath())) and key not in placeholders
                     for binding in found for q in binding.GetSkinningTargets()}
    unsupported: list[str] = []
    hidden: list[str] = []
    for prim in stage.Traverse():
        # Static geometry: gprims that neither this skeleton nor another figure binds.
        if not prim.IsA(UsdGeom.Gprim) or prim.GetPath() in bound_paths or prim.GetPath() in other_figures:
            continue
        not_drawn = _not_drawn(prim)
        if not_drawn:
            hidden.append(f"{prim.GetPath()} ({not_drawn})")
        elif not prim.IsA(UsdGeom.Mesh) and not prim.IsA(UsdGeom.Cube):
            unsupported.append(f"{prim.GetPath()} ({prim.GetTypeName()})")
        else:
            world = conv @ _to_numpy_matrices([xcache.GetLocalToWorldTransform(prim)])[0]
            follows = _follows_joint(prim, skeleton, animations[0], tcps, conv) if animations else None
            read_geometry = _read_mesh_geometry if prim.IsA(UsdGeom.Mesh) else _read_cube
            mesh = read_geometry(prim, world if follows is None else follows[1], path)
            if mesh is not None and follows is None and _skeleton_world_samples(prim) is not None:
                # usd-wg's animated_cube_translation.usda: a rigidly animated prop with no skeleton to ride on.
                report.append(f"{prim.GetPath()}: its transform (or a parent's) is animated; it is read where it "
                              f"is at the earliest time code and that motion is not kept (only skeletons "
                              f"animate in the model)")
                log.warning("%s: %s", path, report[-1])
            if mesh is not None:
                meshes.append(mesh)
                skins.append(None if follows is None else Skin(
                    joint_indices=np.full((mesh.vertex_count, 1), follows[0], dtype=np.int64),
                    weights=np.ones((mesh.vertex_count, 1))))
                if follows is not None:
                    report.append(f"{prim.GetPath()}: its animated transform follows joint "
                                  f"{skeleton.names[follows[0]]!r}; read as rigidly bound to it")
    # What a viewer does not draw by default (Blender's importer leaves these out too): a guide-purpose prim
    # (usd-wg's purpose.usda) or an invisible one is no part of the model. Only Mesh and Cube become
    # geometry; the other gprims would need a tessellation of their own.
    for said, prims in (("not read, as no viewer draws them", hidden),
                        ("gprims other than Mesh and Cube are not read", unsupported)):
        if prims:
            report.append(f"{said}: {', '.join(prims[:8])}" + (f" and {len(prims) - 8} more" if len(prims) > 8 else ""))
            log.warning("%s: %s", path, report[-1])
    return Asset(skeleton=skeleton, meshes=tuple(meshes), skins=tuple(skins), animations=tuple(animations),
                 metadata={"source": str(path), "source_format": "usd", "units": "m", "up_axis": "Y",
                           "report": report, "findings": findings, "skeleton_count": len(skeletons)})




def _drives_blend_shapes(bindings: list) -> bool:
    """Whether any Mesh these skeleton bindings skin has blend shapes (``skel:blendShapes``)."""
    _, _, _, UsdGeom, _, _, _ = _pxr()
    return any(q.HasBlendShapes() and q.GetPrim().IsA(UsdGeom.Mesh) and q.GetBlendShapeTargetsRel().GetTargets()
               and _length(_static_value(UsdGeom.Mesh(q.GetPrim()).GetPointsAttr())) > 0
               for binding in bindings for q in binding.GetSkinningTargets())


def _jointless_figure(skel_prim, anim_query, at: np.ndarray, fps: float, tcps: float
                      ) -> tuple[Skeleton, list[Animation]]:
    """A Skeleton prim without joints that drives blend shapes, as a figure: one joint resting and bound at
    ``at`` (the prim's world transform, our space; shape (4, 4)) and, when its animation has blend-shape
    weights, one clip of them (every weight sample; the joint stays put)."""
    from pxr import Usd

    skeleton = Skeleton(names=[skel_prim.GetPrim().GetName()], parents=np.array([-1]), rest_local=at[None],
                        bind_world=at[None])
    if not anim_query or not anim_query.GetBlendShapeOrder():
        return skeleton, []
    samples = sorted(anim_query.GetBlendShapeWeightTimeSamples())
    codes = [Usd.TimeCode(t) for t in samples] or [Usd.TimeCode.Default()]
    names, weights = _blend_weights(anim_query, codes)
    tra, rot, scl = decompose_trs(np.broadcast_to(at, (len(codes), 1, 4, 4)))
    prim = anim_query.GetPrim()
    name = prim.GetCustomDataByKey("toolkit:name") or prim.GetName()
    return skeleton, [Animation(name=str(name), fps=float(fps), times=np.asarray(samples or [0.0], float) / tcps,
                                rotations=rot, translations=tra, scales=scl, blend_shape_names=names,
                                blend_shape_weights=weights)]


def _skeleton_world_samples(prim) -> Callable[[list[float]], np.ndarray] | None:
    """``times -> (F, 4, 4)`` local-to-world of ``prim`` at those time codes, or ``None`` when no
    transform on it or above it may vary over time (UsdSkel poses a skeleton in its prim's space at
    each time, so an animated SkelRoot or Xform above the Skeleton moves the whole figure)."""
    from pxr import Usd, UsdGeom

    p = prim
    varying = False
    while p and not p.IsPseudoRoot():
        if p.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(p).TransformMightBeTimeVarying():
            varying = True
            break
        p = p.GetParent()
    if not varying:
        return None

    def at(times: list[float]) -> np.ndarray:
        return _world_over_time(prim, [Usd.TimeCode(t) for t in times] if times else [Usd.TimeCode.EarliestTime()])

    return at


def _world_over_time(prim, codes: list) -> np.ndarray:
    """(F, 4, 4) local-to-world transforms of ``prim`` (the stage's space) at ``codes``, one XformCache moved in time."""
    from pxr import UsdGeom

    cache = UsdGeom.XformCache()
    frames = []
    for code in codes:
        cache.SetTime(code)
        frames.append(cache.GetLocalToWorldTransform(prim))
    return _to_numpy_matrices(frames)


def _with_neutral_joint(skeleton: Skeleton, animations: list[Animation], to_world: np.ndarray,
                        moving: Callable[[list[float]], np.ndarray] | None, tcps: float
                        ) -> tuple[Skeleton, list[Animation]]:
    """``skeleton`` with one more root joint, bound and resting at ``to_world`` (the skeleton prim's
    world, our space), and every clip holding it there (or following ``moving``, time codes -> (F, 4, 4)).

    Points bound to it alone keep their place relative to the skeleton prim, as Blender's armature
    modifier leaves vertices without weights (its glTF exporter adds the same ``neutral_bone``).
    """
    name = "neutral_bone"
    while name in skeleton.names:
        name += "_"
    grown = replace(skeleton, names=tuple(skeleton.names) + (name,), parents=np.append(skeleton.parents, -1),
                    rest_local=np.concatenate([skeleton.rest_local, to_world[None]]),
                    bind_world=np.concatenate([skeleton.bind_world, to_world[None]]),
                    source_names=None if skeleton.source_names is None
                    else tuple(skeleton.source_names) + (name,))
    clips = []
    for clip in animations:
        frames = clip.frame_count
        local = moving(list(clip.times * tcps)) if moving is not None else np.broadcast_to(to_world, (frames, 4, 4))
        t, r, sc = decompose_trs(np.asarray(local))
        scales = clip.scales if clip.scales is not None else np.ones(clip.translations.shape)
        clips.append(replace(clip, rotations=np.concatenate([clip.rotations, r[:, None]], axis=1),
                             translations=np.concatenate([clip.translations, t[:, None]], axis=1),
                             scales=np.concatenate([scales, sc[:, None]], axis=1)))
    return grown, clips


def _follows_joint(prim, skeleton: Skeleton | None, clip: Animation, tcps: float,
                   conv: np.ndarray) -> tuple[int, np.ndarray] | None:
    """``(joint, bind-space transform of the mesh's points)`` for an unbound mesh whose time-sampled
    transform moves rigidly with one joint over ``clip``, else ``None``.

    USD has no parenting to a joint: Blender's exporter writes a mesh parented to a bone as an
    Xform with the bone's motion baked into time samples. As a static mesh it would stand still
    while the figure moves (0.15 m off Blender); bound with weight 1 to the joint it follows, it
    moves as in Blender, in glTF (a child node of the joint) and under UsdSkel once written.
    """
    from pxr import Usd, UsdGeom

    if skeleton is None or clip.frame_count < 2 or not UsdGeom.Xformable(prim).TransformMightBeTimeVarying() \
            and not _skeleton_world_samples(prim):
        return None
    from ..ops.fk import forward_kinematics

    codes = clip.times * tcps
    mesh_world = conv @ _world_over_time(prim, [Usd.TimeCode(float(c)) for c in codes])
    joints = forward_kinematics(skeleton, clip)  # (F, J, 4, 4), our space
    with np.errstate(all="ignore"):
        offsets = np.linalg.inv(joints) @ mesh_world[:, None]  # (F, J, 4, 4): constant for the followed joint
    spread = np.nan_to_num(np.abs(offsets - offsets[:1]).max(axis=(0, 2, 3)), nan=np.inf)
    moved = np.abs(mesh_world - mesh_world[:1]).max()
    j = int(np.argmin(spread))
    if moved < 1e-6 or spread[j] > 1e-4 * max(1.0, float(np.abs(offsets[0, j]).max())):
        return None
    return j, skeleton.bind_world[j] @ offsets[0, j]


def _read_other_animation(cache, prim, skel_order: list[str], rest_usd: np.ndarray
                          ) -> tuple[list[float], np.ndarray] | None:
    """Samples and joint-local matrices (F, J, 4, 4), skeleton order, of an unbound SkelAnimation.

    Joints the animation does not name keep their rest transforms. ``None`` when the
    animation names joints the skeleton does not have (it belongs to another skeleton).
    """
    from pxr import Usd, UsdSkel

    query = cache.GetAnimQuery(UsdSkel.Animation(prim))
    if not query:
        return None
    anim_order = [str(j) for j in query.GetJointOrder()]
    lookup = {n: i for i, n in enumerate(skel_order)}
    if not anim_order or any(n not in lookup for n in anim_order):
        return None
    samples = sorted(set(query.GetJointTransformTimeSamples()) | set(query.GetBlendShapeWeightTimeSamples()))
    codes = [Usd.TimeCode(s) for s in samples] or [Usd.TimeCode.Default()]
    target = np.array([lookup[n] for n in anim_order])
    frames = np.repeat(rest_usd[None], len(codes), axis=0)
    for f, code in enumerate(codes):
        values = query.ComputeJointLocalTransforms(code)
        if values is None or len(values) != len(anim_order):
            return None
        frames[f, target] = _to_numpy_matrices(values)
    return (samples or [0.0]), frames


def _blend_weights(anim_query, codes) -> tuple[tuple[str, ...], np.ndarray | None]:
    """Blend-shape channel names and weights (F, S) of a SkelAnimation at ``codes``."""
    names = tuple(str(n) for n in anim_query.GetBlendShapeOrder())
    if not names:
        return (), None
    rows = []
    for code in codes:
        values = anim_query.ComputeBlendShapeWeights(code)
        rows.append(np.zeros(len(names)) if values is None or len(values) != len(names)
                    else np.asarray(values, dtype=np.float64))
    return names, np.array(rows)


def _read_blend_shapes(stage, prim, skinning_query, mesh: Mesh, conv: np.ndarray, path: Path,
                       report: list[str]) -> tuple[BlendShape, ...]:
    """The mesh's ``BlendShape`` targets in the toolkit's space and vertex order (split vertices too)."""
    from pxr import UsdSkel

    names = [str(n) for n in skinning_query.GetBlendShapeOrder()]
    targets = UsdSkel.BindingAPI(prim).GetBlendShapeTargetsRel().GetTargets()
    where = str(prim.GetPath())
    if len(targets) != len(names):
        report.append(f"{where}: {len(names)} skel:blendShapes for {len(targets)} targets; blend shapes dropped")
        log.warning("%s: %s", path, report[-1])
        return ()
    source = mesh.source_vertex if mesh.source_vertex is not None else np.arange(mesh.vertex_count)
    n_points = int(source.max()) + 1 if source.size else 0
    linear = conv[:3, :3]
    rotation = linear / np.linalg.norm(linear[:, 0])
    # USD point index -> our vertices (a point split at seams becomes several vertices).
    order = np.argsort(source, kind="stable")
    starts = np.searchsorted(source[order], np.arange(n_points + 1))

    def expand(indices: np.ndarray, values: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        counts = starts[indices + 1] - starts[indices]
        ours = order[np.concatenate([np.arange(starts[i], starts[i + 1]) for i in indices])] if indices.size \
            else np.zeros(0, np.int64)
        return ours, np.repeat(values, counts, axis=0) @ matrix.T

    shapes = []
    for name, target in zip(names, targets):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        if not shape:
            report.append(f"{where}: blend shape target {target} is not a BlendShape; skipped")
            continue
        offsets = np.asarray(shape.GetOffsetsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        raw_indices = shape.GetPointIndicesAttr().Get()
        if not offsets.size and raw_indices is not None and len(raw_indices):
            # No offsets, only normalOffsets or inbetweens (OpenUSD's blendshapesWithNormals test): UsdSkel
            # reads the points as not moving; skipping the shape lost its normals and inbetweens.
            offsets = np.zeros((len(raw_indices), 3))
        indices = np.arange(offsets.shape[0]) if raw_indices is None or len(raw_indices) == 0 else \
            np.asarray(raw_indices, dtype=np.int64)
        ok = indices.size == offsets.shape[0] and (indices.size == 0 or (indices.min() >= 0 and
                                                                          indices.max() < n_points))
        if not ok:
            report.append(f"{target}: pointIndices do not match the offsets or the mesh's {n_points} points; "
                          f"skipped")
            log.warning("%s: %s", path, report[-1])
            continue
        rows, moved = expand(indices, offsets, linear)
        normal_values = shape.GetNormalOffsetsAttr().Get()
        normals = None
        if normal_values is not None and len(normal_values) == offsets.shape[0]:
            normals = expand(indices, np.asarray(normal_values, dtype=np.float64).reshape(-1, 3), rotation)[1]
        inbetweens = []
        for inbetween in shape.GetInbetweens():
            values = inbetween.GetOffsets()
            if values is None or len(values) != offsets.shape[0]:
                continue
            between_normals = inbetween.GetNormalOffsets()
            inbetweens.append(Inbetween(float(inbetween.GetWeight()),
                                        expand(indices, np.asarray(values, np.float64).reshape(-1, 3), linear)[1],
                                        None if between_normals is None or len(between_normals) != offsets.shape[0]
                                        else expand(indices, np.asarray(between_normals, np.float64)
                                                    .reshape(-1, 3), rotation)[1]))
        default = shape.GetPrim().GetCustomDataByKey("toolkit:defaultWeight")
        shapes.append(BlendShape(name=name, offsets=moved, indices=rows, normal_offsets=normals,
                                 inbetweens=tuple(inbetweens), default_weight=float(default or 0.0)))
    return tuple(shapes)

def _has_default_pose(anim_query) -> bool:
    """Whether a SkelAnimation without time samples still poses its joints through default values."""
    prim = anim_query.GetPrim()
    if not prim:
        return False
    from pxr import UsdSkel

    anim = UsdSkel.Animation(prim)
    return any(attr.HasAuthoredValue() for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(),
                                                    anim.GetScalesAttr()))


def _animation_rest(skel_query, perm: np.ndarray, count: int) -> np.ndarray | None:
    """Local joint transforms (J, 4, 4) of a skeleton's animation at its first sample, or None."""
    from pxr import Usd

    anim_query = skel_query.GetAnimQuery()
    if not anim_query:
        return None
    samples = sorted(anim_query.GetJointTransformTimeSamples())
    code = Usd.TimeCode(samples[0]) if samples else Usd.TimeCode.Default()
    values = skel_query.ComputeJointLocalTransforms(code)
    if values is None or len(values) != count:
        return None
    return _to_numpy_matrices(values)[perm]

def _length(value: Any) -> int:
    """Length of an array attribute value; 0 when unset, -1 when it is not an array (wrong type)."""
    if value is None:
        return 0
    try:
        return len(value)
    except TypeError:
        return -1


def _stage_findings(stage) -> list[Finding]:
    """UsdSkel specifics as findings: binding API, primvar element sizes, animation samples, frame rate."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    out: list[Finding] = []
    for prim in stage.Traverse():
        where = str(prim.GetPath())
        if prim.IsA(UsdGeom.Mesh):
            idx_attr = prim.GetAttribute("primvars:skel:jointIndices")
            w_attr = prim.GetAttribute("primvars:skel:jointWeights")
            if not (idx_attr and idx_attr.HasAuthoredValue()) and not (w_attr and w_attr.HasAuthoredValue()):
                continue
            if not prim.HasAPI(UsdSkel.BindingAPI):
                out.append(Finding("USD_BINDING_API_MISSING", "error", "mesh has skel primvars but SkelBindingAPI "
                                   "is not applied", where))
            idx_pv, w_pv = UsdGeom.Primvar(idx_attr), UsdGeom.Primvar(w_attr)
            if not (idx_attr and w_attr and idx_attr.HasAuthoredValue() and w_attr.HasAuthoredValue()):
                out.append(Finding("USD_INFLUENCES_INCOMPLETE", "error", "jointIndices and jointWeights must both "
                                   "be authored", where))
                continue
            k_idx, k_w = idx_pv.GetElementSize(), w_pv.GetElementSize()
            n_idx, n_w = _length(idx_attr.Get()), _length(w_attr.Get())
            points = _length(_static_value(UsdGeom.Mesh(prim).GetPointsAttr()))
            if n_idx < 0 or n_w < 0:
                out.append(Finding("USD_INFLUENCES_TYPE", "error", "jointIndices must be int[] and jointWeights "
                                   "float[]", where))
                continue
            interp = idx_pv.GetInterpolation()
            expected = k_idx * (1 if interp == UsdGeom.Tokens.constant else points)
            if k_idx != k_w or n_idx != n_w or n_idx != expected:
                out.append(Finding("USD_ELEMENT_SIZE", "error", f"jointIndices ({n_idx} values, elementSize {k_idx}) "
                                   f"and jointWeights ({n_w}, elementSize {k_w}) do not match {points} points "
                                   f"({interp})", where))
        elif prim.IsA(UsdSkel.Animation):
            anim = UsdSkel.Animation(prim)
            attrs = {"translations": anim.GetTranslationsAttr(), "rotations": anim.GetRotationsAttr(),
                     "scales": anim.GetScalesAttr()}
            missing = [n for n, a in attrs.items() if not a.HasAuthoredValue()]
            # An animation of blend-shape weights alone (no joints; OpenUSD's blend-shape tests) needs none.
            shapes_only = not anim.GetJointsAttr().Get() and bool(anim.GetBlendShapesAttr().Get())
            if missing and not shapes_only:
                out.append(Finding("USD_ANIM_INCOMPLETE", "warning", f"SkelAnimation lacks {', '.join(missing)}", where))
            # Attributes that only hold a default value are constant; the time-sampled ones must agree.
            samples = {n: tuple(a.GetTimeSamples()) for n, a in attrs.items() if a.GetNumTimeSamples()}
            if len(set(samples.values())) > 1:
                counts = ", ".join(f"{n} {len(v)}" for n, v in samples.items())
                # Valid UsdSkel (each attribute interpolates on its own; Blender writes it for constant keys and
                # unkeyed channels), read at the union of the codes: worth knowing, not wrong.
                out.append(Finding("USD_ANIM_SAMPLES_DIFFER", "warning", f"translations, rotations and scales are "
                                   f"not sampled at the same time codes ({counts}); read at all of them", where))
    bad_axis = _unsupported_up_axis(stage)
    if bad_axis:
        out.append(Finding("USD_UP_AXIS", "warning", bad_axis, "stage"))
    tcps, fps = stage.GetTimeCodesPerSecond(), stage.GetFramesPerSecond()
    if tcps <= 0:
        out.append(Finding("USD_TIMECODES_RATE", "warning", f"timeCodesPerSecond {tcps:g} is not positive; "
                           f"time codes are read at 24 per second", "stage"))
    elif stage.GetRootLayer().HasTimeCodesPerSecond() or stage.GetRootLayer().HasFramesPerSecond():
        if abs(tcps - fps) > 1e-9:
            out.append(Finding("USD_TIMECODES_FPS", "warning", f"timeCodesPerSecond {tcps:g} differs from "
                               f"framesPerSecond {fps:g}", "stage"))
    return out


def _parents_first(parents: np.ndarray) -> np.ndarray:
    order, placed = [], set()
    remaining = list(range(parents.size))
    while remaining:
        progressed = False
        for i in list(remaining):
            if parents[i] < 0 or parents[i] in placed:
                order.append(i)
                placed.add(i)
                remaining.remove(i)
                progressed = True
        if not progressed:
            raise ReadError("skeleton joints form a cycle")
    return np.array(order, dtype=np.int64)


def _local_from_world(parents: np.ndarray, world: np.ndarray) -> np.ndarray:
    local = world.copy()
    for i, p in enumerate(parents):
        if p >= 0:
            local[i] = np.linalg.inv(world[p]) @ world[i]
    return local


def _read_mesh_geometry(prim, world: np.ndarray | None, path: Path) -> Mesh | None:
    """Points (optionally transformed), triangles, per-vertex normals/UVs, subsets of a UsdGeom.Mesh."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    usd_mesh = UsdGeom.Mesh(prim)
    where = str(prim.GetPath())
    points_attr = usd_mesh.GetPointsAttr()
    points = _static_value(points_attr)
    counts = _static_value(usd_mesh.GetFaceVertexCountsAttr())
    indices = _static_value(usd_mesh.GetFaceVertexIndicesAttr())
    if points is None or counts is None or indices is None or _length(points) <= 0:
        return None
    vectors = _vec3_array(points)
    if vectors is None:
        # OpenUSD hands back whatever type was authored (int[] or one point3f, say); no renderer draws that.
        log.warning("%s: mesh %s: points are %s, not an array of 3-vectors (point3f[]); the mesh is skipped",
                    path, where, _authored_type(points_attr))
        return None
    if points_attr.GetNumTimeSamples() > 1:
        # A point cache (what UsdSkel.BakeSkinning leaves, Alembic-style exports): the model has no
        # per-frame points, so the motion is lost; say so instead of showing a still mesh as the file.
        log.warning("%s: mesh %r has time-sampled points (%d samples, a point cache); it is read in one pose "
                    "(%s) and the point animation is not kept", path, prim.GetName(),
                    points_attr.GetNumTimeSamples(),
                    "the default value" if points_attr.Get() is not None else "the earliest sample")
    points = vectors
    indices = np.array(indices, dtype=np.int64)
    if indices.size and (indices.min() < 0 or indices.max() >= points.shape[0]):
        raise ReadError("faceVertexIndices reach past the points", path=path, where=where)
    try:
        tris, corners, polygon = triangulate_polygons(np.array(counts), indices)
    except Exception as exc:
        raise ReadError(str(exc), path=path, where=where) from exc
    if usd_mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        tris, corners = tris[:, ::-1], corners[:, ::-1]
    # Corner attributes: (value per corner) for each of normals, uvs.
    corner_attrs: dict[str, np.ndarray] = {}
    vertex_attrs: dict[str, np.ndarray] = {}
    primvars = UsdGeom.PrimvarsAPI(usd_mesh)
    normals_pv = primvars.GetPrimvar("normals")
    if normals_pv and normals_pv.HasAuthoredValue():
        normals_attr, raw, interp = normals_pv.GetAttr(), normals_pv.ComputeFlattened(), normals_pv.GetInterpolation()
    else:
        normals_attr = usd_mesh.GetNormalsAttr()
        raw, interp = normals_attr.Get(), usd_mesh.GetNormalsInterpolation()
    values = None if raw is None else _vec3_array(raw)
    if raw is not None and values is None and _length(raw) != 0:
        log.warning("%s: mesh %s: normals are %s, not an array of 3-vectors (normal3f[]); they are not read "
                    "(recomputed from the faces)", path, where, _authored_type(normals_attr))
    if values is not None and values.size:
        _assign(values, interp, "normals", vertex_attrs, corner_attrs, points.shape[0], indices.size, polygon,
                corners)
    for name in _UV_PRIMVARS:
        pv = primvars.GetPrimvar(name)
        if pv and pv.HasAuthoredValue():
            _assign(np.array(pv.ComputeFlattened(), dtype=np.float64), pv.GetInterpolation(), "uvs",
                    vertex_attrs, corner_attrs, points.shape[0], indices.size, polygon, corners)
            break
    source_vertex = None
    faces = tris
    if corner_attrs:
        # Split vertices: one new vertex per distinct (point, attribute values) corner.
        flat_corners = corners.reshape(-1)
        keys = [indices[flat_corners][:, None].astype(np.float64)]
        for name, per_corner in corner_attrs.items():
            keys.append(per_corner[flat_corners])
        for name, per_vertex in vertex_attrs.items():
            keys.append(per_vertex[indices[flat_corners]])
        key = np.hstack(keys)
        uniq, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        source_vertex = indices[flat_corners][first]
        faces = inverse.reshape(-1, 3)
        new_points = points[source_vertex]
        attrs_out = {}
        for name, per_corner in corner_attrs.items():
            attrs_out[name] = per_corner[flat_corners][first]
        for name, per_vertex in vertex_attrs.items():
            attrs_out[name] = per_vertex[source_vertex]
        points = new_points
    else:
        attrs_out = vertex_attrs
    points, normals = _placed(points, attrs_out.get("normals"), world, path, where)
    if normals is not None:
        normals = unit_normals(normals)
    face_groups, group_names = None, ()
    subsets = UsdGeom.Subset.GetGeomSubsets(usd_mesh, UsdGeom.Tokens.face, PART_FAMILY)
    if subsets:
        face_groups_poly = np.zeros(len(counts), dtype=np.int32)
        names = []
        for g, subset in enumerate(subsets):
            names.append(str(subset.GetPrim().GetCustomDataByKey("toolkit:group") or subset.GetPrim().GetName()))
            idx = np.array(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
            face_groups_poly[idx[(idx >= 0) & (idx < len(counts))]] = g
        face_groups, group_names = face_groups_poly[polygon], tuple(names)
    materials, face_materials = _read_materials(usd_mesh, len(counts), polygon, path)
    _warn_dropped_mesh_traits(usd_mesh, primvars, path)
    return Mesh(name=prim.GetName(), points=points, faces=faces, normals=normals, uvs=attrs_out.get("uvs"),
                face_groups=face_groups, group_names=group_names, face_materials=face_materials,
                materials=materials, source_vertex=source_vertex)


def _vec3_array(value: Any) -> np.ndarray | None:
    """An authored array of 3-vectors (any role or precision: point3f[], color3d[], ...) as float64, shape
    (N, 3); ``None`` for anything else (a scalar, int[] or double[] values, a wrong-typed attribute)."""
    try:
        out = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return out if out.ndim == 2 and out.shape[1] == 3 else None


def _authored_type(attr) -> str:
    """The type an attribute was authored with, as the layer spells it (``int[]``, ``point3f``)."""
    if not attr:
        return "unknown"
    for spec in attr.GetPropertyStack():  # the composed type name is the schema's, whatever was authored
        if getattr(spec, "typeName", None):
            return str(spec.typeName)
    return str(attr.GetTypeName())


def _shear_lost(matrices: np.ndarray) -> float:
    """How far (..., 4, 4) matrices are from translation/rotation/scale: the largest change of a basis
    vector, relative to its length, when recomposed from :func:`decompose_trs` (0 for TRS matrices)."""
    if matrices.size == 0:
        return 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        linear = matrices[..., :3, :3]
        again = compose_trs(*decompose_trs(matrices))[..., :3, :3]
        size = np.maximum(np.linalg.norm(linear, axis=-2), 1e-12)
        lost = np.linalg.norm(linear - again, axis=-2) / size
    return float(np.nanmax(lost, initial=0.0))


def _not_drawn(prim) -> str | None:
    """Why a viewer would not draw ``prim`` by default ("guide purpose", "invisible"), or ``None``:
    purpose and visibility as computed through its parents, visibility at the earliest time code."""
    from pxr import Usd, UsdGeom

    imageable = UsdGeom.Imageable(prim)
    if imageable.ComputePurpose() == UsdGeom.Tokens.guide:
        return "guide purpose"
    if imageable.ComputeVisibility(Usd.TimeCode.EarliestTime()) == UsdGeom.Tokens.invisible:
        return "invisible"
    return None


def _read_cube(prim, world: np.ndarray | None, path: Path) -> Mesh:
    """A ``UsdGeom.Cube`` (``size`` wide, centred on its origin) as a mesh: 24 vertices (4 a face) with
    flat unit normals and 12 outward triangles, transformed by ``world`` like a mesh's points."""
    _, _, _, UsdGeom, _, _, _ = _pxr()
    half = float(UsdGeom.Cube(prim).GetSizeAttr().Get() or 2.0) / 2.0
    points, normals, faces = [], [], []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            base = len(points)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                corner = np.zeros(3)
                corner[axis], corner[u], corner[v] = sign * half, a * half, b * half * sign
                points.append(corner)
                normals.append(n)
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    pts, nrm = _placed(np.array(points), np.array(normals), world, path, str(prim.GetPath()))
    return Mesh(name=prim.GetName(), points=pts, faces=np.array(faces, dtype=np.int64),
                normals=None if nrm is None else unit_normals(nrm))


def _placed(points: np.ndarray, normals: np.ndarray | None, world: np.ndarray | None, path: Path,
            where: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (V, 3) and normals (V, 3) or ``None`` through a prim's world matrix (4x4, column vectors),
    as ``GfMatrix4d.Transform`` and a renderer take it: a projective matrix (last row not 0 0 0 1, as
    usd-wg's ``weird_matrix_transform.usda``) divides by w. Normals of a projective or singular matrix
    have no transform; they are dropped with a warning (recomputed from the faces)."""
    if world is None:
        return points, normals
    out = points @ world[:3, :3].T + world[:3, 3]
    projective = not np.allclose(world[3], [0.0, 0.0, 0.0, 1.0], rtol=0.0, atol=1e-12)
    if projective:
        w = points @ world[3, :3] + world[3, 3]
        if np.any(np.abs(w) < 1e-12):
            raise ReadError("its world transform is projective and sends points to infinity (w = 0)",
                            path=path, where=where)
        out = out / w[:, None]
        log.warning("%s: %s: its world transform is projective (the matrix's last column is not 0 0 0 1); the "
                    "points are divided by w as OpenUSD and renderers do, and the model keeps them so", path, where)
    if normals is None:
        return out, None
    linear = world[:3, :3]
    if projective or abs(np.linalg.det(linear)) < 1e-12 * max(1.0, float(np.abs(linear).max()) ** 3):
        log.warning("%s: %s: normals cannot follow a %s world transform; they are recomputed from the faces",
                    path, where, "projective" if projective else "singular")
        return out, None
    return out, normals @ np.linalg.inv(linear)


def _static_value(attr) -> Any:
    """An attribute's value for a still pose: its default, else (time samples only, as exporters
    that key everything write) its earliest sample; ``None`` when neither is authored."""
    from pxr import Usd

    value = attr.Get()
    if value is None and attr.GetNumTimeSamples():
        value = attr.Get(Usd.TimeCode.EarliestTime())
    return value


#: Primvar names the reader takes as the texture coordinates (the first one authored).
_UV_PRIMVARS = ("st", "st0", "UVMap", "uv")


def _warn_dropped_mesh_traits(usd_mesh, primvars, path: Path) -> None:
    """A warning naming what of a mesh the canonical model does not hold, so a conversion drops it: an
    authored ``subdivisionScheme`` other than ``none`` (Blender's Subdivision Surface exported as a scheme:
    the surface shown is the subdivided one, the toolkit keeps the control cage, triangulated, and writes
    ``none``), and texture-coordinate or color primvars beyond the one UV set (second UV maps, Blender's
    color attributes). Unauthored schemes (USD's fallback is catmullClark) are not reported."""
    _, _, _, UsdGeom, _, _, _ = _pxr()
    name = usd_mesh.GetPrim().GetName()
    scheme_attr = usd_mesh.GetSubdivisionSchemeAttr()
    scheme = scheme_attr.Get() if scheme_attr and scheme_attr.HasAuthoredValue() else None
    if scheme is not None and scheme != UsdGeom.Tokens.none:
        log.warning("%s: mesh %r has subdivisionScheme %r; it is read as its control cage, triangulated, and "
                    "written with subdivisionScheme 'none' (the subdivided surface is not kept)", path, name,
                    str(scheme))
    uv_taken = next((n for n in _UV_PRIMVARS if primvars.GetPrimvar(n) and primvars.GetPrimvar(n).HasAuthoredValue()),
                    None)
    dropped = []
    for pv in primvars.GetAuthoredPrimvars():
        base = pv.GetPrimvarName()
        role = str(pv.GetTypeName().role or "")
        if base.startswith("skel:") or base in ("displayColor", "displayOpacity", "normals") or base == uv_taken:
            continue
        if role in ("TextureCoordinate", "Color"):
            dropped.append(str(base))
    if dropped:
        log.warning("%s: mesh %r: primvars %s are not kept (the toolkit holds one UV set and no vertex colors)",
                    path, name, ", ".join(sorted(dropped)))


def _assign(values, interp, name, vertex_attrs, corner_attrs, n_points, n_corners, polygon, corners):
    _, _, _, UsdGeom, _, _, _ = _pxr()
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and values.shape[0] == n_points:
        vertex_attrs[name] = values
    elif interp == UsdGeom.Tokens.faceVarying and values.shape[0] == n_corners:
        corner_attrs[name] = values
    elif interp == UsdGeom.Tokens.uniform and values.shape[0] >= polygon.max(initial=0) + 1:
        per_corner = np.empty((n_corners, values.shape[1]))
        per_corner[corners.reshape(-1)] = np.repeat(values[polygon], 3, axis=0)
        corner_attrs[name] = per_corner
    elif interp == UsdGeom.Tokens.constant and values.shape[0] >= 1:
        vertex_attrs[name] = np.repeat(values[:1], n_points, axis=0)


def _read_materials(usd_mesh, polygon_count: int, polygon: np.ndarray, path: Path):
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    root = Path(path).resolve().parent
    binding_api = UsdShade.MaterialBindingAPI(usd_mesh.GetPrim())
    materials: list[Material] = []
    face_mat = np.zeros(polygon_count, dtype=np.int32)

    def convert(material) -> Material:
        color, metallic, roughness = (0.8, 0.8, 0.8, 1.0), 0.0, 0.7
        surface = material.ComputeSurfaceSource()[0] if material else None
        if surface:
            for inp, target in (("diffuseColor", "color"), ("metallic", "metallic"), ("roughness", "roughness")):
                i = surface.GetInput(inp)
                v = i.Get() if i else None
                if v is None:
                    continue
                if target == "color":
                    color = (float(v[0]), float(v[1]), float(v[2]), 1.0)
                elif target == "metallic":
                    metallic = float(v)
                else:
                    roughness = float(v)
        texture, image = None, None
        if surface:
            diffuse = surface.GetInput("diffuseColor")
            if diffuse and diffuse.HasConnectedSource():
                shader = diffuse.GetConnectedSource()[0]
                file_input = UsdShade.Shader(shader.GetPrim()).GetInput("file") if shader else None
                value = file_input.Get() if file_input else None
                resolved = getattr(value, "resolvedPath", "") or ""
                if resolved:
                    outer = _package_file(resolved)
                    allowed = safety.confine(outer, root=root, source=path,
                                             where=f"{shader.GetPath()}.inputs:file @{value.path}@")
                    if allowed is None:
                        resolved = ""
                    else:
                        safety.note_read(allowed)
                if resolved and Path(resolved).is_file():
                    texture = resolved
                elif resolved:  # inside a package (.usdz): read it through OpenUSD's resolver
                    from pxr import Ar

                    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
                    if asset:
                        image = bytes(asset.GetBuffer())
        return Material(name=material.GetPrim().GetName(), base_color=color, metallic=metallic, roughness=roughness,
                        base_color_texture=texture, base_color_image=image)

    subsets = UsdShade.MaterialBindingAPI(usd_mesh).GetMaterialBindSubsets()
    found = {}
    for subset in subsets:
        mat = UsdShade.MaterialBindingAPI(subset.GetPrim()).ComputeBoundMaterial()[0]
        if mat:
            key = str(mat.GetPath())
            if key not in found:
                found[key] = len(materials)
                materials.append(convert(mat))
            idx = np.array(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
            face_mat[idx[(idx >= 0) & (idx < polygon_count)]] = found[key]
    if not materials:
        mat = binding_api.ComputeBoundMaterial()[0]
        if mat:
            materials.append(convert(mat))
    if not materials:
        return (), None
    return tuple(materials), face_mat[polygon]


class _UnskinnedByUsdSkel(ReadError):
    """Influences UsdSkel refuses to skin with (it warns and leaves the mesh as authored): as many rows
    as points are needed (``vertex``), or one (``constant``)."""


def _read_skinned_mesh(prim, skinning_query, skel_query, perm, conv: np.ndarray, to_world: np.ndarray,
                       path: Path, strict: bool, report: list[str], raw: bool = False) -> tuple[Mesh, Skin]:
    """A bound mesh in our space: points ``A p``, ``geomBindTransform`` ``A W G A^-1``."""
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    mesh = _read_mesh_geometry(prim, None, path)
    where = str(prim.GetPath())
    if mesh is None:
        raise ReadError("skinned mesh has no points or faces", path=path, where=where)
    n_points = len(_static_value(UsdGeom.Mesh(prim).GetPointsAttr()))
    conv_inv = np.linalg.inv(conv)
    rotation = conv[:3, :3] / np.linalg.norm(conv[:3, 0])
    if not skinning_query.HasJointInfluences():
        # Bound for its blend shapes only: UsdSkel applies them and leaves the mesh where its own transform
        # puts it. All points go to joint len(perm) (_read_stage's static joint, at the skeleton prim),
        # weight 1, with the mesh's world transform as the geomBindTransform.
        mesh_world = _to_numpy_matrices([UsdGeom.XformCache(Usd.TimeCode.EarliestTime())
                                         .GetLocalToWorldTransform(prim)])[0]
        skin = Skin(joint_indices=np.full((mesh.vertex_count, 1), len(perm), dtype=np.int64),
                    weights=np.ones((mesh.vertex_count, 1)), geom_bind=conv @ mesh_world @ conv_inv)
        report.append(f"{where}: bound for its blend shapes only (no jointIndices); it does not follow the joints")
        return replace(mesh, points=mesh.points @ conv[:3, :3].T + conv[:3, 3],
                       normals=None if mesh.normals is None else mesh.normals @ rotation.T), skin
    influences = skinning_query.ComputeJointInfluences(Usd.TimeCode.Default())
    if not influences:
        raise ReadError("invalid joint influences (jointIndices/jointWeights)", path=path, where=where)
    indices, weights = influences
    k = skinning_query.GetNumInfluencesPerComponent()
    idx = np.array(indices, dtype=np.int64).reshape(-1, k)
    w = np.array(weights, dtype=np.float64).reshape(-1, k)
    if skinning_query.GetInterpolation() == UsdGeom.Tokens.constant:
        idx = np.repeat(idx[:1], n_points, axis=0)
        w = np.repeat(w[:1], n_points, axis=0)
    if idx.shape[0] != n_points:
        raise _UnskinnedByUsdSkel(f"jointIndices/jointWeights hold {idx.shape[0]} influence rows for {n_points} "
                                  f"points", path=path, where=where)
    # Map the mesh's joint order (skel:joints) to the skeleton's, then to our parents-first order.
    mapper = skinning_query.GetJointMapper()
    skel_order = [str(j) for j in skel_query.GetJointOrder()]
    if mapper and not mapper.IsIdentity():
        mesh_order = [str(j) for j in skinning_query.GetJointOrder()]
        lookup = {n: i for i, n in enumerate(skel_order)}
        to_skel = np.array([lookup.get(n, -1) for n in mesh_order])
        if np.any(to_skel[sorted_unique(idx)] < 0):
            raise ReadError("skel:joints names joints the skeleton does not have", path=path, where=where)
        idx = to_skel[idx]
    if idx.size and (idx.min() < 0 or idx.max() >= len(skel_order)):
        raise ReadError("jointIndices outside the skeleton's joints", path=path, where=where)
    inv_perm = np.argsort(perm)
    idx = inv_perm[idx]
    empty = ~np.any(w > 0, axis=1)
    if np.any(empty) and not raw:
        # Blender exports vertices no group weights as all-zero influences; Blender keeps them in place.
        # Bound to the joint _read_stage adds after the skeleton's (index len(perm)), they stay put.
        idx[empty], w[empty] = len(perm), 0.0
        w[empty, 0] = 1.0
        report.append(f"{where}: {int(empty.sum())} points have no weight (e.g. {np.flatnonzero(empty)[:5].tolist()})")
    message = None if raw else weight_sum_problem(w, 1e-5, "points")
    if message:
        if strict:
            raise ReadError(message, path=path, where=where)
        # UsdSkel skins with the weights as authored: say that it shows these points elsewhere.
        report.append(f"{where}: {message}; normalized (UsdSkel.BakeSkinning uses them as authored, so "
                      f"it deforms these points differently)")
    if mesh.source_vertex is not None:
        idx, w = idx[mesh.source_vertex], w[mesh.source_vertex]
    geom_bind = _to_numpy_matrices([skinning_query.GetGeomBindTransform()])[0]
    method = DUAL_QUATERNION_SKINNING if str(skinning_query.GetSkinningMethod()) == USD_DUAL_QUATERNION \
        else LINEAR_BLEND_SKINNING
    skin = Skin(joint_indices=idx, weights=w, geom_bind=to_world @ geom_bind @ conv_inv, method=method)
    if not raw:
        skin = compact_influences(skin, normalize=True)
    mesh = Mesh(name=mesh.name, points=(mesh.points @ conv[:3, :3].T + conv[:3, 3]),
                faces=mesh.faces,
                normals=None if mesh.normals is None else mesh.normals @ rotation.T,
                uvs=mesh.uvs, face_groups=mesh.face_groups, group_names=mesh.group_names,
                face_materials=mesh.face_materials, materials=mesh.materials, source_vertex=mesh.source_vertex)
    return mesh, skin


def bake_points(path: str | Path, time_codes: list[float]) -> dict[str, np.ndarray]:
    """Skinned points of every bound mesh, computed by OpenUSD's ``UsdSkel.BakeSkinning``.

    The reference deformation for checking our own LBS. Pass authored sample
    time codes (:func:`time_codes` of the clip's times): BakeSkinning writes
    nothing for an interval that holds no sample. Each time code is baked alone (``Gf.Interval(t, t)``; usd-core 26.11 rescales time codes
    when baking an interval) into the session layer, so the file is untouched.

    Parameters
    ----------
    path : path
        A UsdSkel stage.
    time_codes : list of float

    Returns
    -------
    dict
        Mesh prim name (its path when another mesh has that name) -> array of shape
        (len(time_codes), P, 3), in the stage's own units and axes, in stage order.
    """
    layers = _StageLayers(Path(path))
    try:
        return _bake_points(layers, path, time_codes)
    finally:
        layers.release()


def _bake_points(layers: "_StageLayers", path: str | Path, time_codes: list[float]) -> dict[str, np.ndarray]:
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = _pxr()
    out: dict[str, list[np.ndarray]] = {}
    owner: dict[str, str] = {}  # mesh name -> the first prim path that has it
    for t in time_codes:
        stage = Usd.Stage.Open(layers.layers[0])
        if stage is None:
            raise ReadError("OpenUSD cannot open the file", path=path)
        layers.check_used(stage)
        stage.SetEditTarget(stage.GetSessionLayer())
        for prim in stage.Traverse():
            if prim.IsA(UsdSkel.Root) and not UsdSkel.BakeSkinning(UsdSkel.Root(prim), Gf.Interval(t, t)):
                raise ReadError(f"UsdSkel.BakeSkinning failed at time code {t}", path=path,
                                where=str(prim.GetPath()))
        for prim in stage.Traverse():
            if prim.IsA(UsdGeom.Mesh) and prim.HasAPI(UsdSkel.BindingAPI):
                name = owner.setdefault(prim.GetName(), str(prim.GetPath()))
                key = prim.GetName() if name == str(prim.GetPath()) else str(prim.GetPath())
                out.setdefault(key, []).append(np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(t), dtype=np.float64))
    return {k: np.stack(v) for k, v in out.items()}


register_format("usd", (".usd", ".usda", ".usdc", ".usdz"), reader=read, writer=write,
                writer_libraries=tuple(f"pxr.{name}" for name in ("Gf", "Sdf", "Usd", "UsdGeom", "UsdShade", "UsdSkel",
                                                                    "Vt")))
