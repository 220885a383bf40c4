# notebooks/10_ares_synthesis, tiny profile (the notebook's defaults): real data_tiny clips,
# 4 procedural rooms, 224x224; about 30 s on 2 CPU cores.
profile: tiny
out_dir: outputs/tiny/10_ares_synthesis
motions_dir: data_tiny/clips
scenes: 4
scene_files: []
floor_label: null
seed: 0
size: 224
copies: 1
shard: "0/1"
skip_short: true
grid_frames: 12
