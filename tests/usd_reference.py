"""OpenUSD as the reference: BakeSkinning one time code at a time, and the stage validators."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def baked_points(path: Path, times: list[float]) -> dict[str, np.ndarray]:
    """Points of every skinned mesh, baked by ``UsdSkel.BakeSkinning`` at each time code.

    Returns mesh prim name -> (len(times), P, 3) in the stage's units. Each time code is
    baked alone (``Gf.Interval(t, t)``): usd-core 26.11 rescales time codes when baking an
    interval.
    """
    from pxr import Gf, Usd, UsdGeom, UsdSkel

    out: dict[str, list[np.ndarray]] = {}
    for t in times:
        stage = Usd.Stage.Open(str(path))
        stage.SetEditTarget(stage.GetSessionLayer())  # bake into the session layer, never the file
        roots = [UsdSkel.Root(p) for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
        for root in roots:
            assert UsdSkel.BakeSkinning(root, Gf.Interval(t, t))
        for prim in stage.Traverse():
            if prim.IsA(UsdGeom.Mesh) and prim.HasAPI(UsdSkel.BindingAPI):
                out.setdefault(prim.GetName(), []).append(
                    np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(t), dtype=np.float64))
    return {k: np.stack(v) for k, v in out.items()}


def validation_errors(path: Path) -> list[str]:
    """Errors (not warnings) from every validator usd-core registers (``pxr.UsdValidation``)."""
    from pxr import Usd, UsdValidation

    stage = Usd.Stage.Open(str(path))
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    found = UsdValidation.ValidationContext(validators).Validate(stage)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in found
            if e.GetType() == UsdValidation.ValidationErrorType.Error]


def skeleton_topology_ok(path: Path) -> tuple[bool, str]:
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(path))
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Skeleton):
            ok, why = UsdSkel.Topology(UsdSkel.Skeleton(prim).GetJointsAttr().Get()).Validate()
            if not ok:
                return False, why
    return True, ""
