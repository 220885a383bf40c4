"""The full pipeline on an ARES split: the paper's Table 1 (EgoEgo vs the video baselines PoseReg and
Kinpoly-OF, egocentric video -> full body) and Table 5 (EgoEgo vs EgoEgo with the ground-truth head), for
both protocols, with the paper's relations as booleans.

Per test sequence (ground truth = its ``motion.npz``, the native clip):

* ``<protocol>/EgoEgo``: stage 1's hybrid head track (row ``full`` of
  :func:`egoego_lib.pipeline.stage1.hybrid_tracks`, through :func:`egoego_lib.eval.stage1.evaluate_sequence`,
  so SLAM runs and flow features come from the shared per-sequence cache) -> stage 2
  (:class:`~egoego_lib.pipeline.stage2.Stage2Predictor`, DDIM-50 by default, sliding windows);
* ``gt_head/EgoEgo``: stage 2 on the ground-truth head track (Table 5's "EgoEgo w/ GT"), protocol-free;
* ``<protocol>/PoseReg``, ``<protocol>/Kinpoly-OF``: the video baselines on the sequence's flow features
  (:mod:`egoego_lib.pipeline.video_baselines`).

Protocols (:data:`PROTOCOLS`):

* ``official``: EgoEgo's head track uses the release's test-time ground truth (first head pose, the GT yaw
  of the GravityNet-aligned path); the baselines start from the ground-truth first frame (root x, y and
  heading; Kinpoly-OF's rollout from the GT first body, as Kinpoly's evaluation);
* ``gt_free``: no ground truth. EgoEgo: the GravityNet world, first head facing -y at the height prior;
  the baselines: from the origin facing -y, Kinpoly-OF from its training-mean body.

Frames: every method is scored on the frames of SLAM's main segment (where stage 1 has a track; the
baselines predict the whole sequence and are cut to the same frames). Metrics: :func:`egoego_lib.eval.
metrics.evaluate_motion` per sequence (official preprocessing: each motion's own frame-0 head x, y zeroed;
O_head / T_head from the predicted body's head joint 15), the mean over the ``samples`` draws (single-sample
numbers), then the mean over sequences. The sequences are stage 1's (:func:`~egoego_lib.eval.stage1.
sequence_set`): one where SLAM fails is dropped for every method of Tables 1, 2, 4 and 5 and listed with the
reason in ``_meta["dropped"]`` (the paper skips SLAM-failed sequences too).

Metrics JSON (DESIGN.md): ``{"<protocol>/<method>": {O_head, T_head, MPJPE, Accel, FS, ...}, ...,
"gt_head/EgoEgo": {...}, "_per_sequence", "_stage1", "_relations", "_meta"}``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from egoego_lib.errors import UserError
from egoego_lib.eval.fingerprint import fingerprint
from egoego_lib.eval.metrics import PAPER_METRICS, evaluate_motion
from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage1 import evaluate_sequence, relations_markdown, sequence_set
from egoego_lib.eval.stage2 import sampler_label
from egoego_lib.models import SamplerConfig
from egoego_lib.paths import resolve
from egoego_lib.pipeline.guidance import ContactGuidance
from egoego_lib.pipeline.stage1 import Stage1Models, Stage1Options
from egoego_lib.pipeline.stage2 import BodySamples, Stage2Options, Stage2Predictor, head_of
from egoego_lib.pipeline.video_baselines import StartPose, VideoBaselinePredictor
from egoego_lib.progress import tqdm
from egoego_lib.slam.base import SlamError
from egoego_lib.slam.colmap import ColmapConfig
from egoego_lib.synth.sequence import load_sequence
from egoego_lib.train.checkpoint import CheckpointError, LoadedRun, load_run
from egoego_lib.train.config import DataConfig
from egoego_lib.train.data import source_paths
from egoego_lib.train.head_data import sequence_features
from egoego_lib.train.provenance import git_state

PipelineProtocol = Literal["official", "gt_free"]
PROTOCOLS: tuple[PipelineProtocol, ...] = ("official", "gt_free")
METHODS: tuple[str, ...] = ("EgoEgo", "PoseReg", "Kinpoly-OF")
"""Table 1's methods (the keys' method part)."""
BASELINES: tuple[str, ...] = ("PoseReg", "Kinpoly-OF")
GT_HEAD = "gt_head/EgoEgo"
"""Table 5's "EgoEgo w/ GT" (stage 2 on the ground-truth head)."""
TABLE5_METRICS: tuple[str, ...] = ("O_head", "T_head", "MPJPE")
"""Where the paper's Table 5 has EgoEgo w/ GT better on ARES (not Accel, FS)."""
PROTOCOL_NAMES: dict[str, str] = {
    "official": (
        "official: EgoEgo's head track with the release's test-time GT (first head pose, GT yaw of the "
        "GravityNet-aligned path); PoseReg / Kinpoly-OF integrated from the GT first-frame root x, y and "
        "heading, Kinpoly-OF rolled out from the GT first-frame body (Kinpoly's evaluation)"
    ),
    "gt_free": (
        "gt_free: no ground truth; EgoEgo's GT-free hybrid (GravityNet world, first head facing -y at "
        "HeadNet's height prior); PoseReg / Kinpoly-OF from the origin facing -y, Kinpoly-OF from its "
        "training-mean body (both regress the root height of every frame)"
    ),
    "gt_head": "gt_head: EgoEgo's stage 2 on the ground-truth head track (Table 5's EgoEgo w/ GT)",
}


