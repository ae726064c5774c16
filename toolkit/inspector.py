"""pyvista inspector: look at skins, weights and motion, on screen or off.

pyvista's own glTF reader does not play skins, so the inspector poses the
mesh with the toolkit's LBS and hands pyvista plain ``PolyData``.

Example
-------
>>> from toolkit import io
>>> from toolkit.inspector import Inspector
>>> ins = Inspector(io.read("fixtures/humanoid-wave.glb"))          # doctest: +SKIP
>>> ins.plot(time=1.0, color="weights", joint="rShldr").screenshot("w.png")  # doctest: +SKIP
>>> ins.contact_sheet("sheet.png", times=[0, 1.6, 3.2, 4.8, 6.4, 8.0])      # doctest: +SKIP
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from .errors import MissingDependencyError, UsageError
from .model import Asset
from .ops.compensate import CONTACT_HEIGHT, FEET, support_foot
from .ops.fk import forward_kinematics
from .ops.blendshapes import mesh_blend_weights, morphed_points
from .ops.lbs import pose_points, skinning_matrices
from .ops.resample import sample_animation

if TYPE_CHECKING:  # pragma: no cover
    import pyvista

COLORS = ("weights", "influences", "weight-error", "groups")
#: Camera position (direction from the figure) and view-up per named view; the figure faces +Z.
CAMERAS = {"front": ((0.0, 0.0, 1.0), (0, 1, 0)), "side": ((1.0, 0.0, 0.0), (0, 1, 0)),
           "iso": ((1.0, 0.6, 1.4), (0, 1, 0)), "top": ((0.0, 1.0, 0.0001), (0, 0, -1))}
SKIN_COLOR = (0.85, 0.68, 0.56)


def _pyvista():
    try:
        import pyvista
    except ImportError as exc:  # pragma: no cover - pyvista is a dependency
        raise MissingDependencyError("the inspector needs pyvista (pip install pyvista)") from exc
    if not has_display():
        # VTK tries X first and warns "bad X server connection" before rendering off screen.
        from vtkmodules.vtkCommonCore import vtkLogger

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
    return pyvista


def has_display() -> bool:
    """True when an on-screen window can be opened (an X display)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class Inspector:
    """Pose and render an :class:`~toolkit.model.Asset`.

    Parameters
    ----------
    asset : Asset
    clip : int, default: 0
        Which animation clip times refer to (the rest pose when there is none).

    Example
    -------
    >>> import toolkit
    >>> inspector = toolkit.Inspector(toolkit.read("fixtures/humanoid-wave.glb"))
    >>> inspector.points(time=1.0).shape           # the skinned mesh one second in
    (12418, 3)

    Rendering (``plot``, ``screenshot``, ``contact_sheet``, ``movie``) uses pyvista,
    off screen when there is no display; see ``docs/inspector.md``.
    """

    def __init__(self, asset: Asset, clip: int = 0) -> None:
        if not asset.meshes:
            raise UsageError("nothing to inspect: the asset has no mesh")
        self._extent: np.ndarray | None = None
        self.asset = asset
        self.clip = asset.animations[clip] if asset.animations else None

    # --- data ---------------------------------------------------------------------------

    @property
    def duration(self) -> float:
        """Clip end time in seconds (0 without animation)."""
        return 0.0 if self.clip is None else float(self.clip.times[-1])

    def joint_world(self, time: float | None = None) -> np.ndarray | None:
        """World joint matrices at ``time`` seconds, shape (J, 4, 4); None without a skeleton."""
        skel = self.asset.skeleton
        if skel is None:
            return None
        if self.clip is None or time is None:
            return forward_kinematics(skel)[0]
        return forward_kinematics(skel, sample_animation(self.clip, [time]))[0]

    def points(self, time: float | None = None, mesh: int = 0) -> np.ndarray:
        """Posed points of one mesh at ``time`` seconds (LBS), shape (V, 3), meters."""
        m, skin = self.asset.meshes[mesh], self.asset.skins[mesh]
        clip = None if self.clip is None or time is None else sample_animation(self.clip, [time])
        world = self.joint_world(time)
        if skin is None or world is None:
            return morphed_points(m, mesh_blend_weights(m, clip, 1))[0]
        return pose_points(m, skin, skinning_matrices(self.asset.skeleton, world)[None], clip)[0]

    def polydata(self, time: float | None = None, mesh: int = 0, color: str | None = None,
                 joint: str | None = None) -> "pyvista.PolyData":
        """The skinned mesh at ``time`` as ``pyvista.PolyData``, with the scalars of ``color`` as point data.

        ``color``: ``"weights"`` (of ``joint``), ``"influences"`` (non-zero weights per
        vertex), ``"weight-error"`` (``|sum - 1|``) or ``"groups"`` (face group index, cell data).
        """
        pv = _pyvista()
        m, skin = self.asset.meshes[mesh], self.asset.skins[mesh]
        faces = np.hstack([np.full((m.face_count, 1), 3), m.faces]).astype(np.int64).ravel()
        poly = pv.PolyData(self.points(time, mesh), faces)
        if m.normals is not None and skin is None:
            poly.point_data["Normals"] = m.normals
        if color is None:
            return poly
        if color not in COLORS:
            raise UsageError(f"unknown color {color!r}; choose one of {', '.join(COLORS)}")
        if color == "groups":
            if m.face_groups is None:
                raise UsageError(f"mesh {m.name!r} has no face groups")
            poly.cell_data["groups"] = m.face_groups
            return poly
        if skin is None:
            raise UsageError(f"mesh {m.name!r} is not skinned: --color {color} needs weights")
        dense = skin.dense(self.asset.skeleton.joint_count)
        if color == "weights":
            if joint is None:
                raise UsageError("--color weights needs --joint NAME")
            poly.point_data["weights"] = dense[:, self.asset.skeleton.index(joint)]
        elif color == "influences":
            poly.point_data["influences"] = np.count_nonzero(skin.weights, axis=1)
        else:
            poly.point_data["weight-error"] = np.abs(skin.weights.sum(axis=1) - 1.0)
        return poly

    def skeleton_polydata(self, time: float | None = None) -> tuple["pyvista.PolyData", np.ndarray]:
        """Bones as line segments (joint to parent) and the joint positions, at ``time``."""
        pv = _pyvista()
        world = self.joint_world(time)
        pos = world[:, :3, 3]
        parents = self.asset.skeleton.parents
        # Bones hang from every joint but the roots (placement joints such as BODY at the origin).
        pairs = [(p, j) for j, p in enumerate(parents)
                 if p >= 0 and parents[p] >= 0 and np.linalg.norm(pos[j] - pos[p]) > 1e-6]
        lines = np.hstack([[2, a, b] for a, b in pairs]) if pairs else np.zeros(0, dtype=np.int64)
        return pv.PolyData(pos, lines=lines), pos

    def foot_paths(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ankle positions (T, 2, 3) at ``times`` and a (T, 2) mask of the supporting foot in contact."""
        skel = self.asset.skeleton
        feet = [skel.index(f) for f in FEET]
        clip = sample_animation(self.clip, times)
        ankles = forward_kinematics(skel, clip)[:, feet][..., :3, 3]
        heights = ankles[..., 1] - skel.rest_positions()[feet, 1]
        support = support_foot(heights)
        contact = np.zeros(heights.shape, dtype=bool)
        rows = np.arange(len(times))
        contact[rows, support] = heights[rows, support] < CONTACT_HEIGHT
        return ankles, contact

    # --- pictures -----------------------------------------------------------------------

    def plot(self, time: float | None = None, *, color: str | None = None, joint: str | None = None,
             skeleton: bool = False, labels: bool = False, feet: bool = False, camera: str = "front",
             window_size: tuple[int, int] = (640, 720), off_screen: bool | None = None,
             plotter: "pyvista.Plotter | None" = None) -> "pyvista.Plotter":
        """A ``pyvista.Plotter`` showing the asset at ``time`` seconds (not shown yet).

        Parameters
        ----------
        time : float, optional
            Seconds into the clip; default the start (or the rest pose).
        color : {"weights", "influences", "weight-error", "groups"}, optional
        joint : str, optional
            The joint of ``color="weights"``.
        skeleton, labels : bool
            Bones as tubes and joints as spheres; joint names.
        feet : bool
            Ankle trajectories over the clip (contact frames marked) and the ground plane.
        camera : {"front", "side", "iso", "top"}, default: "front"
        window_size : (int, int), default: (640, 720)
        off_screen : bool, optional
            Default: off screen when there is no display (or ``pyvista.OFF_SCREEN``).
        """
        pv = _pyvista()
        if camera not in CAMERAS:
            raise UsageError(f"unknown camera {camera!r}; choose one of {', '.join(CAMERAS)}")
        if time is None and self.clip is not None:
            time = float(self.clip.times[0])  # the clip's start, as documented (it showed the rest pose)
        if off_screen is None:
            off_screen = bool(pv.OFF_SCREEN) or not has_display()
        p = plotter or pv.Plotter(off_screen=off_screen, window_size=list(window_size))
        p.set_background("white")
        for k in range(len(self.asset.meshes)):
            poly = self.polydata(time, k, color, joint)
            if color is None:
                p.add_mesh(poly, color=SKIN_COLOR, smooth_shading=True, name=f"mesh{k}",
                           opacity=0.35 if skeleton else 1.0)
            elif color == "groups":
                p.add_mesh(poly, scalars="groups", cmap="tab20", show_scalar_bar=False, name=f"mesh{k}")
            else:
                clim = [0.0, 1.0] if color == "weights" else None
                p.add_mesh(poly, scalars=color, cmap="viridis" if color != "weights" else "coolwarm", clim=clim,
                           smooth_shading=True, name=f"mesh{k}",
                           scalar_bar_args={"title": color if color != "weights" else f"weight of {joint}"})
        if skeleton and self.asset.skeleton is not None:
            bones, pos = self.skeleton_polydata(time)
            opacity = 1.0
            if bones.n_lines:
                p.add_mesh(bones.tube(radius=0.006), color="royalblue", opacity=opacity, name="bones")
            p.add_mesh(pv.PolyData(pos).glyph(geom=pv.Sphere(radius=0.011), scale=False, orient=False),
                       color="crimson", name="joints")
            if labels:
                p.add_point_labels(pos, list(self.asset.skeleton.names), font_size=9, point_size=1,
                                   shape_opacity=0.3, name="labels")
        framed = [self._extent_points()]
        if feet and self.clip is not None and self.asset.skeleton is not None:
            times = self.clip.times
            ankles, contact = self.foot_paths(times)
            framed.append(ankles.reshape(-1, 3))
            for side in range(2):
                p.add_mesh(pv.lines_from_points(ankles[:, side]), color=("seagreen", "darkorange")[side],
                           line_width=3, name=f"foot{side}")
                if contact[:, side].any():
                    p.add_mesh(pv.PolyData(ankles[contact[:, side], side]), color="black", point_size=6,
                               render_points_as_spheres=True, name=f"contact{side}")
            flat = ankles.reshape(-1, 3)[:, [0, 2]]
            middle = (flat.min(axis=0) + flat.max(axis=0)) / 2
            extent = float(np.max(flat.max(axis=0) - flat.min(axis=0))) + 1.0
            ground = pv.Plane(center=(middle[0], 0.0, middle[1]), direction=(0, 1, 0), i_size=extent, j_size=extent)
            p.add_mesh(ground, color="lightgray", opacity=0.5, name="ground")
        self._frame(p, camera, np.concatenate(framed))
        return p

    def _extent_points(self) -> np.ndarray:
        """Points spanning the whole clip (rest pose and 12 poses across it): every frame is framed alike."""
        if getattr(self, "_extent", None) is None:
            samples = [self.points(None)]
            if self.clip is not None:
                samples += [self.points(float(t)) for t in np.linspace(self.clip.times[0], self.clip.times[-1], 12)]
            stacked = np.concatenate(samples)
            self._extent = np.stack([stacked.min(axis=0), stacked.max(axis=0)])
        return self._extent

    def _frame(self, p: "pyvista.Plotter", camera: str, points: np.ndarray) -> None:
        """Point the camera at ``points`` (the rest pose, the current pose, foot paths) from the named side."""
        center = (points.min(axis=0) + points.max(axis=0)) / 2
        size = float(np.max(points.max(axis=0) - points.min(axis=0)))
        direction, up = CAMERAS[camera]
        direction = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
        p.camera_position = [tuple(center + direction * size * 2.1), tuple(center), up]
        p.camera.view_angle = 30.0

    def interactive(self, time: float | None = None, *, window_size: tuple[int, int] = (900, 900),
                    off_screen: bool = False, **options) -> "tuple[pyvista.Plotter, Callable, Callable]":
        """A plotter with a time slider and a joint picker (click near a joint to show its weights).

        Returns the plotter and its two callbacks, ``set_time(seconds)`` and
        ``pick(point)``, which scripts and tests can call directly.
        """
        options.pop("color", None)
        joint = options.pop("joint", None) or (self.asset.skeleton.names[0] if self.asset.skeleton else None)
        state = {"time": time or 0.0, "joint": joint}
        color = "weights" if self.asset.skeleton is not None and any(self.asset.skins) else None
        p = self.plot(time, color=color, joint=joint, window_size=window_size, off_screen=off_screen, **options)
        mesh_actor = p.actors["mesh0"]

        def set_time(seconds: float) -> None:
            state["time"] = float(seconds)
            mesh_actor.mapper.dataset.points = self.points(state["time"])
            p.render()

        def pick(point: Sequence[float]) -> str | None:
            world = self.joint_world(state["time"])
            if world is None:
                return None
            nearest = int(np.argmin(np.linalg.norm(world[:, :3, 3] - np.asarray(point)[None], axis=1)))
            state["joint"] = self.asset.skeleton.names[nearest]
            poly = mesh_actor.mapper.dataset
            poly.point_data["weights"] = self.polydata(color="weights", joint=state["joint"]).point_data["weights"]
            p.add_text(f"weights of {state['joint']}", position="upper_left", font_size=10, name="picked")
            p.render()
            return state["joint"]

        if self.clip is not None:
            p.add_slider_widget(set_time, [float(self.clip.times[0]), float(self.clip.times[-1])],
                                value=state["time"], title="time (s)", pointa=(0.1, 0.08), pointb=(0.9, 0.08))
        if color is not None:
            p.enable_point_picking(callback=pick, show_message="click near a joint to see its weights",
                                   use_picker=False, show_point=False)
        return p, set_time, pick

    def screenshot(self, path: str | Path, time: float | None = None, **options) -> Path:
        """Render off screen to a PNG; ``options`` as for :meth:`plot`. Returns the path."""
        path = Path(path)
        p = self.plot(time, off_screen=True, **options)
        try:
            p.screenshot(str(path))
        finally:
            p.close()
        return path

    def image(self, time: float | None = None, **options) -> np.ndarray:
        """The rendered frame as an RGB array (H, W, 3), off screen."""
        p = self.plot(time, off_screen=True, **options)
        try:
            return np.asarray(p.screenshot(return_img=True))[..., :3].copy()
        finally:
            p.close()

    def contact_sheet(self, path: str | Path, times: Sequence[float] | np.ndarray | None = None,
                      views: Sequence[str] = ("front", "side"), *, tile: tuple[int, int] = (320, 360),
                      **options) -> Path:
        """A grid of frames (columns) by views (rows), like the paper's figure 8, as a PNG.

        ``times`` default: 6 frames evenly over the clip.
        """
        import cv2

        if times is None:
            times = np.linspace(0.0, self.duration, 6)
        rows = []
        for view in views:
            frames = []
            for t in times:
                img = self.image(float(t), camera=view, window_size=tile, **options)
                img = np.ascontiguousarray(img)
                cv2.putText(img, f"{view} t={t:.2f}s", (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (40, 40, 40), 1,
                            cv2.LINE_AA)
                frames.append(img)
            rows.append(np.hstack(frames))
        sheet = np.vstack(rows)
        path = Path(path)
        if not cv2.imwrite(str(path), sheet[..., ::-1]):
            raise UsageError(f"could not write {path}")
        return path

    def movie(self, path: str | Path, times: Sequence[float] | np.ndarray | None = None, *, fps: float | None = None,
              camera: str = "front", turntable: bool = False, window_size: tuple[int, int] = (640, 720),
              **options) -> Path:
        """Frames at ``times`` (default: every frame of the clip) as ``.mp4`` (OpenCV) or ``.gif`` (Pillow).

        ``turntable`` orbits the camera once around the figure over the movie.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".mp4", ".gif"):
            raise UsageError(f"movies are .mp4 or .gif, not {suffix!r}")
        if times is None:
            times = self.clip.times if self.clip is not None else np.zeros(1)
        rate = fps or (self.clip.fps if self.clip is not None else 25.0)
        frames = []
        for k, t in enumerate(times):
            p = self.plot(float(t), off_screen=True, camera=camera, window_size=window_size, **options)
            if turntable:
                p.camera.azimuth = 360.0 * k / max(len(times), 1)
            frames.append(np.asarray(p.screenshot(return_img=True))[..., :3].copy())
            p.close()
        if suffix == ".gif":
            from PIL import Image

            images = [Image.fromarray(f) for f in frames]
            images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / rate), loop=0)
        else:
            import cv2

            h, w = frames[0].shape[:2]
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), rate, (w, h))  # type: ignore[attr-defined]  # missing from cv2's stubs
            if not writer.isOpened():
                raise UsageError(f"OpenCV cannot write {path}")
            for f in frames:
                writer.write(f[..., ::-1])
            writer.release()
        return path
