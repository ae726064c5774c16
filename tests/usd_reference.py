"""OpenUSD as the reference: BakeSkinning one time code at a time, and the stage validators."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def baked_points(path: Path, times: list[float]) -> dict[str, np.ndarray]:
    """``UsdSkel.BakeSkinning`` one time code at a time (see :func:`toolkit.io.usd.bake_points`)."""
    from toolkit.io.usd import bake_points

    return bake_points(path, times)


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
