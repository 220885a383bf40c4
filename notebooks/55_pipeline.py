# ---
# jupyter:
#   egoego:
#     figures:
#     - ego_frames
#     - video_baselines_training
#     - head_track
#     - fig5_filmstrip
#     - errors_over_time
#   jupytext:
#     cell_metadata_filter: tags,-all
#     formats: ipynb,py:percent
#     notebook_metadata_filter: egoego,kernelspec,jupytext
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.7
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 55 · From a video to a body: the whole pipeline (Fig. 5, Tables 1 and 5)
#
# Notebooks 20 to 40 turned an egocentric video into a head track (stage 1); notebook 50 turned a head
# track into a full body (stage 2). Here the two stages meet, and for the first time in the workbook a
# body is generated **from a video**: one unseen-room test sequence of ARES-tiny goes through
# `infer_video` (what `egoego infer VIDEO --out DIR` runs), and its body is compared, frame by frame,
# with the ground truth and with the paper's two video baselines (the paper's Fig. 5).
#
# Why the head in the middle: EgoEgo never needs a video paired with a full-body capture. Stage 1 learns
# from videos and head poses only, stage 2 from motion capture only; the head trajectory is what both
# sides share. The baselines of the paper's Table 1, **PoseReg** and **Kinpoly-OF**, go from video to
# body in one model and so need paired video + body to train: ARES gives that (synthetic bodies rendered
# into rooms), and they are introduced and trained here. The last section runs the end-to-end evaluation
# behind **Tables 1 and 5** on every test sequence and writes `pipeline_metrics.json`, which notebook 60
# puts beside the paper's other tables.

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.atomic import write_json_atomic
from egoego_lib.conventions import FPS, HEAD
from egoego_lib.eval.metrics import PAPER_METRICS, zero_initial_head_xy
from egoego_lib.eval.pipeline import (
    BASELINES,
    GT_HEAD,
    PipelineEvalConfig,
    PipelineModels,
    evaluate_pipeline,
    evaluate_pipeline_sequence,
    release_stage2_options,
)
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.results import PIPELINE_JSON, pipeline_results, pipeline_upstream
from egoego_lib.eval.stage1 import evaluate_sequence, sequence_set
from egoego_lib.eval.tables import render_table, table_notes
from egoego_lib.infer import InferOptions, infer_video
from egoego_lib.models import num_parameters
from egoego_lib.paths import resolve
from egoego_lib.synth.cache import slam_cache_dir
from egoego_lib.synth.sequence import load_sequence
from egoego_lib.train import cached_run
from egoego_lib.train.config import STAGE1_EVAL, default_config, video_stage2_config
from egoego_lib.train.head_data import training_rows
from egoego_lib.viz import plot_trajectories
from egoego_lib.viz.compare import frame_strip, per_frame_errors, skeleton_filmstrip
from egoego_lib.workbook import Figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/55_pipeline"
dataset_dir = ""  # ARES dataset ("": ARES-tiny from the shared cache, the one notebooks 10-40 use)
sequence = 0  # which test sequence the figures show (0: the longest; 0-3 on ARES-tiny)
protocol = "official"  # the figures' protocol: "official" (GT first head pose and heading) or "gt_free"
infer_samples = 3  # bodies infer_video draws for the shown sequence
samples = 1  # stage-2 draws per sequence in Tables 1 and 5 (their numbers are single-sample means)
stage2_protocol = "workbook"  # Tables 1, 5: "workbook" (DDIM-50) or "release" (DDPM-1000: slow on a CPU)
frames_shown = 5  # time steps of the filmstrips
seed = 0
gravitynet_run = ""  # trained runs to use ("": the profile's cached runs, trained on first use)
headnet_run = ""
diffusion_run = ""  # "": the stage-2 model trained without the motions of ARES-tiny's test sequences
posereg_run = ""
kinpoly_of_run = ""

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
out.mkdir(parents=True, exist_ok=True)
if protocol not in ("official", "gt_free"):
    raise ValueError(f"protocol must be 'official' or 'gt_free', got {protocol!r}")
