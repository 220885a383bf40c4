# notebooks/50_diffusion, full profile: the paper-size denoiser (~11 M parameters) and the official
# optimisation (800k steps, batch 64, Adam 2e-4, EMA 0.995 every 10 steps) on your AMASS converted to
# native clips with a split.json holding the HuMoR split (egoego import /data/AMASS --out data/amass_native --split egoego).
# Train first, on GPUs with torchrun, then point run_dirs at the runs (otherwise the notebook trains them):
#   torchrun --nproc_per_node 8 -m egoego_lib.train diffusion --profile full \
#       --data data/amass_native:train --out outputs/runs/full_diffusion   (same for avatarposer, kinpoly_head;
#   diffusion_official: diffusion with --representation official)
# Table 3 uses the first 120 frames of the HuMoR test clips and the best of 200 samples (an oracle).
profile: full
out_dir: outputs/full/50_diffusion
train_data: ["data/amass_native:train"]
holdout: []
eval_data: data/amass_native
eval_split: test
samples: 200
ddim_steps: [50, 100]
tradeoff_samples: 8
tradeoff_clips: 20
train_steps: {}
run_root: outputs/runs
run_dirs:
  diffusion: outputs/runs/full_diffusion
  avatarposer: outputs/runs/full_avatarposer
  kinpoly_head: outputs/runs/full_kinpoly_head
  diffusion_official: outputs/runs/full_diffusion_official
seed: 0
