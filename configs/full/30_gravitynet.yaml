# notebooks/30_gravitynet, full profile: the paper-size GravityNet on your AMASS converted to native clips
# (egoego import /data/AMASS --out data/amass_native --split egoego: split.json by AMASS dataset). Train first, on GPUs if you have
# them, then point run_dir at the run (otherwise the notebook trains it, 200k steps):
#   torchrun --nproc_per_node 8 -m egoego_lib.train gravitynet --profile full \
#       --data data/amass_native:train --out outputs/runs/full_gravitynet
profile: full
out_dir: outputs/full/30_gravitynet
train_data: ["data/amass_native:train"]
train_steps: null
run_dir: outputs/runs/full_gravitynet
heldout_data: data/amass_native
heldout_split: test
heldout_seeds: 10
motions_dir: data/amass_native
dataset_dir: outputs/full/10_ares_synthesis/dataset
scenes: 200
seed: 0
split: test
max_sequences: 200
side_view_sequence: ""
