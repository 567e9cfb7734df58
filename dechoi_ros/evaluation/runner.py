"""Build a results table: generate each row's motions, score them on body-model output, write files.

Per row and window, the predicted and ground-truth features go through the body
model and the object geometry (:mod:`dechoi_ros.evaluation.geometry`) and then
:func:`dechoi_ros.metrics.evaluate_sequence`; the evaluator embeds the body-model
joints of all windows for R-precision, FID (against the ground truth) and DIV.
A row whose model is missing is kept, empty, with the reason in the notes.
"""
from __future__ import annotations

import json
import math
import platform
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dechoi_ros.errors import DechoiError
from dechoi_ros.evaluation.methods import METHODS, Generators, generate
from dechoi_ros.evaluation.options import load_options
from dechoi_ros.evaluation.testset import TestWindows


@dataclass
class TableConfig:
    """Options of ``dechoi eval table1|table2`` (YAML: config/eval_table1.yaml, config/eval_table2.yaml)."""

    name: str = "table1"
    title: str = "Table 1: synthetic test subjects (first window of each test sequence)"
    data_dir: str = ""
    split: str = "test"
    mode: str = "first"
    limit: int = 0                       # first N windows only (0 = all)
    methods: list[str] = field(default_factory=lambda: list(METHODS))
    checkpoints: str = ""                # folder with tg.pt and ag.pt ("" = shipped dechoi_ros/assets/checkpoints)
    tg: str = ""                         # explicit TG weights (overrides checkpoints/tg.pt), e.g. runs/tg/ema.pt
    ag: str = ""
    chois: str = ""                      # CHOIS-style weights (a 216-channel generator)
    evaluator: str = ""                  # "" = shipped evaluator
    body_model: str = ""                 # "" = $DECHOI_SMPLX_MODEL or the mannequin
    sampler: str = "dpm"
    steps: int | None = None
    seeds: list[int] = field(default_factory=lambda: [0])
    batch_size: int = 32
    out_dir: str = "docs/results"

    @classmethod
    def from_yaml(cls, path: str | Path | None, **overrides: Any) -> "TableConfig":
        data = load_options(cls, path, overrides, "evaluation")
        cfg = cls(**data)
        bad = [m for m in cfg.methods if m not in METHODS]
        if bad:
            raise DechoiError(f"{path}: unknown method(s) {', '.join(bad)}; choose from {', '.join(METHODS)}")
        return cfg


@dataclass
class TableResult:
    rows: list                     # Table1Row, in config order
    notes: list[str]
    per_sequence: dict[str, list[dict[str, float]]]
    timings: dict[str, dict[str, float]]
    info: dict[str, Any]
    paths: dict[str, str] = field(default_factory=dict)


def load_generators(cfg: TableConfig, text_encoder=None) -> tuple[Generators, dict[str, str], dict[str, str]]:
    """The pipeline and CHOIS-style generator the config names, what was loaded and why anything was not."""
    from dechoi_ros.models.pipeline import (
        CHECKPOINT_DIR,
        DecHOIPipeline,
        load_generator,
    )

    loaded: dict[str, str] = {}
    missing: dict[str, str] = {}
    pipe = None
    base = Path(cfg.checkpoints) if cfg.checkpoints else CHECKPOINT_DIR
    tg_path = Path(cfg.tg) if cfg.tg else base / "tg.pt"
    ag_path = Path(cfg.ag) if cfg.ag else base / "ag.pt"
    if tg_path.is_file() and ag_path.is_file():
        tg, tg_meta = load_generator(tg_path)
        ag, ag_meta = load_generator(ag_path)
        if text_encoder is None:
            from dechoi_ros.text import get_text_encoder

            text_encoder = get_text_encoder(ag_meta.get("train_config", {}).get("text_encoder", "minilm"))
        pipe = DecHOIPipeline(tg, ag, text_encoder, {"tg": tg_meta, "ag": ag_meta})
        for key, path, meta in (("tg", tg_path, tg_meta), ("ag", ag_path, ag_meta)):
            loaded[key] = f"{path} (step {meta.get('step', '?')}, {float(meta.get('wall_s', 0)) / 60:.0f} min)"
    else:
        missing["dechoi"] = f"no DecHOI weights at {tg_path} and {ag_path}"
    chois = None
    chois_path = Path(cfg.chois) if cfg.chois else base / "chois.pt"
    if chois_path.is_file():
        chois, meta = load_generator(chois_path)
        loaded["chois"] = f"{chois_path} (step {meta.get('step', '?')})"
    else:
        missing["chois"] = (f"no CHOIS-style weights at {chois_path}: train them with "
                            "`dechoi train chois --config config/train_chois.yaml` and export the run")
    return Generators(pipe, chois, text_encoder), loaded, missing


