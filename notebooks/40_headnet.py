# ---
# jupyter:
#   egoego:
#     figures:
#     - training_loss
#     - angular_velocity
#     - step_length
#     - hybrid_tracks
#     - t_head_over_time
#     - fused_rotation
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
    fused_markdown,
    relations_markdown,
    table2_markdown,
    table4_markdown,
)
from egoego_lib.geometry import relative_angle
from egoego_lib.geometry.gravity import gravity_alignment
from egoego_lib.models import num_parameters
from egoego_lib.paths import resolve
from egoego_lib.pipeline import ROWS, Stage1Models, Stage1Options
from egoego_lib.pipeline.stage1 import FUSED_ROW, ROW_NAMES, fused_angular_velocity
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
dataset_dir = ""  # an ARES dataset (egoego synth); empty: the shared one of motions_dir and scenes
scenes = 4
seed = 0
split = "test"
max_sequences = 4  # all four unseen-room test sequences of ARES-tiny (notebook 20 runs SLAM on the same set)
gravity_mode = "first"  # GravityNet on the first 121 SLAM poses (official), "average" (windows every 30), "ensemble" (those read both ways)
headnet_loss = "paper"  # HeadNet's training loss: "paper" (L1 terms) or "release" (squared L2 + quaternion)
headnet_encoder = "features"  # per-pair encoder: "features" (hand-made), "cnn" (learned over the dense flow)
quality_checks = True  # the checks of what training achieved (off in the rehearsal: runs of a few steps)

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
out.mkdir(parents=True, exist_ok=True)
config = resolve_config(
    "headnet",
    profile,
    data=train_data or None,
    steps=train_steps,
    seed=seed,
    headnet_loss=headnet_loss,
    encoder=headnet_encoder,
)
dataset = (  # the full profile's is notebook 10's dataset_dir
    resolve(dataset_dir)
    if dataset_dir
    else ensure_dataset(resolve(motions_dir), SynthConfig(seed=seed, scenes=scenes, skip_short=True))
)
print(
    f"model: d_model {config.model.d_model}, window {config.model.window} pairs, loss {config.model.loss}, "
    f"encoder {config.model.encoder}"
)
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
#
# With `headnet_encoder = "cnn"` the input is instead the flow field itself, pooled to 28 x 28 cells in
# normalized image-plane units, and a small CNN (three stride-2 convolutions over the flow and two
# coordinate channels) learns its own per-pair encoding end to end with the rest of HeadNet: the paper's
# learned flow encoder in small. `bench/bench_stage1.py` reports both encoders side by side.

# %%
rows = training_rows(config.data)
frames = sum(r["frames"] for _, r in rows)
print(f"{len(rows)} training sequences, {frames} frames, from {len({str(f) for f, _ in rows})} datasets")

# %% [markdown]
# ## 2. Training HeadNet (and loading GravityNet)
#
# Through the project's one training loop; runs are cached under `outputs/runs/` by a hash of config and
# data. The loss (`headnet_loss = "paper"`) is the paper's (Sec. 3.1): L = L_dist + L_vel + L_rot, with L1 on
# the step length, L1 on the angular velocity, and |R_pred R_gtᵀ - I|₁ on the rotations integrated over
# each 60-pair window from its ground-truth first rotation. One detail is the release's, not the paper's:
# the step head predicts the step length × 10 (the release's `dist_scale`, printed below), so our L_dist is
# L1 on ten times the step, which weighs it ten times more than the paper's formula does. The release's
# own loss differs again (`headnet_loss = "release"`): squared L2 on the step (also × 10) and on the
# angular velocity, and a quaternion loss Σ(|q_gt* ⊗ q_pred| - [1, 0, 0, 0])² on the rotations.

