"""`cosim` command line: run, reproduce, train, ablate, batch, results."""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from cosim.errors import CosimError


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0..4]; '0,2,3' -> [0, 2, 3]."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                lo, hi = part.split("-")
                seeds.extend(range(int(lo), int(hi) + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise CosimError(f"--seeds: expected a list like '0-4' or '0,2,3', got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise CosimError(f"--seeds: expected non-negative integers, got {text!r}")
    return seeds


def _cmd_train(args: argparse.Namespace) -> int:
    from controllers.sac.train import TrainConfig, reevaluate, train_seeds

    config = TrainConfig(total_timesteps=args.steps)
    weights_dir = Path(args.weights_dir) if args.weights_dir else None
    if args.evaluate_only:
        for seed in parse_seeds(args.seeds):
            print(f"seed {seed}: {reevaluate(seed, weights_dir)['final_evaluation_nominal']}")
        return 0
    train_seeds(parse_seeds(args.seeds), Path(args.out), config, workers=args.workers, weights_dir=weights_dir,
                command="cosim " + " ".join(sys.argv[1:]))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.episode import run_episode
    from cosim.runs import default_run_dir, metrics_table, write_run
    from cosim.scenario import load_scenario

    overrides = [*args.set, "road.gui=true"] if args.gui else args.set
    scenario = load_scenario(args.scenario, overrides)
    if args.gui and scenario.road.kind != "sumo":
        raise CosimError(f"--gui: {args.scenario} has no SUMO road to show (road.kind: {scenario.road.kind!r})")
    if args.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise CosimError("--gui: sumo-gui needs a display and DISPLAY is not set (run headless without --gui)")
    if (args.split or args.connect) and scenario.road.kind != "sumo":
        raise CosimError(f"{args.scenario}: split mode needs a SUMO road (road.kind: sumo), got {scenario.road.kind!r}")
    out = Path(args.out) if args.out else default_run_dir(scenario)
    results = []
    specs = scenario.episodes()
    with world_session(args, overrides) as session:
        for spec in progress(specs, desc=scenario.name, disable=len(specs) < 4):
            results.append(run_episode(scenario, spec, session))
    doc = write_run(scenario, results, out)
    print(metrics_table(doc["episodes"]))
    print(f"run folder: {out}")
    failed = [r.error for r in results if r.error]
    if failed:
        raise CosimError(f"{failed[0]} (partial trace kept in {out})")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from cosim.reproduce import ReproduceOptions, reproduce

    opts = ReproduceOptions(seeds=tuple(parse_seeds(args.seeds)), workers=args.workers,
                            weights_dir=Path(args.weights_dir) if args.weights_dir else None)
    if args.quick:
        opts = replace(opts, lambdas=(1.0, 12.0), case_c_repeats=2)
    out = Path(args.out)
    reproduce(out, opts)
    print((out / "report.md").read_text())
    print(f"report: {out / 'report.md'}")
    return 0


def _cmd_ablate(args: argparse.Namespace) -> int:
    from cosim.ablate import AblationPlan, ablate, markdown, suite_files

    plan = AblationPlan(
        scenarios=suite_files(Path(args.suite)),
        schedulers=tuple(s for s in args.schedulers.split(",") if s),
        controllers=tuple(c for c in args.controllers.split(",") if c),
        seeds=tuple(parse_seeds(args.seeds)),
        overrides=tuple(args.set),
    )
    out = Path(args.out) if args.out else Path("runs") / f"ablate-{Path(args.suite).stem}"
    rows = ablate(plan, out, workers=args.workers)
    print(markdown(rows))
    print(f"results: {out / 'results.md'}")
    return 0


def _cmd_batch(args: argparse.Namespace) -> int:
    from cosim.study import load_study
    from cosim.study_run import failure_summary, run_study

    study = load_study(args.study)
    gates = _load_gates(args)
    out = Path(args.out) if args.out else Path("runs") / f"study-{study.spec.name}"
    try:
        outcome = run_study(study, out, workers=args.workers, backend=args.backend, address=args.address,
                            retry_errors=not args.no_retry_errors, heatmap_metric=args.heatmap)
    except KeyboardInterrupt:
        print(f"cosim: interrupted; finished cells are in {out / 'store'}: rerun the same command to resume",
              file=sys.stderr)
        return 130
    print(f"{len(study.cells)} cells ({outcome.batch.computed} computed now), {outcome.frame.n} episodes: "
          f"{out / 'episodes.parquet'}, {out / 'report.md'}")
    code = 0
    if outcome.batch.failed:
        print(failure_summary(outcome.batch), file=sys.stderr)
        code = 1
    if gates is not None:
        code = max(code, _check_gates(args, gates, outcome.frame, study.spec.name))
    return code


def _load_gates(args: argparse.Namespace):
    from cosim.gates import load_gates

    if args.check is None:
        if args.junit or args.summary:
            raise CosimError("--junit/--summary: they report gates, give --check GATES.yaml")
        return None
    return load_gates(args.check)


def _check_gates(args: argparse.Namespace, gates, frame, suite: str) -> int:
    from cosim.gates import evaluate, junit, markdown

    results = evaluate(gates, frame)
    table = markdown(results)
    print(table)
    if args.summary:
        Path(args.summary).write_text(table)
    if args.junit:
        Path(args.junit).write_bytes(junit(results, suite))
    return 0 if all(r["passed"] for r in results) else 1


def _cmd_results(args: argparse.Namespace) -> int:
    from cosim.results_store import markdown_table, query, read_table
    from cosim.study_report import Frame

    out = Path(args.dir)
    gates = _load_gates(args)
    if gates is not None:
        table = read_table(out)
        suite = (table.schema.metadata or {}).get(b"cosim.study", b"study").decode()
        return _check_gates(args, gates, Frame.from_table(table), suite)
    group_by = [c for c in args.group_by.split(",") if c] if args.group_by else None
    names, rows = query(out, args.sql, group_by)
    print(markdown_table(names, rows), end="")
    return 0


def _gate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--check", default=None, metavar="GATES.yaml", help="assert gates on the group statistics")
    p.add_argument("--junit", default=None, metavar="FILE", help="write the gates as JUnit XML")
    p.add_argument("--summary", default=None, metavar="FILE", help="write the gates' Markdown table")


def add_batch_parsers(sub) -> None:
    """`cosim batch` and `cosim results`."""
    bat = sub.add_parser("batch", help="a study (scenarios x variants x grid/sampled draws) in parallel, resumable")
    bat.add_argument("study", help="study YAML file")
    bat.add_argument("--out", default=None, help="default runs/study-<name>")
    bat.add_argument("--workers", type=int, default=2, help="processes (local) or CPUs of a private Ray instance")
    bat.add_argument("--backend", default="local", choices=("local", "ray"))
    bat.add_argument("--address", default=None, help="ray: join a cluster, 'auto' or HOST:PORT")
    bat.add_argument("--no-retry-errors", action="store_true", help="keep errored cells instead of rerunning them")
    bat.add_argument("--heatmap", default="failed", metavar="METRIC",
                     help="what 2-D grid heatmaps show: a rate (failed, diverged, ...) or a metric mean (rmse_ey)")
    _gate_args(bat)
    bat.set_defaults(func=_cmd_batch)
    res = sub.add_parser("results", help="query a study's episodes.parquet with DuckDB, or check gates on it")
    res.add_argument("dir", help="a `cosim batch` output folder (or its episodes.parquet)")
    res.add_argument("--group-by", default=None, help="comma-separated columns (default scenario,variant)")
    res.add_argument("--sql", default=None, help="a DuckDB query over the table `episodes`")
    _gate_args(res)
    res.set_defaults(func=_cmd_results)


@contextlib.contextmanager
def world_session(args: argparse.Namespace, overrides: list[str]):
    """None (everything in this process), or a Zenoh session to the world process (--split, --connect)."""
    if not (args.split or args.connect):
        yield None
        return
    from cosim.split import spawn_world
    from v2x.affinity import one_core
    from v2x.errors import V2XError
    from v2x.sessions import open_session

    with contextlib.ExitStack() as stack:
        proc = None
        endpoint = args.connect
        if args.split:  # both processes on one core: the lockstep alternates between them
            proc, endpoint = spawn_world(args.scenario, overrides, cpu=stack.enter_context(one_core()))
        try:
            try:
                session = open_session(connect=[endpoint])
            except V2XError as exc:
                raise CosimError(f"--connect {endpoint}: {exc}") from None
            try:
                yield session
            finally:
                session.close()
        finally:
            if proc is not None:
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()


def _cmd_world(args: argparse.Namespace) -> int:
    from cosim.split import serve_world

    return serve_world(args.scenario, args.set, args.listen)


def progress(items, desc: str, disable: bool = False):
    from tqdm import tqdm

    return tqdm(items, desc=desc, disable=disable, file=sys.stderr, leave=False)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario and write its run folder")
    run.add_argument("scenario", help="scenario YAML file")
    run.add_argument("--out", default=None, help="run folder (default runs/<scenario>-<hash>)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario field, e.g. --set controller.kind=mpc (repeatable)")
    run.add_argument("--gui", action="store_true", help="show the run in sumo-gui (TraCI; SUMO roads only)")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--split", action="store_true",
                       help="split mode: SUMO and the V2X sources in a second process, over Zenoh TCP")
    where.add_argument("--connect", default=None, metavar="ENDPOINT",
                       help="split mode against `cosim world` elsewhere, e.g. tcp/10.0.0.2:7447")
    run.set_defaults(func=_cmd_run)

    world = sub.add_parser("world", help="serve the SUMO/V2X side of a scenario to `cosim run --connect`")
    world.add_argument("scenario")
    world.add_argument("--listen", default="tcp/127.0.0.1:7447", metavar="ENDPOINT")
    world.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    world.set_defaults(func=_cmd_world)

    rep = sub.add_parser("reproduce", help="the paper's Tables 2-5 and Fig. 1 as degenerate scenarios")
    rep.add_argument("--out", default="runs/reproduce")
    rep.add_argument("--seeds", default="0-4", help="SAC seeds")
    rep.add_argument("--workers", type=int, default=2)
    rep.add_argument("--quick", action="store_true", help="reduced: lambda in {1, 12}, 2 noise seeds in Case C")
    rep.add_argument("--weights-dir", default=None, help="SAC actors to use (default: the committed ones)")
    rep.set_defaults(func=_cmd_reproduce)

    abl = sub.add_parser("ablate", help="scheduler variants x controllers x SAC seeds over a scenario suite")
    abl.add_argument("suite", help="a folder of scenario files or a suite YAML (scenarios: [...])")
    abl.add_argument("--schedulers", default="fixed,state,v2x,residual,all,oracle")
    abl.add_argument("--controllers", default="hybrid,mpc")
    abl.add_argument("--seeds", default="0", help="SAC seeds, e.g. 0-4")
    abl.add_argument("--workers", type=int, default=2)
    abl.add_argument("--out", default=None, help="default runs/ablate-<suite>")
    abl.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override for every scenario")
    abl.set_defaults(func=_cmd_ablate)

    train = sub.add_parser("train", help="train SAC policies (the paper's setup), resumable")
    train.add_argument("--seeds", default="0-4")
    train.add_argument("--steps", type=int, default=150_000, help="total environment steps per seed")
    train.add_argument("--workers", type=int, default=2, help="seeds trained in parallel (one core each)")
    train.add_argument("--out", default="runs/train", help="checkpoints, monitor.csv, progress.log")
    train.add_argument("--weights-dir", default=None, help="where actors + provenance go (default: package weights)")
    train.add_argument("--evaluate-only", action="store_true",
                       help="recompute the nominal evaluation of committed actors (no training)")
    train.set_defaults(func=_cmd_train)
    add_batch_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except CosimError as exc:
        print(f"cosim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
