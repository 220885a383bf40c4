# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: tags,-all
#     formats: ipynb,py:percent
#     notebook_metadata_filter: kernelspec,jupytext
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
# # 50 · Stage 2: full body from the head with a conditional diffusion model (Table 3)
#
# This notebook reproduces the paper's **Table 3**: full-body motion generated from the ground-truth head
# trajectory by EgoEgo's head-conditioned diffusion model, against the AvatarPoser (head only) and
# Kinpoly-Head baselines, all trained by one training loop on the same data, with the same augmentation
# and the same number of steps. It shows the two body representations (the release's `official` one and
# this workbook's default, `head_relative`) and why the default follows the head it is given, the training
# curves, several plausible bodies for one head trajectory (their diversity, APD), the sampler's
# speed/accuracy trade-off (the paper's DDPM with 1000 steps against DDIM with k steps), and the table
# beside the paper's numbers, single-sample and best-of-N (an oracle that picks by ground truth, as the
# paper's best of 200). The tiny profile trains small models on `data_tiny` in a few minutes; its numbers
# show the method working, not the paper's accuracy (that needs AMASS: `configs/full/50_diffusion.yaml`;
# held-out real captures: `bench/bench_stage2_accuracy.py`).

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.body.head_relative import HeadWindowFrame, encode_body, head_condition
from egoego_lib.conventions import HEAD
from egoego_lib.eval.metrics import PAPER_METRICS, apd
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage2 import (
    Stage2EvalConfig,
    evaluate_stage2,
    head_error_over_time,
    method_name,
    oracle_name,
    sampler_tradeoff,
    table3_markdown,
)
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.models import SamplerConfig, num_parameters
from egoego_lib.motion import load_clips
from egoego_lib.paths import resolve
from egoego_lib.pipeline import Stage2Options, Stage2Predictor, head_of
from egoego_lib.train import cached_run, load_run, load_training_data, resolve_config
from egoego_lib.viz import plot_skeleton
from egoego_lib.workbook import record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/50_diffusion"
train_data = ["data_tiny:train"]  # folders of native clips; DIR:train takes DIR/split.json's train split
holdout = []  # clip names left out of training
eval_data = "data_tiny"
eval_split = "test"
samples = 8  # draws per head trajectory (the paper's Table 3: best of 200)
ddim_steps = [5, 20, 50]  # DDIM samplers compared with the paper's DDPM-1000
tradeoff_samples = 2
tradeoff_clips = 2  # evaluation clips the sampler comparison runs on (DDPM-1000 is slow on a CPU)
train_steps = {}  # e.g. {"diffusion": 3000}: override the profile's optimiser steps
run_root = "outputs/runs"  # cache of trained runs, keyed by config and data
run_dirs = {}  # e.g. {"diffusion": "outputs/runs/full_diffusion"}: use these trained runs, do not train
seed = 0

# %%
out = resolve(out_dir)
out.mkdir(parents=True, exist_ok=True)
KINDS = ("diffusion", "avatarposer", "kinpoly_head")
OFFICIAL = "diffusion_official"  # the same diffusion model in the release's representation
configs = {
    k: resolve_config(k, profile, data=train_data, holdout=holdout, steps=train_steps.get(k), seed=seed)
    for k in KINDS
}
configs[OFFICIAL] = resolve_config(
    "diffusion",
    profile,
    data=train_data,
    holdout=holdout,
    steps=train_steps.get("diffusion"),
    seed=seed,
    representation="official",
)

# %% [markdown]
# ## 1. Two representations of a body under a head
#
# **`official`** (the release): a 120-frame window is written as global joint positions and rotations in
# the frame of its *first* head pose (yaw removed, head x, y moved to the origin), and the 66 position dims
# are min-max normalized to [-1, 1] over the training windows, with every predicted x0 clamped to that
# range. The head the model is given is 9 of the 198 numbers it predicts; nothing makes it reproduce them,
# and a window that travels further (or faster) than any training window is cut by the clamp.
#
# **`head_relative`** (this workbook's default): every frame of the body is written *relative to the head
# at that frame*, `Rz(-yaw) (p_j - p_head)`, and rotations as `Rz(-yaw) R_j`, with one yaw per window (the
# heading at its first frame). The condition is 15 numbers per frame that do not depend on where the motion
# happens: the head's displacement since the window's first frame and its height, its velocity, its 6D
# rotation and its angular velocity. Both are z-scored, nothing is clamped. Decoding hangs the body on the
# given head, so **the head is reproduced by construction** (T_head = O_head = 0 from a ground-truth head):
# this is our choice among construction, guidance and inpainting, because it costs nothing at sampling
# time and cannot drift with the length of the video. What the model has to learn is only the body *under*
# the head, a ball of about a metre whatever the speed.
#
# The property: the same window translated by 100 m and turned by any yaw gives the same numbers.

