# ---
# jupyter:
#   egoego:
#     figures:
#     - training_tracks
#     - training_loss
#   jupytext:
#     cell_metadata_filter: tags,-all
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
# # 30 · GravityNet: which way is up in a SLAM track
#
# Monocular SLAM returns the camera track in an arbitrary frame: gravity is unknown (paper Sec. 3.1,
# "Gravity Direction Estimation"). GravityNet reads the SLAM head poses (121 of them: rotations, positions
# and their frame-to-frame differences) and predicts the up vector in that frame; rotating the SLAM
# translation onto it is the **"G" of Table 4** (the paper: T_head 325.95 -> 176.54 mm on ARES). The
# release trains it on AMASS head trajectories with a random rotation and scale; here it trains on the
# head trajectories of `data_tiny`'s train clips run through **simulated SLAM** (drift, jitter) with the same
# augmentation, never on the motions of the ARES-tiny test sequences. This notebook trains it, measures its
# angular error on held-out clips and, the honest number, on the real pycolmap SLAM of the ARES-tiny test
# sequences (SLAM results shared with notebook 20), against two ground-truth-free priors.

# %%
import matplotlib.pyplot as plt
import numpy as np

from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage1 import gravity_errors_real, gravity_errors_simulated
from egoego_lib.models import num_parameters
from egoego_lib.motion import load_clips
from egoego_lib.paths import resolve
from egoego_lib.synth import SynthConfig, ensure_dataset
from egoego_lib.train import cached_run, load_run, resolve_config
from egoego_lib.train.gravity_data import augmented_examples
from egoego_lib.workbook import Figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/30_gravitynet"
train_data = []  # clip folders (DIR:train takes a split); empty: the profile's (data_tiny:train)
train_steps = None  # override the profile's optimiser steps
run_dir = ""  # a trained GravityNet run to use instead of training (e.g. outputs/runs/full_gravitynet)
heldout_data = "data_tiny"  # clips never trained on, through simulated SLAM
heldout_split = "test"
heldout_seeds = 10  # simulated SLAM gauges per held-out clip
motions_dir = "data_tiny/clips"  # the ARES-tiny dataset (shared with notebooks 10 and 20)
scenes = 4
seed = 0
split = "test"
max_sequences = 4  # real SLAM on the ARES test sequences (cached; notebook 20 runs the 3 longest)

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
out.mkdir(parents=True, exist_ok=True)
config = resolve_config("gravitynet", profile, data=train_data or None, steps=train_steps, seed=seed)
print(f"model: {config.model}")
print(f"excluded from training (the ARES-tiny test motions): {config.data.exclude_windows}")

# %% [markdown]
# ## 1. Training tracks: head trajectories through simulated SLAM
#
# A pool of random 31-121-frame crops of the training clips (half mirrored, half played backwards: up stays
# up), each run through simulated SLAM (drift and jitter of a decent monocular SLAM, notebook 20). Every
# batch then applies the release's augmentation: a uniform random rotation and a uniform random scale in
# [0.1, 10]. GravityNet's input is the head's rotations and the camera's positions (what SLAM tracks); the
# target is the world up in the augmented frame.

# %%
pool, examples = augmented_examples(config.data, config.model.window, seed)
lengths = pool["valid"].sum(1)
print(f"{len(lengths)} tracks, {lengths.min()}-{lengths.max()} poses, {int(lengths.sum())} frames in all")
fig = plt.figure(figsize=(12, 4))
ax = fig.add_subplot(1, 2, 1, projection="3d")
for k, (P, up) in enumerate(examples):
    ax.plot(*P.T, lw=1.5)
    ax.quiver(*P[0], *(up * np.abs(P).max()), color=f"C{k}", lw=2)
ax.set_title("three augmented tracks and their up vectors (arrows)")
ax2 = fig.add_subplot(1, 2, 2)
ax2.hist(lengths, bins=20)
ax2.set(xlabel="poses per track", title="crop lengths")
figs.show(fig, "training_tracks")

# %% [markdown]
# ## 2. Training
#
# The run goes through the project's one training loop (checkpoints, EMA, resume, DDP) and is cached under
# `outputs/runs/` by a hash of its config and data, so a second execution loads it. The tiny model is
# smaller than the release's (d_model 64 instead of 256) and sees its input in the first head pose's frame
# with positions divided by the mean step: exactly invariant to the SLAM gauge (the release learns that
# invariance from the augmentation alone).

# %%
run_path = resolve(run_dir) if run_dir else cached_run(config)
run = load_run(run_path)
hist = run.history
train_seconds = hist[-1]["seconds"] if hist else float("nan")
print(
    f"{run_path}: {run.step} steps, {num_parameters(run.model) / 1e6:.3f} M parameters, {train_seconds:.0f} s"
)
fig, ax = plt.subplots(figsize=(6, 3.2))
ax.plot([h["step"] for h in hist], [h["loss"] for h in hist])
ax.set(xlabel="optimiser step", ylabel="L1 of the up vector", yscale="log", title="GravityNet training loss")
figs.show(fig, "training_loss")
assert hist[-1]["loss"] < 0.7 * hist[0]["loss"], "GravityNet did not learn"

# %% [markdown]
# ## 3. Held-out clips, simulated SLAM
#
# Clips never trained on, each through simulated SLAM with several random gauges. Two priors that need no
# learning: the **level prior** (the first camera looks horizontally; notebook 40's GT-free "SLAM" rows use
# it) and the **head-up prior** (the head's own up axis, averaged over the track). `first`: GravityNet on
# the first 121 poses (official); `average`: windows every 30 frames, averaged (longer clips only).

