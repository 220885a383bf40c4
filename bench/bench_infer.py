"""Benchmark of ``egoego infer`` (video -> SLAM, GravityNet, HeadNet, diffusion -> every artifact).

Target (issue "egoego infer"): <= 60 s on 2 cores for a 150-frame 224 x 224 video, excluding first-use
training of the default models (they are trained here first if missing, and that time is not counted).

The clip is bench_slam.py's: a 150-frame window of a data_tiny mocap clip (default ``01_03`` from frame
300) placed in a procedural ARES room, rendered from the head at 224 x 224 with a 90 degree field of view,
H.264-encoded. It is made once and kept under ``outputs/bench/infer/``; each run copies it to a temporary
path as a plain ``.mp4`` (no camera.json: a raw video, intrinsics from ``--fov``) and runs the Python API
of ``egoego infer`` on it with the default tiny models.

    python bench/bench_infer.py
    python bench/bench_infer.py --samples 8 --keep outputs/bench/infer/run

Exits 1 when the target is missed (``--no-fail`` to only report).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from egoego_lib.eval.targets import Target, add_no_fail_flag, finish

TARGET_S = 60.0


def make_video(args: argparse.Namespace, root: Path) -> Path:
    """The benchmark clip as an mp4 under ``root`` (made by bench_slam.render_clip on first use)."""
    path = root / f"{args.clip}_{args.start}_{args.frames}_{args.size}px_fov{args.fov:g}.mp4"
    if path.is_file():
        return path
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_slam import render_clip

    from egoego_lib.render.io import write_video

    frames, _T_world_cam, _cam, what = render_clip(
        args.clip, args.start, args.frames, 0, args.size, args.fov, 0
    )
    root.mkdir(parents=True, exist_ok=True)
    write_video(path.with_suffix(".partial.mp4"), frames, crf=18)
    os.replace(path.with_suffix(".partial.mp4"), path)
    print(f"made the clip: {what} -> {path}")
    return path


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--clip", default="01_03", help="data_tiny clip name")
    parser.add_argument("--start", type=int, default=300, help="first frame of the window")
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--fov", type=float, default=90.0)
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument(
        "--keep", type=Path, default=None, help="write the outputs here (default: a temp folder)"
    )
    add_no_fail_flag(parser)
    args = parser.parse_args()

    from egoego_lib.infer import STAGES, InferOptions, infer_video
    from egoego_lib.paths import OUTPUTS
    from egoego_lib.pipeline.infer import load_models

    video = make_video(args, OUTPUTS / "bench" / "infer")
    t0 = time.perf_counter()
    models = load_models()  # trains the default runs if missing (not counted)
    if models.trained:
        print(
            f"trained the default {', '.join(models.trained)} on first use: {time.perf_counter() - t0:.1f} s (not counted)"
        )
    del models
    with tempfile.TemporaryDirectory(prefix="bench_infer_") as tmp:
        raw = Path(tmp) / "my_video.mp4"
        shutil.copy(video, raw)
        out = args.keep or Path(tmp) / "out"
        t0 = time.perf_counter()
        report = infer_video(
            raw, out, fov=args.fov, options=InferOptions(samples=args.samples), progress=False
        )
        wall = time.perf_counter() - t0
        f = report.facts
        print(
            f"\nvideo: {video.name} ({f['frames']} frames {f['size'][0]}x{f['size'][1]}, raw mp4, --fov {args.fov:g}), "
            f"{args.samples} samples, {len(os.sched_getaffinity(0))} cores"
        )
        slam = (f.get("slam") or {}).get("timings_s", {})
        for k, v in report.timings.items():
            extra = ""
            if k == "stage1" and slam:
                extra = "  (SLAM: " + ", ".join(f"{n} {s:.1f}" for n, s in slam.items()) + ")"
            print(f"  {STAGES[k]:<30} {v:7.2f} s{extra}")
        print(f"  {'total (stages)':<30} {report.seconds:7.2f} s")
        print(f"  {'wall (infer_video)':<30} {wall:7.2f} s")
        print(
            f"  SLAM registered {f['slam']['registered'] if f.get('slam') else 0}/{f['frames']} frames, {f['scene_points']} points in scene.html"
        )
        sizes = {p.name: p.stat().st_size for p in report.files.values() if p.is_file()}
        print(
            "  files: "
            + ", ".join(f"{n} {s / 1e6:.2f} MB" for n, s in sizes.items() if not n.startswith("body_sample"))
        )
        if report.warnings:
            print(f"  {len(report.warnings)} warnings: " + " | ".join(w[:120] for w in report.warnings))
    targets = [Target(wall <= TARGET_S, f"infer_video wall time {wall:.2f} s <= {TARGET_S:.0f} s")]
    return finish(targets, no_fail=args.no_fail)


if __name__ == "__main__":
    raise SystemExit(main())
