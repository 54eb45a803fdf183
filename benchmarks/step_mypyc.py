"""The step's modules compiled with mypyc, as written: is the trace the same, and how much cheaper is a step?

An experiment, not a build option. It copies the tracked files into a temporary tree, makes the
few edits mypyc needs there (below), compiles `MODULES` with mypyc, checks that wet_curve, spoofed
and insider_alone give the same digest as this tree (every trace column, the V2X summary, counters
and metrics), then measures both trees: main-thread instructions per step under callgrind
(`step_instructions.py`, if valgrind is there) and CPU per step, `step_cpu.py --modes embedded`,
in `--pairs` interleaved pairs.

What mypyc needs that the code does not give it, done in the copy only:
- pydantic models (`Params`) move to a sibling module: a compiled class body checks each
  annotated default against its annotation, and a `Field(...)` is not a float;
- `EgoV2XStatus.trace`'s `msgspec.field` default is dropped (it is always passed);
- `RouteLocator` ranges over numpy integers where mypy infers `int`;
- Zenoh's stub types `matching_status` as `bool`; it is an object;
- `v2x/inbox.py` stays interpreted: its `_thread` attribute becomes the C field `__thread`, a
  GCC keyword (a mypyc bug);
- mypy's type errors that do not stop compiling are silenced (`MYPY_CONFIG`: mostly pydantic
  constructors, which mypy reads without pydantic's plugin, and Optional attributes), and so is
  GCC's warning on `x != x`, the NaN tests.

Needs `pip install mypy==2.4.1` and a C compiler. Run: `python benchmarks/step_mypyc.py [--pairs 5]`.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from importlib.util import find_spec
from pathlib import Path

from step_cpu import parse_rates

ROOT = Path(__file__).resolve().parents[1]
MODULES = (
    "v2x/world_model.py", "v2x/pipeline.py", "v2x/sources.py", "v2x/channel.py", "v2x/security.py",
    "v2x/lockstep.py", "v2x/bus.py", "v2x/misbehaviour.py", "cosim/v2x_link.py",
    "controllers/schedulers/scheduled.py", "controllers/friction_evidence.py", "controllers/hybrid.py",
    "controllers/sac/policy.py", "controllers/sac/inference.py", "cosim/plant.py",
    "cosim/sumo/bridge.py", "cosim/sumo/road.py",
)
EDITS = (  # (file, text, replacement) in the copy
    ("cosim/v2x_link.py", "trace: dict[str, float] = msgspec.field(default_factory=dict)", "trace: dict[str, float]"),
    ("cosim/v2x_link.py", "cell_m).astype(int)\n", "cell_m).astype(int).tolist()\n"),
    ("cosim/v2x_link.py", "range(lo[j, 0], hi[j, 0] + 1)", "range(lo[j][0], hi[j][0] + 1)"),
    ("cosim/v2x_link.py", "range(lo[j, 1], hi[j, 1] + 1)", "range(lo[j][1], hi[j][1] + 1)"),
    ("v2x/bus.py", "status = publisher.matching_status\n", "status: object = getattr(publisher, 'matching_status')\n"),
)
MYPY_CONFIG = """[mypy]
ignore_missing_imports = True
follow_imports = silent
disable_error_code = call-arg, union-attr, operator, assignment, arg-type, attr-defined, var-annotated,
    return-value, misc, index, override, no-redef
"""
SCENARIOS = ("scenarios/wet_curve.yaml", "scenarios/spoofed.yaml", "scenarios/insider_alone.yaml")


def digest() -> dict[str, str]:
    """Per scenario, a hash of every trace column, the V2X summary, counters, error and metrics of episode 0."""
    import numpy as np

    from cosim.episode import run_episode
    from cosim.scenario import load_scenario

    out = {}
    for path in SCENARIOS:
        scenario = load_scenario(path)
        res = run_episode(scenario, scenario.episodes()[0])
        h = hashlib.sha256()
        for column in sorted(res.trace):
            h.update(column.encode())
            h.update(np.asarray(res.trace[column], dtype=float).tobytes())
        h.update(json.dumps([res.summary, res.counters, res.error], sort_keys=True, default=str).encode())
        h.update(json.dumps(res.metrics, sort_keys=True, default=str).encode())
        out[path] = h.hexdigest()[:16]
    return out


def move_params_out(tree: Path, module: str) -> None:
    """Move the module's top-level ``Params`` subclasses into ``<module>_params.py`` and import them back."""
    path = tree / module
    src = path.read_text()
    lines = src.splitlines(keepends=True)
    body = ast.parse(src).body
    imports = [n for n in body if isinstance(n, (ast.Import, ast.ImportFrom))]
    models = [n for n in body if isinstance(n, ast.ClassDef)
              and any(isinstance(b, ast.Name) and b.id == "Params" for b in n.bases)]
    if not models:
        return
    spans = [((c.decorator_list[0] if c.decorator_list else c).lineno - 1, c.end_lineno) for c in models]
    header = "\n".join(ast.get_source_segment(src, n) for n in imports)
    (path.parent / f"{path.stem}_params.py").write_text(
        header + "\n\n\n" + "\n\n".join("".join(lines[a:b]) for a, b in spans))
    package = ".".join(Path(module).parent.parts)
    lines[max(n.end_lineno for n in imports) - 1] += (
        f"from {package}.{path.stem}_params import {', '.join(c.name for c in models)}\n")
    dropped = {i for a, b in spans for i in range(a, b)}
    path.write_text("".join(line for i, line in enumerate(lines) if i not in dropped))


