"""Linear blend skinning, the paper's eq. 1: ``V = sum_i w_i M_{i,k} M_{i,0}^-1 V0``."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any, Callable, Iterator, Sequence

import numpy as np

from ..errors import ValidationError
from ..model import Animation, Asset, Mesh, Skeleton, Skin
from ..transforms import invert_affine
from ..conventions import DUAL_QUATERNION_SKINNING
from .blendshapes import add_skinned_offsets, mesh_blend_weights, morphed_points
from .fk import forward_kinematics
from .skinning import checked_joint_indices, dual_quaternion_skin_points

if TYPE_CHECKING:  # pragma: no cover
    from scipy import sparse

def skinning_matrices(skeleton: Skeleton, world: np.ndarray) -> np.ndarray:
    """``world @ inverse(bind_world)`` per joint: the paper's ``M_{i,k} M_{i,0}^-1``.

    Parameters
    ----------
    skeleton : Skeleton
    world : array_like, shape (..., J, 4, 4)
        Posed world transforms (from :func:`toolkit.ops.fk.forward_kinematics`).

    Returns
    -------
    numpy.ndarray, shape (..., J, 4, 4)
    """
    return np.asarray(world, dtype=np.float64) @ invert_affine(skeleton.bind_world)


def weight_matrix(skin: Skin, joint_count: int) -> "sparse.csr_matrix":
    """The skin's weights as a sparse (V, J) matrix; a joint repeated on a vertex adds up."""
    from scipy import sparse

    rows = np.repeat(np.arange(skin.vertex_count), skin.influences)
    w = sparse.csr_matrix((skin.weights.reshape(-1), (rows, skin.joint_indices.reshape(-1))),
                          shape=(skin.vertex_count, joint_count))
    w.sum_duplicates()
    return w


def _block_operands(idx: np.ndarray, weights: np.ndarray, homogeneous: np.ndarray, rows: np.ndarray,
                    start: int, stop: int, dtype: type) -> tuple[np.ndarray, np.ndarray]:
    """The two operands of one vertex block's product, over only the joints the block uses.

    ``A[v, (j, c)] = w_vj p_vc`` (repeated joints of a vertex add up) and the matching rows
    ``S[(j, c), :]`` of ``rows`` (shape (J*4, F*3)), for the sorted joints ``j`` that
    vertices ``start:stop`` name. Neighbouring vertices of a mesh mostly share a few
    joints (about 4 of 56 per 2,000 vertices on the humanoid), so this product is a
    fraction of the dense ``(n, J*4) @ (J*4, F*3)`` one; the columns left out are zeros.
    """
    n = stop - start
    used, inverse = np.unique(idx[start:stop], return_inverse=True)
    width = used.size * 4
    cols = inverse.reshape(n, -1)[:, :, None] * 4 + np.arange(4)[None, None, :]          # (n, K, 4)
    values = weights[start:stop, :, None] * homogeneous[start:stop, None, :]              # (n, K, 4)
    flat = (np.arange(n)[:, None, None] * width + cols).reshape(-1)
    a = np.bincount(flat, weights=values.reshape(-1), minlength=n * width).reshape(n, width)
    if used.size * 4 == rows.shape[0]:
        return a.astype(dtype, copy=False), rows
    return a.astype(dtype, copy=False), rows.reshape(-1, 4, rows.shape[1])[used].reshape(width, rows.shape[1])


#: Vertex-frames below which :func:`skin_points` stays on one thread (starting threads would cost more than it saves).
THREADED_WORK = 2_000_000


def kernel_threads(blocks: int, work: int) -> int:
    """Threads for a skinning product of ``blocks`` vertex blocks and ``work`` vertex-frames: the cores this
    process may use (at most 8), one below :data:`THREADED_WORK` or for a single block."""
    if blocks < 2 or work < THREADED_WORK:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:          # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, 8, blocks))


