"""Optional multi-process training (torch DDP); one process per GPU, or gloo on CPU.

Launch with ``torchrun --nproc_per_node N --no-python dechoi train ag --ddp ...``;
:func:`init_from_env` reads the rendezvous variables torchrun sets.
"""
from __future__ import annotations

import os

import torch
import torch.distributed as dist


def default_backend() -> str:
    return "nccl" if torch.cuda.is_available() and dist.is_nccl_available() else "gloo"


def init_from_env(backend: str | None = None) -> tuple[int, int]:
    """Join the process group described by ``RANK``/``WORLD_SIZE``/``MASTER_ADDR``/``MASTER_PORT``."""
    if not dist.is_initialized():
        dist.init_process_group(backend or default_backend())
    return dist.get_rank(), dist.get_world_size()


def init_tcp(rank: int, world_size: int, port: int, backend: str = "gloo") -> None:
    """Join a local process group without environment variables (tests, notebooks)."""
    os.environ.setdefault("MASTER_ADDR", "127.0.0.1")
    dist.init_process_group(backend, init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=world_size)


def shutdown() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()
