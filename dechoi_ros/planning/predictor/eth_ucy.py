"""ETH/UCY trajectory windows following the Social-GAN / Social-STGCNN protocol.

Each text file holds lines ``frame ped x y`` (tab or space separated), one
annotated frame every 0.4 s.  A window is ``obs_len + pred_len`` consecutive
annotated frames (8 + 12 = 20, stride ``skip``); only pedestrians present in
all of its frames are kept, and a window is kept when at least ``min_peds``
pedestrians remain.  (The reference code keeps a window when *more than*
``min_ped`` remain, i.e. it drops single-pedestrian windows; pass
``min_peds=2`` for that protocol.)

Windows are stored flat: ``abs`` and ``rel`` are ``(P, 20, 2)`` arrays over
all pedestrians of all windows, ``starts`` gives each window's first row.
The velocity graphs (``graph_kernel``) are built for every window once and
cached as npz under :func:`dechoi_ros.settings.cache_dir`.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dechoi_ros.errors import DataFileError
from dechoi_ros.settings import cache_dir, eth_ucy_root

OBS_LEN = 8
PRED_LEN = 12
SEQ_LEN = OBS_LEN + PRED_LEN
#: Seconds between two annotated frames.
STEP_S = 0.4
SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")
_CACHE_VERSION = "v1"


def read_trajectory_file(path: Path) -> np.ndarray:
    """Rows ``(frame, ped, x, y)`` of one annotation file, as float64."""
    try:
        data = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except (OSError, ValueError) as err:
        raise DataFileError(f"{path}: unreadable trajectory file ({err})") from err
    if data.size == 0:
        return np.zeros((0, 4))
    if data.shape[1] != 4:
        raise DataFileError(f"{path}: expected 4 columns 'frame ped x y', got {data.shape[1]}")
    return data


def file_windows(data: np.ndarray, obs_len: int = OBS_LEN, pred_len: int = PRED_LEN,
                 skip: int = 1, min_peds: int = 1) -> list[np.ndarray]:
    """Windows of one file, each ``(V, obs_len + pred_len, 2)`` absolute positions.

    Frames are indexed by their rank among the file's annotated frames (as the
    reference code does), so a gap in frame numbers does not break a window.
    """
    seq_len = obs_len + pred_len
    if len(data) == 0:
        return []
    frames = np.unique(data[:, 0])
    rank = {f: i for i, f in enumerate(frames)}
    frame_idx = np.array([rank[f] for f in data[:, 0]])
    order = np.argsort(frame_idx, kind="stable")
    data, frame_idx = data[order], frame_idx[order]
    windows: list[np.ndarray] = []
    for start in range(0, len(frames) - seq_len + 1, skip):
        lo, hi = np.searchsorted(frame_idx, [start, start + seq_len])
        rows = data[lo:hi]
        ranks = frame_idx[lo:hi] - start
        peds = []
        for ped in np.unique(rows[:, 1]):
            mine = rows[:, 1] == ped
            r = ranks[mine]
            if len(r) != seq_len or len(np.unique(r)) != seq_len:
                continue
            order = np.argsort(r)
            peds.append(rows[mine][order, 2:4])
        if len(peds) >= min_peds:
            windows.append(np.stack(peds).astype(np.float32))
    return windows


def graph_kernel(rel: np.ndarray) -> np.ndarray:
    """Normalised velocity graphs ``(T, V, V)`` for one window's displacements ``(V, T, 2)``.

    Social-STGCNN's kernel: ``A_t[i, j] = 1 / ||v_i^t - v_j^t||`` (0 on the
    diagonal and where two velocities coincide), then the renormalisation of
    Kipf & Welling, ``D^-1/2 (A + I) D^-1/2`` with ``D`` the degree of ``A + I``.
    """
    v = np.transpose(rel, (1, 0, 2)).astype(np.float64)  # (T, V, 2)
    dist = np.linalg.norm(v[:, :, None, :] - v[:, None, :, :], axis=-1)
    with np.errstate(divide="ignore"):
        a = np.where(dist > 0, 1.0 / np.where(dist > 0, dist, 1.0), 0.0)
    eye = np.eye(v.shape[1])
    a = a * (1.0 - eye) + eye
    d_inv_sqrt = 1.0 / np.sqrt(a.sum(axis=-1))
    return (d_inv_sqrt[:, :, None] * a * d_inv_sqrt[:, None, :]).astype(np.float32)


def relative(abs_pos: np.ndarray) -> np.ndarray:
    """Per-step displacements ``(..., T, 2)``; the first step's displacement is 0."""
    rel = np.zeros_like(abs_pos)
    rel[..., 1:, :] = abs_pos[..., 1:, :] - abs_pos[..., :-1, :]
    return rel


