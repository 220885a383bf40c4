# ---
# jupyter:
#   egoego:
#     figures:
#     - scene
#     - penetration
#     - ego_frames
#     - ego_depth_flow
#     - camera_effects
#     - camera_effects_trace
#     - third_person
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
# # 10 · ARES synthesis: motions placed in textured rooms, rendered from the head
#
# The paper benchmarks on **AMASS-Replica-Ego-Syn (ARES)** (Sec. 3.3 "Synthetic Data Generation",
# Fig. 4, dataset facts in Sec. 4.1): AMASS motions cut into 150-frame sub-sequences, placed on the
# floor of Replica scenes, cut where the body penetrates the scene (SDF penetration loss > 2), and
# rendered from the head with Habitat at 224 x 224, 30 fps; 18 scenes, 5 of them unseen at test time.
# Replica and Habitat are not available here, so this notebook runs our own generator
# (`egoego_lib.synth`) on procedural textured rooms (or any scene mesh you bring) with real mocap
# from `data_tiny`, and shows how a sequence is made, what the ego video looks like, and the
# dataset's statistics. Every later stage reads these folders: ego video, depth, camera poses and
# ground-truth bodies.

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.eval.report import markdown_table
from egoego_lib.motion import MotionClip
from egoego_lib.paths import resolve
from egoego_lib.render import flow_from_depth, image_grid, render_preview
from egoego_lib.render.effects import CameraEffects
from egoego_lib.scene import Placer, ProceduralSceneConfig, capsule_body
from egoego_lib.scene.body import OFFICIAL_PENETRATION_THRESHOLD, SMPL_NUM_VERTICES, SMPL_SURFACE_AREA
from egoego_lib.slam.lens import undistort_frames
from egoego_lib.synth import (
    SynthConfig,
    build_report,
    build_scene,
    ensure_dataset,
    load_manifest,
    load_sequence,
    make_plan,
)
from egoego_lib.synth.generator import camera_options
from egoego_lib.synth.sequence import rerender, unit_rng
from egoego_lib.workbook import Figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/10_ares_synthesis"
motions_dir = "data_tiny/clips"  # native clips (egoego import); full: your converted AMASS
dataset_dir = ""  # where the dataset is (made there if missing); empty: the shared cache (outputs/cache/ares)
scenes = 4  # procedural rooms
scene_files = []  # scene meshes you own, e.g. Replica's habitat/mesh_semantic.ply
floor_label = None  # e.g. "floor" for Replica semantic meshes (None: detect the floor)
seed = 0
size = 224
copies = 1  # scenes per motion window
shard = "0/1"
skip_short = True  # DeepMimic loops shorter than 80 frames become rejects, not errors
grid_frames = 12
camera = "head-mounted"  # or "clean": the renderer's frames without blur, exposure changes or noise
lens = "pinhole"  # the camera's lens, e.g. "opencv:-0.3,0.08,0,0" (a GoPro-like barrel)
textures = "noise"  # or "photos": walls, floors and fabric from the photographs inside scikit-image

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
config = SynthConfig(
    seed=seed,
    scenes=scenes,
    scene_files=tuple(str(resolve(p)) for p in scene_files),
    floor_label=floor_label,
    size=size,
    copies=copies,
    skip_short=skip_short,
    lens=lens,
    procedural=ProceduralSceneConfig(textures=textures),
    **camera_options(camera),
)
plan = make_plan(resolve(motions_dir), config)
print(
    f"{len(plan.motions)} motion files -> {len(plan.units)} (window, scene) units over {len(plan.scenes)} scenes"
)
print(markdown_table(("scene", "kind", "split"), [(s.scene_id, s.kind, s.split) for s in plan.scenes]))

# %% [markdown]
# ## 1. A scene
#
# A procedural room is a union of rectangles (rectangle, L or U shape) with furniture made of boxes.
# Every surface has its own random texture cell, so nothing repeats: floors, furniture and a fifth of the
# walls and ceilings get value noise, shapes and lines; the other walls and ceilings are painted plain,
# one colour with a few posters, as most real rooms are (`ProceduralSceneConfig.plain_walls`, 0.8). A
# head that turns to such a wall gives a tracker nothing to hold on to, which is where notebook 20's SLAM
# loses frames. The walkable floor (green) keeps 0.3 m from walls and 0.25 m from furniture; the signed
# distance is analytic.