def _evaluate_windows(pred: np.ndarray, windows: TestWindows, body, hand_index, progress=None) -> tuple[list, np.ndarray]:
    """Per-window metrics and body-model joints (N, T, 24, 3) of predicted features (N, T, 216) metres."""
    from dechoi_ros.evaluation.geometry import object_geometry, sequence_arrays
    from dechoi_ros.metrics import evaluate_sequence

    results, joints = [], np.empty((len(windows), pred.shape[1], 24, 3), np.float32)
    for i in range(len(windows)):
        geo = object_geometry(windows.obj_mesh[i], windows.data_dir)
        meta = windows.meta(i)
        p = sequence_arrays(pred[i], meta, geo, body, with_vertices=True)
        g = sequence_arrays(windows.features[i], meta, geo, body, with_vertices=False)
        results.append(evaluate_sequence(p, g, geo.sdf.query, hand_index, sdf_bounds=geo.bounds))
        joints[i] = p["joints"]
        if progress is not None:
            progress(1)
    return results, joints


def run_table(cfg: TableConfig, windows: TestWindows | None = None, gens: Generators | None = None,
              evaluator=None, progress: bool = True, write: bool = True) -> TableResult:
    """Compute every row of ``cfg`` and (``write``) save Markdown, CSV, JSON and bar plots under ``cfg.out_dir``."""
    import torch
    from tqdm import tqdm

    from dechoi_ros.body.body_model import BodyModel
    from dechoi_ros.evaluation.embed import embed_motions, embed_texts
    from dechoi_ros.evaluation.sanity import mean_r_precision
    from dechoi_ros.evaluation.skinning import SparseSkinning
    from dechoi_ros.metrics import Table1Row, diversity, fid
    from dechoi_ros.models.evaluator import EVALUATOR_PATH, load_evaluator

    started = time.time()
    torch.set_num_threads(1)
    if windows is None:
        if not cfg.data_dir:
            raise DechoiError(f"{cfg.name}: no data folder (pass --data DIR)")
        windows = TestWindows.from_data_dir(cfg.data_dir, cfg.split, cfg.mode)
    if cfg.limit:
        windows = windows.subset(range(min(cfg.limit, len(windows))))
    loaded, missing = {}, {}
    if gens is None:
        gens, loaded, missing = load_generators(cfg)
    if evaluator is None:
        evaluator, ev_meta = load_evaluator(cfg.evaluator or None)
        loaded["evaluator"] = f"{cfg.evaluator or EVALUATOR_PATH} (step {ev_meta.get('best', {}).get('step', '?')})"
    body_model = BodyModel.load(cfg.body_model or None)
    body = SparseSkinning(body_model)
    hand_index = body_model.vertex_sets["hands"]
    text_emb = embed_texts(evaluator, windows.text)  # the evaluator reads MiniLM, whatever the generators use

    rows, notes, per_seq, timings = [], [], {}, {}
    gt_emb = None
    total = sum(len(windows) * (1 if m == "gt" else len(cfg.seeds)) for m in set(cfg.methods) | {"gt"}
                if gens.missing_reason(m) is None)
    bar = tqdm(total=2 * total, desc=cfg.name, unit="window", disable=not progress)
    for method in ["gt"] + [m for m in cfg.methods if m != "gt"]:
        label = METHODS[method]
        reason = gens.missing_reason(method)
        if reason:
            reason = missing.get(method, missing.get("dechoi") if method in ("linear", "oracle") else None) or reason
            if method in cfg.methods:
                rows.append(Table1Row(method=label))
                notes.append(f"{label}: not measured - {reason}.")
            continue
        seeds = [0] if method == "gt" else list(cfg.seeds)
        seq_metrics, r_prec, fids, divs = [], [], [], []
        t_gen = t_eval = 0.0
        for seed in seeds:
            t0 = time.time()
            pred = generate(method, gens, windows.features, windows.bps, windows.text, cfg.sampler, cfg.steps,
                            seed, cfg.batch_size, progress=bar.update)
            t1 = time.time()
            res, joints = _evaluate_windows(pred, windows, body, hand_index, progress=bar.update)
            emb = embed_motions(evaluator, joints)
            if method == "gt":
                gt_emb = emb
            t_eval += time.time() - t1
            t_gen += t1 - t0
            seq_metrics += res
            r_prec.append(mean_r_precision(text_emb, emb))
            fids.append(max(0.0, fid(gt_emb, emb)))  # >= 0 by definition; clip round-off of fid(x, x)
            divs.append(diversity(emb))
        per_seq[method] = seq_metrics
        timings[method] = {"generate_s": round(t_gen, 1), "metrics_s": round(t_eval, 1), "seeds": len(seeds)}
        if method in cfg.methods:
            rows.append(Table1Row.from_sequences(label, seq_metrics, r_prec=float(np.mean(r_prec)),
                                                 fid=float(np.mean(fids)), div=float(np.mean(divs))))
    bar.close()
    wall = time.time() - started
    info = {
        "data": windows.source, "windows": len(windows), "methods": cfg.methods, "loaded": loaded,
        "sampler": cfg.sampler, "steps": cfg.steps, "seeds": cfg.seeds, "wall_s": round(wall, 1),
        "timings": timings, "body_model": repr(body_model), "torch_threads": torch.get_num_threads(),
        "python": platform.python_version(), "config": asdict(cfg),
    }
    notes = _describe(info) + notes
    result = TableResult(rows, notes, per_seq, timings, info)
    if write:
        result.paths = write_table(cfg, result)
    return result


