"""``dechoi eval``: train the motion-text evaluator, check it, and build the results tables."""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from dechoi_ros.cli._args import float_range, int_range, seed_type, workers_type
from dechoi_ros.settings import REPO_DIR

#: Bounds of the table options: windows per sampling batch, and seeds per row.
MAX_BATCH_SIZE, MAX_SEEDS = 1024, 64

CONFIG_DIR = REPO_DIR / "config"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "eval", help="evaluator training and the paper's results tables",
        description="Train the motion-text evaluator (R_prec / FID / DIV), print its sanity figures, and compute "
                    "Table 1 (synthetic test subjects) or Table 2 (unseen object styles) into docs/results/.")
    verbs = parser.add_subparsers(dest="eval_verb", metavar="ACTION")

    train = verbs.add_parser("train-evaluator", help="train the evaluator contrastively on the training subjects")
    train.add_argument("--data", required=True, help="dataset folder (FullBodyManipulation layout)")
    train.add_argument("--config", default=str(CONFIG_DIR / "eval_evaluator.yaml"), help="YAML options")
    train.add_argument("--out", help="weights file (default: the shipped dechoi_ros/assets/evaluator/evaluator.pt)")
    train.add_argument("--max-steps", type=int_range(0, 10**9), dest="max_steps")
    train.add_argument("--max-minutes", type=float_range(0.0, 10**6), dest="max_minutes")
    train.add_argument("--seed", type=seed_type)
    train.add_argument("--init-from", dest="init_from", help="warm start from these evaluator weights")
    train.set_defaults(func=_train)

    sanity = verbs.add_parser("sanity", help="sanity figures of an evaluator on ground-truth windows")
    sanity.add_argument("--data", help="dataset folder (uses its test split, first windows)")
    sanity.add_argument("--fixture", help="evaluator fixture .npz instead of a dataset")
    sanity.add_argument("--evaluator", help="weights (default: shipped)")
    sanity.set_defaults(func=_sanity)

    for name, desc in (("table1", "Table 1 on the synthetic test subjects"),
                       ("table2", "Table 2 on the unseen object styles")):
        tab = verbs.add_parser(name, help=desc)
        tab.add_argument("--data", help="dataset folder (default: the config's data_dir)")
        tab.add_argument("--config", default=str(CONFIG_DIR / f"eval_{name}.yaml"), help="YAML options")
        tab.add_argument("--checkpoints", help="folder with tg.pt and ag.pt")
        tab.add_argument("--tg", help="TG weights file (e.g. runs/tg/ema.pt)")
        tab.add_argument("--ag", help="AG weights file")
        tab.add_argument("--chois", help="CHOIS-style weights file")
        tab.add_argument("--evaluator", help="evaluator weights (default: shipped)")
        tab.add_argument("--methods", help="comma-separated rows: gt,chois,linear,dechoi,oracle")
        tab.add_argument("--sampler", choices=("ddpm", "ddim", "dpm"))
        tab.add_argument("--steps", type=int_range(1, 1000), help="sampler steps, 1..1000")
        tab.add_argument("--seeds", help=f"comma-separated seeds (at most {MAX_SEEDS}, each 0..2**32-1)")
        tab.add_argument("--limit", type=int_range(1), help="first N windows only")
        tab.add_argument("--batch-size", type=int_range(1, MAX_BATCH_SIZE), dest="batch_size",
                         help=f"windows per sampling batch, 1..{MAX_BATCH_SIZE}")
        tab.add_argument("--workers", type=workers_type,
                         help="metric worker processes scoring while the next batch samples (default: config, 1)")
        tab.add_argument("--guidance", action=argparse.BooleanOptionalAction, default=None,
                         help="AG reconstruction guidance (dechoi_ros.guidance defaults) on the linear, dechoi "
                              "and oracle rows; settings: the config's guidance mapping")
        tab.add_argument("--foot-lock", action=argparse.BooleanOptionalAction, default=None,
                         help="foot planting after sampling (dechoi_ros.guidance.foot_lock defaults) on the linear, "
                              "dechoi and oracle rows; settings: the config's foot_lock mapping")
        tab.add_argument("--out-dir", dest="out_dir", help="where the Markdown/CSV/plots go")
        tab.add_argument("--name", help="file stem of the outputs (default: the config's name)")
        tab.add_argument("--title", help="table title (default: the config's)")
        tab.set_defaults(func=_table, table=name)

    abl = verbs.add_parser(
        "ablation", help="ablation tables on equal training budgets (table5, table7, decoupled): train, then score",
        description="Train each row's recipe into RUNS/<recipe>/ (resumable; a finished run is reused, rows that "
                    "share a recipe train once), score the rows on the first test windows and write "
                    "OUT_DIR/<table>.md / .csv (see dechoi_ros/experiments/ablation.py). table5: the AG fine-tuned "
                    "from the shipped AG, token/cross text x adversarial on/off; table7: fixed lambda_G vs the "
                    "adaptive rule; decoupled: CHOIS-style N steps vs TG N/2 + AG N/2 from scratch, guidance off/on.")
    abl.add_argument("table", choices=("table5", "table7", "decoupled"), help="which table")
    abl.add_argument("--data", required=True, help="dataset folder (training data and the test windows)")
    abl.add_argument("--out-dir", dest="out_dir", default="docs/results", help="where <table>.md / .csv go")
    abl.add_argument("--runs", default="runs/ablation", help="training runs and kept scores (default runs/ablation)")
    only = abl.add_mutually_exclusive_group()
    only.add_argument("--train-only", action="store_true", help="train the selected rows' recipes, score nothing")
    only.add_argument("--eval-only", action="store_true", help="score rows whose runs have finished, train nothing")
    abl.add_argument("--rows", help="comma-separated row names (default: all; two processes can split the rows)")
    abl.add_argument("--steps", type=int_range(1, 10**7),
                     help="training steps: table5/table7 the AG updates of every row (default 900; the adversarial "
                          "rows add their D-only warm-up), decoupled N (default 600)")
    abl.add_argument("--d-warmup", type=int_range(0, 10**7), dest="d_warmup",
                     help="table5/table7: D-only steps before the adversarial rows' AG updates (default: "
                          "config/train_ag_adv.yaml's adv_warmup_steps, 300)")
    abl.add_argument("--batch-size", type=int_range(1, MAX_BATCH_SIZE), dest="batch_size",
                     help="training batch (default 32)")
    abl.add_argument("--lr", type=float_range(0.0, 1.0, lo_open=True),
                     help="Adam lr (default: the configs': table5/table7 1e-4, decoupled 3e-4)")
    abl.add_argument("--windows", type=int_range(1, 100000), default=64, help="first N test windows (default 64)")
    abl.add_argument("--workers", type=workers_type, default=2, help="metric worker processes (default 2)")
    abl.add_argument("--threads", type=int_range(1, 256), default=1, help="torch threads of the trainings (default 1)")
    abl.add_argument("--evaluator", help="evaluator weights (default: shipped)")
    abl.add_argument("--no-progress", action="store_true", help="no progress bars")
    abl.set_defaults(func=_ablation)

    ret = verbs.add_parser(
        "retarget", help="humanoid retargeting benchmark on Table 1's test windows (both modes)",
        description="Generate (or reuse, RUNS/dechoi_motions.npz) the DecHOI motions of Table 1's test windows on the "
                    "shipped defaults (dpm-10, guidance and foot planting on), retarget each onto the shipped G1-class "
                    "robot in object and keypoints mode, score them and write OUT_DIR/retarget.md / .csv / .json and "
                    "IMAGES/retarget_object.png / retarget_keypoints.png (dechoi_ros/experiments/retarget_bench.py).")
    ret.add_argument("--data", required=True, help="dataset folder (its test split, first windows)")
    ret.add_argument("--runs", default="runs/retarget_bench", help="where the generated motions are cached")
    ret.add_argument("--out-dir", dest="out_dir", default="docs/results", help="where retarget.md / .csv / .json go")
    ret.add_argument("--images", default="docs/images", help="where the contact sheets go")
    ret.add_argument("--limit", type=int_range(1), default=0, help="first N windows only (default: all)")
    ret.add_argument("--window", type=int_range(0), default=None, help="window of the pictures (default: the one "
                     "with the most hand-contact frames)")
    ret.add_argument("--robot", default=None, help="robot model (default: the shipped G1-class robot)")
    ret.add_argument("--joint-map", dest="joint_map", default=None, help="joint map YAML")
    ret.add_argument("--live", type=int_range(0, 100), default=0, metavar="N",
                     help="also time N requests through the live graph (dechoi launch): goal -> joint_trajectory "
                          "and -> robot/joint_trajectory (default 0: not measured)")
    ret.add_argument("--live-mode", choices=("children", "process"), default="children",
                     help="how the live graph is launched (default: children)")
    ret.add_argument("--reuse-scores", action="store_true",
                     help="reuse RUNS/scores.json when it was made from the same motions, robot and retarget code "
                          "(e.g. to add --live to a finished run)")
    ret.add_argument("--generate-only", action="store_true", help="generate and cache the motions, score nothing")
    ret.add_argument("--no-progress", action="store_true", help="no progress bars")
    ret.set_defaults(func=_retarget)

    probe = verbs.add_parser(
        "disc-probe", help="train the contact-aware discriminator alone on real vs generated windows",
        description="Train the adversarial trainer's discriminator alone (fixed AG samples along the windows' GT "
                    "paths, the trainer's inputs and hinge loss) and report its held-out accuracy, learning curve "
                    "and logistic-regression baselines into OUT.json / .csv / .png / .md "
                    "(dechoi_ros/experiments/discriminator_probe.py).")
    probe.add_argument("--data", default="data_cache/synth_v1", help="dataset folder (default data_cache/synth_v1)")
    probe.add_argument("--train-windows", type=int_range(1, 100000), default=1024, dest="train_windows",
                       help="real (and as many generated) training windows, first windows of the train sequences")
    probe.add_argument("--heldout-windows", type=int_range(0, 100000), default=333, dest="heldout_windows",
                       help="held-out windows of the test split (0 = all)")
    probe.add_argument("--sources", default="samples", help="fakes: samples (dpm sampling) and/or x0 (the trainer's "
                       "one-step x0 estimate), comma-separated")
    probe.add_argument("--lrs", default="2e-05,0.0002,0.001", help="D learning rates, comma-separated")
    probe.add_argument("--x0-lrs", default="", dest="x0_lrs", help="learning rates of the x0 runs (default: --lrs)")
    probe.add_argument("--disc-steps", type=int_range(1, 10**6), default=600, dest="disc_steps")
    probe.add_argument("--batch-size", type=int_range(1, MAX_BATCH_SIZE), default=32, dest="batch_size")
    probe.add_argument("--eval-every", type=int_range(1, 10**6), default=25, dest="eval_every")
    probe.add_argument("--sampler", default="dpm", choices=("ddpm", "ddim", "dpm"))
    probe.add_argument("--sampler-steps", type=int_range(1, 1000), default=10, dest="sampler_steps")
    probe.add_argument("--seed", type=seed_type, default=0)
    probe.add_argument("--checkpoints", default="", help="folder with tg.pt and ag.pt (default: shipped)")
    probe.add_argument("--cache-dir", default="runs/disc_probe", dest="cache_dir",
                       help="where the generated windows are cached")
    probe.add_argument("--motion", action="store_true",
                       help="D with end-effector velocity/acceleration inputs (DiscriminatorConfig.motion)")
    probe.add_argument("--trained-disc", default="", dest="trained_disc",
                       help="also score this trained discriminator (an adversarial run's disc.pt) on the held-out "
                            "real vs generated windows: the run's own D accuracy")
    probe.add_argument("--threads", type=int_range(1, 256), default=1, help="torch threads (default 1)")
    probe.add_argument("--out", default="docs/results/disc_probe", help="output stem (.json/.csv/.png/.md)")
    probe.set_defaults(func=_disc_probe)
    parser.set_defaults(func=lambda args: parser.print_help() or 1)


