# notebooks/20_slam, tiny profile (the notebook's defaults): the shared tiny ARES dataset (made from
# data_tiny if absent), pycolmap SLAM on the 4 longest test sequences (notebook 40's set for Tables 2
# and 4); about 1 minute on 2 CPU cores (SLAM results are cached under outputs/cache/slam and reused).
profile: tiny
out_dir: outputs/tiny/20_slam
dataset_dir: ""
motions_dir: data_tiny/clips
scenes: 4
seed: 0
split: test
max_sequences: 4
mapper: global
max_features: 2048
overlap: 10
threads: 2
reuse_slam: true
sim_drifts: [0.0, 0.0005, 0.002, 0.005]
sim_runs: 200
flow_pairs: 30
