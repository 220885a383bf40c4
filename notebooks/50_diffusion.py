# ---
# jupyter:
#   egoego:
#     figures:
#     - training_curves
#     - samples
#     - sampler_tradeoff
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
# # 50 · Stage 2: full body from the head with a conditional diffusion model (Table 3)
#
# This notebook reproduces the paper's **Table 3**: full-body motion generated from the ground-truth head
# trajectory by EgoEgo's head-conditioned diffusion model, against the AvatarPoser (head only) and
# Kinpoly-Head baselines, all in the official representation (120-frame canonical windows, 22 joint
# positions + 22 global 6D rotations) and trained by one training loop. It shows the training curves,
# several plausible bodies for one head trajectory (their diversity, APD), the sampler's speed/accuracy
# trade-off (the paper's DDPM with 1000 steps against DDIM with k steps), and the table beside the
# paper's numbers, single-sample and best-of-N (an oracle that picks by ground truth, as the paper's
# best of 200). The tiny profile trains small models on `data_tiny` in about two minutes; its numbers
# show the method working, not the paper's accuracy (that needs AMASS: `configs/full/50_diffusion.yaml`).

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.eval.metrics import PAPER_METRICS, apd
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage2 import (
    Stage2EvalConfig,
    evaluate_stage2,
    oracle_name,
    sampler_tradeoff,
    table3_markdown,
)
from egoego_lib.models import SamplerConfig, num_parameters
from egoego_lib.motion import load_clips
from egoego_lib.paths import resolve
from egoego_lib.pipeline import Stage2Options, Stage2Predictor, head_of
from egoego_lib.train import cached_run, load_run, load_training_data, resolve_config
from egoego_lib.viz import plot_skeleton
from egoego_lib.workbook import Figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/50_diffusion"
train_data = ["data_tiny:train"]  # folders of native clips; DIR:train takes DIR/split.json's train split
holdout = []  # clip names left out of training
eval_data = "data_tiny"
eval_split = "test"
samples = 8  # draws per head trajectory (the paper's Table 3: best of 200)
ddim_steps = [5, 20, 50]  # DDIM samplers compared with the paper's DDPM-1000
tradeoff_samples = 4
train_steps = {}  # e.g. {"diffusion": 3000}: override the profile's optimiser steps
run_root = "outputs/runs"  # cache of trained runs, keyed by config and data
run_dirs = {}  # e.g. {"diffusion": "outputs/runs/full_diffusion"}: use these trained runs, do not train
seed = 0

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
out.mkdir(parents=True, exist_ok=True)
KINDS = ("diffusion", "avatarposer", "kinpoly_head")
configs = {
    k: resolve_config(k, profile, data=train_data, holdout=holdout, steps=train_steps.get(k), seed=seed)
    for k in KINDS
}

# %% [markdown]
# ## 1. Training data: canonical windows
#
# Clips are cut into 120-frame windows (the tiny profile starts one every 30 frames and adds mirrored
# copies; the release uses a stride of 60 and no augmentation). Each window is canonicalized by its own
# first head pose: the head's left axis turned onto +x, its x, y moved to the origin, heights kept. The 66
# position dims are min-max normalized to [-1, 1] on the training windows; 6D rotations stay raw.

# %%
data = load_training_data(configs["diffusion"].data)
print(f"{len(data.windows.names)} clips -> {len(data)} windows, {data.windows.num_frames} frames")
lo, hi = data.normalizer.pos_min.reshape(22, 3), data.normalizer.pos_max.reshape(22, 3)
print("canonical head range (m):", np.round(lo[15], 2), "..", np.round(hi[15], 2))

# %% [markdown]
# ## 2. Training: one loop for the three models
#
# The diffusion model (cosine schedule, 1000 steps, x0 prediction, L1, EMA) and the two regressors are
# trained by the same loop; a run is cached under `outputs/runs/` by a hash of its config and data, so a
# second execution loads it. The curves are the training losses (L1 in the normalized space; the
# diffusion loss is averaged over all noise levels, so it is not comparable with the regressors').

# %%
runs = {k: resolve(run_dirs[k]) if k in run_dirs else cached_run(cfg, run_root) for k, cfg in configs.items()}
loaded = {k: load_run(r) for k, r in runs.items()}
fig, ax = plt.subplots(figsize=(6, 3.5))
for k, run in loaded.items():
    h = run.history
    ax.plot(
        [p["step"] for p in h], [p["loss"] for p in h], label=f"{k} ({num_parameters(run.model) / 1e6:.2f} M)"
    )