# %%
head_path = resolve(run_dir) if run_dir else cached_run(config)
grav_path = resolve(gravitynet_run) if gravitynet_run else cached_run(resolve_config("gravitynet", profile))
models = Stage1Models.load(grav_path, head_path)
hist = load_run(head_path).history
train_seconds = hist[-1]["seconds"] if hist else float("nan")
print(
    f"HeadNet {head_path.name}: {num_parameters(models.head) / 1e6:.2f} M parameters, {train_seconds:.0f} s; "
    f"loss {models.head.config.loss!r}, step predicted × {models.head.config.dist_scale:g} (dist_scale); "
    f"height prior {float(models.head.height_prior):.2f} m; GravityNet {grav_path.name}"
)
fig, ax = plt.subplots(figsize=(6, 3.2))
ax.plot([h["step"] for h in hist], [h["loss"] for h in hist])
ax.set(xlabel="optimiser step", ylabel="loss per frame pair", yscale="log", title="HeadNet training loss")
figs.show(fig, "training_loss")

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
for row, style in (("slam", "C1-"), ("full", "C0-"), (FUSED_ROW, "C2--")):
    tr = r0.tracks["official"][row]
    ax[1].plot(
        f / 30,
        np.degrees(relative_angle(tr.R, r0.gt_T_world_head[f, :3, :3])),
        style,
        label=ROW_NAMES[row].split(" (")[0],
    )
ax[1].set(xlabel="time (s)", ylabel="deg", title="head rotation error (official protocol)")
ax[1].legend(fontsize=8)
figs.show(fig, "angular_velocity")

# %% [markdown]
# ## 4. The hybrid by hand, for one sequence
#
# The library's `hybrid_tracks` builds Table 4's rows from three small pieces of maths. Here they are in
# plain numpy on the first test sequence, each compared with what the library computed (the Checks cell
# asserts that they agree).
#
# **Gravity.** GravityNet predicts the up vector u in the SLAM frame. The rotation that takes u onto the
# world's +z about the axis u × z (Rodrigues' formula for aligning two unit vectors, with v = u × z and
# c = u · z) is R_g = I + [v]× + [v]×² / (1 + c); the SLAM positions become P_t = R_g P̂_t.
#
# **Scale.** HeadNet predicts the camera's step length d_t (metres per frame); SLAM's steps are
# d^s_t = |P_{t+1} - P_t| in SLAM units. One scale per sequence: s = mean(d) / mean(d^s), metres per SLAM
# unit, over the frame pairs SLAM covers.
#
# **Rotations.** HeadNet predicts the head's angular velocity ω_t in its own frame (rad/s); integrating it
# from the first head rotation (the ground truth's, in the official protocol) gives
# R_{t+1} = R_t exp([ω_t]× Δt), Δt = 1/30 s, with exp of a rotation vector w = θk by Rodrigues again:
# exp([w]×) = I + sin θ [k]× + (1 - cos θ) [k]×².

# %%
ev = r0.evidence


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


# gravity: the Rodrigues rotation taking GravityNet's up onto +z
u = ev.up_slam / np.linalg.norm(ev.up_slam)
v, c = np.cross(u, [0.0, 0.0, 1.0]), u[2]
R_g = np.eye(3) + skew(v) + skew(v) @ skew(v) / (1 + c)

# scale: mean HeadNet step over mean SLAM step, on the pairs SLAM covers
pairs = ev.valid[:-1] & ev.valid[1:]
d_slam = np.linalg.norm(np.diff(ev.T_slam_cam[:, :3, 3], axis=0), axis=1)  # SLAM units per frame
s = ev.step[pairs].mean() / d_slam[pairs].mean()


# rotations: R_{t+1} = R_t exp([w_t]x dt), from the true first head rotation (official protocol)
def so3_exp(w):
    theta = np.linalg.norm(w)
    if theta < 1e-12:
        return np.eye(3)
    K = skew(w / theta)
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


R_int = [r0.gt_T_world_head[0, :3, :3]]
for w in ev.omega:
    R_int.append(R_int[-1] @ so3_exp(w / ev.fps))
R_int = np.stack(R_int)