if stage2_protocol not in ("workbook", "release"):
    raise ValueError(f"stage2_protocol must be 'workbook' or 'release', got {stage2_protocol!r}")
release = stage2_protocol == "release"
folder = resolve(dataset_dir) if dataset_dir else STAGE1_EVAL.ensure()
chosen = sequence_set(folder, "test")  # the test sequences of Tables 1, 2, 4 and 5 (SLAM from the cache)
if not 0 <= sequence < len(chosen.rows):
    raise ValueError(f"sequence must be 0 .. {len(chosen.rows) - 1} (the test sequences: {chosen.ids})")
row = chosen.rows[sequence]
seq = load_sequence(folder / row["path"])
print(f"{len(chosen.rows)} test sequences: {', '.join(chosen.ids)}; dropped: {chosen.dropped or 'none'}")
print(
    f"shown: {row['id']}, {row['frames']} frames ({row['frames'] / FPS:.1f} s), motion {row['source_clip']}"
)

# %% [markdown]
# ## 1. The input: what the head camera sees
#
# A few frames of the sequence's egocentric video (the camera sits on the head of a body that performs a
# motion-capture clip in a procedural room it has never been trained in). This video, and the camera's
# intrinsics, are all that `infer_video` gets; the body that made it is the ground truth we compare with.

# %%
video = seq.frames()  # (T, H, W, 3) RGB, decoded from the sequence's video.mp4
strip = np.linspace(0, len(video) - 1, 6).round().astype(int)
figs.show(frame_strip(video, list(strip)), "ego_frames")
print(f"{video.shape[2]} x {video.shape[1]} px, {len(video)} frames at {FPS:.0f} fps")

# %% [markdown]
# ## 2. The models, and the two video baselines
#
# EgoEgo's parts were trained in the notebooks before: GravityNet (30, on motion capture), HeadNet (40, on
# ARES videos with their head poses) and the stage-2 diffusion model (50, on motion capture). The stage-2
# model used here is notebook 50's configuration with every clip that an ARES-tiny test sequence shows left
# out of training, so no method below has seen a test motion.
#
# The paper's Table 1 compares EgoEgo with two methods that go from video to body directly:
#
# * **PoseReg** (Yuan and Kitani): per frame pair, the optical-flow features go through a linear layer, a
#   causal LSTM and an MLP to the body's pose and its root velocity; it never sees a pose as input.
# * **Kinpoly-OF** (Luo et al., the optical-flow-only variant of Kinpoly, without its physics controller):
#   an MLP that, step by step, maps the current body and the flow features to the next body, rolled out
#   from a start pose (the ground-truth first frame under `official`, the training-mean body under
#   `gt_free`).
#
# Both read the same flow features as HeadNet and are trained, through the same training loop, on the
# same ARES sequences as HeadNet, with their ground-truth bodies as targets: **paired video + body**, which
# EgoEgo never needs. Like HeadNet's, their training sequences leave out the frames of the clips that the
# test sequences show, but keep other frames of the same clips; the stage-2 model leaves those clips out
# whole (the cell below lists both). For a periodic clip such as the DeepMimic walk, other frames are the
# same motion: on that sequence the baselines have seen what they are tested on and stage 2 has not (the
# per-sequence table in section 6 shows what it does to the numbers). Both predict a body that does not know
# where it stands or faces; its world path is integrated from the predicted velocities, from the start
# that the protocol gives. The runs are cached like every other (`outputs/runs/<kind>-<hash>`): the first
# run of this notebook trains them (a few minutes on 2 CPU cores), later runs load them.

