# What `egoego rehearse` (make rehearsal) does before it runs the notebooks with the other files of this
# folder: the full profile's own steps, on the project's own clips, with a handful of optimiser steps.
#   1. data_tiny's clips written as an AMASS download (<dataset>/<subject>/<take>_poses.npz, SMPL-H fields;
#      its train clips under CMU/, its test clips under HumanEva/), then `egoego import AMASS --split egoego`;
#   2. the ARES dataset of notebook 10's parameters made by `egoego synth` in two shards at once;
#   3. every model trained with the paper preset under torchrun (DDP, gloo on CPU), one run folder each.
amass_dir: outputs/rehearsal/AMASS
native_dir: outputs/rehearsal/amass_native
split: egoego
nproc: 2
synth_shards: 2
# Each run: the model, its --data, and the rehearsal's few steps at a small batch (the paper presets run at
# 1-7 s per step at batch 64 on 2 cores). Notebooks 30-70 name these folders as their runs.
train:
  gravitynet: {model: gravitynet, data: ["outputs/rehearsal/amass_native:train"], steps: 4, batch_size: 16, pool: 256}
  headnet: {model: headnet, data: ["outputs/rehearsal/10_ares_synthesis/dataset"], steps: 4, batch_size: 4}
  diffusion: {model: diffusion, data: ["outputs/rehearsal/amass_native:train"], steps: 4, batch_size: 8}
  diffusion_official:
    {model: diffusion, data: ["outputs/rehearsal/amass_native:train"], steps: 4, batch_size: 8, representation: official}
  avatarposer: {model: avatarposer, data: ["outputs/rehearsal/amass_native:train"], steps: 4, batch_size: 8}
  kinpoly_head: {model: kinpoly_head, data: ["outputs/rehearsal/amass_native:train"], steps: 4, batch_size: 8}
  posereg: {model: posereg, data: ["outputs/rehearsal/10_ares_synthesis/dataset"], steps: 4, batch_size: 4}
  kinpoly_of: {model: kinpoly_of, data: ["outputs/rehearsal/10_ares_synthesis/dataset"], steps: 4, batch_size: 4}
runs_dir: outputs/rehearsal/runs
