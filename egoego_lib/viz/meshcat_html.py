"""Serverless meshcat: record viewer commands in memory and export one self-contained HTML file.

``meshcat.Visualizer()`` normally spawns a server subprocess (zmq on 6000 and a tornado HTTP server
on 7000 bound to *all* interfaces). Here the visualizer is built as ``Visualizer(window=recorder)``:
meshcat 0.3.2 then never creates a ``ViewerWindow``, so no process is started and no port is
opened; every ``set_object`` / ``set_transform`` / ``set_property`` / ``set_animation`` goes to
:meth:`MeshcatRecorder.send`, which keeps the msgpack bytes the server would have forwarded to the
browser. :meth:`MeshcatRecorder.export_html` writes one file that inlines the viewer bundle
(``main.min.js`` from ``meshcat.servers.zmqserver.VIEWER_ROOT``, three.js included, ~0.85 MB),
creates a ``MeshCat.Viewer`` on a full-window div and replays the commands in order. It loads
nothing from the network and opens from ``file://``.

The replay decodes the base64 buffers synchronously (``atob``) rather than through meshcat's own
``create_command`` (one ``fetch("data:...")`` per command): fetches resolve asynchronously, so
their order — which matters for repeated commands on one path — would not be guaranteed.

meshcat is z-up like this package's world frame (:mod:`egoego_lib.conventions`), so joint
positions go in unchanged. Materials set ``side`` explicitly: bones, joints and the floor are
closed meshes, drawn front side only (meshcat-python would default to double-sided).
"""

from __future__ import annotations

import base64
import json
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import msgpack
import numpy as np
import umsgpack
from jaxtyping import Float, UInt8
from matplotlib.colors import to_rgb

from egoego_lib.conventions import HEAD, NUM_JOINTS, assert_shape
from egoego_lib.geometry.rotations import quat_to_matrix
from egoego_lib.viz._clips import BONES, ClipLike, resolve_clips, resolve_colors

with warnings.catch_warnings():
    # meshcat 0.3.2 imports zmq.eventloop.ioloop (deprecated since pyzmq 17) for the server we never start.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation, AnimationClip, AnimationTrack
    from meshcat.servers.zmqserver import VIEWER_ROOT

FRONT_SIDE, BACK_SIDE, DOUBLE_SIDE = 0, 1, 2
"""three.js material ``side`` values."""

SCENE_ROOT = "egoego"
"""Everything this module draws lives under ``/meshcat/egoego``; meshcat's own grid and axes are
hidden, its lights and camera kept."""

_COMMANDS_ID = "egoego-meshcat-commands"


class _Command(Protocol):
    """A meshcat command (SetObject, SetTransform, SetProperty, SetAnimation, Delete)."""

    def lower(self) -> dict[str, Any]: ...


def viewer_js() -> str:
    """The meshcat viewer bundle (three.js included) that ships with meshcat-python."""
    path = Path(VIEWER_ROOT) / "main.min.js"
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: meshcat's viewer bundle is missing; reinstall meshcat (pip install meshcat)"
        )
    return path.read_text(encoding="utf-8")


def _ext(obj: Any) -> msgpack.ExtType:
    if isinstance(obj, umsgpack.Ext):  # meshcat's typed arrays (geometry.pack_numpy_array)
        return msgpack.ExtType(obj.type, obj.data)
    raise TypeError(f"cannot pack {type(obj).__name__} in a meshcat command")


def pack_command(lowered: Mapping[str, Any], single_precision: bool = True) -> bytes:
    """msgpack bytes of a lowered meshcat command, as ``umsgpack.packb`` writes them (floats as float32 when
    ``single_precision``: what three.js uses anyway, about half the size)."""
    return msgpack.packb(lowered, use_single_float=single_precision, default=_ext)


