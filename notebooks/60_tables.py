# ---
# jupyter:
#   egoego:
#     figures:
#     - relations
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
# # 60 · The paper's five tables, ours beside them
#
# This notebook gathers every number the workbook measures into the paper's five tables (Sec. 4), puts
# each beside the paper's, and checks the paper's claims ("ours is better than the baseline", "+S is
# better than SLAM", ...) one by one on our numbers:
#
# * **Table 1** — full body from egocentric video: EgoEgo vs PoseReg vs Kinpoly-OF (notebook 55, on
#   ARES-tiny's unseen-room test sequences);
# * **Table 2** — head pose, SLAM vs ours, and **Table 4** — the head-pose ablation (notebook 40);
# * **Table 3** — full body from the ground-truth head (notebook 50);
# * **Table 5** — EgoEgo vs EgoEgo from the ground-truth head (notebook 55, with Table 1).
#
# Nothing is trained or evaluated here when those notebooks have run: this notebook reads their metrics
# JSONs (and refuses one that the current code, config or data would not give).
#
# Every table that involves video is given for both protocols: `official` (what the release does at test
# time: the ground-truth first head pose and heading) and `gt_free` (no ground truth at all; what `egoego
# infer` gives a user). The tables are written to `outputs/tables/` as Markdown, CSV and LaTeX (booktabs).

# %%

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from egoego_lib.eval.metrics import orientation_error_angle_deg
from egoego_lib.eval.paper_numbers import PAPER
from egoego_lib.eval.results import pipeline_results, stage1_results, stage2_results
from egoego_lib.eval.tables import (
    TABLES,
    available_protocols,
    check_relations,
    measured,
    protocol_label,
    relation_counts,
    relations_markdown,
    render_table,
    table_notes,
    write_tables,
)
from egoego_lib.paths import resolve
from egoego_lib.workbook import Figures, read_figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/60_tables"
tables_dir = "outputs/tables"  # Markdown, CSV and LaTeX of every table
stage1_json = ""  # "": notebook 40's stage1_metrics.json (computed here if missing)
stage2_json = ""  # "": notebook 50's metrics.json (computed here if missing)
pipeline_json = ""  # "": notebook 55's pipeline_metrics.json (computed here if missing or not what is asked)
dataset_dir = ""  # ARES dataset of the end-to-end evaluation ("": ARES-tiny from the shared cache)
samples = 1  # stage-2 draws per sequence in the end-to-end evaluation (numbers are single-sample means)
stage2_protocol = "workbook"  # Tables 1, 5: "workbook" (DDIM-50) or "release" (DDPM-1000, its stitching)
on_stale = "error"  # a metrics JSON the current code, config or data would not give: "error" or "mark" (shown as STALE)

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
out.mkdir(parents=True, exist_ok=True)
s1 = stage1_results(profile, stage1_json or None, on_stale=on_stale)
s2 = stage2_results(profile, stage2_json or None, on_stale=on_stale)
pipe = pipeline_results(
    profile, pipeline_json or None, dataset_dir or None, samples, on_stale=on_stale, stage2=stage2_protocol
)
sources = {"stage1": s1.metrics, "stage2": s2.metrics, "pipeline": pipe.metrics}
for name, res in (("stage 1 (Tables 2, 4)", s1), ("stage 2 (Table 3)", s2), ("pipeline (Tables 1, 5)", pipe)):
    meta = res.metrics.get("_meta", {})
    print(f"{name}: {res.origin}; data {meta.get('data')}; git {str(meta.get('git'))[:10]}")
print(f"Tables 1, 5: stage 2 = {pipe.metrics['_meta'].get('stage2')}")