# %%
configs = {
    "gravitynet": default_config("gravitynet", profile),
    "headnet": default_config("headnet", profile),
    "diffusion": video_stage2_config(profile, "official" if release else None),
    "posereg": default_config("posereg", profile),
    "kinpoly_of": default_config("kinpoly_of", profile),
}
given = {
    "gravitynet": gravitynet_run,
    "headnet": headnet_run,
    "diffusion": diffusion_run,
    "posereg": posereg_run,
    "kinpoly_of": kinpoly_of_run,
}
if profile != "tiny" and not all(given.values()):
    missing = [f"{k}_run" for k, v in given.items() if not v]
    raise ValueError(f"the {profile} profile trains nothing here: give {', '.join(missing)}")
paths = {k: resolve(given[k]) if given[k] else cached_run(configs[k]) for k in configs}
models = PipelineModels.load(**paths, representation="official" if release else None)
rows_trained = training_rows(models.posereg.config.data)  # what the given run trained on
ares = f"{len(rows_trained)} ARES sequences ({sum(r['frames'] for _, r in rows_trained)} frames)"
baselines = {"PoseReg": models.posereg, "Kinpoly-OF": models.kinpoly_of}
parts = {
    **{name: (run, f"{ares}: video + ground-truth body") for name, run in baselines.items()},
    "HeadNet (stage 1, notebook 40)": (models.stage1.headnet, f"{ares}: video + head poses"),
    "diffusion (stage 2, notebook 50)": (
        models.diffusion,
        f"motion capture only, {len(models.diffusion.config.data.exclude)} clips held out",
    ),
}
table = [
    (name, data, f"{num_parameters(run.model) / 1e6:.2f} M", run.step, f"{run.history[-1]['seconds']:.0f}")
    for name, (run, data) in parts.items()
]
display(Markdown(markdown_table(("model", "trained on", "parameters", "steps", "training s"), table)))
test_clips = {Path(r["source_clip"]).stem for r in chosen.rows}
shared = sorted({Path(r["source_clip"]).stem for _, r in rows_trained} & test_clips)
print(f"clips of the test sequences that HeadNet and the baselines train on (other frames): {shared}")
print(f"clips held out of the stage-2 model whole: {sorted(models.diffusion.config.data.exclude)}")
fig, ax = plt.subplots(figsize=(6.5, 3.2))
for name, run in baselines.items():
    ax.plot([h["step"] for h in run.history], [h["loss"] for h in run.history], label=name)
ax.set(xlabel="optimiser step", ylabel="loss per frame pair", yscale="log", title="video baselines: training")
ax.legend()
figs.show(fig, "video_baselines_training")

# %% [markdown]
# ## 3. Video in, body out: `infer_video`
#
# `infer_video` is the whole method as a user runs it: read the video, optical flow, SLAM + GravityNet +
# HeadNet (the hybrid head track of notebook 40, `gt_free`: a user has no ground truth), then the
# diffusion model draws bodies from that head track. It writes the head track, every body sample, a 3D
# page (`scene.html`) and the video beside the body (`side_by_side.mp4`). SLAM comes from the shared
# per-sequence cache, so it is not run again.

# %%
report = infer_video(
    folder / row["path"],
    out / "infer",
    options=InferOptions(samples=infer_samples, seed=seed),
    gravitynet=paths["gravitynet"],
    headnet=paths["headnet"],
    diffusion=paths["diffusion"],
    slam_cache=slam_cache_dir(folder, row["id"]),
    progress=False,
)
display(
    Markdown(
        markdown_table(("stage", "seconds"), [(k, f"{v:.1f}") for k, v in report.timings.items()])
        + f"\n\n{report.body.num_samples} bodies of {report.body.joints.shape[1]} frames; files in "
        f"`{report.out}`: {', '.join(sorted(p.name for p in report.files.values()))}"
        + (f"\n\nwarnings: {'; '.join(report.warnings)}" if report.warnings else "")
    )
)

