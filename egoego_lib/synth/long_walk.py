"""A continuous egocentric test video of any length, with ground truth: a long walk through a large room.

ARES-style synthesis cuts most real walks at 4-7 s (the rooms are small and the captures short), so it
cannot make the minutes-long videos that ``egoego infer`` must handle. This module makes one:

1. **Motion.** :func:`~egoego_lib.synth.walks.procedural_walk` along a figure eight
   (:func:`~egoego_lib.synth.walks.figure_eight_heading`): two touching circles of ``radius`` metres, one
   lap each way, repeated, so the walk turns both ways, revisits places (loop closures for SLAM) and stays
   inside a fixed 2r x 4r box however long it lasts. The head looks along the path with a slow scan and a
   nod. It is a procedural stand-in, not mocap (the clip's ``source`` says so).
2. **Scene.** A large rectangular procedural room (``room_size`` metres) with furniture along the walls
   only, so the middle is free. The eight is centred in the room and turned by the first of 0, 90, 180,
   270 degrees that keeps every frame on the walkable floor and out of the furniture (the placement filter
   of :class:`~egoego_lib.scene.placement.Placer`); if none fits, the next scene seed is tried.
3. **Frames.** Rendered from the head at ``size`` x ``size`` and streamed into the encoder batch by batch, so
   memory does not grow with the length (no depth is kept).

The output is a sequence folder like the generator's (``video.mp4``, ``motion.npz``, ``camera.json``,
``camera_trajectory.npz``, ``scene.json``, ``meta.json``), readable by
:func:`~egoego_lib.synth.sequence.load_sequence` and by ``egoego infer`` (intrinsics from camera.json). It
is written into ``OUT.partial`` and renamed at the end: an interrupted run leaves no half-written folder
under ``OUT``.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from egoego_lib.atomic import write_json_atomic
from egoego_lib.conventions import FPS, PELVIS
from egoego_lib.errors import UserError
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.motion.clip import MotionClip
from egoego_lib.progress import tqdm
from egoego_lib.render.camera import T_HEAD_CAM, HeadCamera, camera_poses
from egoego_lib.scene.base import Scene
from egoego_lib.scene.placement import Placement, PlacementConfig, Placer
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene
from egoego_lib.synth.sequence import trajectory_arrays
from egoego_lib.synth.walks import figure_eight_heading, procedural_walk


class LongWalkError(UserError, ValueError):
    """The long walk could not be made as asked (bad option, or no room keeps the whole walk)."""


@dataclass(frozen=True)
class LongWalkConfig:
    """A long egocentric walk (module docstring)."""

    seconds: float = 120.0
    """Length of the video, seconds."""
    speed: float = 1.1
    """Walking speed, m/s."""
    radius: float = 2.0
    """Radius of each loop of the figure eight, metres (the path spans 2r x 4r; a lap takes 11.4 s at 1.1 m/s)."""
    room_size: tuple[float, float] = (9.2, 10.0)
    """Side lengths of the square-ish room are drawn from this range, metres. In a 13 m room with r = 2.75 m,
    where the walls are 5-7 m away for most of the walk, pycolmap's global mapper lost the rotation (30-90
    degrees off) within 10 s; in this size it tracks."""
    size: int = 224
    """Image side, pixels."""
    fov_deg: float = 90.0
    """Vertical field of view, degrees."""
    scene_seed: int = 0
    """First procedural scene seed tried."""
    seed: int = 0
    """Phases of the gait, head scan and arm swing."""
    crf: int = 18
    """H.264 quality (18: visually lossless on these textures)."""
    scene_tries: int = 8
    """Scene seeds tried before giving up."""

    def __post_init__(self) -> None:
        if not self.seconds * FPS >= 2:
            raise LongWalkError(f"seconds must give at least 2 frames at {FPS} fps, got {self.seconds}")
        if self.speed <= 0 or self.radius <= 0:
            raise LongWalkError(f"speed and radius must be positive, got {self.speed}, {self.radius}")
        lo, hi = self.room_size
        if not 0 < lo <= hi:
            raise LongWalkError(f"room_size must be (low, high) with 0 < low <= high, got {self.room_size}")
        if 4 * self.radius + 1.2 > lo:
            raise LongWalkError(
                f"a figure eight of radius {self.radius} m spans {4 * self.radius:.1f} m: it does not fit a "
                f"room of {lo} m (walls, margins); lower --radius or raise --room-size"
            )
        if self.size < 16 or self.size % 2:
            raise LongWalkError(f"size must be an even number >= 16, got {self.size}")

    @property
    def num_frames(self) -> int:
        return round(self.seconds * FPS)


def long_walk_clip(config: LongWalkConfig) -> MotionClip:
    """The walk itself (centred path, before placement in a room)."""
    n = config.num_frames
    heading = figure_eight_heading(n, config.speed, config.radius)
    return procedural_walk(
        n, speed=config.speed, seed=config.seed, name=f"long_walk_{config.seconds:g}s", heading_rad=heading
    )


def room_config(config: LongWalkConfig) -> ProceduralSceneConfig:
    """A large rectangular room, furniture along the walls only (the middle stays free for the walk)."""
    return ProceduralSceneConfig(
        shapes=("rectangle",),
        size_range=config.room_size,
        furniture_kinds=("shelf", "sofa", "cabinet"),
        furniture_per_10m2=(0.5, 0.9),
        atlas_size=4096,  # ~120 texels per metre over a 13 m room (the default 2048 gives ~60: blurry)
        plain_walls=0.0,  # textured everywhere: the scaling benchmark measures time, not SLAM's failures
    )


@dataclass(frozen=True)
class LongWalkPlacement:
    scene: Scene
    scene_seed: int
    placement: Placement


def place_long_walk(clip: MotionClip, config: LongWalkConfig) -> LongWalkPlacement:
    """Centre the walk in a room and turn it until every frame is on the floor and clear of furniture."""
    pcfg = PlacementConfig(
        window=clip.num_frames, min_frames=clip.num_frames, drop_frames=0, tries=1, chunk=240
    )
    tried = []
    for k in range(config.scene_tries):
        seed = config.scene_seed + k
        scene = make_procedural_scene(seed, room_config(config), scene_id=f"long_walk_room_{seed:03d}")
        placer = Placer(scene, pcfg)
        lift = placer.lift(clip.slice(0, min(clip.num_frames, 600)))  # one gait's lowest points suffice
        cells = scene.floor.cell_centers()
        room_centre = 0.5 * (cells.min(0) + cells.max(0))
        for attempt, yaw_deg in enumerate((0.0, 90.0, 180.0, 270.0), start=1):
            yaw = float(np.radians(yaw_deg))
            xy = clip.joints[:, PELVIS, :2] @ yaw_rotation(np.asarray(yaw))[:2, :2].T
            path_centre = 0.5 * (xy.min(0) + xy.max(0))
            translation = np.array([*(room_centre - path_centre), lift])
            trace, cut = placer.evaluate(clip, yaw, translation)
            if cut.keep == clip.num_frames and cut.reason == "end":
                placement = Placement(True, yaw, translation, trace, placer.threshold, cut, attempt)
                return LongWalkPlacement(scene, seed, placement)
            tried.append(f"seed {seed} yaw {yaw_deg:g}: {cut.reason} at frame {cut.cut_frame}")
    raise LongWalkError(
        f"no room kept the whole {clip.num_frames}-frame walk ({'; '.join(tried[:8])}); try another "
        "--scene-seed, a smaller --radius or a larger --room-size"
    )


def make_long_walk(out: str | Path, config: LongWalkConfig | None = None, progress: bool = True) -> Path:
    """Write a long-walk sequence folder at ``out`` (module docstring); returns ``out``.

    An existing finished folder (``meta.json`` with the same config) is kept as it is.
    """
    from egoego_lib.render.gl import Renderer
    from egoego_lib.render.io import VideoWriter

    cfg = config or LongWalkConfig()
    out = Path(out)
    meta_path = out / "meta.json"
    if meta_path.is_file():
        if json.loads(meta_path.read_text()).get("long_walk") == _config_json(cfg):
            return out
        raise LongWalkError(f"{out}: holds a different long walk; remove it or choose another folder")
    if out.exists() and any(out.iterdir()):
        raise LongWalkError(f"{out}: exists and is not a long-walk folder; choose an empty or new folder")
    t0 = time.perf_counter()
    clip = long_walk_clip(cfg)
    placed_at = place_long_walk(clip, cfg)
    placed = replace(
        placed_at.placement.apply(clip),
        source=f"procedural_walk (figure eight, r={cfg.radius} m, {cfg.speed} m/s, seed {cfg.seed}); not mocap",
    )
    camera = HeadCamera(cfg.size, cfg.size, cfg.fov_deg)
    T_world_cam = camera_poses(placed.joints, placed.rotations)
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    try:
        with (
            Renderer(camera) as renderer,
            VideoWriter(partial / "video.mp4", cfg.size, cfg.size, fps=FPS, crf=cfg.crf) as video,
            tqdm(total=len(T_world_cam), desc="long walk: render", unit="frame", disable=not progress) as bar,
        ):
            renderer.set_scene(placed_at.scene.mesh)
            for rgb, _depth in renderer.iter_render(T_world_cam):
                video.write(rgb)
                bar.update(len(rgb))
        placed.save(partial / "motion.npz")
        np.savez(partial / "camera_trajectory.npz", **trajectory_arrays(T_world_cam, FPS))
        write_json_atomic(
            partial / "camera.json",
            camera.to_json(T_HEAD_CAM) | {"frames": placed.num_frames, "trajectory": "camera_trajectory.npz"},
        )
        write_json_atomic(partial / "scene.json", _scene_json(placed_at, cfg))
        row = {
            "id": out.name,
            "split": "test",
            "scene": placed_at.scene.scene_id,
            "scene_kind": "procedural",
            "frames": placed.num_frames,
            "fps": FPS,
            "size": [cfg.size, cfg.size],
            "source_clip": clip.name,
            "cut_reason": "end",
            "files": {
                "video": "video.mp4",
                "motion": "motion.npz",
                "camera": "camera.json",
                "trajectory": "camera_trajectory.npz",
                "scene": "scene.json",
            },
        }
        write_json_atomic(
            partial / "meta.json",
            {
                "id": out.name,
                "manifest": row,
                "long_walk": _config_json(cfg),
                "seconds_to_make": round(time.perf_counter() - t0, 2),
            },
        )
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    if out.exists():
        out.rmdir()  # empty (checked above)
    partial.rename(out)
    return out


def _config_json(cfg: LongWalkConfig) -> dict[str, Any]:
    d = asdict(cfg)
    d["room_size"] = list(cfg.room_size)
    return d


def _scene_json(p: LongWalkPlacement, cfg: LongWalkConfig) -> dict[str, Any]:
    return {
        "scene_id": p.scene.scene_id,
        "split": "test",
        "scene": p.scene.summary(),
        "scene_seed": p.scene_seed,
        "source": {
            "clip_name": f"long_walk_{cfg.seconds:g}s",
            "clip_source": "procedural_walk along a figure eight (egoego_lib.synth.long_walk)",
            "licence": "CC0-1.0",
        },
        "placement": {
            "yaw_deg": float(np.degrees(p.placement.yaw)),
            "translation": p.placement.translation.tolist(),
            "transform": "p_scene = R_z(yaw) @ p_clip + translation",
            "rule": "figure eight centred in the room; first yaw of 0/90/180/270 that keeps every frame",
        },
    }


def long_walk_command(
    out: Path,
    seconds: float = 120.0,
    size: int = 224,
    fov_deg: float = 90.0,
    radius: float = 2.0,
    speed: float = 1.1,
    scene_seed: int = 0,
    seed: int = 0,
    progress: bool = True,
) -> int:
    """A continuous egocentric test video of any length with ground truth: a figure-eight walk through a
    large procedural room, rendered from the head (a sequence folder, as `egoego synth` writes them).

    Example: `egoego long-walk outputs/long_walk_2min --seconds 120`, then
    `egoego infer outputs/long_walk_2min --out outputs/infer/long_walk_2min`.

    The walk is procedural (not mocap): two touching circles of RADIUS metres, one lap each way, repeated,
    with a head that scans and nods. Frames are streamed to the encoder, so memory does not grow with the
    length. Written into OUT.partial and renamed at the end; rerunning on a finished folder keeps it.

    Args:
        out: Sequence folder to write (video.mp4, motion.npz, camera.json, camera_trajectory.npz, scene.json,
            meta.json).
        seconds: Length of the video.
        size: Image side in pixels (square, even).
        fov_deg: Vertical field of view in degrees.
        radius: Radius of each loop of the figure eight, metres.
        speed: Walking speed, m/s.
        scene_seed: First procedural room seed tried.
        seed: Gait, head-scan and arm-swing phases.
        progress: Show a progress bar.
    """
    cfg = LongWalkConfig(
        seconds=seconds,
        speed=speed,
        radius=radius,
        size=size,
        fov_deg=fov_deg,
        scene_seed=scene_seed,
        seed=seed,
    )
    t0 = time.perf_counter()
    folder = make_long_walk(out, cfg, progress=progress)
    meta = json.loads((folder / "meta.json").read_text())
    print(
        f"{folder}: {cfg.num_frames} frames ({seconds:g} s) at {size}x{size}, scene {meta['manifest']['scene']}, "
        f"{time.perf_counter() - t0:.1f} s"
    )
    return 0