@dataclass(frozen=True, eq=False)
class PipelineModels:
    """Every trained part the evaluation uses (EMA weights, eval mode)."""

    stage1: Stage1Models
    diffusion: LoadedRun
    posereg: LoadedRun
    kinpoly_of: LoadedRun

    @classmethod
    def load(
        cls,
        gravitynet: str | Path | None = None,
        headnet: str | Path | None = None,
        diffusion: str | Path | None = None,
        posereg: str | Path | None = None,
        kinpoly_of: str | Path | None = None,
        representation: Literal["head_relative", "official"] | None = None,
    ) -> PipelineModels:
        """The given runs (:func:`~egoego_lib.pipeline.registry.resolve_run`: a folder, ``default`` or
        ``tiny``), or the tiny-profile runs from the run cache (trained on first use). The tiny diffusion
        run here (None or ``tiny``) is :func:`~egoego_lib.train.config.video_stage2_config`'s: trained
        without the motions of ARES-tiny's test sequences, unlike ``egoego infer``'s tiny default."""
        from egoego_lib.pipeline.registry import resolve_run
        from egoego_lib.pipeline.stage1 import default_models

        def run(path: str | Path | None, kind: str) -> LoadedRun:
            loaded = load_run(resolve_run(path, kind)[0])
            if loaded.config.kind != kind:
                raise CheckpointError(f"{loaded.path}: a {loaded.config.kind} run, not a {kind} run")
            return loaded

        if diffusion is None or str(diffusion) == "tiny":
            from egoego_lib.train.command import cached_run
            from egoego_lib.train.config import video_stage2_config

            diffusion = cached_run(video_stage2_config("tiny", representation))
        return cls(
            default_models(gravitynet, headnet),
            run(diffusion, "diffusion"),
            run(posereg, "posereg"),
            run(kinpoly_of, "kinpoly_of"),
        )

    def runs(self) -> dict[str, LoadedRun]:
        return {
            "gravitynet": self.stage1.gravitynet,
            "headnet": self.stage1.headnet,
            "diffusion": self.diffusion,
            "posereg": self.posereg,
            "kinpoly_of": self.kinpoly_of,
        }


Stage2Protocol = Literal["workbook", "release"]
STAGE2_PROTOCOLS: dict[str, str] = {
    "workbook": "this workbook's stage 2 (the profile's representation, DDIM, prefix + cross-fade, foot lock)",
    "release": (
        "the release's stage 2 end to end: its representation, DDPM-1000, windows of 120 with a prefix of "
        "10 re-canonicalized frames written after every step, stride 110, no cross-fade, no foot lock"
    ),
}


