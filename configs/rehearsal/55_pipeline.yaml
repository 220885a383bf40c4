# notebooks/55_pipeline, rehearsal: the whole pipeline with the rehearsal's runs on its ARES dataset.
profile: full
out_dir: outputs/rehearsal/55_pipeline
dataset_dir: outputs/rehearsal/10_ares_synthesis/dataset
sequence: 0
protocol: official
infer_samples: 2
samples: 1
stage2_protocol: workbook
frames_shown: 5
seed: 0
gravitynet_run: outputs/rehearsal/runs/gravitynet
headnet_run: outputs/rehearsal/runs/headnet
diffusion_run: outputs/rehearsal/runs/diffusion
posereg_run: outputs/rehearsal/runs/posereg
kinpoly_of_run: outputs/rehearsal/runs/kinpoly_of
