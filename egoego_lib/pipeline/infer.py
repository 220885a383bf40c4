"""End to end, the computing half: the models of ``egoego infer``, the SLAM scene in the head track's world,
and the body-samples file. Writing the viewer page and the video, and running the stages in order, is
:mod:`egoego_lib.infer` (it needs :mod:`egoego_lib.viz`, which sits above this package).

The world of a ``gt_free`` head track (:mod:`egoego_lib.pipeline.stage1`) is the SLAM frame scaled by
HeadNet's scale ``s``, turned by ``W`` (GravityNet's up onto +z, first head pose facing -y) and shifted so
that the first head position is at ``(0, 0, height prior)``: one similarity ``p_world = s W p_slam + t``
(:func:`slam_to_world`). It is read off the ``slam+S+G`` row (SLAM rotations, the hybrid's translation),
so it maps SLAM's cameras onto that row's cameras exactly, and SLAM's sparse points into the world where
the body is drawn. Only the main segment's gauge has that similarity: points of other segments are left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import tyro
from jaxtyping import Float, UInt8

from egoego_lib.atomic import atomic_write
from egoego_lib.conventions import FPS, NUM_JOINTS
from egoego_lib.geometry.transforms import Sim3
from egoego_lib.pipeline.guidance import ContactGuidance
from egoego_lib.pipeline.registry import DEFAULT, TINY, resolve_run
from egoego_lib.pipeline.stage1 import HeadEstimate, Stage1Models
from egoego_lib.pipeline.stage2 import BodySamples, Stage2Options, Stage2Predictor
from egoego_lib.train.checkpoint import CheckpointError, load_run

Array = np.ndarray


# --- models ------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class InferModels:
    """The three learned parts of ``egoego infer`` and where they came from."""

    stage1: Stage1Models
    stage2: Stage2Predictor
    runs: dict[str, str]
    """Run folder per model (``gravitynet``, ``headnet``, ``diffusion``)."""
    trained: tuple[str, ...] = ()
    """Default runs that were missing and were trained (then cached) while loading."""


def default_run(kind: str, progress: bool = True) -> tuple[Path, bool]:
    """The tiny-profile run of ``kind`` from the run cache (``outputs/runs``), trained on first use;
    also whether it had to be trained now."""
    return resolve_run(TINY, kind, progress)


def load_models(
    gravitynet: str | Path | None = None,
    headnet: str | Path | None = None,
    diffusion: str | Path | None = DEFAULT,
    options: Stage2Options | None = None,
    progress: bool = True,
) -> InferModels:
    """The given runs (:func:`~egoego_lib.pipeline.registry.resolve_run`: a folder, ``default`` or
    ``tiny``): by default the shipped diffusion weights and the tiny-profile stage-1 runs (trained on
    first use, then cached)."""
    runs: dict[str, Path] = {}
    trained: list[str] = []
    for kind, given in (("gravitynet", gravitynet), ("headnet", headnet), ("diffusion", diffusion)):
        runs[kind], fresh = resolve_run(given, kind, progress)
        if fresh:
            trained.append(kind)
    stage1 = Stage1Models.load(runs["gravitynet"], runs["headnet"])
    run = load_run(runs["diffusion"])
    if run.config.kind != "diffusion":
        raise CheckpointError(
            f"{runs['diffusion']}: a {run.config.kind} run, not a diffusion run (pass --diffusion a run "
            "trained with `egoego train diffusion`)"
        )
    return InferModels(
        stage1, Stage2Predictor(run, options), {k: str(v) for k, v in runs.items()}, tuple(trained)
    )


# --- the SLAM scene in the head track's world ----------------------------------------------------------
def slam_to_world(est: HeadEstimate) -> Sim3 | None:
    """``p_world = s R p_slam + t`` for the main SLAM segment of a ``gt_free`` estimate (module docstring);
    None without SLAM. Maps SLAM's camera poses onto the ``slam+S+G`` row's cameras."""
    if est.protocol != "gt_free":
        raise ValueError(
            f"slam_to_world needs a gt_free estimate (the official protocol's rows are aligned to the ground "
            f"truth row by row), got {est.protocol!r}"
        )
    row = est.rows.get("slam+S+G")
    if row is None or est.slam is None:
        return None
    ev = est.evidence
    f = int(row.frames[0])
    R_world_cam = row.R[0] @ ev.T_head_cam[:3, :3]
    c_world = row.p[0] + row.R[0] @ ev.T_head_cam[:3, 3]
    R = R_world_cam @ ev.T_slam_cam[f, :3, :3].T
    s = float(ev.scale)
    return Sim3(s, R, c_world - s * R @ ev.T_slam_cam[f, :3, 3])


def camera_track(est: HeadEstimate) -> Float[Array, "T 4 4"]:
    """``T_world_cam`` per frame of the estimated head track (``T_world_head @ T_head_cam``)."""
    T = np.tile(np.eye(4), (len(est.track.p), 1, 1))
    T[:, :3, :3] = est.track.R
    T[:, :3, 3] = est.track.p
    return T @ est.evidence.T_head_cam


def scene_points(
    est: HeadEstimate, max_points: int = 4000, max_distance: float = 6.0
) -> tuple[Float[Array, "P 3"], UInt8[Array, "P 3"]]:
    """SLAM's sparse points of the main segment in the head track's world (metres) and their colours.

    Points farther than ``max_distance`` metres from every camera position are dropped (SfM outliers and
    far background); at most ``max_points`` are kept, evenly through the list.
    """
    sim = slam_to_world(est)
    empty = np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8)
    if sim is None or est.slam is None or len(est.slam.points) == 0:
        return empty
    slam = est.slam
    mine = np.asarray(slam.points_gauge) == slam.main_segment.gauge
    pts = sim.apply(np.asarray(slam.points, np.float64)[mine])
    rgb = np.asarray(slam.points_rgb, np.uint8)[mine]
    cams = camera_track(est)[:, :3, 3]
    near = np.zeros(len(pts), dtype=bool)
    for start in range(0, len(pts), 2048):  # nearest camera, in chunks (P x T distances)
        d = np.linalg.norm(pts[start : start + 2048, None] - cams[None], axis=-1).min(axis=1)
        near[start : start + 2048] = d <= max_distance
    keep = near & np.isfinite(pts).all(axis=1)
    pts, rgb = pts[keep], rgb[keep]
    if len(pts) > max_points:
        keep = np.linspace(0, len(pts) - 1, max_points).astype(int)
        pts, rgb = pts[keep], rgb[keep]
    return pts.astype(np.float32), rgb


# --- body samples file ------------------------------------------------------------------------------------
BODY_KEYS = ("joints", "rotations", "fps", "method", "seed", "run")


@dataclass(frozen=True, eq=False)
class SavedBody:
    """What :func:`load_body_samples` returns."""

    samples: BodySamples
    fps: float
    seed: int
    run: str


def save_body_samples(
    path: str | Path, body: BodySamples, seed: int, run: str | Path, fps: float = FPS
) -> Path:
    """All samples in one ``.npz`` (atomically): ``joints`` (N, T, 22, 3) and ``rotations`` (N, T, 22, 3, 3)
    float32 in the z-up world (the native clip's arrays with a leading sample axis), ``fps``, ``method``,
    ``seed``, ``run`` (the stage-2 run folder)."""
    j = np.asarray(body.joints, np.float32)
    r = np.asarray(body.rotations, np.float32)
    if j.ndim != 4 or j.shape[2:] != (NUM_JOINTS, 3) or r.shape != (*j.shape, 3):
        raise ValueError(
            f"body samples: joints (N, T, 22, 3), rotations (N, T, 22, 3, 3); got {j.shape}, {r.shape}"
        )
    with atomic_write(path, "wb") as f:
        np.savez_compressed(
            f,
            joints=j,
            rotations=r,
            fps=np.float64(fps),
            method=np.str_(body.method),
            seed=np.int64(seed),
            run=np.str_(str(run)),
        )
    return Path(path)


def load_body_samples(path: str | Path) -> SavedBody:
    """Read :func:`save_body_samples`'s file."""
    path = Path(path)
    with np.load(path, allow_pickle=False) as d:
        missing = [k for k in BODY_KEYS if k not in d.files]
        if missing:
            raise ValueError(
                f"{path}: not a body-samples file, missing {missing} (written by `egoego infer`)"
            )
        body = BodySamples(
            d["joints"].astype(np.float64), d["rotations"].astype(np.float64), str(d["method"])
        )
        return SavedBody(body, float(d["fps"]), int(d["seed"]), str(d["run"]))


__all__ = [
    "InferModels",
    "SavedBody",
    "body_command",
    "camera_track",
    "default_run",
    "load_body_samples",
    "load_models",
    "save_body_samples",
    "scene_points",
    "slam_to_world",
]


# --- egoego body: a head track -> body samples --------------------------------------------------------
def body_command(
    track: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="HEAD_TRACK")],
    out: Path,
    run: str = DEFAULT,
    samples: int = 1,
    seed: int = 0,
    steps: int = 50,
    sampler: Literal["ddim", "ddpm"] = "ddim",
    temperature: float | None = None,
    contact_guidance: float = ContactGuidance().strength,
    progress: bool = True,
) -> int:
    """Full-body motion from a head trajectory (EgoEgo's stage 2 alone), e.g. a head track from `egoego head`,
    `egoego infer` or your own headset's tracking.

    Writes OUT (a .npz): every sample (joints (N, T, 22, 3), rotations (N, T, 22, 3, 3), fps, method, seed,
    run), as `egoego infer` writes body.npz; nothing if the head track is refused.

    Args:
        track: A Trajectory npz (t, p, q_wxyz, frame "world", scale_known), z-up, metres, 30 fps.
        out: Output .npz.
        run: Stage-2 run: "default" (the shipped weights), "tiny" (the tiny-profile run, trained on first
            use) or a run folder from `egoego train`.
        samples: Body samples to draw.
        seed: Sampler seed.
        steps: DDIM steps per 120-frame window (ddim).
        sampler: ddim or ddpm (all 1000 steps, the paper's).
        temperature: Scale of the starting noise (0: the model's most likely body, 1: the release's
            sampler); default 0.3 for head-relative runs, 1 for official ones.
        contact_guidance: Strength of contact guidance (0 = off; at most 0.5): the diffusion sampler keeps
            resting feet still while it denoises (head-relative models; not in the release).
        progress: Show progress while a missing tiny run trains.
    """
    import sys

    from egoego_lib.models import SamplerConfig
    from egoego_lib.pipeline.stage2 import load_head_track

    try:
        p, R = load_head_track(track)
        run_dir, _ = resolve_run(run, "diffusion", progress)
        predictor = Stage2Predictor(
            load_run(run_dir),
            Stage2Options(
                sampler=SamplerConfig(method=sampler, steps=steps, temperature=temperature),
                contact_guidance=ContactGuidance(strength=contact_guidance),
            ),
        )
        body = predictor.predict(p, R, samples, seed)
    except (ValueError, OSError, CheckpointError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    save_body_samples(out, body, seed, run_dir)
    print(f"{out}: {samples} sample(s) of {len(p)} frames ({run_dir})")
    return 0
