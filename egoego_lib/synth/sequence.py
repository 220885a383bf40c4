"""One ARES sequence: place a motion window in a scene, render it from the head, write the folder.

Files of a sequence folder (DESIGN.md's contract):

* ``video.mp4``: the ego video (libx264 yuv420p, 30 fps);
* ``depth.npz``: ``depth_mm`` (T, H, W) uint16 millimetres along the optical axis (0 = nothing);
* ``flow.npz`` (optional): ``flow`` (T-1, H, W, 2) float16 forward flow in pixels (NaN = undefined);
* ``motion.npz``: ground truth in the native :class:`MotionClip` format, in the scene's world frame;
* ``camera.json``: intrinsics, ``T_head_cam``, image size, fps, the OpenCV axis convention, and ``lens``
  (``MODEL:c1,...``) when the video was recorded through a distorted lens (``SynthConfig.lens``; depth too);
* ``camera_trajectory.npz``: ``T_world_cam`` (T, 4, 4) plus DESIGN.md's trajectory fields;
* ``scene.json``: scene facts, seeds, the source clip and frame range, placement and cut;
* ``meta.json``: the manifest row, config digest, renderer and versions (written last).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from egoego_lib.geometry.rotations import matrix_to_quat
from egoego_lib.motion.clip import MotionClip
from egoego_lib.render.camera import T_HEAD_CAM, HeadCamera, camera_poses
from egoego_lib.render.effects import CameraEffects, EffectsRecord, render_with_effects
from egoego_lib.render.flow import flow_sequence
from egoego_lib.render.gl import Renderer
from egoego_lib.render.io import VideoWriter, load_depth, read_video, save_depth
from egoego_lib.scene.base import Scene
from egoego_lib.scene.mesh_scene import load_scene_file
from egoego_lib.scene.placement import Placement, Placer
from egoego_lib.scene.procedural import make_procedural_scene
from egoego_lib.slam.intrinsics import Intrinsics
from egoego_lib.slam.lens import Lens, distort_depth, distort_frames, distortion_maps, undistort_frames
from egoego_lib.synth.config import SynthConfig
from egoego_lib.synth.dataset import SceneSpec, WorkUnit, write_json_atomic


def build_scene(spec: SceneSpec, config: SynthConfig) -> Scene:
    """The scene a spec names (procedural from its seed, or loaded from its file)."""
    if spec.kind == "procedural":
        return make_procedural_scene(spec.seed, config.procedural, scene_id=spec.scene_id)
    assert spec.path is not None
    return load_scene_file(
        spec.path,
        floor_height=config.floor_height,
        floor_label=config.floor_label,
        up_axis=config.up_axis,
        scene_id=spec.scene_id,
        seed=spec.seed,
    )


@dataclass
class SceneContext:
    """A built scene, its placer, and the renderer holding it."""

    spec: SceneSpec
    scene: Scene
    placer: Placer


def unit_rng(config: SynthConfig, unit: WorkUnit) -> np.random.Generator:
    """The unit's own random stream: independent of sharding, ordering and resumption."""
    return np.random.default_rng([config.seed, unit.seed_words])


def effects_rng(config: SynthConfig, unit: WorkUnit) -> np.random.Generator:
    """The sensor noise's stream of a unit: its own, so that switching effects never moves a placement."""
    return np.random.default_rng([config.seed, unit.seed_words, 0xE77EC7])


def trajectory_arrays(T_world_cam: np.ndarray, fps: float) -> dict[str, Any]:
    """DESIGN.md's trajectory format (camera poses in the world) plus the 4x4 matrices."""
    return {
        "t": np.arange(len(T_world_cam)) / fps,
        "p": T_world_cam[:, :3, 3],
        "q_wxyz": matrix_to_quat(T_world_cam[:, :3, :3]),
        "frame": np.str_("world"),
        "scale_known": np.bool_(True),
        "T_world_cam": T_world_cam,
    }


