"""Where the instructions of one wet_curve step go, by library: the interpreter against the compiled code it calls.

Runs one embedded episode (V2X on, hybrid) of `--long` and one of `--short` steps under callgrind
(`valgrind --tool=callgrind --separate-threads=yes`, PYTHONHASHSEED=0) and prints the main thread's
instructions per step, (long - short) / (long - short steps), by the shared object that executed
them (self cost: a library's instructions are its own, not its callers'). Start-up cancels out.
The default window, steps 100-600, is the busy half of the route (about one V2X message a step,
four vehicles in the ego's context). Instruction counts are exact and repeatable where wall time
on this machine is not, but they are not time: libsodium's field arithmetic retires several
instructions per cycle, the interpreter far fewer. Valgrind has no AVX-512, so OpenBLAS runs its
Haswell (AVX2) kernels here instead of the SkylakeX ones it picks natively on this machine.
Zenoh's runtime threads are summed on one line.
`--cache-sim` also counts, the same way, the misses of a simulated 2 MB L2 (callgrind's last-level
cache, LRU): the reads the step sends on to this machine's shared L3.
Needs valgrind. Run: `python benchmarks/step_instructions.py [--long 600] [--short 100] [--cache-sim]
[--set KEY=VALUE ...]`.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

SCENARIO = "scenarios/wet_curve.yaml"
L2_BYTES = 2 << 20  # this machine's L2 per core (`lscpu`: 4 MiB in 2 instances)
# library groups, by the start of the shared object's file name
GROUPS = (
    ("CPython interpreter and its built-in modules", ("libpython", "python")),
    ("libsodium (Ed25519: sign, verify)", ("_sodium",)),
    ("numpy, OpenBLAS (SAC actor, MPC, Kalman filter)", ("_multiarray", "_umath", "libscipy_openblas", "libopenblas")),
    ("SUMO (libsumo)", ("_libsumo", "libstdc++")),
    ("C library (malloc, memcpy) and the loader", ("libc.", "ld-linux", "libm.")),
    ("OSQP", ("ext_builtin", "osqp", "qdldl")),
    ("msgspec (V2X encoding)", ("_core.cpython", "msgspec")),
    ("Zenoh bindings (this thread)", ("zenoh",)),
)


def episode(steps: int, overrides: list[str]) -> None:
    """The child's work: one embedded episode of ``steps`` steps."""
    from cosim.episode import run_episode
    from cosim.scenario import load_scenario
    from cosim.world import embedded_world

    scenario = load_scenario(SCENARIO, ["controller.kind=hybrid", f"steps={steps}", "duration_s=null", *overrides])
    res = run_episode(scenario, scenario.episodes()[0], embedded_world)
    assert res.error is None, res.error


def self_cost_by_object(path: Path, events: tuple[str, ...] = ("Ir",)) -> Counter[str]:
    """The sum of ``events`` (callgrind's names: "Ir" instructions, "DLmr" last-level data read misses, ...)
    executed in each shared object (self cost) from one callgrind output file."""
    names: dict[str, str] = {}
    cost: Counter[str] = Counter()
    obj, skip_next, columns = "?", False, [0]
    with path.open() as fh:
        for line in fh:
            head = line[:1]
            if head.isdigit() or head in "+-*":
                if skip_next:  # the inclusive cost of a call: the callee's own lines count it
                    skip_next = False
                    continue
                parts = line.split()  # position, then one count per event (trailing zeros left out)
                cost[obj] += sum(int(parts[1 + c]) for c in columns if 1 + c < len(parts))
            elif line.startswith("ob="):
                obj = _name(line[3:].strip(), names)
            elif line.startswith("cob="):  # a callee's object: may define an id that later ob= lines reuse
                _name(line[4:].strip(), names)
            elif line.startswith("calls="):
                skip_next = True
            elif line.startswith("events:"):
                recorded = line.split()[1:]
                missing = [e for e in events if e not in recorded]
                if missing:
                    raise SystemExit(f"{path} has no {missing} (events: {recorded})")
                columns = [recorded.index(e) for e in events]
    return cost