class MeshcatRecorder:
    """Stands in for meshcat's server window: keeps every command instead of sending it.

    Use :attr:`vis` like any ``meshcat.Visualizer`` (``rec.vis["a/b"].set_object(...)``), then
    :meth:`export_html`. ``rec.vis.static_html()`` (and so ``render_static()`` in a notebook) also
    work, through :meth:`get_scene`.
    """

    def __init__(self, single_precision: bool = True) -> None:
        """``single_precision`` packs floats as float32 (what three.js uses anyway): about half the size."""
        self.buffers: list[bytes] = []
        """msgpack bytes of each command, in the order sent."""
        self.single_precision = single_precision
        self.vis = meshcat.Visualizer(window=self)

    def send(self, command: _Command) -> None:
        """Called by ``meshcat.Visualizer`` for every command. Packed by msgpack's C extension: the same bytes
        as meshcat's pure-Python ``umsgpack`` (a test compares them), 20x faster on a long animation (a
        2-minute video's viewer: 20 s -> 1 s)."""
        self.buffers.append(pack_command(command.lower(), self.single_precision))

    def commands(self) -> list[dict]:
        """The recorded commands decoded again (for inspection and tests)."""
        return [umsgpack.unpackb(b) for b in self.buffers]

    def to_html(self, title: str = "EgoEgo (meshcat)") -> str:
        js = viewer_js()
        if re.search(r"</script", js, re.IGNORECASE):
            raise RuntimeError("meshcat's main.min.js contains '</script' and cannot be inlined as is")
        encoded = json.dumps([base64.b64encode(b).decode("ascii") for b in self.buffers])
        return "".join(
            [
                '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n',
                f"<title>{_escape(title)}</title>\n",
                "<style>body { margin: 0; overflow: hidden; } "
                "#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }</style>\n",
                '</head>\n<body>\n<div id="meshcat-pane"></div>\n',
                "<script>\n",
                js,
                "\n</script>\n",
                f'<script type="application/json" id="{_COMMANDS_ID}">{encoded}</script>\n',
                "<script>\n",
                _REPLAY_JS,
                "</script>\n</body>\n</html>\n",
            ]
        )

    def get_scene(self) -> str:
        """What meshcat's ``Visualizer.static_html()`` asks its window for."""
        return self.to_html()

    def export_html(self, path: str | Path, title: str = "EgoEgo (meshcat)") -> Path:
        """Write the self-contained HTML page and return its path."""
        path = Path(path)
        if path.suffix.lower() not in (".html", ".htm"):
            raise ValueError(f"out_path {path}: expected a .html file")
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f".{path.name}.partial")
        try:
            partial.write_text(self.to_html(title), encoding="utf-8")
            os.replace(partial, path)  # never a half-written page under the final name
        finally:
            partial.unlink(missing_ok=True)
        return path


_REPLAY_JS = f"""(function () {{
  var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  window.viewer = viewer;
  var commands = JSON.parse(document.getElementById("{_COMMANDS_ID}").textContent);
  for (var k = 0; k < commands.length; k++) {{
    var bin = atob(commands[k]);
    var bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }}
}})();
"""


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _hex(color: str) -> int:
    r, g, b = to_rgb(color)
    return (round(r * 255) << 16) | (round(g * 255) << 8) | round(b * 255)


def _path_names(labels: Sequence[str]) -> list[str]:
    """Labels made safe and unique as meshcat path elements."""
    out: list[str] = []
    for label in labels:
        name = re.sub(r"[^A-Za-z0-9_-]+", "_", label).strip("_") or "clip"
        while name in out:
            name += "_"
        out.append(name)
    return out


def bone_poses(
    joints: Float[np.ndarray, "T 22 3"],
) -> tuple[Float[np.ndarray, "T 21 3"], Float[np.ndarray, "T 21 4"], Float[np.ndarray, "T 21"]]:
    """Pose of a unit-height, y-axis cylinder laid along each bone: midpoint, quaternion (xyzw, three.js
    order) rotating +y onto the bone, and bone length (the cylinder's y scale)."""
    parents, children = (list(x) for x in zip(*BONES, strict=True))
    a, b = joints[:, parents], joints[:, children]
    d = b - a
    length = np.linalg.norm(d, axis=-1)
    u = np.where(length[..., None] > 1e-9, d / np.maximum(length, 1e-9)[..., None], [0.0, 1.0, 0.0])
    # Shortest rotation from y = (0, 1, 0) to u: q = (y x u, 1 + y.u), normalised; u = -y is a half turn about x.
    q = np.stack([u[..., 2], np.zeros_like(u[..., 0]), -u[..., 0], 1.0 + u[..., 1]], axis=-1)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(norm > 1e-9, q / np.maximum(norm, 1e-9), [1.0, 0.0, 0.0, 0.0])
    return (a + b) / 2, q, length


