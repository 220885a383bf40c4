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

**Scaling** (issue "Scale: long videos"): ``--minutes 0.5 1 2 4`` makes a continuous long-walk video of
each length (:mod:`egoego_lib.synth.long_walk`: a figure-eight walk through a large procedural room, 224 x
224, ground truth kept; made once under ``outputs/bench/infer/``) and runs ``infer_video`` on each in a
child process, so that each length's peak memory (max RSS of the child, pycolmap included) is its own. It
prints wall time, seconds per video minute, peak memory and, per minute of video, the accuracy of the
``gt_free`` result: T_head after one similarity alignment of the whole head track to the ground truth
(so drift shows as a growing error) and after one per minute (the local accuracy); MPJPE (root-relative,
after the per-minute alignment's rotation) and FS (the release's floor estimate), both over the samples. Targets: time grows at most linearly (seconds per minute of the
longest video <= 1.15x that of the shortest), a 2-minute video in <= 240 s, peak memory <= 4 GB.

    python bench/bench_infer.py --minutes 0.5 1 2 4

Exits 1 when the target is missed (``--no-fail`` to only report).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.targets import Target, add_no_fail_flag, finish

TARGET_S = 60.0
TARGET_2MIN_S = 240.0
TARGET_PEAK_GB = 4.0
LINEAR_SLACK = 1.15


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


def train_default_models() -> None:
    """Train the default runs if they are missing, before anything is timed (that time is not counted)."""
    from egoego_lib.pipeline.infer import load_models

    t0 = time.perf_counter()
    models = load_models()
    if models.trained:
        print(
            f"trained the default {', '.join(models.trained)} on first use: {time.perf_counter() - t0:.1f} s (not counted)"
        )


def one_long_video(video: Path, samples: int, out_json: Path) -> None:
    """Child process: infer on one long-walk sequence folder; timings and per-minute accuracy to JSON."""
    import numpy as np

    from egoego_lib.eval.metrics import foot_skating, release_floor_height
    from egoego_lib.geometry.transforms import umeyama
    from egoego_lib.infer import InferOptions, infer_video
    from egoego_lib.pipeline.infer import load_models
    from egoego_lib.synth.sequence import load_sequence

    models = load_models()
    seq = load_sequence(video)
    with tempfile.TemporaryDirectory(prefix="bench_infer_long_") as tmp:
        t0 = time.perf_counter()
        report = infer_video(
            video, Path(tmp) / "out", options=InferOptions(samples=samples), models=models, progress=False
        )
        wall = time.perf_counter() - t0
        sizes = {p.name: p.stat().st_size for p in report.files.values() if p.is_file()}
    gt = seq.motion.joints.astype(np.float64)
    assert report.body is not None and report.head is not None
    pred = report.body.joints
    p_head = report.head.track.p
    n = len(gt)
    S = umeyama(p_head, gt[:, 15])
    head_err = np.linalg.norm(S.apply(p_head) - gt[:, 15], axis=1)
    per_minute = []
    frames_per_minute = 60 * 30
    for a in range(0, n, frames_per_minute):
        b = min(n, a + frames_per_minute)
        if b - a < 30:
            break
        S_local = umeyama(p_head[a:b], gt[a:b, 15])
        local = np.linalg.norm(S_local.apply(p_head[a:b]) - gt[a:b, 15], axis=1)
        rel_p = np.einsum("ij,stkj->stki", S_local.R, pred[:, a:b] - pred[:, a:b, :1])
        rel_g = gt[a:b] - gt[a:b, :1]
        mpjpe = float(np.linalg.norm(rel_p - rel_g[None], axis=-1).mean() * 1000)
        fs = float(np.mean([foot_skating(pj[a:b], release_floor_height(pj[a:b])) for pj in pred]))
        per_minute.append(
            {
                "minute": a // frames_per_minute + 1,
                "frames": [a, b],
                "T_head_mm": float(head_err[a:b].mean() * 1000),
                "T_head_local_mm": float(local.mean() * 1000),
                "MPJPE_mm": mpjpe,
                "FS_mm": fs,
            }
        )
    slam = report.facts.get("slam") or {}
    out_json.write_text(
        json.dumps(
            {
                "frames": n,
                "wall_s": wall,
                "stages": report.timings,
                "slam_timings": slam.get("timings_s", {}),
                "slam_registered": slam.get("registered"),
                "slam_segments": len(slam.get("segments") or []),
                "slam_chunks": len(
                    (report.head.slam.diagnostics if report.head.slam else {}).get("chunks", [])
                ),
                "similarity_scale": float(S.scale),
                "T_head_mm": float(head_err.mean() * 1000),
                "per_minute": per_minute,
                "sizes_mb": {
                    k: round(v / 1e6, 2) for k, v in sizes.items() if not k.startswith("body_sample")
                },
                "warnings": report.warnings,
            }
        )
    )


