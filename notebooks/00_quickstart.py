# ---
# jupyter:
#   egoego:
#     figures:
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
# # 00 · Quickstart: real motion capture, the canonical body and the paper's metrics
#
# This notebook is the workbook's front door. It loads a real motion-capture clip from `data_tiny`
# (converted from CMU and DeepMimic captures onto the canonical SMPL-22 body), shows it as a skeleton
# video and as an interactive 3D page, perturbs it in controlled ways, and computes every metric the
# paper reports (Sec. 4.1: O_head, T_head, MPJPE, Accel, FS) plus the peers' metrics, exactly as the
# official code computes them. Every later notebook reuses these pieces. Last, it takes motion elsewhere:
# a clip and a stage-2 sample exported to BVH, glTF, AMASS-style SMPL-H parameters and CSV, each read back.

# %%
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import HTML, Markdown, Video, display

from egoego_lib.eval.metrics import PAPER_METRICS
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
assert abs(float(np.median(clip.head_position[:, 2])) - 1.45) < 0.2, "head height of a standing adult"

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
# preprocessing). Units are the paper's: millimetres, and mm/frame² for acceleration.

# %%
values = evaluate_perturbed(clip, perturbation)
display(Markdown(explain_metrics(values)))
clean = evaluate_perturbed(clip, Perturbation())
assert all(clean[k] < 1e-3 for k in ("O_head", "T_head", "MPJPE")), "a clip against itself has zero error"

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
assert np.all(np.diff([r["MPJPE"] for r in jitter]) > 0) and np.all(np.diff([r["Accel"] for r in jitter]) > 0)
assert (
    np.all(np.diff([r["FS"] for r in drift]) > 0) and max(r["MPJPE"] for r in drift) < 1e-3
)  # float32 rounding only
assert np.all(np.diff([r["O_head"] for r in tilt]) > 0)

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
assert all(r.joint_error_mm < 1.0 for r in clip_checks), "every format gives the clip back within 1 mm"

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
assert all(r.joint_error_mm < 1.0 for r in sample_checks), "stage-2 samples also come back within 1 mm"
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
# The library imported real captures onto one body, the viewers show them without a server, and the
# metrics respond to exactly the perturbations they should. Later notebooks use the same clip format,
# the same metrics and the same viewers on the outputs of the models; `egoego export` takes any of them to
# BVH, glTF, AMASS or CSV.

# %%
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