def _matrix(
    position: np.ndarray, quat_xyzw: np.ndarray | None = None, scale: np.ndarray | None = None
) -> np.ndarray:
    m = np.eye(4)
    if quat_xyzw is not None:
        m[:3, :3] = quat_to_matrix(np.roll(quat_xyzw, 1))
    if scale is not None:
        m[:3, :3] = m[:3, :3] * scale
    m[:3, 3] = position
    return m


def _hold_last(a: np.ndarray, num_frames: int) -> np.ndarray:
    """``a`` (T, ...) extended to ``num_frames`` by repeating its last frame."""
    if len(a) >= num_frames:
        return a
    return np.concatenate([a, np.repeat(a[-1:], num_frames - len(a), axis=0)])


def _track(name: str, jstype: str, frames: list[int], values: np.ndarray) -> AnimationTrack:
    return AnimationTrack(name, jstype, frames=list(frames), values=values.tolist())


def skeleton_scene(
    clips: Sequence[ClipLike],
    labels: Sequence[str] | None,
    *,
    colors: Sequence[str] | None = None,
    fps: float | None = None,
    camera_path: Float[np.ndarray, "T 3"] | None = None,
    extra_lines: Mapping[str, Float[np.ndarray, "N 3"]] | None = None,
    camera_poses: Float[np.ndarray, "T 4 4"] | None = None,
    frustum_fov_deg: tuple[float, float] = (90.0, 90.0),
    frustum_every: int = 15,
    points: Float[np.ndarray, "P 3"] | None = None,
    points_rgb: UInt8[np.ndarray, "P 3"] | None = None,
    point_size: float = 0.03,
    keyframe_stride: int = 1,
    bone_radius: float = 0.018,
    joint_radius: float = 0.028,
    floor: bool = True,
    loop: bool = True,
) -> MeshcatRecorder:
    """Record an animated skeleton scene; see :func:`skeleton_animation_html` for the arguments."""
    arrays, names, fps = resolve_clips(clips, labels, fps)
    palette = resolve_colors(colors, len(arrays))
    if keyframe_stride < 1:
        raise ValueError(f"keyframe_stride must be >= 1, got {keyframe_stride}")
    rec = MeshcatRecorder()
    vis = rec.vis[SCENE_ROOT]
    animation = Animation(default_framerate=fps)

    def animate(path: str, **tracks: AnimationTrack) -> None:
        animation.clips[vis[path].path] = AnimationClip(tracks=tracks, fps=fps)

    # Every track runs the same length (a shorter clip or camera path holds its last frame, as in
    # animate_clips), so looping never drifts the clips apart.
    num_frames = max(a.shape[0] for a in arrays)
    arrays = [_hold_last(a, num_frames) for a in arrays]
    every_point = [a.reshape(-1, 3) for a in arrays]
    for name, joints, color in zip(_path_names(names), arrays, palette, strict=True):
        frames = sorted({*range(0, joints.shape[0], keyframe_stride), joints.shape[0] - 1})
        keyed = joints[frames]
        bone_material = mg.MeshLambertMaterial(color=_hex(color), side=FRONT_SIDE)
        joint_material = mg.MeshLambertMaterial(color=_hex(color), side=FRONT_SIDE)
        mid, quat, length = bone_poses(keyed)
        scale = np.stack([np.ones_like(length), np.maximum(length, 1e-4), np.ones_like(length)], axis=-1)
        # Rigid clips (fixed bone lengths) need no scale track: a quarter less data.
        rigid = bool(np.ptp(length, axis=0).max() < 1e-3)
        for k, (_, child) in enumerate(BONES):
            path = f"{name}/bones/{child:02d}"
            vis[path].set_object(mg.Cylinder(1.0, bone_radius), bone_material)
            vis[path].set_transform(_matrix(mid[0, k], quat[0, k], scale[0, k]))
            tracks = {
                "position": _track("position", "vector3", frames, mid[:, k]),
                "quaternion": _track("quaternion", "quaternion", frames, quat[:, k]),
            }
            if not rigid:
                tracks["scale"] = _track("scale", "vector3", frames, scale[:, k])
            animate(path, **tracks)
        for j in range(NUM_JOINTS):
            path = f"{name}/joints/{j:02d}"
            radius = 1.6 * joint_radius if j == HEAD else joint_radius
            vis[path].set_object(mg.Sphere(radius), joint_material)
            vis[path].set_transform(_matrix(keyed[0, j]))
            animate(path, position=_track("position", "vector3", frames, keyed[:, j]))

    if camera_poses is not None:
        camera_poses = np.asarray(camera_poses, dtype=np.float64)
        assert_shape("camera_poses", camera_poses, (None, 4, 4))
        if camera_path is None:
            camera_path = camera_poses[:, :3, 3]
        _add_frustums(vis["camera_path/frustums"], camera_poses, frustum_fov_deg, frustum_every)
    if points is not None and len(points):
        points = np.asarray(points, dtype=np.float64)
        assert_shape("points", points, (None, 3))
        rgb = np.full((len(points), 3), 90, np.uint8) if points_rgb is None else np.asarray(points_rgb)
        assert_shape("points_rgb", rgb, (len(points), 3))
        # points are not part of the extent: the floor and the view stay on the motion
        vis["slam_points"].set_object(
            mg.PointCloud(
                points.T.astype(np.float32), (rgb.T / 255.0).astype(np.float32), size=float(point_size)
            )
        )
    if camera_path is not None:
        camera_path = np.asarray(camera_path, dtype=np.float64)
        assert_shape("camera_path", camera_path, (None, 3))
        camera_path = _hold_last(camera_path, num_frames)
        every_point.append(camera_path)
        _add_line(vis["camera_path/line"], camera_path, 0x202020)
        vis["camera_path/marker"].set_object(
            mg.Box([0.06, 0.06, 0.06]), mg.MeshLambertMaterial(color=0x202020, side=FRONT_SIDE)
        )
        vis["camera_path/marker"].set_transform(_matrix(camera_path[0]))
        frames = sorted({*range(0, len(camera_path), keyframe_stride), len(camera_path) - 1})
        animate("camera_path/marker", position=_track("position", "vector3", frames, camera_path[frames]))
    for k, (label, points) in enumerate((extra_lines or {}).items()):
        points = np.asarray(points, dtype=np.float64)
        assert_shape(f"extra_lines[{label!r}]", points, (None, 3))
        every_point.append(points)
        color = resolve_colors(None, len(arrays) + k + 1)[-1]
        _add_line(vis[f"lines/{_path_names([label])[0]}"], points, _hex(color))

    points = np.concatenate(every_point)
    lo, hi = points.min(0), points.max(0)
    if floor:
        _add_floor(vis, lo, hi)
    _frame_camera(rec.vis, lo, hi)
    rec.vis.set_animation(animation, play=True, repetitions=float("inf") if loop else 1)
    return rec


