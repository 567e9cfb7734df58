"""What guidance costs: ``synthesize()`` guided against unguided, interleaved in one process (``dechoi bench
generators --guidance-cost``; issue 21).

Why interleaved: on a shared machine the load drifts over a run, and two variants timed one after the other would
carry that drift into their ratio. Here every round times each variant once, in turn, after one warm-up call each,
so the ratio of the medians (and the median of the per-round ratios, also reported) compares like with like. CPU
time of the process (``time.process_time``) is reported beside wall time: with one torch thread it is the steadier
figure when other jobs share the cores.

Variants: ``unguided`` (guidance and foot planting off), ``guided`` (the shipped defaults: guidance, the TG
projection, foot planting and the object floor check), and any ``--variant NAME=JSON`` of request fields (e.g.
``'mt500={"guidance": {"max_timestep": 500}}'``).
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

from dechoi_ros.errors import DechoiError
from dechoi_ros.settings import repo_relative

#: The requests timed in every round (object, goal xy in metres, instruction).
REQUESTS = (("largebox", (1.5, 0.5), "Lift the box, move the box, and put down the box."),
            ("smallbox", (1.2, -0.4), "Pick up the small box and put it down over there."),
            ("woodchair", (1.0, 0.8), "Push the chair."))
BASE_VARIANTS = {"unguided": {"guidance": False, "foot_lock": False}, "guided": {}}
#: The issue's target: guided at most this times unguided (one thread).
TARGET_RATIO = 1.25


def parse_variants(items: list[str] | None) -> dict[str, dict[str, Any]]:
    """``unguided``, ``guided`` and the ``NAME=JSON`` extras; a bad one is a one-line error."""
    out = dict(BASE_VARIANTS)
    for item in items or []:
        name, sep, text = item.partition("=")
        if not sep or not name or name in out:
            raise DechoiError(f"--variant wants a new NAME=JSON, got {item!r}")
        try:
            fields = json.loads(text)
        except ValueError as err:
            raise DechoiError(f"--variant {name}: not JSON ({err})") from None
        if not isinstance(fields, dict):
            raise DechoiError(f"--variant {name}: JSON must be a mapping of request fields, got {text!r}")
        out[name] = fields
    return out


def measure(variants: dict[str, dict[str, Any]], rounds: int, seed: int = 0, pipeline=None,
            requests=REQUESTS, progress: bool = True) -> dict[str, Any]:
    """Per variant and request, CPU and wall seconds of each round's ``synthesize()`` call."""
    from dechoi_ros.synthesis.api import load_pipeline, synthesize
    from dechoi_ros.synthesis.request import SynthesisRequest

    if rounds < 1:
        raise DechoiError(f"--rounds must be at least 1, got {rounds}")
    pipe = pipeline or load_pipeline()
    reqs = {(v, obj): SynthesisRequest.from_dict({"instruction": text, "object": obj, "goal": list(goal),
                                                  "seed": seed, **fields})
            for v, fields in variants.items() for obj, goal, text in requests}
    for req in reqs.values():  # warm-up: first-call costs (allocations, caches) stay out of the numbers
        synthesize(req, pipeline=pipe)
    times = {key: {"cpu_s": [], "wall_s": []} for key in reqs}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=rounds * len(reqs), desc="guidance cost", unit="call")
    for _ in range(rounds):
        for key, req in reqs.items():
            c0, w0 = time.process_time(), time.perf_counter()
            synthesize(req, pipeline=pipe)
            times[key]["cpu_s"].append(time.process_time() - c0)
            times[key]["wall_s"].append(time.perf_counter() - w0)
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    return {"variants": variants, "rounds": rounds, "seed": seed,
            "requests": [{"object": o, "goal": list(g), "instruction": t} for o, g, t in requests],
            "times": {f"{v}|{o}": t for (v, o), t in times.items()}}


