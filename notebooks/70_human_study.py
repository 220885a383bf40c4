# ---
# jupyter:
#   egoego:
#     figures:
#     - stills_study2
#     - stills_study1
#     - paper_chart
#     - human_study_simulated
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
# # 70 · Human perceptual study: build it, run it in a browser, analyze it (Sec. 4.6 and its figure)
#
# This notebook rebuilds the paper's **two human perceptual studies** (Sec. 4.6, figure "Results of human
# perceptual studies") as a tool: 10 examples x 4 sources (EgoEgo, two baselines, ground truth), every
# pair of sources once per example, 60 two-alternative questions per study, each answered by 20 raters.
# It builds study 2 (full body *from head pose*: EgoEgo's diffusion model, AvatarPoser and Kinpoly-Head
# given the ground-truth head, against the ground truth) from this library's models: clips in one style
# and camera, an offline questionnaire page, a question key with attention checks. It then runs a
# **SIMULATED** rater panel, clearly labelled as such, only to exercise the analysis (pairwise preferences
# with exact tests, Bradley-Terry strengths, Fleiss' kappa, attention screening) and redraws the paper's
# chart beside ours. No human judgments are collected here: the last section says how to run the study
# with real raters. Study 1 (from ego video: EgoEgo's whole pipeline against the video baselines PoseReg and
# Kinpoly-OF) is built the same way from ARES-tiny's unseen-room sequences (section 2b).

# %%
# %matplotlib inline
import json

from IPython.display import Markdown, display

from egoego_lib.eval.report import markdown_table
from egoego_lib.paths import resolve
from egoego_lib.study import (
    PAPER_DESIGN,
    PAPER_HUMAN_STUDY,
    PAPER_NOTE,
    SOURCE_LABELS,
    AnalysisOptions,
    RaterModel,
    analyze,
    build_default_study,
    panel_recovery,
    paper_figure,
    paper_qualities,
    results_figure,
    simulate_panel,
    source_stills,
    summary_markdown,
    write_responses_csv,
)
from egoego_lib.workbook import Figures, record_figures

# %% tags=["parameters"]
profile = "tiny"
out_dir = "outputs/tiny/70_human_study"
data = None  # None: the profile's held-out clips (tiny: data_tiny, test split); full: native clips with split.json
split = "test"
examples = 10  # the paper's 10; the tiny data has 6 two-second windows, so 6
seconds = None  # example length (None: the profile's, tiny 2 s, full 4 s)
attention_checks = None  # None: the profile's (tiny 2, full 4)
run_root = "outputs/runs"  # cache of the tiny stage-2 runs (notebooks/50_diffusion trains the same ones)
run_dirs = {}  # e.g. {"diffusion": "outputs/runs/full_diffusion", ...}: trained runs (needed for full)
simulated_raters = 20  # the paper: 20 workers per question
sim_lapse = 0.04  # chance an attentive simulated rater answers at random
sim_inattentive = 0.1  # share of simulated raters who click at random
bootstrap = 1000
seed = 0
study1_data = None  # None: ARES-tiny (the shared cache of notebooks 10-60); full: your ARES-style dataset
study1_examples = 4  # study 1 examples (the paper: 10; each shows 4 sources and the ego video)

# %%
out = resolve(out_dir)
figs = Figures(out)  # shows each figure and saves it in out_dir/figures/ (PNG, + PDF for the paper's)
study_dir = out / "study2"
labels = dict(SOURCE_LABELS)

# %% [markdown]
# ## 1. The design
#
# Every unordered pair of sources is asked once per example (C(4, 2) = 6 pairs), with left and right balanced
# over examples and randomized (recorded in the key); attention checks put the ground truth against a
# visibly corrupted copy (strong jitter, limbs swapped, knees bent backwards) and have a known answer.

# %% [markdown]
# ## 2. Building study 2 from our models
#
# Examples are held-out windows (the models never trained on them). EgoEgo shows one diffusion sample per
# example (DDIM-50, seeded), not the best of several: choosing by the ground truth would flatter it. Each
# example has one camera for all its sources (fitted to all of them, following the motion), one colour
# scheme, no text: the rater can tell the clips apart only by the motion.

