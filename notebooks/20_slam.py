# ---
# jupyter:
#   egoego:
#     figures:
#     - slam_*
#     - simulated_slam
#     - dis_flow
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
# # 20 · Monocular SLAM on the ego video: the camera track up to a similarity
#
# EgoEgo's stage 1 starts from a monocular SLAM run on the egocentric video (the paper uses DROID-SLAM,
# Sec. 3.1): a camera trajectory with an unknown scale and an unknown gravity direction, which GravityNet
# (gravity) and HeadNet (scale from optical flow) then turn into a metric head track. The raw SLAM track
# is the paper's "SLAM" baseline of Tables 2 and 4; those tables belong to notebook 40, which scores every
# row on the same test sequences as this notebook. DROID-SLAM needs a CUDA GPU, so this notebook runs a CPU
# substitute: pycolmap structure from motion (GLOMAP global mapping, known intrinsics, sequential matching)
# on the ARES-style test sequences of notebook 10, measures it against the ground-truth camera with evo
# (ATE after Sim(3), RPE), looks at the SLAM head baseline per sequence (and finds out how accurate its
# rotations are, section 4), shows the simulated SLAM that GravityNet trains on, and the dense optical flow
# (OpenCV DIS) that HeadNet will read.

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.eval.metrics import o_head, orientation_error_angle_deg, t_head
from egoego_lib.eval.paper_numbers import PAPER, RELEASE_DEMO
from egoego_lib.eval.report import markdown_table
from egoego_lib.eval.stage1 import sequence_set
from egoego_lib.flow import DisFlowConfig, compute_flow, end_point_error, summarize_flow
from egoego_lib.geometry import relative_angle
from egoego_lib.paths import resolve
from egoego_lib.render import flow_sequence, load_depth, read_video
from egoego_lib.render.camera import head_poses
from egoego_lib.slam import (
    ColmapBackend,
    ColmapConfig,
    SimulatedSlam,
    SimulatedSlamConfig,
    evaluate_trajectory,
    first_frame_aligned_head,
    plot_evaluation,
    run_slam,
)
from egoego_lib.synth import SynthConfig, ensure_dataset, load_manifest, load_sequence, slam_cache_dir
from egoego_lib.synth.config import camera_description
from egoego_lib.workbook import Figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/20_slam"
dataset_dir = ""  # an ARES dataset (egoego synth); empty: the shared one (outputs/cache/ares, notebook 10)
motions_dir = "data_tiny/clips"  # used only to make the dataset
scenes = 4
seed = 0
split = "test"  # which sequences to run SLAM on
max_sequences = 4  # the longest 4: notebook 40's set (Tables 1, 2, 4, 5); about 1 minute on 2 cores
mapper = (
    "global"  # "global" (GLOMAP; incremental runs as a fallback when it registers too few) or "incremental"
)
max_features = 2048
overlap = 10
threads = 2
reuse_slam = True  # reuse SLAM results cached under outputs/cache/slam (shared with notebooks 30, 40)
sim_drifts = [0.0, 0.0005, 0.002, 0.005]  # simulated translation drift, metres per frame
sim_runs = 200  # simulated SLAM runs timed (GravityNet trains on many)
flow_pairs = 30

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
data = (  # the shared dataset: made once (by notebook 10 or here), then reused
    resolve(dataset_dir)
    if dataset_dir
    else ensure_dataset(resolve(motions_dir), SynthConfig(seed=seed, scenes=scenes, skip_short=True))
)
print(f"dataset {data}")
if not (data / "manifest.jsonl").is_file():
    raise FileNotFoundError(
        f"{data}: no ARES dataset here; run notebook 10 (or `egoego synth`) first, or leave dataset_dir empty"
    )
