"""PyTorch DistributedDataParallel under ``torchrun``: gloo on CPU, nccl on CUDA. Nothing
home-made: this only reads torchrun's environment and wraps ``torch.distributed``."""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as tdist


@dataclass(frozen=True)
class DistInfo:
    rank: int = 0
    world: int = 1
    local_rank: int = 0
    device: str = "cpu"

    @property
    def main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world > 1


def setup() -> DistInfo:
    """Join the process group when started by torchrun (WORLD_SIZE > 1), else single process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    cuda = torch.cuda.is_available()
    device = f"cuda:{local}" if cuda else "cpu"
    if world <= 1:
        return DistInfo(device="cuda:0" if cuda else "cpu")
    if not tdist.is_initialized():
        if cuda:
            torch.cuda.set_device(local)
        tdist.init_process_group("nccl" if cuda else "gloo")
    return DistInfo(tdist.get_rank(), tdist.get_world_size(), local, device)


def all_sum(values: list[float], info: DistInfo) -> list[float]:
    """Element-wise sum over ranks (identity in a single process)."""
    if not info.enabled:
        return list(values)
    t = torch.tensor(values, dtype=torch.float64, device=info.device)
    tdist.all_reduce(t)
    return t.tolist()


def sync_buffers(module: torch.nn.Module, info: DistInfo) -> None:
    """Average floating-point buffers (BatchNorm running statistics) over ranks, so that every
    rank evaluates and saves the same model. Parameters are already equal under DDP."""
    if not info.enabled:
        return
    for b in module.buffers():
        if b.is_floating_point():
            tdist.all_reduce(b.data)
            b.data /= info.world


def barrier(info: DistInfo) -> None:
    if info.enabled:
        tdist.barrier()


def cleanup(info: DistInfo) -> None:
    if info.enabled and tdist.is_initialized():
        tdist.destroy_process_group()