# the library's: its gravity rotation, its scale, and the official full track's rotations and heights
full = r0.tracks["official"]["full"]
heads = ev.head_slam(s)[full.frames, :3, 3]  # SLAM camera -> head joint, positions in metres
height = ((heads - heads[0]) @ R_g.T)[:, 2] + r0.gt_T_world_head[full.frames[0], 2, 3]  # yaw keeps heights
hand_vs_library = {
    "gravity rotation R_g": np.abs(R_g - gravity_alignment(ev.up_slam)).max(),
    "R_g u - z": np.abs(R_g @ u - [0.0, 0.0, 1.0]).max(),
    "scale s (m per SLAM unit)": abs(s - ev.scale),
    "integrated rotations": np.abs(R_int[full.frames] - full.R).max(),
    "gravity-aligned head heights (m)": np.abs(height - full.p[:, 2]).max(),
}
print(
    f"{r0.id}: s = {s:.4f} m per SLAM unit (Sim(3) alignment: {s / (1 + r0.diagnostics['scale_rel_err']):.4f})"
)
print(
    markdown_table(
        ("by hand vs library", "largest difference"), [(k, f"{x:.1e}") for k, x in hand_vs_library.items()]
    )
)

# %% [markdown]
# The scale is a ratio of means, so HeadNet's steps need not be right frame by frame, only on average. The
# plot shows SLAM's steps times s, HeadNet's own steps and the true ones over time.

# %%
step_gt = r0.step_gt
fig, ax = plt.subplots(figsize=(11, 3.6))
tt = np.arange(len(step_gt)) / ev.fps
ax.plot(tt, 1000 * step_gt, "k-", lw=2, label="ground truth")
ax.plot(tt, 1000 * ev.step, "C0-", lw=1.2, label="HeadNet")
ax.plot(tt[pairs], 1000 * s * d_slam[pairs], "C1-", lw=1.2, label="SLAM × s")
ax.set(
    xlabel="time (s)", ylabel="camera step (mm per frame)", title=f"{r0.id}: step length, s = {s:.3f} m/unit"
)
ax.legend(fontsize=8)
figs.show(fig, "step_length")

# %% [markdown]
# ## 5. The hybrid tracks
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
# ## 6. Table 4 and Table 2, both protocols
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
# ### Beyond the paper: a fused rotation
#
# The full model throws SLAM's rotations away, even where SLAM tracks well (and on these renders it
# mostly does). The fused row keeps the full model's translation and integrates, frame pair by frame pair,
# SLAM's relative head rotation where both frames are in SLAM's main segment and its step agrees with
# HeadNet's within 5 degrees (chosen on sequences of unseen motions outside the test split); across a
# SLAM outlier frame it interpolates between SLAM's poses on either side when HeadNet or SLAM's
# neighbouring steps vouch for them, and it takes HeadNet's angular velocity elsewhere (a jump of SLAM's
# map, lost frames). It starts where SLAM's rows start (official: the true head rotation at SLAM's first
# frame), and inside a consistent stretch it is SLAM's own rotation.
# It is reported as its own row, never in place of the paper's full model, beside the two rotations it
# chooses between in the same world (SLAM's: the +S+G row); the plot marks the pairs that took HeadNet's
# step. A switch cannot undo SLAM's slow, locally consistent drift (each step agrees with HeadNet's), nor
# know that HeadNet is the one that is wrong in a fast turn: where the fused row loses to SLAM, look for
# those two.

# %%
display(Markdown("**Fused rotation (not in the paper)**\n\n" + fused_markdown(metrics)))
_, from_slam = fused_angular_velocity(ev := r0.evidence)
fig, ax = plt.subplots(figsize=(11, 3.4))
for row, style in (("slam", "C1-"), ("full", "C0-"), (FUSED_ROW, "C2--")):
    tr = r0.tracks["official"][row]
    err = np.degrees(relative_angle(tr.R, r0.gt_T_world_head[tr.frames, :3, :3]))
    ax.plot(tr.frames / 30, err, style, lw=1.3, label=ROW_NAMES[row].split(" (")[0])
covered = ev.valid[:-1] & ev.valid[1:]
for t_pair in np.flatnonzero(covered & ~from_slam):
    ax.axvspan(t_pair / 30, (t_pair + 1) / 30, color="0.85", lw=0)