# %%
built = build_default_study(
    study_dir,
    study=2,
    profile=profile,
    data=data,
    split=split,
    examples=examples,
    seconds=seconds,
    attention_checks=attention_checks,
    seed=seed,
    run_dirs=run_dirs,
    run_root=run_root,
)
key = built.key
n_comparisons = sum(not q.attention for q in key.questions)
n_attention = len(key.questions) - n_comparisons
rows = [
    ["examples", PAPER_DESIGN["examples"], len(key.examples)],
    ["sources", PAPER_DESIGN["sources"], len(key.sources)],
    ["pairwise questions", PAPER_DESIGN["questions"], n_comparisons],
    ["attention checks", "not reported", n_attention],
    ["raters per question", PAPER_DESIGN["raters_per_question"], f"{simulated_raters} (SIMULATED)"],
]
display(Markdown(markdown_table(["", "paper", "here"], rows)))
print(f"built {key.study_id} in {built.seconds:.1f} s: {built.page}")

# %% [markdown]
# What the raters see, per source, for one example (the labels are for us; the page shows only "left" and
# "right", with opaque clip names). The metrics are the key's record of each clip (MPJPE against the
# ground truth, Accel, foot skating), for relating preferences to metrics later.

# %%
example = key.examples[0]
figs.show(source_stills(study_dir, key, example["example_id"]), "stills_study2")
metric_rows = [
    [labels[s], *(v if v is not None else float("nan") for v in m.values())]
    for s, m in example["metrics"].items()
]
display(
    Markdown(
        f"{example['origin']}\n\n"
        + markdown_table(["source", "MPJPE mm", "Accel", "FS mm"], metric_rows, ".1f")
    )
)

# %% [markdown]
# ## 2b. Building study 1 from the ego video
#
# Examples are 2-second windows of ARES-tiny's test sequences (an unseen room). The sources are the video
# methods of the end-to-end pipeline (`egoego_lib.study.sources.study1_video_methods`): EgoEgo (SLAM +
# GravityNet + HeadNet, then one diffusion sample), PoseReg and Kinpoly-OF (introduced and trained in notebook 55), with
# the ground truth; the page shows the ego video above the two motions. SLAM and flow come from the shared
# cache, the runs from the run cache (trained if missing).

# %%
built1 = build_default_study(
    out / "study1",
    study=1,
    profile=profile,
    data=study1_data,
    split=split,
    examples=study1_examples,
    seconds=seconds,
    attention_checks=attention_checks,
    seed=seed,
    run_dirs=run_dirs,
    run_root=run_root,
)
key1 = built1.key
print(f"built {key1.study_id} in {built1.seconds:.1f} s: {len(key1.questions)} questions, {built1.page}")
figs.show(
    source_stills(out / "study1", key1, key1.examples[0]["example_id"]),
    "stills_study1",
    paper="Fig. 5 (qualitative comparison on an ego video)",
)

# %% [markdown]
# ## 3. The questionnaire
#
# `study2/rater/index.html` is one self-contained page (inline script and style, nothing from the
# network) with the clips beside it. It asks for a rater id, shows one question at a time with a progress
# bar, enables the answer buttons after a few seconds of watching, keeps the answers in the browser's
# local storage (a reload resumes), presents the questions in an order shuffled per rater, and exports the
# answers as CSV (`rater_id,study,question_id,example_id,source_left,source_right,choice`). Served by
# `egoego study serve` (127.0.0.1 only) it also saves them in `study2/responses/`. The browser test
# (`tests/integration/test_study_browser.py`) answers it in headless Chromium from disk and from the server.

# %% [markdown]
# ## 4. A SIMULATED rater panel
#
# Only to exercise the analysis: a Bradley-Terry rater model (`egoego_lib.study.simulate`) with latent
# source qualities set so that an ideal rater reproduces the paper's percentages, per-example deviations
# shared by raters, rater discrimination and side bias, lapses, and a share of raters clicking at random.
# Rater ids are `sim-..`, and every result below says it is simulated.

