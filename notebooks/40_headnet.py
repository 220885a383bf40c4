# ---
# jupyter:
#   egoego:
#     figures:
#     - training_loss
#     - angular_velocity
#     - hybrid_tracks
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
# # 40 · HeadNet and the hybrid head pose: Tables 2 and 4
#
# HeadNet reads optical flow and predicts the head's angular velocity and its per-frame step length (paper
# Sec. 3.1, "Head Pose Estimation"). Its step lengths give monocular SLAM its metric **scale** ("S" of
# Table 4), GravityNet (notebook 30) its **gravity** ("G"), and its integrated angular velocity replaces
# SLAM's rotations in the **full model**; the hybrid head track is what stage 2 turns into a body. This
# notebook trains HeadNet on ARES-tiny's training rooms (the paper trains one HeadNet per dataset), then
# reproduces **Table 4** (SLAM, +S, +S+G, full) and **Table 2** (SLAM vs ours) on the unseen-room test
# sequences, for both protocols: `official` (what the release does at test time: the ground-truth first
# head pose and a yaw alignment to the ground-truth track) and `gt_free` (no ground truth at all; also shown
# after an oracle yaw alignment, so one sees what a ground-truth heading buys).

# %%
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.atomic import write_json_atomic
from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage1 import (
    VARIANT_NAMES,
    evaluate_stage1,
    relations_markdown,
    table2_markdown,
    table4_markdown,
)
from egoego_lib.geometry import relative_angle
from egoego_lib.models import num_parameters
from egoego_lib.paths import resolve
from egoego_lib.pipeline import ROWS, Stage1Models, Stage1Options
from egoego_lib.pipeline.stage1 import ROW_NAMES
from egoego_lib.synth import SynthConfig, ensure_dataset
from egoego_lib.train import cached_run, load_run, resolve_config
from egoego_lib.train.head_data import training_rows
from egoego_lib.workbook import Figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/40_headnet"
train_data = []  # ARES dataset folders to train HeadNet on; empty: the profile's (ARES-tiny train + 8 rooms)
train_steps = None  # override the profile's optimiser steps
run_dir = ""  # a trained HeadNet run to use instead of training
gravitynet_run = ""  # a trained GravityNet run; empty: the profile's cached run (notebook 30)
motions_dir = "data_tiny/clips"  # the ARES-tiny dataset (shared with notebooks 10, 20, 30)
scenes = 4
seed = 0
split = "test"
max_sequences = 4  # all four unseen-room test sequences of ARES-tiny
gravity_mode = "first"  # GravityNet on the first 121 SLAM poses (official) or "average"

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
out.mkdir(parents=True, exist_ok=True)
config = resolve_config("headnet", profile, data=train_data or None, steps=train_steps, seed=seed)
dataset = ensure_dataset(resolve(motions_dir), SynthConfig(seed=seed, scenes=scenes, skip_short=True))
print(f"model: d_model {config.model.d_model}, window {config.model.window} pairs, loss {config.model.loss}")
print(f"features: {config.model.features}")

# %% [markdown]
# ## 1. Training data: ARES sequences as flow features
#
# The tiny profile trains on ARES-tiny's three training rooms plus eight more procedural rooms with every
# data_tiny window placed twice (rendered once, cached). Sequences showing a motion window of the test
# sequences are left out, so no test motion is trained on. Per frame pair, the input is 533 numbers from
# OpenCV DIS flow at 112 px (the paper: a frozen ImageNet ResNet-18 of RAFT flow, whose weights cannot be
# downloaded here): a 16 x 16 grid of mean flow, 12 global statistics, and two least-squares rigid-motion
# fits with the known intrinsics (an analytic estimate of the camera's rotation). Targets: the head's local
# angular velocity (rad/s) and the camera's step length (m/frame) from the ground truth.

# %%
rows = training_rows(config.data)
frames = sum(r["frames"] for _, r in rows)
print(f"{len(rows)} training sequences, {frames} frames, from {len({str(f) for f, _ in rows})} datasets")

# %% [markdown]
# ## 2. Training HeadNet (and loading GravityNet)
#
# Through the project's one training loop; runs are cached under `outputs/runs/` by a hash of config and
# data. Loss (paper): L1 on the step length x 10, L1 on the angular velocity, and |R_pred R_gt^T - I|_1 on
# the rotations integrated over each 60-pair window from its ground-truth first rotation.