# %%
clips = load_clips(eval_data, eval_split)
probe = max(clips, key=lambda c: c.num_frames).slice(0, 120)
turn = yaw_rotation(1.3)
moved_joints = probe.joints @ turn.T + np.array([100.0, -40.0, 0.0])
moved_rotations = np.einsum("ij,tkjl->tkil", turn, probe.rotations)


def encode(joints, rotations):
    p, R = joints[:, HEAD], rotations[:, HEAD]
    frame = HeadWindowFrame.of(p[0], R[0])
    return encode_body(joints, rotations, p, frame), head_condition(p, R, frame)


(x0, c0), (x1, c1) = encode(probe.joints, probe.rotations), encode(moved_joints, moved_rotations)
print(f"{probe.name}: body differs by {np.abs(x0 - x1).max():.1e}, condition by {np.abs(c0 - c1).max():.1e}")
assert np.abs(x0 - x1).max() < 1e-4 and np.abs(c0 - c1).max() < 1e-4

# %% [markdown]
# The training data: clips cut into 120-frame windows (the tiny profile starts one every 30 frames), with
# the augmentation every stage-2 model gets alike: left/right mirroring, time resampling at 0.8x and
# 1.25x, and a random yaw per window (a no-op for the head-relative numbers, it matters for `official`).

# %%
for k in ("diffusion", OFFICIAL):
    dc = configs[k].data
    d = load_training_data(dc)
    print(
        f"{k}: {dc.representation}, {len(d.windows.names)} clips (with copies) -> {len(d)} windows "
        f"(mirror {dc.mirror}, speeds {dc.speeds}, yaw {dc.yaw_augment}), {type(d.normalizer).__name__}"
    )

# %% [markdown]
# ## 2. Training: one loop for every model
#
# The diffusion model (cosine schedule, 1000 steps, EMA; the release predicts x0, the head-relative model
# predicts v and gets a condition encoder) and the two regressors are trained by the same loop, with the
# same frame-difference loss term (not in the release); a run is cached under `outputs/runs/` by a hash of
# its config and data, so a second execution loads it. The curves are the training losses (in the
# normalized space; the diffusion loss is averaged over all noise levels, so it is not comparable with the
# regressors').

# %%
runs = {k: resolve(run_dirs[k]) if k in run_dirs else cached_run(cfg, run_root) for k, cfg in configs.items()}
loaded = {k: load_run(r) for k, r in runs.items()}
fig, ax = plt.subplots(figsize=(6, 3.5))
for k, run in loaded.items():
    h = run.history
    ax.plot(
        [p["step"] for p in h], [p["loss"] for p in h], label=f"{k} ({num_parameters(run.model) / 1e6:.2f} M)"
    )
ax.set(xlabel="optimiser step", ylabel="training loss", yscale="log", title="Training curves")
ax.legend()
plt.show()
size_rows = [
    [k, f"{num_parameters(r.model):,}", r.config.steps, r.config.batch_size, r.config.data.representation]
    for k, r in loaded.items()
]
display(Markdown(markdown_table(["model", "parameters", "steps", "batch", "representation"], size_rows)))

# %% [markdown]
# ## 3. Does the body follow the head it is given?
#
# The whole of the longest evaluation clip, through the sliding-window sampler, from its ground-truth head:
# the distance between the predicted head joint and the given head, frame by frame.