def release_stage2_options() -> Stage2Options:
    """The release's stage-2 sampling (``p_sample_loop_sliding_window_w_canonical``, reference section 5):
    ancestral DDPM over all 1000 steps, overlap 10 written back clean after every step, stride 110."""
    return Stage2Options(
        sampler=SamplerConfig(method="ddpm", prefix="clean"),
        window=120,
        overlap=10,
        blend=0,
        joints="fk",
        foot_lock="off",
        contact_guidance=ContactGuidance(strength=0.0),
    )


def stage2_label(options: Stage2Options, representation: str, timesteps: int = 1000) -> str:
    """One line saying which stage 2 produced the numbers (printed above Tables 1 and 5); ``timesteps``:
    the model's diffusion steps (DDPM takes them all)."""
    s = options.sampler
    sampler = sampler_label(s, timesteps)
    release = options == release_stage2_options() and representation == "official" and timesteps == 1000
    return (
        f"{sampler}, {representation} representation, window {options.window}, prefix {options.overlap}"
        f" ({s.prefix}), cross-fade {options.blend}, stride {options.stride}, foot lock {options.foot_lock}"
        + (
            f", contact guidance {options.contact_guidance.strength:g}"
            if representation != "official"
            else ""
        )
        + (" = the release's stage 2" if release else "")
    )


@dataclass(frozen=True)
class PipelineEvalConfig:
    """What the evaluation runs besides the models."""

    samples: int = 1
    """Stage-2 draws per sequence and head track (the numbers are the mean over draws: single-sample)."""
    stage2: Stage2Options = field(default_factory=Stage2Options)
    """Stage 2's sampler and sliding windows (default DDIM-50)."""
    stage1: Stage1Options = field(default_factory=Stage1Options)
    """How stage 1's evidence is gathered (GravityNet mode, height prior)."""
    slam: ColmapConfig | None = None
    """SLAM settings (None: the defaults, whose results the shared cache holds)."""
    seed: int = 0
    """Seed of the stage-2 draws (sequence k uses seed + k)."""


@dataclass(frozen=True, eq=False)
class PipelineSequenceResult:
    """One test sequence: the frames scored, every method's numbers and the stage-1 head tracks'."""

    id: str
    frames: np.ndarray
    """(F,) indices of the frames scored (SLAM's main segment)."""
    metrics: dict[str, dict[str, float]]
    """``<protocol>/<method>`` and ``gt_head/EgoEgo`` -> metrics."""
    stage1: dict[str, dict[str, float]]
    """The head tracks before stage 2: ``<protocol>/full`` -> {O_head, T_head}."""
    bodies: dict[str, BodySamples] = field(default_factory=dict)
    """The predicted motions on ``frames`` (for plots / the study)."""


def _scored(samples: BodySamples, gt_joints: np.ndarray, gt_rot: np.ndarray) -> dict[str, float]:
    rows = [
        evaluate_motion(samples.joints[i], samples.rotations[i], gt_joints, gt_rot)
        for i in range(samples.num_samples)
    ]
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}


def evaluate_pipeline_sequence(
    dataset_dir: str | Path,
    row: dict[str, Any],
    models: PipelineModels,
    config: PipelineEvalConfig = PipelineEvalConfig(),
    seed: int = 0,
) -> PipelineSequenceResult:
    """Every method and protocol on one sequence (module docstring); raises SlamError if SLAM fails."""
    folder = resolve(dataset_dir)
    s1 = evaluate_sequence(folder, row, models.stage1, config.slam, config.stage1)
    frames = s1.tracks["official"]["full"].frames
    if len(frames) < 4 or not np.all(np.diff(frames) == 1):
        raise SlamError(
            f"{row['id']}: SLAM's main segment has {len(frames)} frames; the metrics need 4 in a row"
        )
    motion = load_sequence(folder / row["path"]).motion
    gt_j, gt_R = motion.joints.astype(np.float64), motion.rotations.astype(np.float64)
    stage2 = Stage2Predictor(models.diffusion, config.stage2)
    n = config.samples
    bodies: dict[str, BodySamples] = {}
    for protocol in PROTOCOLS:
        track = s1.tracks[protocol]["full"]
        bodies[f"{protocol}/EgoEgo"] = stage2.predict(track.p, track.R, n, seed)
    p_head, R_head = head_of(motion)
    bodies[GT_HEAD] = stage2.predict(p_head[frames], R_head[frames], n, seed)
    starts = {"official": StartPose.from_motion(gt_j, gt_R), "gt_free": StartPose.canonical()}
    for run in (models.posereg, models.kinpoly_of):
        vb = VideoBaselinePredictor(run)
        feats = sequence_features(folder, row["id"], vb.features)
        for protocol in PROTOCOLS:
            body = vb.predict(feats, starts[protocol])
            bodies[f"{protocol}/{vb.method}"] = BodySamples(
                body.joints[:, frames], body.rotations[:, frames], body.method
            )
    metrics = {k: _scored(b, gt_j[frames], gt_R[frames]) for k, b in bodies.items()}
    head = {f"{p}/full": s1.metrics[f"{p}/full"] for p in PROTOCOLS}
    return PipelineSequenceResult(row["id"], frames, metrics, head, bodies)