ax.set(
    xlabel="time (s)",
    ylabel="head rotation error (deg)",
    title=f"{r0.id} (official): grey = pairs where the fusion took HeadNet's step "
    f"({(covered & ~from_slam).sum()} of {covered.sum()})",
)
ax.legend(fontsize=8)
figs.show(fig, "fused_rotation")

# %% [markdown]
# T_head is a mean over frames; here is the per-frame head position error behind it for Table 4's rows on
# the first test sequence (after the metric's preprocessing: each track's frame-0 x, y zeroed). Log scale:
# the "SLAM" row, in SLAM units taken as metres, is off by metres. "+S+G" and the full model share their
# translation (they differ in rotation only), so their lines coincide; every row starts at 0 at frame 0.

# %%


def head_error_mm(track):
    """Per-frame head position error of a track, mm, as T_head computes it before averaging."""
    g = r0.gt_T_world_head[track.frames, :3, 3]
    return 1000 * np.linalg.norm(
        (track.p - [track.p[0, 0], track.p[0, 1], 0.0]) - (g - [g[0, 0], g[0, 1], 0.0]), axis=1
    )


fig, axes = plt.subplots(1, 2, figsize=(13, 4), sharey=True)
for ax, variant in zip(axes, ("official", "gt_free+yaw"), strict=True):
    for k, row in enumerate(ROWS):
        tr = r0.tracks[variant][row]
        ax.plot(tr.frames / 30, head_error_mm(tr), f"C{k}-", lw=1.2, label=ROW_NAMES[row])
    ax.set(xlabel="time (s)", yscale="log", ylim=(1, None), title=f"{variant}: {r0.id}")
    ax.legend(fontsize=8)
axes[0].set_ylabel("head position error (mm)")
figs.show(fig, "t_head_over_time")

# %% [markdown]
# ## 7. Reproduced vs paper
#
# Where the numbers differ from the paper, the reasons are structural rather than noise. (1) pycolmap's
# rotations are accurate on these renders (notebook 20, section 4), so HeadNet's integrated
# rotation has little to improve and can drift by more than SLAM's error (compare the full model's
# O_head with SLAM's below). (2) In the official protocol the "SLAM" and "+S" rows are placed on the
# ground-truth first head pose, which with accurate SLAM rotations already gives them the true gravity, so
# GravityNet can only lose there; in the GT-free protocol G competes with the level-first-frame prior
# instead. (3) A handful of test sequences (counted in the table's header) from the few data_tiny clips,
# acrobatics included: large per-sequence variance.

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
    (
        "GravityNet error on real SLAM, mean / median (deg)",
        "-",
        f"{d['gravity_err_deg']:.1f} / {d['gravity_err_deg_median']:.1f} "
        f"(level prior median {d['level_prior_err_deg_median']:.1f})",
    ),
]
print(markdown_table(("", "paper (ARES)", f"ours ({profile}, {len(results)} sequences)"), paper))

# %% [markdown]
# ## Summary
#
# * HeadNet (flow features -> 2-layer transformer -> head angular velocity and step length), trained through
#   the one training loop on tiny ARES, turns monocular SLAM's arbitrary scale into metres with one ratio of
#   mean steps; GravityNet's up vector and HeadNet's integrated rotations complete the hybrid (section 4
#   does all three by hand).
# * The GT-free protocol is what a user gets from `egoego head VIDEO --out head.npz` (the library's
#   `estimate_head`); its as-is numbers include the unknown heading, the yaw-aligned ones show what a
#   ground-truth heading would buy.

