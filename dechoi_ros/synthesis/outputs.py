"""Write a synthesis result to a folder: npz, GLB scene, GIF and contact sheet per sample.

Every file is first written under a temporary name in the folder (``.STEM.tmp-PID.SUFFIX``); only when all
of them are complete are they renamed onto their names, together, under the folder's lock
(:class:`dechoi_ros.io_safety.RunLock`). So a kill or a full disk never leaves a truncated file under a real
name, and two runs into one folder never mix their files: each run's set lands as a whole, one after the other.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

from dechoi_ros.synthesis.interaction import Interaction

KINDS = ("npz", "glb", "gif", "png")
#: How long a run waits for another run's renames into the same folder (they take milliseconds).
LOCK_WAIT_S = 60.0


def output_names(count: int, kinds=KINDS, stem: str = "interaction") -> list[tuple[int, str, str]]:
    """``(sample, kind, file name)`` of every file a result of ``count`` samples writes."""
    suffix = {"npz": ".npz", "glb": ".glb", "gif": ".gif", "png": "_contact_sheet.png"}
    names = []
    for i in range(count):
        name = stem if count == 1 else f"{stem}_{i:02d}"
        names.extend((i, k, name + suffix[k]) for k in KINDS if k in kinds)
    return names


def write_outputs(items: Interaction | list[Interaction], out_dir: str | Path, kinds=KINDS,
                  stem: str = "interaction", gif_step: int = 2) -> dict[str, list[Path]]:
    """Files for every sample (``stem.npz``, or ``stem_01.npz``... for several), grouped by kind."""
    from dechoi_ros.errors import DechoiError
    from dechoi_ros.io_safety import RunLock, _fsync_dir, ensure_writable_dir, safe_stem, temp_name

    items = [items] if isinstance(items, Interaction) else list(items)
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        raise DechoiError(f"unknown output kind(s) {', '.join(map(str, unknown))}: choose from {', '.join(KINDS)}")
    safe_stem(stem, "output stem")
    out_dir = ensure_writable_dir(out_dir)
    written: dict[str, list[Path]] = {k: [] for k in kinds}
    staged: list[tuple[Path, Path]] = []
    try:
        for i, kind, name in output_names(len(items), kinds, stem):
            item, final = items[i], out_dir / name
            tmp = temp_name(final)
            if kind == "npz":
                item.save(tmp)
            elif kind == "glb":
                item.export_glb(tmp)
            elif kind == "gif":
                from dechoi_ros.synthesis.figures import interaction_gif

                interaction_gif(item, tmp, step=gif_step)
            else:
                from dechoi_ros.synthesis.figures import contact_sheet

                contact_sheet(item, tmp)
            staged.append((tmp, final))
            written[kind].append(final)
        with RunLock(out_dir, "dechoi run writing its files", wait_s=LOCK_WAIT_S):
            for tmp, final in staged:
                os.replace(tmp, final)
            _fsync_dir(out_dir)
        staged = []
    finally:
        for tmp, _ in staged:
            with contextlib.suppress(OSError):
                tmp.unlink()
    return written