def _command() -> str:
    return "dechoi " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def _train(args: argparse.Namespace) -> int:
    from dechoi_ros.evaluation.model_card import write_model_card
    from dechoi_ros.evaluation.train_evaluator import EvaluatorTrainConfig, train_evaluator

    cfg = EvaluatorTrainConfig.from_yaml(args.config, data_dir=args.data, out=args.out, max_steps=args.max_steps,
                                         max_minutes=args.max_minutes, seed=args.seed,
                                         init_from=args.init_from)
    summary = train_evaluator(cfg, command=_command())
    card = write_model_card(cfg, summary)
    print(f"wrote {cfg.out} and {card}")
    return 0


def _sanity(args: argparse.Namespace) -> int:
    from dechoi_ros.errors import DechoiError
    from dechoi_ros.evaluation.sanity import evaluator_sanity
    from dechoi_ros.evaluation.windows import EvaluatorWindows
    from dechoi_ros.models.evaluator import load_evaluator

    if bool(args.data) == bool(args.fixture):
        raise DechoiError("sanity: pass exactly one of --data DIR or --fixture FILE")
    windows = (EvaluatorWindows.from_data_dir(args.data, "test", "first") if args.data
               else EvaluatorWindows.load_fixture(args.fixture))
    model, _ = load_evaluator(args.evaluator)
    print(json.dumps(evaluator_sanity(model, windows), indent=1))
    return 0


