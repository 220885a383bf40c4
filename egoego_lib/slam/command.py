"""Run SLAM on a video or a sequence folder: the library entry point and the ``egoego slam`` command."""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from egoego_lib.atomic import dumps_strict, write_json_atomic
from egoego_lib.errors import check_writable_file
from egoego_lib.slam.base import BackendUnavailable, SlamBackend, SlamError, SlamInputError, SlamResult
from egoego_lib.slam.colmap import ColmapBackend, ColmapConfig
from egoego_lib.slam.evaluate import SlamEvaluation, evaluate_trajectory
from egoego_lib.slam.inputs import SlamInput, load_input
from egoego_lib.slam.intrinsics import IntrinsicsError
from egoego_lib.slam.postprocess import QualityConfig

Backend = Literal["colmap", "droid"]


@dataclass(frozen=True, eq=False)
class SlamRun:
    """One SLAM run: what went in, what came out, and (with ground truth) how good it is."""

    input: SlamInput
    result: SlamResult
    evaluation: SlamEvaluation | None
    """Against the ground-truth camera poses of a sequence folder (main segment), else None."""
    cached: bool = False


def _backend_key(backend: SlamBackend) -> str:
    cfg = getattr(backend, "config", None)
    text = json.dumps(
        {"name": backend.name, "config": asdict(cfg) if cfg is not None else None}, sort_keys=True
    )
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def run_slam(
    source: str | Path | SlamInput,
    backend: SlamBackend | None = None,
    intrinsics: str | None = None,
    fov: float | None = None,
    stride: int = 1,
    max_frames: int | None = None,
    cache_dir: str | Path | None = None,
) -> SlamRun:
    """Read ``source`` (video, sequence folder, frames folder, or a loaded :class:`SlamInput`), run
    ``backend`` (default: pycolmap with :class:`ColmapConfig`'s defaults) and evaluate against the
    ground truth when the source has it.

    ``cache_dir``: keep the result as ``<cache_dir>/slam_<backend>_<config hash>.npz`` and reuse it
    when it is there (same backend settings; the input is not hashed, so one folder per input).
    """
    inp = (
        source
        if isinstance(source, SlamInput)
        else load_input(source, intrinsics, fov, None, max_frames, stride)
    )
    backend = backend or ColmapBackend()
    cache = (
        None if cache_dir is None else Path(cache_dir) / f"slam_{backend.name}_{_backend_key(backend)}.npz"
    )
    if cache is not None and cache.is_file():
        result, cached = SlamResult.load(cache), True
    else:
        result, cached = backend.run(inp.frames, inp.intrinsics, inp.fps), False
        if cache is not None:
            result.save(cache)
    evaluation = None
    if inp.T_world_cam is not None and result.main_segment.num_frames >= 3:
        evaluation = evaluate_trajectory(result.trajectory(), inp.T_world_cam)
    return SlamRun(inp, result, evaluation, cached)


