"""`cosim` command line: run, reproduce, train, ablate, batch, results."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from cosim.errors import CosimError

# One BLAS thread a process unless the user chose (OpenBLAS reads it when numpy loads, so it is set before
# anything here imports numpy; study workers and `cosim world` inherit it). A study runs a cell per core, and in
# the safety filter's set algebra a second BLAS thread only adds CPU: the same bytes, measured in
# benchmarks/RESULTS.md ("BLAS threads").
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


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
    if args.env == "world":
        from cosim.train_world import train_world, world_env_config

        env_config = world_env_config(args.scenario, args.set)
        command = "cosim " + " ".join(sys.argv[1:])
        for seed in parse_seeds(args.seeds):  # one after another: libsumo is one simulation per process
            train_world(seed, env_config, Path(args.out), config, weights_dir, command=command)
        return 0
    if args.scenario or args.set:
        raise CosimError("--scenario/--set: only with --env world (the paper's env has no scenario)")
    if args.evaluate_only:
        for seed in parse_seeds(args.seeds):
            print(f"seed {seed}: {reevaluate(seed, weights_dir)['final_evaluation_nominal']}")
        return 0
    train_seeds(parse_seeds(args.seeds), Path(args.out), config, workers=args.workers, weights_dir=weights_dir,
                command="cosim " + " ".join(sys.argv[1:]))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.episode import EpisodeInterrupted, run_episode
    from cosim.progress import progress
    from cosim.runs import default_run_dir, metrics_table, prepare_run_dir, write_run
    from cosim.scenario import load_scenario
    from cosim.sumo.config import bind_run_folder

    overrides = [*args.set, "road.gui=true"] if args.gui else args.set
    scenario = load_scenario(args.scenario, overrides)
    args.gui = args.gui or bool(getattr(scenario.road, "gui", False))  # --gui and --set road.gui=true alike
    if args.gui and not scenario.road.has_route:
        raise CosimError(f"--gui: {args.scenario} has no SUMO road to show (road.kind: {scenario.road.kind!r})")
    if args.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise CosimError("--gui: sumo-gui needs a display and DISPLAY is not set (run headless without --gui)")
    if args.split or args.connect:
        require_route(scenario, args.scenario)
    if (args.tls is not None or args.insecure) and not args.connect:
        raise CosimError("--tls/--insecure: only with --connect (--split makes its own certificates)")
    if args.connect:
        from cosim.split import check_endpoint

        check_endpoint("--connect", args.connect, args.tls, args.insecure)
    out = Path(args.out) if args.out else default_run_dir(scenario)
    prepare_run_dir(out)  # before any work: a run that cannot be written is not started
    scenario = bind_run_folder(scenario, out)  # SUMO's own outputs (road.sumo_outputs) go into the run folder
    results = []
    specs = scenario.episodes()
    interrupted = None
    try:
        with world_factory(args, overrides, scenario) as world:
            for spec in progress(specs, len(specs), desc=scenario.name, unit="episode", disable=len(specs) < 4):
                results.append(run_episode(scenario, spec, world))
    except EpisodeInterrupted as exc:  # Ctrl-C: keep what ran, the interrupted episode's partial trace too
        results.append(exc.result)
        interrupted = exc.result.error
    doc = write_run(scenario, results, out, plots=not interrupted)  # interrupted: the data now, no figures
    from cosim.video import render_run, write_side_files

    write_side_files(out, results)
    for res in results:  # a long trace's chunks are in the run folder's trace.csv now
        if res.recorded is not None:
            res.recorded.discard()
    if interrupted:
        print(f"cosim: {interrupted}; partial run kept in {out}", file=sys.stderr)
        return 130
    print(metrics_table(doc["episodes"]))
    print(f"run folder: {out}")
    if args.video or args.gif:
        for path in render_run(out, gif=args.gif):
            print(f"video: {path}")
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
        opts = replace(opts, lams=(1.0, 12.0), case_c_repeats=2)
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
    errors = sum(r["errors"] for r in rows)
    if errors:  # a failed episode is never a success: counted in every table, and the batch says so
        where = ", ".join(f"{r['scenario']}/{r['variant']}" for r in rows if r["errors"])
        print(f"cosim: {errors} episode(s) failed ({where}); see results.json", file=sys.stderr)
        return 1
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
                     help="what the heatmaps show (a 2-D grid, or the study's heatmap.axes pooled over the rest): "
                          "a rate (failed, diverged, ...) or a metric mean (rmse_ey); "
                          "several comma-separated (failed,max_abs_ey)")
    _gate_args(bat)
    bat.set_defaults(func=_cmd_batch)
    res = sub.add_parser("results", help="query a study's episodes.parquet with DuckDB, or check gates on it")
    res.add_argument("dir", help="a `cosim batch` output folder (or its episodes.parquet)")
    res.add_argument("--group-by", default=None, help="comma-separated columns (default scenario,variant)")
    res.add_argument("--sql", default=None, help="a DuckDB query over the table `episodes`")
    _gate_args(res)
    res.set_defaults(func=_cmd_results)


@contextlib.contextmanager
def world_factory(args: argparse.Namespace, overrides: list[str], scenario):
    """Where the episodes' worlds live: here (`embedded_world`), or a world process (--split, --connect).

    ``--split`` makes the run's throw-away material in a folder only this user can read, removed
    after the run: the V2X signing keys (unless the scenario names a key file) and a CA with a
    certificate for each role, for the mutual-TLS link (the CA's private key never touches the disk).
    """
    from cosim.world import RemoteWorld, embedded_world

    if not (args.split or args.connect):
        yield embedded_world
        return
    from cosim.split import open_split_session, spawn_world
    from cosim.v2x_keys import Keyring
    from cosim.v2x_tls import make_tls_files, role_files
    from v2x.affinity import one_core
    from v2x.errors import V2XError

    with contextlib.ExitStack() as stack:
        proc = None
        endpoint = args.connect
        keys = None
        tls = None
        if args.split:
            import shutil
            import tempfile

            folder = Path(tempfile.mkdtemp(prefix="cosim-split-"))  # mode 0700
            stack.callback(shutil.rmtree, folder, ignore_errors=True)
            tls_dir = folder / "tls"
            tls = make_tls_files(tls_dir)["ego"]
            if scenario.v2x.enabled and scenario.v2x.keys is None:
                keys = Keyring.generate(scenario.v2x)
                keys.save(folder / "keys.json")
                overrides = [*overrides, f"v2x.keys={folder / 'keys.json'}"]
            # both processes on one core: the lockstep alternates between them
            proc, endpoint = spawn_world(args.scenario, overrides, tls_dir, cpu=stack.enter_context(one_core()))
        else:
            tls = role_files(Path(args.tls), "ego") if args.tls is not None else None
            if tls is not None:  # a certificate either side would refuse: say so now, not after Zenoh's 30 s
                from cosim.tls_probe import check_own_certificates, check_world_certificate

                check_own_certificates(tls, "ego")
                check_world_certificate(endpoint, tls)
        try:
            try:
                session = open_split_session(connect=[endpoint], tls=tls)
            except V2XError as exc:
                raise CosimError(f"--connect {endpoint}: {exc}") from None
            try:
                yield RemoteWorld(session, keys)
            finally:
                session.close()
        finally:
            if proc is not None:
                stop_child(proc, grace_s=1.0 if sys.exc_info()[0] is None else 0.2)


def require_route(scenario, path: str) -> None:
    """Split mode serves a route (its geometry crosses to the ego side): the analytic road has none."""
    if not scenario.road.has_route:
        raise CosimError(f"{path}: split mode needs a SUMO road (road.kind: sumo), got {scenario.road.kind!r}")


def stop_child(proc: subprocess.Popen, grace_s: float = 1.0) -> None:
    """Let the world process finish on its own for ``grace_s``, then end it (SIGTERM, then SIGKILL)."""
    for stop in (None, proc.terminate, proc.kill):
        if stop is not None:
            stop()
        try:
            proc.wait(timeout=grace_s)
            return
        except subprocess.TimeoutExpired:
            continue


def _cmd_keys(args: argparse.Namespace) -> int:
    from cosim.scenario import load_scenario
    from cosim.v2x_keys import Keyring

    scenario = load_scenario(args.scenario, args.set)
    out = Path(args.out)
    if out.exists() and not args.force:
        raise CosimError(f"{out}: exists (give --force to replace the keys it holds)")
    tls_dir = Path(args.tls) if args.tls is not None else None
    if tls_dir is not None and (tls_dir / "ca.pem").exists() and not args.force:
        raise CosimError(f"--tls {tls_dir}: holds certificates (give --force to replace them)")
    keys = Keyring.generate(scenario.v2x)
    keys.save(out)
    print(f"keys for {len(keys.secrets)} sources of {scenario.name}: {out} "
          "(owner-only; give both sides `--set v2x.keys=FILE`)")
    if tls_dir is not None:
        from cosim.v2x_tls import make_tls_files

        make_tls_files(tls_dir, args.host, args.days)
        print(f"TLS: a CA and the world's and the ego's certificates in {tls_dir} (owner-only): ca.pem to both "
              "hosts, world.pem/world.key to the world's, ego.pem/ego.key to the ego's; give both `--tls DIR`")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from cosim.video import render_run

    for path in render_run(Path(args.run_dir), Path(args.out) if args.out else None, args.gif, args.episode):
        print(f"video: {path}")
    return 0


def _cmd_world(args: argparse.Namespace) -> int:
    from cosim.scenario import load_scenario
    from cosim.split import check_endpoint, serve_world
    from cosim.v2x_tls import role_files

    check_endpoint("--listen", args.listen, args.tls, args.insecure)
    if args.wait_s is not None and not (math.isfinite(args.wait_s) and args.wait_s > 0.0):
        raise CosimError(f"--wait-s {args.wait_s}: expected a number of seconds > 0")
    tls = role_files(Path(args.tls), "world") if args.tls is not None else None
    if tls is not None:
        from cosim.tls_probe import check_own_certificates

        check_own_certificates(tls, "world")
    scenario = load_scenario(args.scenario, args.set)
    require_route(scenario, args.scenario)
    return serve_world(scenario, args.listen, tls, args.wait_s)


def build_parser() -> argparse.ArgumentParser:
    from cosim.ablate import DEFAULT_CONTROLLERS, DEFAULT_SCHEDULERS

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
                       help="split mode: SUMO and the V2X sources in a second process, over Zenoh mutual TLS")
    where.add_argument("--connect", default=None, metavar="ENDPOINT",
                       help="split mode against `cosim world` elsewhere, e.g. tls/10.0.0.2:7447 (with --tls)")
    run.add_argument("--tls", default=None, metavar="DIR",
                     help="--connect: the folder with ca.pem, ego.pem, ego.key (`cosim keys ... --tls DIR`)")
    run.add_argument("--insecure", action="store_true",
                     help="--connect: allow a plain tcp/ endpoint (no authentication: any peer can join)")
    run.add_argument("--video", action="store_true", help="also write video.mp4 of episode 0 (cosim render)")
    run.add_argument("--gif", action="store_true", help="also write video.gif (implies --video)")
    run.set_defaults(func=_cmd_run)

    ren = sub.add_parser("render", help="an MP4 (and GIF) of a run folder's episode: top view, HUD")
    ren.add_argument("run_dir", help="a folder written by `cosim run`")
    ren.add_argument("--episode", type=int, default=0)
    ren.add_argument("--out", default=None, help="MP4 path (default RUN_DIR/video.mp4)")
    ren.add_argument("--gif", action="store_true", help="also write a GIF beside the MP4")
    ren.set_defaults(func=_cmd_render)

    world = sub.add_parser("world", help="serve the SUMO/V2X side of a scenario to `cosim run --connect`")
    world.add_argument("scenario")
    world.add_argument("--listen", default="tls/127.0.0.1:7447", metavar="ENDPOINT")
    world.add_argument("--tls", default=None, metavar="DIR",
                       help="the folder with ca.pem, world.pem, world.key (`cosim keys ... --tls DIR`)")
    world.add_argument("--insecure", action="store_true",
                       help="allow a plain tcp/ endpoint (no authentication: any peer can join)")
    world.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    world.add_argument("--wait-s", type=float, default=None, metavar="S",
                       help="give up when no ego has come after S seconds (default: wait until it comes)")
    world.set_defaults(func=_cmd_world)

    keys = sub.add_parser("keys", help="a key file for a scenario's V2X sources (split mode across hosts)")
    keys.add_argument("scenario")
    keys.add_argument("out", help="the key file to write (owner-only permissions)")
    keys.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    keys.add_argument("--force", action="store_true", help="replace an existing key file (and certificates)")
    keys.add_argument("--tls", default=None, metavar="DIR",
                      help="also a CA and the world's and ego's TLS certificates in DIR (split mode's link)")
    keys.add_argument("--host", action="append", default=[], metavar="NAME",
                      help="a DNS name or IP the world is reached at, besides loopback (repeatable)")
    keys.add_argument("--days", type=float, default=30.0, help="how long the certificates are valid")
    keys.set_defaults(func=_cmd_keys)

    rep = sub.add_parser("reproduce", help="the paper's Tables 2-5 and Fig. 1 as degenerate scenarios")
    rep.add_argument("--out", default="runs/reproduce")
    rep.add_argument("--seeds", default="0-4", help="SAC seeds")
    rep.add_argument("--workers", type=int, default=2)
    rep.add_argument("--quick", action="store_true", help="reduced: lambda in {1, 12}, 2 noise seeds in Case C")
    rep.add_argument("--weights-dir", default=None, help="SAC actors to use (default: the committed ones)")
    rep.set_defaults(func=_cmd_reproduce)

    abl = sub.add_parser("ablate", help="scheduler variants x controllers x SAC seeds over a scenario suite")
    abl.add_argument("suite", help="a folder of scenario files or a suite YAML (scenarios: [...])")
    abl.add_argument("--schedulers", default=",".join(DEFAULT_SCHEDULERS), help="scheduler variants")
    abl.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS),
                     help="controller kinds (the scheduled ones run under every scheduler)")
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
    train.add_argument("--env", choices=("paper", "world"), default="paper",
                       help="paper: the straight-road task of the paper; world: cosim/World-v0 over --scenario files")
    train.add_argument("--scenario", action="append", default=[], metavar="FILE",
                       help="scenario file of the world env (repeatable: episodes are drawn over all of them)")
    train.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a field of every --scenario (world env)")
    train.add_argument("--evaluate-only", action="store_true",
                       help="recompute the nominal evaluation of committed actors (no training)")
    train.set_defaults(func=_cmd_train)

    from cosim.sumo.netcheck import add_parser as add_netcheck

    add_netcheck(sub)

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
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
