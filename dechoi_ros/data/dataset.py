"""Window caches and the torch Dataset the trainers read.

``build_window_cache(dir, split, mode)`` computes every window of a split once
(features unnormalised, BPS, canonical transform, subject shape, text) and
writes ``window_cache_<split>_<mode>.npz`` beside the data; the min-max
statistics of the training stride windows go to ``normalization_stats.json``.
:class:`WindowDataset` loads a cache (building it if missing) and returns
normalised items.

Every derived file names its source: a cache stores the sha256 of the split file it was computed from
(``source``), the statistics that of the training split. A cache or statistics file whose source differs
from the split file now in the folder (the data was regenerated, or a run crashed between files) is rebuilt
when building is allowed and refused otherwise, never used. Writes are atomic; a truncated file is an error.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dechoi_ros.data.layout import WINDOW
from dechoi_ros.data.normalization import STATS_FILE, Normalizer
from dechoi_ros.errors import DataFileError

CACHE_VERSION = 1
STRING_FIELDS = ("text", "obj_name", "seq_name", "obj_mesh")


def cache_path(data_dir: str | Path, split: str, mode: str) -> Path:
    return Path(data_dir) / f"window_cache_{split}_{mode}.npz"


def build_window_cache(data_dir: str | Path, split: str, mode: str, progress: bool = True) -> Path:
    """Compute and save all windows of a split (``mode`` "stride" or "first")."""
    from tqdm import tqdm

    from dechoi_ros.data.features import record_motion, window_sample
    from dechoi_ros.data.fbm_loader import load_object_mesh, load_split
    from dechoi_ros.data.records import mesh_stem
    from dechoi_ros.data.windows import window_starts
    from dechoi_ros.objects.bps import surface_points

    source = source_digest(data_dir, split)  # before reading: a file replaced meanwhile shows as a mismatch
    records = load_split(data_dir, split)
    cols: dict[str, list] = {k: [] for k in (
        "features", "bps", "yaw", "offset", "obj_rot0", "obj_scale", "betas", "rest_offsets", "trans2joint",
        "contact", "has_contact", "start", *STRING_FIELDS)}
    surfaces: dict[str, np.ndarray] = {}
    for rec in tqdm(records, desc=f"windows {split}/{mode}", unit="seq", disable=not progress):
        stem = mesh_stem(rec)
        mesh = load_object_mesh(data_dir, rec)
        if stem not in surfaces:
            surfaces[stem] = surface_points(mesh)
        motion = record_motion(rec, mesh.vertices)
        for start in window_starts(len(rec["trans"]), mode):
            w = window_sample(rec, mesh, start, WINDOW, surfaces[stem], motion)
            cols["features"].append(w["features"])
            cols["bps"].append(w["bps"])
            cols["yaw"].append(w["yaw"])
            cols["offset"].append(w["offset"])
            cols["obj_rot0"].append(w["obj_rot0"])
            cols["obj_scale"].append(w["obj_scale"])
            cols["betas"].append(np.asarray(rec["betas"]).reshape(-1)[:16])
            cols["rest_offsets"].append(rec["rest_offsets"])
            cols["trans2joint"].append(np.asarray(rec["trans2joint"]).reshape(3))
            has = "contact" in w
            cols["contact"].append(w["contact"] if has else np.zeros(WINDOW, bool))
            cols["has_contact"].append(has)
            cols["start"].append(start)
            cols["text"].append(rec.get("text", ""))
            cols["obj_name"].append(rec["obj_name"])
            cols["seq_name"].append(rec["seq_name"])
            cols["obj_mesh"].append(stem)
    if not cols["features"]:
        raise DataFileError(f"{data_dir}: split {split} has no windows")
    arrays = {
        "features": np.stack(cols["features"]).astype(np.float32),
        "bps": np.stack(cols["bps"]).astype(np.float32),
        "yaw": np.asarray(cols["yaw"], np.float32),
        "offset": np.stack(cols["offset"]).astype(np.float32),
        "obj_rot0": np.stack(cols["obj_rot0"]).astype(np.float32),
        "obj_scale": np.asarray(cols["obj_scale"], np.float32),
        "betas": np.stack(cols["betas"]).astype(np.float32),
        "rest_offsets": np.stack(cols["rest_offsets"]).astype(np.float32),
        "trans2joint": np.stack(cols["trans2joint"]).astype(np.float32),
        "contact": np.stack(cols["contact"]).astype(bool),
        "has_contact": np.asarray(cols["has_contact"], bool),
        "start": np.asarray(cols["start"], np.int32),
        "version": np.asarray(CACHE_VERSION),
    }
    for key in STRING_FIELDS:
        arrays[key] = np.asarray(cols[key], dtype=str)
    arrays["source"] = np.asarray(source)
    from dechoi_ros.io_safety import atomic_savez

    return atomic_savez(cache_path(data_dir, split, mode), **arrays)


def source_digest(data_dir: str | Path, split: str) -> str:
    """The sha256 of a split file: what its derived files are tied to."""
    from dechoi_ros.data.fbm_loader import split_path
    from dechoi_ros.io_safety import file_digest

    path = split_path(data_dir, split)
    if not path.is_file():
        raise DataFileError(f"{path}: data file not found")
    return file_digest(path)


def _read_cache(path: Path) -> dict:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except Exception as err:  # truncated zip (BadZipFile, EOFError), object arrays, not an npz at all
        raise DataFileError(f"{path}: unreadable window cache ({type(err).__name__}: {err}); "
                            f"delete it or run 'dechoi data cache'") from None


def load_window_cache(data_dir: str | Path, split: str, mode: str, build: bool = True) -> dict:
    """A split's window cache; (re)built when missing or made from other data (``build``), else refused."""
    path = cache_path(data_dir, split, mode)
    source = source_digest(data_dir, split)
    if not path.exists():
        if not build:
            raise DataFileError(f"{path}: window cache not found (run 'dechoi data cache {data_dir}')")
        build_window_cache(data_dir, split, mode)
    cache = _read_cache(path)
    if int(cache.get("version", -1)) != CACHE_VERSION:
        raise DataFileError(f"{path}: window cache version {cache.get('version')} != {CACHE_VERSION}; rebuild it")
    if str(cache.get("source", "")) != source:
        if not build:
            raise DataFileError(f"{path}: window cache was made from other data than {split}'s file now "
                                f"(run 'dechoi data cache {data_dir}')")
        build_window_cache(data_dir, split, mode)
        cache = _read_cache(path)
    cache.pop("source", None)
    return cache


