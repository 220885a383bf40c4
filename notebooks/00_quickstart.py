# ---
# jupyter:
#   egoego:
#     figures:
#     - pipeline
#     - clip_animation
#     - head_trajectories
#     - glb_samples
#   jupytext:
#     cell_metadata_filter: tags,-all
#     notebook_metadata_filter: egoego,kernelspec,jupytext
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.7
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 00 · Quickstart: the idea of EgoEgo, real motion capture, the canonical body and the paper's metrics
#
# This notebook is the workbook's front door. It states the problem EgoEgo (Li, Liu and Wu, CVPR 2023)
# solves and how, draws the pipeline with the notebook that builds each part, and names what each model is
# trained on. Then it loads a real motion-capture clip from `data_tiny` (converted from CMU and DeepMimic
# captures onto the canonical SMPL-22 body), shows it as a skeleton video and as an interactive 3D page,
# perturbs it in controlled ways, and computes every metric the paper reports (Sec. 4.1: O_head, T_head,
# MPJPE, Accel, FS) plus the peers' metrics. Every later notebook reuses these pieces. Last, it takes
# motion elsewhere: a clip and a stage-2 sample exported to BVH, glTF, AMASS-style SMPL-H parameters and
# CSV, each read back.
#
# ## The problem, and why the head
#
# The goal: the wearer's full-body 3D motion from a video filmed by a camera on their head. Two things
# make a direct video-to-body mapping hard. The body is mostly out of view of a forward-facing head
# camera. And learning such a mapping needs **paired** data, egocentric video and full-body motion
# capture recorded together, which takes a mocap suit or studio and so exists only in small, lab-like
# datasets.
#
# EgoEgo splits the problem at the **head**. Stage 1 estimates the head's motion from the video; stage 2
# generates a full body that follows that head. The head is the right place to cut: a head-mounted
# camera measures its own motion (the camera sits rigidly on the head, so the camera track is the head
# track up to a fixed offset), and the head's motion says a lot about the body (people keep the head
# steady above their centre of mass). Stage 1 then learns from video with head poses alone (no body) and
# stage 2 from any motion-capture corpus (no video): **no paired video-and-body data is needed to train**.
# Paired data is needed only to *measure* the result, which is why the paper synthesises ARES (notebook 10).
#
# Stage 1 is a hybrid: monocular SLAM gives a camera track in an unknown frame with an unknown scale;
# GravityNet finds which way is up in that frame; HeadNet reads optical flow and predicts how far the head
# moves per frame (which fixes the scale) and how it turns (which replaces SLAM's rotations). Stage 2 is a
# diffusion model that turns the head track into a body, several plausible ones per input. The figure
# is the paper's Fig. 2 as boxes; the black tag on each box is the notebook that builds or studies it.
# %%
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import HTML, Markdown, Video, display

from egoego_lib.eval.metrics import PAPER_METRICS
from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.report import explain_metrics, markdown_table
from egoego_lib.eval.sensitivity import evaluate_perturbed, sweep
from egoego_lib.export import (
    FORMATS,
    export_and_check,
    export_file,
    export_name,
    read_glb_joints,
    round_trip,
    round_trip_table,
)
from egoego_lib.models import SamplerConfig
from egoego_lib.motion import DATA_TINY, MotionClip, clip_paths
from egoego_lib.motion.augment import Perturbation, perturb
from egoego_lib.motion.importer import read_index
from egoego_lib.paths import resolve
from egoego_lib.pipeline import Stage2Options, Stage2Predictor, head_of
from egoego_lib.pipeline.infer import save_body_samples
from egoego_lib.pipeline.registry import resolve_run
from egoego_lib.train import load_run
from egoego_lib.viz import animate_clips, plot_skeleton, plot_trajectories, skeleton_animation_html
from egoego_lib.viz.overview import pipeline_figure
from egoego_lib.workbook import Figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/00_quickstart"
clip_name = "humanoid3d_walk"
seconds = 6.0  # length of the excerpt shown and measured
jitter_m = 0.02
drift_m_per_s = 0.3
head_tilt_deg = 15.0
seed = 0
diffusion_run = "default"  # stage-2 run for the export demo: "default" (shipped weights), "tiny" or a folder

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
out.mkdir(parents=True, exist_ok=True)
figs.show(
    pipeline_figure(), "pipeline", caption="EgoEgo's pipeline (paper Fig. 2) with the workbook's notebooks"
)

