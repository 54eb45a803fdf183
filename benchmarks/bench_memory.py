"""Peak memory of `cosim run` against run length: 10^4, 10^5 and 10^6 steps of the paper's nominal task (MPC).

Each run is its own process (`cosim run ... --set steps=N`, figures off, the trace on); its peak
resident set comes from `resource.getrusage(RUSAGE_CHILDREN)` after it ended. Traces longer than
`cosim.trace.MEMORY_ROWS` stream to disk in chunks, so the peak should not grow with N.
Run: `python benchmarks/bench_memory.py [--steps 10000,100000,1000000]`.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def peak_rss_mb(steps: int) -> tuple[float, float, int]:
    with tempfile.TemporaryDirectory() as out:
        code = ("import resource, sys; from cosim.cli import main; rc = main(sys.argv[1:]); "
                "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); sys.exit(rc)")
        cmd = [sys.executable, "-c", code, "run", str(ROOT / "scenarios/paper/nominal.yaml"), "--out", out,
               "--set", f"steps={steps}", "--set", "outputs.plot=false"]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        size = (Path(out) / "trace.csv").stat().st_size
    return int(done.stdout.strip().splitlines()[-1]) / 1024.0, wall, size


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", default="10000,100000,1000000")
    args = parser.parse_args()
    print("| steps | peak RSS [MB] | wall [s] | trace.csv [MB] |\n|---|---|---|---|")
    for n in (int(s) for s in args.steps.split(",")):
        rss, wall, size = peak_rss_mb(n)
        print(f"| {n:,} | {rss:.0f} | {wall:.0f} | {size / 2**20:.0f} |", flush=True)


if __name__ == "__main__":
    main()
