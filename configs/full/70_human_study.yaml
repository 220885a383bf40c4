# notebooks/70_human_study, full profile: the paper's design (10 examples of 4 s from your held-out AMASS
# clips, 4 sources, 60 questions + 4 attention checks) with the paper-size stage-2 runs of
# notebooks/50_diffusion (configs/full/50_diffusion.yaml). The notebook still only SIMULATES raters; to run
# the study with people, build it with `egoego study build --profile full --data ... --runs ...`, give the
# rater/ folder to 20 raters (or `egoego study serve`), then `egoego study analyze`.
profile: full
out_dir: outputs/full/70_human_study
data: data/amass_native
split: test
examples: 10
seconds: 4.0
attention_checks: 4
run_root: outputs/runs
run_dirs:
  diffusion: outputs/runs/full_diffusion
  avatarposer: outputs/runs/full_avatarposer
  kinpoly_head: outputs/runs/full_kinpoly_head
  gravitynet: outputs/runs/full_gravitynet
  headnet: outputs/runs/full_headnet
  posereg: outputs/runs/full_posereg
  kinpoly_of: outputs/runs/full_kinpoly_of
simulated_raters: 20
sim_lapse: 0.04
sim_inattentive: 0.1
bootstrap: 2000
seed: 0
study1_data: outputs/full/10_ares_synthesis/dataset
study1_examples: 10