def summarize(raw: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Per variant: median CPU / wall seconds of a request (each round's mean over the requests), their ratios to
    ``unguided``, and the median of the per-round CPU ratios."""
    objects = [r["object"] for r in raw["requests"]]
    per_round: dict[str, dict[str, list[float]]] = {}
    for v in raw["variants"]:
        rows = [raw["times"][f"{v}|{o}"] for o in objects]
        per_round[v] = {k: [statistics.fmean(r[k][i] for r in rows) for i in range(raw["rounds"])]
                        for k in ("cpu_s", "wall_s")}
    base = per_round["unguided"]
    out = {}
    for v, t in per_round.items():
        cpu, wall = statistics.median(t["cpu_s"]), statistics.median(t["wall_s"])
        out[v] = {"cpu_s": cpu, "wall_s": wall, "cpu_ratio": cpu / statistics.median(base["cpu_s"]),
                  "wall_ratio": wall / statistics.median(base["wall_s"]),
                  "cpu_ratio_rounds": statistics.median(a / b for a, b in zip(t["cpu_s"], base["cpu_s"]))}
    return out


def write_report(raw: dict[str, Any], summary: dict[str, dict[str, float]], machine: dict[str, Any],
                 command: str, out: Path) -> list[Path]:
    """``out`` (Markdown) and the raw numbers beside it (``.json``)."""
    from dechoi_ros.io_safety import atomic_write_json, atomic_write_text

    load = ", ".join(f"{x:.2f}" for x in machine["loadavg_start"])
    end = ", ".join(f"{x:.2f}" for x in machine.get("loadavg_end", ()))
    lines = ["# Guidance cost: guided vs unguided `synthesize()`, one process, interleaved", "",
             f"Command: `{command}`",
             f"Machine: {machine['machine']}, {machine['cpu'] or 'cpu ?'}, `nproc` {machine['nproc']}, torch threads "
             f"{raw['threads']}, torch {raw['torch']}; load average at start {load}, at the end {end}. "
             f"Commit: {machine['commit'] or '-'}.",
             f"Requests per round: {', '.join(r['object'] for r in raw['requests'])} (dpm-10, seed {raw['seed']}); "
             f"{raw['rounds']} rounds after one warm-up call per variant and request; a round's figure is the mean "
             f"over its requests, the table the median over rounds.", "",
             "| variant | request fields | CPU s (median) | wall s (median) | CPU / unguided | wall / unguided | "
             "per-round CPU ratio (median) |", "|---|---|---:|---:|---:|---:|---:|"]
    for v, s in summary.items():
        fields = json.dumps(raw["variants"][v]) if raw["variants"][v] else "(shipped defaults)"
        lines.append(f"| {v} | `{fields}` | {s['cpu_s']:.3f} | {s['wall_s']:.3f} | {s['cpu_ratio']:.2f} | "
                     f"{s['wall_ratio']:.2f} | {s['cpu_ratio_rounds']:.2f} |")
    g = summary["guided"]
    verdict = "met" if g["cpu_ratio"] <= TARGET_RATIO else "missed"
    lines += ["", f"Target (issue 21): guided <= {TARGET_RATIO}x unguided with one thread: "
                  f"{g['cpu_ratio']:.2f}x CPU, {g['wall_ratio']:.2f}x wall: {verdict}.", ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    md = atomic_write_text(out, "\n".join(lines) + "\n")
    js = atomic_write_json(out.with_suffix(".json"), {"command": command, "machine": machine, "summary": summary,
                                                      **raw}, indent=1)
    return [Path(md), Path(js)]


def main(argv: list[str] | None = None) -> int:
    import os
    import shlex

    ap = argparse.ArgumentParser(prog="dechoi bench generators --guidance-cost", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds after the warm-up (default 7)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variant", action="append", metavar="NAME=JSON",
                    help="another variant: request fields as JSON, e.g. 'mt500={\"guidance\": {\"max_timestep\": 500}}'")
    ap.add_argument("--out", default="docs/results/guidance_cost.md", help="Markdown page; the .json beside it")
    ap.add_argument("--no-progress", dest="progress", action="store_false")
    args = ap.parse_args(argv)
    if args.threads < 1:
        raise DechoiError(f"--threads must be at least 1, got {args.threads}")
    import torch

    from dechoi_ros.experiments.machine import machine_info

    torch.set_num_threads(args.threads)
    variants = parse_variants(args.variant)
    machine = machine_info()
    raw = measure(variants, args.rounds, args.seed, progress=args.progress)
    raw.update(threads=torch.get_num_threads(), torch=torch.__version__)
    machine["loadavg_end"] = os.getloadavg()
    summary = summarize(raw)
    command = "dechoi bench generators --guidance-cost " + " ".join(shlex.quote(a) for a in (argv or []))
    paths = write_report(raw, summary, machine, command.strip(), Path(args.out))
    for v, s in summary.items():
        print(f"{v:12s} CPU {s['cpu_s']:.3f} s  wall {s['wall_s']:.3f} s  x{s['cpu_ratio']:.2f} CPU  "
              f"x{s['wall_ratio']:.2f} wall")
    print("wrote " + ", ".join(repo_relative(p) for p in paths))
    return 0