# %%
head_path = resolve(run_dir) if run_dir else cached_run(config)
grav_path = resolve(gravitynet_run) if gravitynet_run else cached_run(resolve_config("gravitynet", profile))
models = Stage1Models.load(grav_path, head_path)
hist = load_run(head_path).history
train_seconds = hist[-1]["seconds"] if hist else float("nan")
print(
    f"HeadNet {head_path.name}: {num_parameters(models.head) / 1e6:.2f} M parameters, {train_seconds:.0f} s; "
    f"height prior {float(models.head.height_prior):.2f} m; GravityNet {grav_path.name}"
)
fig, ax = plt.subplots(figsize=(6, 3.2))
ax.plot([h["step"] for h in hist], [h["loss"] for h in hist])
ax.set(xlabel="optimiser step", ylabel="loss per frame pair", yscale="log", title="HeadNet training loss")
figs.show(fig, "training_loss")
assert hist[-1]["loss"] < 0.7 * hist[0]["loss"], "HeadNet did not learn"

# %% [markdown]
# ## 3. HeadNet on the test sequences
#
# SLAM (pycolmap, cached by notebook 20), flow features (cached), HeadNet and GravityNet on the unseen-room
# sequences. Per sequence: angular-velocity error, step-length error, the scale error against the Sim(3)
# alignment of SLAM to the ground truth (the scale HeadNet has to find), and the gravity error of GravityNet
# and of the level-first-frame prior.

# %%
metrics, results = evaluate_stage1(
    dataset,
    models,
    split,
    max_sequences,
    options=Stage1Options(gravity_mode=gravity_mode),
    profile=profile,
    seed=seed,
)
diag_cols = (
    ("omega_err_deg_s", "omega err (deg/s)"),
    ("omega_gt_deg_s", "|omega| GT (deg/s)"),
    ("step_gt_mm", "step GT (mm)"),
    ("scale_rel_err", "scale err"),
    ("gravity_err_deg", "GravityNet (deg)"),
    ("level_prior_err_deg", "level prior (deg)"),
)
print(
    markdown_table(
        ("sequence", *(name for _, name in diag_cols)),
        [(r.id, *(r.diagnostics[k] for k, _ in diag_cols)) for r in results],
    )
)
r0 = results[0]
t = np.arange(len(r0.omega_gt)) / 30
f = r0.tracks["official"]["full"].frames
fig, ax = plt.subplots(1, 2, figsize=(13, 3.8))
for k, c in enumerate("xyz"):
    ax[0].plot(t, np.degrees(r0.omega_gt[:, k]), f"C{k}-", lw=1.5, label=f"GT {c}")
    ax[0].plot(t, np.degrees(r0.evidence.omega[:, k]), f"C{k}--", lw=1, label=f"HeadNet {c}")
ax[0].set(xlabel="time (s)", ylabel="deg/s", title=f"{r0.id}: head angular velocity (local frame)")
ax[0].legend(fontsize=7, ncol=2)
for row, style in (("slam", "C1-"), ("full", "C0-")):
    tr = r0.tracks["official"][row]
    ax[1].plot(
        f / 30, np.degrees(relative_angle(tr.R, r0.gt_T_world_head[f, :3, :3])), style, label=ROW_NAMES[row]
    )
ax[1].set(xlabel="time (s)", ylabel="deg", title="head rotation error (official protocol)")
ax[1].legend()
figs.show(fig, "angular_velocity")

# %% [markdown]
# ## 4. The hybrid tracks
#
# Top view of one test sequence: the ground-truth head (black) and Table 4's rows, in the official protocol
# and in the GT-free one (after the oracle yaw, otherwise the heading is arbitrary). "SLAM" takes SLAM's
# units as metres (off by the arbitrary SLAM scale); "+S" rescales it with HeadNet's steps; "+S+G" also
# rotates it onto GravityNet's gravity.

# %%
fig, axes = plt.subplots(1, 2, figsize=(13, 5))
for ax, variant in zip(axes, ("official", "gt_free+yaw"), strict=True):
    gt = r0.gt_T_world_head[f, :3, 3]
    ax.plot(gt[:, 0] - gt[0, 0], gt[:, 1] - gt[0, 1], "k-", lw=2.5, label="ground truth")
    for k, row in enumerate(ROWS[1:]):
        p = r0.tracks[variant][row].p
        ax.plot(p[:, 0] - p[0, 0], p[:, 1] - p[0, 1], f"C{k + 1}-", lw=1.2, label=ROW_NAMES[row])
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x (m)", ylabel="y (m)", title=f"{variant}: {r0.id}")
    ax.legend(fontsize=8)
figs.show(fig, "hybrid_tracks")

# %% [markdown]
# ## 5. Table 4 and Table 2, both protocols
#
# Metrics as the release (each track's frame-0 x, y zeroed; O_head = mean |I - R_pred R_gt^T|_F; T_head in
# mm), per sequence on the frames SLAM covers, averaged over the test sequences. The paper's numbers are
# ARES with DROID-SLAM; the relations below are the paper's claims, checked on our numbers.

# %%
display(Markdown("**Table 4 (head-pose ablation)**\n\n" + table4_markdown(metrics)))
display(Markdown("**Table 2 (head pose: SLAM vs ours)**\n\n" + table2_markdown(metrics)))
display(Markdown("**The paper's relations**\n\n" + relations_markdown(metrics)))
print({k: v for k, v in VARIANT_NAMES.items()})
write_json_atomic(out / "stage1_metrics.json", metrics)