# %% [markdown]
# ## What each model is trained on
#
# | model | what it learns | trained on | notebook |
# |---|---|---|---|
# | monocular SLAM (pycolmap here; the paper: DROID-SLAM) | the camera track, up to a similarity | nothing (geometry) | 20 |
# | GravityNet (stage 1) | the up vector in a SLAM track | **mocap only**: head trajectories (AMASS; `data_tiny` here) through simulated SLAM | 30 |
# | HeadNet (stage 1) | head angular velocity and step length from optical flow | **egocentric video + head poses**, no body (ARES renders here) | 40 |
# | conditional diffusion (stage 2) | a full body that follows a head track | **mocap only** (AMASS; `data_tiny` here) | 50 |
# | PoseReg, Kinpoly-OF (the video baselines) | the body directly from the video | **paired video + body** (ARES) | 55 |
#
# The baselines need exactly the paired data EgoEgo avoids; ARES provides it, synthetically, so that all
# methods can be trained and measured on the same videos.
#
# ## Glossary
#
# * **Protocols `official` and `gt_free` (+yaw).** How stage 1's head track is put in the world before it
#   is scored. `official` is what the release does at test time: it places the track on the
#   ground-truth first head pose and turns it to the ground-truth heading (so ground truth is used at
#   test time). `gt_free` uses none: up from GravityNet (or the level-first-frame prior), the first head
#   facing -y at a typical head height. `gt_free+yaw` is the gt_free track turned by the best constant
#   heading against the ground truth: what a known heading would buy, not a ground-truth-free number.
# * **The Sim(3) gauge of monocular SLAM.** One moving camera cannot tell a small room from a large one,
#   nor which way is down: its track is known only up to a similarity transform (rotation, translation
#   and scale, 7 numbers), the "gauge". To compare with the truth, a track is aligned by the best
#   similarity (Umeyama); EgoEgo recovers the scale with HeadNet and the down direction with GravityNet
#   (the heading about gravity and the origin stay unknowable).
# * **ATE / RPE.** Absolute trajectory error: the RMSE of camera positions after the Sim(3) alignment.
#   Relative pose error: the error of the motion over a fixed lag (1 or 10 frames), which measures
#   drift and needs no global alignment.
# * **APD.** Average pairwise distance between the samples drawn for one input (mm): how diverse
#   stage 2's bodies are.
# * **Best of N.** Draw N samples, keep the one with the lowest MPJPE against the ground truth: an oracle
#   choice that needs the answer (the paper's Table 3 uses N = 200; the release draws 1 sample).
# * **EMA.** An exponential moving average of the weights during training, θ_ema ← β θ_ema + (1 - β) θ;
#   the EMA weights, smoother than the last step's, are the ones evaluated.
# * **DDPM and DDIM.** Two ways to sample the same trained diffusion model. DDPM runs all its reverse steps
#   (1000), adding fresh noise at each; DDIM (deterministic, η = 0) jumps along a subsequence of them
#   (e.g. 50), so it costs 20 times fewer network calls.

# %% [markdown]
# ## 1. The embedded data
#
# `data_tiny` holds real clips, each retargeted onto one canonical body (SMPL neutral mean shape),
# 30 fps, z up, floor at z = 0. The index records provenance and QA figures per clip.

# %%
rows = read_index(DATA_TINY / "index.jsonl")
display(
    Markdown(
        markdown_table(
            ("clip", "format", "seconds", "head height (m)", "foot on floor", "licence"),
            [
                (
                    r["name"],
                    r["format"],
                    r["seconds"],
                    r["qa"]["median_head_height_m"],
                    r["qa"]["foot_on_floor_share"],
                    r["licence"][:40],
                )
                for r in rows
            ],
        )
    )
)
print(f"{len(rows)} clips, {sum(r['seconds'] for r in rows):.1f} s in all")

# %% [markdown]
# ## 2. One clip
#
# A native clip stores world joint positions `(T, 22, 3)` and global joint rotations `(T, 22, 3, 3)`.
# Joints without a measured counterpart in the source skeleton are flagged `virtual`.

# %%
path = next(p for p in clip_paths("data_tiny") if p.stem == clip_name)
clip = MotionClip.load(path)
clip = clip.slice(0, min(clip.num_frames, int(seconds * clip.fps)))
print(clip.name, clip.num_frames, "frames at", clip.fps, "fps; source:", clip.source)
print("virtual joints:", [i for i, v in enumerate(clip.virtual) if v])
print(
    f"median head height {float(np.median(clip.head_position[:, 2])):.2f} m (a standing adult: about 1.45 m)"
)

