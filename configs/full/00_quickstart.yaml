# notebooks/00_quickstart, full profile: the same tour of the body model and the metrics on an embedded
# data_tiny clip (it needs no data of yours); outputs go under outputs/full/.
profile: full
out_dir: outputs/full/00_quickstart
clip_name: humanoid3d_walk
seconds: 6.0
jitter_m: 0.02
drift_m_per_s: 0.3
head_tilt_deg: 15.0
seed: 0