# %% [markdown]
# ## 6. Reproduced vs paper
#
# Where the numbers differ from the paper, the reasons are structural rather than noise. (1) pycolmap on
# clean renders gets accurate SLAM rotations (the "SLAM O_head" row below), so the paper's premise that
# SLAM rotations are poor need not hold here (its DROID-SLAM O_head likely comes from reading DROID's
# quaternions in the wrong order, reference section 6), and HeadNet's integrated rotation can drift by more
# than SLAM's error (compare the full model's O_head with SLAM's). (2) In
# the official protocol the "SLAM" and "+S" rows are placed on the ground-truth first head pose, which with
# accurate SLAM rotations already gives them the true gravity, so GravityNet can only lose there; in the
# GT-free protocol G competes with the level-first-frame prior instead. (3) A handful of test sequences
# (counted in the table's header) from the few data_tiny clips, acrobatics included: large per-sequence
# variance.

# %%
ours = {v: {r: metrics[f"{v}/{r}"] for r in ROWS} for v in ("official", "gt_free", "gt_free+yaw")}
d = metrics["_diagnostics"]
paper = [
    ("SLAM backend", "DROID-SLAM", "pycolmap 4 (GLOMAP), CPU"),
    ("flow / features", "RAFT + frozen ResNet-18", "DIS + grid, statistics, rigid fits"),
    ("HeadNet training data", "ARES train (9.2k sequences)", f"{len(rows)} tiny-ARES sequences"),
    *(
        (
            f"Table {t} {label} {m}{' (mm)' if m == 'T_head' else ''}",
            f"{PAPER[f'table{t}'][key][f'ARES/{m}']}",
            f"{ours['official'][row][m]:.{1 if m == 'T_head' else 3}f} (official)",
        )
        for t, label, key, row, m in (
            (4, "SLAM", "SLAM", "slam", "T_head"),
            (4, "+S", "SLAM+S", "slam+S", "T_head"),
            (4, "+S+G", "SLAM+S+G", "slam+S+G", "T_head"),
            (4, "full", "Full model", "full", "O_head"),
            (2, "SLAM", "DROID-SLAM", "slam", "O_head"),
        )
    ),
    (
        "GT-free full T_head / O_head",
        "-",
        f"{ours['gt_free']['full']['T_head']:.0f} / {ours['gt_free']['full']['O_head']:.2f}",
    ),
    (
        "... after oracle yaw",
        "-",
        f"{ours['gt_free+yaw']['full']['T_head']:.0f} / {ours['gt_free+yaw']['full']['O_head']:.2f}",
    ),
    ("HeadNet scale error |s / s_true - 1|", "-", f"{d['abs_scale_rel_err']:.3f}"),
    ("GravityNet error on real SLAM (deg)", "-", f"{d['gravity_err_deg']:.1f}"),
]
print(markdown_table(("", "paper (ARES)", f"ours ({profile}, {len(results)} sequences)"), paper))

# %%
record_figures(
    out,
    headnet_run=str(head_path),
    headnet_train_seconds=round(train_seconds, 1),
    training_sequences=len(rows),
    test_sequences=len(results),
    table4={v: {r: {m: round(x, 4) for m, x in ours[v][r].items()} for r in ROWS} for v in ours},
    relations={v: {k: bool(x["holds"]) for k, x in rs.items()} for v, rs in metrics["_relations"].items()},
    omega_err_deg_s=round(d["omega_err_deg_s"], 2),
    abs_scale_rel_err=round(d["abs_scale_rel_err"], 4),
    gravity_err_deg=round(d["gravity_err_deg"], 2),
)
# robust facts: HeadNet's scale beats taking SLAM units as metres by far; rotations stay bounded
assert ours["official"]["slam+S"]["T_head"] < ours["official"]["slam"]["T_head"]
assert all(np.isfinite(x[m]) for v in ours.values() for x in v.values() for m in ("O_head", "T_head"))

# %% [markdown]
# ## Summary
#
# * HeadNet (flow features -> 2-layer transformer -> head angular velocity and step length), trained through
#   the one training loop on tiny ARES, turns monocular SLAM's arbitrary scale into metres (Table 4's "+S"
#   row: the largest gain, as in the paper).
# * GravityNet and HeadNet's rotations do not beat what the official protocol hands the SLAM rows (the
#   ground-truth first head pose) when the SLAM rotations are as accurate as pycolmap's on clean renders;
#   the relation checks say so with the numbers, per protocol.
# * The GT-free protocol is what a user gets from `egoego head VIDEO --out head.npz` (the library's
#   `estimate_head`); its as-is numbers include the unknown heading, the yaw-aligned ones show what a
#   ground-truth heading would buy.