# %%
long_clip = max(clips, key=lambda c: c.num_frames)
head_err = {
    k: head_error_over_time(loaded[k], long_clip, Stage2Options(sampler=SamplerConfig("ddim", 20)), seed=seed)
    for k in ("diffusion", OFFICIAL)
}
travel = np.linalg.norm(np.diff(long_clip.joints[:, HEAD, :2], axis=0), axis=-1).sum()
fig, ax = plt.subplots(figsize=(7, 3))
t = np.arange(long_clip.num_frames) / long_clip.fps
for k, e in head_err.items():
    rep = loaded[k].config.data.representation
    ax.plot(t, e, label=f"{rep}: mean {e.mean():.0f} mm, max {e.max():.0f} mm")
ax.set(
    xlabel="time (s)",
    ylabel="head error (mm)",
    title=f"{long_clip.name}: {long_clip.num_frames / long_clip.fps:.1f} s, the head travels {travel:.1f} m",
)
ax.legend()
plt.show()
assert head_err["diffusion"].max() < 1e-3, "the head-relative decoding reproduces the given head exactly"

# %% [markdown]
# ## 4. Several bodies for one head trajectory
#
# The model is generative: the same head trajectory gives different, plausible bodies (the head is shared,
# the legs and arms are not). APD is the mean distance between samples (mm).

# %%
clip = long_clip
gt = clip.slice(0, min(120, clip.num_frames))
predictor = Stage2Predictor(loaded["diffusion"], Stage2Options(sampler=SamplerConfig("ddim", 50)))
body = predictor.predict(*head_of(gt), num_samples=samples, seed=seed)
diversity = apd(body.joints)
print(f"{clip.name}: {samples} samples, APD = {diversity:.1f} mm")

# %%
frame = len(gt.joints) // 2
fig = plt.figure(figsize=(10, 3.5))
ax3 = fig.add_subplot(1, 2, 1, projection="3d")
plot_skeleton(ax3, gt.joints[frame], color="k", label="ground truth")
for i in range(min(samples, 4)):
    plot_skeleton(ax3, body.joints[i, frame], color=f"C{i}", set_limits=False)
ax3.set_title(f"frame {frame}: GT (black) and 4 samples")
ax = fig.add_subplot(1, 2, 2)
ax.plot(gt.joints[:, 7, 2], "k", lw=2, label="GT left ankle")
ax.plot(body.joints[:, :, 7, 2].T, lw=1)
ax.set(xlabel="frame", ylabel="height (m)", title="left-ankle height: GT and samples")
ax.legend()
plt.show()

# %% [markdown]
# ## 5. Sampler speed against accuracy
#
# The paper samples with ancestral DDPM over all 1000 steps (one denoiser call each); DDIM with k steps
# (a deviation the paper does not use) reuses the same trained model with k calls. Measured on the first
# `tradeoff_clips` evaluation clips with `tradeoff_samples` draws each (DDPM-1000 takes seconds per window
# on a CPU).

# %%
samplers = [SamplerConfig("ddpm"), *(SamplerConfig("ddim", k) for k in ddim_steps)]
eval_clips = [c for c in clips if c.num_frames >= 4][:tradeoff_clips]
tradeoff = sampler_tradeoff(
    loaded["diffusion"], eval_clips, samplers, samples=tradeoff_samples, seed=seed, repeats=1
)
cols = ["sampler", "evaluations", "seconds_per_window", *PAPER_METRICS]
display(Markdown(markdown_table(cols, [[r[c] for c in cols] for r in tradeoff], ".3f")))
fig, ax = plt.subplots(figsize=(5, 3))
ax.scatter([r["seconds_per_window"] for r in tradeoff], [r["MPJPE"] for r in tradeoff])
for r in tradeoff:
    ax.annotate(r["sampler"], (r["seconds_per_window"], r["MPJPE"]))
ax.set(xscale="log", xlabel="seconds per 120-frame window (1 sample)", ylabel="MPJPE (mm)")
plt.show()

# %% [markdown]
# ## 6. Table 3: ground-truth head -> body
#
# Every clip of the evaluation set, first 120 frames (the paper's protocol) and whole clips (sliding
# windows of 120 frames overlapping by 10). Single-sample numbers are the mean over the draws;
# best-of-N keeps, per clip, the draw closest to the ground truth (an oracle, not a method).

# %%
cfg = Stage2EvalConfig(samples=samples, seed=seed)
results = evaluate_stage2(eval_data, list(runs.values()), cfg, split=eval_split)
(out / "metrics.json").write_text(json.dumps(results, indent=1))
display(Markdown("**Whole clips**\n\n" + table3_markdown(results, whole=True)))

