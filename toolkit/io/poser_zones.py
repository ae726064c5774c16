"""Poser joint zones as LBS weights: how much of a child's rotation a vertex takes.

A Poser joint (the actor's own ``twist?`` and two ``joint?`` channels, the
channel's ``otherActor`` being the parent) deforms the parent's and the child's
vertices through zones, one set per channel (see ``docs/poser.md`` and the
unofficial CR2 specification, "twist" and "joint"):

- ``angles A B C D`` (Poser 4 blend zones): four lines from the channel's
  ``center`` in the plane across the channel's axis, in the joint's local frame
  (the actor's ``orientation``). Going round by increasing angle
  ``D < C < B < A < D + 360``: between C and B (the inclusion angle, the child's
  side) the child's weight is 1, between A and D + 360 (the exclusion angle, the
  parent's side) 0, and it ramps (smoothstep) from 0 at D to 1 at C and from 1 at
  B to 0 at A. Angles are measured ``atan2(y, x)`` for ``jointZ``, ``atan2(z, x)``
  for ``jointY`` and ``atan2(y, -z)`` for ``jointX`` (local coordinates): the
  conventions under which PHF-LoRes's own joint channels leave 94 % of the
  vertices within 0.05 PNU of each joint on the right side (the child's outside
  the exclusion, the parent's outside the inclusion angle); every other choice
  of plane axes and signs scores at most 90 % on its axis, and ignoring the
  ``orientation`` 92 % overall.
- ``sphereMatsRaw``: inner and outer ellipsoids; 1 inside the inner, 0 outside
  the outer, smoothstep between. Where a channel has both, the spheres are used
  (Poser's "spherical falloff zones" switch).
- ``twist? startPt endPt``: the twist spreads along the axis from ``startPt``
  (none) to ``endPt`` (all), world coordinates on that axis.
- ``smoothScale? smoothZones a b c d``: the same kind of ramp for scaling, along
  the axis: 1 between ``b`` and ``c``, 0 outside ``a``..``d``.

LBS has one weight per vertex and joint for all three axes, so a joint's weight
is the mean of its two bend channels' zones (a twist ramp only where a joint has
no bend zones); see :func:`bend_weight`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..ops.rig import smoothstep, sphere_zone  # noqa: F401 (re-exported: they lived here)

#: The in-plane coordinates (u, v) an ``angles`` zone is measured in, per channel axis: theta = atan2(v, u).
ANGLE_PLANES = {"Z": ((0, 1.0), (1, 1.0)), "Y": ((0, 1.0), (2, 1.0)), "X": ((2, -1.0), (1, 1.0))}


@dataclass
class ChannelZone:
    """The zone of one of an actor's own joint channels, in Poser units (PNU).

    ``kind`` is ``"joint"``, ``"twist"`` or ``"smoothScale"``; ``axis`` ``"X"``,
    ``"Y"`` or ``"Z"``; ``center`` (3,) the joint centre; ``angles`` the four
    blend angles in degrees; ``inner``/``outer`` 4x4 column-vector ellipsoid
    matrices (unit sphere -> zone); ``start``/``end`` the twist range on the axis;
    ``smooth`` the four ``smoothZones`` values; ``maps`` the weight maps its
    ``zones { weightmapzone }`` name; ``line`` where the channel starts.
    """

    kind: str
    axis: str
    line: int = 0
    center: np.ndarray | None = None
    angles: tuple[float, float, float, float] | None = None
    inner: np.ndarray | None = None
    outer: np.ndarray | None = None
    start: float | None = None
    end: float | None = None
    smooth: tuple[float, float, float, float] | None = None
    maps: list[str] = field(default_factory=list)

    def scaled(self, scale: float) -> "ChannelZone":
        """The same zone with lengths multiplied by ``scale`` (PNU -> meters)."""
        def matrix(m: np.ndarray | None) -> np.ndarray | None:
            if m is None:
                return None
            out = m.copy()
            out[:3, :] *= scale
            return out

        return ChannelZone(kind=self.kind, axis=self.axis, line=self.line,
                           center=None if self.center is None else self.center * scale, angles=self.angles,
                           inner=matrix(self.inner), outer=matrix(self.outer),
                           start=None if self.start is None else self.start * scale,
                           end=None if self.end is None else self.end * scale,
                           smooth=None if self.smooth is None else tuple(v * scale for v in self.smooth),
                           maps=list(self.maps))


def zone_angles(points: np.ndarray, center: np.ndarray, frame: np.ndarray, axis: str) -> np.ndarray:
    """Angle in degrees (-180, 180] of each point about ``center`` in the plane across ``axis``.

    ``frame`` (3, 3) has the joint's local axes as columns (world = frame @ local);
    the plane's coordinates are :data:`ANGLE_PLANES`.
    """
    local = (np.asarray(points, dtype=np.float64) - center) @ frame
    (iu, su), (iv, sv) = ANGLE_PLANES[axis]
    return np.degrees(np.arctan2(sv * local[:, iv], su * local[:, iu]))


def angle_zone(points: np.ndarray, center: np.ndarray, frame: np.ndarray, axis: str,
               angles: tuple[float, float, float, float]) -> np.ndarray:
    """The child's weight (N,) at ``points`` from an ``angles A B C D`` blend zone (see the module docstring)."""
    a_, b_, c_, d_ = (float(x) for x in angles)
    theta = zone_angles(points, center, frame, axis)
    t = (theta - d_) % 360.0
    c = (c_ - d_) % 360.0
    b = c + (b_ - c_) % 360.0
    a = b + (a_ - b_) % 360.0
    if a > 360.0:  # not in the order D < C < B < A going round: treat the excess as no exclusion
        a = 360.0
    rise = smoothstep(t / max(c, 1e-9))
    fall = smoothstep((a - t) / max(a - b, 1e-9))
    return np.where(t <= c, rise, np.where(t <= b, 1.0, np.where(t < a, fall, 0.0)))


