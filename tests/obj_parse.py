"""What an OBJ parse gives, as one comparable value: for tests that compare the bulk and line-by-line passes."""
from __future__ import annotations

from typing import Any, Callable

from toolkit.errors import ReadError

_ARRAYS = ("positions", "texcoords", "counts", "corner_v", "corner_vt", "polygon_group", "polygon_material")


def parse_outcome(read: Callable[[], Any]) -> Any:
    """``read()``'s arrays (dtype, shape, bytes), group, material and mtllib names, or ``("error", message)``."""
    try:
        data = read()
    except ReadError as exc:
        return ("error", str(exc))
    arrays = [getattr(data, f) for f in _ARRAYS]
    return [(a.dtype.str, a.shape, a.tobytes()) for a in arrays], data.group_names, data.material_names, \
        data.mtllibs
