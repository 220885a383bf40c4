# notebooks/10_ares_synthesis, full profile: your AMASS converted to native clips
# (egoego import /data/AMASS --out data/amass_native --split egoego), 200 procedural rooms plus any scene meshes you
# own (e.g. Replica: <scene>/habitat/mesh_semantic.ply with floor_label "floor").
# Generate first with sharded `egoego synth` runs using the same values (see the notebook, section 8);
# the notebook then finds every sequence done and draws the figures.
profile: full
out_dir: outputs/full/10_ares_synthesis
motions_dir: data/amass_native
dataset_dir: outputs/full/10_ares_synthesis/dataset
scenes: 200
scene_files: []
floor_label: null
seed: 0
size: 224
copies: 1
shard: "0/1"
skip_short: true
grid_frames: 12