def write_sequence(
    folder: Path,
    clip: MotionClip,
    placement: Placement,
    ctx: SceneContext,
    unit: WorkUnit,
    renderer: Renderer,
    config: SynthConfig,
    extra_meta: dict[str, Any],
) -> dict[str, Any]:
    """Render and write every file of one sequence into ``folder``; return its manifest row."""
    folder.mkdir(parents=True)
    placed = placement.apply(clip)
    placed = MotionClip(
        joints=placed.joints,
        rotations=placed.rotations,
        fps=placed.fps,
        name=unit.unit_id,
        source=f"{clip.source or clip.name} [{unit.clip} frames {unit.start}:{unit.start + placed.num_frames}]",
        licence=clip.licence,
        virtual=placed.virtual,
    )
    camera = config.camera
    T_world_cam = camera_poses(placed.joints, placed.rotations)
    depths = []
    effects = EffectsRecord([], [])
    with VideoWriter(
        folder / "video.mp4", camera.width, camera.height, fps=placed.fps, crf=config.crf
    ) as video:
        frames = render_with_effects(
            renderer, T_world_cam, placed.fps, config.effects, effects_rng(config, unit), camera.fy, effects
        )
        for rgb, depth in through_lens(frames, config):
            video.write(rgb)
            depths.append(depth)
    depth = np.concatenate(depths)
    if config.depth:
        save_depth(folder / "depth.npz", depth)
    if config.flow:
        flow = flow_sequence(depth, T_world_cam, camera.K).astype(np.float16)
        np.savez_compressed(folder / "flow.npz", flow=flow)
    placed.save(folder / "motion.npz")
    np.savez(folder / "camera_trajectory.npz", **trajectory_arrays(T_world_cam, placed.fps))
    cam_json = camera.to_json(T_HEAD_CAM) | {
        "frames": placed.num_frames,
        "trajectory": "camera_trajectory.npz",
    }
    if not config.lens_model.is_pinhole:  # load_input undistorts the video with it
        cam_json["lens"] = config.lens_model.spec()
    write_json_atomic(folder / "camera.json", cam_json)
    body = ctx.placer.body
    write_json_atomic(
        folder / "scene.json",
        {
            "scene_id": ctx.spec.scene_id,
            "split": ctx.spec.split,
            "scene": ctx.scene.summary(),
            "dataset_seed": config.seed,
            "unit_seed": [config.seed, unit.seed_words],
            "source": {
                "clip_file": unit.clip,
                "clip_name": clip.name,
                "clip_source": clip.source,
                "licence": clip.licence,
                "window": [unit.start, unit.stop],
                "frames": [unit.start, unit.start + placed.num_frames],
            },
            "placement": placement.to_json(),
            "body": {
                "model": "capsules on the canonical skeleton (egoego_lib.scene.body)",
                "points": body.num_points,
                "area_m2": round(body.area, 4),
                "spacing_m": body.spacing,
                "threshold": placement.threshold,
                "threshold_rule": "2 * (points / area) / (6890 / 1.8 m^2): SMPL's 2, rescaled by point density",
            },
        },
    )
    paths = {
        "video": "video.mp4",
        "motion": "motion.npz",
        "camera": "camera.json",
        "trajectory": "camera_trajectory.npz",
        "scene": "scene.json",
    }
    if config.depth:
        paths["depth"] = "depth.npz"
    if config.flow:
        paths["flow"] = "flow.npz"
    row = {
        "id": unit.unit_id,
        "split": ctx.spec.split,
        "scene": ctx.spec.scene_id,
        "scene_kind": ctx.spec.kind,
        "frames": placed.num_frames,
        "fps": placed.fps,
        "size": [camera.width, camera.height],
        "source_clip": unit.clip,
        "source_frames": [unit.start, unit.start + placed.num_frames],
        "cut_reason": placement.cut.reason,
        "path": f"sequences/{unit.unit_id}",
        "files": paths,
    }
    effects_meta = {"camera_effects": config.effects.names(), **effects.summary()}
    write_json_atomic(
        folder / "meta.json", {"id": unit.unit_id, "manifest": row, "effects": effects_meta, **extra_meta}
    )
    return row


