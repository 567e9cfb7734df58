"""The evaluator's model card: how it was trained and the sanity figures of the shipped weights."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dechoi_ros.evaluation.train_evaluator import EvaluatorTrainConfig
from dechoi_ros.settings import repo_relative, repo_relative_text


def _fmt(v: Any) -> str:
    return f"{v:.4f}" if isinstance(v, float) else str(v)


def write_model_card(cfg: EvaluatorTrainConfig, summary: dict[str, Any], sanity: dict[str, Any] | None = None) -> Path:
    """Write ``MODEL_CARD.md`` beside the weights; computes the sanity figures on the test split if not given."""
    from dechoi_ros.evaluation.sanity import evaluator_sanity
    from dechoi_ros.evaluation.windows import EvaluatorWindows
    from dechoi_ros.models.evaluator import load_evaluator

    model, meta = load_evaluator(cfg.out)
    if sanity is None:
        from dechoi_ros.evaluation.train_evaluator import data_dirs

        test = EvaluatorWindows.concat([EvaluatorWindows.from_data_dir(d, "test", "first") for d in data_dirs(cfg)])
        sanity = evaluator_sanity(model, test)
    params = sum(p.numel() for p in model.parameters())
    hist = summary.get("history", [])
    table = ["| step | loss (running) | val R_prec | temperature | minutes |", "|---:|---:|---:|---:|---:|"]
    table += [f"| {h['step']} | {h['loss']:.4f} | {h['val_r_precision']:.3f} | {h['temperature']:.4f} | {h['minutes']} |"
              for h in hist]
    sanity_lines = [f"| {k} | {_fmt(v)} |" for k, v in sanity.items()]
    warm = (f"\n- warm start: from `{repo_relative(cfg.init_from)}` (its config and input statistics kept)"
            if cfg.init_from else "")
    text = f"""# Motion-text evaluator (R_prec, FID, DIV) - dechoi_ros shipped weights

- file: `{Path(cfg.out).name}` (`dechoi_ros.models.evaluator.load_evaluator()`; `torch.load(weights_only=True)`),
  {params / 1e3:.0f} k parameters, fp32
- model: motion encoder over the 24 global joint positions (root-relative joints, root trajectory, joint
  velocities; standardised) -> 2 strided 1D convolutions (120 -> 30 steps) -> bidirectional GRU -> MLP;
  text head over frozen MiniLM (all-MiniLM-L6-v2) token states (attention pooling) + pooled vector -> MLP;
  both L2-normalised, {model.config.embed_dim}-d. Config: `{json.dumps(model.config.to_dict())}`
- loss: symmetric multi-positive InfoNCE (learned temperature); pairs whose instructions are the same
  action on the same object (same template or a paraphrase of it) are positives, not false negatives
- data: `{repo_relative_text(str(summary['data_dir']))}`, training subjects except {cfg.val_subjects} ({summary['train_windows']} stride-30
  windows), validation on subject(s) {cfg.val_subjects} ({summary['val_windows']} windows);
  {summary['distinct_texts']} distinct instructions in {summary['groups']} groups; test subjects never seen
- optimisation: AdamW lr {cfg.lr} (warm-up + cosine), weight decay {cfg.weight_decay}, batch {cfg.batch_size},
  joint jitter {cfg.noise_std} m, seed {cfg.seed}, {cfg.num_threads} torch thread(s)
- run: {summary['steps_run']} steps in {summary['wall_minutes']} min (shared 2-core CPU); shipped weights = best
  validation R-precision, step {summary['best']['step']} (val R_prec {_fmt(summary['best']['val_r_precision'])})
- command: `{repo_relative_text(str(summary.get('command') or summary.get('argv')))}`{warm}

## Sanity figures of the shipped weights (test subjects, first window of each test sequence)

| figure | value |
|---|---:|
{chr(10).join(sanity_lines)}

R-precision is top-3 in shuffled batches of 32 (mean of 10 shufflings; chance 3/32). FID half-vs-half is
between two random halves of the real test windows (mean of 10 splits); half-vs-time-shuffled-half is one
half against the other half with its frames permuted in time (same sample sizes); real-vs-time-shuffled
compares all real windows with all of them time-permuted. Features are unit vectors (DIV <= 2).

## Training log

{chr(10).join(table)}
"""
    path = Path(cfg.out).with_name("MODEL_CARD.md")
    path.write_text(text, encoding="utf-8")
    return path
