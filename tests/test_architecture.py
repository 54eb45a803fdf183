"""The code's shape: no import cycles, the dependency direction, one base per library, kind facts on the kinds."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
from pathlib import Path

from pydantic import BaseModel

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cosim", "controllers", "v2x")


def project_modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            mods[".".join(parts)] = path
    return mods


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """Every project module `name` imports, at module level or inside functions."""
    out = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def graph() -> dict[str, set[str]]:
    mods = project_modules()
    return {name: imports_of(name, path, set(mods)) for name, path in mods.items()}


def test_no_import_cycle_inside_cosim():
    g = {m: {d for d in deps if d.startswith("cosim")} for m, deps in graph().items() if m.startswith("cosim")}
    g = {m: {d for d in deps if not m.startswith(d + ".") and d != "cosim"} for m, deps in g.items()}  # packages
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(g.get(m, ())):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d] if d in stack else [m, d])
            elif d not in state:
                visit(d, [*stack, d])
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m, [m])
    assert not cycles, f"import cycles inside cosim/: {cycles}"


def test_the_dependency_direction_holds():
    g = graph()
    wrong = [(m, d) for m, deps in g.items() for d in deps
             if (m.startswith("controllers") and d.split(".")[0] in ("cosim", "v2x"))
             or (m.startswith("v2x") and d.split(".")[0] in ("cosim", "controllers"))]
    assert not wrong, f"controllers/ and v2x/ import neither cosim nor each other: {wrong}"


def test_the_schema_is_a_leaf_of_the_engine():
    g = graph()
    reach, todo = set(), ["cosim.scenario"]
    while todo:
        for d in g[todo.pop()]:
            if d not in reach:
                reach.add(d)
                todo.append(d)
    engine = {"cosim.episode", "cosim.world", "cosim.split", "cosim.roads", "cosim.v2x_link", "cosim.cli",
              "cosim.batch", "cosim.runs", "cosim.sumo.bridge", "cosim.sumo.road"}
    assert not reach & engine, f"cosim.scenario reaches the engine: {sorted(reach & engine)}"


def _models():
    for pkg in PACKAGES:
        root = importlib.import_module(pkg)
        for info in pkgutil.walk_packages(root.__path__, pkg + "."):
            if info.name.startswith("cosim.cli") or info.name.endswith("__main__"):
                continue
            mod = importlib.import_module(info.name)
            for _, obj in inspect.getmembers(mod, inspect.isclass):
                if issubclass(obj, BaseModel) and obj.__module__ == mod.__name__:
                    yield obj


def test_every_config_model_has_one_of_the_two_strict_bases():
    from controllers.params import Params
    from v2x.params import Params as V2XParams

    assert Params.model_config == V2XParams.model_config == {"extra": "forbid", "frozen": True, "allow_inf_nan": False}
    loose = [m.__qualname__ for m in _models() if m not in (Params, V2XParams)
             and not issubclass(m, Params | V2XParams)]
    assert not loose, f"pydantic models without the strict base: {loose}"
    assert all(m.model_config == Params.model_config for m in _models())
    inline = [str(p.relative_to(ROOT)) for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")
              if "ConfigDict" in p.read_text() and p.name != "params.py"]
    assert not inline, f"modules with a config of their own: {inline}"


def test_one_surface_vocabulary():
    from controllers.schedulers.signals import SURFACE_GAIN
    from cosim import weather
    from v2x.messages import SurfaceState

    assert set(SURFACE_GAIN) == {s.label for s in SurfaceState}
    assert set(weather._NOMINAL_FRICTION) == set(SurfaceState)
    assert list(SurfaceState) == sorted(SurfaceState)  # ordered by slipperiness, as the weather service reads it
    named = [m.__module__ for m in _models() if m.__name__ == "SurfaceState"]
    assert not named  # the one SurfaceState is an enum of v2x.messages, no second type of that name


def test_the_cli_and_ablate_defaults_come_from_the_kinds():
    from controllers.kinds import CONTROLLERS
    from controllers.schedulers.variants import VARIANTS
    from cosim.ablate import AblationPlan
    from cosim.cli import build_parser

    args = build_parser().parse_args(["ablate", "suite.yaml"])
    assert args.schedulers.split(",") == list(VARIANTS) == list(AblationPlan((Path("x"),)).schedulers)
    assert set(args.controllers.split(",")) == {k for k, kind in CONTROLLERS.items() if kind.ablation_default}


def test_no_file_refers_outside_the_repository():
    hits = []
    for path in [*ROOT.glob("*.md"), *ROOT.glob("docs/**/*.md"), *ROOT.glob("scenarios/**/*.md"),
                 *ROOT.glob("benchmarks/*.md"), *(p for pkg in (*PACKAGES, "tests", "benchmarks", "sumo_nets")
                                                  for p in (ROOT / pkg).rglob("*.py"))]:
        text = path.read_text()
        for needle in ("DESIGN.md", "CONVENTIONS.md", "shared/reference", "platform-facts"):
            if needle in text and path != Path(__file__):
                hits.append(f"{path.relative_to(ROOT)}: {needle}")
    assert not hits, hits