def through_lens(
    batches: Iterable[tuple[np.ndarray, np.ndarray]], config: SynthConfig
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Rendered (rgb, depth) batches of ``config.render_camera`` as ``config.camera`` with its lens records
    them (unchanged for a pinhole lens). The camera effects ran on the render, so blur and exposure are
    optical, as they should be; the sensor noise goes through the remap too (slightly smoothed)."""
    lens = config.lens_model
    if lens.is_pinhole:
        yield from batches
        return
    K_render, K = Intrinsics.from_camera_json(config.render_camera.to_json()), config.intrinsics
    maps = distortion_maps(K_render, K, lens)
    for rgb, depth in batches:
        yield distort_frames(rgb, K_render, K, lens), distort_depth(depth, maps)


def remove_tree(path: Path) -> None:
    if path.exists():
        shutil.rmtree(path)


@dataclass(frozen=True, eq=False)
class SequenceData:
    """A written sequence, read back (what later stages consume)."""

    folder: Path
    motion: MotionClip
    camera: HeadCamera
    T_head_cam: np.ndarray
    """(4, 4) camera (OpenCV) -> head rest frame."""
    T_world_cam: np.ndarray
    """(T, 4, 4) camera poses in the scene's world frame."""
    scene: dict[str, Any]
    """scene.json."""
    lens: str | None = None
    """camera.json's lens (``MODEL:c1,...``) when the video was recorded through a distorted one."""

    def pinhole_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """((T, H, W, 3) uint8 frames, (3, 3) K) as a pinhole camera sees them: the video undistorted
        with camera.json's lens (as :func:`egoego_lib.slam.load_input` does), or as it is."""
        frames = self.frames()
        if self.lens is None:
            return frames, self.camera.K
        K = Intrinsics.from_camera_json(self.camera.to_json())
        out, K_new = undistort_frames(frames, K, Lens.parse(self.lens))
        return out, K_new.K

    def frames(self) -> np.ndarray:
        """(T, H, W, 3) uint8 decoded video."""
        return read_video(self.folder / "video.mp4")

    def depth(self) -> np.ndarray:
        """(T, H, W) float32 metres; needs depth.npz."""
        return load_depth(self.folder / "depth.npz")


def load_sequence(folder: str | Path) -> SequenceData:
    """Read a sequence folder written by the generator."""
    folder = Path(folder)
    if not (folder / "meta.json").is_file():
        raise FileNotFoundError(f"{folder}: not a finished sequence folder (no meta.json)")
    cam = json.loads((folder / "camera.json").read_text())
    with np.load(folder / "camera_trajectory.npz", allow_pickle=False) as traj:
        T_world_cam = traj["T_world_cam"]
    return SequenceData(
        folder=folder,
        motion=MotionClip.load(folder / "motion.npz"),
        camera=HeadCamera.from_json(cam),
        T_head_cam=np.asarray(cam["T_head_cam"]),
        T_world_cam=T_world_cam,
        scene=json.loads((folder / "scene.json").read_text()),
        lens=cam.get("lens"),
    )


def rerender(
    seq: SequenceData,
    specs: Sequence[SceneSpec],
    config: SynthConfig,
    effects: CameraEffects,
    seed: int = 0,
    frames: slice = slice(None),
) -> tuple[np.ndarray, EffectsRecord]:
    """A written sequence rendered again from its camera track with other camera ``effects`` (e.g.
    ``CameraEffects.clean()`` beside the head-mounted video it has) through ``config.lens`` (which may differ
    from the lens it was recorded with): ``(T, H, W, 3)`` uint8 frames (not compressed) and what the effects
    did. ``specs``: the plan's scenes (``make_plan(...).scenes``). ``frames``: only these camera poses (the
    effects' exposure loop and blur then see only them)."""
    by_id = {s.scene_id: s for s in specs}
    scene_id = seq.scene["scene_id"]
    if scene_id not in by_id:
        raise ValueError(f"{seq.folder}: scene {scene_id!r} is not in the plan's scenes {sorted(by_id)}")
    scene = build_scene(by_id[scene_id], config)
    renderer = Renderer(config.render_camera)
    try:
        renderer.set_scene(scene.mesh)
        record = EffectsRecord([], [])
        batches = render_with_effects(
            renderer,
            seq.T_world_cam[frames],
            seq.motion.fps,
            effects,
            np.random.default_rng(seed),
            seq.camera.fy,
            record,
        )
        rgb = np.concatenate([rgb for rgb, _ in through_lens(batches, config)])
    finally:
        renderer.release()
    return rgb, record
