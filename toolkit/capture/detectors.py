"""The detectors ``toolkit detect`` and ``toolkit track --detector`` can use, and the one model file to install.

Both are MediaPipe's BlazePose, the same graph (:mod:`toolkit.capture.detect`) with another landmark model:

- ``blazepose-full`` (the default): ``pose_landmark_full.tflite``, shipped in the ``mediapipe==0.10.14`` wheel;
- ``blazepose-heavy``: ``pose_landmark_heavy.tflite``, about a third of full's speed and more accurate (on the
  Pose2Sim demo's four real views the keypoints of the views agree to 5.9 px instead of 6.5 px, see
  docs/capture.md). No mediapipe wheel ships it (MediaPipe's own ``Pose(model_complexity=2)`` downloads it at
  run time, which machines without internet access cannot), but the npm package ``@mediapipe/pose``
  (Apache-2.0, Google's) does, byte for byte the model MediaPipe downloads. :func:`install_model` copies it
  from that package (``npm pack``, or a tarball already fetched) into the place MediaPipe's graph reads it
  from, ``mediapipe/modules/pose_landmark/`` of the installed mediapipe, after checking its SHA-256:
  ``python -m toolkit.capture.detectors install blazepose-heavy`` (``make install-video`` does it).
"""
from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import MissingDependencyError, ReadError, UsageError


@dataclass(frozen=True)
class Detector:
    """One detector choice: its BlazePose landmark model."""

    name: str
    model_complexity: int     # MediaPipe's choice of landmark model: 1 full, 2 heavy
    model: str                # the .tflite file under mediapipe/modules/pose_landmark/
    label: str                # what reports say
    package: str | None       # the npm package@version that ships the model, when no mediapipe wheel does
    member: str | None        # the model's path inside that package's tarball
    sha256: str               # of the model file


#: Detector name -> what it is. The first is the default.
DETECTORS: dict[str, Detector] = {
    "blazepose-full": Detector("blazepose-full", 1, "pose_landmark_full.tflite",
                               "BlazePose (mediapipe 0.10.14, full)", None, None,
                               "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f"),
    "blazepose-heavy": Detector("blazepose-heavy", 2, "pose_landmark_heavy.tflite",
                                "BlazePose (mediapipe 0.10.14, heavy)", "@mediapipe/pose@0.5.1675469404",
                                "package/pose_landmark_heavy.tflite",
                                "59e42d71bcd44cbdbabc419f0ff76686595fd265419566bd4009ef703ea8e1fe"),
}
DEFAULT_DETECTOR = "blazepose-full"
#: The largest model file read out of a package's tarball (heavy's is 27.7 MB), so that a hostile tarball cannot
#: make the installer hold gigabytes before the SHA-256 check refuses them.
MAX_MODEL_BYTES = 256 * 2**20
#: ``toolkit track --detector auto`` (its default): the most accurate detector installed for a run that fits the
#: cameras to the subject's keypoints (``--refine-calibration``, a once-per-rig step where the views' agreement is
#: the point), the default one otherwise (where the speed of every run counts).
AUTO = "auto"
ACCURATE_DETECTOR = "blazepose-heavy"


def model_installed(name: str) -> bool:
    """Whether detector ``name``'s model file is where MediaPipe's graph reads it (False without mediapipe)."""
    choice = detector(name)
    folder = model_folder()
    return folder is not None and (choice.package is None or (folder / choice.model).is_file())


def resolve_detector(name: str, *, refine_calibration: bool) -> tuple[str, str | None]:
    """The detector to run for ``--detector name`` (``auto`` resolved, see :data:`AUTO`) and a note, or None.

    The note says when ``auto`` would have taken :data:`ACCURATE_DETECTOR` but its model is not installed.
    """
    if name != AUTO:
        return detector(name).name, None
    if not refine_calibration:
        return DEFAULT_DETECTOR, None
    if model_installed(ACCURATE_DETECTOR):
        return ACCURATE_DETECTOR, None
    return DEFAULT_DETECTOR, (f"--refine-calibration ran {DEFAULT_DETECTOR}: {ACCURATE_DETECTOR}, whose views agree "
                              f"better, is not installed ({install_hint(ACCURATE_DETECTOR)})")


def detector(name: str) -> Detector:
    """The detector called ``name``, or a UsageError listing the names."""
    try:
        return DETECTORS[name]
    except KeyError:
        raise UsageError(f"unknown detector {name!r}; expected one of {', '.join(DETECTORS)}") from None


def install_hint(name: str) -> str:
    """How to install the model of detector ``name``, in one line."""
    return (f"the {name} detector needs its model: python -m toolkit.capture.detectors install {name}  "
            f"(copies it from the npm package {DETECTORS[name].package}; needs npm, or --from a tarball of it)")


def model_folder() -> Path | None:
    """``mediapipe/modules/pose_landmark`` of the installed mediapipe (where its graph reads the landmark models),
    or None when mediapipe is not installed. Does not import mediapipe."""
    module = sys.modules.get("mediapipe")
    spec = getattr(module, "__spec__", None) if module is not None else importlib.util.find_spec("mediapipe")
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0]) / "modules" / "pose_landmark"