def skin_points(points: np.ndarray, skin: Skin, skinning: np.ndarray, *, dtype: type = np.float64,
                chunk_vertices: int = 4096, threads: int | None = None) -> np.ndarray:
    """Skin rest points with per-joint skinning matrices.

    Each point is first taken to bind space by ``skin.geom_bind``, then moved
    by the weighted sum of its joints' skinning matrices (eq. 1). Weights are
    used as given: rows that do not sum to 1 shrink or grow the mesh, as the
    paper warns; validate or normalize first.

    All frames are skinned by one matrix product per chunk of vertices:
    ``out[v, (f, i)] = sum_(j, c) A[v, (j, c)] S[(j, c), (f, i)]`` with
    ``A[v, (j, c)] = w_vj p_vc`` (the weighted homogeneous point, 4 per joint) and
    ``S`` the skinning matrices' rows, restricted to the joints the chunk's
    vertices name (the other columns of ``A`` are zero). Temporary memory is
    bounded by ``chunk_vertices``, not by frames times vertices.

    Parameters
    ----------
    points : array_like, shape (V, 3)
        Rest points in the mesh's own space, meters.
    skin : Skin
    skinning : array_like, shape (J, 4, 4) or (F, J, 4, 4)
        From :func:`skinning_matrices`.
    dtype : numpy dtype, default: float64
        Precision of the product; float32 is about twice as fast (export precision).
    chunk_vertices : int, default: 4096
    threads : int, optional
        Threads over the vertex blocks (each writes its own rows of the output, so the result
        is the same to the bit); default :func:`kernel_threads`: every core this process may
        use for large products. The CLI pins OpenBLAS to one thread, so these are the only ones.

    Returns
    -------
    numpy.ndarray, shape (V, 3) or (F, V, 3)
        A frame-major view of a vertex-major buffer.
    """
    points = np.asarray(points, dtype=np.float64)
    skinning = np.asarray(skinning, dtype=np.float64)
    single = skinning.ndim == 3
    if single:
        skinning = skinning[None]
    frames, joints = skinning.shape[:2]
    vertices = skin.vertex_count
    if points.shape != (vertices, 3):
        raise ValidationError(f"points must have shape ({vertices}, 3), got {points.shape}")
    idx = checked_joint_indices(skin, joints)
    bound = points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    homogeneous = np.hstack([bound, np.ones((vertices, 1))])
    # S[(j, c), (f, i)] = skinning[f, j, i, c] for the three upper rows i.
    rows: np.ndarray = np.ascontiguousarray(skinning[:, :, :3, :].transpose(1, 3, 0, 2).reshape(joints * 4, frames * 3),
                                dtype=dtype)
    out: np.ndarray = np.empty((vertices, frames, 3), dtype=dtype)

    def product(start: int) -> None:
        stop = min(vertices, start + chunk_vertices)
        a, used_rows = _block_operands(idx, skin.weights, homogeneous, rows, start, stop, dtype)
        np.matmul(a, used_rows, out=out[start:stop].reshape(stop - start, frames * 3))

    starts = range(0, vertices, chunk_vertices)
    workers = kernel_threads(len(starts), vertices * frames) if threads is None else max(1, min(threads, len(starts)))
    if workers > 1:   # the blocks are independent and numpy's products release the GIL
        with ThreadPoolExecutor(workers, thread_name_prefix="toolkit-lbs") as pool:
            for _ in pool.map(product, starts):
                pass
    else:
        for start in starts:
            product(start)
    result = out.transpose(1, 0, 2)
    return result[0] if single else result


def skin_points_reference(points: np.ndarray, skin: Skin, skinning: np.ndarray) -> np.ndarray:
    """Eq. 1 written out per influence (slow, float64): the oracle the fast path is tested against."""
    points = np.asarray(points, dtype=np.float64)
    skinning = np.asarray(skinning, dtype=np.float64)
    single = skinning.ndim == 3
    if single:
        skinning = skinning[None]
    bound = points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    out = np.zeros((skinning.shape[0], skin.vertex_count, 3))
    for k in range(skin.influences):
        m = skinning[:, skin.joint_indices[:, k]]                                     # (F, V, 4, 4)
        moved = np.einsum("fvij,vj->fvi", m[..., :3, :3], bound) + m[..., :3, 3]
        out += skin.weights[None, :, k, None] * moved
    return out[0] if single else out


