"""Write the small test fixtures from a generated dataset (run once when the data changes).

    python -m dechoi_ros.evaluation.fixtures --data DIR [--out test/data]

* ``evaluator_test_windows.npz``: joints and instructions of the first window of
  up to 36 test sequences (evenly spread over the split), for the evaluator's sanity tests.
* ``eval_test_windows.npz``: 4 full test windows in which the ground truth has
  hand-object contact, for the table-runner test.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dechoi_ros.settings import REPO_DIR

FIXTURE_DIR = REPO_DIR / "test" / "data"
EVALUATOR_FIXTURE = "evaluator_test_windows.npz"
RUNNER_FIXTURE = "eval_test_windows.npz"


def write_fixtures(data_dir: str | Path, out_dir: str | Path = FIXTURE_DIR, evaluator_windows: int = 36,
                   runner_windows: int = 4) -> list[Path]:
    from dechoi_ros.data.dataset import load_window_cache
    from dechoi_ros.evaluation.testset import TestWindows
    from dechoi_ros.evaluation.windows import EvaluatorWindows

    out_dir = Path(out_dir)
    ev = EvaluatorWindows.from_data_dir(data_dir, "test", "first")
    pick = np.unique(np.linspace(0, len(ev) - 1, min(evaluator_windows, len(ev))).round().astype(int))
    paths = [ev.subset(pick).save_fixture(out_dir / EVALUATOR_FIXTURE)]
    cache = load_window_cache(data_dir, "test", "first")
    tw = TestWindows.from_data_dir(data_dir, "test", "first")
    contact = cache["contact"].mean(axis=1)
    chosen, families = [], set()
    for i in np.argsort(-contact):  # windows with much contact, different objects first
        if contact[i] < 0.2 or tw.obj_mesh[i].split("_")[0] in families:
            continue
        chosen.append(int(i))
        families.add(tw.obj_mesh[i].split("_")[0])
        if len(chosen) == runner_windows:
            break
    paths.append(tw.subset(sorted(chosen)).save_fixture(out_dir / RUNNER_FIXTURE))
    return paths


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--out", default=str(FIXTURE_DIR))
    args = parser.parse_args()
    for path in write_fixtures(args.data, args.out):
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KB)")


if __name__ == "__main__":
    main()
