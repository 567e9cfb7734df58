"""The synthetic dataset: sample sequence specs, generate them in parallel with checks, write FBM files.

Determinism: every sequence's spec and motion come from ``(seed, index)``
(and the retry number), never from worker order, so any number of workers
gives byte-identical records.
"""
from __future__ import annotations

import json
import os
import time
from collections import Counter, defaultdict
from dataclasses import asdict
from pathlib import Path

import numpy as np

from dechoi_ros.data.synthetic.compose import SequenceSpec, generate_sequence, object_mesh
from dechoi_ros.data.synthetic.families import FAMILY_BY_NAME, instruction, sample_family, sample_object
from dechoi_ros.data.synthetic.subjects import NUM_SUBJECTS, TEST_SUBJECT_IDS
from dechoi_ros.errors import DechoiError

#: Training variations per object (the mesh pool written to captured_objects).
VARIANTS_PER_OBJECT = 12
MAX_ATTEMPTS = 8
GENERATOR_VERSION = "synth-2"


def _reason(failure: str) -> str:
    """The check name of one failure message (``acceleration=...`` -> ``acceleration``)."""
    if failure.startswith("error"):
        return "too_long" if "exceeds" in failure else "error"
    return failure.split("=")[0]


def sample_specs(n: int, seed: int, style: str = "train", subjects: tuple[int, ...] | None = None,
                 families: tuple[str, ...] | None = None) -> list[SequenceSpec]:
    """``n`` sequence specs: family by the real proportions, a compatible object, a subject, a phrasing."""
    if style not in ("train", "unseen"):
        raise DechoiError(f"unknown object style {style!r} (train or unseen)")
    if subjects is None:
        subjects = TEST_SUBJECT_IDS if style == "unseen" else tuple(range(1, NUM_SUBJECTS + 1))
    rng = np.random.default_rng([int(seed), 0x5EC5])
    takes: dict[tuple, int] = defaultdict(int)
    specs = []
    for i in range(n):
        if families:
            fam = FAMILY_BY_NAME[families[i % len(families)]]
            rng.random()
        else:
            fam = sample_family(rng)
        obj = sample_object(fam, rng)
        subject = int(subjects[int(rng.integers(len(subjects)))])
        variant = int(rng.integers(VARIANTS_PER_OBJECT))
        text = instruction(fam, obj, rng)
        take = takes[(subject, obj)]
        takes[(subject, obj)] += 1
        specs.append(SequenceSpec(index=i, seq_name=f"sub{subject}_{obj}_{take:03d}", subject=subject,
                                  family=fam.name, obj_name=obj, style=style, variation_seed=variant,
                                  text=text, motion_seed=(int(seed), i)))
    return specs


def generate_checked(spec: SequenceSpec, max_attempts: int = MAX_ATTEMPTS, keep_joints: bool = False) -> dict:
    """Generate a sequence, check it, regenerate on failure; returns a summary dict with the record."""
    from dechoi_ros.data.synthetic.checks import check_sequence
    from dechoi_ros.data.synthetic.subjects import subject_body

    body = subject_body(spec.subject)
    mesh = object_mesh(spec)
    failures = []
    for attempt in range(max_attempts):
        try:
            gen = generate_sequence(spec, attempt)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as err:
            failures.append(f"attempt {attempt}: error {err}")
            continue
        res = check_sequence(gen.record, mesh, joints=gen.joints, foot_heights=(body.ankle_height, body.toe_height),
                             fast_fail=True)
        if res.ok:
            out = {"record": gen.record, "attempts": attempt + 1, "failures": failures, "metrics": res.metrics,
                   "index": spec.index}
            if keep_joints:
                out["joints"] = gen.joints
            return out
        failures.append(f"attempt {attempt}: " + "; ".join(res.failures))
    return {"record": None, "attempts": max_attempts, "failures": failures, "metrics": {}, "index": spec.index}


def _worker_init() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass


def _run_one(spec: SequenceSpec) -> dict:
    return generate_checked(spec)


def generate_records(specs: list[SequenceSpec], workers: int = 1, progress: bool = True,
                     target: int | None = None) -> list[dict]:
    """Generate specs in spec order with ``workers`` processes.

    With ``target``, stop once that many sequences passed the checks (the first
    ``target`` successes in index order, so the result does not depend on workers).
    """
    from tqdm import tqdm

    goal = target or len(specs)
    bar = tqdm(total=goal, desc="synth", unit="seq", disable=not progress)
    results, written = [], 0

    def take(res: dict) -> bool:
        nonlocal written
        results.append(res)
        if res["record"] is not None:
            written += 1
            bar.update()
        return target is not None and written >= target

    if workers <= 1:
        _worker_init()
        for spec in specs:
            if take(_run_one(spec)):
                break
    else:
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        with ctx.Pool(workers, initializer=_worker_init) as pool:
            for res in pool.imap(_run_one, specs, chunksize=2):
                if take(res):
                    pool.terminate()
                    break
    bar.close()
    return results


def synthesize_dataset(out_dir: str | Path, n: int, seed: int, workers: int = 1, style: str = "train",
                       progress: bool = True, families: tuple[str, ...] | None = None,
                       subjects: tuple[int, ...] | None = None) -> dict:
    """Generate ``n`` checked sequences into ``out_dir`` in the FullBodyManipulation layout; returns the report."""
    from dechoi_ros.data.fbm_loader import write_dataset

    out_dir = Path(out_dir)
    t0 = time.time()
    # A few spare specs replace the sequences that fail their checks, so n are written.
    spare = 0 if families else int(np.ceil(0.15 * n)) + 2
    specs = sample_specs(n + spare, seed, style, subjects=subjects, families=families)
    results = generate_records(specs, workers, progress, target=None if families else n)
    records = [r["record"] for r in results if r["record"] is not None]
    dropped = [specs[r["index"]].seq_name for r in results if r["record"] is None]
    specs = specs[:len(results)]
    by_stem = {}
    for spec, r in zip(specs, results):
        if r["record"] is not None:
            by_stem[spec.mesh_stem] = spec
    meshes = {stem: object_mesh(spec) for stem, spec in sorted(by_stem.items())}
    paths = write_dataset(out_dir, records, meshes)
    wall = time.time() - t0
    regenerated = sum(1 for r in results if r["attempts"] > 1 and r["record"] is not None)
    failed_attempts = sum(len(r["failures"]) for r in results)
    reasons = Counter(_reason(part) for r in results for f in r["failures"] if ": " in f
                      for part in f.split(": ", 1)[1].split("; "))
    metrics = defaultdict(list)
    for r in results:
        for k, v in r["metrics"].items():
            metrics[k].append(v)
    report = {
        "generator": GENERATOR_VERSION,
        "seed": seed,
        "style": style,
        "requested": n,
        "written": len(records),
        "dropped": dropped,
        "regenerated_sequences": regenerated,
        "failed_attempts": failed_attempts,
        "failure_reasons": dict(reasons),
        "families": dict(Counter(r["family"] for r in records)),
        "objects": dict(Counter(r["obj_name"] for r in records)),
        "splits": {k: str(v) for k, v in paths.items()},
        "frames_total": int(sum(len(r["trans"]) for r in records)),
        "workers": workers,
        "wall_seconds": round(wall, 1),
        "metrics_mean": {k: float(np.mean(v)) for k, v in metrics.items()},
        "metrics_max": {k: float(np.max(v)) for k, v in metrics.items()},
    }
    (out_dir / "synth_report.json").write_text(json.dumps(report, indent=1))
    (out_dir / "synth_specs.json").write_text(json.dumps([asdict(s) for s in specs]))
    return report
