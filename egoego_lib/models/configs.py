"""Model configs as one tagged union, built into modules, and (de)serialized to plain JSON dicts so a
checkpoint can carry its config and rebuild its model."""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

from torch import nn

from egoego_lib.body.head_relative import COND_DIMS
from egoego_lib.conventions import POSE_DIMS
from egoego_lib.models.baselines import AvatarPoserConfig, AvatarPoserHead, KinpolyHead, KinpolyHeadConfig
from egoego_lib.models.denoiser import DenoiserConfig
from egoego_lib.models.diffusion import DiffusionModelConfig, HeadDiffusion
from egoego_lib.models.gravitynet import GravityNet, GravityNetConfig
from egoego_lib.models.headnet import HeadNet, HeadNetConfig
from egoego_lib.models.video_baselines import KinpolyOF, KinpolyOFConfig, PoseReg, PoseRegConfig

ModelKind = Literal[
    "diffusion", "avatarposer", "kinpoly_head", "gravitynet", "headnet", "posereg", "kinpoly_of"
]
ModelConfig = (
    DiffusionModelConfig
    | AvatarPoserConfig
    | KinpolyHeadConfig
    | GravityNetConfig
    | HeadNetConfig
    | PoseRegConfig
    | KinpolyOFConfig
)
MODEL_CONFIGS: dict[str, type] = {
    "diffusion": DiffusionModelConfig,
    "avatarposer": AvatarPoserConfig,
    "kinpoly_head": KinpolyHeadConfig,
    "gravitynet": GravityNetConfig,
    "headnet": HeadNetConfig,
    "posereg": PoseRegConfig,
    "kinpoly_of": KinpolyOFConfig,
}
STAGE1_KINDS: tuple[str, ...] = ("gravitynet", "headnet")
"""Stage-1 models (head pose from video); :data:`VIDEO_BASELINE_KINDS` are the video -> body baselines
(PoseReg, Kinpoly-OF); the others are stage-2 models (body from head)."""


STAGE2_COND_DIMS = {"official": POSE_DIMS, "head_relative": COND_DIMS}
"""Per-frame condition width of a stage-2 model in each representation."""


HEAD_RELATIVE_CONTEXT = 40
"""Look-back of the head-relative diffusion denoiser (``DenoiserConfig.context``; the release attends to the
whole window). Measured with the stage-2 benchmark's recipe (6000 steps, CMU subjects 05/06/08 held out,
first 120 frames, 2 draws, DDIM-50 at temperature 0.3): MPJPE 127.6 mm and FS 3.8 mm against full
attention's 133.9 and 5.6 (one DDIM step: 128.8 against 131.5); with training seed 1, 127.7 / 4.9 against
129.7 / 5.9, so the gain is 2-6 mm depending on the seed. Look-backs of 20 and 80 frames gave 132.8 and
131.2 (seed 0). A symmetric band of +-8 or +-20 frames did not help (133.6, 139.0), nor does full attention
help AvatarPoser-head, whose 40-frame look-back it copies (119.8 mm with full attention against 121.9). The
tiny profile (notebook 50, data_tiny test) is unchanged: 217.3 / FS 6.2 against 216.4 / 3.4."""


def model_preset(
    kind: ModelKind,
    preset: Literal["paper", "tiny"],
    representation: Literal["official", "head_relative"] = "official",
    velocity_weight: float = 0.0,
) -> ModelConfig:
    """The ``paper`` (official sizes) or ``tiny`` (minutes on 2 CPU cores) config of a model; stage-2 models
    are built for the given representation's condition, with the given weight of the frame-difference
    loss (0: the release's loss); the head-relative diffusion model also gets a condition encoder, the
    v-parameterization and a 40-frame look-back (:data:`HEAD_RELATIVE_CONTEXT`; the release: none)."""
    c = STAGE2_COND_DIMS[representation]
    v = velocity_weight
    if kind == "diffusion":
        d = DiffusionModelConfig()
        relative = representation != "official"
        return dataclasses.replace(
            d,
            denoiser=dataclasses.replace(
                DenoiserConfig.preset(preset),
                cond_dims=c,
                cond_encoder=relative,
                context=HEAD_RELATIVE_CONTEXT if relative else 0,
            ),
            diffusion=dataclasses.replace(
                d.diffusion, velocity_weight=v, parameterization="v" if relative else "x0"
            ),
        )
    if kind == "avatarposer":
        return dataclasses.replace(AvatarPoserConfig.preset(preset), cond_dims=c, velocity_weight=v)
    if kind == "kinpoly_head":
        return dataclasses.replace(KinpolyHeadConfig.preset(preset), cond_dims=c, velocity_weight=v)
    if kind == "gravitynet":
        return GravityNetConfig.preset(preset)
    if kind == "headnet":
        return HeadNetConfig.preset(preset)
    if kind == "posereg":
        return PoseRegConfig.preset(preset)
    if kind == "kinpoly_of":
        return KinpolyOFConfig.preset(preset)
    raise ValueError(f"unknown model kind {kind!r}; choose one of {sorted(MODEL_CONFIGS)}")