# %% [markdown]
# ## 3. Perturb it
#
# Each knob of `Perturbation` mainly moves one metric: joint noise (MPJPE, Accel), a slow horizontal
# drift (T_head and foot skating: the feet slide while on the floor), and a head tilt (O_head).

# %%
perturbation = Perturbation(
    jitter_m=jitter_m, drift_m_per_s=drift_m_per_s, head_tilt_deg=head_tilt_deg, seed=seed
)
noisy = perturb(clip, perturbation)
video = animate_clips([clip, noisy], ["ground truth", "perturbed"], out / "skeletons.mp4", title=clip.name)
gif = animate_clips([clip], [clip.name], out / "clip.gif", stride=2)
page = skeleton_animation_html(
    [clip, noisy], ["ground truth", "perturbed"], out / "skeletons.html", camera_path=clip.head_position
)
display(Video(str(video), embed=True, width=360))
figs.show_image(gif, "clip_animation")
display(HTML(f"Interactive 3D view (self-contained, works offline): <code>{page}</code>"))
fig = plot_trajectories(
    None, {"ground-truth head": clip.head_position, "perturbed head": noisy.head_position}
)
figs.show(fig, "head_trajectories")

# %% [markdown]
# ## 4. Every metric, explained
#
# Both motions are first translated so that their own frame-0 head x, y is at the origin (the official
# preprocessing). Which definitions follow the release and which its peers:
#
# * **As the release computes them** (its `compute_metrics_for_smpl` and `compute_head_pose_metrics`):
#   O_head and O_root (unitless), T_head and T_root (mm), MPJPE (root-relative, mm), Accel, Accel_gt and
#   Accel_err (mm/frame², below), FS and FS_gt (mm).
# * **Not computed by the release at all, defined as its peers do:** PA-MPJPE (EgoAllo's per-frame
#   similarity-aligned MPJPE, mm), MPJVE (AGRoL's velocity error, but in mm/s where AGRoL prints cm/s),
#   Jitter (AGRoL's `pred_jitter`, the third difference × fps³, m/s³ as coded), MPJRE (AGRoL's mean absolute
#   difference of local axis-angle components, degrees; not a geodesic angle). APD (section above) is the
#   usual diversity measure of motion-generation papers; the paper reports none.
#
# **Accel.** Ours is the release's `compute_accel`: the mean over frames t = 1 … T-2 of the 22-joint mean
# of ‖x_{t-1} - 2x_t + x_{t+1}‖ on the prediction's global positions, × 1000. It is not divided by dt², so
# its unit is **mm/frame²** (× fps² = 900 for mm/s² at 30 fps). The paper defines Accel differently: "the
# difference of acceleration between predicted and ground-truth joint positions", in **mm/s²**. That
# difference is the release's `accel_err` (our `Accel_err`), and in mm/s² it would be 900 times larger
# than the release's number. The release returns `accel_pred`, `accel_gt` and `accel_err` and does not say
# which fills the tables; this workbook reads the tables' Accel as `accel_pred` in mm/frame² (our
# `Accel`), whose size matches the paper's values (the cell below prints the comparison).

