"""What the SAC actor's float64 product costs the step, against a float32 one, and how far the trace moves.

`controllers/sac/inference.py` multiplies the checkpoint's float32 weights in float64: its 256 x 256
layer is 512 KB read every step, and that evicts the rest of the step's working set
(`step_breakdown.py --matvec-kb`). This script runs wet_curve (hybrid, V2X on, embedded, one
core) with that actor and with a float32 forward pass defined here, in interleaved rounds (best
of 3 episodes each), and prints the loop's µs per step and the largest change in every trace
column. The float32 actor is not an option of the engine: it changes the trace, which the step's
throughput target (issue 12, item 7) forbids. Run: `python benchmarks/sac_precision.py [--rounds 3]`.
"""

from __future__ import annotations

import argparse

import numpy as np

from controllers.sac.inference import SacActor
from cosim.episode import run_episode
from cosim.scenario import load_scenario
from v2x.affinity import one_core

STEPS = 2000


class Float32Actor(SacActor):
    """The same forward pass in float32 (as SB3's torch policy runs it), the bounds as in SacActor."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        super().__init__(arrays)
        self._w = [np.ascontiguousarray(arrays[f"w{i}"], dtype=np.float32) for i in range(3)]
        self._b = [np.asarray(arrays[f"b{i}"], dtype=np.float32) for i in range(3)]

    def act(self, obs: np.ndarray) -> float:
        w, b = self._w, self._b
        h = np.maximum(w[0] @ np.asarray(obs, dtype=np.float32) + b[0], np.float32(0.0))
        h = np.maximum(w[1] @ h + b[1], np.float32(0.0))
        u = float(np.tanh(w[2] @ h + b[2])[0])
        delta = self.low + (u + 1.0) * (self.high - self.low) / 2.0
        return float(min(max(delta, self.low), self.high))


def best_run(scenario, actor_class: type[SacActor]) -> tuple[float, dict[str, np.ndarray]]:
    """(best loop seconds of 3 episodes, the trace) with ``actor_class`` as the SAC actor."""
    import controllers.sac.inference as inference

    inference.SacActor = actor_class  # what `controllers.kinds.build_sac` imports when it builds the controller
    try:
        runs = [run_episode(scenario, scenario.episodes()[0]) for _ in range(3)]
    finally:
        inference.SacActor = SacActor
    for res in runs:
        assert res.error is None, res.error
    return min(r.loop_s for r in runs), {c: np.asarray(v, dtype=float) for c, v in runs[-1].trace.items()}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    overrides = ["controller.kind=hybrid", f"steps={STEPS}", "duration_s=null"]
    scenario = load_scenario("scenarios/wet_curve.yaml", overrides)
    loops: dict[str, list[float]] = {"float64": [], "float32": []}
    traces: dict[str, dict[str, np.ndarray]] = {}
    with one_core() as cpu:
        for _ in range(args.rounds):
            for name, actor in (("float64", SacActor), ("float32", Float32Actor)):
                loop_s, traces[name] = best_run(scenario, actor)
                loops[name].append(loop_s / STEPS * 1e6)
    print(f"wet_curve, hybrid, {STEPS} steps, CPU {cpu}: loop us per step, best of 3, by round")
    for name, values in loops.items():
        print(f"  {name}: {', '.join(f'{v:.1f}' for v in values)}")
    print("largest change float64 -> float32, by trace column (unchanged columns left out):")
    for column in sorted(traces["float64"]):
        diff = np.nanmax(np.abs(traces["float64"][column] - traces["float32"][column]))
        if diff > 0:
            print(f"  {column:<22} {diff:.3g}")


if __name__ == "__main__":
    main()
