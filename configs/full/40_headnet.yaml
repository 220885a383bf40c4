# notebooks/40_headnet, full profile: HeadNet (paper preset) on the full ARES-style dataset of notebook 10
# (run its full profile first), GravityNet from notebook 30's full run; Tables 2 and 4 on up to 200 test
# sequences (SLAM is cached by notebook 20). Train first, then point run_dir at the run:
#   torchrun --nproc_per_node 8 -m egoego_lib.train headnet --profile full \
#       --data outputs/full/10_ares_synthesis/dataset --out outputs/runs/full_headnet
profile: full
out_dir: outputs/full/40_headnet
train_data: ["outputs/full/10_ares_synthesis/dataset"]
train_steps: null
run_dir: outputs/runs/full_headnet
gravitynet_run: outputs/runs/full_gravitynet
motions_dir: data/amass_native
dataset_dir: outputs/full/10_ares_synthesis/dataset
scenes: 200
seed: 0
split: test
max_sequences: 200
gravity_mode: first
headnet_loss: paper