def evaluate_pipeline(
    dataset_dir: str | Path,
    models: PipelineModels | None = None,
    config: PipelineEvalConfig = PipelineEvalConfig(),
    split: str = "test",
    max_sequences: int | None = None,
    profile: str = "tiny",
    progress: bool = True,
) -> dict[str, Any]:
    """Tables 1 and 5 on a split of an ARES dataset: the metrics JSON (module docstring). ``models`` None:
    the tiny-profile runs (trained on first use)."""
    t0 = time.perf_counter()
    models = models or PipelineModels.load()
    chosen = sequence_set(dataset_dir, split, max_sequences, config.slam)  # the same set as stage 1's
    rows, skipped = chosen.rows, chosen.dropped
    results = [
        evaluate_pipeline_sequence(dataset_dir, row, models, config, config.seed + k)
        for k, row in enumerate(tqdm(rows, desc="pipeline eval", disable=not progress, leave=False))
    ]
    out: dict[str, Any] = {}
    for key in results[0].metrics:
        names = results[0].metrics[key]
        out[key] = {m: float(np.mean([r.metrics[key][m] for r in results])) for m in names}
    out["_stage1"] = {
        key: {m: float(np.mean([r.stage1[key][m] for r in results])) for m in ("O_head", "T_head")}
        for key in results[0].stage1
    }
    out["_per_sequence"] = {
        r.id: {**r.metrics, "_stage1": r.stage1, "_frames": [int(r.frames[0]), int(r.frames[-1]) + 1]}
        for r in results
    }
    out["_relations"] = relations(out)
    out["_meta"] = _meta(dataset_dir, split, models, config, results, rows, skipped, profile, max_sequences)
    out["_meta"]["seconds"] = round(time.perf_counter() - t0, 1)
    return out


def _meta(
    dataset_dir, split, models, config, results, rows, skipped, profile, max_sequences
) -> dict[str, Any]:
    sampler = config.stage2.sampler
    timesteps = getattr(getattr(models.diffusion.config.model, "diffusion", None), "timesteps", 1000)
    runs = {
        kind: {
            "run": str(r.path),
            "step": r.step,
            "config": r.config.fingerprint(),
            "profile": r.config.profile,
            "held_out": list(getattr(r.config.data, "exclude", ())),
        }
        for kind, r in models.runs().items()
    }
    data = models.diffusion.config.data
    seen: list[str] = []
    if isinstance(data, DataConfig) and data.sources:
        trained = {p.stem for p in source_paths(data)}
        seen = sorted(
            {Path(r["source_clip"]).stem for r in rows if r["id"] in {x.id for x in results}} & trained
        )
    return {
        "profile": profile,
        "data": f"{resolve(dataset_dir)}:{split}",
        "sequences": [r.id for r in results],
        "dropped": skipped,
        **git_state(),
        "seed": config.seed,
        "samples": config.samples,
        "sampler": sampler_label(sampler, timesteps),
        "runs": runs,
        "protocols": PROTOCOL_NAMES,
        "frames": (
            "every method on the frames of SLAM's main segment (stage 1's track); per sequence "
            "evaluate_motion (each motion's frame-0 head x, y zeroed), mean over draws, then over sequences"
        ),
        "stage2_trained_on_test_motions": seen,
        "stage2": stage2_label(config.stage2, getattr(data, "representation", "unknown"), timesteps),
        "fingerprint": fingerprint(
            {"config": config, "max_sequences": max_sequences},
            [r.path for r in models.runs().values()],
            {"kind": "ares", "path": str(resolve(dataset_dir)), "split": split},
        ),
        "units": {
            "O_head": "unitless (Frobenius)",
            "T_head": "mm",
            "MPJPE": "mm",
            "Accel": "mm/frame^2",
            "FS": "mm",
        },
    }