def skin_mesh(skeleton: Skeleton, mesh: Mesh, skin: Skin,
              animation: Animation | None = None) -> np.ndarray:
    """Posed points of a skinned mesh at every frame of ``animation``.

    Parameters
    ----------
    skeleton : Skeleton
    mesh : Mesh
    skin : Skin
    animation : Animation, optional
        ``None`` poses the skeleton at rest (which equals the bind pose when
        the skeleton was bound at rest).

    Returns
    -------
    numpy.ndarray, shape (F, V, 3)
        World-space points, meters.
    """
    skinning = skinning_matrices(skeleton, forward_kinematics(skeleton, animation))
    if skinning.ndim == 3:
        return skin_points(mesh.points, skin, skinning)
    return pose_points(mesh, skin, skinning, animation)


def skin_asset(asset: Asset, clip: int | None = 0, *, dtype: type = np.float64) -> list[np.ndarray | None]:
    """Posed points of every skinned mesh of ``asset`` at every frame of one clip.

    Parameters
    ----------
    asset : Asset
    clip : int or None, default: 0
        Index into ``asset.animations``; ``None`` (or an asset without
        animation) poses the skeleton at rest.

    Returns
    -------
    list of (numpy.ndarray of shape (F, V, 3) or None)
        One entry per mesh; ``None`` for meshes without a skin.

    Example
    -------
    >>> import toolkit
    >>> asset = toolkit.read("fixtures/humanoid-wave.glb")
    >>> points = toolkit.skin(asset)[0]            # every frame of the first clip
    >>> points.shape == (asset.animations[0].frame_count, asset.meshes[0].vertex_count, 3)
    True
    """
    if asset.skeleton is None:
        return [None for _ in asset.meshes]
    animation = asset.animations[clip] if clip is not None and asset.animations else None
    skinning = skinning_matrices(asset.skeleton, forward_kinematics(asset.skeleton, animation))
    return [None if skin is None else pose_points(mesh, skin, skinning, animation, dtype=dtype)
            for mesh, skin in zip(asset.meshes, asset.skins)]


def pose_points(mesh: Mesh, skin: Skin, skinning: np.ndarray, animation: Animation | None = None, *,
                dtype: type = np.float64) -> np.ndarray:
    """Posed points (F, V, 3) of a skinned mesh: its blend shapes, then the skin's own method.

    Blend shapes move the rest points before skinning, as UsdSkel does (their weights come
    from ``animation``'s channels, else their defaults); ``skin.method`` picks linear blend
    skinning (:func:`skin_points`) or dual quaternions
    (:func:`toolkit.ops.skinning.dual_quaternion_skin_points`).

    Parameters
    ----------
    mesh, skin : Mesh, Skin
    skinning : array_like, shape (F, J, 4, 4)
        From :func:`skinning_matrices`, one per frame of ``animation``.
    animation : Animation, optional
    """
    frames = np.shape(skinning)[0]
    if skin.method == DUAL_QUATERNION_SKINNING:
        points = mesh.points
        if mesh.blend_shapes:
            points = morphed_points(mesh, mesh_blend_weights(mesh, animation, frames))
        return dual_quaternion_skin_points(points, skin, skinning).astype(dtype, copy=False)
    posed = skin_points(mesh.points, skin, skinning, dtype=dtype)
    if not mesh.blend_shapes:
        return posed
    return add_skinned_offsets(posed, mesh, skin, skinning, mesh_blend_weights(mesh, animation, frames))


