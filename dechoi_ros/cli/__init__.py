"""The ``dechoi`` command: one verb per job (data, demo, train, eval, bench, ...).

Each module in this package that defines ``register(subparsers)`` adds its verbs;
handlers import their heavy dependencies lazily so ``dechoi --help`` stays fast.
A :class:`~dechoi_ros.errors.DechoiError` is printed as one line (exit 2).
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
from typing import Sequence

from dechoi_ros import __version__
from dechoi_ros.errors import DechoiError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dechoi",
        description=(
            "Synthesize full-body human-object interactions (DecHOI). "
            "Run 'dechoi VERB --help' for the options of each verb."
        ),
    )
    parser.add_argument("--version", action="version", version=f"dechoi_ros {__version__}")
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        result = args.func(args)
    except DechoiError as err:
        print(f"dechoi {args.verb}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