manifest = load_manifest(data)
camera_words = camera_description(json.loads((data / "dataset.json").read_text())["config"])
print(f"frames: {camera_words}")
slam_config = ColmapConfig(mapper=mapper, max_features=max_features, overlap=overlap, num_threads=threads)
backend = ColmapBackend(slam_config)
# the one declared sequence set of Tables 1, 2, 4 and 5 (notebooks 40, 55, 60): the split's longest
# sequences, minus those whose SLAM fails (runs SLAM into the shared cache where it is missing)
chosen = sequence_set(data, split, max_sequences, slam_config)
rows = chosen.rows
print(f"{len(rows)} {split} sequences; dropped: {chosen.dropped or 'none'}")
print(
    markdown_table(
        ("sequence", "frames", "scene", "source clip"),
        [(m["id"], m["frames"], m["scene"], m["source_clip"]) for m in rows],
    )
)

# %% [markdown]
# ## 1. SLAM on one sequence
#
# `run_slam` reads the sequence folder (video, intrinsics from camera.json, ground-truth camera poses
# `T_world_cam = T_world_head @ T_head_cam`), runs the backend and evaluates. The estimate lives in its own
# frame ("slam"): arbitrary origin, orientation and scale. For the comparison it is aligned to the ground
# truth by the best similarity (Umeyama, as evo and the official release do); the scale of that alignment
# (metres per SLAM unit) is what HeadNet has to estimate.

# %%
runs = {}
for m in rows:
    cache = slam_cache_dir(data, m["id"]) if reuse_slam else None
    runs[m["id"]] = run_slam(data / m["path"], backend, cache_dir=cache)
slam_seconds = sum(r.result.timings["total"] for r in runs.values())  # as measured (also when cached)
first = runs[rows[0]["id"]]
print({k: v for k, v in first.result.summary().items() if k != "segments"})
fig = plt.figure(figsize=(11, 4.2), layout="constrained")
plot_evaluation(first.evaluation, title=rows[0]["id"], fig=fig)
figs.show(fig, f"slam_{rows[0]['id']}")

# %% [markdown]
# ## 2. Trajectories of all test sequences vs ground truth
#
# Top-down view of the ground truth (black) and the Sim(3)-aligned SLAM track (orange), and the errors
# over time. Grey bands are frames without a pose in the evaluated segment: frames SLAM could not
# register (walls filling the view, fast turns) and, when tracking broke, other segments with their own gauge.

# %%
for m in rows[1:]:
    ev = runs[m["id"]].evaluation
    if ev is not None:
        fig = plt.figure(figsize=(11, 4.2), layout="constrained")
        plot_evaluation(ev, title=m["id"], fig=fig)
        figs.show(fig, f"slam_{m['id']}")

# %% [markdown]
# ## 3. ATE / RPE table
#
# ATE = position rmse after Sim(3) (cm, and % of the path); rotation after the same alignment and after
# the best constant rotation (a position alignment of a short, nearly planar walk leaves the rotation
# about the path loosely fixed); RPE over 1 and 10 frames; coverage = share of frames in the evaluated
# (largest) segment; warnings = what the sanity checks flagged.

# %%
table = []
for m in rows:
    r = runs[m["id"]]
    e = r.evaluation.metrics if r.evaluation else None
    table.append(
        (
            m["id"],
            f"{int(r.result.registered.sum())}/{r.result.num_frames}",
            len(r.result.segments),
            100 * e.ate_rmse if e else float("nan"),
            e.ate_percent if e else float("nan"),
            e.rot_rmse_deg if e else float("nan"),
            e.rot_aligned_rmse_deg if e else float("nan"),
            100 * e.rpe_trans[1] if e else float("nan"),
            e.rpe_rot_deg[1] if e else float("nan"),
            100 * e.rpe_trans[10] if e else float("nan"),
            e.coverage if e else 0.0,
            r.result.timings.get("total", float("nan")),
            len(r.result.warnings),
        )
    )