ax.set(xlabel="optimiser step", ylabel="training loss (L1)", yscale="log", title="Training curves")
ax.legend()
figs.show(fig, "training_curves")

# %% [markdown]
# ## 3. Several bodies for one head trajectory
#
# The model is generative: the same head trajectory gives different, plausible bodies (the head is shared,
# the legs and arms are not). APD is the mean distance between samples (mm).

# %%
clips = load_clips(eval_data, eval_split)
clip = max(clips, key=lambda c: c.num_frames)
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
figs.show(fig, "samples", paper="Fig. 1 (c): several bodies for one head trajectory")

# %% [markdown]
# ## 4. Sampler speed against accuracy
#
# The paper samples with ancestral DDPM over all 1000 steps (one denoiser call each); DDIM with k steps
# (a deviation the paper does not use) reuses the same trained model with k calls.

# %%
samplers = [SamplerConfig("ddpm"), *(SamplerConfig("ddim", k) for k in ddim_steps)]
eval_clips = [c for c in clips if c.num_frames >= 4]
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
figs.show(fig, "sampler_tradeoff")

# %% [markdown]
# ## 5. Table 3: ground-truth head -> body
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
# Per clip (single sample, first 120 frames). As in the release, every predicted x0 is clamped to [-1, 1],
# i.e. to the range the training windows span; a clip that travels further than any training window
# (on the tiny data, the 4 m of `humanoid3d_run`) cannot be followed, which is most of the head error.

# %%
per_clip = results["_per_clip"]
rows = [[c, *[per_clip[k][c][m] for k in KINDS for m in ("T_head", "MPJPE")]] for c in per_clip["diffusion"]]
display(
    Markdown(markdown_table(["clip", *[f"{k} {m}" for k in KINDS for m in ("T_head", "MPJPE")]], rows, ".0f"))
)

# %% [markdown]
# ## Reproduced vs paper
#
# First 120 frames per clip. The paper's numbers are on AMASS (HuMoR test split) with models trained on
# ~11.6 k AMASS sequences; here a few minutes of mocap train small models for a couple of minutes, so the
# absolute numbers are far from the paper's and only the pipeline and the comparison are reproduced
# (`bench/bench_stage2_accuracy.py` trains longer on more mocap and evaluates on held-out clips).

# %%
display(Markdown(table3_markdown(results)))
best = oracle_name("diffusion", samples)
fast = {r["sampler"]: r for r in tradeoff}
speedup = (
    fast["DDPM-1000"]["seconds_per_window"] / fast["DDIM-50"]["seconds_per_window"]
    if "DDIM-50" in fast
    else None
)
record_figures(
    out,
    **{
        f"{m}_{k}": results[k][m] for k in ("diffusion", "avatarposer", "kinpoly_head") for m in PAPER_METRICS
    },
    **{f"{m}_diffusion_oracle": results[best][m] for m in PAPER_METRICS},
    APD_mm=diversity,
    samples=samples,
    ddpm_seconds_per_window=fast["DDPM-1000"]["seconds_per_window"],
    ddim50_speedup=speedup,
)
assert results[best]["MPJPE"] <= results["diffusion"]["MPJPE"] + 1e-9  # an oracle never loses to the mean
assert diversity > 1.0, "the diffusion model should draw different bodies for one head"
assert speedup is None or speedup > 5, "DDIM-50 makes 20x fewer denoiser calls than DDPM-1000"

# %% [markdown]
# ## Summary
#
# * The stage-2 model is the official denoiser (the `paper` preset: 4 layers, 4 heads of width 256,
#   d_model 512, ~11.0 M parameters, step embedding as an extra token, noisy motion concatenated with
#   the head condition) trained with the official diffusion (cosine, 1000 steps, x0, L1, EMA); the
#   `tiny` preset is the same network, smaller.
# * It draws several different bodies for one head trajectory (APD above); the best-of-N oracle is what
#   the paper's Table 3 reports for EgoEgo (N = 200), so the single-sample row is the honest comparison.
# * DDIM-50 needs 20x fewer denoiser calls than the paper's DDPM-1000; section 4 shows what it costs.
# * Held-out numbers on real mocap and the speed targets: `bench/bench_stage2_accuracy.py`,
#   `bench/bench_stage2_speed.py`.
