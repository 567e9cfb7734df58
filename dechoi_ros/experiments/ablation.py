"""Ablation tables on equal training budgets, one command each (``dechoi eval ablation TABLE``).

A table is a list of rows; a row is a training recipe for each network it trains (the others are the shipped
weights) plus how it is scored:

* ``table5`` (paper Table 5): the AG fine-tuned from the shipped AG with the shipped TG for the paths: token text
  (``text_mode: token``), token + adversarial, cross-attention, and the full DecHOI (cross + adversarial), the
  adversarial weight by the adaptive rule.
* ``table7``: cross + adversarial with a fixed lambda_G of :data:`FIXED_LAMBDAS` and the adaptive rule (that row is
  table5's full row: one run).

  The budget of both (the default, a budget where the discriminator learns): every row gets the same
  :data:`FINETUNE_STEPS` AG updates x batch :data:`FINETUNE_BATCH`. A non-adversarial row trains with
  config/train_ag_finetune.yaml (:data:`FINETUNE_CONFIG`: lr 1e-4, 100 warm-up steps) for those steps; an
  adversarial row with config/train_ag_adv.yaml (:data:`ADVERSARIAL_CONFIG`: D lr 2e-4, motion inputs, the same lr
  and warm-up) for its D-only warm-up (``adv_warmup_steps``, 300: the AG frozen, D trained alone on its x0
  estimates) plus those steps, 1,200 in all. ``--steps`` counts AG updates; the adversarial rows add the D
  warm-up. (The earlier default, 150 steps at the trainer's D lr 2e-5, left D at chance.) Each adversarial row is
  also scored with its run's own ``disc.pt`` on :data:`DISC_WINDOWS` held-out test windows, real vs that row's
  AG's sampled windows, as ``dechoi eval disc-probe --trained-disc`` does (:func:`disc_accuracy`): the tables'
  "D acc" / "D AUC" columns.
* ``decoupled``: from scratch on equal budgets, the CHOIS-style single network for N steps against the TG for N/2
  and the AG for N/2 (:data:`SCRATCH_STEPS`, batch :data:`SCRATCH_BATCH`), each scored without and with guidance.

Each recipe trains once into ``RUNS/<recipe>/`` (rows that share one, e.g. table7's adaptive row and table5's
full row, share the run). A run is resumable: re-running the command continues an unfinished run with the
trainer's resume; a finished run (``ema.pt`` at the recipe's step count) is reused and never retrained; a folder
that holds a run of another recipe is refused. Scores are kept under ``RUNS/scores/`` keyed by the weights'
digests and the scoring settings, so a re-run (or another process that scored other ``--rows``) reuses them, and
every write of a table puts in all the rows scored so far (rows not scored yet are empty, with a note).

Scoring: :func:`~dechoi_ros.evaluation.runner.run_table` on the first ``windows`` test windows, dpm with
:data:`SCORE_STEPS` steps, seed 0, foot planting off (the networks' own feet), guidance on unless the row says
otherwise (the CHOIS-style row: the AG reconstruction hook on its own x0; see
:data:`~dechoi_ros.evaluation.methods.GUIDABLE_METHODS`).
"""
from __future__ import annotations

import hashlib
import json
import math
import signal
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from dechoi_ros.errors import DechoiError
from dechoi_ros.metrics.table import COLUMNS
from dechoi_ros.settings import REPO_DIR, repo_relative, repo_relative_text

#: The tables ``dechoi eval ablation`` builds.
TABLES = ("table5", "table7", "decoupled")
#: Budget of table5 / table7 (from the shipped AG): AG updates and batch of every row.
FINETUNE_STEPS, FINETUNE_BATCH = 900, 32
#: The training configs (config/<stem>.yaml) table5 / table7 start from: non-adversarial and adversarial rows (the
#: latter add the config's D-only warm-up, adv_warmup_steps, to FINETUNE_STEPS).
FINETUNE_CONFIG, ADVERSARIAL_CONFIG = "train_ag_finetune", "train_ag_adv"
#: From-scratch budget of ``decoupled``: the single network gets N steps, the TG N/2 and the AG N - N/2; lr None =
#: the kind's training config (config/train_<kind>.yaml, 3e-4).
SCRATCH_STEPS, SCRATCH_BATCH, SCRATCH_LR = 600, 32, None
#: Linear learning-rate warm-up of the from-scratch ``decoupled`` runs, as a fraction of their steps (the same
#: schedule shape for the N-step single network and the N/2-step TG and AG); table5 / table7 keep their configs'.
WARMUP_FRACTION = 0.1
#: table7's fixed adversarial weights (the adaptive rule keeps lambda_G in [0.01, 0.05]). With a D that learns,
#: 0.005 already costs contact F1 ~0.2 (docs/results/adversarial_runs.md), so 0.01-0.05 fixed are not run.
FIXED_LAMBDAS = (0.001, 0.005)
#: Held-out test windows the adversarial rows' own D is scored on (``dechoi eval disc-probe``'s default).
DISC_WINDOWS = 333
#: Scoring: the first test windows, sampler, steps, seeds.
DEFAULT_WINDOWS, SCORE_SAMPLER, SCORE_STEPS, SCORE_SEEDS = 64, "dpm", 10, (0,)
#: The columns of the ablation tables (a subset of dechoi_ros.metrics.table.COLUMNS).
ABLATION_FIELDS = ("T_s", "T_e", "T_s_net", "T_e_net", "FS", "R_prec", "F1", "P_hand", "P_body", "MPJPE", "FID")
ABLATION_COLUMNS = tuple(c for f in ABLATION_FIELDS for c in COLUMNS if c.field == f)
#: Training options a finished or unfinished run must share with its recipe to be reused or resumed. max_steps is
#: not one: it only bounds a run (the lr is warm-up then constant), so a run below the recipe's steps resumes to
#: them and one above them is refused (:func:`run_state`).
MATCH_KEYS = ("kind", "width", "layers", "heads", "ff_mult", "dropout", "text_mode", "text_encoder", "lr",
              "warmup_steps", "batch_size", "grad_clip", "ema_decay", "loss_weights", "seed",
              "adversarial", "adv_lambda", "adv_disc_lr", "adv_points", "adv_motion", "adv_warmup_steps")
#: Options newer than some stored runs: a run that does not name one was trained with this value.
MATCH_DEFAULTS = {"adv_motion": False, "adv_warmup_steps": 0}

TITLES = {
    "table5": "Table 5 (ablation): text conditioning and contact-aware adversarial training, equal fine-tuning budget",
    "table7": "Table 7 (ablation): the adversarial weight lambda_G, fixed vs adaptive, equal fine-tuning budget",
    "decoupled": "Decoupled vs single network on equal training budgets (from scratch)",
}


