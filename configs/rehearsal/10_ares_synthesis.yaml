# notebooks/10_ares_synthesis, rehearsal: the full profile's path (AMASS converted by egoego import, the
# dataset made first by sharded egoego synth runs, found done here) with 4 rooms instead of 200.
profile: full
out_dir: outputs/rehearsal/10_ares_synthesis
motions_dir: outputs/rehearsal/amass_native
dataset_dir: outputs/rehearsal/10_ares_synthesis/dataset
scenes: 4
scene_files: []
floor_label: null
seed: 0
size: 224
copies: 1
shard: "0/1"
skip_short: true
grid_frames: 12