# %% [markdown]
# ### The head track against the truth
#
# The metrics compare tracks after one step of preprocessing (the official code's): each track is moved so
# that its own first head position has x = y = 0. Then T_head is the mean distance between the two heads
# and O_head the mean of ‖I − R_pred R_gtᵀ‖_F, which for a rotation error of θ is 2√2·sin(θ/2). Two
# tracks of stage 1 are drawn: `official` starts from the ground-truth first head pose and heading (what
# the release does at test time), `gt_free` is `infer_video`'s, which knows neither; it faces world −y at
# the start, so any heading error turns its whole path about the start.

# %%
s1 = evaluate_sequence(folder, row, models.stage1)
gt_p, gt_R = s1.gt_T_world_head[:, :3, 3], s1.gt_T_world_head[:, :3, :3]
tracks = {p: s1.tracks[p]["full"] for p in ("official", "gt_free")}
frames = tracks["official"].frames
zero_xy = np.array([1.0, 1.0, 0.0])
truth = gt_p[frames] - gt_p[frames[0]] * zero_xy
head_err = {}
for name, tr in tracks.items():
    p = tr.p - tr.p[0] * zero_xy
    head_err[name] = {
        "T_head": 1000 * np.linalg.norm(p - truth, axis=1),
        "O_head": np.linalg.norm(np.eye(3) - tr.R @ gt_R[frames].transpose(0, 2, 1), axis=(1, 2)),
    }
infer_gap_mm = 1000 * float(np.abs(report.head.track.p[frames] - tracks["gt_free"].p).max())
fig, ax = plt.subplots(1, 3, figsize=(13, 4.2))
plot_trajectories(
    ax[0],
    {"truth": truth, **{n: tr.p - tr.p[0] * zero_xy for n, tr in tracks.items()}},
    colors=["#1f77b4", "#d62728", "#ff7f0e"],
    title="head, top view (each track's start at x = y = 0)",
)
t = frames / FPS
for name, c in (("official", "#d62728"), ("gt_free", "#ff7f0e")):
    ax[1].plot(
        t, head_err[name]["T_head"], color=c, label=f"{name} (mean {head_err[name]['T_head'].mean():.0f})"
    )
    ax[2].plot(
        t, head_err[name]["O_head"], color=c, label=f"{name} (mean {head_err[name]['O_head'].mean():.2f})"
    )
ax[1].set(xlabel="time (s)", ylabel="T_head (mm)", title="head position error")
ax[2].set(xlabel="time (s)", ylabel="O_head", title="head rotation error ‖I − R_pred R_gtᵀ‖_F")
for a in ax[1:]:
    a.legend(fontsize=8)
fig.tight_layout()
figs.show(fig, "head_track")
print(
    f"infer_video's head track is stage 1's gt_free track: largest difference {infer_gap_mm:.3f} mm on the "
    f"{len(frames)} frames SLAM covers (frames {frames[0]}-{frames[-1]})"
)

# %% [markdown]
# ## 4. Four bodies for one video (the paper's Fig. 5)
#
# The same sequence through every method of Table 1, under the protocol chosen above, on the frames SLAM
# covers (the frames every method is scored on). One row per method, a few moments in time; every cell of
# a column shows the same 2.4 m of the world around the true body, and the true body is drawn in grey
# behind each prediction, so both the pose and the drift are visible. Each body is placed as the metrics
# see it (its own first head x, y at the origin).

# %%
pipe_config = PipelineEvalConfig(
    samples=samples, seed=seed, **({"stage2": release_stage2_options()} if release else {})
)
one = evaluate_pipeline_sequence(folder, row, models, pipe_config, seed=pipe_config.seed + sequence)
gt_j = seq.motion.joints[one.frames].astype(np.float64)
gt_Rh = seq.motion.rotations[one.frames, HEAD].astype(np.float64)
methods = {"EgoEgo": f"{protocol}/EgoEgo", **{b: f"{protocol}/{b}" for b in BASELINES}}
shown = {"ground truth": zero_initial_head_xy(gt_j)}
shown |= {name: zero_initial_head_xy(one.bodies[key].joints[0]) for name, key in methods.items()}
times = list(np.linspace(0, len(one.frames) - 1, frames_shown).round().astype(int))
fig = skeleton_filmstrip(shown, times, colors=["#1f77b4", "#d62728", "#2ca02c", "#9467bd"])
figs.show(fig, "fig5_filmstrip", paper="Fig. 5")