# %%
model = RaterModel(paper_qualities(2), lapse=sim_lapse, inattentive=sim_inattentive)
panel = simulate_panel(key, model, raters=simulated_raters, seed=seed)
responses = write_responses_csv(panel.rows, study_dir / "simulated" / "responses_SIMULATED.csv")
print(panel.label)
print(f"{len(panel.rows)} simulated answers -> {responses}")
model1 = RaterModel(paper_qualities(1), lapse=sim_lapse, inattentive=sim_inattentive)
panel1 = simulate_panel(key1, model1, raters=simulated_raters, seed=seed + 1)
responses1 = write_responses_csv(panel1.rows, out / "study1" / "simulated" / "responses_SIMULATED.csv")
print(f"study 1: {len(panel1.rows)} simulated answers -> {responses1}")

# %% [markdown]
# ## 5. Analysis
#
# The same analysis `egoego study analyze` runs on real answers: rows checked against the key (any bad row
# is reported by file and line and not counted), raters failing an attention check dropped, then per pair
# the preference rate with a Wilson 95 % interval, a rater-bootstrap interval and the exact binomial
# p-value, Bradley-Terry strengths with bootstrap intervals, and Fleiss' kappa.

# %%
result = analyze([responses], key, AnalysisOptions(bootstrap=bootstrap, seed=seed))
(out / "analysis_SIMULATED.json").write_text(json.dumps(result, indent=1))
display(Markdown(summary_markdown(result)))
result1 = analyze([responses1], key1, AnalysisOptions(bootstrap=bootstrap, seed=seed))
(out / "analysis_study1_SIMULATED.json").write_text(json.dumps(result1, indent=1))
display(Markdown("**Study 1 (SIMULATED)**\n\n" + summary_markdown(result1)))

# %% [markdown]
# The simulation knows the truth, so we can check the analysis against it: the population's expected share
# for each pair, against what was recovered, and which raters the attention checks caught.

# %%
recovery = panel_recovery(result, panel)
rec_rows = [
    [
        f"{labels[r['first']]} vs {labels[r['second']]}",
        100 * r["truth"],
        100 * r["observed"],
        f"[{100 * r['bootstrap_ci'][0]:.0f}, {100 * r['bootstrap_ci'][1]:.0f}]",
        "yes" if r["in_bootstrap"] else "no",
    ]
    for r in recovery["pairs"]
]
display(
    Markdown(
        markdown_table(
            ["pair", "true % (model)", "recovered %", "rater bootstrap 95 %", "covers"], rec_rows, ".0f"
        )
    )
)
print(
    f"attention checks dropped {recovery['inattentive_dropped']} of {recovery['inattentive']} random clickers "
    f"and {recovery['attentive_dropped']} attentive raters (lapses)"
)

# %% [markdown]
# ## 6. The paper's chart, and ours in the same layout
#
# The paper's figure is not in its source, only the percentages its text gives; the chart below is redrawn
# from them (which baseline got which number is assumed, see the note). Ours comes from the (simulated)
# answers, with Wilson 95 % intervals.

# %%
figs.show(paper_figure(), "paper_chart", paper="Fig. 6 (the paper's percentages)")
figs.show(results_figure({1: result1, 2: result}), "human_study_simulated", paper="Fig. 6 (SIMULATED raters)")
print(PAPER_NOTE)

# %% [markdown]
# ## Reproduced vs paper
#
# Study 2 (from head pose). "Ours" are SIMULATED raters whose model was *set* to the paper's numbers, so
# agreement here checks the analysis, not EgoEgo: the paper's claim can only be tested by running the study
# with people (next section).

# %%
paper_rows = [
    [
        f"{labels[r['first']]} vs {labels[r['second']]}",
        100 * r["paper"],
        100 * r["ours"],
        f"[{100 * r['wilson_ci'][0]:.0f}, {100 * r['wilson_ci'][1]:.0f}]",
        r["n"],
    ]
    for r in result["paper"]["rows"]
]
display(
    Markdown(markdown_table(["pair", "paper %", "ours % (SIMULATED)", "Wilson 95 %", "n"], paper_rows, ".0f"))
)

