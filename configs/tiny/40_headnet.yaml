# notebooks/40_headnet, tiny profile (the notebook's defaults): HeadNet (tiny preset) trained on ARES-tiny's
# training rooms plus 8 more rooms (rendered once and cached; about 2 minutes on 2 CPU cores), then
# Tables 2 and 4 on the 4 unseen-room test sequences, both protocols.
profile: tiny
out_dir: outputs/tiny/40_headnet
train_data: []
train_steps: null
run_dir: ""
gravitynet_run: ""
motions_dir: data_tiny/clips
scenes: 4
seed: 0
split: test
max_sequences: 4
gravity_mode: first
headnet_loss: paper