# %% [markdown]
# ## 5. Errors over time
#
# MPJPE (the body's shape relative to its pelvis, mm) and T_head (where the head is, mm) at every frame,
# per method (for EgoEgo the mean over its `samples` draws); their means over the frames are this
# sequence's numbers in Tables 1 and 5. "EgoEgo w/ GT head" is stage 2 on the true head track (Table 5):
# the gap between it and EgoEgo is what stage 1's errors cost the body.

# %%
curves = {
    name: per_frame_errors(one.bodies[key].joints, gt_j, one.bodies[key].rotations[:, :, HEAD], gt_Rh)
    for name, key in {**methods, "EgoEgo w/ GT head": GT_HEAD}.items()
}
colors = {"EgoEgo": "#d62728", "PoseReg": "#2ca02c", "Kinpoly-OF": "#9467bd", "EgoEgo w/ GT head": "#8c564b"}
fig, ax = plt.subplots(1, 2, figsize=(13, 4))
t = one.frames / FPS
for name, err in curves.items():
    style = "--" if name == "EgoEgo w/ GT head" else "-"
    for a, m in zip(ax, ("MPJPE", "T_head"), strict=True):
        a.plot(t, err[m], style, color=colors[name], label=f"{name} (mean {err[m].mean():.0f})")
for a, m in zip(ax, ("MPJPE", "T_head"), strict=True):
    a.set(xlabel="time (s)", ylabel=f"{m} (mm)", title=f"{m} per frame, {protocol} protocol")
    a.legend(fontsize=8)
fig.tight_layout()
figs.show(fig, "errors_over_time")

# %% [markdown]
# ## 6. Tables 1 and 5: every test sequence
#
# The same evaluation on every test sequence of the set (`evaluate_pipeline`, what `egoego evaluate
# pipeline` runs), for both protocols; the numbers are means over the sequences of the per-sequence
# numbers above (and over the `samples` draws of stage 2). It is written to `pipeline_metrics.json` in this
# notebook's out_dir, where notebook 60 reads it. The tables show our number beside the paper's (its ARES
# column) for the protocol chosen above, and how many of the paper's claims hold on ours; notebook 60 has
# both protocols and all five tables.

# %%
metrics = evaluate_pipeline(folder, models, pipe_config, profile=profile)
json_path = write_json_atomic(out / PIPELINE_JSON, metrics)
display(Markdown(table_notes(metrics)))
for key in ("table1", "table5"):
    display(Markdown(render_table(key, metrics, protocol)))
per_seq = metrics["_per_sequence"]
names = {"EgoEgo": f"{protocol}/EgoEgo", **{b: f"{protocol}/{b}" for b in BASELINES}, "EE w/ GT": GT_HEAD}
display(Markdown(f"MPJPE per sequence, mm ({protocol}): the means above average these"))
display(
    Markdown(
        markdown_table(
            ("sequence", *names),
            [(k, *(f"{v[n]['MPJPE']:.0f}" for n in names.values())) for k, v in per_seq.items()],
        )
    )
)
print(f"written {json_path} ({metrics['_meta']['seconds']:.0f} s)")