def _describe(info: dict[str, Any]) -> list[str]:
    from dechoi_ros.diffusion.schedule import DEFAULT_STEPS

    steps = info["steps"] or DEFAULT_STEPS.get(info["sampler"], "?")
    lines = [f"Data: {info['data']}, {info['windows']} windows of 120 frames (30 fps).",
             f"Sampler: {info['sampler']}, {steps} steps per generator; seeds {info['seeds']} "
             "(one sample per window and seed; feature metrics averaged over seeds).",
             "Metrics on body-model output (" + info["body_model"] + "); distances in cm; R_prec top-3 in batches "
             "of 32 (mean of 10 shufflings), FID against the GT row's evaluator features, DIV over 300 pairs.",
             f"Wall time: {info['wall_s'] / 60:.1f} min in total on this machine ({info['torch_threads']} torch thread); "
             + ", ".join(f"{m}: generate {t['generate_s']:.0f} s + metrics {t['metrics_s']:.0f} s"
                         for m, t in info["timings"].items()) + "."]
    for key, value in info["loaded"].items():
        lines.append(f"Weights {key}: {value}.")
    return lines


def write_table(cfg: TableConfig, result: TableResult) -> dict[str, str]:
    """Markdown, CSV, JSON (per-sequence metrics and run info) and the bar plot."""
    from dechoi_ros.evaluation.plots import bar_plot
    from dechoi_ros.metrics import write_csv, write_markdown

    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = write_markdown(result.rows, out / f"{cfg.name}.md", cfg.title, result.notes)
    csv = write_csv(result.rows, out / f"{cfg.name}.csv")
    js = out / f"{cfg.name}_run.json"

    def clean(v):
        return None if isinstance(v, float) and math.isnan(v) else v

    js.write_text(json.dumps({"info": result.info, "notes": result.notes,
                              "per_sequence": {m: [{k: clean(v) for k, v in s.items()} for s in seqs]
                                               for m, seqs in result.per_sequence.items()}}, indent=1))
    png = bar_plot(result.rows, out / f"{cfg.name}_bars.png", cfg.title)
    return {"markdown": str(md), "csv": str(csv), "json": str(js), "plot": str(png)}
