# notebooks/40_headnet, rehearsal: the paper-size HeadNet and GravityNet runs of egoego rehearse; Tables 2
# and 4 on the 3 test sequences (SLAM cached by notebook 20), the set notebook 55 evaluates end to end.
profile: full
out_dir: outputs/rehearsal/40_headnet
train_data: ["outputs/rehearsal/10_ares_synthesis/dataset"]
train_steps: null
run_dir: outputs/rehearsal/runs/headnet
gravitynet_run: outputs/rehearsal/runs/gravitynet
motions_dir: outputs/rehearsal/amass_native
dataset_dir: outputs/rehearsal/10_ares_synthesis/dataset
scenes: 4
seed: 0
split: test
max_sequences: 3
gravity_mode: first
headnet_loss: paper
quality_checks: false  # runs of 4 steps learn nothing: the checks of what training achieved are off
