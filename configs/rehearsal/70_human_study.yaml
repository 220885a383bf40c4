# notebooks/70_human_study, rehearsal: the paper's study design (4 sources, attention checks) on the rehearsal's
# runs, with 2 examples per study and simulated raters.
profile: full
out_dir: outputs/rehearsal/70_human_study
data: outputs/rehearsal/amass_native
split: test
examples: 2
seconds: 4.0
attention_checks: 4
run_root: outputs/rehearsal/runs
run_dirs:
  diffusion: outputs/rehearsal/runs/diffusion
  avatarposer: outputs/rehearsal/runs/avatarposer
  kinpoly_head: outputs/rehearsal/runs/kinpoly_head
  gravitynet: outputs/rehearsal/runs/gravitynet
  headnet: outputs/rehearsal/runs/headnet
  posereg: outputs/rehearsal/runs/posereg
  kinpoly_of: outputs/rehearsal/runs/kinpoly_of
simulated_raters: 20
sim_lapse: 0.04
sim_inattentive: 0.1
bootstrap: 200
seed: 0
study1_data: outputs/rehearsal/10_ares_synthesis/dataset
study1_examples: 2
