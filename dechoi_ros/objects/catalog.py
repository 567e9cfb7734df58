"""The 13 FullBodyManipulation objects as procedural meshes, and loading of any other mesh file.

``make_object(name)`` is the nominal training design; ``variation_seed=k`` a
seeded variation of it (part proportions and a per-axis scale) for training;
``style="unseen"`` a different design of the same category that training never
uses.  Every mesh is watertight (parts fused by manifold3d), z up, resting on
z = 0 and centred in xy on its bounding box.  Meshes are cached; callers get a
copy they may move or scale freely.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from dechoi_ros.errors import ObjectError

Style = Literal["train", "unseen"]
STYLES: tuple[str, ...] = ("train", "unseen")


@dataclass(frozen=True)
class ObjectSpec:
    """What the dataset generator needs to know about a catalog object (nominal training design).

    ``grasp_height_range`` is the z range (metres above the floor, object resting
    upright) where two hands typically hold it; scale it by ``mesh height /
    nominal_extents[2]`` for a varied mesh.  ``heavy`` flags objects a person
    usually pushes or drags rather than carries, although all can be lifted.
    """

    name: str
    category: str
    nominal_extents: tuple[float, float, float]
    mass_kg: float
    grasp_height_range: tuple[float, float]
    can_lift: bool = True
    heavy: bool = False


_SPECS: dict[str, ObjectSpec] = {s.name: s for s in (
    ObjectSpec("largebox", "box", (0.60, 0.50, 0.50), 4.0, (0.20, 0.48)),
    ObjectSpec("smallbox", "box", (0.36, 0.28, 0.26), 1.5, (0.08, 0.25)),
    ObjectSpec("plasticbox", "crate", (0.58, 0.42, 0.30), 2.0, (0.18, 0.30)),
    ObjectSpec("suitcase", "suitcase", (0.42, 0.25, 0.72), 7.0, (0.40, 0.71)),
    ObjectSpec("trashcan", "trashcan", (0.364, 0.364, 0.52), 2.5, (0.30, 0.52)),
    ObjectSpec("monitor", "monitor", (0.56, 0.18, 0.46), 5.0, (0.15, 0.46)),
    ObjectSpec("floorlamp", "lamp", (0.44, 0.44, 1.70), 5.0, (0.80, 1.35)),
    ObjectSpec("clothesstand", "stand", (0.56, 0.56, 1.75), 6.0, (0.90, 1.45)),
    ObjectSpec("tripod", "tripod", (0.81, 0.70, 1.32), 3.0, (0.70, 1.15)),
    ObjectSpec("woodchair", "chair", (0.44, 0.42, 0.90), 6.0, (0.45, 0.90)),
    ObjectSpec("whitechair", "chair", (0.52, 0.54, 0.83), 3.5, (0.45, 0.82)),
    ObjectSpec("smalltable", "table", (0.60, 0.45, 0.50), 8.0, (0.35, 0.50)),
    ObjectSpec("largetable", "table", (1.20, 0.70, 0.76), 25.0, (0.60, 0.76), heavy=True),
)}

#: The object names of FullBodyManipulation, in the order of the paper's tables.
OBJECT_NAMES: tuple[str, ...] = tuple(_SPECS)


def _unknown(value: object) -> ObjectError:
    return ObjectError(f"unknown object '{value}' (known: {', '.join(OBJECT_NAMES)})")


def object_spec(name: str) -> ObjectSpec:
    """The spec of a catalog object; ObjectError for an unknown name."""
    try:
        return _SPECS[name]
    except (KeyError, TypeError):
        raise _unknown(name) from None


def grasp_heights(name: str, mesh: trimesh.Trimesh) -> tuple[float, float]:
    """The spec's grasp z range scaled to this mesh's height (for varied or unseen designs)."""
    spec = object_spec(name)
    ratio = float(mesh.extents[2]) / spec.nominal_extents[2]
    lo, hi = spec.grasp_height_range
    return lo * ratio, min(hi * ratio, float(mesh.extents[2]))


def object_centroid(mesh: trimesh.Trimesh) -> np.ndarray:
    """The object position used by features and BPS: the mean of the mesh vertices.

    This is the FullBodyManipulation convention (the centroid feature is the mean
    of the object's vertices), kept so that synthetic and real data agree.
    """
    return np.asarray(mesh.vertices, dtype=np.float64).mean(axis=0)


def place_on_floor(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Translate a mesh (in place) so it rests on z = 0 with its bounding box centred in xy."""
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])
    return mesh


def _rng(name: str, style: str, seed: int | None) -> np.random.Generator | None:
    if seed is None:
        return None
    return np.random.default_rng([int(seed), zlib.crc32(f"{name}/{style}".encode())])


@lru_cache(maxsize=512)
def _cached_object(name: str, style: str, seed: int | None) -> trimesh.Trimesh:
    from dechoi_ros.objects.designs import build_parts

    rng = _rng(name, style, seed)
    mesh = build_parts(name, style == "unseen", rng)
    if rng is not None:
        scale = rng.uniform(0.9, 1.1, size=3)
        mesh.apply_transform(np.diag([*scale, 1.0]))
    mesh = place_on_floor(mesh)
    mesh.metadata["name"] = name
    mesh.metadata["style"] = style
    mesh.metadata["variation_seed"] = seed
    return mesh


def make_object(name: str, style: Style = "train", variation_seed: int | None = None) -> trimesh.Trimesh:
    """A catalog object: nominal (seed None) or a seeded variation, training or unseen design.

    Deterministic by (name, style, seed); the result is a fresh copy of a cached mesh.
    """
    object_spec(name)
    if style not in STYLES:
        raise ObjectError(f"unknown object style '{style}' (known: {', '.join(STYLES)})")
    if variation_seed is not None and not isinstance(variation_seed, (int, np.integer)):
        raise ObjectError(f"variation seed must be an integer or None, got '{variation_seed}'")
    seed = None if variation_seed is None else int(variation_seed)
    return _cached_object(name, style, seed).copy()


def load_mesh(path: str | Path) -> trimesh.Trimesh:
    """Any mesh file trimesh reads, as one Trimesh (scenes merged); ObjectError naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise ObjectError(f"mesh file not found: {path}")
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as err:  # trimesh raises many types for a corrupt file
        raise ObjectError(f"cannot read mesh file {path}: {err}") from None
    if isinstance(mesh, trimesh.Scene):  # older trimesh versions return an empty scene
        mesh = mesh.to_geometry() if mesh.geometry else None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ObjectError(f"mesh file has no triangles: {path}")
    return mesh


def resolve_object(name_or_path: str | Path, style: Style = "train",
                   variation_seed: int | None = None) -> trimesh.Trimesh:
    """A catalog mesh for a known name, a loaded mesh for an existing file, ObjectError otherwise."""
    text = str(name_or_path)
    if text in _SPECS:
        return make_object(text, style, variation_seed)
    if Path(text).is_file():
        return load_mesh(text)
    raise _unknown(text)
