"""``dechoi plan``: scene grids, single DynaPlan episodes and the planning benchmark."""
from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("plan", help="DynaPlan: scene grids, episodes, benchmark",
                                   description="Scene grids, DynaPlan episodes around moving counterparts, and the"
                                               " planning benchmark.")
    sub = parser.add_subparsers(dest="plan_cmd", metavar="CMD", required=True)

    scene = sub.add_parser("scene", help="project a procedural scene (or a mesh file) to a grid and draw it")
    scene.add_argument("--seed", type=int, default=0, help="procedural scene seed (ignored with --mesh)")
    scene.add_argument("--mesh", help="a scene mesh file (.ply/.glb/.obj) instead of a procedural scene")
    scene.add_argument("--up-axis", choices=("z", "y"), default="z", help="up axis of --mesh (Replica: y)")
    scene.add_argument("--resolution", type=float, default=0.05, help="cell size in metres")
    scene.add_argument("--margin", type=float, default=0.3, help="safety margin in metres")
    scene.add_argument("--export-mesh", help="also write the scene mesh here (.glb/.ply)")
    scene.add_argument("--out", required=True, help="PNG to write")
    scene.set_defaults(func=_scene)

    ep = sub.add_parser("episode", help="run one seeded scenario with DynaPlan and the static plan, draw it")
    ep.add_argument("--seed", type=int, default=0)
    ep.add_argument("--counterparts", type=int, default=1)
    ep.add_argument("--predictor", default="cv", help="registered predictor name (cv, cv-gauss, ...)")
    ep.add_argument("--risk-mode", choices=("auto", "points", "gaussian"), default="auto")
    ep.add_argument("--out", required=True, help="PNG to write")
    ep.set_defaults(func=_episode)

    bench = sub.add_parser("bench", help="DynaPlan vs static A* on seeded scenarios; Markdown + CSV + PNGs")
    bench.add_argument("--out", default="docs/results", help="folder for planning_bench.md/.csv and planning/*.png")
    bench.add_argument("--single", type=int, default=100, help="scenarios with one counterpart")
    bench.add_argument("--multi", type=int, default=90, help="scenarios with two or three counterparts")
    bench.add_argument("--predictor", default="cv", help="registered predictor name (cv, cv-gauss, ...)")
    bench.add_argument("--risk-mode", choices=("auto", "points", "gaussian"), default="auto")
    bench.add_argument("--pngs", type=int, default=3, help="pictures per table")
    bench.add_argument("--seed", type=int, default=0, help="first scenario seed")
    bench.add_argument("--name", default="planning_bench", help="report file stem (NAME.md, NAME.csv)")
    bench.set_defaults(func=_bench)

    cmp_ = sub.add_parser("compare", help="compare benchmark runs (predictors, risk maps) on their shared scenarios")
    cmp_.add_argument("--out", default="docs/results", help="folder holding the runs' NAME_episodes.csv")
    cmp_.add_argument("--runs", nargs="+", required=True, help="run names (the --name of each 'plan bench')")
    cmp_.add_argument("--name", default="planning_compare", help="report file stem")
    cmp_.set_defaults(func=_compare)


def _scene(args: argparse.Namespace) -> int:
    from dechoi_ros.planning.grid import inflate, project_scene
    from dechoi_ros.planning.plot import plot_grid
    from dechoi_ros.planning.scene import load_scene_mesh, procedural_scene

    if args.mesh:
        scene = load_scene_mesh(args.mesh, up_axis=args.up_axis)
        title = f"{args.mesh}"
    else:
        built = procedural_scene(args.seed)
        scene = built.scene
        title = f"procedural scene {args.seed}: {len(built.rooms)} room(s), {len(built.doors)} door(s), " \
                f"{len(built.furniture)} pieces"
    raw = project_scene(scene, resolution=args.resolution)
    grid = inflate(raw, args.margin)
    if args.export_mesh:
        scene.export(args.export_mesh)
    out = plot_grid(grid, args.out, raw=raw, title=f"{title} ({grid.shape[0]} x {grid.shape[1]} cells)")
    print(f"grid {grid.shape[0]} x {grid.shape[1]} at {args.resolution} m, {raw.occupied.mean():.1%} blocked, "
          f"{grid.occupied.mean():.1%} with the {args.margin} m margin -> {out}")
    return 0


def _episode(args: argparse.Namespace) -> int:
    from dechoi_ros.planning.dynaplan import DynaPlanConfig, simulate
    from dechoi_ros.planning.plot import plot_episode
    from dechoi_ros.planning.prediction import make_predictor
    from dechoi_ros.planning.scenarios import make_scenario

    sc = make_scenario(args.seed, args.counterparts)
    cfg = DynaPlanConfig(risk_mode=args.risk_mode)
    static = simulate(sc.grid, sc.start, sc.goal, sc.counterparts, None, replan=False, config=cfg)
    dyn = simulate(sc.grid, sc.start, sc.goal, sc.counterparts, make_predictor(args.predictor), config=cfg)
    out = plot_episode(sc.grid, dyn, args.out, raw=sc.raw_grid, static_result=static,
                       title=f"seed {args.seed}, {args.counterparts} counterpart(s), predictor {args.predictor}")
    for e in dyn.events:
        print(f"t={e.time:4d} {e.kind:11s} wait={e.wait_steps:3d} cost={e.cost:.3f}")
    print(f"DynaPlan: reached={dyn.reached} collided={dyn.collided} length ratio={dyn.length_ratio:.3f} "
          f"wait={dyn.wait_seconds:.2f} s; static A*: collided={static.collided} -> {out}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from dechoi_ros.planning.bench import run_benchmark

    res = run_benchmark(args.out, n_single=args.single, n_multi=args.multi, predictor=args.predictor,
                        risk_mode=args.risk_mode, n_png=args.pngs, seed0=args.seed,
                        name=args.name)
    for s in res["summary"]:
        print(f"{s['table']:17s} {s['method']:18s} success {s['success_rate']:.1%} collision {s['collision_rate']:.1%}"
              f" length x{s['length_ratio_mean']:.3f} wait {s['wait_s_mean']:.2f} s"
              f" re-plan {s['replan_ms_median']:.1f}/{s['replan_ms_p95']:.1f} ms wall,"
              f" {s['replan_cpu_ms_median']:.1f}/{s['replan_cpu_ms_p95']:.1f} ms CPU (median/p95)")
    print(f"wrote {args.out}/{args.name}.md ({res['wall_s']:.0f} s)")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from dechoi_ros.planning.bench import compare_runs

    out = compare_runs(args.out, args.runs, args.name)
    print(out.read_text())
    return 0
