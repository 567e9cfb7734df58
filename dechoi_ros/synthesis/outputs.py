"""Write a synthesis result to a folder: npz, GLB scene, GIF and contact sheet per sample."""
from __future__ import annotations

from pathlib import Path

from dechoi_ros.synthesis.interaction import Interaction

KINDS = ("npz", "glb", "gif", "png")


def write_outputs(items: Interaction | list[Interaction], out_dir: str | Path, kinds=KINDS,
                  stem: str = "interaction", gif_step: int = 2) -> dict[str, list[Path]]:
    """Files for every sample (``stem.npz``, or ``stem_01.npz``... for several), grouped by kind."""
    items = [items] if isinstance(items, Interaction) else list(items)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[Path]] = {k: [] for k in kinds}
    for i, item in enumerate(items):
        name = stem if len(items) == 1 else f"{stem}_{i:02d}"
        if "npz" in kinds:
            written["npz"].append(item.save(out_dir / f"{name}.npz"))
        if "glb" in kinds:
            written["glb"].append(item.export_glb(out_dir / f"{name}.glb"))
        if "gif" in kinds:
            from dechoi_ros.synthesis.figures import interaction_gif

            written["gif"].append(interaction_gif(item, out_dir / f"{name}.gif", step=gif_step))
        if "png" in kinds:
            from dechoi_ros.synthesis.figures import contact_sheet

            written["png"].append(contact_sheet(item, out_dir / f"{name}_contact_sheet.png"))
    return written
