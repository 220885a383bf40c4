"""Stage-1 evaluation: the paper's Table 2 (SLAM vs ours) and Table 4 (SLAM, +S, +S+G, full) on an ARES
split, for both protocols, the paper's relations as booleans, and the diagnostics behind them (HeadNet's
angular-velocity, step and scale errors; GravityNet's angular error on held-out clips and on real SLAM).

Metrics are the official head metrics (:func:`egoego_lib.eval.metrics.evaluate_head_track`: each track's
frame-0 x, y zeroed, O_head = mean |I - R_pred R_gt^T|_F, T_head in mm), per sequence on the frames the
SLAM main segment covers, then averaged over sequences. Variants (keys ``<variant>/<row>``):

* ``official``: the release's test-time protocol (ground-truth first head pose, GT yaw alignment);
* ``gt_free``: no ground truth;
* ``gt_free+yaw``: the gt_free tracks turned by the oracle heading (ground truth used for that only).

SLAM runs and flow features are cached per (dataset, sequence) under ``outputs/cache/`` and shared with
notebooks 20, 30 and 40 (:mod:`egoego_lib.synth.cache`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from egoego_lib.conventions import HEAD, R_HEAD_CAM
from egoego_lib.errors import UserError
from egoego_lib.eval.fingerprint import fingerprint
from egoego_lib.eval.metrics import evaluate_head_track
from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.report import markdown_table
from egoego_lib.geometry.rotations import orthonormalize
from egoego_lib.models.gravitynet import GRAVITY_MODES, GravityMode
from egoego_lib.motion.clip import MotionClip
from egoego_lib.paths import resolve
from egoego_lib.pipeline.stage1 import (
    FUSED_ROW,
    ROW_NAMES,
    ROWS,
    Stage1Evidence,
    Stage1Models,
    Stage1Options,
    angle_deg,
    fused_angular_velocity,
    gather_evidence,
    hybrid_tracks,
    level_prior_up,
    yaw_aligned,
)
from egoego_lib.progress import tqdm
from egoego_lib.render.camera import camera_poses, head_poses
from egoego_lib.slam import SimulatedSlam, SimulatedSlamConfig, up_in_slam
from egoego_lib.slam.base import SlamError
from egoego_lib.slam.colmap import ColmapConfig
from egoego_lib.synth.cache import sequence_slam
from egoego_lib.synth.dataset import load_manifest
from egoego_lib.synth.sequence import load_sequence
from egoego_lib.train.head_data import head_targets, sequence_features
from egoego_lib.train.provenance import git_state

VARIANTS: tuple[str, ...] = ("official", "gt_free", "gt_free+yaw")
VARIANT_NAMES: dict[str, str] = {
    "official": "official (GT first pose + GT yaw, as the release)",
    "gt_free": "gt_free (no ground truth)",
    "gt_free+yaw": "gt_free after yaw alignment to GT (oracle heading)",
}


def split_rows(dataset_dir: str | Path, split: str, max_sequences: int | None = None) -> list[dict[str, Any]]:
    """Manifest rows of a split, longest first (ties by id), at most ``max_sequences``."""
    rows = [m for m in load_manifest(resolve(dataset_dir)) if split == "all" or m["split"] == split]
    rows.sort(key=lambda m: (-m["frames"], m["id"]))
    return rows[:max_sequences] if max_sequences else rows


MIN_TRACK_FRAMES = 4
"""Consecutive frames the metrics need (acceleration and jitter take finite differences)."""


@dataclass(frozen=True)
class SequenceSet:
    """The one declared sequence set of Tables 1, 2, 4 and 5: every method of every table is scored on
    ``rows``; a sequence in ``dropped`` is dropped for all of them, with the reason."""

    rows: list[dict[str, Any]]
    dropped: dict[str, str]
    """Sequence id -> why (SLAM failed, or its main segment is too short)."""

    @property
    def ids(self) -> list[str]:
        return [r["id"] for r in self.rows]


def sequence_set(
    dataset_dir: str | Path,
    split: str = "test",
    max_sequences: int | None = None,
    slam_config: ColmapConfig | None = None,
) -> SequenceSet:
    """The split's sequences (:func:`split_rows`) minus those whose SLAM fails or whose main SLAM segment
    has fewer than :data:`MIN_TRACK_FRAMES` frames (SLAM from the shared cache; run here if missing).
    Stage 1 and the end-to-end evaluation both call this, so their tables cover the same sequences."""
    rows = split_rows(dataset_dir, split, max_sequences)
    if not rows:
        raise ValueError(f"{dataset_dir}: no {split} sequences")
    kept: list[dict[str, Any]] = []
    dropped: dict[str, str] = {}
    for row in rows:
        try:
            seg = sequence_slam(dataset_dir, row, slam_config).result.main_segment
        except SlamError as e:
            dropped[row["id"]] = f"SLAM failed: {e}"
            continue
        if seg.stop - seg.start < MIN_TRACK_FRAMES:
            dropped[row["id"]] = (
                f"SLAM's main segment has {seg.stop - seg.start} frames; the metrics need {MIN_TRACK_FRAMES}"
            )
            continue
        kept.append(row)
    if not kept:
        raise SlamError(f"{dataset_dir}: no {split} sequence is usable: {dropped}")
    return SequenceSet(kept, dropped)


@dataclass(frozen=True, eq=False)
class SequenceResult:
    """One test sequence: its evidence, ground truth, rows and numbers."""

    id: str
    evidence: Stage1Evidence
    gt_T_world_head: np.ndarray
    tracks: dict[str, dict[str, Any]]
    """variant -> row -> HeadTrack."""
    metrics: dict[str, dict[str, float]]
    """``<variant>/<row>`` -> {O_head, T_head}."""
    diagnostics: dict[str, float] = field(default_factory=dict)
    omega_gt: np.ndarray | None = None
    """(N, 3) ground-truth local head angular velocity, rad/s."""
    step_gt: np.ndarray | None = None
    """(N,) ground-truth camera step length, metres."""


def evaluate_sequence(
    dataset_dir: str | Path,
    row: dict[str, Any],
    models: Stage1Models,
    slam_config: ColmapConfig | None = None,
    options: Stage1Options | None = None,
) -> SequenceResult:
    """Every protocol variant and row of one sequence (SLAM and features from the cache)."""
    folder = resolve(dataset_dir)
    seq = load_sequence(folder / row["path"])
    run = sequence_slam(folder, row, slam_config)
    feats = sequence_features(folder, row["id"], models.head.config.features)
    ev = gather_evidence(run.result, feats, models, seq.T_head_cam, options)
    gt = head_poses(seq.motion.joints, seq.motion.rotations).astype(np.float64)
    gt[:, :3, :3] = orthonormalize(gt[:, :3, :3])
    tracks: dict[str, dict[str, Any]] = {
        "official": hybrid_tracks(ev, "official", gt),
        "gt_free": hybrid_tracks(ev, "gt_free"),
    }
    tracks["gt_free+yaw"] = {k: yaw_aligned(t, gt[t.frames, :3, :3]) for k, t in tracks["gt_free"].items()}
    metrics = {}
    for variant, rows in tracks.items():
        for name, tr in rows.items():
            f = tr.frames
            metrics[f"{variant}/{name}"] = evaluate_head_track(tr.p, tr.R, gt[f, :3, 3], gt[f, :3, :3])
    # diagnostics: what each learned part got right
    omega, step, _ = head_targets(seq.motion.rotations[:, HEAD], seq.T_world_cam[:, :3, 3], seq.motion.fps)
    diag: dict[str, float] = {
        "frames": float(ev.num_frames),
        "slam_coverage": float(ev.valid.mean()),
        "omega_err_deg_s": float(np.degrees(np.linalg.norm(ev.omega - omega, axis=1)).mean()),
        "omega_gt_deg_s": float(np.degrees(np.linalg.norm(omega, axis=1)).mean()),
        "step_err_mm": float(1000 * np.abs(ev.step - step).mean()),
        "step_gt_mm": float(1000 * step.mean()),
        "mean_step_rel_err": float(ev.step.mean() / max(step.mean(), 1e-9) - 1.0),
        "fused_slam_share": float(fused_angular_velocity(ev)[1][ev.valid[:-1] & ev.valid[1:]].mean()),
    }
    if run.evaluation is not None:
        a = run.evaluation.alignment  # p_gt ~ s R p_slam + t
        up_true = run.evaluation.true_up  # from orientations: the fit on positions is loose
        diag |= {
            "scale_rel_err": float(ev.scale / a.scale - 1.0),
            "gravity_err_deg": angle_deg(ev.up_slam, up_true) if ev.up_slam is not None else float("nan"),
            "level_prior_err_deg": angle_deg(level_prior_up(ev.T_slam_cam), up_true),
            "slam_ate_percent": float(run.evaluation.metrics.ate_percent),
        }
    return SequenceResult(row["id"], ev, gt, tracks, metrics, diag, omega, step)


def evaluate_stage1(
    dataset_dir: str | Path,
    models: Stage1Models,
    split: str = "test",
    max_sequences: int | None = None,
    slam_config: ColmapConfig | None = None,
    options: Stage1Options | None = None,
    profile: str = "tiny",
    seed: int = 0,
    progress: bool = True,
) -> tuple[dict[str, Any], list[SequenceResult]]:
    """Tables 2 and 4 on a split: the metrics JSON (DESIGN.md: ``{"<variant>/<row>": {O_head, T_head}, ...,
    "_diagnostics", "_per_sequence", "_relations", "_beyond", "_gravity", "_meta"}``) and the per-sequence
    results."""
    chosen = sequence_set(dataset_dir, split, max_sequences, slam_config)
    rows = chosen.rows
    results = [
        evaluate_sequence(dataset_dir, r, models, slam_config, options)
        for r in tqdm(rows, desc="stage 1 eval", disable=not progress, leave=False)
    ]
    out: dict[str, Any] = {}
    for key in results[0].metrics:
        out[key] = {m: float(np.mean([r.metrics[key][m] for r in results])) for m in ("O_head", "T_head")}
    diag_keys = sorted({k for r in results for k in r.diagnostics})
    out["_diagnostics"] = {
        k: float(np.nanmean([r.diagnostics.get(k, np.nan) for r in results])) for k in diag_keys
    } | {
        "abs_scale_rel_err": float(
            np.nanmean([abs(r.diagnostics.get("scale_rel_err", np.nan)) for r in results])
        )
    }
    gravity_med, prior_med = gravity_medians([r.diagnostics for r in results])
    out["_diagnostics"] |= {"gravity_err_deg_median": gravity_med, "level_prior_err_deg_median": prior_med}
    out["_per_sequence"] = {r.id: {**r.metrics, "_diagnostics": r.diagnostics} for r in results}
    out["_relations"] = relations(out)
    out["_beyond"] = fused_relations(out)
    out["_gravity"] = gravity_relations_of(gravity_med, prior_med)
    out["_meta"] = {
        "profile": profile,
        "data": f"{resolve(dataset_dir)}:{split}",
        "sequences": [r.id for r in results],
        "dropped": chosen.dropped,
        **git_state(),
        "seed": seed,
        "gravitynet": str(models.gravitynet.path),
        "headnet": str(models.headnet.path),
        "protocols": VARIANT_NAMES,
        "units": {"O_head": "unitless (Frobenius)", "T_head": "mm"},
        "fingerprint": fingerprint(
            {
                "slam": slam_config,
                "options": options or Stage1Options(),
                "max_sequences": max_sequences,
                "seed": seed,
            },
            [models.gravitynet.path, models.headnet.path],
            {"kind": "ares", "path": str(resolve(dataset_dir)), "split": split},
        ),
    }
    return out, results


def relations(metrics: dict[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """The paper's relations per variant: T_head(full) < T_head(SLAM+S) < T_head(SLAM) and
    O_head(full) < O_head(SLAM), each with the numbers and whether it holds."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for v in VARIANTS:
        if f"{v}/full" not in metrics:
            continue
        T = {r: metrics[f"{v}/{r}"]["T_head"] for r in ROWS}
        Oh = {r: metrics[f"{v}/{r}"]["O_head"] for r in ROWS}
        out[v] = {
            "T_head(full) < T_head(SLAM+S)": _relation(T["full"] < T["slam+S"], T["full"], T["slam+S"]),
            "T_head(SLAM+S) < T_head(SLAM)": _relation(T["slam+S"] < T["slam"], T["slam+S"], T["slam"]),
            "O_head(full) < O_head(SLAM)": _relation(Oh["full"] < Oh["slam"], Oh["full"], Oh["slam"]),
        }
    return out