# %%
values = evaluate_perturbed(clip, perturbation)
display(Markdown(explain_metrics(values)))
clean = evaluate_perturbed(clip, Perturbation())
fps = clip.fps
o_formula = 2 * np.sqrt(2) * np.sin(np.radians(head_tilt_deg) / 2)
chi = np.sqrt(8 / np.pi)  # mean length of a 3-d standard normal vector
paper_accel = PAPER["table1"]["EgoEgo"]["ARES/Accel"]
display(
    Markdown(
        f"* **O_head** of a head tilt θ = {head_tilt_deg:g}°: 2√2·sin(θ/2) = {o_formula:.4f}; measured "
        f"{values['O_head']:.4f}.\n"
        f"* **Noise alone** (σ = jitter_m = {jitter_m:g} m per coordinate): Accel_err should be "
        f"√6·σ·√(8/π) × 1000 = {np.sqrt(6) * jitter_m * chi * 1000:.1f} mm/frame² (measured "
        f"{values['Accel_err']:.1f}); MPJPE (21/22)·√2·σ·√(8/π) × 1000 = "
        f"{21 / 22 * np.sqrt(2) * jitter_m * chi * 1000:.1f} mm (measured {values['MPJPE']:.1f}).\n"
        f"* **Drift alone** (v = {drift_m_per_s:g} m/s for {clip.num_frames} frames) would give T_head = "
        f"v·(T-1)/(2·fps) × 1000 = {drift_m_per_s * (clip.num_frames - 1) / (2 * fps) * 1000:.0f} mm "
        f"(measured, with the noise: {values['T_head']:.0f}).\n"
        f"* **Accel units**: the clean clip's own Accel is {clean['Accel']:.2f} mm/frame² = "
        f"{clean['Accel'] * fps**2:.0f} mm/s². The paper's Table 1 gives EgoEgo an Accel of {paper_accel} on "
        f"ARES: read as mm/frame² it is of the size of this walk's own; read as mm/s² it would be "
        f"{clean['Accel'] * fps**2 / paper_accel:.0f} times smaller than the walk's acceleration, an "
        f"implausible accuracy for a generated body."
    )
)

# %% [markdown]
# ## 5. Which knob moves which metric
#
# Sweeping one knob at a time shows what each metric is sensitive to — and what it ignores: MPJPE is
# root-relative, so a whole-body drift leaves it at zero while T_head grows.

# %%
jitter = sweep(clip, "jitter_m", [0.0, 0.01, 0.02, 0.04], seed=seed)
drift = sweep(clip, "drift_m_per_s", [0.0, 0.1, 0.3, 0.6], seed=seed)
tilt = sweep(clip, "head_tilt_deg", [0.0, 5.0, 15.0, 30.0], seed=seed)
for name, res in (("jitter_m", jitter), ("drift_m_per_s", drift), ("head_tilt_deg", tilt)):
    display(
        Markdown(
            f"**{name}**\n\n"
            + markdown_table((name, *PAPER_METRICS), [(r[name], *(r[m] for m in PAPER_METRICS)) for r in res])
        )
    )

# %% [markdown]
# ## 6. Take the motion elsewhere
#
# `egoego export CLIP.npz --to bvh|glb|amass|csv --out FILE` (in Python `egoego_lib.export.export_clip`)
# writes a clip for other tools: **BVH** for Blender, MotionBuilder and game engines (the canonical skeleton with SMPL joint names,
# Y up, centimetres, channels `Zrotation Yrotation Xrotation`); **glTF binary** for any glTF viewer (an
# animated skeleton driving a skinned capsule body); **AMASS-style** SMPL-H parameters (`poses` (T, 156)
# with zero hands, `trans`, zero `betas`, `mocap_framerate`, `gender` neutral) for SMPL tools; **CSV** joint
# positions. Each file is read back: BVH and AMASS by this package's importers (which put the floor at
# z = 0 and the frame-0 pelvis at the origin, so the comparison applies that same translation), the GLB by
# forward kinematics over its nodes, the CSV as numbers (`export_and_check` does both steps).

# %%
export_dir = out / "export"
clip_checks = export_and_check(clip, export_dir, clip.name)
display(Markdown(round_trip_table(clip_checks)))

# %% [markdown]
# A stage-2 sample goes the same way. The shipped diffusion model (`weights/stage2_diffusion`, what
# `egoego infer` uses; notebook 50 trains and studies the tiny one) draws two bodies for this clip's head trajectory;
# `egoego infer` saves its samples in a `body.npz` like the one below, and `egoego export body.npz` writes
# one file per sample (`--sample i` picks one). The plot draws a frame of each sample as read back from
# its `.glb` over the ground truth.

# %%
run = resolve_run(diffusion_run, "diffusion")[0]
predictor = Stage2Predictor(load_run(run), Stage2Options(SamplerConfig("ddim", 20)))  # 20 steps: a quick demo
head_clip = clip.slice(0, min(clip.num_frames, 120))
body = predictor.predict(*head_of(head_clip), num_samples=2, seed=seed)
body_file = save_body_samples(export_dir / "body.npz", body, seed, run)
sample_checks = []
for fmt in FORMATS:  # as `egoego export body.npz --to FMT --out stage2.EXT`: one file per sample
    for i, written in enumerate(export_file(body_file, fmt, export_dir / export_name("stage2", fmt))):
        sample_checks.append(round_trip(body.clip(i), written.path, fmt))
