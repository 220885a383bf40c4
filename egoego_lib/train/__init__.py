"""The one training loop of every stage-2 model: typed configs, deterministic and resumable training, atomic
checkpoints that carry their config, normalizer and provenance, EMA, DDP under torchrun."""

from egoego_lib.train.checkpoint import (
    CheckpointError,
    LoadedRun,
    load_run,
    load_state_strict,
    read_checkpoint,
)
from egoego_lib.train.command import RUNS, cached_run, resolve_config, train_command
from egoego_lib.train.config import DataConfig, Profile, TrainConfig, default_config, with_overrides
from egoego_lib.train.data import TrainingData, batch_indices, load_training_data, source_paths
from egoego_lib.train.ema import EMA
from egoego_lib.train.loop import TrainResult, train

__all__ = [
    "EMA",
    "RUNS",
    "CheckpointError",
    "DataConfig",
    "LoadedRun",
    "Profile",
    "TrainConfig",
    "TrainResult",
    "TrainingData",
    "batch_indices",
    "cached_run",
    "default_config",
    "load_run",
    "load_state_strict",
    "load_training_data",
    "read_checkpoint",
    "resolve_config",
    "source_paths",
    "train",
    "train_command",
    "with_overrides",
]