# %% [markdown]
# ## 1. The tables
#
# Each table: first the sequences it was computed on (and any dropped for every method, with the reason;
# a **STALE INPUT** line if its metrics JSON no longer matches the code, config or data, which with
# `on_stale="error"` stops the notebook above instead), then our number and the paper's (its ARES column;
# AMASS for Table 3), per metric, and in the last column how many of the paper's claims about that row
# hold on our numbers. Below each table, every claim with both sides' numbers. Lower is better for every
# metric (O_head is unitless, T_head, MPJPE and FS are in mm, Accel in mm/frame²).

# %%
for spec in TABLES.values():
    metrics = sources[spec.source]
    for protocol in available_protocols(spec, metrics):
        display(Markdown(f"### {spec.title} — `{protocol_label(protocol)}`"))
        display(Markdown(table_notes(metrics)))  # STALE warning, the sequence set and what was dropped
        display(Markdown(render_table(spec, metrics, protocol)))
        display(Markdown(relations_markdown(check_relations(spec, metrics, protocol))))

# %% [markdown]
# ## 2. Which of the paper's claims hold
#
# Left: per table and protocol, the share of the paper's claims that hold on our numbers. Right: every
# number we measured against the paper's, on log axes (points above the diagonal: ours is worse).

# %%
summary = write_tables(resolve(tables_dir), sources)
labels = list(summary)
held = [summary[k]["held"] / summary[k]["total"] for k in labels]
pairs = []
for key, spec in TABLES.items():
    metrics = sources[spec.source]
    for protocol in available_protocols(spec, metrics):
        ours = measured(spec, metrics, protocol)
        for row in spec.rows:
            for m in spec.metrics:
                a, b = ours[row.label][m], spec.paper_value(row, m)
                if a is not None and b is not None and a > 0 and b > 0:
                    pairs.append((key, protocol, m, b, a))
fig, ax = plt.subplots(1, 2, figsize=(13, 4.6))
ax[0].barh(range(len(labels)), held, color=["C2" if h == 1 else "C1" if h >= 0.5 else "C3" for h in held])
ax[0].set_yticks(range(len(labels)), [f"{k} ({summary[k]['held']}/{summary[k]['total']})" for k in labels])
ax[0].invert_yaxis()
ax[0].set(xlim=(0, 1), xlabel="share of the paper's claims that hold on our numbers")
markers = {"O_head": "o", "T_head": "s", "MPJPE": "^", "Accel": "v", "FS": "D"}
for m, mk in markers.items():
    pts = np.array([(b, a) for _, _, mm, b, a in pairs if mm == m])
    if len(pts):
        ax[1].scatter(pts[:, 0], pts[:, 1], marker=mk, label=m, alpha=0.7)
lo = min(min(p[3], p[4]) for p in pairs) / 1.5
hi = max(max(p[3], p[4]) for p in pairs) * 1.5
ax[1].plot([lo, hi], [lo, hi], "k--", lw=1)
ax[1].set(
    xscale="log", yscale="log", xlabel="paper", ylabel="ours", title="every number, ours vs the paper's"
)
ax[1].legend(fontsize=8)
fig.tight_layout()
figs.show(fig, "relations")
print(relation_counts(summary))
print(
    f"tables written to {resolve(tables_dir)}: "
    + ", ".join(sorted(p.name for p in resolve(tables_dir).iterdir()))
)