def _relation(lhs: float, rhs: float, table: int) -> dict[str, Any]:
    return {"table": table, "holds": bool(lhs < rhs), "lhs": lhs, "rhs": rhs}


def relations(metrics: dict[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """The paper's relations per protocol (lower is better everywhere): Table 1, EgoEgo below each
    baseline on each of the five metrics; Table 5, EgoEgo w/ GT head below EgoEgo on O_head, T_head, MPJPE.
    Each: ``{"table", "holds", "lhs", "rhs"}``."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for p in PROTOCOLS:
        if f"{p}/EgoEgo" not in metrics:
            continue
        ego = metrics[f"{p}/EgoEgo"]
        rel: dict[str, dict[str, Any]] = {}
        for b in BASELINES:
            for m in PAPER_METRICS:
                rel[f"{m}(EgoEgo) < {m}({b})"] = _relation(ego[m], metrics[f"{p}/{b}"][m], 1)
        if GT_HEAD in metrics:
            for m in TABLE5_METRICS:
                rel[f"{m}(EgoEgo w/ GT head) < {m}(EgoEgo)"] = _relation(metrics[GT_HEAD][m], ego[m], 5)
        out[p] = rel
    return out


def _paper_row(table: str, names: tuple[str, ...]) -> list[float] | None:
    """The paper's ARES numbers of a method if :mod:`egoego_lib.eval.paper_numbers` has them."""
    t = PAPER.get(table, {})
    for name in names:
        row = t.get(name)
        if row is not None:
            vals = [row.get(m, row.get(f"ARES/{m}")) for m in PAPER_METRICS]
            if all(v is not None for v in vals):
                return [float(v) for v in vals]  # type: ignore[arg-type]
    return None


def pipeline_markdown(metrics: dict[str, Any]) -> str:
    """Tables 1 and 5 as measured (one row per protocol and method), the paper's ARES rows where known."""
    rows: list[list[Any]] = []
    for p in PROTOCOLS:
        rows += [
            [p, m, *[metrics[f"{p}/{m}"][k] for k in PAPER_METRICS]] for m in METHODS if f"{p}/{m}" in metrics
        ]
    if GT_HEAD in metrics:
        rows.append(["gt_head", "EgoEgo w/ GT head", *[metrics[GT_HEAD][k] for k in PAPER_METRICS]])
    for label, table, names in (
        ("PoseReg", "table1", ("PoseReg",)),
        ("Kinpoly-OF", "table1", ("Kinpoly-OF",)),
        ("EgoEgo", "table1", ("EgoEgo",)),
        ("EgoEgo w/ GT head", "table5", ("EgoEgo w/ GT", "EgoEgo w/ GT head", "EE w/ GT")),
    ):
        paper = _paper_row(table, names)
        if paper is not None:
            rows.append(["paper (ARES)", label, *paper])
    return markdown_table(("protocol", "method", *PAPER_METRICS), rows)


def evaluate_pipeline_command(
    dataset: Path | None = None,
    json: Path = Path("outputs/tiny/pipeline_metrics.json"),
    split: str = "test",
    samples: int = 1,
    max_sequences: int | None = None,
    diffusion: Path | None = None,
    posereg: Path | None = None,
    kinpoly_of: Path | None = None,
    gravitynet: Path | None = None,
    headnet: Path | None = None,
    sampler: Literal["ddpm", "ddim"] = "ddim",
    steps: int = 50,
    stage2: Stage2Protocol = "workbook",
    seed: int = 0,
    profile: Literal["tiny", "full"] = "tiny",
    progress: bool = True,
) -> int:
    """Tables 1 and 5 (egocentric video -> full body): EgoEgo (stage 1 + stage 2), EgoEgo with the
    ground-truth head, and the video baselines PoseReg and Kinpoly-OF on an ARES split, for both protocols
    (official: the release's / Kinpoly's test-time ground truth of the first frame; gt_free: none), with the
    paper's relations checked. Scored on the frames SLAM covers.

    Args:
        dataset: ARES dataset folder (default: ARES-tiny, built in the shared cache if missing).
        json: Output metrics JSON (per protocol and method, per sequence, stage-1 head tracks, relations,
            provenance).
        split: Which sequences (test = the unseen rooms).
        samples: Stage-2 draws per head track (numbers are the mean over draws; the release draws one).
        max_sequences: At most this many (longest first).
        diffusion: Stage-2 diffusion run folder (default: the tiny-profile run, trained if missing).
        posereg: PoseReg run folder (default: the tiny-profile run, trained if missing).
        kinpoly_of: Kinpoly-OF run folder (default: the tiny-profile run, trained if missing).
        gravitynet: GravityNet run folder (default: the tiny-profile run, trained if missing).
        headnet: HeadNet run folder (default: the tiny-profile run, trained if missing).
        sampler: ddpm (every step, the paper) or ddim.
        steps: DDIM steps.
        stage2: ``workbook`` (the sampler above, prefix + cross-fade, the profile's representation) or
            ``release`` (the release's stage 2 end to end: DDPM-1000, its stitching with stride 110 and a
            re-canonicalized prefix, the ``official`` representation; ``--sampler``/``--steps`` ignored).
            The metrics' ``_meta.stage2`` says which.
        seed: Seed of the stage-2 draws.
        profile: Recorded in the metrics' _meta; picks the default runs.
        progress: Show progress bars.
    """
    from egoego_lib.atomic import write_json_atomic
    from egoego_lib.train.config import STAGE1_EVAL

    given = (diffusion, posereg, kinpoly_of, gravitynet, headnet)
    if profile == "full" and any(r is None for r in given):
        print(
            "error: the full profile needs --diffusion, --posereg, --kinpoly-of, --gravitynet and --headnet",
            file=sys.stderr,
        )
        return 2
    folder = resolve(dataset) if dataset is not None else STAGE1_EVAL.ensure(progress=progress)
    if not (folder / "manifest.jsonl").is_file():  # before the models (trained on first use)
        raise UserError(
            f"--dataset {folder}: not an ARES dataset (no manifest.jsonl)",
            "give a folder written by egoego synth",
        )
    release = stage2 == "release"
    models = PipelineModels.load(
        gravitynet, headnet, diffusion, posereg, kinpoly_of, "official" if release else None
    )
    options = (
        release_stage2_options()
        if release
        else Stage2Options(sampler=SamplerConfig(method=sampler, steps=steps))
    )
    config = PipelineEvalConfig(samples=samples, stage2=options, seed=seed)
    metrics = evaluate_pipeline(folder, models, config, split, max_sequences, profile, progress)
    write_json_atomic(resolve(json), metrics)
    print("Tables 1 and 5 (full body from egocentric video)\n" + pipeline_markdown(metrics))
    print("\nRelations\n" + relations_markdown(metrics))
    seen = metrics["_meta"]["stage2_trained_on_test_motions"]
    if seen:
        print(f"\nnote: the stage-2 run trained on the clips of these test motions: {seen}")
    return 0


__all__ = [
    "BASELINES",
    "GT_HEAD",
    "METHODS",
    "PROTOCOLS",
    "PROTOCOL_NAMES",
    "STAGE2_PROTOCOLS",
    "PipelineEvalConfig",
    "PipelineModels",
    "PipelineSequenceResult",
    "evaluate_pipeline",
    "evaluate_pipeline_command",
    "evaluate_pipeline_sequence",
    "pipeline_markdown",
    "relations",
    "release_stage2_options",
    "stage2_label",
]