# %% [markdown]
# ## Summary
#
# * `infer_video` turns the video of an unseen room into full-body samples in one call; its head track is
#   stage 1's `gt_free` track, and every artifact is in `out_dir/infer/` (open `scene.html` in a browser).
# * PoseReg and Kinpoly-OF, the paper's video baselines, need paired video + body; they are trained here
#   on the sequences HeadNet trains on and cached like every run.
# * The filmstrips and error curves are the paper's Fig. 5 for one sequence; Tables 1 and 5 over every
#   test sequence are in `pipeline_metrics.json`, which notebook 60 assembles with the other tables.

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/55_pipeline.ipynb outputs/try/55_pipeline_gt_free.ipynb -p protocol gt_free -p out_dir outputs/try/55_gt_free`:
#   the figures without any ground truth. Every method now starts facing world −y, so a wrong first heading
#   turns its whole path about the start: T_head grows with the distance walked, and a heading error of θ
#   alone gives O_head = 2√2·sin(θ/2) in every frame (2.0 at 90°, 2.83 at a half turn); the head-track
#   figure's gt_free curve shows how much of its O_head is that.
# * `papermill notebooks/55_pipeline.ipynb outputs/try/55_pipeline_walk.ipynb -p sequence 1 -p out_dir outputs/try/55_walk`:
#   the walk (sequences 0-3 are ARES-tiny's four, longest first; 2 and 3 are getting up from the floor and a
#   cartwheel). The baselines trained on other frames of this periodic walk (section 2), so on it they
#   beat EgoEgo's body, whose stage 2 never saw a walk cycle of this clip; on the acrobatics of 2 and 3,
#   where a head track says least about the body, compare how far each row strays from the grey truth.
# * `papermill notebooks/55_pipeline.ipynb outputs/try/55_pipeline_samples.ipynb -p infer_samples 8 -p samples 4 -p out_dir outputs/try/55_samples`:
#   more stage-2 draws. Tables 1 and 5 report the mean over draws (single-sample numbers), so they move
#   little; the draws differ most where the head says least (the limbs), which `scene.html` shows.

# %% [markdown]
# ## Checks
#
# These cells check the run and record its key numbers for the summary; nothing to learn here.

# %%
record_figures(
    out,
    sequence=row["id"],
    test_sequences=len(chosen.rows),
    infer_seconds={k: round(v, 1) for k, v in report.timings.items()},
    head_T_mm={k: float(v["T_head"].mean()) for k, v in head_err.items()},
    sequence_mpjpe_mm={k: float(v["MPJPE"].mean()) for k, v in curves.items()},
    baseline_parameters={k: num_parameters(r.model) for k, r in baselines.items()},
    pipeline_json=str(json_path),
    table1_mpjpe={m: metrics[f"{protocol}/{m}"]["MPJPE"] for m in ("EgoEgo", *BASELINES)},
    table5_mpjpe={"EE": metrics[f"{protocol}/EgoEgo"]["MPJPE"], "EE w/ GT": metrics[GT_HEAD]["MPJPE"]},
    stage2=metrics["_meta"]["stage2"],
)
assert report.error is None and report.body.joints.shape == (infer_samples, row["frames"], 22, 3)
assert infer_gap_mm < 1.0, "infer_video's head track should be stage 1's gt_free track"
# the shown sequence is scored exactly as in the tables, and the curves average to its numbers
for key, value in one.metrics.items():
    for m in PAPER_METRICS:
        assert abs(value[m] - metrics["_per_sequence"][row["id"]][key][m]) < 1e-6, (key, m)
for name, key in {**methods, "EgoEgo w/ GT head": GT_HEAD}.items():
    for m in ("MPJPE", "T_head", "O_head"):
        assert abs(curves[name][m].mean() - one.metrics[key][m]) < 1e-6 * max(1.0, one.metrics[key][m])
for p in ("official", "gt_free"):
    assert abs(head_err[p]["T_head"].mean() - s1.metrics[f"{p}/full"]["T_head"]) < 1e-6
assert all(np.isfinite(v[m]) for k, v in metrics.items() if not k.startswith("_") for m in PAPER_METRICS)
assert metrics["_meta"]["sequences"] == chosen.ids
# notebook 60 finds this JSON (read, not recomputed) when this run is the workbook's own
if out == pipeline_upstream(profile):
    assert pipeline_results(profile, samples=samples, stage2=stage2_protocol).origin == f"read {json_path}"
# no method of Tables 1 and 5 saw a test motion
assert profile != "tiny" or not metrics["_meta"]["stage2_trained_on_test_motions"]