# %% [markdown]
# ## 3. Where and why our numbers differ from the paper's
#
# The gaps are structural, and each has a cause we can name:
#
# * **Data.** The paper trains on AMASS (about 40 hours) and a 9.2k-sequence ARES built from Replica
#   scenes, and tests on hundreds of sequences. The tiny profile has a few real clips (data_tiny) and a
#   handful of ARES test sequences in one procedural room (counted below), acrobatics among them: the means
#   are dominated by single sequences, and rankings between close numbers are noise. Table 3 here is
#   data_tiny's held-out clips; one of them (a run) is faster than any training window. The default
#   head-relative stage 2 reproduces the given head exactly and cannot be clamped; in the release's
#   `official` representation the min-max normalization clamps such a clip (notebook 50, section 4, shows
#   the head error over time of both). The stage-2 model of Tables 1 and 5 never saw a test motion:
#   ARES-tiny's test sequences reuse data_tiny clips in an unseen room, so that model is trained without
#   those clips (`video_stage2_config`; the cell below lists them), as HeadNet, GravityNet and the video
#   baselines are trained without their windows.
# * **Scale.** Tiny models (the `tiny` presets: notebook 50 lists the stage-2 models' sizes, notebook 55
#   the video baselines'; HeadNet and GravityNet are small too) trained for minutes on 2 CPU cores; the
#   paper's models train for days on a GPU. Our stage 2 samples with DDIM-50, the release with DDPM-1000
#   (the facts below say how much faster, as notebook 50 measured it; its sampler comparison shows what
#   else differs).
# * **Body model.** One canonical SMPL-22 body with the public neutral mean shape, onto which CMU BVH and
#   DeepMimic clips are retargeted (foot contacts are imperfect: FS of the ground truth itself is not zero).
# * **SLAM.** pycolmap on our renders (with a head-mounted camera's blur, exposure, noise and compression:
#   notebook 10), not the paper's DROID-SLAM on Replica: how accurate its rotations
#   are here and what that means for Tables 2 and 4 is notebook 20, section 4 (the facts below give both
#   O_heads).
# * **Protocol.** `gt_free` numbers include the unknown initial heading, the same for every method: a
#   constant rotation error of θ gives O_head = 2√2·sin(θ/2) in every frame (2.0 at 90°, 2√2 ≈ 2.83 at a
#   half turn), and the facts below turn the measured O_head back into that angle. The `official` numbers
#   are the ones to compare with the paper's.

# %%
d1 = sources["stage1"]["_diagnostics"]
seq_video, seq_head = (sources[k]["_meta"].get("sequences") for k in ("pipeline", "stage1"))
o_gt_free = sources["pipeline"]["gt_free/EgoEgo"]["O_head"]
theta = orientation_error_angle_deg(o_gt_free)  # O = 2√2·sin(θ/2)
facts = {
    "test sequences (Tables 1, 2, 4, 5)": len(sources["pipeline"]["_per_sequence"]),
    "dropped for every method": sources["pipeline"]["_meta"].get("dropped") or "none",
    "stage-2 (Tables 1, 5) trained on test motions": sources["pipeline"]["_meta"].get(
        "stage2_trained_on_test_motions"
    )
    or "none",
    "clips held out of that stage-2 model": sources["pipeline"]["_meta"]["runs"]["diffusion"].get("held_out"),
    "SLAM ATE, % of the path": round(d1["slam_ate_percent"], 2),
    "Table 3 test clips (data_tiny's test split)": len(sources["stage2"]["_meta"]["clips"]),
    "SLAM O_head (official)": round(sources["stage1"]["official/slam"]["O_head"], 3),
    "the paper's DROID-SLAM O_head (ARES)": PAPER["table2"]["DROID-SLAM"]["ARES/O_head"],
    "EgoEgo O_head, gt_free (Table 1)": f"{o_gt_free:.2f} (as one constant rotation error: {theta:.0f}°)",
    "GravityNet error on real SLAM, deg": round(d1["gravity_err_deg"], 1),
    "HeadNet scale error": round(d1["abs_scale_rel_err"], 3),
    "EE w/ GT head T_head, mm": f"{sources['pipeline']['gt_head/EgoEgo']['T_head']:.1f} "
    f"(paper {PAPER['table5']['EgoEgo w/ GT head']['ARES/T_head']})",
}
# notebook 50's figures lie beside its metrics JSON (the tiny profile's: outputs/tiny/50_diffusion)
sampler = read_figures(
    resolve(stage2_json).parent if stage2_json else resolve(f"outputs/{profile}/50_diffusion")
)
if sampler.get("ddim50_speedup"):
    facts["DDIM-50 vs DDPM-1000, seconds per window (notebook 50)"] = (
        f"{sampler['ddim50_speedup']:.0f}x faster ({sampler['ddpm_seconds_per_window']:.1f} s for DDPM-1000)"
    )