# %%
heldout = load_clips(heldout_data, heldout_split)
sim = gravity_errors_simulated(run.model, heldout, seeds=heldout_seeds)
print(
    markdown_table(
        ("estimate", "mean angular error (deg)"),
        [
            ("GravityNet, first 121 poses (official)", sim["gravitynet_first_deg"]),
            ("GravityNet, averaged windows", sim["gravitynet_average_deg"]),
            ("level-first-frame prior", sim["level_prior_deg"]),
            ("head-up prior (mean head up axis)", sim["head_up_prior_deg"]),
        ],
    )
)
print(f"{sim['tracks']} tracks from {sim['clips']}")

# %% [markdown]
# ## 4. Real SLAM on the ARES-tiny test sequences (the honest number)
#
# pycolmap's tracks of the unseen-room test sequences (notebook 20's cache; missing ones are run here). The
# true up in each SLAM frame comes from the Sim(3) alignment of the SLAM track to the ground truth.

# %%
dataset = ensure_dataset(resolve(motions_dir), SynthConfig(seed=seed, scenes=scenes, skip_short=True))
real = gravity_errors_real(dataset, run.model, split, max_sequences)
print(
    markdown_table(
        (
            "sequence",
            "frames",
            "GravityNet (first)",
            "GravityNet (avg)",
            "level prior",
            "head-up prior",
            "SLAM units/m",
        ),
        [
            (
                r["sequence"],
                r["frames"],
                r["gravitynet_first_deg"],
                r["gravitynet_average_deg"],
                r["level_prior_deg"],
                r["head_up_prior_deg"],
                r["slam_units_per_metre"],
            )
            for r in real
        ],
    )
)
real_mean = {k: float(np.mean([r[k] for r in real])) for k in real[0] if k.endswith("_deg")}
real_median = float(np.median([r["gravitynet_first_deg"] for r in real]))
print({k: round(v, 2) for k, v in real_mean.items()}, f"median GravityNet {real_median:.2f} deg")

# %% [markdown]
# ## 5. Reproduced vs paper
#
# The paper reports no angular error for GravityNet, only its effect on T_head in Table 4 (measured in
# notebook 40). The release trains on about 11,600 AMASS sequences for 2000 epochs; ours on 13 clips (about
# 2,700 frames, acrobatics included) for under a minute, so the comparison is of the recipe, not the number.

# %%
paper = [
    (
        "training data",
        "AMASS train (~11.6k sequences)",
        f"{len(pool['R'])} simulated tracks of {len(config.data.sources)} clip folder(s)",
    ),
    ("input", "121 SLAM poses, 18-d steps", "same (first head pose's frame, scale-normalised)"),
    (
        "model",
        "2 layers, 4 heads, d_model 256",
        f"{config.model.n_layers} layers, {config.model.n_heads} heads, d_model {config.model.d_model}",
    ),
    (
        "loss / augmentation",
        "L1, SO(3) + scale [0.1, 10]",
        "same (+ mirror, time reversal, simulated SLAM noise)",
    ),
    ("angular error, held-out clips (sim. SLAM)", "not reported", f"{sim['gravitynet_first_deg']:.1f} deg"),
    (
        "angular error, real SLAM of ARES test",
        "not reported",
        f"{real_mean['gravitynet_first_deg']:.1f} deg (median {real_median:.1f})",
    ),
    (
        "Table 4 effect of G on T_head (ARES)",
        f"{PAPER['table4']['SLAM+S']['ARES/T_head']} -> {PAPER['table4']['SLAM+S+G']['ARES/T_head']} mm",
        "notebook 40",
    ),
]
print(markdown_table(("", "paper / release", f"ours ({profile})"), paper))

# %%
record_figures(
    out,
    gravitynet_run=str(run_path),
    gravitynet_steps=run.step,
    gravitynet_train_seconds=round(train_seconds, 1),
    heldout_gravitynet_deg=round(sim["gravitynet_first_deg"], 2),
    heldout_gravitynet_average_deg=round(sim["gravitynet_average_deg"], 2),
    heldout_level_prior_deg=round(sim["level_prior_deg"], 2),
    heldout_head_up_prior_deg=round(sim["head_up_prior_deg"], 2),
    real_gravitynet_deg=round(real_mean["gravitynet_first_deg"], 2),
    real_gravitynet_median_deg=round(real_median, 2),
    real_level_prior_deg=round(real_mean["level_prior_deg"], 2),
    real_sequences=len(real),
)
assert sim["gravitynet_first_deg"] < 45.0, "GravityNet is no better than a coin toss on held-out clips"

# %% [markdown]
# ## Summary
#
# * GravityNet as the release (121 SLAM poses -> 18-d steps -> 2-layer transformer -> up vector from token
#   0, L1, SO(3) + scale augmentation), trained on simulated-SLAM head tracks of the tiny motion corpus with
#   the ARES-tiny test motions excluded, through the project's one training loop.
# * On held-out clips and on real SLAM it is compared with two priors that need no learning; the per-sequence
#   table shows where it helps (walking) and where tiny data is not enough (acrobatics, a sequence that
#   starts lying on the floor).
# * Library: `cached_run(resolve_config("gravitynet", "tiny"))`, `GravityNet.predict_up(R_slam_head, p_slam)`,
#   `egoego train gravitynet --profile tiny --out RUN`; notebook 40 uses it in the hybrid head pose.
