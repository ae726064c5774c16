"""OpenSim TRC marker files: 3D points over time (tab-separated; here in meters, +Y up).

Layout (what OpenSim's ``TRCFileAdapter`` reads)::

    PathFileType  4  (X/Y/Z)  NAME
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    <values>
    Frame#  Time  Marker1  <tab>  <tab>  Marker2 ...
            X1  Y1  Z1  X2  Y2  Z2 ...
    <blank line>
    1  0.000000  x  y  z ...

A missing marker in a frame is written as empty fields.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ReadError, UsageError
from ._atomic import write_files_atomically


@dataclass
class MarkerTrajectories:
    """Named 3D points over time."""

    names: tuple[str, ...]
    points: np.ndarray          # (F, M, 3), meters; NaN where a marker is missing
    rate: float                 # frames per second; frame f at f / rate
    units: str = "m"

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.points.shape[0]) / self.rate


def trc_bytes(markers: MarkerTrajectories, name: str = "points.trc") -> bytes:
    """The TRC text of ``markers``."""
    points = np.asarray(markers.points, dtype=np.float64)
    F, M = points.shape[:2]
    if points.shape != (F, len(markers.names), 3):
        raise UsageError(f"points of shape {points.shape} do not match {len(markers.names)} marker names")
    if not markers.rate > 0:
        raise UsageError(f"the frame rate must be positive, got {markers.rate}")
    bad = [n for n in markers.names if not n or any(c in n for c in "\t\r\n")]
    if bad:
        raise UsageError(f"marker names must be non-empty without tabs or line breaks: {bad!r}")
    rate = f"{markers.rate:.6g}"
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"{rate}\t{rate}\t{F}\t{M}\t{markers.units}\t{rate}\t1\t{F}",
             "Frame#\tTime\t" + "\t\t\t".join(markers.names) + "\t\t",
             "\t\t" + "\t".join(f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(M)),
             ""]
    times = np.arange(F) / markers.rate
    for f in range(F):
        values = ["" if not np.isfinite(v) else f"{v:.6f}" for v in points[f].reshape(-1)]
        lines.append(f"{f + 1}\t{times[f]:.6f}\t" + "\t".join(values))
    return ("\n".join(lines) + "\n").encode()


def write_trc(path: str | Path, markers: MarkerTrajectories) -> None:
    """Write ``markers`` as an OpenSim TRC file (atomically)."""
    path = Path(path)
    write_files_atomically({path: trc_bytes(markers, path.name)})


def read_trc(path: str | Path) -> MarkerTrajectories:
    """Read a TRC file (units as the file says them; empty or NaN fields become NaN)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ReadError(f"cannot read as text: {exc}", path=path) from exc
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise ReadError("not a TRC file (the first line must start with PathFileType)", path=path, where="line 1")
    keys = lines[1].split("\t")
    values = lines[2].split("\t")
    header = dict(zip(keys, values))
    try:
        rate = float(header["DataRate"])
        count = int(header["NumMarkers"])
        frames = int(header["NumFrames"])
    except (KeyError, ValueError):
        raise ReadError("line 3 must give DataRate, NumFrames and NumMarkers as numbers", path=path,
                        where="line 3") from None
    names = tuple(n for n in lines[3].split("\t")[2:] if n)
    if len(names) != count:
        raise ReadError(f"{len(names)} marker names, NumMarkers says {count}", path=path, where="line 4")
    rows = [line for line in lines[5:] if line.strip()]
    points = np.full((len(rows), count, 3), np.nan)
    for f, line in enumerate(rows):
        fields = line.split("\t")[2:]
        for i, field in enumerate(fields[:3 * count]):
            if field.strip():
                try:
                    points[f, i // 3, i % 3] = float(field)
                except ValueError:
                    raise ReadError(f"{field!r} is not a number", path=path,
                                    where=f"line {6 + f + 1}, column {i + 3}") from None
    if len(rows) != frames:
        raise ReadError(f"{len(rows)} data rows, NumFrames says {frames}", path=path)
    return MarkerTrajectories(names=names, points=points, rate=rate, units=header.get("Units", "m"))
