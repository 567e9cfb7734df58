"""Shared test settings: offline, deterministic, quiet, one torch thread.

One thread because CI machines have 2 cores: a second intra-op thread made the
suite about 7x slower there, competing with the other test process work.
"""
import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

torch.set_num_threads(1)