def bake_skinning(asset: Asset, *, clip: int = 0, frames: slice | None = None) -> tuple[Animation, np.ndarray]:
    """The clip's chosen frames and their skinning matrices (F, J, 4, 4).

    The first half of :func:`bake_points`; feed the matrices to :func:`skin_point_chunks` per mesh
    (and :func:`with_blend_shapes` for meshes with blend shapes). The returned clip's ``times``
    are the samples' seconds.
    """
    if not asset.animations:
        raise ValidationError("nothing to bake: the asset has no animation")
    animation = asset.animations[clip]
    chosen = np.arange(animation.frame_count)[frames if frames is not None else slice(None)]
    if chosen.size == 0:
        raise ValidationError(f"the frame range selects none of the clip's {animation.frame_count} frames")
    from dataclasses import replace

    assert asset.skeleton is not None and animation.scales is not None and animation.blend_shape_weights is not None
    sub = replace(animation, times=animation.times[chosen], rotations=animation.rotations[chosen],
                  translations=animation.translations[chosen], scales=animation.scales[chosen],
                  blend_shape_weights=animation.blend_shape_weights[chosen])
    return sub, skinning_matrices(asset.skeleton, forward_kinematics(asset.skeleton, sub))


def bake_points(asset: Asset, *, clip: int = 0, frames: slice | None = None,
                dtype: type = np.float32) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """Skinned points of every mesh at a clip's frames: the point cache of consumers that cannot skin.

    Parameters
    ----------
    asset : Asset
    clip : int, default: 0
    frames : slice, optional
        Which of the clip's frames (default all).
    dtype : default: float32

    Returns
    -------
    (times, points)
        Times (F,) in seconds and, per mesh, an array (F, V, 3) (None for unskinned meshes).
    """
    if not asset.animations or asset.skeleton is None:
        raise ValidationError("nothing to bake: the asset has no animation")
    animation = asset.animations[clip]
    chosen = np.arange(animation.frame_count)[frames if frames is not None else slice(None)]
    if chosen.size == 0:
        raise ValidationError(f"the frame range selects none of the clip's {animation.frame_count} frames")
    from dataclasses import replace

    assert animation.scales is not None and animation.blend_shape_weights is not None  # Animation fills them
    sub = replace(animation, times=animation.times[chosen], rotations=animation.rotations[chosen],
                  translations=animation.translations[chosen], scales=animation.scales[chosen],
                  blend_shape_weights=animation.blend_shape_weights[chosen])
    skinning = skinning_matrices(asset.skeleton, forward_kinematics(asset.skeleton, sub))
    return sub.times, [None if skin is None else
                       pose_points(mesh, skin, skinning, sub, dtype=dtype)
                       for mesh, skin in zip(asset.meshes, asset.skins)]


#: Bytes of skinned points one chunk of :func:`skin_point_chunks` holds (the bound on a bake's memory).
CHUNK_BYTES = 64 * 2**20


