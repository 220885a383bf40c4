# ---
# jupyter:
#   egoego:
#     figures:
#     - training_tracks
#     - training_loss
#     - gravity_side_view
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
# translation onto it is the **"G" of Table 4** (notebook 40 measures what it does to T_head). The
# release trains it on AMASS head trajectories with a random rotation and scale; here it trains on the
# head trajectories of `data_tiny`'s train clips run through **simulated SLAM** (drift, jitter) with the same
# augmentation, never on the motions of the ARES-tiny test sequences. This notebook trains it, measures its
# angular error on held-out clips and, the honest number, on the real pycolmap SLAM of the ARES-tiny test
# sequences (SLAM results shared with notebook 20), against two ground-truth-free priors.

# %%
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.conventions import R_HEAD_CAM, UP
from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage1 import gravity_errors_real, gravity_errors_simulated, sequence_slam, split_rows
from egoego_lib.geometry.gravity import gravity_alignment
from egoego_lib.models import num_parameters
from egoego_lib.motion import load_clips
from egoego_lib.paths import resolve
from egoego_lib.pipeline.stage1 import level_prior_up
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
dataset_dir = ""  # an ARES dataset (egoego synth); empty: the shared one of motions_dir and scenes
scenes = 4
seed = 0
split = "test"
max_sequences = 4  # real SLAM on the ARES test sequences (cached; notebook 20 runs the same 4)
side_view_sequence = (
    ""  # the test sequence of the side view (section 5); empty: the one that travels farthest
)
quality_checks = True  # the checks of what training achieved (off in the rehearsal: runs of a few steps)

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
pool, examples = augmented_examples(config.data, config.model.window, seed)  # at most 2048 of the pool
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

# %% [markdown]
# ## 3. Held-out clips, simulated SLAM
#
# Clips never trained on, each through simulated SLAM with several random gauges. Two priors that need no
# learning: the **level prior** (the first camera looks horizontally; notebook 40's GT-free "SLAM" rows use
# it) and the **head-up prior** (the head's own up axis, averaged over the track). `first`: GravityNet on
# the first 121 poses (official); `average`: windows every 30 frames, averaged (longer clips only);
# `ensemble` (not in the release): those windows each read forwards and backwards in time, all averaged.
# The up of a track played backwards is the same, but the model (trained on both directions) sees a
# different input, so its errors partly cancel.

