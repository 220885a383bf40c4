"""torch.distributed set-up for the training loop: under ``torchrun`` (env ``WORLD_SIZE`` > 1) each process
joins a process group (gloo on CPU, nccl on GPU) and the model is wrapped in DDP; alone, nothing changes.

On CPU the cores are shared: each of ``n`` processes gets ``cores // n`` threads, so two processes on a
2-core machine do not oversubscribe it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Dist:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def init_distributed() -> Dist:
    """Join the process group that ``torchrun`` describes in the environment (idempotent)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Dist()
    if not dist.is_initialized():
        os.environ.setdefault("MASTER_ADDR", "127.0.0.1")
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend=backend)
        cores = os.cpu_count() or 1
        torch.set_num_threads(max(1, cores // world))
    return Dist(
        rank=dist.get_rank(),
        world_size=dist.get_world_size(),
        local_rank=int(os.environ.get("LOCAL_RANK", "0")),
    )


def device_for(d: Dist, choice: str = "auto") -> torch.device:
    """``cuda:<local rank>`` when asked for (or, with ``auto``, when a GPU is there), else the CPU."""
    if choice == "cuda" or (choice == "auto" and torch.cuda.is_available()):
        if not torch.cuda.is_available():
            raise RuntimeError("device 'cuda' requested but torch sees no GPU")
        torch.cuda.set_device(d.local_rank)
        return torch.device("cuda", d.local_rank)
    return torch.device("cpu")


def all_reduce_sum(values: torch.Tensor, d: Dist) -> torch.Tensor:
    if d.enabled:
        on = values.cuda() if dist.get_backend() == "nccl" else values.clone()
        dist.all_reduce(on, op=dist.ReduceOp.SUM)
        values = on.cpu()
    return values


def barrier(d: Dist) -> None:
    if d.enabled:
        dist.barrier()


def shutdown(d: Dist) -> None:
    if d.enabled and dist.is_initialized():
        dist.destroy_process_group()
