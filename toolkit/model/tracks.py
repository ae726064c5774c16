"""Euler tracks: the paper's joint-angle sets Jx, Jy, Jz (plus pelvis translation) as a table."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..conventions import DEFAULT_FPS, EULER_ORDER, EULER_ORDERS
from ..errors import ValidationError
from ._arrays import frozen_array

#: Channel names of a track column ``joint.channel``: rotations in degrees, translations in meters.
ROTATION_CHANNELS = ("rx", "ry", "rz")
TRANSLATION_CHANNELS = ("tx", "ty", "tz")
CHANNELS = TRANSLATION_CHANNELS + ROTATION_CHANNELS
#: Columns ``shape:NAME`` carry the weight of the blend shape NAME (a Poser morph dial: ``shape:head.Frown``).
SHAPE_PREFIX = "shape:"


@dataclass(frozen=True, eq=False)
class EulerTracks:
    """Keyframed joint channels, as a track file holds them.

    Parameters
    ----------
    times : array_like, shape (F,)
        Key times in seconds, strictly increasing (keys may be at any times).
    columns : sequence of str, length C
        ``"joint.channel"`` with channel one of ``tx ty tz rx ry rz``.
    values : array_like, shape (F, C)
        Angles in degrees (``r*``), translations in meters (``t*``; offsets
        from the joint's rest position).
    fps : float, default: 25
        The rate the tracks are meant to be played at (v of the paper).
    order : str, default: ``"ZYX"``
        Euler order: ``R = Rz @ Ry @ Rx`` (eq. 3) for ``"ZYX"``.
    joint_orders : dict, optional
        Per-joint overrides of ``order``.
    """

    times: np.ndarray
    columns: tuple[str, ...]
    values: np.ndarray
    fps: float = DEFAULT_FPS
    order: str = EULER_ORDER
    joint_orders: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        values = np.asarray(self.values, dtype=np.float64)
        columns = tuple(self.columns)
        if values.shape != (times.size, len(columns)):
            raise ValidationError(f"values must have shape ({times.size}, {len(columns)}), got {values.shape}")
        if times.size == 0:
            raise ValidationError("tracks need at least one key")
        bad = ~np.isfinite(times)
        if bad.any():
            raise ValidationError(f"time of key {int(np.nonzero(bad)[0][0])} is not a number")
        steps = np.diff(times)
        if np.any(steps <= 0):
            k = int(np.nonzero(steps <= 0)[0][0]) + 1
            raise ValidationError(f"times must increase strictly: key {k} at {times[k]} s follows {times[k - 1]} s")
        nonfinite = ~np.isfinite(values)
        if nonfinite.any():
            k, c = (int(x) for x in np.argwhere(nonfinite)[0])
            raise ValidationError(f"value of {columns[c]} at key {k} (t = {times[k]} s) is NaN or infinite")
        seen = set()
        for column in columns:
            joint, _, channel = column.rpartition(".")
            if column.startswith(SHAPE_PREFIX):
                if not column[len(SHAPE_PREFIX):]:
                    raise ValidationError(f"column {column!r} names no blend shape after {SHAPE_PREFIX!r}")
            elif not joint or channel not in CHANNELS:
                raise ValidationError(f"column {column!r} is not 'joint.channel' with channel one of "
                                      f"{' '.join(CHANNELS)}, nor '{SHAPE_PREFIX}NAME' (a blend-shape weight)")
            if column in seen:
                raise ValidationError(f"column {column!r} appears twice")
            seen.add(column)
        for joint, order in {"": self.order, **self.joint_orders}.items():
            if order.upper() not in EULER_ORDERS:
                raise ValidationError(f"rotation order {order!r}{' of ' + joint if joint else ''} is not one of "
                                      f"{' '.join(EULER_ORDERS)}")
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise ValidationError(f"fps must be positive, got {self.fps}")
        object.__setattr__(self, "times", frozen_array(times))
        object.__setattr__(self, "values", frozen_array(values))
        object.__setattr__(self, "columns", columns)
        object.__setattr__(self, "order", self.order.upper())
        object.__setattr__(self, "fps", float(self.fps))

    @property
    def joints(self) -> tuple[str, ...]:
        """Joint names with at least one channel, in column order."""
        return tuple(dict.fromkeys(c.rpartition(".")[0] for c in self.columns if not c.startswith(SHAPE_PREFIX)))

    @property
    def shapes(self) -> tuple[str, ...]:
        """Blend shapes whose weights the tracks drive (``shape:NAME`` columns), in column order."""
        return tuple(c[len(SHAPE_PREFIX):] for c in self.columns if c.startswith(SHAPE_PREFIX))

    def shape_weights(self) -> np.ndarray:
        """Weights (F, S) of :attr:`shapes` at the keys."""
        cols = [k for k, c in enumerate(self.columns) if c.startswith(SHAPE_PREFIX)]
        return self.values[:, cols]

    @property
    def duration(self) -> float:
        """Last key time, seconds."""
        return float(self.times[-1])

    def channel(self, joint: str, channel: str) -> np.ndarray | None:
        """Values of one channel, shape (F,), or None when the file does not have it."""
        try:
            return self.values[:, self.columns.index(f"{joint}.{channel}")]
        except ValueError:
            return None

    def order_of(self, joint: str) -> str:
        """The Euler order that applies to ``joint``."""
        return self.joint_orders.get(joint, self.order).upper()

    def angles(self, joint: str) -> np.ndarray:
        """``(rx, ry, rz)`` of ``joint`` in radians, shape (F, 3); missing channels are 0."""
        out = np.zeros((self.times.size, 3))
        for k, ch in enumerate(ROTATION_CHANNELS):
            v = self.channel(joint, ch)
            if v is not None:
                out[:, k] = np.radians(v)
        return out

    def offsets(self, joint: str) -> np.ndarray | None:
        """``(tx, ty, tz)`` of ``joint`` in meters, shape (F, 3), or None without translation channels."""
        cols = [self.channel(joint, ch) for ch in TRANSLATION_CHANNELS]
        if all(c is None for c in cols):
            return None
        return np.stack([np.zeros(self.times.size) if c is None else c for c in cols], axis=1)
