"""Stage-2 models: EgoEgo's head-conditioned diffusion (denoiser, schedule, DDPM/DDIM samplers) and the
AvatarPoser-head and Kinpoly-Head baselines, all in the official 198-d canonical-window representation."""

from egoego_lib.models.baselines import AvatarPoserConfig, AvatarPoserHead, KinpolyHead, KinpolyHeadConfig
from egoego_lib.models.common import HEAD_DIMS, Stage2Model, StepRandom, head_mask
from egoego_lib.models.configs import (
    MODEL_CONFIGS,
    ModelConfig,
    ModelKind,
    build_model,
    from_dict,
    model_config_from_dict,
    model_preset,
    num_parameters,
    to_dict,
)
from egoego_lib.models.denoiser import DenoiserConfig, HeadConditionedDenoiser
from egoego_lib.models.diffusion import (
    DiffusionConfig,
    DiffusionModelConfig,
    HeadDiffusion,
    SamplerConfig,
    beta_schedule,
    ddim_timesteps,
)

__all__ = [
    "HEAD_DIMS",
    "MODEL_CONFIGS",
    "AvatarPoserConfig",
    "AvatarPoserHead",
    "DenoiserConfig",
    "DiffusionConfig",
    "DiffusionModelConfig",
    "HeadConditionedDenoiser",
    "HeadDiffusion",
    "KinpolyHead",
    "KinpolyHeadConfig",
    "ModelConfig",
    "ModelKind",
    "SamplerConfig",
    "Stage2Model",
    "StepRandom",
    "beta_schedule",
    "build_model",
    "ddim_timesteps",
    "from_dict",
    "head_mask",
    "model_config_from_dict",
    "model_preset",
    "num_parameters",
    "to_dict",
]
