"""Animation: sampled local joint transforms of one clip."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..conventions import DEFAULT_FPS
from ..errors import ValidationError
from ..limits import limit
from ._arrays import frozen_array


@dataclass(frozen=True, eq=False)
class Animation:
    """One clip: per-frame local transforms of every joint of a skeleton.

    Joints are in the skeleton's order. A local transform is
    ``T(translation) @ R(rotation) @ S(scale)`` relative to the parent and
    replaces the joint's rest transform for that frame (as glTF channels and
    UsdSkel's ``SkelAnimation`` do).

    Parameters
    ----------
    name : str
    fps : float
        Nominal sample rate, frames per second.
    times : array_like, shape (F,)
        Sample times in seconds, strictly increasing.
    rotations : array_like, shape (F, J, 4)
        Local joint rotations, quaternions ``(x, y, z, w)``; normalized on
        construction.
    translations : array_like, shape (F, J, 3)
        Local joint translations, meters (root translation in joint 0's row
        for a canonical skeleton: ``BODY``; ``hip`` carries the pelvis motion).
    scales : array_like, shape (F, J, 3), optional
        Local joint scales; ones by default.
    blend_shape_names : tuple of str
        Blend-shape channels this clip drives, by shape name (every mesh's shape of that name).
    blend_shape_weights : array_like, shape (F, len(blend_shape_names)), optional
        Their weights per sample.
    """

    name: str
    fps: float
    times: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray
    scales: np.ndarray | None = None
    blend_shape_names: tuple[str, ...] = ()
    blend_shape_weights: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"animation {self.name!r}"
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise ValidationError(f"fps must be a positive number, got {self.fps}", where=where)
        times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        if times.size == 0:
            raise ValidationError("an animation needs at least one sample", where=where)
        if times.size > limit("frames"):
            raise ValidationError(f"{times.size} frames is more than the limit of {limit('frames')} "
                                  f"(set TOOLKIT_MAX_FRAMES to raise it)", where=where)
        if not np.all(np.isfinite(times)):
            raise ValidationError("times contain NaN or Inf", where=where)
        steps = np.diff(times)
        if np.any(steps <= 0):
            k = int(np.nonzero(steps <= 0)[0][0]) + 1
            raise ValidationError(f"times must increase strictly; sample {k} at {times[k]} s "
                                  f"follows {times[k - 1]} s", where=where)
        frames = times.size
        rot = np.asarray(self.rotations, dtype=np.float64)
        if rot.ndim != 3 or rot.shape[0] != frames or rot.shape[2] != 4:
            raise ValidationError(f"rotations must have shape ({frames}, J, 4), got {rot.shape}",
                                  where=where)
        joints = rot.shape[1]
        norms = np.linalg.norm(rot, axis=-1, keepdims=True)
        if not np.all(np.isfinite(rot)) or np.any(norms < 1e-12):
            raise ValidationError("rotations contain NaN, Inf or zero quaternions", where=where)
        tra = np.asarray(self.translations, dtype=np.float64)
        if tra.shape != (frames, joints, 3) or not np.all(np.isfinite(tra)):
            raise ValidationError(f"translations must be finite with shape ({frames}, {joints}, 3), "
                                  f"got {tra.shape}", where=where)
        scl = np.ones((frames, joints, 3)) if self.scales is None else np.asarray(self.scales, np.float64)
        if scl.shape != (frames, joints, 3) or not np.all(np.isfinite(scl)):
            raise ValidationError(f"scales must be finite with shape ({frames}, {joints}, 3), "
                                  f"got {scl.shape}", where=where)
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "times", frozen_array(times))
        object.__setattr__(self, "rotations", frozen_array(rot / norms))
        object.__setattr__(self, "translations", frozen_array(tra))
        object.__setattr__(self, "scales", frozen_array(scl))
        names = tuple(str(n) for n in self.blend_shape_names)
        weights = np.zeros((frames, 0)) if self.blend_shape_weights is None else \
            np.asarray(self.blend_shape_weights, dtype=np.float64)
        if weights.shape != (frames, len(names)) or not np.all(np.isfinite(weights)):
            raise ValidationError(f"blend_shape_weights must be finite with shape ({frames}, {len(names)}), "
                                  f"got {weights.shape}", where=where)
        if len(set(names)) != len(names):
            raise ValidationError("blend_shape_names must be unique", where=where)
        object.__setattr__(self, "blend_shape_names", names)
        object.__setattr__(self, "blend_shape_weights", frozen_array(weights))

    @property
    def frame_count(self) -> int:
        """Number of samples F."""
        return int(self.times.shape[0])

    @property
    def joint_count(self) -> int:
        """Number of joints J."""
        return int(self.rotations.shape[1])

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, seconds."""
        return float(self.times[-1] - self.times[0])

    @classmethod
    def rest(cls, skeleton: "Skeleton", *, name: str = "rest", fps: float = DEFAULT_FPS,
             times: np.ndarray | None = None) -> "Animation":
        """A clip that holds the skeleton's rest pose at ``times`` (default: one sample at 0 s)."""
        from ..transforms import decompose_trs

        times = np.zeros(1) if times is None else np.asarray(times, dtype=np.float64)
        t, r, s = decompose_trs(skeleton.rest_local)
        frames = times.shape[0]
        return cls(name=name, fps=fps, times=times,
                   rotations=np.broadcast_to(r, (frames,) + r.shape),
                   translations=np.broadcast_to(t, (frames,) + t.shape),
                   scales=np.broadcast_to(s, (frames,) + s.shape))


from .skeleton import Skeleton  # noqa: E402  (type reference only)