def frustum_segments(
    T_world_cam: Float[np.ndarray, "K 4 4"], fov_deg: tuple[float, float], depth: float
) -> Float[np.ndarray, "K 16 3"]:
    """Line-segment end points of camera pyramids (OpenCV cameras: +z forward, +y down): 4 edges from the
    centre to the image corners at ``depth`` metres, the 4 image edges; (K, 16, 3), pairs in order."""
    tx, ty = np.tan(np.radians(np.asarray(fov_deg, dtype=np.float64)) / 2)
    c = depth * np.array([[-tx, -ty, 1.0], [tx, -ty, 1.0], [tx, ty, 1.0], [-tx, ty, 1.0]])
    local = np.array(
        [[0.0, 0.0, 0.0], c[0], [0.0, 0.0, 0.0], c[1], [0.0, 0.0, 0.0], c[2], [0.0, 0.0, 0.0], c[3]]
    )
    local = np.concatenate([local, c[[0, 1, 1, 2, 2, 3, 3, 0]]])
    return np.einsum("kij,nj->kni", T_world_cam[:, :3, :3], local) + T_world_cam[:, None, :3, 3]


def _add_frustums(
    vis: meshcat.Visualizer, T_world_cam: np.ndarray, fov_deg: tuple[float, float], every: int
) -> None:
    """Camera pyramids every ``every`` frames (and at the last frame); the image's top edge in red."""
    if every < 1:
        raise ValueError(f"frustum_every must be >= 1, got {every}")
    keep = sorted({*range(0, len(T_world_cam), every), len(T_world_cam) - 1})
    seg = frustum_segments(T_world_cam[keep], fov_deg, depth=0.15)
    colors = np.tile([0.15, 0.15, 0.15], (seg.shape[0], seg.shape[1], 1))
    colors[:, 8:10] = [0.85, 0.1, 0.1]  # top edge (image row 0): which way is up
    vis.set_object(
        mg.LineSegments(
            mg.PointsGeometry(
                seg.reshape(-1, 3).T.astype(np.float32), colors.reshape(-1, 3).T.astype(np.float32)
            ),
            mg.LineBasicMaterial(vertexColors=True, side=DOUBLE_SIDE),  # pyright: ignore[reportArgumentType]
        )
    )