headers = (
    "sequence",
    "registered",
    "segments",
    "ATE cm",
    "ATE %",
    "rot °",
    "rot (rot-aligned) °",
    "RPE1 cm",
    "RPE1 °",
    "RPE10 cm",
    "coverage",
    "SLAM s",
    "warnings",
)
print(markdown_table(headers, table))
evaluated = [runs[m["id"]].evaluation.metrics for m in rows if runs[m["id"]].evaluation]
mean_ate_cm = float(np.mean([100 * e.ate_rmse for e in evaluated]))
mean_ate_pct = float(np.mean([e.ate_percent for e in evaluated]))
for m in rows:
    for w in runs[m["id"]].result.warnings:
        print(f"{m['id']}: {w}")

# %% [markdown]
# ## 4. The SLAM head baseline, and how good SLAM's rotations are
#
# The paper's "SLAM" baseline takes the DROID-SLAM track as it is (its units taken as metres), moves it to
# the head and rotates / translates it onto the ground-truth first head pose, then measures O_head (mean
# Frobenius distance of head rotations) and T_head (mean head position error, mm). "+ oracle scale" uses
# the ground-truth Sim(3) scale instead (an upper bound for HeadNet's scale). Here it is per sequence, with
# the head rotation error in degrees; notebook 40 puts the mean of these into Tables 2 and 4, beside the
# rows that add HeadNet's scale, GravityNet's gravity and HeadNet's rotations.

# %%
base_rows = []
baseline = {"slam": [], "slam_oracle_scale": []}
rot_err_deg = {}
for m in rows:
    r = runs[m["id"]]
    if r.evaluation is None:
        continue
    motion = load_sequence(data / m["path"]).motion
    gt_head = head_poses(motion.joints, motion.rotations)
    cells = [m["id"]]
    for key, s in (("slam", 1.0), ("slam_oracle_scale", r.evaluation.metrics.scale)):
        frames, T_head = first_frame_aligned_head(
            r.result.trajectory(), r.input.T_world_cam, r.input.T_head_cam, s
        )
        o, t = (
            o_head(T_head[:, :3, :3], gt_head[frames, :3, :3]),
            t_head(T_head[:, :3, 3], gt_head[frames, :3, 3]),
        )
        baseline[key].append((o, t))
        cells += [o, t]
        if key == "slam":  # the head rotation error per frame, degrees
            rot_err_deg[m["id"]] = np.degrees(relative_angle(T_head[:, :3, :3], gt_head[frames, :3, :3]))
            cells += [rot_err_deg[m["id"]].mean(), rot_err_deg[m["id"]].max()]
    base_rows.append(cells)
print(
    markdown_table(
        (
            "sequence",
            "SLAM O_head",
            "SLAM T_head mm",
            "rotation error, mean °",
            "max °",
            "+oracle scale O_head",
            "+oracle scale T_head mm",
        ),
        base_rows,
    )
)
slam_t_head = float(np.mean([t for _, t in baseline["slam"]]))
slam_o_head = float(np.mean([o for o, _ in baseline["slam"]]))
scaled_t_head = float(np.mean([t for _, t in baseline["slam_oracle_scale"]]))

# %% [markdown]
# The paper's premise for HeadNet's rotations is that monocular SLAM "tends to be less accurate in
# estimating relative head rotation than translation" (Sec. 3.1). Whether that holds depends on the SLAM
# and the video; here is what this run says (O_head of a constant error θ is 2√2·sin(θ/2), so an O_head
# converts to an equivalent angle θ = 2·asin(O_head / 2√2)).

# %%
per_seq_mean = {k: float(v.mean()) for k, v in rot_err_deg.items()}
worst_seq = max(rot_err_deg, key=lambda k: rot_err_deg[k].max())
FAILS_DEG = 5.0  # a mean head rotation error above this counts as SLAM's rotations failing
failing = {k: v for k, v in per_seq_mean.items() if v > FAILS_DEG}
lost = {m["id"]: (int(m["frames"] - runs[m["id"]].result.registered.sum()), m["frames"]) for m in rows}
lost = {k: v for k, v in lost.items() if v[0] > 0}
paper_o = PAPER["table2"]["DROID-SLAM"]["ARES/O_head"]


if failing:
    exception = "The exception, where they fail: " + "; ".join(
        f"{k} ({v:.1f}° on average)" for k, v in failing.items()
    )