# %%
scene = build_scene(plan.scenes[0], config)
fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
ax[0].imshow(render_preview(scene, None, width=640, height=480))
ax[0].set_title(
    f"{scene.scene_id}: {scene.description['shape']}, {len(scene.description['furniture'])} pieces"
)
lo = scene.floor.origin
extent = (
    lo[0],
    lo[0] + scene.floor.walkable.shape[1] * scene.floor.cell,
    lo[1],
    lo[1] + scene.floor.walkable.shape[0] * scene.floor.cell,
)
ax[1].imshow(scene.floor.support * 1.0 + scene.floor.walkable, origin="lower", extent=extent, cmap="Greens")
ax[1].set_title(f"floor (light) and walkable (dark): {scene.floor.area:.1f} m²")
ax[2].imshow(scene.mesh.atlas)
ax[2].set_title(f"texture atlas: {scene.description['surfaces']} unique surfaces")
for a in ax:
    a.axis("off")
figs.show(fig, "scene")

# %% [markdown]
# ## 2. Run the generator
#
# `synthesize` is what `egoego synth` runs. It is deterministic for a seed, resumable (a finished
# sequence folder is skipped; a half-written one never looks finished) and shardable. `ensure_dataset`
# runs it into the shared cache (`outputs/cache/ares/<hash of config and motions>/`), so notebooks 20, 30
# and 40 read this very dataset instead of rendering their own.

# %%
dataset_dir = ensure_dataset(
    resolve(motions_dir), config, shard=tuple(int(x) for x in shard.split("/")), folder=dataset_dir or None
)
report = build_report(dataset_dir)  # the build record: written, rejected, seconds (of the first build)
print(
    f"{dataset_dir}: written {report.get('written')}, rejected {report.get('rejected')}, "
    f"built in {report.get('seconds')} s"
)
print(report.get("timings", {}))
manifest = load_manifest(dataset_dir)
if not manifest:
    raise ValueError(f"{dataset_dir}: no sequence survived: check the motions and the scenes")

# %% [markdown]
# ## 3. How a sequence is made: placement, penetration trace, cut
#
# The body is a set of points on capsules around the bones (SMPL's surface has 6,890 vertices; the count
# of ours is printed below). The paper's threshold of 2 on `L_pen = sum |negative SDF|` is a sum over
# vertices, so it is rescaled by point density, `2 * (N / A) / (6890 / A_SMPL)`, to mean the same
# physical penetration (about a 10 x 10 cm patch of skin 5 cm deep). A window is cut at the first frame
# above it (or leaving the floor), 10 more frames are dropped, and it is kept if 70 frames remain. Up to
# 10 random placements are tried.

# %%
body = capsule_body(config.placement.point_spacing)
print(
    f"{body.num_points} body points over {body.area:.2f} m² (SMPL: {SMPL_NUM_VERTICES} vertices over "
    f"{SMPL_SURFACE_AREA} m²): threshold {OFFICIAL_PENETRATION_THRESHOLD:g} x {body.density:.0f} / "
    f"{SMPL_NUM_VERTICES / SMPL_SURFACE_AREA:.0f} = {body.penetration_threshold():.3f}"
)
cut_rows = [m for m in manifest if m["cut_reason"] == "penetration"] or manifest
seq = load_sequence(dataset_dir / cut_rows[0]["path"])
pl = seq.scene["placement"]
trace = np.array(pl["penetration_trace"])
rejected = [json.loads(line) for line in (dataset_dir / "rejects.jsonl").read_text().splitlines()]
placed_rejects = [r for r in rejected if r["reason"].startswith("too_short_after")]

fig, ax = plt.subplots(1, 2, figsize=(14, 3.8))
ax[0].plot(trace, label="L_pen per frame")
ax[0].axhline(pl["penetration_threshold"], color="r", ls="--", label="threshold")
ax[0].axvspan(0, pl["kept_frames"], color="g", alpha=0.1, label=f"kept ({pl['kept_frames']} frames)")
ax[0].axvline(pl["cut_frame"], color="k", label=f"cut ({pl['cut_reason']})")
ax[0].set_yscale("symlog", linthresh=0.1)
ax[0].set_ylim(0, None)
ax[0].set_title(f"accepted: {seq.motion.name} (try {pl['attempts']})")
ax[0].set_xlabel("frame")
ax[0].legend(fontsize=8)
if placed_rejects:  # replay a rejected window's tries: the unit's own random stream gives the same draws
    rej = placed_rejects[0]
    unit = next(u for u in plan.units if u.unit_id == rej["id"])
    spec = next(s for s in plan.scenes if s.scene_id == rej["scene"])
    window = MotionClip.load(resolve(motions_dir) / unit.clip).slice(unit.start, unit.stop)
    tries = list(Placer(build_scene(spec, config), config.placement).attempts(window, unit_rng(config, unit)))
    for t in tries:
        ax[1].plot(t.penetration, lw=1)
    ax[1].axhline(tries[0].threshold, color="r", ls="--")
    ax[1].set_yscale("symlog", linthresh=0.1)
    ax[1].set_ylim(0, None)
    ax[1].set_title(
        f"rejected: {rej['id']} ({len(tries)} tries, best keeps {max(t.cut.keep for t in tries)})"
    )
    ax[1].set_xlabel("frame")