def build_compiled_tree(tree: Path, modules: tuple[str, ...]) -> None:
    """Copy this tree's tracked files into ``tree`` and compile ``modules`` there in place."""
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    for name in filter(None, tracked.split("\0")):
        if not (ROOT / name).exists():  # deleted in the working tree, not yet committed
            continue
        (tree / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, tree / name)
    for module in modules:
        move_params_out(tree, module)
    for name, text, replacement in EDITS:
        source = (tree / name).read_text()
        if text not in source:
            raise SystemExit(f"step_mypyc.py: {name} no longer contains {text.strip()!r}: update EDITS")
        (tree / name).write_text(source.replace(text, replacement))
    (tree / "mypyc.ini").write_text(MYPY_CONFIG)
    env = {**os.environ, "CFLAGS": "-Wno-tautological-compare"}  # x != x, the NaN tests, is not an error
    print(f"mypyc: compiling {len(modules)} modules in {tree} ...", flush=True)
    build = subprocess.run([sys.executable, "-m", "mypyc", "--config-file", "mypyc.ini", *modules], cwd=tree,
                           env=env, capture_output=True, text=True)
    if build.returncode != 0:
        raise SystemExit(f"mypyc failed:\n{build.stdout[-3000:]}{build.stderr[-3000:]}")


def run_in(tree: Path, *args: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    run = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed in {tree}:\n{run.stderr[-3000:]}")
    return run.stdout


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pairs", type=int, default=5, help="interleaved step_cpu.py pairs (0: none)")
    parser.add_argument("--digest", action="store_true", help=argparse.SUPPRESS)  # the child's work
    args = parser.parse_args()
    if args.pairs < 0:
        parser.error("--pairs must be >= 0")
    if args.digest:
        print(json.dumps(digest()))
        return
    if find_spec("mypyc") is None:
        raise SystemExit("step_mypyc.py needs mypyc: pip install mypy==2.4.1")
    with tempfile.TemporaryDirectory(prefix="cosim-mypyc-") as tmp:
        tree = Path(tmp)
        build_compiled_tree(tree, MODULES)
        trees = {"interpreted": ROOT, "mypyc": tree}
        digests = {name: run_in(t, "benchmarks/step_mypyc.py", "--digest").strip() for name, t in trees.items()}
        if len(set(digests.values())) != 1:
            raise SystemExit(f"the compiled tree's results differ: {digests}")
        print(f"digests: the same, {digests['mypyc']}", flush=True)
        if shutil.which("valgrind"):
            for name, t in trees.items():
                said = run_in(t, "benchmarks/step_instructions.py").splitlines()
                print(f"{name}: {said[1]}", *said[2:said.index('  top objects:')], sep="\n", flush=True)
        if args.pairs:
            print_cpu_pairs(trees, args.pairs)


def print_cpu_pairs(trees: dict[str, Path], pairs: int) -> None:
    """CPU per step of each tree's embedded episode, ``pairs`` runs each, interleaved."""
    cpu: dict[str, list[float]] = {name: [] for name in trees}
    for _ in range(pairs):
        for name, t in trees.items():
            said = run_in(t, "benchmarks/step_cpu.py", "--repeats", "1", "--modes", "embedded")
            cpu[name].append(parse_rates(said)[0])
    for name, values in cpu.items():
        print(f"{name:>12}: CPU per step, median of {pairs}: {statistics.median(values):.1f} us "
              f"({', '.join(f'{v:.0f}' for v in values)})")


if __name__ == "__main__":
    main()
