# ---
# jupyter:
#   egoego:
#     figures:
#     - representation
#     - denoiser
#     - training_curves
#     - head_error
#     - showcase_head
#     - samples
#     - samples_filmstrip
#     - diffusion_process
#     - best_of_n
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
# Stage 2 of EgoEgo answers one question: given only where the head is and how it is turned, frame by
# frame, what did the rest of the body do? The answer is not unique (the same head path fits many arm
# swings), so the paper learns a *distribution* of bodies with a conditional diffusion model (Sec. 3.2,
# Fig. 3) trained on motion capture alone, and samples from it. This notebook opens the model up:
#
# 1. how a 120-frame window of body motion becomes numbers, in the release's representation (`official`)
#    and in this workbook's default (`head_relative`), and why the default follows the head it is given;
# 2. the denoiser: what goes in, what comes out;
# 3. training, by one loop shared with the two regression baselines (AvatarPoser-head, Kinpoly-Head);
# 4. whether the body follows the head, over a whole clip;
# 5. **Table 3**: body from the ground-truth head, every model on `data_tiny`'s unseen clips;
# 6. a clip the model follows well, several bodies for its head trajectory;
# 7. one window through the forward (noising) and reverse (denoising) process, DDPM-1000 and DDIM-50;
# 8. what best of N buys, 9. what fewer sampling steps cost, and 10. how the sampler keeps resting feet
#    still (contact guidance).
#
# The tiny profile trains small models on `data_tiny` in a few minutes; its numbers show the method
# working, not the paper's accuracy (that needs AMASS: `configs/full/50_diffusion.yaml`; held-out real
# captures: `bench/bench_stage2_accuracy.py`).

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.body.head_relative import HeadWindowFrame, encode_body, head_condition
from egoego_lib.conventions import HEAD, LEFT_TOE, RIGHT_TOE, TOE_HEIGHT_THRESHOLD
from egoego_lib.eval.metrics import PAPER_METRICS, apd
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage2 import (
    Stage2EvalConfig,
    best_of_n_curve,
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
from egoego_lib.pipeline.diffusion_views import noised_bodies, reverse_process
from egoego_lib.pipeline.guidance import ContactGuidance
from egoego_lib.train import cached_run, load_run, load_training_data, resolve_config
from egoego_lib.viz import plot_skeleton
from egoego_lib.viz.diagrams import denoiser_figure
from egoego_lib.viz.filmstrip import plot_filmstrip
from egoego_lib.viz.representation import representation_figure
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
tradeoff_samples = 2
tradeoff_clips = 2  # evaluation clips the sampler comparison runs on (DDPM-1000 is slow on a CPU)
guidance_samples = 4  # draws per clip for the contact-guidance comparison (section 10)
train_steps = {}  # e.g. {"diffusion": 3000}: override the profile's optimiser steps
run_root = "outputs/runs"  # cache of trained runs, keyed by config and data
run_dirs = {}  # e.g. {"diffusion": "outputs/runs/full_diffusion"}: use these trained runs, do not train
diffusion_train_steps = 0  # > 0: train both diffusion models for this many steps (0: the profile's)
process_steps = [999, 900, 700, 500, 300, 100, 0]  # diffusion steps shown in section 7
temperature = -1.0  # initial-noise scale of the head-relative sampler; < 0: the default (see section 6)
seed = 0

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
out.mkdir(parents=True, exist_ok=True)
KINDS = ("diffusion", "avatarposer", "kinpoly_head")
OFFICIAL = "diffusion_official"  # the same diffusion model in the release's representation
steps_of = {**train_steps, **({"diffusion": diffusion_train_steps} if diffusion_train_steps > 0 else {})}
configs = {
    k: resolve_config(k, profile, data=train_data, holdout=holdout, steps=steps_of.get(k), seed=seed)
    for k in KINDS
}
configs[OFFICIAL] = resolve_config(
    "diffusion",
    profile,
    data=train_data,
    holdout=holdout,
    steps=steps_of.get("diffusion"),
    seed=seed,
    representation="official",
)

# %% [markdown]
# ## 1. Two representations of a body under a head
#
# **`official`** (the release): a 120-frame window is written as global joint positions and rotations in
# the frame of its *first* head pose (yaw removed, head x, y moved to the origin), 198 numbers per frame
# (22 positions x 3 + 22 rotations x 6, a rotation as its first two matrix columns). The 66 position dims
# are min-max normalized to [-1, 1] over the training windows, and every predicted x0 is clamped to that
# range. The head the model is given is 9 of the 198 numbers it predicts; nothing makes it reproduce them,
# and a window that travels further (or faster) than any training window is cut by the clamp.
#
# **`head_relative`** (this workbook's default): every frame of the body is written *relative to the head
# at that frame*, `Rz(-yaw) (p_j - p_head)`, and rotations as `Rz(-yaw) R_j`, with one yaw per window (the
# heading at its first frame). The condition is a separate set of 15 numbers per frame that do not depend
# on where the motion happens: the head's displacement since the window's first frame and its height, its
# velocity, its 6D rotation and its angular velocity. Both are z-scored, nothing is clamped. Decoding hangs
# the body on the given head, so **the head is reproduced by construction** (T_head = O_head = 0 from a
# ground-truth head): this is our choice among construction, guidance and inpainting, because it costs
# nothing at sampling time and cannot drift with the length of the video. What the model has to learn is
# only the body *under* the head, a ball of about a metre whatever the speed.
#
# The figure takes one window, moved 100 m away and turned, through both: in the world the body is far from
# the origin; the release's axes bring its *first* frame back (later frames still travel); the head-relative
# numbers keep every frame's body under its own head. The property: the same window translated by 100 m and
# turned by any yaw gives the same numbers.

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
invariance = (float(np.abs(x0 - x1).max()), float(np.abs(c0 - c1).max()))
print(f"{probe.name}: body differs by {invariance[0]:.1e}, condition by {invariance[1]:.1e}")
figs.show(representation_figure(moved_joints, moved_rotations), "representation")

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
# ## 2. The model: a denoiser inside a diffusion process
#
# **Forward process.** Training takes a real window `x0` (120 x 198, normalized) and a diffusion step
# `t` in 0..999 drawn at random, and mixes in Gaussian noise: `x_t = sqrt(a_t) x0 + sqrt(1 - a_t) eps`,
# where `a_t` (the product of `1 - beta_s` up to `t`) falls from 1 to nearly 0 along the cosine schedule.
# At `t = 999` almost nothing of the body is left (section 7 shows it).
#
# **The denoiser** (the paper's Fig. 3, drawn below from the trained run's config) sees `x_t`, the head
# condition and `t`, and estimates the clean window. Conditioning is by **concatenation**: each frame's
# noisy 198 numbers and its condition numbers go side by side into one linear layer; the diffusion step
# becomes an extra token in front; a stack of self-attention layers lets every frame look at every other
# (the release). The default head-relative model restricts that: each frame looks at itself and the 39
# frames before it, and at the step token, which looks at every frame (`DenoiserConfig.context`). On the
# held-out CMU subjects of `bench/bench_stage2_accuracy.py` this look-back, AvatarPoser's own 40-frame
# input, lowered MPJPE from 133.9 to 127.7 mm and foot skating from 5.6 to 3.9 mm (first 120 frames).
# The release predicts `x0` directly and conditions on the 198-d vector with the clean head dims and
# fresh noise everywhere else; the default head-relative model predicts `v = sqrt(a_t) eps - sqrt(1 - a_t) x0`
# (from which `x0 = sqrt(a_t) x_t - sqrt(1 - a_t) v`) and also feeds its 15-d condition through a small MLP.
# **Loss:** L1 between the estimated and the true `x0` (plus the same on frame-to-frame differences, not
# in the release).
#
# **Sampling** runs the process backwards from pure noise. DDPM (the paper) takes all 1000 steps: at each,
# estimate `x0`, then draw `x_{t-1}` from the Gaussian posterior `q(x_{t-1} | x_t, x0)`. DDIM (Song et al.
# 2021; not in the paper) jumps over steps deterministically: with `eps = (x_t - sqrt(a_t) x0) / sqrt(1 - a_t)`,
# `x_{t'} = sqrt(a_t') x0 + sqrt(1 - a_t') eps` for the next visited step `t' < t`, so 50 network
# evaluations replace 1000.

# %%
figs.show(denoiser_figure(configs["diffusion"].model), "denoiser", paper="Fig. 3: the conditional denoiser")

# %% [markdown]
# ## 3. Training: one loop for every model
#
# The diffusion model (cosine schedule, 1000 steps, EMA: the weights used for sampling are a running
# average of the trained ones) and the two regressors are trained by the same loop, with the same
# frame-difference loss term (not in the release); a run is cached under `outputs/runs/` by a hash of its
# config and data, so a second execution loads it. The curves are the training losses (in the normalized
# space; the diffusion loss is averaged over all noise levels, so it is not comparable with the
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
figs.show(fig, "training_curves")
size_rows = [
    [k, f"{num_parameters(r.model):,}", r.config.steps, r.config.batch_size, r.config.data.representation]
    for k, r in loaded.items()
]
display(Markdown(markdown_table(["model", "parameters", "steps", "batch", "representation"], size_rows)))

# %% [markdown]
# ## 4. Does the body follow the head it is given?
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
figs.show(fig, "head_error")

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
methods = {k: method_name(loaded[k], set()) for k in loaded}
showcase_name = min(per_clip[methods["diffusion"]], key=lambda c: per_clip[methods["diffusion"]][c]["MPJPE"])
display(
    Markdown(
        f"The clip the default model follows best is **{showcase_name}** "
        f"(MPJPE {per_clip[methods['diffusion']][showcase_name]['MPJPE']:.0f} mm): sections 6 and 7 use it."
    )
)

# %% [markdown]
# ## 6. A clip the model follows, and several bodies for its head
#
# The first 120 frames of that clip from its ground-truth head: the head each model was given (black)
# against the head of the body it generated. The `official` model is only *asked* to reproduce the head
# (it is a soft condition, 9 of the 198 numbers it denoises); the default one decodes its body under the
# given head, so its curve lies on the black one.

# %%
clip = next(c for c in clips if c.name == showcase_name)
gt = clip.slice(0, min(120, clip.num_frames))
sampler = SamplerConfig("ddim", 50, temperature=None if temperature < 0 else temperature)
bodies = {
    k: Stage2Predictor(loaded[k], Stage2Options(sampler=sampler)).predict(*head_of(gt), 1, seed=seed)
    for k in ("diffusion", OFFICIAL)
}
fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
tt = np.arange(gt.num_frames) / gt.fps
ax[0].plot(*gt.joints[:, HEAD, :2].T, "k-", lw=3, label="given head")
ax[1].plot(tt, gt.joints[:, HEAD, 2], "k-", lw=3, label="given head")
for i, (k, b) in enumerate(bodies.items()):
    h = b.joints[0, :, HEAD]
    label = f"generated head, {loaded[k].config.data.representation}"
    ax[0].plot(*h[:, :2].T, f"C{i}--", label=label)
    ax[1].plot(tt, h[:, 2], f"C{i}--", label=label)
ax[0].set(xlabel="x (m)", ylabel="y (m)", title=f"{clip.name}: head, top view")
ax[0].set_aspect("equal", adjustable="datalim")
ax[1].set(xlabel="time (s)", ylabel="head height (m)", title="head height")
ax[1].legend(fontsize=8)
figs.show(fig, "showcase_head")

# %% [markdown]
# The model is generative: the same head trajectory gives different, plausible bodies. The head is the
# condition every draw shares (exactly, in the default representation); the legs and arms are not. APD is
# the mean distance between samples (mm). The sampler starts from noise scaled by a temperature (1 = a true
# sample, as the release; the head-relative default is 0.3, closer to the most likely body: the `temperature`
# parameter changes it).

# %%
predictor = Stage2Predictor(loaded["diffusion"], Stage2Options(sampler=sampler))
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
moments = np.linspace(0, gt.num_frames - 1, 6).astype(int)
strip = [("ground truth", gt.joints[moments])] + [
    (f"sample {i + 1}", body.joints[i, moments]) for i in range(min(samples, 3))
]
figs.show(
    plot_filmstrip(strip, [f"{m / gt.fps:.1f} s" for m in moments], colors=["k", "C0", "C1", "C2"]),
    "samples_filmstrip",
)

# %% [markdown]
# ## 7. One window through the diffusion process
#
# Top row: the forward process, the clip's true window noised to step `t` and decoded (what training
# shows the network). Below: the network's estimate of `x0` along the reverse process, from pure noise at
# `t = 999` to the sample at `t = 0`, for the paper's DDPM-1000 and for DDIM-50 (the same trained model).
# Each cell is the window's middle frame from the side. The rough pose is decided in the first, noisiest
# steps; the last ones only refine it.

# %%
mid = gt.num_frames // 2
process_predictor = Stage2Predictor(loaded["diffusion"])
forward = noised_bodies(process_predictor, gt, process_steps, seed=seed)
reverse = {
    label: reverse_process(process_predictor, gt, s, process_steps, seed=seed)
    for label, s in (("DDPM-1000", SamplerConfig("ddpm")), ("DDIM-50", SamplerConfig("ddim", 50)))
}
process_rows = [("forward x_t", np.stack([forward[t][mid] for t in process_steps]))]
for label, seen in reverse.items():
    process_rows.append((f"{label}: x0 estimate", np.stack([seen[t][mid] for t in seen])))
figs.show(
    plot_filmstrip(
        process_rows,
        [f"t = {t}" for t in process_steps],
        colors=["0.5", "C0", "C1"],
        view_from=gt.joints[mid],
    ),
    "diffusion_process",
)
print("steps DDIM-50 shows (the visited step nearest each column):", list(reverse["DDIM-50"]))

# %% [markdown]
# ## 8. What best of N buys
#
# The paper's Table 3 reports EgoEgo as the best of 200 samples per sequence, picked by their error against
# the ground truth: an oracle nobody has at test time. Here, per evaluation clip, the MPJPE of the best of
# the first N draws, averaged over clips, against N; the regressors give one answer, drawn as lines.

# %%
curves = {
    k: best_of_n_curve(Stage2Predictor(loaded[k], Stage2Options(sampler=sampler)), clips, samples, seed=seed)
    for k in ("diffusion", OFFICIAL)
}
fig, ax = plt.subplots(figsize=(6, 3.5))
n_axis = np.arange(1, samples + 1)
for i, (k, c) in enumerate(curves.items()):
    ax.plot(n_axis, c.mean(0), f"C{i}o-", label=f"diffusion, {loaded[k].config.data.representation}")
for i, k in enumerate(("avatarposer", "kinpoly_head")):
    ax.axhline(results[methods[k]]["MPJPE"], color=f"C{i + 2}", ls="--", label=f"{methods[k]} (one answer)")
ax.set(xlabel="N (draws per clip)", ylabel="MPJPE of the best draw (mm)", title="best of N (oracle)")
ax.legend(fontsize=7)
figs.show(fig, "best_of_n")
gains = {loaded[k].config.data.representation: c.mean(0)[0] - c.mean(0)[-1] for k, c in curves.items()}
display(
    Markdown(
        f"Going from one draw to the best of {samples} lowers MPJPE by "
        + " and ".join(f"{v:.1f} mm ({k})" for k, v in gains.items())
        + f"; the diffusion model's APD on the showcase clip is {diversity:.0f} mm at this temperature. "
        "An oracle can only pick among draws that differ."
    )
)

# %% [markdown]
# ## 9. Sampler speed against accuracy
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
figs.show(fig, "sampler_tradeoff")
fast = {r["sampler"]: r for r in tradeoff}
speedup = (
    fast["DDPM-1000"]["seconds_per_window"] / fast["DDIM-50"]["seconds_per_window"]
    if "DDIM-50" in fast
    else None
)
if "DDIM-50" in fast:
    ddpm, ddim = fast["DDPM-1000"], fast["DDIM-50"]
    display(
        Markdown(
            f"DDIM-50 is {speedup:.0f}x faster than DDPM-1000 here; its MPJPE is "
            f"{ddim['MPJPE']:.0f} mm against {ddpm['MPJPE']:.0f} mm and its acceleration "
            f"{ddim['Accel']:.1f} against {ddpm['Accel']:.1f} (on {len(eval_clips)} clips, "
            f"{tradeoff_samples} draws each: small differences are noise)."
        )
    )

# %% [markdown]
# ## 10. Feet that stay on the floor: contact guidance
#
# Foot skating (FS) counts how far a foot slides while it is low enough to bear weight. A body drawn from
# the head alone rarely plants its feet dead still, and its legs can lag the head (they slide along). Two
# remedies run by default here, neither in the release: the **foot lock**, which re-poses the legs of a
# finished body by IK (any model), and **contact guidance** inside the diffusion sampler
# (`egoego_lib.pipeline.guidance`): at every step of the later half of the schedule, the network's estimate
# of the clean window is decoded to world feet, each foot joint near the floor has its horizontal path
# pulled towards its neighbours in time (weighted by how firmly it rests), and the step goes on from the
# corrected estimate. The denoising steps after a correction make the rest of the body agree with it, which
# a post-process cannot do: the row *settled after* applies the same correction once to the finished body.
# `--contact-guidance 0` (CLI) or `Stage2Options(contact_guidance=ContactGuidance(strength=0))` turns it off.

# %%
guidance_rows = {
    "no contact guidance": ContactGuidance(strength=0.0),
    "settled after (no denoising after it)": ContactGuidance(mode="after"),
    "contact guidance (default)": ContactGuidance(),
}
guidance_runs = {
    label: evaluate_stage2(
        eval_data,
        [loaded["diffusion"]],
        Stage2EvalConfig(
            samples=guidance_samples,
            seed=seed,
            protocols=("first120",),
            options=Stage2Options(sampler=sampler, contact_guidance=g),
        ),
        split=eval_split,
        progress=False,
    )
    for label, g in guidance_rows.items()
}
guidance_results = {k: r[methods["diffusion"]] for k, r in guidance_runs.items()}
baseline_fs = {methods[k]: results[methods[k]]["FS"] for k in ("avatarposer", "kinpoly_head")}
display(
    Markdown(
        markdown_table(
            ["diffusion sampler", "FS", "MPJPE", "Accel"],
            [[k, v["FS"], v["MPJPE"], v["Accel"]] for k, v in guidance_results.items()],
            ".1f",
        )
        + "\n\nbaselines (section 5, foot lock on): "
        + ", ".join(f"{k} FS {v:.1f}" for k, v in baseline_fs.items())
    )
)

# %% [markdown]
# The clip where guidance changes foot skating most, and its foot that changes most: height (top) and
# horizontal speed (bottom) of the toe, for the ground truth and one draw with and without guidance (same
# seed, same starting noise). Where the unguided foot slides fast while it is low, the guided one is held
# still and then catches up with the body once it lifts: the correction is eased out over a few frames,
# but a short burst of speed remains (the Accel column above is its cost).

# %%
fs_of = {
    k: {c: m["FS"] for c, m in r["_per_clip"][methods["diffusion"]].items()} for k, r in guidance_runs.items()
}
feet_clip_name = max(
    fs_of["no contact guidance"],
    key=lambda c: fs_of["no contact guidance"][c] - fs_of["contact guidance (default)"][c],
)
feet_clip = next(c for c in clips if c.name == feet_clip_name)
feet_gt = feet_clip.slice(0, min(120, feet_clip.num_frames))
feet_of = {"ground truth": feet_gt.joints.astype(np.float64)}
for label in ("no contact guidance", "contact guidance (default)"):
    options = Stage2Options(sampler=sampler, contact_guidance=guidance_rows[label])
    body_k = Stage2Predictor(loaded["diffusion"], options).predict(*head_of(feet_gt), 1, seed=seed)
    feet_of[label] = body_k.joints[0]
toe = max(
    (LEFT_TOE, RIGHT_TOE),
    key=lambda j: np.abs(
        feet_of["no contact guidance"][:, j] - feet_of["contact guidance (default)"][:, j]
    ).sum(),
)
fig, ax = plt.subplots(2, 1, figsize=(9, 4.6), sharex=True)
t_feet = np.arange(feet_gt.num_frames) / feet_gt.fps
for (label, j), style in zip(feet_of.items(), ("k-", "C1--", "C0-"), strict=True):
    path = j[:, toe]
    ax[0].plot(t_feet, path[:, 2] - path[:, 2].min(), style, label=label)
    ax[1].plot(
        t_feet[1:], np.linalg.norm(np.diff(path[:, :2], axis=0), axis=-1) * feet_gt.fps, style, label=label
    )
ax[0].axhline(TOE_HEIGHT_THRESHOLD, color="0.6", lw=0.8)
side = "left" if toe == LEFT_TOE else "right"
ax[0].set(ylabel="height above its lowest (m)", title=f"{feet_clip_name}: {side} toe")
ax[1].set(xlabel="time (s)", ylabel="horizontal speed (m/s)")
ax[0].legend(fontsize=8)
figs.show(fig, "contact_guidance_toe")
off_fs, on_fs = (guidance_results[k]["FS"] for k in ("no contact guidance", "contact guidance (default)"))
display(
    Markdown(
        f"On `{eval_data}:{eval_split}` contact guidance takes the diffusion model's foot skating from "
        f"{off_fs:.1f} to {on_fs:.1f} mm (the same correction after the fact: "
        f"{guidance_results['settled after (no denoising after it)']['FS']:.1f}); MPJPE "
        f"{guidance_results['no contact guidance']['MPJPE']:.0f} -> "
        f"{guidance_results['contact guidance (default)']['MPJPE']:.0f} mm. The grey line is FS's toe height "
        "threshold: below it a toe counts as resting, and its speed there is what FS adds up."
    )
)

# %% [markdown]
# ## Reproduced vs paper
#
# First 120 frames per clip. The paper's numbers are on AMASS (HuMoR test split) with models trained on
# ~11.6 k AMASS sequences; here a few minutes of mocap train small models for a few minutes, so the
# absolute numbers are far from the paper's and only the pipeline and the comparison are reproduced
# (`bench/bench_stage2_accuracy.py` trains longer on real captures and evaluates on held-out subjects).

# %%
display(Markdown(table3_markdown(results)))
diff = results[methods["diffusion"]]
best = oracle_name(methods["diffusion"], samples)
baseline = min(results[methods[k]]["MPJPE"] for k in ("avatarposer", "kinpoly_head"))
verdict = "below" if diff["MPJPE"] < baseline else "not below"
display(
    Markdown(
        f"Single-sample diffusion MPJPE {diff['MPJPE']:.1f} mm is **{verdict}** the best baseline's "
        f"{baseline:.1f} mm on `{eval_data}:{eval_split}` (first 120 frames); its best of {samples} is "
        f"{results[best]['MPJPE']:.1f} mm."
    )
)

# %% [markdown]
# ## Summary
#
# * The default stage-2 representation is head-relative: the body is learned under the head, the head
#   is reproduced exactly (sections 4 and 6), and nothing depends on where the motion happens or how far it
#   goes. The release's representation stays available as `official` (`egoego train --representation
#   official`) and is evaluated beside it.
# * The model is a denoiser trained to undo Gaussian noise at every level; sampling runs that backwards
#   (section 7). DDIM-50 needs 20x fewer denoiser calls than the paper's DDPM-1000; section 9 shows what
#   it costs.
# * Every stage-2 model gets the same data, augmentation (mirror, speed, yaw), loss terms and steps; the
#   table in section 3 gives their sizes. The paper's denoiser (the `paper` preset, ~11 M parameters) is
#   what the `full` profile trains.
# * The diffusion model draws several different bodies for one head trajectory (APD); the best-of-N oracle
#   is what the paper's Table 3 reports for EgoEgo (N = 200), so the single-sample row is the honest one
#   (section 8 shows how much the oracle adds).
# * Resting feet are kept still twice over: inside the sampler (contact guidance, section 10: the
#   denoiser makes the body agree with each correction) and after it (the foot lock); neither is in the
#   release, both are switches.
# * `egoego body HEAD.npz --run default` uses the shipped weights trained on real captures
#   (`weights/stage2_diffusion/PROVENANCE.md`); held-out numbers: `bench/bench_stage2_accuracy.py`.

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/50_diffusion.ipynb outputs/try/50_temperature.ipynb -p out_dir outputs/try/50_temperature -p temperature 1.0`:
#   true samples instead of the default's 0.3 (sections 6 and 8; Table 3 keeps the default). The samples
#   spread (APD about three times larger), the first draw's MPJPE in section 8 hardly moves, and the
#   best-of-N curve falls further: the oracle profits from diversity that a single sample does not.
# * `papermill notebooks/50_diffusion.ipynb outputs/try/50_train_split.ipynb -p out_dir outputs/try/50_train_split -p eval_split train`:
#   Table 3 on the clips the models were trained on. Every model does better there than on the unseen
#   clips, by very different amounts (AvatarPoser, a direct regressor, gains most; the release's
#   representation least): the gap between the two runs is how much of each model's accuracy is memory of
#   its handful of training clips, and why Table 3 is measured on clips no model has seen.
# * `papermill notebooks/50_diffusion.ipynb outputs/try/50_steps.ipynb -p out_dir outputs/try/50_steps -p diffusion_train_steps 3000`:
#   train both diffusion models three times longer (a few more minutes; the baselines keep their steps, so
#   the comparison is no longer at equal steps). The training curve goes further down; watch whether the
#   unseen clips' MPJPE follows it.

# %% [markdown]
# ## Checks
#
# What this run must satisfy, and its key numbers for the reproduction summary; nothing to learn here.

# %%
assert invariance[0] < 1e-4 and invariance[1] < 1e-4, "the head-relative numbers depend on place or heading"
assert head_err["diffusion"].max() < 1e-3, "the head-relative decoding reproduces the given head exactly"
assert np.abs(bodies["diffusion"].joints[0, :, HEAD] - gt.joints[:, HEAD]).max() < 1e-6
assert np.abs(forward[0] - gt.joints).max() < 0.05, "step 0 of the forward process is the data itself"
assert all(list(seen) == sorted(seen, reverse=True) for seen in reverse.values())
assert all(np.all(np.diff(c, axis=1) <= 0) for c in curves.values()), "best of N never rises with N"
assert results[best]["MPJPE"] <= diff["MPJPE"] + 1e-9  # an oracle never loses to the mean
assert diversity > 1.0, "the diffusion model should draw different bodies for one head"
assert speedup is None or speedup > 5, "DDIM-50 makes 20x fewer denoiser calls than DDPM-1000"
assert on_fs < off_fs, "contact guidance should lower the diffusion model's foot skating"
record_figures(
    out,
    **{f"{m}_{k}": results[methods[k]][m] for k in loaded for m in PAPER_METRICS},
    **{f"{m}_diffusion_oracle": results[best][m] for m in PAPER_METRICS},
    head_error_mean_mm={k: float(e.mean()) for k, e in head_err.items()},
    APD_mm=diversity,
    samples=samples,
    showcase_clip=showcase_name,
    best_of_n_mpjpe={k: [round(float(v), 2) for v in c.mean(0)] for k, c in curves.items()},
    ddpm_seconds_per_window=fast["DDPM-1000"]["seconds_per_window"],
    ddim50_speedup=speedup,
    FS_diffusion_by_guidance={k: v["FS"] for k, v in guidance_results.items()},
)
