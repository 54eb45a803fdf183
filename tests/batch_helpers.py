"""The small study the backend tests share (12 cells of 4 episodes, ~1 s each), and the byte comparison of two runs."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
N_CELLS = 12
STUDY = f"""name: backends
seed: 5
scenarios: [{ROOT / "scenarios" / "paper" / "nominal.yaml"}]
set: {{steps: 1500, repeats: 4, plant.process_noise_std: [0.0, 0.0, 0.001, 0.0]}}
variants:
  mpc: {{controller.kind: mpc}}
  hybrid: {{controller.kind: hybrid, scheduler.kind: all}}
sample:
  n: 6
  params:
    initial_state.e_y: {{uniform: [-0.4, 0.4]}}
    controller.sac.seed: {{choice: [0, 1, 2, 3, 4]}}
"""


def cells(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "store" / "cells").glob("*.json"))}


def same_results(a: Path, b: Path) -> None:
    assert cells(a) == cells(b) and len(cells(a)) == N_CELLS
    for name in ("episodes.parquet", "report.json", "report.md"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