# %%
o, p4 = ours["official"], PAPER["table4"]
g_change = "cuts" if o["slam+S+G"]["T_head"] < o["slam+S"]["T_head"] else "raises"
display(
    Markdown(
        f"* Official protocol, {len(results)} sequences: HeadNet's scale (+S) takes T_head from "
        f"{o['slam']['T_head']:.0f} to {o['slam+S']['T_head']:.0f} mm (the paper: "
        f"{p4['SLAM']['ARES/T_head']} to {p4['SLAM+S']['ARES/T_head']}); GravityNet (+S+G) then {g_change} it to "
        f"{o['slam+S+G']['T_head']:.0f} mm (the paper: {p4['SLAM+S+G']['ARES/T_head']}). HeadNet's rotations "
        f"give the full model an O_head of {o['full']['O_head']:.3f} against SLAM's {o['slam']['O_head']:.3f} "
        f"(the paper: {p4['Full model']['ARES/O_head']} against {p4['SLAM']['ARES/O_head']}).\n"
        f"* GT-free: the full model's T_head is {ours['gt_free']['full']['T_head']:.0f} mm as is and "
        f"{ours['gt_free+yaw']['full']['T_head']:.0f} mm after the oracle yaw."
    )
)

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/40_headnet.ipynb outputs/try/40_headnet_average.ipynb -p gravity_mode average -p out_dir outputs/try/40_average`:
#   GravityNet on windows every 30 poses, averaged, instead of the first 121 poses only. Only sequences
#   longer than 121 frames can change (on ARES-tiny, the longest one): compare its "GravityNet (deg)"
#   column and the +S+G rows of Table 4.
# * `papermill notebooks/40_headnet.ipynb outputs/try/40_headnet_release_loss.ipynb -p headnet_loss release -p out_dir outputs/try/40_release_loss`:
#   HeadNet retrained (about a minute) with the release's loss, squared L2 and a quaternion loss, instead
#   of the paper's L1 terms. Squared errors weigh the rare fast turns more: watch the angular-velocity
#   error of section 3 and the full model's O_head.
# * `papermill notebooks/40_headnet.ipynb outputs/try/40_headnet_cnn.ipynb -p headnet_encoder cnn -p out_dir outputs/try/40_cnn`:
#   HeadNet with the learned CNN encoder over the dense flow field instead of the hand-made features
#   (a few minutes of training). Compare the angular-velocity and scale errors of section 3 and the full
#   model's rows; `bench/bench_stage1.py` prints both encoders side by side.
# * `papermill notebooks/40_headnet.ipynb outputs/try/40_headnet_steps.ipynb -p train_steps 200 -p out_dir outputs/try/40_steps`:
#   a sixth of the training (about 10 s). The angular-velocity errors of section 3 grow, and with them,
#   a little, the full model's O_head (errors in ω accumulate along the integration); "+S" does not
#   suffer: the scale needs only the mean step, which a short training already gets right.

# %% [markdown]
# ## Checks
#
# These cells check the run and record its key numbers for the summary; nothing to learn here.

# %%
if quality_checks:
    assert hist[-1]["loss"] < 0.7 * hist[0]["loss"], "HeadNet did not learn"
assert all(d < 1e-6 for d in hand_vs_library.values()), f"the by-hand hybrid differs: {hand_vs_library}"
for row in ROWS:  # the per-frame errors average to the table's T_head
    assert (
        abs(head_error_mm(r0.tracks["official"][row]).mean() - r0.metrics[f"official/{row}"]["T_head"]) < 1e-6
    )
record_figures(
    out,
    headnet_run=str(head_path),
    headnet_train_seconds=round(train_seconds, 1),
    training_sequences=len(rows),
    test_sequences=len(results),
    table4={v: {r: {m: round(x, 4) for m, x in ours[v][r].items()} for r in ROWS} for v in ours},
    relations={v: {k: bool(x["holds"]) for k, x in rs.items()} for v, rs in metrics["_relations"].items()},
    fused_o_head={v: round(metrics[f"{v}/{FUSED_ROW}"]["O_head"], 4) for v in ours},
    headnet_encoder=models.head.config.encoder,
    omega_err_deg_s=round(d["omega_err_deg_s"], 2),
    abs_scale_rel_err=round(d["abs_scale_rel_err"], 4),
    gravity_err_deg=round(d["gravity_err_deg"], 2),
)
# robust facts of a trained HeadNet: its scale beats taking SLAM units as metres by far; rotations stay bounded
if quality_checks:
    assert ours["official"]["slam+S"]["T_head"] < ours["official"]["slam"]["T_head"]
assert all(np.isfinite(x[m]) for v in ours.values() for x in v.values() for m in ("O_head", "T_head"))