@dataclass(frozen=True)
class Recipe:
    """How one network of a row is trained: ``RUNS/<name>/`` holds its run."""

    name: str
    kind: str                       # tg, ag or chois
    steps: int
    batch_size: int
    lr: float | None = None         # None: the kind's config
    text_mode: str | None = None    # None: the kind's config
    adversarial: bool = False
    adv_lambda: float = 0.0         # 0: the adaptive rule
    init_weights: str | None = None  # a shipped weights file to start from (non-strict); None: from scratch
    config: str | None = None       # the training config it starts from (config/<stem>.yaml); None: train_<kind>
    warmup_fraction: float | None = None  # lr warm-up as a fraction of steps; None: the config's warmup_steps
    d_warmup: int = 0               # adversarial: D-only steps (the AG frozen) included in ``steps``

    @property
    def config_stem(self) -> str:
        return self.config or f"train_{self.kind}"

    def describe(self) -> str:
        text = "" if self.text_mode is None else f", text {self.text_mode}"
        adv = (", no adversarial" if not self.adversarial else
               f", adversarial lambda_G {'adaptive' if not self.adv_lambda else f'{self.adv_lambda:g} fixed'}")
        start = f"from {repo_relative(self.init_weights)}" if self.init_weights else "from scratch"
        steps = (f"{self.steps} steps ({self.d_warmup} D-only + {self.steps - self.d_warmup} AG updates)"
                 if self.d_warmup else f"{self.steps} steps")
        return (f"{self.kind.upper()} {start}, {steps} x batch {self.batch_size}{text}{adv}, "
                f"config/{self.config_stem}.yaml")


@dataclass(frozen=True)
class Row:
    """One table row: the recipes of the networks it trains (None: the shipped weights) and how it is scored."""

    name: str
    label: str
    method: str                     # "dechoi" (TG + AG) or "chois" (the single network)
    tg: Recipe | None = None
    ag: Recipe | None = None
    chois: Recipe | None = None
    guidance: bool = True

    def recipes(self) -> list[Recipe]:
        return [r for r in (self.tg, self.ag, self.chois) if r is not None]


@dataclass
class AblationOptions:
    """What ``dechoi eval ablation`` was asked (see the module docstring); defaults are the constants above."""

    table: str = "table5"
    data_dir: str = ""
    runs_dir: str = "runs/ablation"
    out_dir: str = "docs/results"
    rows: list[str] | None = None       # None: every row of the table
    train: bool = True
    evaluate: bool = True
    steps: int | None = None            # table5/table7: AG updates (adversarial rows add d_warmup); decoupled: N
    d_warmup: int | None = None         # table5/table7 adversarial rows' D-only steps; None: the config's (300)
    disc_windows: int = DISC_WINDOWS    # held-out test windows of the adversarial rows' D accuracy (0: all)
    batch_size: int | None = None
    lr: float | None = None
    windows: int = DEFAULT_WINDOWS
    workers: int = 2
    threads: int = 1                    # torch threads of the trainings
    init_ag: str = ""                   # "" = the shipped AG (table5 / table7 start from it)
    tg: str = ""                        # "" = the shipped TG (table5 / table7 paths)
    evaluator: str = ""                 # "" = the shipped evaluator
    train_overrides: dict[str, Any] = field(default_factory=dict)  # TrainConfig fields for every run (tests)
    command: str | None = None
    progress: bool = True


@dataclass
class AblationResult:
    rows: list[Row]
    trained: list[str] = field(default_factory=list)   # recipes trained (or continued) now
    reused: list[str] = field(default_factory=list)    # finished runs found
    busy: list[str] = field(default_factory=list)      # runs another process holds
    stopped: list[str] = field(default_factory=list)   # runs that stopped before their budget (STOP, SIGTERM)
    scored: list[str] = field(default_factory=list)    # rows scored now
    cached: list[str] = field(default_factory=list)    # rows whose scores were found
    skipped: dict[str, str] = field(default_factory=dict)  # row -> why it has no score
    disc_scored: list[str] = field(default_factory=list)   # adversarial rows whose own D was scored now
    disc_cached: list[str] = field(default_factory=list)   # ... whose own-D scores were found
    paths: dict[str, str] = field(default_factory=dict)


# ------------------------------------------------------------------------------------------------ the tables
def _shipped(name: str) -> str:
    from dechoi_ros.models.pipeline import CHECKPOINT_DIR

    return str(CHECKPOINT_DIR / name)