# %%
heldout = load_clips(heldout_data, heldout_split)
sim = gravity_errors_simulated(run.model, heldout, seeds=heldout_seeds)
print(
    markdown_table(
        ("estimate", "mean angular error (deg)"),
        [
            ("GravityNet, first 121 poses (official)", sim["gravitynet_first_deg"]),
            ("GravityNet, averaged windows", sim["gravitynet_average_deg"]),
            ("GravityNet, windows both ways (ensemble)", sim["gravitynet_ensemble_deg"]),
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
# true up in each SLAM frame comes from the best constant rotation between SLAM's camera orientations and
# the true ones (`SlamEvaluation.rotation_offset`), not from the Sim(3) fitted on positions, which a nearly
# straight walk leaves loose by tens of degrees about its direction (notebook 20's "rot °" column). What
# differs from the simulated tracks of section 3: the motions (a cartwheel, a get-up that starts lying on
# the floor) and SLAM's own failures where it faces a plain wall (notebook 20, section 4).

# %%
dataset = (  # the full profile's is notebook 10's dataset_dir
    resolve(dataset_dir)
    if dataset_dir
    else ensure_dataset(resolve(motions_dir), SynthConfig(seed=seed, scenes=scenes, skip_short=True))
)
real = gravity_errors_real(dataset, run.model, split, max_sequences)
print(
    markdown_table(
        (
            "sequence",
            "frames",
            "GravityNet (first)",
            "GravityNet (avg)",
            "GravityNet (ensemble)",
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
                r["gravitynet_ensemble_deg"],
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
ensemble_median = float(np.median([r["gravitynet_ensemble_deg"] for r in real]))
level_median = float(np.median([r["level_prior_deg"] for r in real]))
print(
    {k: round(v, 2) for k, v in real_mean.items()},
    f"median GravityNet {real_median:.2f} deg (ensemble {ensemble_median:.2f}), level prior {level_median:.2f}",
)

# %% [markdown]
# ## 5. A track before and after gravity alignment
#
# One SLAM track seen from the side (by default the test sequence that travels farthest). Before: SLAM's own z axis taken as up (what a track without gravity
# alignment gives; the SLAM frame is the first camera's, so its z axis points forward, not up). After:
# rotated by `R_g`, the rotation that takes an up estimate onto +z, for GravityNet's up, the level prior
# and the true up, beside the ground-truth camera path. The horizontal axis is the distance along the
# main direction of travel (so the unknown heading does not matter), the vertical axis the height above
# the start; positions in metres (the SLAM track scaled by the Sim(3) scale of notebook 20).


# %%
def travel(row):
    """Largest horizontal distance of the true camera from its start, metres."""
    p = sequence_slam(dataset, row).input.T_world_cam[:, :2, 3]
    return float(np.linalg.norm(p - p[0], axis=1).max())


candidates = split_rows(dataset, split) if side_view_sequence else split_rows(dataset, split, max_sequences)
side_row = (
    next((r for r in candidates if r["id"] == side_view_sequence), None)
    if side_view_sequence
    else max(candidates, key=travel)
)
if side_row is None:
    raise ValueError(f"side_view_sequence {side_view_sequence!r} is not a {split} sequence of {dataset}")
side_seq = side_row["id"]
side = sequence_slam(dataset, side_row)
main = side.result.segment == side.result.main_segment.index
T_slam = side.result.T_slam_cam[main]
P = (T_slam[:, :3, 3] - T_slam[0, :3, 3]) * side.evaluation.metrics.scale  # metres, SLAM axes
P_gt = side.input.T_world_cam[main, :3, 3] - side.input.T_world_cam[main][0, :3, 3]
ups = {
    "GravityNet": run.model.predict_up(T_slam[:, :3, :3] @ np.asarray(R_HEAD_CAM).T, T_slam[:, :3, 3]),
    "level prior": level_prior_up(T_slam),
    "true up": side.evaluation.true_up,
}


def along_and_height(Q):
    """Distance along the main horizontal direction of travel, and height (z)."""
    xy = Q[:, :2] - Q[:, :2].mean(0)
    direction = np.linalg.svd(xy, full_matrices=False)[2][0]
    a = (Q[:, :2] - Q[0, :2]) @ direction
    return a * (1 if a.max() >= -a.min() else -1), Q[:, 2]


def angle(u, v):
    return float(np.degrees(np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))))


fig, ax = plt.subplots(1, 2, figsize=(13, 4.2))
ax[0].plot(*along_and_height(P_gt), "k-", lw=2.5, label="ground truth")
ax[0].plot(*along_and_height(P), "C3-", label=f"SLAM z as up ({angle(UP, ups['true up']):.0f}° off)")
ax[0].set(xlabel="along the path (m)", ylabel="height above the start (m)", title=f"before: {side_seq}")
ax[1].plot(*along_and_height(P_gt), "k-", lw=2.5, label="ground truth")
for k, (name, u) in enumerate(ups.items()):
    R_g = gravity_alignment(u)
    label = name if name == "true up" else f"{name} ({angle(u, ups['true up']):.1f}° off)"
    ax[1].plot(*along_and_height(P @ R_g.T), f"C{k}-", label=label)
ax[1].set(
    xlabel="along the path (m)", ylabel="height (m)", title="after: P_t = R_g P_t, for each up estimate"
)
for a in ax:
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
figs.show(fig, "gravity_side_view")

# %% [markdown]
# With the true up, the aligned track lies on the ground truth (up to SLAM's centimetre error): a walking
# head stays at about the same height. An up estimate off by θ tilts the path: over a horizontal distance
# d the height drifts by about d·tan θ, which is what the "G" row of Table 4 pays in T_head.

# %% [markdown]
# ## 6. Reproduced vs paper
#
# The paper reports no angular error for GravityNet, only its effect on T_head in Table 4 (measured in
# notebook 40). The release trains on about 11,600 AMASS sequences for 2000 epochs; ours on data_tiny's few
# train clips (acrobatics included) for about a minute (the table gives the counts), so the comparison is
# of the recipe, not the number.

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

# %% [markdown]
# ## Summary
#
# * GravityNet as the release (121 SLAM poses -> 18-d steps -> 2-layer transformer -> up vector from token
#   0, L1, SO(3) + scale augmentation), trained on simulated-SLAM head tracks of the tiny motion corpus with
#   the ARES-tiny test motions excluded, through the project's one training loop.
# * Library: `cached_run(resolve_config("gravitynet", "tiny"))`, `GravityNet.predict_up(R_slam_head, p_slam)`,
#   `egoego train gravitynet --profile tiny --out RUN`; notebook 40 uses it in the hybrid head pose.

# %%
better = [r["sequence"] for r in real if r["gravitynet_first_deg"] < r["level_prior_deg"]]
worst = max(real, key=lambda r: r["gravitynet_first_deg"])
verdict = "beats" if real_mean["gravitynet_first_deg"] < real_mean["level_prior_deg"] else "loses to"
display(
    Markdown(
        f"* On held-out clips through simulated SLAM, GravityNet is off by {sim['gravitynet_first_deg']:.1f}° "
        f"on average, against {sim['level_prior_deg']:.1f}° for the level prior and "
        f"{sim['head_up_prior_deg']:.1f}° for the head-up prior.\n"
        f"* On real SLAM of the {len(real)} ARES-tiny test sequences it is off by "
        f"{real_mean['gravitynet_first_deg']:.1f}° on average (median {real_median:.1f}°) and so "
        f"**{verdict}** the level prior ({real_mean['level_prior_deg']:.1f}°). It is the better of the two on "
        f"{len(better)} of {len(real)} sequences ({', '.join(better) or 'none'}); its worst is "
        f"{worst['sequence']} ({worst['gravitynet_first_deg']:.1f}°, the level prior "
        f"{worst['level_prior_deg']:.1f}°): the tiny training corpus has no such motion.\n"
        f"* Read both ways over all windows (`ensemble`), its errors on these sequences are "
        f"{real_mean['gravitynet_ensemble_deg']:.1f}° on average (median {ensemble_median:.1f}°; level prior "
        f"median {level_median:.1f}°)."
    )
)

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/30_gravitynet.ipynb outputs/try/30_gravitynet_steps.ipynb -p train_steps 200 -p out_dir outputs/try/30_steps`:
#   a quarter of the training (a new run, cached under its own hash, in about 20 s). The held-out error
#   of section 3 rises by a few degrees but stays far below the priors'; the real-SLAM errors of section 4
#   hardly move: they are limited by motions the training clips lack, not by training time.
# * `papermill notebooks/30_gravitynet.ipynb outputs/try/30_gravitynet_getup.ipynb -p side_view_sequence proc003-humanoid3d_getup_faceup-f000000 -p out_dir outputs/try/30_getup`:
#   the side view of the get-up, which starts lying on the floor looking at the ceiling. The level prior
#   (the first camera looks horizontally) is then off by about 90°, and GravityNet, which never saw a
#   get-up, is worse still: both aligned paths sink far below the floor where the head really rises to
#   standing height.
# * `papermill notebooks/30_gravitynet.ipynb outputs/try/30_gravitynet_train.ipynb -p heldout_split train -p out_dir outputs/try/30_train`:
#   section 3 on the training clips instead of held-out ones: the gap between the two errors is what
#   the model memorised rather than learnt.

# %% [markdown]
# ## Checks
#
# These cells check the run and record its key numbers for the summary; nothing to learn here.

# %%
if quality_checks:
    assert hist[-1]["loss"] < 0.7 * hist[0]["loss"], "GravityNet did not learn"
    assert sim["gravitynet_first_deg"] < 45.0, "GravityNet is no better than a coin toss on held-out clips"
assert angle(gravity_alignment(ups["GravityNet"]) @ ups["GravityNet"], UP) < 1e-6, "R_g takes the up to +z"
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
    real_gravitynet_ensemble_deg=round(real_mean["gravitynet_ensemble_deg"], 2),
    real_gravitynet_ensemble_median_deg=round(ensemble_median, 2),
    real_level_prior_deg=round(real_mean["level_prior_deg"], 2),
    real_sequences=len(real),
)
