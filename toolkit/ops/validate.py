"""Validation of skins (and, through them, assets): findings with stable codes.

A first version: skin-weight checks. Each :class:`Finding` has a stable
``code``, a ``severity`` (``"error"``, ``"warning"``, ``"info"``), the mesh, the
first few vertex or joint indices and how many there are in all.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model import Asset, Skin

#: Default tolerance on |sum of weights - 1| (float64 data).
DEFAULT_WEIGHT_TOLERANCE = 1e-5
#: How many indices a finding lists before "... N in all".
SHOWN_INDICES = 5


@dataclass(frozen=True)
class Finding:
    """One problem found by a check.

    Attributes
    ----------
    code : str
        Stable identifier, e.g. ``"SKIN_WEIGHT_SUM"``.
    severity : {"error", "warning", "info"}
    message : str
        One line explaining what is wrong and what was expected.
    location : str
        ``"mesh 'body'"`` and the like.
    indices : tuple of int
        The first few offending vertex (or joint) indices.
    count : int
        How many there are in all.
    """

    code: str
    severity: str
    message: str
    location: str = ""
    indices: tuple[int, ...] = ()
    count: int = 0

    def __str__(self) -> str:
        where = f"{self.location}: " if self.location else ""
        shown = ""
        if self.indices:
            more = f", {self.count} in all" if self.count > len(self.indices) else ""
            shown = f" (at {list(self.indices)}{more})"
        return f"{self.severity}: {self.code}: {where}{self.message}{shown}"


@dataclass(frozen=True)
class Report:
    """Findings of one validation run."""

    findings: tuple[Finding, ...] = field(default_factory=tuple)

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == "error"]

    @property
    def ok(self) -> bool:
        """True when there is no error (warnings and infos allowed)."""
        return not self.errors


def _finding(code: str, severity: str, message: str, location: str, mask: np.ndarray) -> Finding | None:
    hits = np.nonzero(mask)[0]
    if hits.size == 0:
        return None
    return Finding(code=code, severity=severity, message=message, location=location,
                   indices=tuple(int(i) for i in hits[:SHOWN_INDICES]), count=int(hits.size))


def validate_skin(skin: Skin, joint_count: int, *, max_influences: int | None = None,
                  tolerance: float = DEFAULT_WEIGHT_TOLERANCE, location: str = "") -> list[Finding]:
    """Check one skin's weights.

    Parameters
    ----------
    skin : Skin
    joint_count : int
        Joints in the skeleton the skin refers to.
    max_influences : int, optional
        Flag vertices with more non-zero influences than this.
    tolerance : float, default: 1e-5
        Allowed ``|sum(w) - 1|`` per vertex.
    location : str
        Prefix for the findings (``"mesh 'body'"``).

    Returns
    -------
    list of Finding
        Codes: ``SKIN_WEIGHT_NOT_FINITE``, ``SKIN_WEIGHT_NEGATIVE``,
        ``SKIN_WEIGHT_SUM``, ``SKIN_NO_INFLUENCE``, ``SKIN_JOINT_OUT_OF_RANGE``,
        ``SKIN_DUPLICATE_JOINT``, ``SKIN_TOO_MANY_INFLUENCES``,
        ``SKIN_UNUSED_JOINT``.
    """
    w = skin.weights
    idx = skin.joint_indices
    finite = np.isfinite(w)
    wf = np.where(finite, w, 0.0)
    nonzero = wf != 0
    sums = wf.sum(axis=1)
    out_of_range = (idx < 0) | (idx >= joint_count)
    # Duplicates: the same joint in two non-zero slots of one vertex.
    keyed = np.where(nonzero, idx, -1 - np.arange(idx.shape[1])[None, :])
    ordered = np.sort(keyed, axis=1)
    duplicate = np.any((ordered[:, 1:] == ordered[:, :-1]) & (ordered[:, 1:] >= 0), axis=1)
    counts = nonzero.sum(axis=1)
    used = np.zeros(joint_count, dtype=bool)
    valid_slot = nonzero & ~out_of_range
    used[idx[valid_slot]] = True
    checks = [
        _finding("SKIN_WEIGHT_NOT_FINITE", "error", "weight is NaN or infinite", location,
                 ~np.all(finite, axis=1)),
        _finding("SKIN_WEIGHT_NEGATIVE", "error", "weight is negative", location, np.any(wf < 0, axis=1)),
        _finding("SKIN_WEIGHT_SUM", "error",
                 f"weights do not sum to 1 within {tolerance:g} (LBS eq. 2); sums "
                 f"{float(sums.min()):.6g}..{float(sums.max()):.6g}", location,
                 (np.abs(sums - 1.0) > tolerance) & (counts > 0)),
        _finding("SKIN_NO_INFLUENCE", "error", "vertex has no non-zero influence", location, counts == 0),
        _finding("SKIN_JOINT_OUT_OF_RANGE", "error",
                 f"joint index outside 0..{joint_count - 1}", location, np.any(out_of_range & nonzero, axis=1)),
        _finding("SKIN_DUPLICATE_JOINT", "warning", "the same joint appears twice on one vertex",
                 location, duplicate),
    ]
    if max_influences is not None:
        checks.append(_finding("SKIN_TOO_MANY_INFLUENCES", "warning",
                               f"more than {max_influences} non-zero influences", location,
                               counts > max_influences))
    checks.append(_finding("SKIN_UNUSED_JOINT", "info", "joints influence no vertex (indices are joints)",
                           location, ~used))
    return [c for c in checks if c is not None]


def validate_asset(asset: Asset, *, max_influences: int | None = None,
                   tolerance: float = DEFAULT_WEIGHT_TOLERANCE) -> Report:
    """Check every skin of ``asset``; unused joints are reported over all meshes together."""
    findings: list[Finding] = []
    if asset.skeleton is None:
        return Report(())
    joint_count = asset.skeleton.joint_count
    used = np.zeros(joint_count, dtype=bool)
    for mesh, skin in zip(asset.meshes, asset.skins):
        if skin is None:
            continue
        location = f"mesh {mesh.name!r}"
        for f in validate_skin(skin, joint_count, max_influences=max_influences, tolerance=tolerance,
                               location=location):
            if f.code != "SKIN_UNUSED_JOINT":
                findings.append(f)
        valid = (skin.weights != 0) & (skin.joint_indices >= 0) & (skin.joint_indices < joint_count)
        used[skin.joint_indices[valid]] = True
    if any(s is not None for s in asset.skins):
        unused = _finding("SKIN_UNUSED_JOINT", "info", "joints influence no vertex: "
                          + ", ".join(n for n, u in zip(asset.skeleton.names, used) if not u)[:200],
                          "skeleton", ~used)
        if unused is not None:
            findings.append(unused)
    return Report(tuple(findings))