def slam_command(
    source: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="VIDEO_OR_SEQUENCE_DIR")],
    out: Path,
    intrinsics: str | None = None,
    fov: float | None = None,
    lens: str | None = None,
    backend: Backend = "colmap",
    mapper: Literal["global", "incremental"] = "global",
    max_features: int = 2048,
    overlap: int = 10,
    max_gap: int = 5,
    stride: int = 1,
    max_frames: int | None = None,
    map_stride: int = 1,
    chunk_frames: int = 150,
    threads: int = 2,
    strict: bool = False,
    droid_weights: Path = Path("droid.pth"),
    plot: Path | None = None,
    work_dir: Path | None = None,
) -> int:
    """Monocular SLAM on an egocentric video: camera trajectory up to a similarity transform.

    Writes OUT (.npz trajectory: t, p, q_wxyz, frame="slam", scale_known=False, segment) and
    OUT with .json (summary: registered frames, segments, timings, warnings, metrics). On a
    sequence folder made by `egoego synth`, also prints ATE / RPE against the ground truth.

    Args:
        source: A video file (.mp4...), a sequence folder (video.mp4 + camera.json), or a folder of frames.
        out: Output trajectory file (.npz).
        intrinsics: Camera intrinsics "fx,fy,cx,cy" in pixels (overrides camera.json).
        fov: Vertical field of view in degrees, principal point at the centre (instead of --intrinsics).
            Without either (and no camera.json), the focal length is estimated by SLAM self-calibration on
            the first seconds (a warning; the estimate is in the summary).
        lens: Lens distortion, "opencv:k1,k2,p1,p2[,k3]" or "fisheye:k1,k2,k3,k4" (OpenCV's models, with
            --intrinsics of the distorted video): frames are undistorted to a pinhole camera on input.
        backend: colmap (pycolmap SfM, CPU) or droid (DROID-SLAM, optional, CUDA).
        mapper: colmap: global (GLOMAP, default; incremental as fallback) or incremental.
        max_features: colmap: SIFT features per frame.
        overlap: colmap: match each frame with this many following frames.
        max_gap: Fill gaps of up to this many unregistered frames by interpolation; longer gaps split segments.
        stride: Use every n-th frame.
        max_frames: Use at most this many frames (after striding).
        map_stride: colmap: map every n-th frame and interpolate the others (still one pose per frame).
        chunk_frames: colmap: map videos longer than this many mapped frames in overlapping chunks joined by
            similarity transforms (time linear in the length); 0 = one piece.
        threads: CPU threads (1 = bit-reproducible).
        strict: Fail (exit 3) instead of warning when the result is degraded.
        droid_weights: droid: path to droid.pth.
        plot: Write a trajectory / error plot here (.png; needs ground truth).
        work_dir: Keep COLMAP's images, database and models here (default: a temporary folder).
    """
    out = Path(out)
    if out.suffix != ".npz":
        print(
            f"error: --out {out}: must end in .npz: give a trajectory file name like head.npz",
            file=sys.stderr,
        )
        return 2
    check_writable_file(out)  # before the (minutes of) SLAM, not after
    quality = QualityConfig(max_gap=max_gap, strict=strict)
    try:
        inp = load_input(source, intrinsics, fov, None, max_frames, stride, lens=lens)
        if backend == "droid":
            from egoego_lib.slam.droid import DroidConfig, DroidSlamBackend

            engine: SlamBackend = DroidSlamBackend(DroidConfig(weights=str(droid_weights), quality=quality))
        else:
            try:
                colmap = ColmapConfig(
                    mapper=mapper,
                    max_features=max_features,
                    overlap=overlap,
                    num_threads=threads,
                    quality=quality,
                    stride=map_stride,
                    chunk_frames=chunk_frames,
                )
            except ValueError as e:
                print(f"error: options: {e}", file=sys.stderr)
                return 2
            engine = ColmapBackend(colmap, work_dir=work_dir, progress=True)
        run = run_slam(inp, engine)
    except (SlamInputError, IntrinsicsError, BackendUnavailable) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except SlamError as e:
        print(f"error: SLAM failed: {e}", file=sys.stderr)
        return 3
    traj = run.result.trajectory()
    traj.save(out)
    summary: dict[str, Any] = {
        "source": str(source),
        "kind": inp.kind,
        "frames": inp.num_frames,
        "fps": inp.fps,
        "intrinsics": inp.intrinsics.params(),
        "lens": inp.lens,
        "focal_estimate": inp.focal_estimate,
        "recorded_intrinsics": None if inp.recorded_intrinsics is None else inp.recorded_intrinsics.params(),
        "trajectory": str(out),
        **run.result.summary(),
    }
    if run.evaluation is not None:
        m = run.evaluation.metrics
        summary["metrics"] = m.to_json()
        print(
            f"ATE (Sim(3)) rmse {100 * m.ate_rmse:.2f} cm = {m.ate_percent:.2f} % of {m.path_length:.2f} m, "
            f"rot {m.rot_rmse_deg:.2f} deg, "
            + ", ".join(
                f"RPE{d} {100 * m.rpe_trans[d]:.2f} cm / {m.rpe_rot_deg[d]:.2f} deg"
                for d in sorted(m.rpe_trans)
            )
            + f", {m.frames_evaluated}/{m.frames_total} frames, scale {m.scale:.4f} m/unit"
        )
        if plot is not None:
            from egoego_lib.slam.evaluate import plot_evaluation

            plot_evaluation(run.evaluation, title=f"{Path(source).name}").savefig(plot, dpi=110)
            summary["plot"] = str(plot)
    elif plot is not None:
        print("note: --plot needs ground truth (a sequence folder); no plot written", file=sys.stderr)
    write_json_atomic(out.with_suffix(".json"), summary)
    print(dumps_strict({k: v for k, v in summary.items() if k != "metrics"}, indent=1, fallback=str))
    return 0
