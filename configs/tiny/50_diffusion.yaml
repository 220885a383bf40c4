# notebooks/50_diffusion, tiny profile (the notebook's defaults): small models trained on data_tiny's train
# split (four models of 1000 steps, a few minutes each on 2 CPU cores, cached under outputs/runs/), evaluated
# on its test split.
profile: tiny
out_dir: outputs/tiny/50_diffusion
train_data: ["data_tiny:train"]
holdout: []
eval_data: data_tiny
eval_split: test
samples: 8
ddim_steps: [5, 20, 50]
tradeoff_samples: 2
tradeoff_clips: 2
train_steps: {}
run_root: outputs/runs
run_dirs: {}
seed: 0