def _add_line(vis: meshcat.Visualizer, points: np.ndarray, color: int) -> None:
    geometry = mg.PointsGeometry(points.T.astype(np.float32))
    vis.set_object(mg.Line(geometry, mg.LineBasicMaterial(color=color, linewidth=2.0, side=DOUBLE_SIDE)))


def _frame_camera(vis: meshcat.Visualizer, lo: np.ndarray, hi: np.ndarray) -> None:
    """Put the middle of the motion at the orbit point and look at it from the side (+x), a little above.

    meshcat's orbit controls turn about the *world* origin (three.js ``lookAt`` takes world
    coordinates, so translating ``/Cameras/default`` as the meshcat Readme suggests moves the
    camera but not where it looks; seen in headless Chromium). So the scene root is shifted to put
    the middle of the motion, at mid-body height, over the origin (meshcat's own grid is hidden
    and a floor grid drawn under the motion instead), and the camera's ``position`` is set in the
    y-up ``rotated`` frame, where world (a, b, c) reads (a, c, -b).
    """
    centre = (lo + hi) / 2
    centre[2] = float(np.clip(centre[2], 0.5, 1.2))
    vis[SCENE_ROOT].set_transform(_matrix(-centre))
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)  # it would float at mid-body height
    distance = float(np.clip(0.7 * np.linalg.norm(hi[:2] - lo[:2]), 3.5, 12.0))
    direction = np.array([0.8, -0.45, 0.35])
    offset = distance * direction / np.linalg.norm(direction)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )


