# %% [markdown]
# # 00 · Quickstart: real motion capture, the canonical body and the paper's metrics
#
# This notebook is the workbook's front door. It loads a real motion-capture clip from `data_tiny`
# (converted from CMU and DeepMimic captures onto the canonical SMPL-22 body), shows it as a skeleton
# video and as an interactive 3D page, perturbs it in controlled ways, and computes every metric the
# paper reports (Sec. 4.1: O_head, T_head, MPJPE, Accel, FS) plus the peers' metrics, exactly as the
# official code computes them. Every later notebook reuses these pieces.

# %%
import numpy as np
from IPython.display import HTML, Image, Markdown, Video, display

from egoego_lib.eval.metrics import PAPER_METRICS
from egoego_lib.eval.report import explain_metrics, markdown_table
from egoego_lib.eval.sensitivity import evaluate_perturbed, sweep
from egoego_lib.motion import DATA_TINY, MotionClip, clip_paths
from egoego_lib.motion.augment import Perturbation, perturb
from egoego_lib.motion.importer import read_index
from egoego_lib.paths import resolve
from egoego_lib.viz import animate_clips, plot_trajectories, skeleton_animation_html
from egoego_lib.workbook import record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/00_quickstart"
clip_name = "humanoid3d_walk"
seconds = 6.0  # length of the excerpt shown and measured
jitter_m = 0.02
drift_m_per_s = 0.3
head_tilt_deg = 15.0
seed = 0

# %%
out = resolve(out_dir)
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
display(Image(filename=str(gif), width=240))
display(HTML(f"Interactive 3D view (self-contained, works offline): <code>{page}</code>"))
fig = plot_trajectories(
    None, {"ground-truth head": clip.head_position, "perturbed head": noisy.head_position}
)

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
# ## Summary
#
# The library imported real captures onto one body, the viewers show them without a server, and the
# metrics respond to exactly the perturbations they should. Later notebooks use the same clip format,
# the same metrics and the same viewers on the outputs of the models.

# %%
record_figures(
    out_dir,
    clip=clip.name,
    frames=clip.num_frames,
    **{f"perturbed_{k}": values[k] for k in PAPER_METRICS},
    data_tiny_clips=len(rows),
    data_tiny_seconds=round(sum(r["seconds"] for r in rows), 2),
)
