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


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit 2), like every other bad input.

    ``add_parser`` of its subparsers makes more of this class, so every verb behaves the same.
    """

    def error(self, message: str):  # noqa: D401 - argparse API
        from dechoi_ros.io_safety import printable

        self.exit(2, f"{self.prog}: error: {printable(message)} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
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
        print(f"dechoi {args.verb}: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except OSError as err:  # a full disk, a folder that cannot be written: the environment, not a bug
        where = f" ({err.filename})" if getattr(err, "filename", None) else ""
        print(f"dechoi {args.verb}: error: {_one_line(err.strerror or err)}{where}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"dechoi {args.verb}: error: out of memory (try smaller sizes; see the README's limits)",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


def _one_line(err) -> str:
    """An error message as one printable line (no raw control characters reach the terminal)."""
    from dechoi_ros.io_safety import printable

    return printable(" ".join(str(err).split()))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
