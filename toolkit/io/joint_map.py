"""Joint-map files: ``{source_joint: canonical_joint}`` JSON for ``--map FILE`` (``schemas/joint-map.schema.json``)."""
from __future__ import annotations

import json
from pathlib import Path

from ..canonical import CANONICAL_JOINT_NAMES, suggest_joint_names
from ..errors import ReadError
from ._atomic import write_files_atomically


def read_mapping_file(path: str | Path) -> dict[str, str | None]:
    """A ``{source_joint: canonical_joint}`` JSON file (``schemas/joint-map.schema.json``).

    Either the object itself or ``{"mapping": {...}}`` (as ``--write-map`` writes it); a value
    of ``null`` leaves that joint unmapped.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ReadError(f"cannot read the joint map: {exc.strerror}", path=path) from exc
    except json.JSONDecodeError as exc:
        raise ReadError(f"invalid JSON: {exc.msg}", path=path, where=f"line {exc.lineno}") from exc
    if isinstance(doc, dict) and isinstance(doc.get("mapping"), dict):
        doc = doc["mapping"]
    if not isinstance(doc, dict):
        raise ReadError("expected an object {source_joint: canonical_joint}", path=path)
    out: dict[str, str | None] = {}
    for key, value in doc.items():
        if key.startswith("$"):
            continue
        if value is not None and not isinstance(value, str):
            raise ReadError(f"the value of {key!r} must be a canonical joint name or null", path=path,
                            where=f"key {key!r}")
        if value is not None and value not in CANONICAL_JOINT_NAMES:
            hint = suggest_joint_names(value)
            raise ReadError(f"{value!r} is not a canonical joint"
                            + (f" (did you mean {', '.join(map(repr, hint))}?)" if hint else ""),
                            path=path, where=f"key {key!r}")
        out[key] = value
    return out


def write_mapping_file(document: dict, path: str | Path) -> None:
    """Write a joint-map document (as :func:`toolkit.ops.mapping.mapping_document` makes it), atomically."""
    write_files_atomically({Path(path): (json.dumps(document, indent=2) + "\n").encode("utf-8")})