else:
    exception = f"No sequence has a mean error above {FAILS_DEG:g}° on this run"
if lost:
    exception += "; where SLAM struggles it loses frames instead: " + ", ".join(
        f"{k} ({n} of {T} frames unregistered)" for k, (n, T) in lost.items()
    )
if chosen.dropped:
    exception += "; dropped from every table: " + "; ".join(
        f"{k} ({why})" for k, why in chosen.dropped.items()
    )
mean_rot_deg = float(np.mean(list(per_seq_mean.values())))
verdict = (
    f"**On {camera_words}, pycolmap's rotations are accurate, so the paper's premise (SLAM rotations are "
    f"poor) does not hold here.**"
    if mean_rot_deg <= FAILS_DEG
    else f"**On {camera_words}, pycolmap's rotations fail, as the paper's premise says.**"
)
display(
    Markdown(
        f"{verdict} Placed on the first true head pose, pycolmap's head rotations are off "
        f"by {mean_rot_deg:.2f}° on average over the {len(per_seq_mean)} sequences "
        f"(per sequence: {', '.join(f'{k} {v:.2f}°' for k, v in per_seq_mean.items())}); the worst single "
        f"frame is {rot_err_deg[worst_seq].max():.2f}° ({worst_seq}). Our mean O_head {slam_o_head:.3f} is "
        f"an equivalent {orientation_error_angle_deg(slam_o_head):.2f}°; the paper's DROID-SLAM baseline has O_head {paper_o} "
        f"on ARES, an equivalent {orientation_error_angle_deg(paper_o):.0f}°. After the best constant rotation (section 3's "
        f"last rotation column) the camera rotations are within {max(e.rot_aligned_rmse_deg for e in evaluated):.2f}° "
        f"rms; the larger 'rot °' values there (up to {max(e.rot_rmse_deg for e in evaluated):.1f}°) come from "
        f"aligning on positions only, which leaves the rotation about a nearly straight path loosely fixed. "
        f"{exception}. Notebooks 30 and 40 point back "
        + (
            "here: with SLAM rotations this good, GravityNet and HeadNet's rotations have little to correct."
            if mean_rot_deg <= FAILS_DEG
            else "here: this is where GravityNet and HeadNet's rotations have something to correct."
        )
    )
)

# %% [markdown]
# Where SLAM is weakest, frame by frame: the head rotation error of every sequence over time (frames SLAM
# did not register are marked on the time axis; their pose is interpolated or missing), and the frame
# with the largest error of the worst sequence beside its neighbours, as the camera recorded them.
# Notebook 10 shows what the camera adds to a clean render; `camera` = "clean" there (and `egoego synth
# --camera clean`) makes the dataset without it, to compare.

# %%
fig = plt.figure(figsize=(13, 6.5), layout="constrained")
grid = fig.add_gridspec(2, 5)
ax = fig.add_subplot(grid[0, :])
for m in rows:
    r = runs[m["id"]]
    if m["id"] not in rot_err_deg:
        continue
    frames_eval, _ = first_frame_aligned_head(
        r.result.trajectory(), r.input.T_world_cam, r.input.T_head_cam, 1.0
    )
    (line,) = ax.plot(frames_eval, rot_err_deg[m["id"]], label=m["id"])
    missing = np.flatnonzero(~r.result.registered)
    ax.plot(missing, np.zeros(len(missing)), "x", color=line.get_color(), markersize=7)