def _switch(flag: bool | None, config: str | None, key: str = "guidance"):
    """--guidance / --foot-lock keep a mapping the config gives under ``key`` (else the defaults); --no-... turns
    it off; no flag: the config's setting."""
    if flag is None:
        return None
    if not flag:
        return False
    if config and Path(config).is_file():
        import yaml

        value = (yaml.safe_load(Path(config).read_text()) or {}).get(key)
        if isinstance(value, dict):
            return value
    return True


def _ablation(args: argparse.Namespace) -> int:
    from dechoi_ros.errors import DechoiError
    from dechoi_ros.experiments.ablation import AblationOptions, run_ablation

    if not Path(args.data).is_dir():
        raise DechoiError(f"--data {args.data}: no such dataset folder")
    if args.evaluator and not Path(args.evaluator).is_file():
        raise DechoiError(f"--evaluator {args.evaluator}: no such weights file")
    rows = None if args.rows is None else [r.strip() for r in args.rows.split(",") if r.strip()]
    opts = AblationOptions(table=args.table, data_dir=args.data, runs_dir=args.runs, out_dir=args.out_dir, rows=rows,
                           train=not args.eval_only, evaluate=not args.train_only, steps=args.steps,
                           batch_size=args.batch_size, lr=args.lr, d_warmup=args.d_warmup, windows=args.windows,
                           workers=args.workers,
                           threads=args.threads, evaluator=args.evaluator or "", command=_command(),
                           progress=not args.no_progress)
    result = run_ablation(opts)
    for kind, path in result.paths.items():
        print(f"wrote {kind}: {path}")
    print(json.dumps({"table": args.table, "trained": result.trained, "reused": result.reused, "busy": result.busy,
                      "stopped": result.stopped, "scored": result.scored, "cached": result.cached,
                      "skipped": result.skipped, "disc_scored": result.disc_scored,
                      "disc_cached": result.disc_cached}))
    return 1 if result.stopped else 0