display(Markdown(round_trip_table(sample_checks)))
frame = head_clip.num_frames // 2
fig = plt.figure(figsize=(5, 5))
ax3 = fig.add_subplot(projection="3d")
plot_skeleton(ax3, head_clip.joints[frame], color="k", label="ground truth")
for i, glb in enumerate(r.path for r in sample_checks if r.format == "glb"):
    plot_skeleton(ax3, read_glb_joints(glb)[frame], color=f"C{i}", label=glb.name, set_limits=False)
ax3.set_title(f"frame {frame}: samples read back from .glb")
ax3.legend(fontsize=7)
figs.show(fig, "glb_samples")

# %% [markdown]
# Open the `.glb` files in any glTF viewer or in Blender (File > Import > glTF 2.0); import the `.bvh` in
# Blender with its default axes (forward -Z, up Y) and scale 0.01 (centimetres). `make test-blender` does
# both headless and compares joint positions.

# %% [markdown]
# ## Summary
#
# EgoEgo cuts egocentric body estimation at the head, so that stage 1 learns from video with head poses
# and stage 2 from mocap alone; only the benchmark needs paired data. The library imported real captures
# onto one body, the viewers show them without a server, and the metrics respond to exactly the
# perturbations they should, with the sizes their formulas predict. Later notebooks use the same clip
# format, the same metrics and the same viewers on the outputs of the models; `egoego export` takes any
# of them to BVH, glTF, AMASS or CSV.

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/00_quickstart.ipynb outputs/try/00_quickstart_tilt.ipynb -p head_tilt_deg 90 -p out_dir outputs/try/00_tilt`:
#   section 4 prints O_head = 2.0000 beside 2√2·sin(45°) = 2; a tilt of 180° gives the largest possible
#   value, 2√2 = 2.83. No other metric moves: the tilt turns the head joint only.
# * `papermill notebooks/00_quickstart.ipynb outputs/try/00_quickstart_drift.ipynb -p jitter_m 0 -p drift_m_per_s 1.0 -p out_dir outputs/try/00_drift`:
#   T_head equals v·(T-1)/(2·fps) exactly (about 3 m for 6 s), MPJPE stays 0 (it is root-relative) and FS
#   grows (the planted feet now slide); Accel is the clip's own, since a constant velocity has no
#   acceleration.
# * `papermill notebooks/00_quickstart.ipynb outputs/try/00_quickstart_jitter.ipynb -p jitter_m 0.05 -p out_dir outputs/try/00_jitter`:
#   MPJPE and Accel_err grow 2.5 times, as √2·σ and √6·σ predict; Accel (the prediction's own) is now
#   almost all noise, which is why a jittery method can look fine in MPJPE and bad in Accel.

# %% [markdown]
# ## Checks
#
# These cells check the run and record its key numbers for the summary; nothing to learn here.

# %%
assert abs(float(np.median(clip.head_position[:, 2])) - 1.45) < 0.2, "head height of a standing adult"
assert all(clean[k] < 1e-3 for k in ("O_head", "T_head", "MPJPE")), "a clip against itself has zero error"
assert abs(values["O_head"] - o_formula) < 1e-3, "O_head of a constant tilt is 2√2·sin(θ/2)"
assert np.all(np.diff([r["MPJPE"] for r in jitter]) > 0) and np.all(np.diff([r["Accel"] for r in jitter]) > 0)
assert (
    np.all(np.diff([r["FS"] for r in drift]) > 0) and max(r["MPJPE"] for r in drift) < 1e-3
)  # float32 rounding only
assert np.all(np.diff([r["O_head"] for r in tilt]) > 0)
assert all(r.joint_error_mm < 1.0 for r in clip_checks), "every format gives the clip back within 1 mm"
assert all(r.joint_error_mm < 1.0 for r in sample_checks), "stage-2 samples also come back within 1 mm"
record_figures(
    out_dir,
    clip=clip.name,
    frames=clip.num_frames,
    **{f"perturbed_{k}": values[k] for k in PAPER_METRICS},
    data_tiny_clips=len(rows),
    data_tiny_seconds=round(sum(r["seconds"] for r in rows), 2),
)
record_figures(
    out_dir,
    export_max_joint_error_mm={r.format: r.joint_error_mm for r in clip_checks},
    stage2_export_max_joint_error_mm=max(r.joint_error_mm for r in sample_checks),
)