ax.axhline(FAILS_DEG, color="0.5", ls="--", lw=1, label=f"{FAILS_DEG:g}° (counted as failing)")
ax.set_xlabel("frame")
ax.set_ylabel("head rotation error (°)")
ax.set_title(f"SLAM head rotation error per frame (x: unregistered), {camera_words}")
ax.legend(fontsize=8)
worst_frame = int(np.argmax(rot_err_deg[worst_seq]))
worst_video = load_sequence(data / next(m for m in rows if m["id"] == worst_seq)["path"]).frames()
worst_frames_eval, _ = first_frame_aligned_head(
    runs[worst_seq].result.trajectory(),
    runs[worst_seq].input.T_world_cam,
    runs[worst_seq].input.T_head_cam,
    1.0,
)
worst_t = int(worst_frames_eval[worst_frame])
for i, t in enumerate(range(worst_t - 2, worst_t + 3)):
    a = fig.add_subplot(grid[1, i])
    t = int(np.clip(t, 0, len(worst_video) - 1))
    a.imshow(worst_video[t])
    a.set_title(f"frame {t}" + (" (largest error)" if t == worst_t else ""), fontsize=9)
    a.axis("off")
figs.show(fig, "slam_failures")

# %% [markdown]
# ## 5. Simulated SLAM (what GravityNet trains on)
#
# `SimulatedSlam.run_from_poses` takes ground-truth poses and returns a SLAM-like track: drift that
# accumulates like visual odometry (rotation, translation, a wandering scale), per-frame jitter, and an
# unknown similarity gauge (uniform rotation, log-uniform scale in [0.1, 10] as the official GravityNet
# augmentation). The gauge is known (`true_gauge`), so the up vector in the SLAM frame, GravityNet's target,
# is known too. Below: ATE after Sim(3) as the drift grows, on the same ground truth, and the cost per run.

# %%
sim_rows = []
gt_cam = first.input.T_world_cam
for d in sim_drifts:
    cfg = SimulatedSlamConfig(translation_drift=d)
    ev = evaluate_trajectory(SimulatedSlam(cfg).run_from_poses(gt_cam, seed=seed).trajectory(), gt_cam)
    sim_rows.append(
        (
            f"{d:g}",
            100 * ev.metrics.ate_rmse,
            ev.metrics.ate_percent,
            ev.metrics.rpe_rot_deg[1],
            1 / ev.metrics.scale,
        )
    )
print(
    markdown_table(
        ("translation drift m/frame", "ATE cm", "ATE %", "RPE1 °", "recovered gauge scale"), sim_rows
    )
)
sim = SimulatedSlam()
sims = [sim.run_from_poses(gt_cam, seed=k) for k in range(sim_runs)]
sim_ms = 1000 * float(np.mean([s.timings["total"] for s in sims]))
scales = np.array([s.true_gauge.scale for s in sims])
print(f"{sim_ms:.2f} ms per {len(gt_cam)}-frame run; gauge scales {scales.min():.2f}-{scales.max():.2f}")
default_ev = evaluate_trajectory(sims[0].trajectory(), gt_cam)
fig, ax = plt.subplots(1, 2, figsize=(11, 4))
ax[0].plot(default_ev.p_gt[:, 0], default_ev.p_gt[:, 1], "k-", lw=2, label="ground truth")
ax[0].plot(default_ev.p_est[:, 0], default_ev.p_est[:, 1], "C2-", label="simulated SLAM (aligned)")
if first.evaluation is not None:
    ax[0].plot(
        first.evaluation.p_est[:, 0], first.evaluation.p_est[:, 1], "C1--", lw=1, label="pycolmap (aligned)"
    )
ax[0].set_aspect("equal", adjustable="datalim")
ax[0].legend(fontsize=8)
ax[0].set_title(f"{rows[0]['id']}: simulated vs real SLAM")
ax[1].hist(np.log10(scales), bins=20)
ax[1].set_xlabel("log10 gauge scale (SLAM units per metre)")
ax[1].set_title(f"{sim_runs} simulated gauges")
figs.show(fig, "simulated_slam")

# %% [markdown]
# ## 6. Optical flow for HeadNet (OpenCV DIS)
#
# HeadNet reads optical flow (the paper: RAFT + a frozen ResNet). On a CPU, DIS (MEDIUM preset) computes
# dense flow between consecutive frames; here it is compared with the exact flow from the renderer's depth
# and the camera poses (end-point error, pixels), and summarised per pair as a 16 x 16 grid plus global
# statistics (divergence ~ forward motion, mean flow ~ yaw / pitch), the cheap input of a learned encoder.

