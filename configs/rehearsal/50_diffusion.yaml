# notebooks/50_diffusion, rehearsal: the four paper-size stage-2 runs of egoego rehearse, evaluated on the
# test split of the imported AMASS layout; DDPM-1000 on one clip and one draw (35 s per window here).
profile: full
out_dir: outputs/rehearsal/50_diffusion
train_data: ["outputs/rehearsal/amass_native:train"]
holdout: []
eval_data: outputs/rehearsal/amass_native
eval_split: test
samples: 2
ddim_steps: [50]
tradeoff_samples: 1
tradeoff_clips: 1
train_steps: {}
run_root: outputs/rehearsal/runs
run_dirs:
  diffusion: outputs/rehearsal/runs/diffusion
  avatarposer: outputs/rehearsal/runs/avatarposer
  kinpoly_head: outputs/rehearsal/runs/kinpoly_head
  diffusion_official: outputs/rehearsal/runs/diffusion_official
seed: 0
