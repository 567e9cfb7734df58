"""``dechoi bench TARGET [options]``: every speed benchmark behind one verb.

Each target forwards its options to the benchmark that owns it, so the numbers
committed under docs/results/ come from the same code a user runs:

* ``generators``: time one 120-frame interaction (both generators, batch 1) per
  sampler and step count, with quality side by side (``dechoi_ros.experiments.speed``);
  ``generators --guidance-cost``: ``synthesize()`` guided vs unguided, interleaved in one process, as ratios
  (``dechoi_ros.experiments.guidance_cost``; docs/results/guidance_cost.md);
* ``planning``: DynaPlan vs static A* on seeded scenarios (``dechoi plan bench``);
* ``predictor``: one Social-STGCNN prediction for N counterparts (``dechoi predictor bench``);
* ``ros``: the live ROS 2 graph through its topics, both launch modes: goal -> joint_trajectory,
  start-up, re-plan and predictor latency, memory (``dechoi_ros.experiments.ros_bench``; docs/results/ros_bench.md).
"""
from __future__ import annotations

import argparse

TARGETS = ("generators", "planning", "predictor", "ros")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bench", help="speed benchmarks: generators, planning, predictor, ros",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("target", choices=TARGETS, help="what to measure")
    parser.add_argument("options", nargs=argparse.REMAINDER,
                        help="options of that benchmark (see 'dechoi bench TARGET --help')")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    options = list(args.options)
    if args.target == "generators" and "--guidance-cost" in options:
        from dechoi_ros.experiments.guidance_cost import main as cost_main

        options.remove("--guidance-cost")
        return int(cost_main(options) or 0)
    if args.target == "generators":
        from dechoi_ros.experiments.speed import main as speed_main

        return int(speed_main(options) or 0)
    if args.target == "ros":
        from dechoi_ros.cli import OneLineParser
        from dechoi_ros.experiments.ros_bench import main as ros_main

        return int(ros_main(options, parser_class=OneLineParser) or 0)
    from dechoi_ros.cli import build_parser

    verb = "plan" if args.target == "planning" else "predictor"
    forwarded = build_parser().parse_args([verb, "bench", *options])
    return int(forwarded.func(forwarded) or 0)