# %%
seq0 = data / rows[0]["path"]
frames = read_video(seq0 / "video.mp4")[: flow_pairs + 1]
depth = load_depth(seq0 / "depth.npz")[: flow_pairs + 1]
flow = compute_flow(frames, DisFlowConfig(progress=False))
gt_flow = flow_sequence(depth, first.input.T_world_cam[: flow_pairs + 1], first.input.intrinsics.K)
epe = end_point_error(flow, gt_flow, border=8)
summary = summarize_flow(flow)
print(
    f"DIS medium at {frames.shape[2]}x{frames.shape[1]}; EPE mean {epe.mean():.2f} px, median {np.median(epe):.2f} px (GT flow mean {np.nanmean(np.linalg.norm(gt_flow, axis=-1)):.2f} px)"
)
shown = min(10, len(flow) - 1)  # a frame pair flow_pairs has (the rehearsal computes 10)
fig, ax = plt.subplots(1, 3, figsize=(14, 4))
ax[0].imshow(frames[shown])
ax[0].set_title(f"frame {shown}")
ax[1].imshow(np.linalg.norm(flow[shown], axis=-1), cmap="viridis")
ax[1].set_title("DIS flow magnitude (px)")
ax[2].plot(summary.stat("mean_u") * 100, label="mean u (% width)")
ax[2].plot(summary.stat("divergence") * 100, label="divergence (x100)")
ax[2].set_xlabel("frame pair")
ax[2].legend(fontsize=8)
ax[2].set_title(f"summaries: {summary.vectors().shape[1]} numbers per pair")
for a in ax[:2]:
    a.axis("off")
figs.show(fig, "dis_flow")

# %% [markdown]
# ## 7. Reproduced vs paper
#
# The paper's SLAM numbers come from DROID-SLAM on real Replica renders; ours from pycolmap on procedural
# rooms with real mocap. The paper gives no SLAM ATE; the reference point is what the official release's
# demo files show (next cell). T_head of the raw SLAM head depends mostly on the arbitrary SLAM scale, so
# it is context, not a target; the paper's Tables 2 and 4 are compared in notebook 40.

# %%
display(
    Markdown(
        f"On the official release's demo sequence, DROID-SLAM's track matches the ground truth to an ATE of "
        f"{RELEASE_DEMO['slam_ate_cm']} cm after Sim(3), at a scale of {RELEASE_DEMO['slam_scale_m_per_unit']} "
        f"m per SLAM unit. The release reads DROID-SLAM's quaternions as (w, x, y, z), while DROID-SLAM writes "
        f"(x, y, z, w): read the release's way, the demo's relative rotations differ from the ground truth by "
        f"about {RELEASE_DEMO['quaternion_residual_deg_as_wxyz']}° (read as DROID-SLAM writes them, they agree). "
        f"So part of the paper's poor SLAM O_head may come from that misreading, not from SLAM."
    )
)
paper = [
    ("SLAM backend", "DROID-SLAM (CUDA)", "pycolmap 4 GLOMAP (CPU)"),
    (
        "SLAM ATE after Sim(3), cm",
        f"{RELEASE_DEMO['slam_ate_cm']} (demo sequence)",
        f"{mean_ate_cm:.2f} (mean of {len(evaluated)})",
    ),
    ("SLAM ATE, % of path", "-", f"{mean_ate_pct:.2f}"),
    (
        "SLAM scale, m per SLAM unit",
        f"{RELEASE_DEMO['slam_scale_m_per_unit']} (demo sequence)",
        f"{min(e.scale for e in evaluated):.3f}-{max(e.scale for e in evaluated):.3f}",
    ),
    (
        "SLAM head O_head (ARES; the tables are notebook 40's)",
        f"{PAPER['table2']['DROID-SLAM']['ARES/O_head']}",
        f"{slam_o_head:.3f}",
    ),
    (
        "quaternions read as wxyz: residual rotation, deg",
        f"{RELEASE_DEMO['quaternion_residual_deg_as_wxyz']} (demo sequence)",
        "-",
    ),
]
print(markdown_table(("", "paper / release", f"ours ({profile})"), paper))