def stage2_cond_dims(config: ModelConfig) -> int | None:
    """The condition width a stage-2 model was built for (None for the other models)."""
    if isinstance(config, DiffusionModelConfig):
        return config.denoiser.cond_dims
    if isinstance(config, AvatarPoserConfig | KinpolyHeadConfig):
        return config.cond_dims
    return None


def stage2_velocity_weight(config: ModelConfig) -> float:
    """The frame-difference loss weight of a stage-2 model config (0 for the others)."""
    if isinstance(config, DiffusionModelConfig):
        return config.diffusion.velocity_weight
    return float(getattr(config, "velocity_weight", 0.0))


def build_model(config: ModelConfig) -> nn.Module:
    if isinstance(config, DiffusionModelConfig):
        return HeadDiffusion(config)
    if isinstance(config, AvatarPoserConfig):
        return AvatarPoserHead(config)
    if isinstance(config, KinpolyHeadConfig):
        return KinpolyHead(config)
    if isinstance(config, GravityNetConfig):
        return GravityNet(config)
    if isinstance(config, HeadNetConfig):
        return HeadNet(config)
    if isinstance(config, PoseRegConfig):
        return PoseReg(config)
    if isinstance(config, KinpolyOFConfig):
        return KinpolyOF(config)
    raise TypeError(f"not a model config: {type(config).__name__}")


def num_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


# --- plain-dict (de)serialization of frozen dataclasses -----------------------------------------------
T = TypeVar("T")


def to_dict(config: Any) -> dict[str, Any]:
    """A JSON-ready dict of a (nested) dataclass; tuples become lists."""
    return dataclasses.asdict(config)


def from_dict(cls: type[T], data: dict[str, Any], where: str = "config") -> T:
    """Rebuild a (nested) dataclass; unknown keys are an error that names them, missing keys take defaults."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping for {cls.__name__}, got {type(data).__name__}")
    hints = get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {unknown} for {cls.__name__} (known: {sorted(names)})")
    kwargs = {k: _value(hints[k], v, f"{where}.{k}") for k, v in data.items()}
    return cls(**kwargs)


def model_config_from_dict(data: dict[str, Any], where: str = "model") -> ModelConfig:
    kind = data.get("kind")
    if kind not in MODEL_CONFIGS:
        raise ValueError(f"{where}.kind: {kind!r} is not one of {sorted(MODEL_CONFIGS)}")
    return from_dict(MODEL_CONFIGS[kind], data, where)


def _value(tp: Any, v: Any, where: str) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, v, where)  # type: ignore[arg-type]
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if v is None:
            return None
        dcs = [a for a in args if dataclasses.is_dataclass(a)]
        if dcs and isinstance(v, dict):
            if "kind" in v and v["kind"] in MODEL_CONFIGS:
                return model_config_from_dict(v, where)
            return from_dict(dcs[0], v, where)  # type: ignore[arg-type]
        return _value(args[0], v, where) if len(args) == 1 else v
    if origin is tuple and isinstance(v, list | tuple):
        args = get_args(tp)
        inner = args[0] if args else typing.Any
        return tuple(_value(inner, x, where) for x in v)
    if origin is Literal and v not in get_args(tp):
        raise ValueError(f"{where}: {v!r} is not one of {get_args(tp)}")
    return v
