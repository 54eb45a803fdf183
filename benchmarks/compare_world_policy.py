"""The World-v0 policy against the paper's straight-road policy over the scheduler suite.

Run: `python benchmarks/compare_world_policy.py [--seed 0] [--out runs/compare_world]`. Two
`cosim ablate` plans over `scenarios/suite.yaml`: controllers `sac` and `hybrid` (schedulers
`fixed` and `all`), SAC seed 0, once with the committed paper actors
(`controllers/sac/weights/`) and once with the World-v0 actors
(`controller.sac.weights_dir=controllers/sac/weights_world`). Prints one Markdown table of
RMSE(e_y) and divergences side by side (resumable: a rerun reuses the finished cells).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cosim.ablate import AblationPlan, ablate, suite_files

WORLD = "controller.sac.weights_dir=controllers/sac/weights_world"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/compare_world")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    files = suite_files(Path("scenarios/suite.yaml"))
    rows = {}
    for name, overrides in (("paper", ()), ("world", (WORLD,))):
        plan = AblationPlan(files, schedulers=("fixed", "all"), controllers=("sac", "hybrid"), seeds=(args.seed,),
                            overrides=overrides)
        for r in ablate(plan, Path(args.out) / name, workers=args.workers):
            rows[(r["scenario"], r["variant"], name)] = r
    print("| scenario | variant | RMSE paper policy [m] | RMSE World-v0 policy [m] | diverged paper | diverged world |")
    print("|---|---|---|---|---|---|")
    for scenario, variant, name in rows:
        if name != "paper":
            continue
        p, w = rows[(scenario, variant, "paper")], rows[(scenario, variant, "world")]
        print(f"| {scenario} | {variant} | {p['rmse_ey_mean']:.4f} | {w['rmse_ey_mean']:.4f} | "
              f"{p['diverged']}/{p['episodes']} | {w['diverged']}/{w['episodes']} |")


if __name__ == "__main__":
    main()