def require_model(name: str) -> Detector:
    """Detector ``name`` whose model file is in place, else a MissingDependencyError saying how to install it.

    Only a missing file is looked for (a wrong one is refused when installed, see :func:`install_model`); a
    missing mediapipe is left to :func:`toolkit.capture.detect.require_mediapipe` to say.
    """
    choice = detector(name)
    if model_folder() is not None and not model_installed(name):
        raise MissingDependencyError(install_hint(name))
    return choice


def model_bytes(tarball: str | Path, name: str = "blazepose-heavy") -> bytes:
    """The model file of detector ``name`` read from a tarball of its npm package, checked against its SHA-256.

    Raises
    ------
    ReadError
        The tarball cannot be read, lacks the model, or holds another file under its name.
    """
    import hashlib
    import tarfile

    choice = detector(name)
    if choice.member is None:
        raise UsageError(f"the {name} detector's model ships in the mediapipe wheel; there is nothing to install")
    tarball = Path(tarball)
    try:
        with tarfile.open(tarball, "r:*") as archive:
            try:
                member = archive.getmember(choice.member)
            except KeyError:
                raise ReadError(f"the package has no {choice.member}; expected {choice.package}",
                                path=tarball) from None
            handle = archive.extractfile(member) if member.isfile() else None
            if handle is None:
                raise ReadError(f"{choice.member} is not a regular file", path=tarball)
            if member.size > MAX_MODEL_BYTES:   # read whole before its digest is known: bounded first
                raise ReadError(f"{choice.member} is {member.size} bytes, more than the {MAX_MODEL_BYTES} a "
                                f"model may have", path=tarball)
            data = handle.read()
    except (OSError, tarfile.TarError) as exc:
        raise ReadError(f"cannot read the package tarball ({exc})", path=tarball) from None
    digest = hashlib.sha256(data).hexdigest()
    if digest != choice.sha256:
        raise ReadError(f"{choice.member} has SHA-256 {digest}, not {choice.sha256} (the model of "
                        f"{choice.package})", path=tarball)
    return data


def npm_pack(package: str, folder: Path, npm: str = "npm") -> Path:
    """``npm pack PACKAGE`` into ``folder``: the path of the tarball (downloaded from the npm registry)."""
    import shutil
    import subprocess

    exe = shutil.which(npm)
    if exe is None:
        raise MissingDependencyError(f"npm is needed to fetch {package} (or give the tarball with --from)")
    done = subprocess.run([exe, "pack", package, "--pack-destination", str(folder), "--silent",
                           "--no-audit", "--no-fund"], capture_output=True, text=True, timeout=600)
    names = [line.strip() for line in done.stdout.splitlines() if line.strip().endswith(".tgz")]
    if done.returncode != 0 or not names or not (folder / names[-1]).is_file():
        last = (done.stderr.strip().splitlines() or ["no tarball written"])[-1]
        raise ReadError(f"npm pack {package} failed: {last}")
    return folder / names[-1]


def install_model(name: str = "blazepose-heavy", tarball: str | Path | None = None, *,
                  folder: str | Path | None = None, npm: str = "npm") -> Path:
    """Put detector ``name``'s model where MediaPipe's graph reads it; the path written.

    ``tarball``: the npm package's ``.tgz`` (``npm pack @mediapipe/pose@0.5.1675469404``); None fetches it
    with ``npm pack`` into a temporary folder. ``folder``: where to write, by default
    :func:`model_folder`. The file is checked against its SHA-256 before anything is written, and written
    atomically (a temporary name, then renamed).
    """
    import tempfile

    from ..io import write_files_atomically

    choice = detector(name)
    target_folder = Path(folder) if folder is not None else model_folder()
    if target_folder is None:
        raise MissingDependencyError('install mediapipe first: pip install "toolkit[video]" && '
                                     'pip install --no-deps mediapipe==0.10.14')
    if tarball is None:
        if choice.package is None:
            raise UsageError(f"the {name} detector's model ships in the mediapipe wheel; there is nothing to install")
        with tempfile.TemporaryDirectory(prefix="toolkit-npm-") as tmp:
            data = model_bytes(npm_pack(choice.package, Path(tmp), npm), name)
    else:
        data = model_bytes(tarball, name)
    target = target_folder / choice.model
    write_files_atomically({target: data})
    return target


def main(argv: list[str] | None = None) -> int:
    """``python -m toolkit.capture.detectors install NAME [--from TARBALL]``."""
    import argparse

    from ..errors import ToolkitError

    parser = argparse.ArgumentParser(prog="python -m toolkit.capture.detectors",
                                     description="install a detector's model file (from its npm package)")
    sub = parser.add_subparsers(dest="command", required=True)
    install = sub.add_parser("install", help="copy the model into the installed mediapipe")
    install.add_argument("name", choices=[n for n, d in DETECTORS.items() if d.package is not None])
    install.add_argument("--from", dest="tarball", type=Path, metavar="TGZ",
                         help="the npm package's tarball (default: npm pack it)")
    args = parser.parse_args(argv)
    try:
        path = install_model(args.name, args.tarball)
    except ToolkitError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    print(f"{args.name}: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
