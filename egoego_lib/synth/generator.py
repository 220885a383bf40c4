"""The ARES generator: motions -> placed in scenes -> ego videos + ground truth, sharded and resumable.

``synthesize(motions, out, config, shard=(i, n))`` processes every n-th work unit of the plan
(:mod:`egoego_lib.synth.dataset`). It is deterministic (each unit has its own random stream),
resumable (finished units are skipped; a unit is only visible once complete) and shardable
(shards share nothing but the output folder; run them as a Slurm array, in any order).
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from egoego_lib.atomic import dumps_strict
from egoego_lib.motion.clip import ClipError, MotionClip
from egoego_lib.progress import tqdm
from egoego_lib.render.effects import CameraEffects
from egoego_lib.render.gl import Renderer
from egoego_lib.scene.placement import Placer
from egoego_lib.scene.procedural import RoomShape
from egoego_lib.scene.texture import Textures, photo_credits
from egoego_lib.synth.config import SynthConfig, UpAxis
from egoego_lib.synth.dataset import (
    Plan,
    SynthInputError,
    WorkUnit,
    make_plan,
    parse_shard,
    rebuild_index,
    write_json_atomic,
)
from egoego_lib.synth.sequence import SceneContext, build_scene, remove_tree, unit_rng, write_sequence

FORMAT = "egoego-ares-v1"


@dataclass
class ShardReport:
    """What one shard did."""

    written: int = 0
    rejected: int = 0
    skipped: int = 0
    seconds: float = 0.0
    frames: int = 0
    timings: dict[str, float] = field(default_factory=lambda: {"scene": 0.0, "place": 0.0, "write": 0.0})
    stats: dict[str, Any] = field(default_factory=dict)


def _versions() -> dict[str, str]:
    import cv2
    import imageio_ffmpeg
    import moderngl
    import scipy
    import trimesh

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "moderngl": str(getattr(moderngl, "__version__", "unknown")),
        "trimesh": str(trimesh.__version__),
        "opencv": str(cv2.__version__),
        "ffmpeg": str(imageio_ffmpeg.get_ffmpeg_version()),
    }


def _git_revision() -> str | None:
    """The checked-out commit of the repository holding this package, read from .git (no subprocess)."""
    root = Path(__file__).resolve().parents[2] / ".git"
    try:
        head = (root / "HEAD").read_text().strip()
        if head.startswith("ref: "):
            ref = head[5:]
            ref_file = root / ref
            if ref_file.is_file():
                return ref_file.read_text().strip()
            for line in (root / "packed-refs").read_text().splitlines():
                if line.endswith(" " + ref):
                    return line.split()[0]
            return None
        return head
    except OSError:
        return None


def _dataset_json(plan: Plan, config: SynthConfig, motions: Path) -> dict[str, Any]:
    photos = {"texture_sources": photo_credits()} if config.procedural.textures == "photos" else {}
    return photos | {
        "format": FORMAT,
        "config": config.to_json(),
        "config_digest": config.digest,
        "motions_dir": str(motions),
        "motions": plan.motions,
        "scenes": [
            {"scene_id": s.scene_id, "kind": s.kind, "seed": s.seed, "path": s.path, "split": s.split}
            for s in plan.scenes
        ],
        "units": len(plan.units),
    }


def _check_dataset(out: Path, expected: dict[str, Any]) -> None:
    """Write dataset.json, or check that the existing one describes the same dataset."""
    path = out / "dataset.json"
    if path.is_file():
        have = json.loads(path.read_text())
        for key in ("format", "config_digest", "motions", "scenes"):
            if have.get(key) != expected[key]:
                raise SynthInputError(
                    f"{path}: this folder was generated with a different {key}; "
                    "resume with the same motions and options, or choose a new --out"
                )
        return
    write_json_atomic(path, expected | {"versions": _versions(), "git": _git_revision()})


def _load_clip(motions: Path, unit: WorkUnit, cache: dict[str, MotionClip]) -> MotionClip:
    if unit.clip not in cache:
        cache.clear()  # units come grouped by scene, not by clip; keep memory flat
        path = motions / unit.clip
        try:
            clip = MotionClip.load(path)
        except ClipError as e:
            raise SynthInputError(str(e)) from e
        if abs(clip.fps - 30.0) > 1e-6:
            raise SynthInputError(f"{path}: clip is at {clip.fps} fps; resample to 30 fps before synthesis")
        cache[unit.clip] = clip
    return cache[unit.clip]


def synthesize(
    motions: Path, out: Path, config: SynthConfig, shard: tuple[int, int] = (0, 1), progress: bool = True
) -> ShardReport:
    """Generate (this shard of) an ARES dataset into ``out``; finished units are skipped."""
    motions, out = Path(motions), Path(out)
    t_start = time.perf_counter()
    plan = make_plan(motions, config)
    if not plan.units:
        reasons = sorted({r["reason"] for r in plan.input_rejects}) or ["no motion windows"]
        raise SynthInputError(
            f"{motions}: nothing to synthesize: all {len(plan.input_rejects)} motions were rejected "
            f"({', '.join(reasons)}; shortest usable: {config.placement.shortest_window} frames); give longer "
            "clips or a smaller --window; nothing written"
        )
    if out.exists() and not out.is_dir():
        raise SynthInputError(f"--out {out}: is a file, not a folder; choose a folder (or remove the file)")
    out.mkdir(parents=True, exist_ok=True)
    _check_dataset(out, _dataset_json(plan, config, motions))
    seq_dir, rej_dir = out / "sequences", out / "rejects"
    seq_dir.mkdir(exist_ok=True)
    rej_dir.mkdir(exist_ok=True)
    index, count = shard
    tag = f"{index}of{count}"
    for stale in seq_dir.glob(f".tmp-*-{tag}"):
        remove_tree(stale)  # this shard's half-written sequences from an interrupted run
    if index == 0:
        for rej in plan.input_rejects:
            write_json_atomic(rej_dir / f"{rej['id']}.json", rej)

    report = ShardReport()
    units = plan.shard(index, count)
    todo = [
        u
        for u in units
        if not (seq_dir / u.unit_id).is_dir() and not (rej_dir / f"{u.unit_id}.json").is_file()
    ]
    report.skipped = len(units) - len(todo)
    renderer: Renderer | None = None
    ctx: SceneContext | None = None
    clips: dict[str, MotionClip] = {}
    extra_meta: dict[str, Any] = {"format": FORMAT, "config_digest": config.digest}
    try:
        bar = tqdm(todo, desc=f"synth shard {index}/{count}", unit="seq", disable=not progress)
        for unit in bar:
            clip = _load_clip(motions, unit, clips)
            window = clip.slice(unit.start, unit.stop)
            if window.num_frames < config.placement.shortest_window:
                reject = {
                    "id": unit.unit_id,
                    "clip": unit.clip,
                    "window": [unit.start, unit.stop],
                    "reason": "window_too_short",
                }
                write_json_atomic(
                    rej_dir / f"{unit.unit_id}.json", reject | {"scene": plan.scenes[unit.scene].scene_id}
                )
                report.rejected += 1
                continue
            if ctx is None or ctx.spec != plan.scenes[unit.scene]:
                t0 = time.perf_counter()
                spec = plan.scenes[unit.scene]
                scene = build_scene(spec, config)
                ctx = SceneContext(spec, scene, Placer(scene, config.placement))
                if renderer is None:
                    renderer = Renderer(config.render_camera)
                    extra_meta["renderer"] = renderer.ctx.info.get("GL_RENDERER", "unknown")
                    extra_meta["versions"] = _versions()
                renderer.set_scene(scene.mesh)
                report.timings["scene"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            placement = ctx.placer.place(window, unit_rng(config, unit))
            report.timings["place"] += time.perf_counter() - t0
            if not placement.accepted:
                reject = {
                    "id": unit.unit_id,
                    "clip": unit.clip,
                    "window": [unit.start, unit.stop],
                    "scene": ctx.spec.scene_id,
                    "split": ctx.spec.split,
                    "reason": f"too_short_after_{placement.cut.reason}",
                    "kept_frames": placement.cut.keep,
                    "cut_frame": placement.cut.cut_frame,
                    "attempts": placement.attempts,
                }
                write_json_atomic(rej_dir / f"{unit.unit_id}.json", reject)
                report.rejected += 1
                continue
            assert renderer is not None  # created with the first scene
            t0 = time.perf_counter()
            tmp = seq_dir / f".tmp-{unit.unit_id}-{tag}"
            remove_tree(tmp)
            try:
                row = write_sequence(tmp, window, placement, ctx, unit, renderer, config, extra_meta)
                os.rename(tmp, seq_dir / unit.unit_id)
            except BaseException:
                remove_tree(tmp)
                raise
            report.timings["write"] += time.perf_counter() - t0
            report.written += 1
            report.frames += row["frames"]
    finally:
        if renderer is not None:
            renderer.release()
    report.stats = rebuild_index(out)
    report.seconds = time.perf_counter() - t_start
    return report


def camera_options(
    camera: Literal["head-mounted", "clean"],
    exposure_ms: float | None = None,
    noise: float | None = None,
    crf: int | None = None,
) -> dict[str, Any]:
    """``SynthConfig`` fields for ``egoego synth --camera``: its preset with the given overrides."""
    if camera not in ("head-mounted", "clean"):
        raise ValueError(f"camera must be head-mounted or clean, got {camera!r}")
    effects = CameraEffects() if camera == "head-mounted" else CameraEffects.clean()
    if exposure_ms is not None:
        effects = replace(effects, exposure_ms=exposure_ms)
    if noise is not None:
        effects = replace(effects, read_noise=noise, shot_noise=effects.shot_noise if noise > 0 else 0.0)
    default_crf = SynthConfig().crf if camera == "head-mounted" else 18
    return {"effects": effects, "crf": default_crf if crf is None else crf}


def synth_command(
    motions: Path,
    out: Path,
    scenes: int = 4,
    seed: int = 0,
    size: int = 224,
    shard: str = "0/1",
    scene_files: tuple[Path, ...] = (),
    floor_height: float | None = None,
    floor_label: str | None = None,
    up_axis: UpAxis = "z",
    fov_deg: float = 90.0,
    window: int = 150,
    copies: int = 1,
    test_fraction: float = 0.25,
    depth: bool = True,
    flow: bool = False,
    skip_short: bool = False,
    camera: Literal["head-mounted", "clean"] = "head-mounted",
    exposure_ms: float | None = None,
    noise: float | None = None,
    crf: int | None = None,
    lens: str = "pinhole",
    textures: Textures = "noise",
    room_shapes: tuple[RoomShape, ...] = ("rectangle", "l_shape", "u_shape"),
    progress: bool = True,
) -> dict[str, Any]:
    """Make an ARES-style synthetic dataset: motions placed in scenes, rendered from the head.

    Writes one folder per sequence under OUT/sequences plus manifest.jsonl, rejects.jsonl,
    stats.json and dataset.json. Deterministic for a seed; rerun the same command to resume.

    Args:
        motions: folder of native motion clips (.npz, searched recursively), 30 fps.
        out: dataset folder (created; reused when resuming).
        scenes: procedural scenes to generate.
        seed: seeds scenes, split, assignment and placements.
        size: square image side in pixels.
        shard: "i/n": process every n-th unit starting at i (run n shards in parallel or in turn).
        scene_files: scene meshes (.ply/.obj/.glb/...) used besides the procedural scenes.
        floor_height: floor height in the scene files (default: detected).
        floor_label: semantic floor label in the scene files (geometry name or Replica class).
        up_axis: up axis of the scene files.
        fov_deg: camera field of view in degrees.
        window: frames per candidate sub-sequence (the paper: 150).
        copies: scenes each motion window is placed in.
        test_fraction: share of scenes held out as unseen test scenes.
        depth: write per-sequence depth.npz.
        flow: write per-sequence ground-truth optical flow (large).
        skip_short: record too-short motions as rejects instead of failing.
        camera: "head-mounted" (motion blur, auto-exposure, sensor noise, x264 crf 23; egoego_lib.render.effects)
            or "clean" (the renderer's frames, crf 18: what ARES-tiny was before these effects).
        exposure_ms: shutter time for motion blur (default 16 for head-mounted; 0 = sharp).
        noise: sensor read noise, linear share of full scale (default 0.01 for head-mounted; 0 = none,
            photon noise off too).
        crf: x264 constant rate factor (default 23 head-mounted, 18 clean).
        lens: the camera's lens, "pinhole", "opencv:k1,k2,p1,p2[,k3]" or "fisheye:k1,k2,k3,k4" (OpenCV's
            models, for the intrinsics of --size and --fov-deg; e.g. opencv:-0.3,0.08,0,0 a GoPro-like
            barrel); camera.json records it and SLAM undistorts with it.
        textures: procedural rooms' surfaces: "noise" (random value noise and shapes) or "photos" (walls,
            floors and fabric from the CC0 / public-domain photographs inside scikit-image, framed
            pictures on the walls; dataset.json lists their sources and licences).
        room_shapes: procedural rooms' footprints to draw from: rectangle, l_shape, u_shape, and suite
            (2-3 rooms joined by corridors, for longer walks).
        progress: show a progress bar.
    """
    base = SynthConfig()
    if Path(out).exists() and not Path(out).is_dir():
        raise SynthInputError(f"--out {out}: is a file, not a folder; choose a folder (or remove the file)")
    try:
        config = SynthConfig(
            seed=seed,
            scenes=scenes,
            scene_files=tuple(str(p) for p in scene_files),
            floor_height=floor_height,
            floor_label=floor_label,
            up_axis=up_axis,
            test_fraction=test_fraction,
            copies=copies,
            size=size,
            fov_deg=fov_deg,
            depth=depth,
            flow=flow,
            skip_short=skip_short,
            placement=replace(base.placement, window=window),
            procedural=replace(base.procedural, textures=textures, shapes=tuple(room_shapes)),
            lens=lens,
            **camera_options(camera, exposure_ms, noise, crf),
        )
    except ValueError as e:
        raise SynthInputError(f"options: {e}; fix the option (see egoego synth --help)") from None
    report = synthesize(Path(motions), Path(out), config, parse_shard(shard), progress=progress)
    summary = {
        "written": report.written,
        "rejected": report.rejected,
        "skipped": report.skipped,
        "frames_written": report.frames,
        "seconds": round(report.seconds, 2),
        "dataset": report.stats,
    }
    print(dumps_strict(summary, indent=1))
    return summary
