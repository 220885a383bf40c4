# notebooks/20_slam, rehearsal: SLAM on the 3 test sequences of the rehearsal's ARES dataset.
profile: full
out_dir: outputs/rehearsal/20_slam
dataset_dir: outputs/rehearsal/10_ares_synthesis/dataset
motions_dir: outputs/rehearsal/amass_native
scenes: 4
seed: 0
split: test
max_sequences: 3
mapper: global
max_features: 2048
overlap: 10
threads: 2
reuse_slam: true
sim_drifts: [0.0, 0.002]
sim_runs: 20
flow_pairs: 10
