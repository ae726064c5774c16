"""Track files: the paper's Euler angle sets as CSV (``.csv``) or JSON (``.json``).

CSV::

    # order=ZYX fps=25
    time,hip.tx,hip.ty,hip.tz,hip.rx,hip.ry,hip.rz,abdomen.rx,...
    0,0,0,0,0,0,0,0,...

- an optional first comment line with ``key=value`` settings: ``order`` (default
  ZYX, meaning R = Rz·Ry·Rx), ``fps`` (default 25), ``angles`` (``deg`` or ``rad``),
  ``length`` (``m``, ``cm`` or ``mm``);
- ``time`` in seconds, keys at any times, strictly increasing;
- any subset of the 51 movable joints' ``rx ry rz`` (degrees) and the ``tx ty tz``
  of ``hip``/``BODY`` (meters, offsets from the rest position); missing ones stay at rest;
- ``shape:NAME`` columns: the weight of the figure's blend shape NAME (a Poser morph dial,
  ``shape:head.Frown``), unitless, linear between keys.

JSON (``schemas/tracks.schema.json``): ``{"format": "toolkit-tracks", "version": 1,
"fps", "order", "units": {"angle", "length", "time"}, "joints", "joint_orders",
"times", "channels", "values"}`` with ``values`` one row per time.

Values are converted to degrees and meters at this border; writers use the
shortest exact float text, so round trips are exact.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..canonical import CANONICAL_JOINT_NAMES, MOVABLE_JOINT_NAMES, TRANSLATABLE_JOINT_NAMES, suggest_joint_names
from ..conventions import DEFAULT_FPS, EULER_ORDER
from ..errors import ReadError, ToolkitError, UsageError
from ..model.tracks import ROTATION_CHANNELS, SHAPE_PREFIX, TRANSLATION_CHANNELS, EulerTracks
from ._atomic import write_files_atomically

ANGLE_UNITS = {"deg": 1.0, "degrees": 1.0, "rad": 180.0 / math.pi, "radians": 180.0 / math.pi}
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
TRACK_EXTENSIONS = (".csv", ".json")
#: Poser pose files: poses (.pz2), hand poses (.hd2), face poses (.fc2), and their gzipped forms.
POSE_EXTENSIONS = (".pz2", ".p2z", ".hd2", ".hdz", ".fc2", ".fcz")


def _read_utf8(path: Path) -> str:
    """The file as UTF-8 text (a BOM is allowed); a clear error for anything else."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ReadError(f"not UTF-8 text (byte {exc.start}: {data[exc.start:exc.start + 1]!r})", path=path) from None


def check_columns(columns: tuple[str, ...], path: Path, where: str = "header") -> None:
    """Every column names a canonical joint that has that channel; errors suggest the nearest names."""
    for column in columns:
        if column.startswith(SHAPE_PREFIX) and column[len(SHAPE_PREFIX):]:
            continue  # a blend-shape weight: the figure says whether it has that shape
        joint, _, channel = column.rpartition(".")
        if channel not in ROTATION_CHANNELS + TRANSLATION_CHANNELS or not joint:
            raise ReadError(f"column {column!r} is not 'joint.channel' (channels: tx ty tz rx ry rz) nor "
                            f"'{SHAPE_PREFIX}NAME' (a blend-shape weight)", path=path, where=where)
        if joint not in CANONICAL_JOINT_NAMES:
            near = suggest_joint_names(joint)
            hint = f"; did you mean {', '.join(repr(n) for n in near)}?" if near else ""
            raise ReadError(f"unknown joint {joint!r} in column {column!r}{hint}", path=path, where=where)
        if channel in ROTATION_CHANNELS and joint not in MOVABLE_JOINT_NAMES:
            raise ReadError(f"joint {joint!r} is fixed: it has no rotation channels (column {column!r})",
                            path=path, where=where)
        if channel in TRANSLATION_CHANNELS and joint not in TRANSLATABLE_JOINT_NAMES:
            raise ReadError(f"joint {joint!r} has no translation channels (column {column!r}); only "
                            f"{', '.join(TRANSLATABLE_JOINT_NAMES)} translate", path=path, where=where)


def _unit(table: dict[str, float], value: str, kind: str, path: Path, where: str) -> float:
    try:
        return table[value.lower()]
    except KeyError:
        raise ReadError(f"unknown {kind} unit {value!r}; expected one of {', '.join(table)}", path=path,
                        where=where) from None


def _convert(columns: tuple[str, ...], values: np.ndarray, angle: float, length: float) -> np.ndarray:
    if angle == 1.0 and length == 1.0:
        return values
    factor = np.array([1.0 if c.startswith(SHAPE_PREFIX) else angle if c.endswith(ROTATION_CHANNELS) else length
                       for c in columns])
    return values * factor


def _tracks(path: Path, where: str, **kwargs: Any) -> EulerTracks:
    try:
        return EulerTracks(**kwargs)
    except ToolkitError as exc:
        raise ReadError(exc.message, path=path, where=where) from exc