def scaling(args: argparse.Namespace) -> int:
    """``--minutes``: the long-video table (module docstring)."""
    from egoego_lib.paths import OUTPUTS
    from egoego_lib.synth.long_walk import LongWalkConfig, make_long_walk

    train_default_models()
    rows = []
    for minutes in args.minutes:
        seconds = 60.0 * minutes
        folder = OUTPUTS / "bench" / "infer" / f"long_walk_{seconds:g}s"
        t0 = time.perf_counter()
        fresh = not (folder / "meta.json").is_file()
        make_long_walk(folder, LongWalkConfig(seconds=seconds), progress=False)
        if fresh:
            made = time.perf_counter() - t0
            print(
                f"made {folder.name}: {round(seconds * 30)} frames in {made:.1f} s ({seconds * 30 / made:.0f} fps)"
            )
        with tempfile.TemporaryDirectory(prefix="bench_infer_scaling_") as tmp:
            out_json = Path(tmp) / "row.json"
            cmd = [sys.executable, __file__, "--one-video", str(folder), "--json", str(out_json)]
            cmd += ["--samples", str(args.samples)]
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            _pid, status, usage = os.wait4(proc.pid, 0)
            err = proc.stderr.read() if proc.stderr else ""
            if os.waitstatus_to_exitcode(status) != 0 or not out_json.is_file():
                print(f"{minutes:g} min: the child failed:\n{err[-3000:]}")
                return 2
            row = json.loads(out_json.read_text())
        row["minutes"] = minutes
        row["peak_gb"] = usage.ru_maxrss / 1024**2  # Linux: kilobytes
        rows.append(row)
        print(
            f"{minutes:g} min ({row['frames']} frames): {row['wall_s']:.1f} s, peak {row['peak_gb']:.2f} GB, "
            f"T_head {row['T_head_mm']:.0f} mm, SLAM {row['slam_registered']}/{row['frames']} registered in "
            f"{row['slam_segments']} segment(s), {row['slam_chunks']} chunks",
            flush=True,
        )
    print_scaling(rows, args.samples)
    table = OUTPUTS / "bench" / "infer" / "scaling.json"
    table.write_text(json.dumps(rows, indent=1))
    print(f"\nrows: {table}")
    by_len = sorted(rows, key=lambda r: r["minutes"])
    per_min = [r["wall_s"] / r["minutes"] for r in by_len]
    targets = []
    if len(by_len) > 1:
        targets.append(
            Target(
                per_min[-1] <= LINEAR_SLACK * per_min[0],
                f"time grows at most linearly: {per_min[-1]:.1f} s per video minute at {by_len[-1]['minutes']:g} "
                f"min <= {LINEAR_SLACK} x {per_min[0]:.1f} at {by_len[0]['minutes']:g} min",
            )
        )
    two = [r for r in rows if r["minutes"] == 2]
    if two:
        targets.append(
            Target(
                two[0]["wall_s"] <= TARGET_2MIN_S,
                f"2-minute video in {two[0]['wall_s']:.1f} s <= {TARGET_2MIN_S:.0f} s",
            )
        )
    peak = max(r["peak_gb"] for r in rows)
    targets.append(Target(peak <= TARGET_PEAK_GB, f"peak memory {peak:.2f} GB <= {TARGET_PEAK_GB:.0f} GB"))
    return finish(targets, no_fail=args.no_fail)


def print_scaling(rows: list[dict], samples: int) -> None:
    from egoego_lib.infer import STAGES

    print(
        f"\n## Scaling: egoego infer on long-walk videos (224 x 224, {samples} samples, {len(os.sched_getaffinity(0))} cores)\n"
    )
    keys = list(STAGES)
    print(
        markdown_table(
            ("video", "frames", "wall s", "s per video min", "peak GB", *(STAGES[k] for k in keys)),
            [
                (
                    f"{r['minutes']:g} min",
                    r["frames"],
                    f"{r['wall_s']:.1f}",
                    f"{r['wall_s'] / r['minutes']:.1f}",
                    f"{r['peak_gb']:.2f}",
                    *(f"{r['stages'].get(k, 0.0):.1f}" for k in keys),
                )
                for r in rows
            ],
        )
    )
    print(
        "\nSLAM inside stage 1 (s): "
        + "; ".join(
            f"{r['minutes']:g} min: " + ", ".join(f"{k} {v:.1f}" for k, v in r["slam_timings"].items())
            for r in rows
        )
    )
    print(
        "\n## Accuracy per minute of video (gt_free). T_head: after one Sim(3) over the whole track (drift "
        "shows), and after a Sim(3) per minute (local); MPJPE after the per-minute rotation\n"
    )
    print(
        markdown_table(
            ("video", "minute", "T_head mm", "T_head, per-minute Sim(3), mm", "MPJPE mm", "FS mm"),
            [
                (
                    f"{r['minutes']:g} min",
                    m["minute"],
                    f"{m['T_head_mm']:.0f}",
                    f"{m['T_head_local_mm']:.0f}",
                    f"{m['MPJPE_mm']:.0f}",
                    f"{m['FS_mm']:.2f}",
                )
                for r in rows
                for m in r["per_minute"]
            ],
        )
    )
    print(
        "\nfiles: "
        + "; ".join(
            f"{r['minutes']:g} min: " + ", ".join(f"{k} {v} MB" for k, v in r["sizes_mb"].items())
            for r in rows
        )
    )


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
    parser.add_argument(
        "--minutes",
        type=float,
        nargs="+",
        default=None,
        help="scaling run on long-walk videos of these lengths",
    )
    parser.add_argument("--one-video", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--json", type=Path, default=None, help=argparse.SUPPRESS)
    add_no_fail_flag(parser)
    args = parser.parse_args()
    if args.one_video is not None:
        one_long_video(args.one_video, args.samples, args.json)
        return 0
    if args.minutes:
        return scaling(args)

    from egoego_lib.infer import STAGES, InferOptions, infer_video
    from egoego_lib.paths import OUTPUTS

    video = make_video(args, OUTPUTS / "bench" / "infer")
    train_default_models()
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
