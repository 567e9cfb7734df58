"""``dechoi synthesize --request request.yaml --out DIR``: run a request file (YAML or JSON)."""
from __future__ import annotations

import argparse


def register(subparsers) -> None:
    from dechoi_ros.cli.demo import add_generation_options

    p = subparsers.add_parser("synthesize", help="synthesize interactions from a request file",
                              description=__doc__ + " See dechoi_ros/synthesis/request.py for the fields.")
    p.add_argument("--request", required=True, metavar="FILE", help="request .yaml/.yml/.json")
    add_generation_options(p)
    p.set_defaults(func=handler, out=None)


def handler(args: argparse.Namespace) -> int:
    from dechoi_ros.cli.demo import run_request
    from dechoi_ros.synthesis.request import SynthesisRequest

    if args.out is None:
        args.out = "out/synthesis"
    return run_request(SynthesisRequest.load(args.request), args)