figs.show(fig, "penetration")

# %% [markdown]
# ## 4. The ego video
#
# Frames from the head camera (OpenCV axes, 90° field of view, at the eyes: 8 cm above and 9 cm in
# front of the head joint, `T_head_cam` in camera.json), with the metric depth stored next to them.

# %%
longest = max(
    (m for m in manifest if m["cut_reason"] == "end"), key=lambda m: m["frames"], default=manifest[0]
)
seq = load_sequence(dataset_dir / longest["path"])
frames, depth = seq.frames(), seq.depth()
pick = np.linspace(0, len(frames) - 1, grid_frames).astype(int)
fig = plt.figure(figsize=(15, 5.5))
plt.imshow(image_grid(frames[pick], cols=grid_frames // 2))
plt.axis("off")
plt.title(f"{seq.motion.name}: every {pick[1] - pick[0]}th frame of {len(frames)}")
figs.show(fig, "ego_frames", paper="Fig. 4 (ego view)")
fig, ax = plt.subplots(1, 3, figsize=(14, 4))
ax[0].imshow(frames[pick[3]])
ax[1].imshow(depth[pick[3]], cmap="magma")
ax[1].set_title("depth (m)")
flow = flow_from_depth(depth[pick[3]], seq.T_world_cam[pick[3]], seq.T_world_cam[pick[3] + 1], seq.camera.K)
ax[2].imshow(np.linalg.norm(flow, axis=-1), cmap="viridis")
ax[2].set_title("ground-truth flow to the next frame (px)" + ("" if seq.lens is None else ", pinhole model"))
for a in ax:
    a.axis("off")
figs.show(fig, "ego_depth_flow")

# %% [markdown]
# ### What a head-mounted camera adds
#
# A render is a photograph taken in no time by a perfect sensor; a head-mounted camera at 30 fps is not
# (`egoego_lib.render.effects`). Its shutter stays open while the head turns, so each frame of `video.mp4`
# is the mean of renders over the exposure (motion blur); its auto-exposure follows the brightness with a
# lag, so a turn towards a brighter or darker wall over- or under-exposes a few frames; its small sensor
# adds photon and read noise that the gain amplifies; and the recording is compressed (x264, crf 23).
# These are what make monocular SLAM lose track on real egocentric video, the premise of the paper's
# stage 1 (notebook 20 measures it). Below, the same frames rendered clean (left) and as the dataset
# has them (right), with a magnified corner, and the exposure gain and blur over the sequence.
# `egoego synth --camera clean` (or this notebook's `camera` parameter) makes the clean dataset instead.

# %%
clean_frames, _ = rerender(seq, plan.scenes, config, CameraEffects.clean())
_, effects_record = rerender(seq, plan.scenes, config, config.effects)  # what the effects did, frame by frame
blur_px = np.asarray(effects_record.blur_px or np.zeros(len(frames)))
gains = np.asarray(effects_record.gains or np.ones(len(frames)))
shown = {
    "largest blur": int(np.argmax(blur_px)),
    "largest exposure change": int(np.argmax(np.abs(np.diff(gains, prepend=gains[0])))),
    "a frame in the middle": len(frames) // 2,
}
crop = slice(size // 2 - size // 8, size // 2 + size // 8)
fig, ax = plt.subplots(len(shown), 4, figsize=(13, 3.3 * len(shown)), squeeze=False)
for row, (why, k) in enumerate(shown.items()):
    for col, (name, img) in enumerate((("clean render", clean_frames[k]), ("video.mp4", frames[k]))):
        ax[row, col].imshow(img)
        ax[row, col].set_title(f"{name}, frame {k}", fontsize=9)
        ax[row, 2 + col].imshow(img[crop, crop], interpolation="nearest")
        ax[row, 2 + col].set_title(f"{name}, centre x4", fontsize=9)
    ax[row, 0].text(-0.04, 0.5, why, transform=ax[row, 0].transAxes, rotation=90, ha="right", va="center")
for a in ax.ravel():
    a.set_xticks([])
    a.set_yticks([])
fig.suptitle(
    f"{seq.motion.name}: camera effects {', '.join(config.effects.names()) or 'off'}, crf {config.crf}"
)
figs.show(fig, "camera_effects")
fig, ax = plt.subplots(1, 2, figsize=(12, 3.2), layout="constrained")
ax[0].plot(gains)
ax[0].set_xlabel("frame")
ax[0].set_ylabel("auto-exposure gain")
ax[1].plot(blur_px)
ax[1].set_xlabel("frame")
ax[1].set_ylabel("image motion over the exposure (px)")
figs.show(fig, "camera_effects_trace")
effects_diff = float(np.abs(clean_frames.astype(np.float64) - frames).mean())
print(
    f"mean |clean - video| {effects_diff:.1f} grey levels; gain {gains.min():.2f}-{gains.max():.2f}; "
    f"blur up to {blur_px.max():.1f} px (mean {blur_px.mean():.1f})"
)

# %% [markdown]
# ### A wide lens, and photographs on the walls
#
# Head-mounted cameras are wide and distorted (GoPro, Aria), not pinholes. With `lens` (`egoego synth
# --lens opencv:k1,k2,p1,p2` or `fisheye:k1,k2,k3,k4`) the generator renders a wider pinhole image at the
# same focal length and remaps it through the lens, frames and depth alike, and camera.json records the
# lens; SLAM (`load_input`) and HeadNet's flow features then undistort the video with it, as they do for a
# user's video given `--lens`. Below: the same frame clean through a pinhole, through a barrel lens (straight
# lines bend, the corners see more), and undistorted again (what SLAM is given: straight lines, a narrower
# view without black borders). ARES-tiny stays pinhole so that the trained stage-1 models and the measured
# tables stay comparable; undistortion with the true coefficients leaves only the remap's resampling.
#
# Last panel: the same room with `textures = "photos"` (`egoego synth --textures photos`): walls, floors and
# fabric from the CC0 and public-domain photographs inside the scikit-image wheel (brick, gravel, grass),
# mosaics of randomly cropped and flipped tiles in the surface's colours, with framed photographs on the
# walls; dataset.json lists each photograph's source and licence. The geometry is the same room.

# %%
barrel = config.variant(lens=lens if lens != "pinhole" else "opencv:-0.3,0.08,0.0,0.0")
k = len(frames) // 2
one = slice(k, k + 1)  # render that frame only
pin_frame = rerender(seq, plan.scenes, barrel.variant(lens="pinhole"), CameraEffects.clean(), frames=one)[0][
    0
]
lens_frame = rerender(seq, plan.scenes, barrel, CameraEffects.clean(), frames=one)[0]
undistorted, K_und = undistort_frames(lens_frame, barrel.intrinsics, barrel.lens_model)
other = "noise" if textures == "photos" else "photos"
photo_cfg = config.variant(textures=other)
photo_frame = rerender(seq, plan.scenes, photo_cfg, CameraEffects.clean(), frames=one)[0][0]
fig, ax = plt.subplots(1, 4, figsize=(16, 4.3), layout="constrained")
for a, (name, img) in zip(
    ax,
    (
        (f"pinhole, {config.fov_deg:g} deg", pin_frame),
        (f"{barrel.lens_model.spec()} lens", lens_frame[0]),
        (f"undistorted for SLAM ({K_und.fov_y_deg:.0f} deg)", undistorted[0]),
        (f"pinhole, textures={other!r}", photo_frame),
    ),
    strict=True,
):
    a.imshow(img)
    a.set_title(name, fontsize=9)
    a.set_xticks([])
    a.set_yticks([])
fig.suptitle(
    f"{seq.motion.name}, frame {k}: the render is {barrel.render_camera.width} px wide before the lens"
)
figs.show(fig, "lens")

# %% [markdown]
# ## 5. The third-person view (as the paper's Fig. 4)
#
# The body as its capsules at the first, middle and last frame, the head camera's frustums (black
# edge = top of the image) and its path (green start, red end), for two sequences in different scenes.

# %%
by_scene = {}
for m in manifest:
    by_scene.setdefault(m["scene"], m)
shown = list(by_scene.values())[:2]
fig, ax = plt.subplots(1, len(shown), figsize=(8 * len(shown), 6), squeeze=False)
for a, m in zip(ax[0], shown, strict=True):
    s = load_sequence(dataset_dir / m["path"])
    room = build_scene(next(p for p in plan.scenes if p.scene_id == m["scene"]), config)
    a.imshow(render_preview(room, s.motion, ego_camera=s.camera))
    a.set_title(f"{m['id']} ({m['split']})")
    a.axis("off")
figs.show(fig, "third_person", paper="Fig. 4 (third-person view)")

# %% [markdown]
# ## 6. Dataset statistics

# %%
stats = json.loads((dataset_dir / "stats.json").read_text())
print(
    markdown_table(
        ("split", "sequences", "frames", "scenes"),
        [
            (k, stats[k]["sequences"], stats[k]["frames"], ", ".join(stats[k]["scenes"]))
            for k in ("train", "test")
        ]
        + [("all", stats["sequences"], stats["frames"], len(plan.scenes))],
    )
)
print(markdown_table(("reject reason", "windows"), list(stats["rejects_by_reason"].items())))
print(markdown_table(("cut reason of kept sequences", "sequences"), list(stats["cut_reasons"].items())))
lengths = np.array([m["frames"] for m in manifest])
print(f"kept sequences: {lengths.min()}-{lengths.max()} frames")

# %% [markdown]
# ## 7. Reproduced vs paper
#
# The paper's numbers describe its full ARES; ours are this run's (tiny: a few real clips, a few
# rooms). The recipe is the same; the scenes, the renderer and the body surface differ (deviations below).

# %%
paper = {
    "scenes": 18,
    "test scenes (unseen)": 5,
    "frames": 1_664_616,
    "hours": 15.4,
    "fps": 30,
    "image": "224x224",
}
ours = {
    "scenes": len(plan.scenes),
    "test scenes (unseen)": sum(s.split == "test" for s in plan.scenes),
    "frames": stats["frames"],
    "hours": round(stats["hours"], 4),
    "fps": int(seq.camera.fps),
    "image": f"{size}x{size}",
}
print(markdown_table(("", "paper (ARES)", f"ours ({profile})"), [(k, paper[k], ours[k]) for k in paper]))
print(
    "Deviations: procedural rooms (or your meshes) instead of Replica; moderngl/llvmpipe instead of Habitat; "
    f"capsule body ({body.num_points} points) with a density-rescaled threshold instead of SMPL-H vertices; feet put on the "
    "floor from the window's lowest fifth of frames; kept sequences 70-140 frames (the code: 60-140)."
)

# %% [markdown]
# ## 8. The full profile: many scenes, many machines
#
# The same command scales by sharding; shards share nothing but the output folder, so a Slurm array
# (or a loop) runs them, in any order, and an interrupted shard resumes where it stopped:
#
# ```bash
# egoego import /data/AMASS --out data/amass_native --split egoego  # once: AMASS -> native clips + split.json
# for i in $(seq 0 31); do                                      # or: sbatch --array=0-31 ...
#   egoego synth --motions data/amass_native --out DATASET_DIR \
#       --scenes 200 --seed 0 --size 224 --skip-short --shard $i/32 &
# done; wait
# egoego synth ... --shard 0/1                                  # re-run: skips everything, rebuilds the index
# ```
#
# (`DATASET_DIR`: the notebook's `dataset_dir`, e.g. `outputs/full/10_ares_synthesis/dataset` in the full
# profile, where notebooks 20-55 look for it; left empty, the shared cache folder printed in section 2.) Bring real scenes with `--scene-files scene1.ply scene2.glb` (`--floor-label floor` for Replica's
# `habitat/mesh_semantic.ply` with its `info_semantic.json`, `--up-axis y` for y-up glTF). Then run this
# notebook with `configs/full/10_ares_synthesis.yaml`: with the same parameters it finds every
# sequence done and only draws the figures. At about 0.7 s per sequence on 2 cores (bench/bench_synth.py),
# the full dataset's cost follows from this build's (next cell).

# %%
build_s, built = report.get("seconds"), report.get("written")
paper_sequences = paper["frames"] / lengths.mean()  # the paper's frames at our mean sequence length
if build_s and built:
    display(
        Markdown(
            f"This build wrote {built} sequences in {build_s:.0f} s, {build_s / built:.2f} s each on this "
            f"machine. The paper's {paper['frames']:,} frames are about {paper_sequences:,.0f} sequences of "
            f"our mean length ({lengths.mean():.0f} frames): about {build_s / built * paper_sequences / 3600:.1f} "
            f"hours at that rate, divided by the number of shards running at once."
        )
    )

# %% [markdown]
# ## Summary
#
# * The generator reproduces the ARES recipe: 150-frame windows, floor placement with the official yaws
#   (multiples of 20°),
#   the penetration cut (threshold rescaled to our body's point density), 10 frames dropped, at least 70
#   kept, several tries per window, split by scene with unseen test scenes.
# * Each sequence folder holds the ego video, depth, camera poses (`T_world_cam`, `T_head_cam`, OpenCV
#   axes), the ground-truth body in the native clip format and the placement record.
# * The same call makes the tiny dataset here in seconds and the full one across many machines.

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/10_ares_synthesis.ipynb outputs/try/10_ares_copies.ipynb -p copies 2 -p out_dir outputs/try/10_copies`:
#   every motion window placed in two rooms instead of one (a new dataset in the cache, a minute or two).
#   Section 6 shows about twice the sequences, each motion now seen in two rooms; the reject table counts
#   the placements no try could fit between the furniture.
# * `papermill notebooks/10_ares_synthesis.ipynb outputs/try/10_ares_seed.ipynb -p seed 1 -p out_dir outputs/try/10_seed`:
#   other rooms, other placements, another split of the rooms into train and test. The counts of
#   section 6 change, the recipe does not; later notebooks would then train and test on that dataset.
# * `papermill notebooks/10_ares_synthesis.ipynb outputs/try/10_ares_small.ipynb -p size 112 -p out_dir outputs/try/10_small`:
#   ego frames at 112 x 112 instead of the paper's 224 x 224. Rendering gets faster (the seconds of
#   section 2), the frames of section 4 blurrier; HeadNet downsamples its flow to 112 px anyway.

# %% [markdown]
# ## Checks
#
# These cells check the run and record its key numbers for the summary; nothing to learn here.

# %%
assert scene.floor.area > 3.0
assert len(manifest) > 0, "no sequence survived: check the motions and the scenes"
if placed_rejects:
    assert max(t.cut.keep for t in tries) == rej["kept_frames"]  # the replay reproduces the generator
assert np.all(trace[: pl["kept_frames"]] <= pl["penetration_threshold"])
assert abs(pl["penetration_threshold"] - body.penetration_threshold()) < 1e-9, "the threshold as printed"
assert frames.shape == (seq.motion.num_frames, size, size, 3)
assert clean_frames.shape == frames.shape
assert lens_frame.shape[1:] == pin_frame.shape and undistorted.shape == lens_frame.shape
assert np.abs(photo_frame / 1.0 - pin_frame).mean() > 5.0, "other textures, same view"
c = slice(size // 2 - 4, size // 2 + 4)  # the lens leaves the centre where it is and bends the rest
assert (
    np.abs(lens_frame[0][c, c] / 1.0 - pin_frame[c, c]).mean()
    < np.abs(lens_frame[0] / 1.0 - pin_frame).mean()
)
# Even the clean camera's frames pass through x264, so they differ a little from the render; the
# head-mounted camera's by far more (noise alone is several grey levels).
assert (effects_diff > 3.0) == config.effects.any, effects_diff
# A pixel that sees no surface (depth 0) is a crack where two faces of a closed room meet (T-junction):
# the rehearsal's dataset has one in 7 million pixels. More than a few in a million would be a hole.
assert (depth <= 0).mean() < 1e-5, f"{int((depth <= 0).sum())} pixels see no surface"
assert lengths.min() >= 70 and lengths.max() <= 140
assert not set(stats["train"]["scenes"]) & set(stats["test"]["scenes"]), "test scenes must be unseen"
assert stats["sequences"] == len(manifest) and stats["frames"] == int(lengths.sum())
record_figures(
    out,
    sequences=stats["sequences"],
    frames=stats["frames"],
    train_sequences=stats["train"]["sequences"],
    test_sequences=stats["test"]["sequences"],
    rejects_by_reason=stats["rejects_by_reason"],
    scenes=len(plan.scenes),
    seconds=report.get("seconds"),
    camera_effects=config.effects.names(),
    blur_px_max=round(float(blur_px.max()), 2),
    gain_range=[round(float(gains.min()), 3), round(float(gains.max()), 3)],
)
