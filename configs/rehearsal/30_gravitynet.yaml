# notebooks/30_gravitynet, rehearsal: the paper-size GravityNet run that egoego rehearse trained under torchrun.
profile: full
out_dir: outputs/rehearsal/30_gravitynet
train_data: ["outputs/rehearsal/amass_native:train"]
train_steps: null
run_dir: outputs/rehearsal/runs/gravitynet
heldout_data: outputs/rehearsal/amass_native
heldout_split: test
heldout_seeds: 2
motions_dir: outputs/rehearsal/amass_native
dataset_dir: outputs/rehearsal/10_ares_synthesis/dataset
scenes: 4
seed: 0
split: test
max_sequences: 3
side_view_sequence: ""
quality_checks: false  # runs of 4 steps learn nothing: the checks of what training achieved are off
