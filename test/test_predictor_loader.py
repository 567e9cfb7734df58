"""ETH/UCY windows: Social-GAN protocol (8 + 12 frames, stride 1, peds present in all 20 frames)."""

import numpy as np
import pytest

from dechoi_ros.errors import DataFileError
from dechoi_ros.planning.predictor import eth_ucy
from dechoi_ros.settings import eth_ucy_root


def _write(path, rows):
    with open(path, "w") as f:
        for fr, ped, x, y in rows:
            f.write(f"{fr}\t{ped}\t{x}\t{y}\n")


@pytest.fixture()
def tiny(tmp_path, monkeypatch):
    monkeypatch.setenv("DECHOI_CACHE", str(tmp_path / "cache"))
    rows = []
    for k in range(25):  # ped 1 in all 25 annotated frames (frames 0, 10, ..., 240)
        rows.append((k * 10, 1, 0.1 * k, 0.0))
    for k in range(20):  # ped 2 in the first 20 frames only
        rows.append((k * 10, 2, 0.0, 0.2 * k))
    for k in range(25):  # ped 3 misses frame 120 (rank 12)
        if k != 12:
            rows.append((k * 10, 3, 1.0, 0.3 * k))
    folder = tmp_path / "split" / "train"
    folder.mkdir(parents=True)
    _write(folder / "a.txt", rows)
    return folder


def test_window_counts(tiny):
    data = eth_ucy.read_trajectory_file(tiny / "a.txt")
    wins = eth_ucy.file_windows(data)
    assert len(wins) == 6  # 25 - 20 + 1 starts, each with ped 1
    assert [len(w) for w in wins] == [2, 1, 1, 1, 1, 1]  # ped 2 fits only the first; ped 3 never
    np.testing.assert_allclose(wins[0][0, :, 0], 0.1 * np.arange(20), atol=1e-6)
    assert len(eth_ucy.file_windows(data, min_peds=2)) == 1
    assert len(eth_ucy.file_windows(data, skip=2)) == 3


def test_load_windows_tensors_and_cache(tiny):
    ws = eth_ucy.load_windows(tiny, progress=False)
    assert len(ws) == 6 and ws.abs.shape == (7, 20, 2) and ws.rel.shape == (7, 20, 2)
    np.testing.assert_allclose(ws.rel[:, 0], 0)
    np.testing.assert_allclose(ws.rel[0, 1:], [[0.1, 0.0]] * 19, atol=1e-6)
    a, r, g = ws.window(0)
    assert a.shape == (2, 20, 2) and g.shape == (8, 2, 2)
    cached = list((tiny.parents[1] / "cache" / "eth_ucy").glob("*.npz"))
    assert len(cached) == 1
    again = eth_ucy.load_windows(tiny, progress=False)
    np.testing.assert_array_equal(again.graphs, ws.graphs)


def test_bad_file_raises(tmp_path):
    p = tmp_path / "bad.txt"
    p.write_text("1 2 3\n4 5 6\n")
    with pytest.raises(DataFileError, match="bad.txt"):
        eth_ucy.read_trajectory_file(p)
    with pytest.raises(DataFileError, match="unknown ETH/UCY split"):
        eth_ucy.split_folder("nowhere", "test")


@pytest.mark.skipif(not (eth_ucy_root() / "eth" / "test").is_dir(),
                    reason=f"ETH/UCY data not found at {eth_ucy_root()} (set DECHOI_ETH_UCY)")
def test_real_eth_test_split():
    ws = eth_ucy.build_windows(eth_ucy.folder_files(eth_ucy_root() / "eth" / "test"), min_peds=2)
    # the reference protocol's ETH test set: 70 windows of 2 or more pedestrians
    assert len(ws) == 70
    assert (ws.sizes() >= 2).all()