def _retarget(args: argparse.Namespace) -> int:
    from dechoi_ros.errors import DechoiError
    from dechoi_ros.experiments.retarget_bench import BenchOptions, run_bench

    if not Path(args.data).is_dir():
        raise DechoiError(f"--data {args.data}: no such dataset folder")
    opts = BenchOptions(data_dir=args.data, runs_dir=args.runs, out_dir=args.out_dir, images_dir=args.images,
                        limit=args.limit, robot=args.robot, joint_map=args.joint_map, picture_window=args.window,
                        generate_only=args.generate_only, live=args.live, live_mode=args.live_mode,
                        reuse_scores=args.reuse_scores,
                        command=_command(), progress=not args.no_progress)
    result = run_bench(opts)
    if args.generate_only:
        print(json.dumps(result["generated"]))
        return 0
    from dechoi_ros.settings import repo_relative

    print(Path(result["paths"]["markdown"]).read_text())
    for kind, path in result["paths"].items():
        print(f"wrote {kind}: {repo_relative(path)}")
    return 0


def _disc_probe(args: argparse.Namespace) -> int:
    from dechoi_ros.experiments.discriminator_probe import run_cli
    from dechoi_ros.settings import repo_relative_text

    return run_cli(args, repo_relative_text(_command()))


def _table(args: argparse.Namespace) -> int:
    from dechoi_ros.evaluation.runner import TableConfig, run_table

    from dechoi_ros.errors import DechoiError
    from dechoi_ros.io_safety import safe_stem

    split = lambda s, f=str: None if s is None else [f(x) for x in s.split(",") if x]  # noqa: E731
    seeds = None
    if args.seeds is not None:
        try:
            seeds = split(args.seeds, int)
        except ValueError:
            raise DechoiError(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
        if not seeds or len(seeds) > MAX_SEEDS or any(not 0 <= x <= 2**32 - 1 for x in seeds):
            raise DechoiError(f"--seeds must be 1..{MAX_SEEDS} integers in 0..2**32-1, got {args.seeds!r}")
    if args.name is not None:
        safe_stem(args.name)
    cfg = TableConfig.from_yaml(Path(args.config) if args.config else None, data_dir=args.data,
                                checkpoints=args.checkpoints, tg=args.tg, ag=args.ag, chois=args.chois, evaluator=args.evaluator,
                                methods=split(args.methods), sampler=args.sampler, steps=args.steps,
                                seeds=seeds, limit=args.limit, out_dir=args.out_dir,
                                name=args.name, title=args.title, batch_size=args.batch_size,
                                workers=args.workers, guidance=_switch(args.guidance, args.config),
                                foot_lock=_switch(args.foot_lock, args.config, "foot_lock"))
    result = run_table(cfg, command=_command())
    print(Path(result.paths["markdown"]).read_text())
    for kind, path in result.paths.items():
        print(f"wrote {kind}: {path}")
    return 0