def frames_per_chunk(vertices: int, *, dtype: type = np.float32, chunk_bytes: int = CHUNK_BYTES) -> int:
    """How many frames of ``vertices`` points fit in ``chunk_bytes`` (at least 1)."""
    return max(1, int(chunk_bytes // max(1, vertices * 3 * np.dtype(dtype).itemsize)))


def skin_point_chunks(points: np.ndarray, skin: Skin, skinning: np.ndarray, *, dtype: type = np.float32,
                      chunk_frames: int | None = None, chunk_vertices: int | None = None,
                      bounds: bool = False, out: "Callable[[int, int], Sequence[np.ndarray]] | None" = None
                      ) -> Iterator[Any] | Iterator[tuple[Any, np.ndarray]]:
    """:func:`skin_points` of every frame, a chunk of frames at a time, each chunk frame-major and contiguous.

    The same product as :func:`skin_points` (eq. 1 as one matrix product per
    chunk of vertices), but each vertex chunk's result is copied straight into
    a contiguous ``(frames, V, 3)`` buffer while it is still in cache, so a
    consumer (a point-cache writer) can hand out ``chunk[f]`` without a
    transposing copy. Memory is one chunk of frames, whatever the clip length.

    Parameters
    ----------
    points : array_like, shape (V, 3)
        Rest points in the mesh's own space, meters.
    skin : Skin
    skinning : array_like, shape (F, J, 4, 4)
        From :func:`skinning_matrices`.
    dtype : default: float32
    chunk_frames : int, optional
        Frames per chunk; default :func:`frames_per_chunk` (64 MiB of points).
    chunk_vertices : int, optional
        Vertices per matrix product; default about 2**18 / frames per chunk (2,048 at 128
        frames, at most 16,384): small enough that the transposing copy stays in cache,
        large enough that short chunks of frames do not mean many small products.
    bounds : bool, default: False
        Also yield each frame's bounding box (a point cache's ``extent``),
        reduced from the vertex-major blocks where that is cheap.
    out : callable, optional
        ``out(first_frame, count)`` -> ``count`` writable C-contiguous arrays of shape
        (V, 3) and ``dtype``: each chunk's frames are written into those (e.g. the
        storage of a writer's own arrays, :class:`toolkit.io.usd.PointSamples`) instead
        of a chunk buffer, and that sequence is what is yielded. Same values either way.

    Yields
    ------
    numpy.ndarray, shape (F_chunk, V, 3)
        Consecutive chunks covering all F frames, world-space meters (with ``out``:
        the sequence of its arrays). The buffer is reused for the next chunk (copy a
        chunk to keep it). With
        ``bounds``, ``(points, box)`` with ``box`` of shape (F_chunk, 2, 3):
        per frame the minimum and maximum corner.
    """
    points = np.asarray(points, dtype=np.float64)
    skinning = np.asarray(skinning, dtype=np.float64)
    if skinning.ndim != 4:
        raise ValidationError(f"skinning must have shape (F, J, 4, 4), got {skinning.shape}")
    frames, joints = skinning.shape[:2]
    vertices = skin.vertex_count
    if points.shape != (vertices, 3):
        raise ValidationError(f"points must have shape ({vertices}, 3), got {points.shape}")
    idx = checked_joint_indices(skin, joints)
    step = chunk_frames or frames_per_chunk(vertices, dtype=dtype)
    bound = points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    homogeneous = np.hstack([bound, np.ones((vertices, 1))])
    width = joints * 4
    cell = np.dtype((np.void, 3 * np.dtype(dtype).itemsize))   # one point as one element: a faster copy
    for f0 in range(0, frames, step):
        f1 = min(frames, f0 + step)
        fc = f1 - f0
        # S[(j, c), (f, i)] = skinning[f, j, i, c] for the three upper rows i.
        rows: np.ndarray = np.ascontiguousarray(skinning[f0:f1, :, :3, :].transpose(1, 3, 0, 2).reshape(width, fc * 3),
                                    dtype=dtype)
        if f0 == 0 or fc != step:
            if out is None:
                buffer = np.empty((fc, vertices, 3), dtype=dtype)
                cells = buffer.view(cell).reshape(fc, vertices)
            block_vertices = chunk_vertices or int(np.clip(2**18 // fc, 1024, 16384))
            block = np.empty((min(block_vertices, vertices), fc * 3), dtype=dtype)
        if out is not None:
            targets = _out_arrays(out(f0, fc), fc, vertices, dtype)
            frame_cells = [t.view(cell).reshape(vertices) for t in targets]
        lower = np.full(fc * 3, np.inf, dtype=dtype)
        upper = np.full(fc * 3, -np.inf, dtype=dtype)
        for start in range(0, vertices, block_vertices):
            stop = min(vertices, start + block_vertices)
            n = stop - start
            a, used_rows = _block_operands(idx, skin.weights, homogeneous, rows, start, stop, dtype)
            np.matmul(a, used_rows, out=block[:n])
            # The (n, frames) block of points, transposed into the frame-major chunk while it is in cache.
            if out is None:
                cells[:, start:stop] = block[:n].view(cell).reshape(n, fc).T
            else:
                by_vertex = block[:n].view(cell).reshape(n, fc)
                for f, target in enumerate(frame_cells):
                    target[start:stop] = by_vertex[:, f]
            if bounds:
                np.minimum(lower, block[:n].min(axis=0), out=lower)
                np.maximum(upper, block[:n].max(axis=0), out=upper)
        chunk = buffer if out is None else targets
        if bounds:
            yield chunk, np.stack([lower.reshape(fc, 3), upper.reshape(fc, 3)], axis=1)
        else:
            yield chunk


def _out_arrays(arrays: Sequence[np.ndarray], frames: int, vertices: int, dtype: type) -> list[np.ndarray]:
    """The arrays an ``out`` of :func:`skin_point_chunks` gave, checked: ``frames`` writable (V, 3) ``dtype``."""
    arrays = list(arrays)
    if len(arrays) != frames:
        raise ValidationError(f"out gave {len(arrays)} arrays for {frames} frames")
    for a in arrays:
        if (not isinstance(a, np.ndarray) or a.shape != (vertices, 3) or a.dtype != np.dtype(dtype)
                or not a.flags.c_contiguous or not a.flags.writeable):
            raise ValidationError(f"out must give writable C-contiguous ({vertices}, 3) {np.dtype(dtype)} arrays")
    return arrays


def with_blend_shapes(chunks: Iterator[np.ndarray], mesh: Mesh, skin: Skin, skinning: np.ndarray,
                      animation: Animation) -> Iterator[np.ndarray]:
    """Chunks of :func:`skin_point_chunks` (without ``bounds``) with ``mesh``'s blend shapes added in place.

    ``skinning`` (F, J, 4, 4) and ``animation`` (F frames, for the shape weights) are the ones the
    chunks were skinned with; a mesh without blend shapes passes through unchanged.
    """
    if not mesh.blend_shapes:
        yield from chunks
        return
    from .blendshapes import add_skinned_offsets, mesh_blend_weights

    weights = mesh_blend_weights(mesh, animation, skinning.shape[0])
    start = 0
    for chunk in chunks:
        stop = start + chunk.shape[0]
        add_skinned_offsets(chunk, mesh, skin, skinning[start:stop], weights[start:stop])
        start = stop
        yield chunk


def pose_point_chunks(mesh: Mesh, skin: Skin, skinning: np.ndarray, animation: Animation, *,
                      chunk_frames: int | None = None, bounds: bool = False,
                      out: "Callable[[int, int], Sequence[np.ndarray]] | None" = None
                      ) -> Iterator[Any] | Iterator[tuple[Any, np.ndarray]]:
    """:func:`pose_points` (float32) a chunk of frames at a time: what a point-cache writer consumes.

    Linear blend skinning goes through :func:`skin_point_chunks` (plus :func:`with_blend_shapes`);
    other methods (dual quaternions) through :func:`pose_points` on each chunk of frames. ``bounds``
    is honoured only for plain LBS (elsewhere the writer takes the extents itself); check with
    ``isinstance(item, tuple)``. So is ``out`` (see :func:`skin_point_chunks`): elsewhere the
    chunks are arrays of shape (F_chunk, V, 3).
    """
    if skin.method != DUAL_QUATERNION_SKINNING:
        if mesh.blend_shapes:
            yield from with_blend_shapes(skin_point_chunks(mesh.points, skin, skinning,  # type: ignore[arg-type]
                                                           chunk_frames=chunk_frames),  # no bounds: plain arrays
                                         mesh, skin, skinning, animation)
        else:
            yield from skin_point_chunks(mesh.points, skin, skinning, chunk_frames=chunk_frames, bounds=bounds,
                                         out=out)
        return
    from dataclasses import replace

    frames = np.shape(skinning)[0]
    step = chunk_frames or frames_per_chunk(mesh.vertex_count)
    assert animation.scales is not None and animation.blend_shape_weights is not None
    for start in range(0, frames, step):
        stop = min(frames, start + step)
        part = replace(animation, times=animation.times[start:stop], rotations=animation.rotations[start:stop],
                       translations=animation.translations[start:stop], scales=animation.scales[start:stop],
                       blend_shape_weights=animation.blend_shape_weights[start:stop])
        yield np.ascontiguousarray(pose_points(mesh, skin, skinning[start:stop], part, dtype=np.float32))