# %% [markdown]
# ## Summary
#
# * pycolmap with known, frozen intrinsics, sequential matching and GLOMAP tracks the ARES-style ego videos
#   to about a centimetre after Sim(3) where the view is textured; where the head faces a wall from close
#   up, frames are not registered and the track splits into segments with separate gauges, which the
#   result reports (registered mask, segments, warnings) rather than hiding.
# * How good its head rotations are on these renders (the head-mounted camera's blur, exposure changes,
#   noise and compression, and plain painted walls: notebook 10) is section 4's measurement, with the
#   sequences where they fail and the frames it loses; whether the paper's reason for replacing them with
#   HeadNet's holds here is decided there from the numbers.
# * The raw SLAM head track, placed on the first ground-truth head pose as in the paper, is far off in
#   T_head because its scale is arbitrary: this is what HeadNet's scale and GravityNet's gravity fix
#   (notebooks 30 and 40; Tables 2 and 4 are notebook 40's).
# * Simulated SLAM gives GravityNet unlimited training tracks with a known gauge in about a millisecond each.
# * DIS flow is within a fraction of a pixel of the exact flow; its per-pair summaries feed HeadNet.
# * Library entry points: `run_slam(sequence_or_video)`, `SlamResult.trajectory()`,
#   `SimulatedSlam().run_from_poses(T_world_cam)`, `compute_flow` / `flow_summaries`; CLI `egoego slam`.
#   SLAM results are cached per (dataset, sequence, SLAM config) and reused by notebooks 30 and 40.

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/20_slam.ipynb outputs/try/20_slam_incremental.ipynb -p mapper incremental -p out_dir outputs/try/20_incremental`:
#   COLMAP's incremental mapper instead of GLOMAP's global one. It adds frames one at a time with a bundle
#   adjustment after each, so the "SLAM s" column grows; on these textured rooms the ATE barely changes,
#   which is why the global mapper is the default.
# * `papermill notebooks/20_slam.ipynb outputs/try/20_slam_features.ipynb -p max_features 256 -p out_dir outputs/try/20_features`:
#   an eighth of the SIFT features per frame. Watch the "registered" and "segments" columns and the
#   warnings: frames facing plain walls are the first to drop out, and the ATE grows.
# * `papermill notebooks/20_slam.ipynb outputs/try/20_slam_overlap.ipynb -p overlap 2 -p out_dir outputs/try/20_overlap`:
#   each frame matched with only the next 2 instead of 10. Fewer constraints tie distant frames together,
#   so the drift over 10 frames (RPE10) grows more than the error over 1 (RPE1).

# %% [markdown]
# ## Checks
#
# These cells check the run and record its key numbers for the summary; nothing to learn here.

# %%
assert evaluated and mean_ate_pct < 10.0, "SLAM is far off on the tiny test sequences"
assert sim_rows[0][1] < sim_rows[-1][1], "ATE must grow with the drift"
assert np.median(epe) < 1.0
record_figures(
    out,
    slam_sequences=len(rows),
    slam_mean_ate_cm=round(mean_ate_cm, 3),
    slam_mean_ate_percent=round(mean_ate_pct, 3),
    slam_registered_fraction=round(
        float(np.mean([runs[m["id"]].result.registered_fraction for m in rows])), 3
    ),
    slam_seconds=round(slam_seconds, 1),
    slam_o_head=round(slam_o_head, 3),
    slam_t_head_mm=round(slam_t_head, 1),
    slam_oracle_scale_t_head_mm=round(scaled_t_head, 1),
    sim_ms_per_run=round(sim_ms, 3),
    sim_ate_percent_by_drift={d: round(p, 3) for d, _, p, _, _ in sim_rows},
    dis_epe_mean_px=round(float(epe.mean()), 3),
)
