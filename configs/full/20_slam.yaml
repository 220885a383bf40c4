# notebooks/20_slam, full profile: the full ARES-style dataset of notebook 10 (run its full profile
# first), pycolmap SLAM on up to 200 test sequences (about 10-20 s each on 2 cores, ~1 hour; cached
# under out_dir/slam, so an interrupted run resumes). More threads help: set threads to the core count.
profile: full
out_dir: outputs/full/20_slam
dataset_dir: outputs/full/10_ares_synthesis/dataset
motions_dir: data/amass_native
scenes: 200
seed: 0
split: test
max_sequences: 200
mapper: global
max_features: 2048
overlap: 10
threads: 2
reuse_slam: true
sim_drifts: [0.0, 0.0005, 0.002, 0.005, 0.01]
sim_runs: 1000
flow_pairs: 60