def _add_floor(vis: meshcat.Visualizer, lo: np.ndarray, hi: np.ndarray, spacing: float = 0.5) -> None:
    """A light box under the motion with a grid line every ``spacing`` m.

    The box top is 3 mm below z = 0, the grid 2 mm above it, and the box is drawn with a polygon
    offset, so that a distant camera's depth buffer never lets the box hide the grid.
    """
    lo = np.floor((lo[:2] - 0.5) / spacing) * spacing
    hi = np.ceil((hi[:2] + 0.5) / spacing) * spacing
    size, centre = hi - lo, (lo + hi) / 2
    vis["floor/box"].set_object(
        mg.Box([size[0], size[1], 0.01]),
        mg.MeshLambertMaterial(
            color=0xD8D8D8,
            side=FRONT_SIDE,
            # Push the box back in the depth buffer so the grid lines on it always win.
            polygonOffset=True,
            polygonOffsetFactor=2.0,
            polygonOffsetUnits=4.0,
        ),
    )
    vis["floor/box"].set_transform(_matrix(np.array([centre[0], centre[1], -0.008])))
    xs = np.arange(lo[0], hi[0] + spacing / 2, spacing)
    ys = np.arange(lo[1], hi[1] + spacing / 2, spacing)
    ends = [((x, lo[1]), (x, hi[1])) for x in xs] + [((lo[0], y), (hi[0], y)) for y in ys]
    points = np.array([[*p, 0.002] for pair in ends for p in pair], dtype=np.float32)
    vis["floor/grid"].set_object(
        mg.LineSegments(mg.PointsGeometry(points.T), mg.LineBasicMaterial(color=0x505050, side=DOUBLE_SIDE))
    )


def skeleton_animation_html(
    clips: Sequence[ClipLike],
    labels: Sequence[str] | None,
    out_path: str | Path,
    *,
    colors: Sequence[str] | None = None,
    fps: float | None = None,
    camera_path: Float[np.ndarray, "T 3"] | None = None,
    extra_lines: Mapping[str, Float[np.ndarray, "N 3"]] | None = None,
    camera_poses: Float[np.ndarray, "T 4 4"] | None = None,
    frustum_fov_deg: tuple[float, float] = (90.0, 90.0),
    frustum_every: int = 15,
    points: Float[np.ndarray, "P 3"] | None = None,
    points_rgb: UInt8[np.ndarray, "P 3"] | None = None,
    point_size: float = 0.03,
    title: str = "EgoEgo skeletons",
    keyframe_stride: int = 1,
    loop: bool = True,
) -> Path:
    """Write an interactive, animated 3D view of the clips as one offline HTML file; return its path.

    Bones are cylinders and joints spheres (the head larger), one colour per clip, animated with
    a meshcat (three.js) animation that loops (``loop``) and can be paused or scrubbed under
    "Animations" in the viewer's controls. A floor with a 0.5 m grid lies under the motion.

    Args:
        clips: :class:`~egoego_lib.motion.clip.MotionClip` s or (T, 22, 3) world joint arrays.
        labels: one name per clip (None: the clip names); they name the scene-tree folders.
        colors: one matplotlib colour per clip (None: the blue/red/... palette).
        fps: frame rate of the clips (None: the clips' own, 30 for bare arrays).
        camera_path: (T, 3) head-camera positions, drawn as a dark line with a box moving along it.
        extra_lines: more static polylines, ``{name: (N, 3) points}``.
        camera_poses: (T, 4, 4) ``T_world_cam`` of the head camera (OpenCV axes): camera pyramids every
            ``frustum_every`` frames (the image's top edge red); also the ``camera_path`` if that is None.
        frustum_fov_deg: the pyramids' (horizontal, vertical) field of view, degrees.
        frustum_every: frames between drawn pyramids.
        points: (P, 3) world points (e.g. SLAM's sparse map), drawn as a point cloud ``slam_points``; they
            do not move the floor or the initial view.
        points_rgb: (P, 3) uint8 colours of the points (None: grey).
        point_size: point size, metres.
        title: the page title.
        keyframe_stride: keep every n-th frame as an animation key (three.js interpolates in
            between): the file's command data shrinks about n-fold.
        loop: repeat the animation forever, else play once.
    """
    recorder = skeleton_scene(
        clips,
        labels,
        colors=colors,
        fps=fps,
        camera_path=camera_path,
        extra_lines=extra_lines,
        camera_poses=camera_poses,
        frustum_fov_deg=frustum_fov_deg,
        frustum_every=frustum_every,
        points=points,
        points_rgb=points_rgb,
        point_size=point_size,
        keyframe_stride=keyframe_stride,
        loop=loop,
    )
    return recorder.export_html(out_path, title=title)
