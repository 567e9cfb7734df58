"""``dechoi data``: make, inspect, cache and render FullBodyManipulation-format datasets."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from dechoi_ros.cli._args import int_range, seed_type, workers_type
from dechoi_ros.errors import DechoiError

#: As dechoi_ros.data.synthetic.generate.MAX_SEQUENCES (not imported: --help stays fast).
MAX_SEQUENCES = 100_000
#: Contact-sheet bounds of 'data render': sequences and poses per sequence.
MAX_RENDER_COUNT, MAX_RENDER_FRAMES = 48, 16


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "data", help="synthetic dataset: generate, stats, window cache, render",
        description="Generate the synthetic FullBodyManipulation-style dataset, inspect it, precompute the "
                    "120-frame window cache and normalization statistics, and render pictures.")
    verbs = parser.add_subparsers(dest="data_verb", metavar="ACTION")

    synth = verbs.add_parser("synth", help="generate synthetic sequences into DIR (FBM file layout)")
    synth.add_argument("--out", required=True, help="output folder (created; must be empty unless --overwrite)")
    synth.add_argument("--overwrite", action="store_true",
                       help="replace what is in --out (only once the new dataset is complete)")
    synth.add_argument("--sequences", type=int_range(1, MAX_SEQUENCES), default=100,
                       help=f"number of sequences, 1..{MAX_SEQUENCES} (default 100)")
    synth.add_argument("--seed", type=seed_type, default=0, help="global seed, 0..2**32-1 (default 0)")
    synth.add_argument("--workers", type=workers_type, default=2, help="worker processes, 1..64 (default 2)")
    synth.add_argument("--style", choices=("train", "unseen"), default="train",
                       help="object designs: training variations or the unseen test designs (subjects 16-17)")
    synth.add_argument("--no-cache", action="store_true", help="skip building the window cache and stats")
    synth.set_defaults(func=_synth)

    stats = verbs.add_parser("stats", help="print counts of a dataset folder (real or synthetic)")
    stats.add_argument("dir")
    stats.set_defaults(func=_stats)

    cache = verbs.add_parser("cache", help="precompute window caches and min-max stats beside the data")
    cache.add_argument("dir")
    cache.set_defaults(func=_cache)

    render = verbs.add_parser("render", help="render a contact sheet of sequences to a PNG")
    render.add_argument("dir")
    render.add_argument("--out", required=True, help="PNG path")
    render.add_argument("--split", default="train", choices=("train", "test"))
    render.add_argument("--count", type=int_range(1, MAX_RENDER_COUNT), default=6,
                        help=f"number of sequences, 1..{MAX_RENDER_COUNT} (different families first)")
    render.add_argument("--frames", type=int_range(1, MAX_RENDER_FRAMES), default=5,
                        help=f"poses drawn per sequence, 1..{MAX_RENDER_FRAMES} (1: the middle of the hand contact)")
    render.set_defaults(func=_render)
    parser.set_defaults(func=lambda args: parser.print_help() or 1)


def _synth(args: argparse.Namespace) -> int:
    from dechoi_ros.data.synthetic.generate import synthesize_dataset

    report = synthesize_dataset(args.out, args.sequences, args.seed, args.workers, args.style,
                                overwrite=args.overwrite)
    print(f"wrote {report['written']} sequences to {args.out} in {report['wall_seconds']} s "
          f"({len(report['dropped'])} dropped after {report['failed_attempts']} failed attempts, "
          f"{report['regenerated_sequences']} regenerated)")
    if not args.no_cache:
        _cache(argparse.Namespace(dir=args.out))
    return 0


def _stats(args: argparse.Namespace) -> int:
    from collections import Counter

    from dechoi_ros.data.fbm_loader import SPLIT_FILES, load_split

    found = False
    for split in SPLIT_FILES:
        path = Path(args.dir) / SPLIT_FILES[split]
        if not path.exists():
            continue
        found = True
        records = load_split(args.dir, split)
        if not records:
            print(f"{split}: 0 sequences")
            continue
        frames = [len(r["trans"]) for r in records]
        fam = Counter(r.get("family", "?") for r in records)
        obj = Counter(r["obj_name"] for r in records)
        subj = Counter(r["seq_name"].split("_")[0] for r in records)
        print(f"{split}: {len(records)} sequences, {sum(frames)} frames "
              f"({min(frames) / 30:.1f}-{max(frames) / 30:.1f} s, mean {sum(frames) / len(frames) / 30:.1f} s)")
        print("  subjects: " + ", ".join(f"{k} {v}" for k, v in sorted(subj.items())))
        print("  objects:  " + ", ".join(f"{k} {v}" for k, v in obj.most_common()))
        print("  families: " + ", ".join(f"{k} {v / len(records):.0%}" for k, v in fam.most_common()))
    if not found:
        raise DechoiError(f"{args.dir}: no {' or '.join(SPLIT_FILES.values())} found")
    report = Path(args.dir) / "synth_report.json"
    if report.exists():
        try:
            rep = json.loads(report.read_text())
            rep["written"], rep["requested"], rep["dropped"], rep["failed_attempts"], rep["wall_seconds"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise DechoiError(f"{report}: unreadable generator report ({type(err).__name__}: {err})") from None
        print(f"generator report: {rep['written']}/{rep['requested']} written, {len(rep['dropped'])} dropped, "
              f"{rep['failed_attempts']} failed attempts {rep.get('failure_reasons', {})}, {rep['wall_seconds']} s")
    return 0


def _cache(args: argparse.Namespace) -> int:
    from dechoi_ros.data.dataset import build_all_caches
    from dechoi_ros.data.fbm_loader import SPLIT_FILES

    if not Path(args.dir).is_dir():
        raise DechoiError(f"{args.dir}: no such dataset folder")
    if not any((Path(args.dir) / f).is_file() for f in SPLIT_FILES.values()):
        raise DechoiError(f"{args.dir}: no {' or '.join(SPLIT_FILES.values())} found")

    for path in build_all_caches(args.dir):
        print(f"wrote {path}")
    return 0


def _render(args: argparse.Namespace) -> int:
    from dechoi_ros.io_safety import ensure_writable_file
    from dechoi_ros.render.sequence import render_dataset_sheet

    ensure_writable_file(args.out, "--out")
    path = render_dataset_sheet(args.dir, args.out, split=args.split, count=args.count, frames=args.frames)
    print(f"wrote {path}")
    return 0