@dataclass
class WindowSet:
    """All windows of one folder, stored flat over pedestrians."""

    abs: np.ndarray  # (P, SEQ_LEN, 2) absolute positions, metres
    rel: np.ndarray  # (P, SEQ_LEN, 2) displacements
    starts: np.ndarray  # (W + 1,) row offsets: window w is rows starts[w]:starts[w+1]
    graphs: np.ndarray  # flat float32, window w's (OBS_LEN, V, V) at goffs[w]:goffs[w+1]
    goffs: np.ndarray  # (W + 1,)

    def __len__(self) -> int:
        return len(self.starts) - 1

    def sizes(self) -> np.ndarray:
        """Number of pedestrians per window."""
        return np.diff(self.starts)

    def window(self, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(abs (V,20,2), rel (V,20,2), graph (OBS_LEN,V,V))`` of window ``w``."""
        a, b = self.starts[w], self.starts[w + 1]
        v = b - a
        g = self.graphs[self.goffs[w]:self.goffs[w + 1]].reshape(-1, v, v)
        return self.abs[a:b], self.rel[a:b], g


def build_windows(files: list[Path], obs_len: int = OBS_LEN, pred_len: int = PRED_LEN,
                  skip: int = 1, min_peds: int = 1, progress: bool = False) -> WindowSet:
    """Windows and observation graphs of every file (no caching)."""
    from tqdm import tqdm

    abs_list: list[np.ndarray] = []
    for path in tqdm(files, desc="windows", disable=not progress, leave=False):
        abs_list.extend(file_windows(read_trajectory_file(path), obs_len, pred_len, skip, min_peds))
    sizes = np.array([len(w) for w in abs_list], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    seq_len = obs_len + pred_len
    abs_all = np.concatenate(abs_list) if abs_list else np.zeros((0, seq_len, 2), np.float32)
    rel_all = relative(abs_all)
    graphs = [graph_kernel(rel_all[starts[w]:starts[w + 1], :obs_len]).ravel()
              for w in tqdm(range(len(abs_list)), desc="graphs", disable=not progress, leave=False)]
    gsizes = np.array([obs_len * s * s for s in sizes], dtype=np.int64)
    goffs = np.concatenate([[0], np.cumsum(gsizes)]).astype(np.int64)
    flat = np.concatenate(graphs) if graphs else np.zeros(0, np.float32)
    return WindowSet(abs_all.astype(np.float32), rel_all.astype(np.float32), starts, flat, goffs)


def folder_files(folder: Path) -> list[Path]:
    """The annotation files of a folder, sorted; raises if there are none."""
    files = sorted(p for p in Path(folder).glob("*.txt"))
    if not files:
        raise DataFileError(f"{folder}: no *.txt trajectory files")
    return files


def load_windows(folder: Path, obs_len: int = OBS_LEN, pred_len: int = PRED_LEN, skip: int = 1,
                 min_peds: int = 1, use_cache: bool = True, progress: bool = True) -> WindowSet:
    """Windows of a folder, from the npz cache when its files and settings are unchanged."""
    files = folder_files(folder)
    key = hashlib.sha1()
    key.update(f"{_CACHE_VERSION}|{obs_len}|{pred_len}|{skip}|{min_peds}".encode())
    for f in files:
        st = f.stat()
        key.update(f"|{f.resolve()}|{st.st_size}|{st.st_mtime_ns}".encode())
    cache = cache_dir() / "eth_ucy" / f"{Path(folder).parent.name}_{Path(folder).name}_{key.hexdigest()[:12]}.npz"
    if use_cache and cache.exists():
        try:
            with np.load(cache, allow_pickle=False) as z:
                return WindowSet(z["abs"], z["rel"], z["starts"], z["graphs"], z["goffs"])
        except Exception:  # truncated (a kill mid-write of an old version) or foreign: rebuilt below
            pass
    ws = build_windows(files, obs_len, pred_len, skip, min_peds, progress)
    if use_cache:
        from dechoi_ros.io_safety import atomic_savez

        atomic_savez(cache, abs=ws.abs, rel=ws.rel, starts=ws.starts, graphs=ws.graphs, goffs=ws.goffs)
    return ws


def split_folder(split: str, part: str, root: Path | None = None) -> Path:
    """``<root>/<split>/<part>`` for a leave-one-out split and part (train, val, test)."""
    if split not in SPLITS:
        raise DataFileError(f"unknown ETH/UCY split {split!r}; expected one of {', '.join(SPLITS)}")
    folder = Path(root or eth_ucy_root()) / split / part
    if not folder.is_dir():
        raise DataFileError(f"{folder}: missing ETH/UCY folder (set $DECHOI_ETH_UCY)")
    return folder