def read_csv(path: str | Path, text: str | None = None) -> EulerTracks:
    """Read a CSV track file."""
    path = Path(path)
    if text is None:
        text = _read_utf8(path)
    lines = text.splitlines()
    settings: dict[str, str] = {}
    header_line = None
    rows: list[list[float]] = []
    columns: tuple[str, ...] = ()
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            if header_line is None:
                for item in stripped[1:].replace(",", " ").split():
                    key, sep, value = item.partition("=")
                    if sep:
                        settings[key.strip().lower()] = value.strip()
            continue
        cells = [c.strip() for c in stripped.split(",")]
        if header_line is None:
            header_line = number
            if cells[0].lower() != "time":
                raise ReadError(f"the header must start with 'time', got {cells[0]!r}", path=path,
                                where=f"line {number}")
            columns = tuple(cells[1:])
            check_columns(columns, path, where=f"line {number}")
            if len(set(columns)) != len(columns):
                dup = next(c for c in columns if columns.count(c) > 1)
                raise ReadError(f"column {dup!r} appears twice", path=path, where=f"line {number}")
            continue
        if len(cells) != len(columns) + 1:
            raise ReadError(f"{len(cells)} values for {len(columns) + 1} columns", path=path, where=f"line {number}")
        try:
            row = [float(c) for c in cells]
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise ReadError(f"{bad!r} is not a number", path=path, where=f"line {number}") from None
        if not all(math.isfinite(v) for v in row):
            col = next(i for i, v in enumerate(row) if not math.isfinite(v))
            name = "time" if col == 0 else columns[col - 1]
            raise ReadError(f"{name} is NaN or infinite", path=path, where=f"line {number}")
        if rows and row[0] <= rows[-1][0]:
            raise ReadError(f"time {row[0]} s does not come after {rows[-1][0]} s: times must increase strictly",
                            path=path, where=f"line {number}")
        rows.append(row)
    if header_line is None:
        raise ReadError("no header row ('time,joint.channel,...')", path=path)
    if not rows:
        raise ReadError("no keys after the header", path=path)
    table = np.array(rows)
    angle = _unit(ANGLE_UNITS, settings.get("angles", "deg"), "angle", path, "line 1")
    length = _unit(LENGTH_UNITS, settings.get("length", "m"), "length", path, "line 1")
    try:
        fps = float(settings.get("fps", DEFAULT_FPS))
    except ValueError:
        raise ReadError(f"fps={settings['fps']!r} is not a number", path=path, where="line 1") from None
    return _tracks(path, "line 1", times=table[:, 0], columns=columns,
                   values=_convert(columns, table[:, 1:], angle, length), fps=fps,
                   order=settings.get("order", EULER_ORDER), metadata={"source": str(path)})


