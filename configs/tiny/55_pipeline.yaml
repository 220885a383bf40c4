# notebooks/55_pipeline, tiny profile (the notebook's defaults): infer_video on the longest of ARES-tiny's 4
# unseen-room test sequences, the video baselines PoseReg and Kinpoly-OF trained on HeadNet's ARES sequences
# (cached runs; a few minutes on 2 CPU cores the first time, seconds after), Fig. 5 as filmstrips, and the
# end-to-end evaluation of Tables 1 and 5 on every test sequence, written to pipeline_metrics.json.
profile: tiny
out_dir: outputs/tiny/55_pipeline
dataset_dir: ""
sequence: 0
protocol: official
infer_samples: 3
samples: 1
stage2_protocol: workbook
frames_shown: 5
seed: 0
gravitynet_run: ""
headnet_run: ""
diffusion_run: ""
posereg_run: ""
kinpoly_of_run: ""
