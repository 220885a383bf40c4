# notebooks/70_human_study, tiny profile (the notebook's defaults): study 2 (full body from the ground-truth
# head) built from the tiny stage-2 runs (cached under outputs/runs/ by notebooks/50_diffusion; trained here
# in about 2 minutes if missing) on data_tiny's 4 held-out clips (6 examples of 2 s), then a SIMULATED
# panel of 20 raters exercises the analysis. About 20 s on 2 CPU cores once the runs are cached.
profile: tiny
out_dir: outputs/tiny/70_human_study
data: null
split: test
examples: 10
seconds: null
attention_checks: null
run_root: outputs/runs
run_dirs: {}
simulated_raters: 20
sim_lapse: 0.04
sim_inattentive: 0.1
bootstrap: 1000
seed: 0
study1_data: null
study1_examples: 4
