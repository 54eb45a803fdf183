"""Calls and modules per step of wet_curve (hybrid, V2X on, embedded), by a profiler hook.

Runs the episode twice (100 and 300 steps) under sys.setprofile and reports the marginal
Python and C calls per step and the modules whose functions are called in the step loop.
Counts, not seconds: the same on a loaded machine. Run: `python benchmarks/step_calls.py`.
"""
import collections
import sys

from cosim.episode import run_episode
from cosim.scenario import load_scenario


def profile(steps):
    sc = load_scenario("scenarios/wet_curve.yaml", [f"duration_s={steps * 0.05}"])
    spec = sc.episodes()[0]
    calls = collections.Counter()

    def hook(frame, event, arg):
        if event == "call":
            calls[frame.f_globals.get("__name__", "?")] += 1
        elif event == "c_call":
            calls["<C>" + (getattr(arg, "__module__", None) or "?")] += 1

    sys.setprofile(hook)
    run_episode(sc, spec)
    sys.setprofile(None)
    return calls


def main() -> None:
    a, b = profile(100), profile(300)
    per = {m: (b[m] - a[m]) / 200 for m in b if b[m] - a[m] > 0}
    py = {m: v for m, v in per.items() if not m.startswith("<C>")}
    c = {m: v for m, v in per.items() if m.startswith("<C>")}
    print(f"python calls/step {sum(py.values()):.1f}  C calls/step {sum(c.values()):.1f}  "
          f"python modules in the step {len(py)}")
    for m, v in sorted(py.items(), key=lambda kv: -kv[1]):
        print(f"  {v:8.1f}  {m}")


if __name__ == "__main__":
    main()
