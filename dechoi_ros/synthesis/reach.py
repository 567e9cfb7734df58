"""How far one 120-frame window moves an object: the bound behind "goal out of reach".

:data:`MAX_GOAL_DISTANCE` is the 99th percentile of the first-to-last-frame
object-centroid xy displacement over synthetic training windows, rounded up to
10 cm. Measured with ``measure_synthetic_reach(200, seed=123)`` (200 generated
training sequences, 828 stride-30 windows, 2 CPU cores, about 2 minutes):
p50 0.78 m, p95 1.91 m, p99 2.19 m, max 2.74 m. A goal farther than that is
outside what the generators learned for one window; a long-sequence plan
(DynaPlan sub-goals) should split it.
"""
from __future__ import annotations

import numpy as np

MAX_GOAL_DISTANCE = 2.2


def measure_goal_reach(object_centroids: np.ndarray, percentile: float = 99.0) -> float:
    """Percentile (metres) of the first-to-last-frame object xy displacement over windows ``(N, T, 3)``."""
    c = np.asarray(object_centroids, dtype=np.float64)
    return float(np.percentile(np.linalg.norm(c[:, -1, :2] - c[:, 0, :2], axis=-1), percentile))


def measure_synthetic_reach(num_sequences: int = 200, seed: int = 123) -> dict[str, float]:
    """Generate training sequences and return displacement percentiles of their stride windows."""
    from dechoi_ros.data.features import record_motion
    from dechoi_ros.data.synthetic.compose import object_mesh
    from dechoi_ros.data.synthetic.generate import generate_checked, sample_specs
    from dechoi_ros.data.windows import take_window, window_starts

    windows = []
    for spec in sample_specs(num_sequences, seed=seed):
        record = generate_checked(spec)["record"]
        if record is None:
            continue
        centroids = record_motion(record, object_mesh(spec).vertices)["obj_centroid"]
        windows.extend(take_window(centroids, s) for s in window_starts(len(centroids), "stride"))
    w = np.stack(windows)
    return {"windows": float(len(w)), **{f"p{p}": measure_goal_reach(w, p) for p in (50, 95, 99, 100)}}