display(Markdown("\n".join(f"* {k}: **{v}**" for k, v in facts.items())))

# %% [markdown]
# ## Summary
#
# * All five tables, for both protocols, are in `outputs/tables/` (`tables.md` has them on one page,
#   `relations.json` every claim with both sides' numbers), ready to paste into a report.
# * The three metrics JSONs come from notebooks 40, 50 and 55 (or from `egoego evaluate stage1`, `egoego
#   evaluate stage2` and `egoego evaluate pipeline` on the command line), each checked against the code,
#   config and data that would make it now; `egoego_lib.eval.tables.write_tables` renders them.
# * The full profile (`PROFILE=full make reproduce`) fills the same tables from your runs and datasets;
#   give it the three JSON files (configs/full/60_tables.yaml).

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/60_tables.ipynb outputs/try/60_tables_mark.ipynb -p on_stale mark -p out_dir outputs/try/60_mark -p tables_dir outputs/try/60_mark/tables`:
#   after an edit to code that computes a metric (say `egoego_lib/eval/metrics.py`), the default run stops
#   in its first cell, naming the JSON, what changed and the command that rebuilds it; with `mark` the
#   tables are drawn anyway, each under a **STALE INPUT** line, and `relations.json` records it.
# * `papermill notebooks/60_tables.ipynb outputs/try/60_tables_release.ipynb -p stage2_protocol release -p out_dir outputs/try/60_release -p tables_dir outputs/try/60_release/tables`:
#   Tables 1 and 5 with the release's stage 2 end to end (DDPM-1000, its window stitching, its
#   representation). Notebook 55's JSON holds the workbook's stage 2, so it is not read: the evaluation runs
#   here (slow on a CPU; the release-representation model is trained on first use). The first cell's
#   `stage 2 =` line says which stage 2 the tables show.
# * `papermill notebooks/60_tables.ipynb outputs/try/60_tables_samples.ipynb -p samples 4 -p out_dir outputs/try/60_samples -p tables_dir outputs/try/60_samples/tables`:
#   four stage-2 draws per sequence where notebook 55 made one, so the evaluation runs here. The tables
#   report the mean over draws: EgoEgo's rows move a little; the baselines are deterministic and stay put.

# %% [markdown]
# ## Checks
#
# These cells check the run and record its key numbers for the summary; nothing to learn here.

# %%
record_figures(
    out,
    tables_dir=str(resolve(tables_dir)),
    relations={k: f"{v['held']}/{v['total']}" for k, v in summary.items()},
    table1_official={
        k: sources["pipeline"][f"official/{k}"]["MPJPE"] for k in ("EgoEgo", "PoseReg", "Kinpoly-OF")
    },
    table5_mpjpe={
        "EE (official)": sources["pipeline"]["official/EgoEgo"]["MPJPE"],
        "EE w/ GT": sources["pipeline"]["gt_head/EgoEgo"]["MPJPE"],
    },
    origins={"stage1": s1.origin, "stage2": s2.origin, "pipeline": pipe.origin},
)
assert seq_video == seq_head, f"Tables 1, 5 use sequences {seq_video}, Tables 2, 4 use {seq_head}: rerun both"
# every table is there, for every protocol its sources have, in all three formats
assert {k.split("/")[0] for k in summary} == set(TABLES), sorted(summary)
assert all(
    (resolve(tables_dir) / f"{k.split('/')[0]}_official.tex").is_file() for k in summary if "official" in k
)
assert all(np.isfinite([p[4] for p in pairs]))
# the verdicts of Tables 1 and 5 rest on a stage-2 model that never saw a test motion
assert profile != "tiny" or not sources["pipeline"]["_meta"].get("stage2_trained_on_test_motions")
