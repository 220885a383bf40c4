"""Benchmark of the pycolmap SLAM backend on a 150-frame 224x224 ARES-style clip.

Targets (issue "Stage 1: SLAM"): <= 30 s wall time on 2 cores for 150 frames, ATE (Sim(3)) <= 2 % of
the path length.

The clip: a 150-frame window of a real data_tiny mocap clip (default ``01_03``, CMU subject 1 walking,
from frame 300) placed on the floor of a procedural room with the ARES placement and penetration
filter, rendered from the head at 224 x 224 with a 90 degree field of view, encoded as H.264
(CRF 18) and decoded again, as ``egoego synth`` does. Ground truth: ``T_world_cam = T_world_head @
T_head_cam``.

    python bench/bench_slam.py                       # defaults (global mapper, 2048 SIFT, overlap 10)
    python bench/bench_slam.py --mapper incremental --first-octave -1 --repeats 3

Exits 1 when a target is missed (``--no-fail`` to only report).

Timings are the best of ``--repeats`` runs (other processes on a shared machine only slow runs down).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

from egoego_lib.eval.targets import Target, add_no_fail_flag, finish


def render_clip(clip_name: str, start: int, frames: int, scene_seed: int, size: int, fov: float, seed: int):
    """(frames (T, H, W, 3) uint8 after an mp4 round trip, T_world_cam (T, 4, 4), K, description)."""
    import numpy as np

    from egoego_lib.motion.clip import MotionClip
    from egoego_lib.paths import DATA_TINY
    from egoego_lib.render.camera import HeadCamera, camera_poses
    from egoego_lib.render.gl import Renderer
    from egoego_lib.render.io import read_video, write_video
    from egoego_lib.scene.placement import PlacementConfig, Placer
    from egoego_lib.scene.procedural import make_procedural_scene

    clip = MotionClip.load(DATA_TINY / "clips" / f"{clip_name}.npz")
    if clip.num_frames < start + frames:
        raise SystemExit(f"{clip_name} has {clip.num_frames} frames; need {start + frames}")
    window = clip.slice(start, start + frames)
    rng = np.random.default_rng(seed)
    placement_cfg = PlacementConfig(window=frames, min_frames=frames, drop_frames=0, tries=10)
    for k in range(20):  # the first room (and try) that keeps all frames
        scene = make_procedural_scene(scene_seed + k)
        placement = Placer(scene, placement_cfg).place(window, rng)
        if placement.accepted:
            break
    else:
        raise SystemExit("no room kept the whole window; try another --clip or --start")
    placed = placement.apply(window)
    T_world_cam = camera_poses(placed.joints, placed.rotations)
    cam = HeadCamera(size, size, fov)
    with Renderer(cam) as renderer:
        renderer.set_scene(scene.mesh)
        rgb, _depth = renderer.render_many(T_world_cam)
    with tempfile.TemporaryDirectory() as tmp:
        rgb = read_video(write_video(Path(tmp) / "clip.mp4", rgb, crf=18))
    what = f"{clip_name}[{start}:{start + frames}] in {scene.scene_id} (seed {scene_seed + k})"
    return rgb, T_world_cam, cam, what


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--clip", default="01_03", help="data_tiny clip name")
    parser.add_argument("--start", type=int, default=300, help="first frame of the window")
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--fov", type=float, default=90.0)
    parser.add_argument("--scene-seed", type=int, default=0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mapper", choices=("global", "incremental"), default="global")
    parser.add_argument("--features", type=int, default=2048)
    parser.add_argument("--first-octave", type=int, default=0)
    parser.add_argument("--overlap", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    add_no_fail_flag(parser)
    args = parser.parse_args()
    os.environ.setdefault("LP_NUM_THREADS", "2")

    from egoego_lib.slam import ColmapBackend, ColmapConfig, Intrinsics, evaluate_trajectory

    t0 = time.perf_counter()
    frames, T_world_cam, cam, what = render_clip(
        args.clip, args.start, args.frames, args.scene_seed, args.size, args.fov, args.seed
    )
    t_render = time.perf_counter() - t0
    K = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height)
    config = ColmapConfig(
        mapper=args.mapper,
        max_features=args.features,
        first_octave=args.first_octave,
        overlap=args.overlap,
        num_threads=args.threads,
    )
    cores = len(os.sched_getaffinity(0))
    print(
        f"clip: {what}, {len(frames)} frames {args.size}x{args.size}, fov {args.fov} deg ({t_render:.1f} s)"
    )
    print(
        f"config: mapper {config.mapper}, {config.max_features} SIFT (first octave {config.first_octave}), "
        f"overlap {config.overlap}, {config.num_threads} threads, {cores} cores"
    )
    best = None
    for _ in range(args.repeats):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            t0 = time.perf_counter()
            result = ColmapBackend(config).run(frames, K)
            wall = time.perf_counter() - t0
        if best is None or wall < best[0]:
            best = (wall, result, [str(w.message) for w in caught])
    assert best is not None
    wall, result, caught = best
    ev = evaluate_trajectory(result.trajectory(), T_world_cam)
    m = ev.metrics
    stages = ", ".join(f"{k} {v:.1f} s" for k, v in result.timings.items() if k != "total")
    print(f"wall time: {wall:.1f} s (best of {args.repeats}; {stages})")
    print(
        f"registered: {int(result.registered.sum())}/{result.num_frames} frames, "
        f"{len(result.segments)} segment(s), mapper used: {result.diagnostics['mapper']}, "
        f"{len(result.points)} points, reprojection {result.diagnostics['reprojection_error_px']:.2f} px"
    )
    print(
        f"ATE (Sim(3)): rmse {100 * m.ate_rmse:.2f} cm = {m.ate_percent:.2f} % of the {m.path_length:.2f} m path "
        f"(max {100 * m.ate_max:.2f} cm), scale {m.scale:.4f} m/unit"
    )
    print(
        f"rotation: {m.rot_rmse_deg:.2f} deg after Sim(3), {m.rot_aligned_rmse_deg:.2f} deg after rotation alignment"
    )
    for d in sorted(m.rpe_trans):
        print(f"RPE delta {d:>2} frames: {100 * m.rpe_trans[d]:.2f} cm, {m.rpe_rot_deg[d]:.3f} deg")
    for w in caught:
        print(f"warning: {w}")
    targets = [
        Target(wall <= 30.0, f"wall time {wall:.1f} s <= 30 s"),
        Target(m.ate_percent <= 2.0, f"ATE {m.ate_percent:.2f} % of the path <= 2 %"),
    ]
    return finish(targets, no_fail=args.no_fail)


if __name__ == "__main__":
    raise SystemExit(main())