def ramp_zone(points: np.ndarray, axis: str, start: float, end: float) -> np.ndarray:
    """0 before ``start`` and 1 after ``end`` along the world ``axis``, smoothstep between (a twist zone)."""
    x = np.asarray(points, dtype=np.float64)[:, "XYZ".index(axis)]
    span = end - start
    if abs(span) < 1e-12:
        return (x >= start).astype(np.float64) if end >= start else (x <= start).astype(np.float64)
    return smoothstep((x - start) / span)


def band_zone(points: np.ndarray, axis: str, zones: tuple[float, float, float, float]) -> np.ndarray:
    """A ``smoothZones a b c d`` scale zone along the world ``axis``: 1 in [b, c], 0 outside [a, d]."""
    a, b, c, d = zones
    x = np.asarray(points, dtype=np.float64)[:, "XYZ".index(axis)]
    up = smoothstep((x - a) / max(b - a, 1e-12))
    down = smoothstep((d - x) / max(d - c, 1e-12))
    return np.minimum(up, down)


def channel_weight(zone: ChannelZone, points: np.ndarray, frame: np.ndarray) -> np.ndarray | None:
    """One bend channel's child weight (N,) at ``points``: spheres if it has them, else angles, else None."""
    if zone.inner is not None and zone.outer is not None:
        return sphere_zone(points, zone.inner, zone.outer)
    if zone.angles is not None and zone.center is not None:
        return angle_zone(points, zone.center, frame, zone.axis, zone.angles)
    return None


def bend_weight(zones: list[ChannelZone], points: np.ndarray, frame: np.ndarray,
                *, own_part: bool = False) -> np.ndarray | None:
    """A joint's LBS weight (N,) at ``points``: the mean of its bend channels' zones.

    On the parent's vertices (``own_part=False``) every bend channel counts; on
    the child's own vertices only ``angles`` zones do (a sphere channel counts
    1 there, as the spheres weight the parent's side). Where the joint has no
    bend zone at all, its twist zone (``startPt``..``endPt``) is the weight on the
    parent's side. None when the joint has no zone of either kind.
    """
    found = []
    for zone in zones:
        if zone.kind != "joint":
            continue
        w = channel_weight(zone, points, frame)
        if w is None:
            continue
        if own_part and zone.inner is not None:
            w = np.ones(len(points))
        found.append(w)
    if found:
        return np.mean(found, axis=0)
    if own_part:
        return None
    for zone in zones:
        if zone.kind == "twist" and zone.start is not None and zone.end is not None:
            return ramp_zone(points, zone.axis, zone.start, zone.end)
    return None


def has_angles(zones: list[ChannelZone]) -> bool:
    """Whether any bend channel of the joint is weighted by its ``angles`` (no spheres on it)."""
    return any(z.kind == "joint" and z.angles is not None and z.center is not None and z.inner is None
               for z in zones)