def table_rows(opts: AblationOptions) -> list[Row]:
    """Every row of ``opts.table`` with its recipes (budgets from ``opts`` or the defaults)."""
    if opts.table not in TABLES:
        raise DechoiError(f"unknown ablation table {opts.table!r}; choose from {', '.join(TABLES)}")
    if opts.table in ("table5", "table7"):
        steps = opts.steps or FINETUNE_STEPS
        batch = opts.batch_size or FINETUNE_BATCH
        init = opts.init_ag or _shipped("ag.pt")
        warm = opts.d_warmup
        if warm is None:
            warm = int(_config_value(ADVERSARIAL_CONFIG, "adv_warmup_steps", 0))

        def ft(name: str, text_mode: str, adv: bool, lam: float = 0.0) -> Recipe:
            if not adv:
                return Recipe(name, "ag", steps, batch, opts.lr, text_mode, False, 0.0, init, config=FINETUNE_CONFIG)
            return Recipe(name, "ag", steps + warm, batch, opts.lr, text_mode, True, lam, init,
                          config=ADVERSARIAL_CONFIG, d_warmup=warm)

        full = ft("full", "cross", True)
        if opts.table == "table5":
            return [Row("token", "Token text, no adversarial", "dechoi", ag=ft("token", "token", False)),
                    Row("token_adv", "Token text + adversarial (adaptive lambda_G)", "dechoi",
                        ag=ft("token_adv", "token", True)),
                    Row("cross", "Cross-attention, no adversarial", "dechoi", ag=ft("cross", "cross", False)),
                    Row("full", "DecHOI: cross-attention + adversarial (adaptive lambda_G)", "dechoi", ag=full)]
        return [*(Row(f"lambda_{v:g}", f"lambda_G = {v:g} (fixed)", "dechoi", ag=ft(f"lambda_{v:g}", "cross", True, v))
                  for v in FIXED_LAMBDAS),
                Row("adaptive", "lambda_G adaptive (0.01..0.05; = Table 5 full)", "dechoi", ag=full)]
    n = opts.steps or SCRATCH_STEPS
    if n < 2:
        raise DechoiError(f"decoupled: --steps must be at least 2 (the TG and the AG get half each), got {n}")
    batch = opts.batch_size or SCRATCH_BATCH
    lr = opts.lr or SCRATCH_LR
    chois = Recipe("scratch_chois", "chois", n, batch, lr, warmup_fraction=WARMUP_FRACTION)
    tg = Recipe("scratch_tg", "tg", n // 2, batch, lr, warmup_fraction=WARMUP_FRACTION)
    ag = Recipe("scratch_ag", "ag", n - n // 2, batch, lr, warmup_fraction=WARMUP_FRACTION)
    single, split = f"{n} steps", f"TG {n // 2} + AG {n - n // 2} steps"
    return [Row("chois", f"CHOIS-style single network, {single}, no guidance", "chois", chois=chois, guidance=False),
            Row("chois_guided", f"CHOIS-style single network, {single}, guidance", "chois", chois=chois),
            Row("dechoi", f"DecHOI {split}, no guidance", "dechoi", tg=tg, ag=ag, guidance=False),
            Row("dechoi_guided", f"DecHOI {split}, guidance", "dechoi", tg=tg, ag=ag)]


def select_rows(opts: AblationOptions) -> tuple[list[Row], list[Row]]:
    """``(every row of the table, the rows --rows selects)``; an unknown row name is a one-line error."""
    rows = table_rows(opts)
    if opts.rows is None:
        return rows, rows
    names = [r.name for r in rows]
    bad = [r for r in opts.rows if r not in names]
    if bad or not opts.rows:
        raise DechoiError(f"{opts.table}: unknown row(s) {', '.join(bad) or '(none given)'}; "
                          f"choose from {', '.join(names)}")
    return rows, [r for r in rows if r.name in opts.rows]


def unique_recipes(rows: list[Row]) -> list[Recipe]:
    """The recipes of ``rows`` in order, each once (rows that share one train it once)."""
    seen: dict[str, Recipe] = {}
    for row in rows:
        for rec in row.recipes():
            if rec.name in seen and seen[rec.name] != rec:
                raise DechoiError(f"recipe {rec.name} is defined twice, differently")  # a bug in table_rows
            seen.setdefault(rec.name, rec)
    return list(seen.values())


def _config_value(stem: str, key: str, default: Any = None) -> Any:
    """One option of config/<stem>.yaml (``default`` when it does not name it)."""
    import yaml

    path = REPO_DIR / "config" / f"{stem}.yaml"
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise DechoiError(f"training config {repo_relative(path)} is unreadable ({type(err).__name__})") from None
    return data.get(key, default) if isinstance(data, dict) else default


# --------------------------------------------------------------------------------------------------- training
def recipe_config(rec: Recipe, opts: AblationOptions):
    """The :class:`TrainConfig` of ``rec``: its config (config/<stem>.yaml) with the recipe's budget and options."""
    from dechoi_ros.training.config import TrainConfig

    overrides = dict(data_dir=opts.data_dir, out_dir=str(Path(opts.runs_dir) / rec.name), max_steps=rec.steps,
                     batch_size=rec.batch_size, lr=rec.lr, text_mode=rec.text_mode, adversarial=rec.adversarial,
                     adv_lambda=rec.adv_lambda if rec.adversarial else None, num_threads=opts.threads)
    if rec.warmup_fraction is not None:
        overrides["warmup_steps"] = max(1, round(rec.warmup_fraction * rec.steps))
    if rec.adversarial:
        overrides["adv_warmup_steps"] = rec.d_warmup
    overrides.update(opts.train_overrides)
    return TrainConfig.from_yaml(REPO_DIR / "config" / f"{rec.config_stem}.yaml", **overrides)


def _load(path: Path) -> dict[str, Any]:
    import torch

    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # truncated or foreign
        raise DechoiError(f"{repo_relative(path)} is unreadable ({type(err).__name__}): remove the run folder "
                          f"to retrain it") from None


def run_state(rec: Recipe, cfg) -> str:
    """``"new"``, ``"partial"`` (resume it: its step is below the recipe's) or ``"finished"`` (reuse it: ``ema.pt``
    at the recipe's step) for the run folder of ``rec``; a folder that holds a run of other options, or one past the
    recipe's steps (its weights are past the budget), is a one-line error. ``max_steps`` is not compared: it only
    bounds a run."""
    folder = Path(cfg.out_dir)
    ema, last = folder / "ema.pt", folder / "last.pt"
    if not ema.is_file() and not last.is_file():
        return "new"
    if ema.is_file():
        meta = _load(ema).get("meta", {})
        stored, step, data_meta = meta.get("train_config", {}), int(meta.get("step", 0)), meta.get("data", {})
    else:
        data = _load(last)
        stored, step, data_meta = data.get("config", {}), int(data.get("step", 0)), data.get("data", {})
    want = cfg.to_dict()
    diff = [f"{k} {stored.get(k, MATCH_DEFAULTS.get(k))!r} (wanted {want[k]!r})" for k in MATCH_KEYS
            if stored.get(k, MATCH_DEFAULTS.get(k)) != want[k]]
    init_from = (data_meta.get("init_weights") or {}).get("from")
    want_init = repo_relative(rec.init_weights) if rec.init_weights else None
    if init_from != want_init and not (init_from is None and step == 0):
        diff.append(f"started from {init_from or 'scratch'} (wanted {want_init or 'scratch'})")
    if diff:
        raise DechoiError(f"{repo_relative(folder)} holds a run of other options ({'; '.join(diff[:4])}): "
                          f"pass another --runs folder or remove that run")
    if step > cfg.max_steps:
        raise DechoiError(f"{repo_relative(folder)} holds a run at step {step}, past this recipe's {cfg.max_steps} "
                          f"steps (its weights are past the budget): pass another --runs folder or remove that run")
    if ema.is_file() and step == cfg.max_steps:
        return "finished"
    return "partial"


def _locked_by_other(folder: Path) -> int | None:
    """The pid of another live process holding ``folder``'s run lock, or None."""
    import os

    from dechoi_ros.io_safety import RunLock, _pid_alive

    lock = folder / RunLock.NAME
    try:
        pid = int(lock.read_text().strip() or 0)
    except (OSError, ValueError):
        return None
    return pid if pid and pid != os.getpid() and _pid_alive(pid) else None


class _TrainingData:
    """The dataset and text bank, loaded once per process and only when something trains."""

    def __init__(self, opts: AblationOptions, data=None, bank=None) -> None:
        self.opts, self.data, self.bank = opts, data, bank

    def get(self, encoder_name: str):
        if self.data is None:
            from dechoi_ros.training.data import load_training_data

            if not self.opts.data_dir:
                raise DechoiError("ablation training needs a dataset (pass --data DIR)")
            self.data = load_training_data(self.opts.data_dir)
        if self.bank is None:
            from dechoi_ros.text import get_text_encoder
            from dechoi_ros.training.text_bank import TextBank

            texts = self.data.train.texts + ([] if self.data.val is None else self.data.val.texts)
            path = Path(self.opts.runs_dir) / f"text_bank_{encoder_name}.pt"
            if path.is_file():
                from dechoi_ros.errors import DataFileError

                try:
                    cached = TextBank.load(path)
                except DataFileError:
                    cached = None
                if cached is not None and set(texts) <= set(cached.texts):
                    self.bank = cached
            if self.bank is None:
                self.bank = TextBank.build(get_text_encoder(encoder_name), texts)
                self.bank.save(path)
        return self.data, self.bank


def _say(opts: AblationOptions, text: str) -> None:
    print(f"ablation {opts.table}: {text}", file=sys.stderr, flush=True)


def train_rows(rows: list[Row], opts: AblationOptions, result: AblationResult, provider: _TrainingData) -> None:
    """Train (or continue) every recipe of ``rows`` once; finished runs are reused; stops at a run cut short."""
    from dechoi_ros.training.trainer import Trainer, threading_main

    for rec in unique_recipes(rows):
        cfg = recipe_config(rec, opts)
        folder = Path(cfg.out_dir)
        state = run_state(rec, cfg)
        if state == "finished":
            result.reused.append(rec.name)
            _say(opts, f"{rec.name}: finished run in {repo_relative(folder)} reused")
            continue
        pid = _locked_by_other(folder)
        if pid is not None:
            result.busy.append(rec.name)
            _say(opts, f"{rec.name}: {repo_relative(folder)} is being trained by pid {pid}; its rows are scored "
                       f"when it has finished (re-run with --eval-only)")
            continue
        _say(opts, f"{rec.name}: {'continuing' if state == 'partial' else 'training'} {rec.describe()} "
                   f"in {repo_relative(folder)}")
        data, bank = provider.get(cfg.text_encoder)
        meta = dict(data.meta, text_encoder=cfg.text_encoder, distinct_texts=len(bank.texts))
        trainer = Trainer(cfg, data.train, data.val, bank, data.feat_lo, data.feat_hi, data_meta=meta)
        previous = signal.getsignal(signal.SIGTERM) if threading_main() else None
        try:
            summary = trainer.train(resume=True, progress=opts.progress, init_weights=rec.init_weights)
        finally:
            if previous is not None:  # the trainer's SIGTERM handler must not outlive its run
                signal.signal(signal.SIGTERM, previous)
        result.trained.append(rec.name)
        if int(summary["step"]) < cfg.max_steps:
            result.stopped.append(rec.name)
            _say(opts, f"{rec.name}: stopped at step {summary['step']} of {cfg.max_steps} (STOP file or signal); "
                       f"run the same command again to continue it")
            return


def training_summary(rec: Recipe, opts: AblationOptions) -> dict[str, Any] | None:
    """What the notes say about a run: step, wall time, final validation loss, the init report and the
    adversarial rule's final state (lambda and its EMA margin from ``disc.pt``, d_real / d_fake from the last
    ``log.jsonl`` record that has them); None when the run has no ``ema.pt``."""
    folder = Path(opts.runs_dir) / rec.name
    if not (folder / "ema.pt").is_file():
        return None
    meta = _load(folder / "ema.pt").get("meta", {})
    out: dict[str, Any] = {"recipe": rec.name, "folder": repo_relative(folder), "kind": rec.kind,
                           "describe": rec.describe(), "step": int(meta.get("step", 0)),
                           "wall_s": float(meta.get("wall_s", 0.0)),
                           "train_windows": meta.get("data", {}).get("train_windows")}
    trained_in = meta.get("train_config", {}).get("out_dir")
    if trained_in and Path(trained_in).name != rec.name:
        out["trained_in"] = repo_relative(trained_in)  # a run trained elsewhere with the same options, copied here
    final = [h for h in meta.get("history", []) if h.get("final")]
    if final and "val_loss" in final[-1]:
        out["val_loss"] = float(final[-1]["val_loss"])
    init = meta.get("data", {}).get("init_weights")
    if init:
        out["init"] = {"from": init.get("from"), "loaded": init.get("loaded"),
                       "missing": len(init.get("missing", [])), "unexpected": len(init.get("unexpected", [])),
                       "mismatched": len(init.get("mismatched", []))}
    if rec.adversarial:
        adv: dict[str, Any] = {}
        if (folder / "disc.pt").is_file():
            lam = _load(folder / "disc.pt").get("meta", {}).get("lambda", {})
            adv.update(lam=lam.get("value"), ema_margin=lam.get("ema"), updates=lam.get("updates"),
                       fixed=lam.get("fixed"))
        log = folder / "log.jsonl"
        if log.is_file():
            for line in reversed(log.read_text(errors="replace").splitlines()):
                try:
                    r = json.loads(line)
                except ValueError:
                    continue
                if isinstance(r, dict) and "d_real" in r and "d_fake" in r:
                    adv.update(d_real=r["d_real"], d_fake=r["d_fake"], train_d_acc=r.get("train_d_acc"),
                               log_step=r.get("step"))
                    break
        out["adversarial"] = adv
    return out


# ---------------------------------------------------------------------------------------------------- scoring
def _row_weights(row: Row, opts: AblationOptions) -> dict[str, str]:
    """The weights files of a row: its runs' ``ema.pt`` and, for a DecHOI row without a TG recipe, the shipped TG."""
    paths = {}
    for net in ("tg", "ag", "chois"):
        rec = getattr(row, net)
        if rec is not None:
            paths[net] = str(Path(opts.runs_dir) / rec.name / "ema.pt")
    if row.method == "dechoi" and "tg" not in paths:
        paths["tg"] = opts.tg or _shipped("tg.pt")
    return paths


def _unfinished(row: Row, opts: AblationOptions) -> str | None:
    """Why ``row`` cannot be scored yet (a run not finished), or None."""
    for rec in row.recipes():
        cfg = recipe_config(rec, opts)
        state = run_state(rec, cfg)
        if state != "finished":
            folder = repo_relative(cfg.out_dir)
            pid = _locked_by_other(Path(cfg.out_dir))
            return (f"run {folder} is being trained (pid {pid})" if pid else
                    f"run {folder} is {'unfinished' if state == 'partial' else 'not trained'}")
    return None


def _guidance_settings(row: Row) -> dict | None:
    if not row.guidance:
        return None
    from dechoi_ros.guidance import GuidanceConfig

    return GuidanceConfig().to_dict()


_WEIGHT_DIGESTS: dict[tuple, str] = {}


def weights_digest(path: str | Path) -> str:
    """``sha256:<hex>`` of a weights file's network (config and tensors, not its metadata: a model card path
    rewritten in the file keeps its scores), memoised per (path, size, mtime) within a process."""
    import numpy as np

    path = Path(path)
    st = path.stat()
    memo = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if memo not in _WEIGHT_DIGESTS:
        data = _load(path)
        h = hashlib.sha256(json.dumps(data.get("config"), sort_keys=True, default=str).encode())
        for name, tensor in sorted(data.get("state_dict", {}).items()):
            h.update(name.encode())
            h.update(np.ascontiguousarray(tensor.detach().cpu().float().numpy()).tobytes())
        _WEIGHT_DIGESTS[memo] = "sha256:" + h.hexdigest()
    return _WEIGHT_DIGESTS[memo]


def score_key(row: Row, opts: AblationOptions, data_source: str, evaluator_id: str) -> dict[str, Any]:
    """Everything a row's scores depend on (the weights by digest, the windows, sampler, guidance, evaluator)."""
    weights = {}
    for net, path in _row_weights(row, opts).items():
        if not Path(path).is_file():
            raise DechoiError(f"{row.name}: no {net} weights at {repo_relative(path)}")
        weights[net] = weights_digest(path)
    return {"method": row.method, "weights": weights, "data": data_source, "windows": int(opts.windows),
            "sampler": SCORE_SAMPLER, "steps": SCORE_STEPS, "seeds": list(SCORE_SEEDS),
            "guidance": _guidance_settings(row), "foot_lock": None, "evaluator": evaluator_id}


def _score_path(opts: AblationOptions, key: dict[str, Any], prefix: str = "") -> Path:
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    return Path(opts.runs_dir) / "scores" / f"{prefix}{digest}.json"


def _kept(path: Path, key: dict[str, Any]) -> dict | None:
    """The kept JSON at ``path`` when it was written for ``key`` (else None: absent, unreadable, other key)."""
    if path.is_file():
        try:
            data = json.loads(path.read_text())
            if data.get("key") == key:
                return data
        except (OSError, ValueError):
            pass
    return None


def _row_dict(row) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(row).items()}


def _table_row(data: dict[str, Any] | None, label: str):
    from dechoi_ros.metrics import Table1Row

    if not data:
        return Table1Row(method=label)
    names = {f.name for f in fields(Table1Row)}
    values = {k: (math.nan if v is None else v) for k, v in data.items() if k in names and k != "method"}
    return Table1Row(method=label, **values)


class _Scoring:
    """The test windows, evaluator and text encoder, loaded once per process; the GT row scored once."""

    def __init__(self, opts: AblationOptions, windows=None, evaluator=None, disc_windows=None) -> None:
        self.opts, self._windows, self._evaluator, self._disc_windows = opts, windows, evaluator, disc_windows
        self.evaluator_id = "<injected>" if evaluator is not None else None
        self.gt_cache: dict = {}

    def disc_windows(self):
        """The held-out windows of the adversarial rows' own D (those of ``dechoi eval disc-probe``)."""
        if self._disc_windows is None:
            from dechoi_ros.experiments.discriminator_probe import heldout_windows

            if not self.opts.data_dir:
                raise DechoiError("ablation scoring needs a dataset (pass --data DIR)")
            self._disc_windows = heldout_windows(self.opts.data_dir, self.opts.disc_windows, SCORE_SEEDS[0])
        return self._disc_windows

    def disc_source(self) -> str:
        w = self.disc_windows()
        return f"{w.source}, {len(w)} held-out windows (seed {SCORE_SEEDS[0]})"

    def windows(self):
        if self._windows is None:
            from dechoi_ros.evaluation.testset import TestWindows

            if not self.opts.data_dir:
                raise DechoiError("ablation scoring needs a dataset (pass --data DIR)")
            self._windows = TestWindows.from_data_dir(self.opts.data_dir, "test", "first")
        return self._windows

    def source(self) -> str:
        return f"{self.windows().source}, first {min(self.opts.windows, len(self.windows()))}"

    def evaluator(self):
        if self._evaluator is None:
            from dechoi_ros.models.evaluator import load_evaluator

            self._evaluator, _ = load_evaluator(self.opts.evaluator or None)
        return self._evaluator

    def identity(self) -> str:
        if self.evaluator_id is None:
            from dechoi_ros.io_safety import file_digest
            from dechoi_ros.models.evaluator import EVALUATOR_PATH

            self.evaluator_id = file_digest(self.opts.evaluator or EVALUATOR_PATH)
        return self.evaluator_id

    def generators(self, row: Row, paths: dict[str, str]):
        from dechoi_ros.evaluation.methods import Generators
        from dechoi_ros.models.pipeline import DecHOIPipeline, load_generator
        from dechoi_ros.text import get_text_encoder

        loaded = {net: load_generator(path) for net, path in paths.items()}
        names = {m.get("train_config", {}).get("text_encoder", "minilm") for _, m in loaded.values()}
        if len(names) != 1:
            raise DechoiError(f"{row.name}: the networks were trained with different text encoders ({sorted(names)})")
        encoder = get_text_encoder(names.pop())
        if row.method == "chois":
            return Generators(None, loaded["chois"][0], encoder, None)
        (tg, tg_meta), (ag, ag_meta) = loaded["tg"], loaded["ag"]
        return Generators(DecHOIPipeline(tg, ag, encoder, {"tg": tg_meta, "ag": ag_meta}), None, encoder)

    def score(self, row: Row, key: dict[str, Any]) -> dict[str, Any]:
        from dechoi_ros.evaluation.methods import GUIDED_METHODS
        from dechoi_ros.evaluation.runner import TableConfig, run_table

        paths = _row_weights(row, self.opts)
        cfg = TableConfig(name=f"{self.opts.table}_{row.name}", title=row.label, data_dir=self.opts.data_dir,
                          limit=self.opts.windows, methods=[row.method], sampler=SCORE_SAMPLER, steps=SCORE_STEPS,
                          seeds=list(SCORE_SEEDS), workers=self.opts.workers, guidance=row.guidance,
                          guidance_rows=["chois", *GUIDED_METHODS], foot_lock=False,
                          evaluator=self.opts.evaluator, out_dir=self.opts.out_dir, **{
                              net: path for net, path in paths.items()})
        started = time.time()
        res = run_table(cfg, windows=self.windows(), gens=self.generators(row, paths), evaluator=self.evaluator(),
                        progress=self.opts.progress, write=False, command=self.opts.command,
                        gt_cache=self.gt_cache)
        timing = res.info["timings"][row.method]
        return {"key": key, "row": _row_dict(res.rows[0]), "gt": _row_dict(self.gt_cache["row"]),
                "weights": {net: repo_relative(p) for net, p in paths.items()},
                "scoring": {"wall_s": round(time.time() - started, 1), "sampling_s": timing["generate_s"],
                            "windows": res.info["windows"], "data": res.info["data"],
                            "guidance": res.info["guidance"], "date": time.strftime("%Y-%m-%d %H:%M UTC",
                                                                                     time.gmtime())},
                "command": self.opts.command}


def _disc_row(row: Row) -> bool:
    """Whether ``row`` has an adversarial recipe (its run's own D is scored)."""
    return any(r.adversarial for r in row.recipes())


def disc_key(row: Row, opts: AblationOptions, source: str) -> dict[str, Any]:
    """What an adversarial row's own-D accuracy depends on: its ``disc.pt`` (file digest) and AG (network digest),
    the held-out windows, the sampler."""
    from dechoi_ros.io_safety import file_digest

    rec = next(r for r in row.recipes() if r.adversarial)
    folder = Path(opts.runs_dir) / rec.name
    disc = folder / "disc.pt"
    if not disc.is_file():
        raise DechoiError(f"{row.name}: no discriminator at {repo_relative(disc)}")
    return {"what": "own D accuracy", "disc": file_digest(disc), "ag": weights_digest(folder / "ema.pt"),
            "data": source, "sampler": SCORE_SAMPLER, "steps": SCORE_STEPS, "seed": SCORE_SEEDS[0], "points": 64}


def disc_accuracy(row: Row, opts: AblationOptions, scoring: _Scoring, key: dict[str, Any]) -> dict[str, Any]:
    """The row's own ``disc.pt`` on the held-out windows, real vs the row's AG's sampled windows
    (:func:`~dechoi_ros.experiments.discriminator_probe.own_disc_accuracy`, as ``disc-probe --trained-disc``)."""
    from dechoi_ros.experiments.discriminator_probe import own_disc_accuracy

    rec = next(r for r in row.recipes() if r.adversarial)
    paths = _row_weights(row, opts)
    started = time.time()
    figures = own_disc_accuracy(Path(opts.runs_dir) / rec.name / "disc.pt", scoring.generators(row, paths).pipe,
                                scoring.disc_windows(), SCORE_SAMPLER, SCORE_STEPS, SCORE_SEEDS[0],
                                num_points=key["points"])
    return {"key": key, "disc": figures, "wall_s": round(time.time() - started, 1), "command": opts.command,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def _disc_lookup(row: Row, opts: AblationOptions, scoring: _Scoring) -> tuple[dict | None, dict | None]:
    """``(key, the kept own-D scores or None)`` of an adversarial row whose runs have finished; (None, None)
    otherwise."""
    if not _disc_row(row) or _unfinished(row, opts):
        return None, None
    key = disc_key(row, opts, scoring.disc_source())
    return key, _kept(_score_path(opts, key, "disc_"), key)


def score_discs(rows: list[Row], opts: AblationOptions, result: AblationResult, scoring: _Scoring) -> None:
    """Score the own D of each adversarial row whose runs have finished and whose D scores are not kept yet."""
    from dechoi_ros.io_safety import atomic_write_json

    for row in rows:
        key, cached = _disc_lookup(row, opts, scoring)
        if key is None:
            continue
        if cached is not None:
            result.disc_cached.append(row.name)
            continue
        _say(opts, f"{row.name}: scoring its own D on {scoring.disc_source()}")
        data = disc_accuracy(row, opts, scoring, key)
        atomic_write_json(_score_path(opts, key, "disc_"), data, indent=1)
        result.disc_scored.append(row.name)
        _say(opts, f"{row.name}: own D accuracy {data['disc']['acc']:.3f} (AUC {data['disc']['auc']:.3f}), "
                   f"{data['wall_s']:.0f} s")


def _lookup(row: Row, opts: AblationOptions, scoring: _Scoring) -> tuple[dict | None, dict | None, str | None]:
    """``(key, cached scores or None, why it cannot be scored or None)`` of a row."""
    why = _unfinished(row, opts)
    if why:
        return None, None, why
    key = score_key(row, opts, scoring.source(), scoring.identity())
    return key, _kept(_score_path(opts, key), key), None


def score_rows(rows: list[Row], opts: AblationOptions, result: AblationResult, scoring: _Scoring) -> None:
    """Score each row whose runs have finished and whose scores are not kept yet."""
    from dechoi_ros.io_safety import atomic_write_json

    for row in rows:
        key, cached, why = _lookup(row, opts, scoring)
        if why:
            result.skipped[row.name] = why
            _say(opts, f"{row.name}: not scored ({why})")
            continue
        if cached is not None:
            result.cached.append(row.name)
            continue
        _say(opts, f"{row.name}: scoring {row.label} on {scoring.source()}")
        data = scoring.score(row, key)
        atomic_write_json(_score_path(opts, key), data, indent=1)
        result.scored.append(row.name)


# ---------------------------------------------------------------------------------------------------- writing
def _fmt(value, spec: str = ".4f") -> str:
    return "?" if value is None else format(float(value), spec)


def _training_note(row: Row, summaries: dict[str, dict | None]) -> str:
    parts = []
    for rec in row.recipes():
        s = summaries.get(rec.name)
        if s is None:
            parts.append(f"{rec.describe()} in {rec.name}/: not trained yet")
            continue
        text = (f"{s['kind'].upper()} run {s['folder']} step {s['step']}/{rec.steps}, {s['wall_s'] / 60:.1f} min "
                f"training, final val loss {_fmt(s.get('val_loss'))}")
        if s.get("trained_in"):
            text += f" (trained as {s['trained_in']} with the same options, then copied here)"
        init = s.get("init")
        if init:
            text += (f", init {init['from']}: {init['loaded']} tensors loaded, {init['missing']} fresh (missing), "
                     f"{init['unexpected']} unused (unexpected), {init['mismatched']} shape mismatches")
        adv = s.get("adversarial")
        if adv is not None:
            rule = "adaptive" if not adv.get("fixed") else f"fixed {adv['fixed']:g}"
            text += (f"; adversarial rule final state: lambda_G {_fmt(adv.get('lam'))} ({rule}), EMA margin "
                     f"{_fmt(adv.get('ema_margin'), '.3f')} after {adv.get('updates', '?')} D updates, "
                     f"d_real {_fmt(adv.get('d_real'), '.3f')} / d_fake {_fmt(adv.get('d_fake'), '.3f')}, "
                     f"train_d_acc {_fmt(adv.get('train_d_acc'), '.3f')} (log.jsonl, step "
                     f"{adv.get('log_step', '?')}; on the trainer's one-step x0 fakes, not used)")
        parts.append(text)
    return f"{row.name} ({row.label}): " + "; ".join(parts) + "."


def _budget_notes(table: str, rows: list[Row], opts: AblationOptions) -> list[str]:
    recs = unique_recipes(rows)
    first = recs[0]
    cfg = recipe_config(first, opts)
    common = (f"EMA weights (decay {cfg.ema_decay:g} with warm-up) scored; seed {cfg.seed}; width {cfg.width}, "
              f"{cfg.layers} layers, {cfg.heads} heads, {cfg.text_encoder} text, gradient clip {cfg.grad_clip:g}.")
    if table in ("table5", "table7"):
        init = repo_relative(first.init_weights) if first.init_weights else "scratch"
        plain = next((r for r in recs if not r.adversarial), None)
        adv = next((r for r in recs if r.adversarial), None)
        updates = (plain or adv).steps - (0 if plain else adv.d_warmup)
        text = (f"Budget: every row fine-tunes the AG from {init} with the same {updates} AG updates x batch "
                f"{first.batch_size} ({updates * first.batch_size} windows); the shipped TG plans the paths of "
                f"every row. ")
        if plain is not None:
            pc = recipe_config(plain, opts)
            text += (f"Non-adversarial rows: config/{plain.config_stem}.yaml, {plain.steps} steps, Adam lr "
                     f"{pc.lr:g}, linear warm-up over the first {pc.warmup_steps} updates, then constant. ")
        if adv is not None:
            ac = recipe_config(adv, opts)
            text += (f"Adversarial rows: config/{adv.config_stem}.yaml, {adv.steps} steps: {adv.d_warmup} D-only "
                     f"steps first (the AG frozen and given no L_G, D trained alone on its x0 estimates), then the "
                     f"{adv.steps - adv.d_warmup} AG updates, Adam lr {ac.lr:g}, linear warm-up over the first "
                     f"{ac.warmup_steps} AG updates, then constant. ")
        lines = [text + common + " (Earlier pages used 150 steps at the trainer's D lr 2e-5, where D stayed at "
                 "chance.)"]
        if table == "table5":
            lines.append("The token rows start from cross-attention weights (non-strict init, the trainer's "
                         "--init-weights): the token layout has no tensor of its own, so none starts fresh (missing "
                         "0 below), but its text path is new to these weights: text_proj, trained on the token "
                         "features for cross-attention, now projects the pooled sentence embedding into one extra "
                         "sequence token read by self-attention; the cross-attention blocks (multihead_attn) and "
                         "norm3 go unused (unexpected below), and each encoder layer's norm2 (before the "
                         "feed-forward) takes, by name, the decoder layer's norm2 (before cross-attention; the "
                         "decoder's feed-forward norm is norm3). Within the same budget the token rows have to "
                         "learn that path, which the cross rows inherit.")
        else:
            lines.append(f"Fixed lambda_G {', '.join(f'{v:g}' for v in FIXED_LAMBDAS)} and the adaptive rule (one "
                         f"run with Table 5's full row). The earlier fixed values 0.01-0.05 are not run: with a D "
                         f"that learns, 0.005 already costs contact F1 ~0.2 against plain fine-tuning "
                         f"(docs/results/adversarial_runs.md: 0.581 against 0.800), so larger fixed weights are not "
                         f"worth the CPU.")
        if adv is not None:
            ac = recipe_config(adv, opts)
            lines.append(f"Adversarial rows: contact-aware discriminator (dechoi_ros/models/discriminator.py, fresh "
                         f"at the start of each run, Adam lr {ac.adv_disc_lr:g}, {ac.adv_points} object points, "
                         f"end-effector motion inputs {'on' if ac.adv_motion else 'off'}), one D step per step "
                         f"(the warm-up's included), hinge losses; adaptive lambda_G: EMA (0.98) of D's margin, x1.02 "
                         f"above 1.0, /1.02 below 0.25, kept in [0.01, 0.05], starting at 0.01 "
                         f"(dechoi_ros/training/adversarial.py).")
        return lines
    lr = f"Adam lr {cfg.lr:g}" + (" (the configs')" if first.lr is None else "")
    common = (f"{lr}; linear warm-up over the first {WARMUP_FRACTION:.0%} of each run's steps; the rest as "
              f"config/train_<kind>.yaml. " + common)
    chois = next(r for r in recs if r.kind == "chois")
    tg = next(r for r in recs if r.kind == "tg")
    ag = next(r for r in recs if r.kind == "ag")
    return [f"Budget (equal): the CHOIS-style single network {chois.steps} steps x batch {chois.batch_size} vs the "
            f"TG {tg.steps} + AG {ag.steps} steps x batch {tg.batch_size} ({chois.steps * chois.batch_size} "
            f"windows each side), all from scratch, no adversarial term on either side (the table isolates the "
            f"decoupling); CHOIS-style text as a token, TG and AG cross-attention, as their configs. " + common,
            "Guidance rows: the DecHOI row gets the AG reconstruction guidance (GuidanceConfig defaults) and the TG "
            "path projection (rest_reach); the CHOIS-style row gets the same AG reconstruction hook on its own x0 "
            "estimates (its own normalisation), with its own object-centroid and root path estimate of each step "
            "held as the AG's given paths are (dechoi_ros/evaluation/methods.py HeldPathsView: with the root free "
            "the hook diverges), but no path projection: it has no separate path stage whose x0 that projection "
            "could act on."]


def write_tables(rows: list[Row], opts: AblationOptions, scoring: _Scoring) -> dict[str, str]:
    """Markdown, CSV and a JSON of every row scored so far (others empty, with a note), with the notes; nothing
    while no row has been scored."""
    from dechoi_ros.evaluation.runner import METRIC_NOTES
    from dechoi_ros.io_safety import RunLock, atomic_write_json
    from dechoi_ros.metrics import write_csv, write_markdown

    with RunLock(Path(opts.runs_dir) / "scores", "ablation table writer", wait_s=300.0):
        summaries = {rec.name: training_summary(rec, opts) for rec in unique_recipes(rows)}
        table_rows_out, per_row, missing, gt, commands = [], {}, [], None, []
        with_disc = any(_disc_row(r) for r in rows)
        discs, disc_missing = {}, []
        for row in rows:
            key, data, why = _lookup(row, opts, scoring)
            if _disc_row(row):
                discs[row.name] = _disc_lookup(row, opts, scoring)[1]
                if discs[row.name] is None:
                    disc_missing.append(row.name)
            per_row[row.name] = {"label": row.label, "method": row.method, "guidance": row.guidance,
                                 "recipes": [asdict(r) for r in row.recipes()], "key": key,
                                 "scores": None if data is None else data.get("row"),
                                 "scoring": None if data is None else data.get("scoring"),
                                 "weights": None if data is None else data.get("weights"),
                                 "training": {r.name: summaries.get(r.name) for r in row.recipes()},
                                 "own_disc": (discs.get(row.name) or {}).get("disc")}
            table_rows_out.append(_table_row(None if data is None else data.get("row"), row.label))
            if data is None:
                missing.append(f"{row.name} ({why or 'not scored yet'})")
                continue
            gt = gt or data.get("gt")
            if data.get("command") and data["command"] not in commands:
                commands.append(data["command"])
        if gt is None:  # no row scored yet: an existing table is left as it is
            _say(opts, f"no row scored yet; {opts.table} not written")
            return {}
        table_rows_out.insert(0, _table_row(gt, "GT (reference)"))
        first = next((v["scoring"] for v in per_row.values() if v["scoring"]), None)
        notes = []
        if opts.command and opts.command not in commands:
            commands.append(opts.command)
        notes += [f"Command: `{repo_relative_text(c)}`." for c in commands]
        notes += _budget_notes(opts.table, rows, opts)
        windows = first["windows"] if first else opts.windows
        source = first["data"] if first else scoring_source(scoring)
        notes.append(f"Scoring: the first {windows} test windows ({source}), "
                     f"sampler {SCORE_SAMPLER} {SCORE_STEPS} steps per generator, seed(s) {list(SCORE_SEEDS)}, one "
                     f"sample per window; foot planting off (the networks' own feet); guidance (dechoi_ros.guidance "
                     f"defaults) on every row unless its name says 'no guidance'. GT row: the reference windows.")
        train_windows = next((s["train_windows"] for s in summaries.values() if s and s.get("train_windows")), None)
        notes.append(f"Training data: {repo_relative(opts.data_dir) if opts.data_dir else '(injected)'}"
                     + (f", {train_windows} stride-30 training windows." if train_windows else "."))
        if with_disc:
            notes.append(_disc_note(rows, discs, disc_missing))
        notes += ["Training, " + _training_note(r, summaries) for r in rows]
        weights = [f"{name}: " + ", ".join(f"{net} {p}" for net, p in v["weights"].items())
                   for name, v in per_row.items() if v.get("weights")]
        if weights:
            notes.append("Weights scored (EMA): " + "; ".join(weights) + ".")
        timing = [f"{name} {v['scoring']['wall_s']:.0f} s (sampling {v['scoring']['sampling_s']:.0f} s)"
                  for name, v in per_row.items() if v["scoring"]]
        if timing:
            notes.append("Scoring wall time per row: " + ", ".join(timing) + ".")
        if missing:
            notes.append("Not scored yet: " + ", ".join(missing) + f"; re-run the command (or with --eval-only) "
                         f"once their runs have finished.")
        notes += list(METRIC_NOTES)
        notes = [repo_relative_text(n) for n in notes]
        out = Path(opts.out_dir)
        extra = []
        if with_disc:  # the own-D columns, after the metric columns; GT and non-adversarial rows: "-"
            figures = [None] + [(discs.get(r.name) or {}).get("disc") for r in rows]
            extra = [(head, csv_head, [None if not f else f[k] for f in figures])
                     for head, csv_head, k in (("D acc", "D_acc", "acc"), ("D AUC", "D_AUC", "auc"))]
        md = write_markdown(table_rows_out, out / f"{opts.table}.md", TITLES[opts.table], notes, ABLATION_COLUMNS,
                            extra)
        csv = write_csv(table_rows_out, out / f"{opts.table}.csv", ABLATION_COLUMNS, extra)
        record = {"table": opts.table, "title": TITLES[opts.table], "rows": per_row, "gt": gt, "notes": notes}
        # every path inside (run configs, init weights) relative to the repo, as the notes are
        record = json.loads(repo_relative_text(json.dumps(record, default=str)))
        js = atomic_write_json(out / f"{opts.table}_run.json", record, indent=1)
    return {"markdown": str(md), "csv": str(csv), "json": str(js)}


def _disc_note(rows: list[Row], discs: dict[str, dict | None], missing: list[str]) -> str:
    first = next((d for d in discs.values() if d), None)
    where = (f"{first['disc']['windows']} held-out test windows ({first['key']['data']}; a seeded subset only "
             f"when the split has more)" if first else f"{DISC_WINDOWS} held-out test windows")
    text = (f"D acc / D AUC: each adversarial row's own discriminator (its run's disc.pt, the state at the end of "
            f"training) on {where}: the first window of each test sequence (other subjects than training), real vs "
            f"that row's AG's sampled windows (sampler {SCORE_SAMPLER} {SCORE_STEPS} steps, seed {SCORE_SEEDS[0]}, "
            f"unguided, along the windows' ground-truth paths), a window is called real when its mean frame score "
            f"is > 0, balanced real / fake; AUC of the window scores. As `dechoi eval disc-probe --trained-disc` "
            f"(dechoi_ros/experiments/discriminator_probe.py own_disc_accuracy). 0.5 = chance. '-' = no "
            f"adversarial term. The trainer's train_d_acc (one-step x0 fakes, easier) is listed in the training "
            f"notes and not used.")
    per = [f"{name} {d['disc']['acc']:.3f} (AUC {d['disc']['auc']:.3f}; mean D real {d['disc']['d_real']:.2f} / "
           f"fake {d['disc']['d_fake']:.2f}; {d['wall_s']:.0f} s)" for name, d in discs.items() if d]
    if per:
        text += " Per row: " + ", ".join(per) + "."
    if missing:
        text += " Not scored yet: " + ", ".join(missing) + "."
    return text


def run_ablation(opts: AblationOptions, *, data=None, bank=None, windows=None, evaluator=None,
                 disc_windows=None) -> AblationResult:
    """Train what ``opts`` selects (unless ``opts.train`` is off), score it (unless ``opts.evaluate`` is off) and
    write the table. ``data`` (a TrainingData), ``bank`` (a TextBank), ``windows`` (TestWindows), ``evaluator`` and
    ``disc_windows`` (TestWindows with rest_offsets: the own-D held-out set) replace what would be loaded from
    ``opts.data_dir`` (tests)."""
    if opts.windows < 1:
        raise DechoiError(f"--windows must be at least 1, got {opts.windows}")
    if not (opts.train or opts.evaluate):
        raise DechoiError("nothing to do: --train-only and --eval-only together")
    all_rows, rows = select_rows(opts)
    for rec in unique_recipes(rows):  # option errors (and runs of other options) before anything loads
        cfg = recipe_config(rec, opts)
        run_state(rec, cfg)
        if rec.init_weights and not Path(rec.init_weights).is_file():
            raise DechoiError(f"{rec.name}: no weights to start from at {repo_relative(rec.init_weights)}")
    result = AblationResult(rows)
    if opts.train:
        train_rows(rows, opts, result, _TrainingData(opts, data, bank))
        if result.stopped:
            return result
    if opts.evaluate:
        scoring = _Scoring(opts, windows, evaluator, disc_windows)
        score_rows(rows, opts, result, scoring)
        score_discs(rows, opts, result, scoring)
        result.paths = write_tables(all_rows, opts, scoring)
    return result