def _name(spec: str, names: dict[str, str]) -> str:
    """callgrind's name compression: "(id) name" defines an id, "(id)" reuses it."""
    m = re.match(r"\((\d+)\)(?: (.*))?$", spec)
    if m is None:
        return spec.rsplit("/", 1)[-1]
    if m.group(2) is not None:
        names[m.group(1)] = m.group(2).rsplit("/", 1)[-1]
    return names.get(m.group(1), "?")


def measure(steps: int, overrides: list[str], out: Path, cache_sim: bool) -> list[Path]:
    """Run one episode of ``steps`` under callgrind; its output files, the main thread's first."""
    base = out / f"cg.{steps}.out"
    sim = ["--cache-sim=yes", f"--LL={L2_BYTES},16,64"] if cache_sim else []
    cmd = ["valgrind", "--tool=callgrind", "--separate-threads=yes", *sim, f"--callgrind-out-file={base}",
           sys.executable, __file__, "--episode", str(steps), *(f"--set={o}" for o in overrides)]
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    run = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"callgrind run of {steps} steps failed:\n{run.stderr[-2000:]}")
    threads = sorted(out.glob(f"cg.{steps}.out-*"))
    if not threads:
        raise SystemExit(f"no callgrind output for {steps} steps in {out}")
    return threads


def group_of(obj: str) -> str:
    if "__mypyc." in obj:  # the shared library of a tree compiled by `step_mypyc.py`: "<hash>__mypyc.cpython-..."
        return "our modules compiled by mypyc (step_mypyc.py)"
    return next((label for label, prefixes in GROUPS if obj.startswith(prefixes)), "other")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--long", type=int, default=600)
    parser.add_argument("--short", type=int, default=100)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--cache-sim", action="store_true",
                        help="also count the misses of a simulated L2 of this machine's size (about twice as slow)")
    parser.add_argument("--episode", type=int, help=argparse.SUPPRESS)  # the child under valgrind
    args = parser.parse_args()
    if args.episode is not None:
        episode(args.episode, args.set)
        return
    if shutil.which("valgrind") is None:
        raise SystemExit("step_instructions.py needs valgrind (apt install valgrind)")
    if not 0 < args.short < args.long:
        raise SystemExit("need 0 < --short < --long")
    n = args.long - args.short
    with tempfile.TemporaryDirectory(prefix="cosim-callgrind-") as tmp:
        print(f"callgrind: {args.long} and {args.short} steps (each takes minutes) ...", flush=True)
        long_run, short_run = (measure(s, args.set, Path(tmp), args.cache_sim) for s in (args.long, args.short))
        print(f"wet_curve, hybrid, V2X on, embedded, steps {args.short}-{args.long}:")
        counted = [("instructions", ("Ir",))]
        if args.cache_sim:
            counted.append((f"misses of a simulated {L2_BYTES >> 20} MB L2", ("ILmr", "DLmr", "DLmw")))
        for what, events in counted:
            long_main, short_main = (self_cost_by_object(run[0], events) for run in (long_run, short_run))
            print_per_step(what, {o: (long_main[o] - short_main.get(o, 0)) / n for o in long_main})
        # Zenoh's runtime threads work per wall-clock second, and callgrind stretches wall time ~50x: their
        # totals are not a cost per step, only a bound on what they take from the main thread's core
        long_others, short_others = (sum(sum(self_cost_by_object(t).values()) for t in run[1:])
                                     for run in (long_run, short_run))
    print(f"  other threads (Zenoh's runtime), whole runs: {long_others:,} instructions ({args.long} steps), "
          f"{short_others:,} ({args.short} steps)")


def print_per_step(what: str, per_obj: dict[str, float]) -> None:
    """One count per step: its total, by library group, then the top shared objects."""
    total = sum(per_obj.values())
    by_group: Counter[str] = Counter()
    for obj, count in per_obj.items():
        by_group[group_of(obj)] += count
    print(f"{total:,.0f} {what} per step in the main thread")
    for label, count in by_group.most_common():
        if count >= 1:
            print(f"  {count:12,.0f}  {100 * count / total:5.1f} %  {label}")
    print("  top objects:")
    for obj, count in sorted(per_obj.items(), key=lambda kv: -kv[1])[:10]:
        print(f"  {count:12,.0f}  {100 * count / total:5.1f} %  {obj}")


if __name__ == "__main__":
    main()
