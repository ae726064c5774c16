"""glTF JSON objects for the writer without pygltflib: its classes' fields, defaults and order.

:func:`toolkit.io.gltf.to_files` builds its document from these and turns it into JSON as it
would pygltflib's (``_plain``, then ``delete_empty_keys`` and ``_prune`` in one pass,
``json.dumps``), so the bytes are the same, without importing pygltflib (dataclasses_json and marshmallow: about
0.05 s of every ``.glb``/``.gltf`` written) or running its dataclass machinery per object.
:func:`toolkit.io.gltf.to_document` still returns pygltflib's objects, for callers that edit
the document. The field lists mirror pygltflib 1.16 (``tests/test_io_gltf.py`` compares them
with pygltflib's dataclasses and the written bytes with pygltflib's path).
"""
from __future__ import annotations

from typing import Any, ClassVar

# The enumerations the writer uses (pygltflib's names).
FLOAT = 5126
TRIANGLES = 4
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
LINEAR = 9729
LINEAR_MIPMAP_LINEAR = 9987


class Element:
    """A glTF JSON object: ``FIELDS`` are its properties in pygltflib's order, with their defaults
    (a callable default, such as ``list``, makes a fresh value per object)."""

    __slots__ = ()
    FIELDS: ClassVar[tuple[tuple[str, Any], ...]] = ()

    def __init__(self, **values: Any) -> None:
        for name, default in self.FIELDS:
            if name in values:
                setattr(self, name, values.pop(name))
            else:
                setattr(self, name, default() if callable(default) else default)
        if values:
            raise TypeError(f"{type(self).__name__} has no field {', '.join(values)}")

    def items(self) -> list[tuple[str, Any]]:
        """``(field, value)`` in field order."""
        return [(name, getattr(self, name)) for name, _ in self.FIELDS]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.items())})"


def _element(name: str, *fields: tuple[str, Any]) -> type[Element]:
    # Every glTF property has ``extensions`` and ``extras`` first (pygltflib's ``Property`` base).
    all_fields = (("extensions", dict), ("extras", dict)) + fields
    return type(name, (Element,), {"__slots__": tuple(f for f, _ in all_fields), "FIELDS": all_fields,
                                   "__module__": __name__})


class Attributes:
    """A primitive's (or morph target's) attributes: the eight named ones, then any others as set."""

    def __init__(self, POSITION: int | None = None, NORMAL: int | None = None, TANGENT: int | None = None,
                 TEXCOORD_0: int | None = None, TEXCOORD_1: int | None = None, COLOR_0: int | None = None,
                 JOINTS_0: int | None = None, WEIGHTS_0: int | None = None, **others: int) -> None:
        self.POSITION = POSITION
        self.NORMAL = NORMAL
        self.TANGENT = TANGENT
        self.TEXCOORD_0 = TEXCOORD_0
        self.TEXCOORD_1 = TEXCOORD_1
        self.COLOR_0 = COLOR_0
        self.JOINTS_0 = JOINTS_0
        self.WEIGHTS_0 = WEIGHTS_0
        for key, value in others.items():
            setattr(self, key, value)


# The asset's generator has no default here (pygltflib's names its own version): the writer sets it.
Asset = _element("Asset", ("generator", None), ("copyright", None), ("version", "2.0"), ("minVersion", None))
Primitive = _element("Primitive", ("attributes", Attributes), ("indices", None), ("mode", TRIANGLES),
                     ("material", None), ("targets", list))
Mesh = _element("Mesh", ("primitives", list), ("weights", list), ("name", None))
AccessorSparseIndices = _element("AccessorSparseIndices", ("bufferView", None), ("byteOffset", 0),
                                 ("componentType", None))
AccessorSparseValues = _element("AccessorSparseValues", ("bufferView", None), ("byteOffset", 0))
Sparse = _element("Sparse", ("count", None), ("indices", None), ("values", None))
Accessor = _element("Accessor", ("bufferView", None), ("byteOffset", 0), ("componentType", None),
                    ("normalized", False), ("count", None), ("type", None), ("sparse", None), ("max", list),
                    ("min", list), ("name", None))
BufferView = _element("BufferView", ("buffer", None), ("byteOffset", 0), ("byteLength", None), ("byteStride", None),
                      ("target", None), ("name", None))
Buffer = _element("Buffer", ("uri", None), ("byteLength", None))
TextureInfo = _element("TextureInfo", ("index", None), ("texCoord", 0))
PbrMetallicRoughness = _element("PbrMetallicRoughness", ("baseColorFactor", lambda: [1.0, 1.0, 1.0, 1.0]),
                                ("metallicFactor", 1.0), ("roughnessFactor", 1.0), ("baseColorTexture", None),
                                ("metallicRoughnessTexture", None))
Material = _element("Material", ("pbrMetallicRoughness", None), ("normalTexture", None), ("occlusionTexture", None),
                    ("emissiveFactor", lambda: [0.0, 0.0, 0.0]), ("emissiveTexture", None), ("alphaMode", "OPAQUE"),
                    ("alphaCutoff", None), ("doubleSided", False), ("name", None))
Sampler = _element("Sampler", ("input", None), ("interpolation", None), ("output", None), ("magFilter", None),
                   ("minFilter", None), ("wrapS", 10497), ("wrapT", 10497))
Node = _element("Node", ("mesh", None), ("skin", None), ("rotation", None), ("translation", None), ("scale", None),
                ("children", list), ("matrix", None), ("camera", None), ("name", None))
Skin = _element("Skin", ("inverseBindMatrices", None), ("skeleton", None), ("joints", list), ("name", None))
Scene = _element("Scene", ("name", None), ("nodes", list))
Texture = _element("Texture", ("sampler", None), ("source", None), ("name", None))
Image = _element("Image", ("uri", None), ("mimeType", None), ("bufferView", None), ("name", None))
AnimationChannelTarget = _element("AnimationChannelTarget", ("node", None), ("path", None))
AnimationSampler = _element("AnimationSampler", ("input", None), ("interpolation", "LINEAR"), ("output", None))
AnimationChannel = _element("AnimationChannel", ("sampler", None), ("target", None))
Animation = _element("Animation", ("name", None), ("channels", list), ("samplers", list))
GLTF2 = _element("GLTF2", ("accessors", list), ("animations", list), ("asset", Asset), ("bufferViews", list),
                 ("buffers", list), ("cameras", list), ("extensionsUsed", list), ("extensionsRequired", list),
                 ("images", list), ("materials", list), ("meshes", list), ("nodes", list), ("samplers", list),
                 ("scene", None), ("scenes", list), ("skins", list), ("textures", list))

#: The element classes by pygltflib's name.
ELEMENTS: dict[str, type[Element]] = {cls.__name__: cls for cls in (
    Asset, Primitive, Mesh, AccessorSparseIndices, AccessorSparseValues, Sparse, Accessor, BufferView, Buffer,
    TextureInfo, PbrMetallicRoughness, Material, Sampler, Node, Skin, Scene, Texture, Image, AnimationChannelTarget,
    AnimationSampler, AnimationChannel, Animation, GLTF2)}

