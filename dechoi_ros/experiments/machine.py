"""What a benchmark ran on: CPU, cores, load, threads, commit (every benchmark page states it beside its numbers)."""
from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from dechoi_ros.settings import REPO_DIR


def machine_info() -> dict[str, Any]:
    cpu = ""
    try:
        cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                    if line.startswith("model name")), "")
    except OSError:
        pass
    commit = ""
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO_DIR, capture_output=True,
                                text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO_DIR,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        commit += "+dirty" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        pass
    mem: dict[str, float] = {}
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                mem["total_mib"] = int(line.split()[1]) / 1024
    except OSError:
        pass
    try:
        import torch

        threads = torch.get_num_threads() if "OMP_NUM_THREADS" not in os.environ else None
    except ImportError:
        threads = None
    return {"nproc": os.cpu_count(), "affinity": len(os.sched_getaffinity(0)), "cpu": cpu,
            "torch_default_threads": threads, "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
            "machine": platform.machine(), "python": platform.python_version(), "loadavg_start": os.getloadavg(),
            "memory_total_mib": mem.get("total_mib"), "commit": commit,
            "rmw": os.environ.get("RMW_IMPLEMENTATION", "") or "default (rmw_fastrtps_cpp)"}
