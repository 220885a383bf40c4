"""Benchmark of ARES synthesis: rendering frames/s and seconds per 150-frame sequence.

Targets (issue "ARES synthesis"): rendering >= 300 frames/s at 224x224 (RGB + metric depth read
back) on 2 cores; one 150-frame sequence (placement + render + encode, all files written) <= 3 s.

    python bench/bench_synth.py                     # LP_NUM_THREADS=2 (llvmpipe threads)
    python bench/bench_synth.py --threads 1         # one rasteriser thread (next to training)
    python bench/bench_synth.py --camera clean      # sequences without the head-mounted camera effects
    python bench/bench_synth.py --lens opencv:-0.3,0.08,0,0 --textures photos   # a barrel lens, photo textures

Also printed: rendering frames/s with the camera effects (motion blur's subframes, auto-exposure, noise;
``egoego_lib.render.effects``), which the sequences of the default (head-mounted) camera pay.

Exits 1 when a target is missed (``--no-fail`` to only report).

``--threads`` sets ``LP_NUM_THREADS`` before the OpenGL context exists (Mesa reads it then).
Timings are the best of ``--repeats`` runs (other processes on a shared machine only slow runs down).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from egoego_lib.eval.targets import Target, add_no_fail_flag, finish


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--threads", type=int, default=2, help="LP_NUM_THREADS for llvmpipe")
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--frames", type=int, default=600, help="frames rendered for the frames/s figure")
    parser.add_argument("--sequences", type=int, default=4, help="150-frame sequences timed end to end")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--camera", choices=("head-mounted", "clean"), default="head-mounted")
    parser.add_argument("--lens", default="pinhole", help="the camera's lens (egoego synth --lens)")
    parser.add_argument("--textures", choices=("noise", "photos"), default="noise")
    add_no_fail_flag(parser)
    args = parser.parse_args()
    os.environ["LP_NUM_THREADS"] = str(args.threads)

    import numpy as np

    from egoego_lib.render.camera import camera_poses
    from egoego_lib.render.effects import render_with_effects
    from egoego_lib.render.gl import Renderer
    from egoego_lib.scene.placement import Placer
    from egoego_lib.scene.procedural import make_procedural_scene
    from egoego_lib.synth.config import SynthConfig
    from egoego_lib.synth.dataset import SceneSpec, WorkUnit
    from egoego_lib.synth.generator import camera_options
    from egoego_lib.synth.sequence import SceneContext, write_sequence
    from egoego_lib.synth.walks import procedural_walk

    cores = len(os.sched_getaffinity(0))
    config = SynthConfig(size=args.size, **camera_options(args.camera)).variant(
        lens=args.lens, textures=args.textures
    )
    cam = config.render_camera  # wider than the frames for a distorted lens

    t0 = time.perf_counter()
    scene = make_procedural_scene(args.seed, config.procedural)
    t_scene = time.perf_counter() - t0
    placer = Placer(scene, config.placement)
    rng = np.random.default_rng(args.seed)

    # camera poses of real placed walks, so the views are what synthesis renders
    clips, placements = [], []
    k = 0
    while len(clips) < max(args.sequences, 1) and k < 50:
        clip = procedural_walk(
            150, speed=0.5 + 0.8 * rng.random(), turn_rate_deg=rng.uniform(-40, 40), seed=k
        )
        pl = placer.place(clip, rng)
        k += 1
        if pl.accepted:
            clips.append(clip)
            placements.append(pl)
    placed = [p.apply(c) for c, p in zip(clips, placements, strict=True)]
    poses = np.concatenate([camera_poses(c.joints, c.rotations) for c in placed])
    poses = np.resize(poses, (args.frames, 4, 4))

    with Renderer(cam) as renderer:
        gl_renderer = renderer.ctx.info["GL_RENDERER"]
        renderer.set_scene(scene.mesh)
        renderer.render_many(poses[:16])  # warm-up: shader compilation, texture upload

        def best_fps(batches) -> float:
            """Frames per second of the fastest of ``--repeats`` passes over ``poses``."""
            best = 0.0
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                for _batch in batches():
                    pass
                best = max(best, len(poses) / (time.perf_counter() - t0))
            return best

        fx = camera_options("head-mounted")["effects"]
        fps = best_fps(lambda: renderer.iter_render(poses))
        fps_fx = best_fps(
            lambda: render_with_effects(renderer, poses, 30.0, fx, np.random.default_rng(0), cam.fy)
        )

        spec = SceneSpec("bench", "procedural", args.seed, None, "train")
        ctx = SceneContext(spec, scene, placer)
        per_seq, place_s, write_s, frames = [], [], [], []
        with tempfile.TemporaryDirectory() as tmp:
            for rep in range(args.repeats):
                for i, clip in enumerate(clips[: args.sequences]):
                    unit = WorkUnit(f"bench-{rep}-{i}", "bench.npz", 0, 150, 0)
                    t0 = time.perf_counter()
                    pl = placer.place(clip, np.random.default_rng([args.seed, i]))
                    t1 = time.perf_counter()
                    if not pl.accepted:
                        continue
                    row = write_sequence(Path(tmp) / unit.unit_id, clip, pl, ctx, unit, renderer, config, {})
                    t2 = time.perf_counter()
                    place_s.append(t1 - t0)
                    write_s.append(t2 - t1)
                    per_seq.append(t2 - t0)
                    frames.append(row["frames"])
    best = min(per_seq) if per_seq else float("nan")
    n_seq = len(per_seq) // max(args.repeats, 1)
    mean = float(np.mean(per_seq)) if per_seq else float("nan")

    print(
        f"ARES synthesis benchmark  ({cores} cores, LP_NUM_THREADS={args.threads}, renderer: {gl_renderer})"
    )
    print(
        f"scene: {scene.description['shape']}, {scene.mesh.num_triangles} triangles, atlas {scene.mesh.atlas.shape[0]}^2; built in {t_scene:.2f} s"
    )
    print(
        f"lens {config.lens_model.spec()} (render {cam.width}x{cam.height}), textures {config.procedural.textures}"
    )
    print(f"{'measure':<64}{'value':>12}{'target':>12}  verdict")
    rows = [
        (f"rendering {args.size}x{args.size} RGB+depth, frames/s", fps, 300.0, fps >= 300.0),
        ("  with the head-mounted camera effects, frames/s", fps_fx, None, None),
        (f"seconds per sequence, {args.camera} camera (place+render+encode+write)", mean, 3.0, mean <= 3.0),
        ("  best sequence, s", best, None, None),
        ("  placement (mean of tries until accepted), s", float(np.mean(place_s)), None, None),
        ("  render + encode + files, s", float(np.mean(write_s)), None, None),
        ("  frames per sequence (kept of 150)", float(np.mean(frames)), None, None),
    ]
    for name, value, target, ok in rows:
        tgt = "" if target is None else (f">= {target:g}" if "frames/s" in name else f"<= {target:g}")
        verdict = "" if ok is None else ("PASS" if ok else "MISS")
        print(f"{name:<64}{value:>12.3f}{tgt:>12}  {verdict}")
    print(
        f"({n_seq} sequences x {args.repeats} repeats; frames/s is the best of {args.repeats} runs over {len(poses)} frames)"
    )
    targets = [
        Target(ok, f"{name}: {value:.3f} ({'>=' if 'frames/s' in name else '<='} {target:g})")
        for name, value, target, ok in rows
        if ok is not None
    ]
    return finish(targets, no_fail=args.no_fail)


if __name__ == "__main__":
    raise SystemExit(main())
