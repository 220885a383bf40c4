# notebooks/30_gravitynet, tiny profile (the notebook's defaults): GravityNet (tiny preset) trained on
# data_tiny's train clips through simulated SLAM (800 steps, about 2-3 minutes on 2 CPU cores, cached under
# outputs/runs/), evaluated on held-out clips and on real SLAM of the ARES-tiny test sequences.
profile: tiny
out_dir: outputs/tiny/30_gravitynet
train_data: []
train_steps: null
run_dir: ""
heldout_data: data_tiny
heldout_split: test
heldout_seeds: 10
motions_dir: data_tiny/clips
scenes: 4
seed: 0
split: test
max_sequences: 4
side_view_sequence: ""
