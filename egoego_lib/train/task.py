"""What the one training loop needs to know about a model and its data: a :class:`Task`.

A task turns an optimiser step into a batch and a batch into a loss:

* :meth:`Task.batch` ``(step, rows) -> Batch``: the tensors of this process's ``rows`` of the global
  batch of step ``step`` and the global batch's loss normaliser (``global_count``). Batches depend only
  on (seed, step), so a resumed run and a run split over DDP processes see the same data.
* :meth:`Task.loss` ``(model, tensors, rng) -> (loss sum, count)`` over this process's rows; it runs
  inside DDP's ``forward`` so gradients are synchronised. The loop minimises
  ``sum * world_size / global_count``, i.e. the mean over the global batch.
* :meth:`Task.init_model` sets data-dependent buffers of a freshly built model (e.g. feature
  statistics); :meth:`Task.state` is what inference needs besides the weights (stored in the
  checkpoint); :meth:`Task.summary` describes the data (stored in the checkpoint).

Tasks of this module: :class:`Stage2Task` (head -> body windows, every stage-2 model). GravityNet's,
HeadNet's and the video baselines' (PoseReg, Kinpoly-OF) tasks live in :mod:`egoego_lib.train.gravity_data`,
:mod:`egoego_lib.train.head_data` and :mod:`egoego_lib.train.video_data`; :func:`make_task` picks the task
of a config.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import torch
from torch import Tensor, nn

from egoego_lib.conventions import POSE_DIMS
from egoego_lib.models import VIDEO_BASELINE_KINDS, StepRandom
from egoego_lib.train.data import TrainingData, batch_indices, load_training_data


@dataclass(frozen=True, eq=False)
class Batch:
    tensors: dict[str, Tensor]
    """This process's rows (CPU tensors; the loop moves them to the model's device)."""
    global_count: float
    """Loss normaliser of the whole global batch (e.g. its number of valid elements)."""


class Task(Protocol):
    """A model's data and loss, as the training loop sees them (see the module docstring)."""

    def batch(self, step: int, rows: Tensor) -> Batch: ...

    def loss(
        self, model: nn.Module, tensors: dict[str, Tensor], rng: StepRandom
    ) -> tuple[Tensor, Tensor]: ...

    def init_model(self, model: nn.Module) -> None: ...

    def state(self) -> dict[str, Any]: ...

    def summary(self) -> dict[str, Any]: ...


class Stage2Task:
    """Canonical 120-frame windows of native clips for every stage-2 model (diffusion and baselines):
    the model's ``loss_terms(x0, valid, rng)`` gives element-wise losses, masked here on padding and
    normalised by the global batch's number of valid elements (frames x 198)."""

    def __init__(self, data: TrainingData, batch_size: int, seed: int) -> None:
        self.data, self.batch_size, self.seed = data, batch_size, seed

    def batch(self, step: int, rows: Tensor) -> Batch:
        idx = batch_indices(len(self.data), self.batch_size, step, self.seed)
        mine = idx[rows]
        tensors = {"x": self.data.x[mine], "valid": self.data.valid[mine]}
        if self.data.cond is not None:
            tensors["cond"] = self.data.cond[mine]
        return Batch(tensors, float(self.data.valid[idx].sum()) * POSE_DIMS)

    def loss(self, model: nn.Module, tensors: dict[str, Tensor], rng: StepRandom) -> tuple[Tensor, Tensor]:
        x, valid = tensors["x"], tensors["valid"]
        terms = model.loss_terms(x, valid, rng, tensors.get("cond"))  # type: ignore[operator]
        masked = (terms.float() * valid[..., None]).sum()
        return masked, valid.sum().to(torch.float64) * POSE_DIMS

    def init_model(self, model: nn.Module) -> None:
        return None

    def state(self) -> dict[str, Any]:
        from egoego_lib.train.checkpoint import normalizer_to_dict

        return {"normalizer": normalizer_to_dict(self.data.normalizer)}

    def summary(self) -> dict[str, Any]:
        return {
            "clips": list(self.data.windows.names),
            "windows": len(self.data),
            "frames": self.data.windows.num_frames,
        }


def make_task(config, state: dict[str, Any] | None = None, progress: bool = False) -> Task:
    """The task of a :class:`~egoego_lib.train.config.TrainConfig`; ``state`` is a resumed run's saved
    task state (e.g. the stage-2 normalizer is reused rather than refitted)."""
    from egoego_lib.train.config import DataConfig, GravityDataConfig, HeadDataConfig

    data = config.data
    if isinstance(data, GravityDataConfig):
        from egoego_lib.train.gravity_data import GravityTask

        return GravityTask(
            data, config.batch_size, config.seed, window=config.model.window, progress=progress
        )
    if isinstance(data, HeadDataConfig) and config.model.kind in VIDEO_BASELINE_KINDS:
        from egoego_lib.train.video_data import VideoBaselineTask

        return VideoBaselineTask(data, config.model, config.batch_size, config.seed, progress=progress)
    if isinstance(data, HeadDataConfig):
        from egoego_lib.train.head_data import HeadTask

        return HeadTask(data, config.model, config.batch_size, config.seed, progress=progress)
    if isinstance(data, DataConfig):
        from egoego_lib.train.checkpoint import normalizer_from_dict

        normalizer = normalizer_from_dict(state["normalizer"]) if state and "normalizer" in state else None
        return Stage2Task(load_training_data(data, normalizer, config.seed), config.batch_size, config.seed)
    raise TypeError(f"no training task for data config {type(data).__name__}")