# %% [markdown]
# Per clip (single sample, first 120 frames). In the `official` representation every predicted x0 is
# clamped to [-1, 1], the range the training windows span: a clip that travels further or faster than
# any training window cannot be followed, which is most of its head error. The head-relative rows have
# T_head = 0 by construction.

# %%
per_clip = results["_per_clip"]
names = [n for n in per_clip if " [whole]" not in n and "oracle" not in n]
rows = [[c, *[per_clip[k][c][m] for k in names for m in ("T_head", "MPJPE")]] for c in per_clip[names[0]]]
display(
    Markdown(markdown_table(["clip", *[f"{k} {m}" for k in names for m in ("T_head", "MPJPE")]], rows, ".0f"))
)
dist = {c.name: np.linalg.norm(c.joints[-1, HEAD, :2] - c.joints[0, HEAD, :2]) for c in clips}
print("head displacement over each whole clip (m):", {k: round(float(v), 1) for k, v in dist.items()})

# %% [markdown]
# ## Reproduced vs paper
#
# First 120 frames per clip. The paper's numbers are on AMASS (HuMoR test split) with models trained on
# ~11.6 k AMASS sequences; here a few minutes of mocap train small models for a few minutes, so the
# absolute numbers are far from the paper's and only the pipeline and the comparison are reproduced
# (`bench/bench_stage2_accuracy.py` trains longer on real captures and evaluates on held-out subjects).

# %%
display(Markdown(table3_markdown(results)))
methods = {k: method_name(loaded[k], set()) for k in loaded}
diff = results[methods["diffusion"]]
best = oracle_name(methods["diffusion"], samples)
baseline = min(results[methods[k]]["MPJPE"] for k in ("avatarposer", "kinpoly_head"))
verdict = "below" if diff["MPJPE"] < baseline else "not below"
display(
    Markdown(
        f"Single-sample diffusion MPJPE {diff['MPJPE']:.1f} mm is **{verdict}** the best baseline's "
        f"{baseline:.1f} mm on `{eval_data}:{eval_split}` (first 120 frames)."
    )
)
fast = {r["sampler"]: r for r in tradeoff}
speedup = (
    fast["DDPM-1000"]["seconds_per_window"] / fast["DDIM-50"]["seconds_per_window"]
    if "DDIM-50" in fast
    else None
)
record_figures(
    out,
    **{f"{m}_{k}": results[methods[k]][m] for k in loaded for m in PAPER_METRICS},
    **{f"{m}_diffusion_oracle": results[best][m] for m in PAPER_METRICS},
    head_error_mean_mm={k: float(e.mean()) for k, e in head_err.items()},
    APD_mm=diversity,
    samples=samples,
    ddpm_seconds_per_window=fast["DDPM-1000"]["seconds_per_window"],
    ddim50_speedup=speedup,
)
assert results[best]["MPJPE"] <= diff["MPJPE"] + 1e-9  # an oracle never loses to the mean
assert diversity > 1.0, "the diffusion model should draw different bodies for one head"
assert speedup is None or speedup > 5, "DDIM-50 makes 20x fewer denoiser calls than DDPM-1000"

# %% [markdown]
# ## Summary
#
# * The default stage-2 representation is head-relative: the body is learned under the head, the head
#   is reproduced exactly (section 3), and nothing depends on where the motion happens or how far it goes.
#   The release's representation stays available as `official` (`egoego train --representation official`)
#   and is evaluated beside it.
# * Every stage-2 model gets the same data, augmentation (mirror, speed, yaw), loss terms and steps; the
#   table in section 2 gives their sizes. The paper's denoiser (the `paper` preset, ~11 M parameters) is
#   what the `full` profile trains.
# * The diffusion model draws several different bodies for one head trajectory (APD); the best-of-N oracle
#   is what the paper's Table 3 reports for EgoEgo (N = 200), so the single-sample row is the honest one.
# * DDIM-50 needs 20x fewer denoiser calls than the paper's DDPM-1000; section 5 shows what it costs.
# * `egoego body HEAD.npz --run default` uses the shipped weights trained on real captures
#   (`weights/stage2_diffusion/PROVENANCE.md`); held-out numbers: `bench/bench_stage2_accuracy.py`.
