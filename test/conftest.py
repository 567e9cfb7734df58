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

from hypothesis import HealthCheck, settings  # noqa: E402

# No per-example deadline: a shared 2-core CI machine makes timings meaningless (speed lives in `dechoi bench`).
# On CI the examples are derandomized so a run is reproducible; locally hypothesis keeps exploring.
settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", parent=settings.get_profile("dev"), derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