def compute_stats(data_dir: str | Path) -> Normalizer:
    """Min-max statistics of the training stride windows, saved beside the data (tied to the train split)."""
    source = source_digest(data_dir, "train")
    cache = load_window_cache(data_dir, "train", "stride")
    norm = Normalizer.fit(cache["features"])
    norm.save(Path(data_dir) / STATS_FILE, source=source)
    return norm


def load_stats(data_dir: str | Path, build: bool = True) -> Normalizer:
    """The folder's statistics; recomputed when missing or made from another train split (``build``)."""
    path = Path(data_dir) / STATS_FILE
    if not path.exists() and build:
        return compute_stats(data_dir)
    norm = Normalizer.load(path)
    from dechoi_ros.data.fbm_loader import split_path

    if split_path(data_dir, "train").is_file() and norm.source != source_digest(data_dir, "train"):
        if not build:
            raise DataFileError(f"{path}: statistics were computed from other data than the train split now "
                                f"(run 'dechoi data cache {data_dir}')")
        return compute_stats(data_dir)
    return norm


def build_all_caches(data_dir: str | Path) -> list[Path]:
    """Every cache a trainer and evaluator need, plus the statistics."""
    from dechoi_ros.data.fbm_loader import split_path

    paths = []
    for split, modes in (("train", ("stride",)), ("test", ("stride", "first"))):
        if split_path(data_dir, split).exists():
            for mode in modes:
                paths.append(build_window_cache(data_dir, split, mode))
    if split_path(data_dir, "train").exists():
        compute_stats(data_dir)
        paths.append(Path(data_dir) / STATS_FILE)
    return paths


def _torch_dataset_base():
    from torch.utils.data import Dataset

    return Dataset


class WindowDataset(_torch_dataset_base()):
    """120-frame windows as normalised tensors.

    Items: ``features`` (120, 216) float (positions in [-1, 1] by the training
    statistics), ``bps`` (1024, 3), ``text``, ``obj_name``, ``seq_name``,
    ``obj_mesh``, ``betas`` (16,), ``rest_offsets`` (24, 3), ``trans2joint`` (3,),
    the canonical transform ``yaw`` and ``offset`` (2,) (world = Rz(-yaw) canonical
    + offset), ``obj_rot0`` (3, 3) (first-frame object rotation, canonical),
    ``obj_scale``, ``start`` and ``contact`` (120,) with ``has_contact``.
    """

    def __init__(self, data_dir: str | Path, split: str = "train", mode: str = "stride",
                 stats: Normalizer | str | Path | None = None) -> None:
        import torch

        self.data_dir = Path(data_dir)
        self.split, self.mode = split, mode
        self.cache = load_window_cache(self.data_dir, split, mode)
        if stats is None:
            stats = load_stats(self.data_dir)
        elif not isinstance(stats, Normalizer):
            stats = Normalizer.load(stats)
        self.stats = stats
        self.features = torch.from_numpy(stats.normalize(self.cache["features"]).astype(np.float32))
        self.bps = torch.from_numpy(self.cache["bps"])

    def __len__(self) -> int:
        return len(self.features)

    def __getitem__(self, i: int) -> dict:
        import torch

        c = self.cache
        return {
            "features": self.features[i],
            "bps": self.bps[i],
            "text": str(c["text"][i]),
            "obj_name": str(c["obj_name"][i]),
            "seq_name": str(c["seq_name"][i]),
            "obj_mesh": str(c["obj_mesh"][i]),
            "betas": torch.from_numpy(c["betas"][i]),
            "rest_offsets": torch.from_numpy(c["rest_offsets"][i]),
            "trans2joint": torch.from_numpy(c["trans2joint"][i]),
            "yaw": float(c["yaw"][i]),
            "offset": torch.from_numpy(c["offset"][i]),
            "obj_rot0": torch.from_numpy(c["obj_rot0"][i]),
            "obj_scale": float(c["obj_scale"][i]),
            "start": int(c["start"][i]),
            "contact": torch.from_numpy(c["contact"][i]),
            "has_contact": bool(c["has_contact"][i]),
        }