def _relation(holds: bool, lhs: float, rhs: float) -> dict[str, Any]:
    """One checked relation as the metrics JSON records it."""
    return {"holds": holds, "lhs": lhs, "rhs": rhs}


def fused_relations(metrics: dict[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """Beyond the paper, per variant: the fused rotation at least as good on O_head as the better of SLAM's
    rotation and HeadNet's (the full model's), all three in the same world: SLAM's is the ``slam+S+G`` row
    (in ``official`` the same rotations as ``slam``; in ``gt_free`` the ``slam`` row sits on the level
    prior's gravity instead of GravityNet's, which would compare gravity estimates, not rotations)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for v in VARIANTS:
        if f"{v}/{FUSED_ROW}" not in metrics:
            continue
        best = min(metrics[f"{v}/slam+S+G"]["O_head"], metrics[f"{v}/full"]["O_head"])
        fused = metrics[f"{v}/{FUSED_ROW}"]["O_head"]
        out[v] = {
            "O_head(fused) <= min(O_head(SLAM+S+G), O_head(full))": _relation(fused <= best, fused, best)
        }
    return out


GRAVITY_MEDIAN_TARGET_DEG = 10.0
"""Issue 19's target for GravityNet on the ARES test sequences' real SLAM: median error at most this."""


def gravity_medians(per_sequence: list[dict[str, float]]) -> tuple[float, float]:
    """Median over sequences of GravityNet's and of the level-first-frame prior's error (degrees); sequences
    without a SLAM evaluation (no ``gravity_err_deg``) are left out; NaN, NaN when none is left."""
    pairs = [
        (d["gravity_err_deg"], d["level_prior_err_deg"])
        for d in per_sequence
        if np.isfinite(d.get("gravity_err_deg", np.nan)) and np.isfinite(d.get("level_prior_err_deg", np.nan))
    ]
    if not pairs:
        return float("nan"), float("nan")
    net, prior = (float(np.median(v)) for v in zip(*pairs, strict=True))
    return net, prior


def gravity_relations(per_sequence: list[dict[str, float]]) -> dict[str, dict[str, Any]]:
    """GravityNet's targets on real SLAM (issue 19 item 3), over the sequences' medians (a mean over 4
    sequences is one sequence's story: a track that starts lying down errs by ~90 degrees whatever reads
    it): the median error at most :data:`GRAVITY_MEDIAN_TARGET_DEG`, and below the median of the
    level-first-frame prior (the estimate that needs no model). With no sequence to measure, nothing is
    claimed (``holds`` False, NaN)."""
    return gravity_relations_of(*gravity_medians(per_sequence))


def gravity_relations_of(net: float, prior: float) -> dict[str, dict[str, Any]]:
    """:func:`gravity_relations` from the two medians."""
    return {
        f"median GravityNet error <= {GRAVITY_MEDIAN_TARGET_DEG:g} deg": _relation(
            bool(net <= GRAVITY_MEDIAN_TARGET_DEG), net, GRAVITY_MEDIAN_TARGET_DEG
        ),
        "median GravityNet error < median level-prior error": _relation(bool(net < prior), net, prior),
    }


def fused_markdown(metrics: dict[str, Any], variants: tuple[str, ...] = VARIANTS) -> str:
    """The fused-rotation row (not in the paper) beside the two rotations it chooses between, in its world
    (SLAM's: the ``slam+S+G`` row, see :func:`fused_relations`)."""
    share = metrics.get("_diagnostics", {}).get("fused_slam_share", float("nan"))
    rows = [
        (
            v,
            metrics[f"{v}/slam+S+G"]["O_head"],
            metrics[f"{v}/full"]["O_head"],
            metrics[f"{v}/{FUSED_ROW}"]["O_head"],
            metrics[f"{v}/{FUSED_ROW}"]["T_head"],
        )
        for v in variants
        if f"{v}/{FUSED_ROW}" in metrics
    ]
    table = markdown_table(
        ("protocol", "SLAM (+S+G) O_head", "HeadNet (full) O_head", "fused O_head", "fused T_head mm"), rows
    )
    return table + f"\n\nframe pairs whose rotation is SLAM's (mean over sequences): {share:.1%}"


def table4_markdown(metrics: dict[str, Any], variants: tuple[str, ...] = VARIANTS) -> str:
    """Table 4 (the ablation) beside the paper's ARES column, one block per protocol variant."""
    paper = PAPER["table4"]
    rows = []
    for v in variants:
        for r in ROWS:
            m = metrics[f"{v}/{r}"]
            p = paper[ROW_NAMES[r]]
            rows.append((v, ROW_NAMES[r], m["O_head"], m["T_head"], p["ARES/O_head"], p["ARES/T_head"]))
    return markdown_table(
        (
            "protocol",
            "row",
            "O_head (ours)",
            "T_head mm (ours)",
            "O_head (paper ARES)",
            "T_head mm (paper ARES)",
        ),
        rows,
    )


def table2_markdown(metrics: dict[str, Any], variants: tuple[str, ...] = VARIANTS) -> str:
    """Table 2 (SLAM vs ours) beside the paper's ARES row, one line per protocol variant."""
    p = PAPER["table2"]
    rows = [
        (
            v,
            metrics[f"{v}/slam"]["O_head"],
            metrics[f"{v}/slam"]["T_head"],
            metrics[f"{v}/full"]["O_head"],
            metrics[f"{v}/full"]["T_head"],
        )
        for v in variants
    ]
    rows.append(
        (
            "paper (ARES, DROID-SLAM)",
            p["DROID-SLAM"]["ARES/O_head"],
            p["DROID-SLAM"]["ARES/T_head"],
            p["EgoEgo"]["ARES/O_head"],
            p["EgoEgo"]["ARES/T_head"],
        )
    )
    return markdown_table(
        ("protocol", "SLAM O_head", "SLAM T_head mm", "ours O_head", "ours T_head mm"), rows
    )


def relations_markdown(metrics: dict[str, Any]) -> str:
    rel = metrics.get("_relations") or relations(metrics)
    rows = [
        (v, name, f"{r['lhs']:.3f} vs {r['rhs']:.3f}", "holds" if r["holds"] else "does NOT hold")
        for v, rs in rel.items()
        for name, r in rs.items()
    ]
    return markdown_table(("protocol", "relation (paper)", "ours", "verdict"), rows)


# --- GravityNet ------------------------------------------------------------------------------------------
def gravity_errors_simulated(
    model,
    clips: list[MotionClip],
    seeds: int = 10,
    slam: SimulatedSlamConfig | None = None,
    modes: tuple[str, ...] = GRAVITY_MODES,
) -> dict[str, Any]:
    """Angular error (degrees) of GravityNet's up vector on held-out clips through simulated SLAM (whole
    clips, ``seeds`` random gauges each), per inference mode, beside two GT-free priors: the level first
    camera, and the mean head up axis (the head held upright on average)."""
    cfg = slam or SimulatedSlamConfig(scale_range=(0.1, 10.0))
    net: dict[str, list[float]] = {m: [] for m in modes}
    level, head_up = [], []
    for clip in clips:
        T = camera_poses(clip.joints, clip.rotations)
        T[:, :3, :3] = orthonormalize(T[:, :3, :3])
        for s in range(seeds):
            res = SimulatedSlam(cfg).run_from_poses(T, seed=s)
            assert res.true_gauge is not None
            up = up_in_slam(res.true_gauge)
            Ts = res.T_slam_cam
            R_head = Ts[:, :3, :3] @ np.asarray(R_HEAD_CAM).T
            for m in modes:
                net[m].append(angle_deg(model.predict_up(R_head, Ts[:, :3, 3], mode=m), up))
            level.append(angle_deg(level_prior_up(Ts), up))
            head_up.append(angle_deg((R_head @ np.array([0.0, 1.0, 0.0])).mean(0), up))
    out: dict[str, Any] = {f"gravitynet_{m}_deg": float(np.mean(v)) for m, v in net.items()}
    out |= {f"gravitynet_{m}_median_deg": float(np.median(v)) for m, v in net.items()}
    return out | {
        "level_prior_deg": float(np.mean(level)),
        "head_up_prior_deg": float(np.mean(head_up)),
        "tracks": len(level),
        "clips": [c.name for c in clips],
    }


def gravity_errors_real(
    dataset_dir: str | Path,
    model,
    split: str = "test",
    max_sequences: int | None = None,
    slam_config: ColmapConfig | None = None,
    modes: tuple[str, ...] = GRAVITY_MODES,
) -> list[dict[str, Any]]:
    """GravityNet's angular error on real pycolmap SLAM of ARES sequences (the honest number): the true
    up in the SLAM frame comes from the best constant rotation between SLAM's and the true camera
    orientations (``SlamEvaluation.rotation_offset``; the Sim(3) fit on positions can be tens of degrees off
    about a nearly straight path)."""
    out = []
    for row in split_rows(dataset_dir, split, max_sequences):
        run = sequence_slam(dataset_dir, row, slam_config)
        if run.evaluation is None:
            continue
        res = run.result
        main = res.segment == res.main_segment.index
        T = res.T_slam_cam[main]
        R_head = T[:, :3, :3] @ np.asarray(R_HEAD_CAM).T
        up_true = run.evaluation.true_up
        out.append(
            {
                "sequence": row["id"],
                "frames": int(main.sum()),
                **{
                    f"gravitynet_{m}_deg": angle_deg(model.predict_up(R_head, T[:, :3, 3], mode=m), up_true)
                    for m in modes
                },
                "level_prior_deg": angle_deg(level_prior_up(T), up_true),
                "head_up_prior_deg": angle_deg((R_head @ np.array([0.0, 1.0, 0.0])).mean(0), up_true),
                "slam_units_per_metre": 1.0 / run.evaluation.metrics.scale,
            }
        )
    return out


def evaluate_stage1_command(
    dataset: Path | None = None,
    out: Path = Path("outputs/stage1_metrics.json"),
    split: str = "test",
    max_sequences: int | None = None,
    gravitynet: Path | None = None,
    headnet: Path | None = None,
    gravity_mode: GravityMode = "first",
    profile: Literal["tiny", "full"] = "tiny",
    progress: bool = True,
) -> int:
    """Tables 2 and 4 (head pose: SLAM, +S, +S+G, full) on an ARES split for both protocols (official:
    GT first pose and yaw, as the release; gt_free: no ground truth; gt_free after an oracle yaw), beside
    the paper's numbers, with the paper's relations checked.

    Args:
        dataset: ARES dataset folder (default: ARES-tiny, built in the shared cache if missing).
        out: Metrics JSON (per row and protocol, diagnostics, per sequence, relations, provenance).
        split: Which sequences (test = the unseen rooms).
        max_sequences: At most this many (longest first).
        gravitynet: GravityNet run folder (default: the profile's cached run, trained if missing).
        headnet: HeadNet run folder (default: the profile's cached run, trained if missing).
        gravity_mode: GravityNet on the first 121 SLAM poses (official), averaged over windows, or over
            windows read forwards and backwards (ensemble).
        profile: Recorded in the metrics' _meta; picks the default runs.
        progress: Show progress bars.
    """
    from egoego_lib.atomic import write_json_atomic
    from egoego_lib.pipeline.stage1 import default_models
    from egoego_lib.train.config import STAGE1_EVAL

    folder = resolve(dataset) if dataset is not None else STAGE1_EVAL.ensure(progress=progress)
    if profile == "full" and (gravitynet is None or headnet is None):
        print("error: the full profile needs --gravitynet and --headnet run folders", file=sys.stderr)
        return 2
    if not (folder / "manifest.jsonl").is_file():  # before the models (trained on first use)
        raise UserError(
            f"--dataset {folder}: not an ARES dataset (no manifest.jsonl)",
            "give a folder written by egoego synth",
        )
    models = default_models(gravitynet, headnet)
    metrics, _ = evaluate_stage1(
        folder,
        models,
        split,
        max_sequences,
        options=Stage1Options(gravity_mode=gravity_mode),
        profile=profile,
        progress=progress,
    )
    write_json_atomic(resolve(out), metrics)
    print("Table 4\n" + table4_markdown(metrics) + "\n\nTable 2\n" + table2_markdown(metrics))
    print("\nRelations\n" + relations_markdown(metrics))
    return 0


__all__ = [
    "VARIANTS",
    "VARIANT_NAMES",
    "SequenceResult",
    "evaluate_sequence",
    "evaluate_stage1",
    "evaluate_stage1_command",
    "gravity_errors_real",
    "gravity_errors_simulated",
    "relations",
    "relations_markdown",
    "sequence_slam",
    "split_rows",
    "table2_markdown",
    "table4_markdown",
]
