"""The two changes the step's throughput target (issue 12, item 7) would need, measured alone and together.

Neither is an engine option, and each needs the owner's decision:
- the step's modules compiled with mypyc (`step_mypyc.py`): the same floats, but a compiled build;
- the SAC actor's forward pass in float32, as SB3's torch policy runs it (`sac_precision.py`):
  the trace moves by <= 2.3e-9 m in e_y, and item 7 asks for it unchanged.

It builds `step_mypyc.py`'s compiled tree in a temporary folder and checks that its digests are
this tree's. `controllers/sac/inference.py` stays interpreted there: the float32 actor
subclasses `SacActor`, and interpreted classes cannot subclass compiled ones. Then it runs
`step_cpu.py --modes embedded` (wet_curve, hybrid, V2X on, one core) for the four combinations,
interleaved, `--rounds` times, and prints each one's CPU and wall rate per step.
Needs `pip install mypy==2.4.1` and a C compiler. Run: `python benchmarks/step_options.py [--rounds 12]`.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from importlib.util import find_spec
from pathlib import Path

from step_cpu import parse_rates
from step_mypyc import MODULES, ROOT, build_compiled_tree, run_in

KEEP_INTERPRETED = "controllers/sac/inference.py"
PRECISIONS = ("float64", "float32")


def child(precision: str, argv: list[str]) -> None:
    """`step_cpu.py` with the SAC actor of ``precision`` (float32: `sac_precision.Float32Actor`)."""
    import step_cpu

    if precision == "float32":
        from sac_precision import Float32Actor

        import controllers.sac.inference as inference

        inference.SacActor = Float32Actor  # what `controllers.kinds.build_sac` imports when it builds the actor
    sys.argv = ["step_cpu.py", *argv]
    step_cpu.main()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=12, help="interleaved rounds of the four combinations")
    parser.add_argument("--child", choices=PRECISIONS, help=argparse.SUPPRESS)  # one step_cpu.py run
    args = parser.parse_args()
    if args.child:
        child(args.child, ["--repeats", "1", "--modes", "embedded"])
        return
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    if find_spec("mypyc") is None:
        raise SystemExit("step_options.py needs mypyc: pip install mypy==2.4.1")
    with tempfile.TemporaryDirectory(prefix="cosim-options-") as tmp:
        compiled = Path(tmp)
        build_compiled_tree(compiled, tuple(m for m in MODULES if m != KEEP_INTERPRETED))
        trees = {"interpreted": ROOT, "mypyc": compiled}
        digests = {name: run_in(t, "benchmarks/step_mypyc.py", "--digest").strip() for name, t in trees.items()}
        if len(set(digests.values())) != 1:
            raise SystemExit(f"the compiled tree's results differ: {digests}")
        print(f"digests (float64): the same, {digests['mypyc']}", flush=True)
        cpu: dict[tuple[str, str], list[float]] = {(t, p): [] for t in trees for p in PRECISIONS}
        wall: dict[tuple[str, str], list[float]] = {key: [] for key in cpu}
        for r in range(args.rounds):
            for tree, precision in cpu:
                cpu_us, rate = parse_rates(run_in(trees[tree], "benchmarks/step_options.py", "--child", precision))
                cpu[tree, precision].append(cpu_us)
                wall[tree, precision].append(rate)
            print(f"round {r + 1} of {args.rounds} done", flush=True)
    print(f"wet_curve, hybrid, V2X on, embedded, one core; {args.rounds} interleaved rounds")
    print(f"{'tree':>12} {'SAC pass':>9} {'CPU us/step median (min)':>26} {'wall steps/s median (best)':>28}")
    for (tree, precision), values in cpu.items():
        rates = wall[tree, precision]
        print(f"{tree:>12} {precision:>9} {statistics.median(values):>17.1f} ({min(values):.1f})"
              f" {statistics.median(rates):>19.0f} ({max(rates):.0f})")


if __name__ == "__main__":
    main()
