# notebooks/55_pipeline, full profile: the whole pipeline on your full ARES-style dataset (notebook 10's
# full profile) with your full runs; nothing is trained here. Train the video baselines as every model:
#   torchrun --nproc_per_node 8 -m egoego_lib.train posereg --profile full \
#       --data outputs/full/10_ares_synthesis/dataset --out outputs/runs/full_posereg   (same for kinpoly_of)
# The stage-2 run must not have trained on the motions of the test sequences. Writes
# outputs/full/55_pipeline/pipeline_metrics.json (Tables 1 and 5), which notebook 60 reads.
profile: full
out_dir: outputs/full/55_pipeline
dataset_dir: outputs/full/10_ares_synthesis/dataset
sequence: 0
protocol: official
infer_samples: 3
samples: 1
stage2_protocol: workbook
frames_shown: 5
seed: 0
gravitynet_run: outputs/runs/full_gravitynet
headnet_run: outputs/runs/full_headnet
diffusion_run: outputs/runs/full_diffusion
posereg_run: outputs/runs/full_posereg
kinpoly_of_run: outputs/runs/full_kinpoly_of
