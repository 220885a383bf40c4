"""Stage-2 models: EgoEgo's head-conditioned diffusion (denoiser, schedule, DDPM/DDIM samplers) and the
AvatarPoser-head and Kinpoly-Head baselines, all in the official 198-d canonical-window representation;
stage-1 models: GravityNet (up vector from SLAM poses) and HeadNet (head angular velocity and step length
from optical-flow features, :mod:`egoego_lib.models.flow_encoder`); the video baselines PoseReg and
Kinpoly-OF (full body straight from optical-flow features, :mod:`egoego_lib.models.video_baselines`)."""

from egoego_lib.models.baselines import AvatarPoserConfig, AvatarPoserHead, KinpolyHead, KinpolyHeadConfig
from egoego_lib.models.common import HEAD_DIMS, Stage2Model, StepRandom, head_mask
from egoego_lib.models.configs import (
    MODEL_CONFIGS,
    STAGE1_KINDS,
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
    noisiest_steps,
)
from egoego_lib.models.flow_encoder import FlowFeatureConfig, flow_features, rigid_motion_fit
from egoego_lib.models.gravitynet import GravityNet, GravityNetConfig, gravity_features
from egoego_lib.models.headnet import HeadNet, HeadNetConfig, integrate_numpy, integrate_rotations
from egoego_lib.models.video_baselines import (
    VIDEO_BASELINE_KINDS,
    KinpolyOF,
    KinpolyOFConfig,
    PoseReg,
    PoseRegConfig,
)

__all__ = [
    "HEAD_DIMS",
    "MODEL_CONFIGS",
    "STAGE1_KINDS",
    "VIDEO_BASELINE_KINDS",
    "AvatarPoserConfig",
    "AvatarPoserHead",
    "DenoiserConfig",
    "DiffusionConfig",
    "DiffusionModelConfig",
    "FlowFeatureConfig",
    "GravityNet",
    "GravityNetConfig",
    "HeadConditionedDenoiser",
    "HeadDiffusion",
    "HeadNet",
    "HeadNetConfig",
    "KinpolyHead",
    "KinpolyHeadConfig",
    "KinpolyOF",
    "KinpolyOFConfig",
    "ModelConfig",
    "ModelKind",
    "PoseReg",
    "PoseRegConfig",
    "SamplerConfig",
    "Stage2Model",
    "StepRandom",
    "beta_schedule",
    "build_model",
    "ddim_timesteps",
    "flow_features",
    "from_dict",
    "gravity_features",
    "head_mask",
    "integrate_numpy",
    "integrate_rotations",
    "model_config_from_dict",
    "model_preset",
    "noisiest_steps",
    "num_parameters",
    "rigid_motion_fit",
    "to_dict",
]
