# notebooks/00_quickstart, rehearsal (egoego rehearse): the full profile's file with outputs under outputs/rehearsal/.
profile: full
out_dir: outputs/rehearsal/00_quickstart
clip_name: humanoid3d_walk
seconds: 6.0
jitter_m: 0.02
drift_m_per_s: 0.3
head_tilt_deg: 15.0
seed: 0