# %% [markdown]
# ## Summary: running the study with real raters
#
# * `egoego study build --out outputs/study2 --study 2` (tiny profile: these models; `--profile full --data
#   DIR --runs diffusion=RUN avatarposer=RUN kinpoly_head=RUN` for yours) writes `rater/` (the page and
#   clips), `key.json` (keep it from the raters) and `README.md`. `--study 1` builds study 1 from the ego
#   videos of an ARES dataset with the video methods (full profile: `--runs gravitynet=RUN headnet=RUN
#   diffusion=RUN posereg=RUN kinpoly_of=RUN`).
# * Give each rater the `rater/` folder (they open `rater/index.html`, works offline) and collect the
#   downloaded CSVs, or run `egoego study serve outputs/study2` and open the printed 127.0.0.1 address on
#   this machine; answers are saved in `outputs/study2/responses/`.
# * `egoego study analyze outputs/study2/responses/*.csv --json analysis.json --chart chart.png` prints the
#   table above for the real answers, lists any bad row by file and line, and draws the chart.
# * Limits: the tiny profile has 6 held-out examples of 2 s, not the paper's 10 (and its models are
#   small); the per-pair tests treat judgments as independent (the rater bootstrap does not), and no
#   human answered anything in this notebook.

# %% [markdown]
# ## Try this
#
# * `papermill notebooks/70_human_study.ipynb outputs/try/70_raters.ipynb -p out_dir outputs/try/70_raters -p simulated_raters 5`:
#   a quarter of the paper's 20 raters per question. The recovered percentages wander further from the
#   model's truth and every interval (Wilson, rater bootstrap) widens: how many raters a study needs.
# * `papermill notebooks/70_human_study.ipynb outputs/try/70_inattentive.ipynb -p out_dir outputs/try/70_inattentive -p sim_inattentive 0.4`:
#   four in ten simulated raters click at random. The attention checks catch most of them (see the
#   "dropped" line of section 5) and Fleiss' kappa falls; without the checks their answers would pull every
#   preference towards 50 %.
# * `papermill notebooks/70_human_study.ipynb outputs/try/70_examples.ipynb -p out_dir outputs/try/70_examples -p examples 3`:
#   three examples instead of six: 3 x 6 = 18 pairwise questions, and the per-example spread weighs more.

# %% [markdown]
# ## Checks
#
# What this run must satisfy, and its key numbers for the reproduction summary; nothing to learn here.

# %%
assert not key1.stand_ins, "study 1 is built from the real video methods"
assert result["_meta"]["simulated"] and result["issues"] == []
assert result1["_meta"]["simulated"] and result1["issues"] == []
assert n_comparisons == len(key.examples) * 6, "every pair of the 4 sources once per example"
assert sum(bool(r["in_bootstrap"]) for r in recovery["pairs"]) >= len(recovery["pairs"]) - 2
assert all(abs(r["observed"] - r["truth"]) < 0.2 for r in recovery["pairs"])
rates = {f"{r['first']}_vs_{r['second']}": r["rate_first"] for r in result["pairs"]}
record_figures(
    out,
    simulated=True,
    study_id=key.study_id,
    examples=len(key.examples),
    questions=n_comparisons,
    attention_checks=n_attention,
    build_seconds=built.seconds,
    study1_examples=len(key1.examples),
    study1_build_seconds=built1.seconds,
    study1_stand_ins=bool(key1.stand_ins),
    **{f"study1_sim_rate_{r['first']}_vs_{r['second']}": r["rate_first"] for r in result1["pairs"]},
    raters=result["counts"]["raters"],
    raters_kept=result["counts"]["raters_kept"],
    fleiss_kappa=result["agreement"]["fleiss_kappa"],
    bootstrap_coverage=sum(bool(r["in_bootstrap"]) for r in recovery["pairs"]) / len(recovery["pairs"]),
    **{f"sim_rate_{k}": v for k, v in rates.items()},
    **{f"paper_{a}_vs_{b}": v for a, b, v in PAPER_HUMAN_STUDY[2]["rows"]},
)