def _is_float(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _number_text(value: float) -> str:
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def csv_text(tracks: EulerTracks) -> str:
    """CSV text of ``tracks`` (degrees, meters); exact round trip through :func:`read_csv`."""
    lines = [f"# order={tracks.order} fps={_number_text(tracks.fps)}",
             ",".join(("time",) + tracks.columns)]
    for t, row in zip(tracks.times, tracks.values):
        lines.append(",".join([_number_text(t)] + [_number_text(v) for v in row]))
    if tracks.joint_orders:
        raise UsageError("per-joint rotation orders need the JSON track format")
    return "\n".join(lines) + "\n"


def read_json(path: str | Path, text: str | None = None) -> EulerTracks:
    """Read a JSON track file (``schemas/tracks.schema.json``)."""
    path = Path(path)
    try:
        doc = json.loads(_read_utf8(path) if text is None else text)
    except json.JSONDecodeError as exc:
        raise ReadError(f"invalid JSON: {exc.msg}", path=path, where=f"line {exc.lineno}") from exc
    except RecursionError:
        raise ReadError("JSON nested too deeply", path=path) from None
    if not isinstance(doc, dict) or doc.get("format") != "toolkit-tracks":
        raise ReadError("not a toolkit track file (\"format\": \"toolkit-tracks\" missing)", path=path)
    for key in ("times", "channels", "values"):
        if key not in doc:
            raise ReadError(f"missing {key!r}", path=path)
    _check_types(doc, path)
    columns = tuple(doc["channels"])
    check_columns(columns, path, where="channels")
    units = doc.get("units", {})
    angle = _unit(ANGLE_UNITS, str(units.get("angle", "deg")), "angle", path, "units.angle")
    length = _unit(LENGTH_UNITS, str(units.get("length", "m")), "length", path, "units.length")
    if str(units.get("time", "s")) != "s":
        raise ReadError(f"unknown time unit {units.get('time')!r}; expected 's'", path=path, where="units.time")
    try:
        times = np.array(doc["times"], dtype=np.float64)
        values = np.array(doc["values"], dtype=np.float64).reshape(times.size, len(columns))
    except (TypeError, ValueError) as exc:
        raise ReadError(f"times/values are not a {len(doc['times'])} x {len(columns)} table of numbers ({exc})",
                        path=path, where="values") from None
    listed = doc.get("joints")
    present = list(dict.fromkeys(c.rpartition(".")[0] for c in columns if not c.startswith(SHAPE_PREFIX)))
    if listed is not None and list(listed) != present:
        raise ReadError(f"'joints' {list(listed)} does not match the joints of 'channels' {present}", path=path,
                        where="joints")
    return _tracks(path, "values", times=times, columns=columns, values=_convert(columns, values, angle, length),
                   fps=float(doc.get("fps", DEFAULT_FPS)), order=str(doc.get("order", EULER_ORDER)),
                   joint_orders=dict(doc.get("joint_orders", {})), metadata={"source": str(path)})


def _check_types(doc: dict, path: Path) -> None:
    """A ReadError naming the field whose JSON type is wrong (before anything is converted)."""
    def is_number(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    expected = {"channels": (list, "a list of 'joint.channel' strings"), "times": (list, "a list of numbers"),
                "values": (list, "a list of rows of numbers"), "units": (dict, 'an object {"angle", "length", "time"}'),
                "joints": (list, "a list of joint names"), "joint_orders": (dict, "an object {joint: order}"),
                "order": (str, "a rotation order such as 'ZYX'")}
    for key, (kind, what) in expected.items():
        if key in doc and not isinstance(doc[key], kind):
            raise ReadError(f"{key!r} must be {what}, got {type(doc[key]).__name__}", path=path, where=key)
    if not all(isinstance(c, str) for c in doc["channels"]):
        raise ReadError("'channels' must be a list of strings", path=path, where="channels")
    if "fps" in doc and not (is_number(doc["fps"]) and math.isfinite(doc["fps"])):
        raise ReadError(f"'fps' must be a number, got {doc['fps']!r}"[:200], path=path, where="fps")
    for key in ("angle", "length", "time"):
        if key in doc.get("units", {}) and not isinstance(doc["units"][key], str):
            raise ReadError(f"units.{key} must be a string", path=path, where=f"units.{key}")
    for key in ("joints",):
        if key in doc and not all(isinstance(j, str) for j in doc[key]):
            raise ReadError(f"{key!r} must be a list of strings", path=path, where=key)
    for joint, order in doc.get("joint_orders", {}).items():
        if not isinstance(order, str):
            raise ReadError(f"joint_orders.{joint} must be a string such as 'ZYX'", path=path,
                            where=f"joint_orders.{joint}")
    if not all(is_number(t) for t in doc["times"]):
        raise ReadError("'times' must be a list of numbers", path=path, where="times")
    if not all(isinstance(row, list) and all(is_number(v) for v in row) for row in doc["values"]):
        raise ReadError("'values' must be a list of rows (lists) of numbers", path=path, where="values")


def json_text(tracks: EulerTracks) -> str:
    """JSON text of ``tracks``; exact round trip through :func:`read_json`."""
    doc = {"format": "toolkit-tracks", "version": 1, "fps": tracks.fps, "order": tracks.order,
           "units": {"angle": "deg", "length": "m", "time": "s"}, "joints": list(tracks.joints),
           "joint_orders": dict(tracks.joint_orders), "times": tracks.times.tolist(),
           "channels": list(tracks.columns), "values": tracks.values.tolist()}
    return json.dumps(doc, indent=1) + "\n"


def read_tracks(path: str | Path) -> EulerTracks:
    """Read a ``.csv`` or ``.json`` track file, or a Poser pose (``.pz2``, hand ``.hd2``, face ``.fc2``; gzipped
    ``.p2z``, ``.hdz``, ``.fcz``)."""
    path = Path(path)
    if path.suffix.lower() not in TRACK_EXTENSIONS + POSE_EXTENSIONS:
        raise ReadError(f"unknown track format {path.suffix!r}; expected "
                        f"{', '.join(TRACK_EXTENSIONS + POSE_EXTENSIONS)}", path=path)
    if not path.is_file():
        raise ReadError("no such file", path=path)
    if path.suffix.lower() in POSE_EXTENSIONS:
        from .poser import read_pose

        return read_pose(path)
    return read_json(path) if path.suffix.lower() == ".json" else read_csv(path)


def write_tracks(tracks: EulerTracks, path: str | Path) -> None:
    """Write ``tracks`` as ``.csv`` or ``.json`` (by extension), atomically."""
    path = Path(path)
    if path.suffix.lower() not in TRACK_EXTENSIONS:
        raise UsageError(f"unknown track format {path.suffix!r}; expected {', '.join(TRACK_EXTENSIONS)}")
    text = json_text(tracks) if path.suffix.lower() == ".json" else csv_text(tracks)
    write_files_atomically({path: text.encode("utf-8")})
