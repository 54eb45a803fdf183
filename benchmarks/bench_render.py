"""Rendering cost per frame: `cosim.render` over a run folder, against highway-env's own renderer.

Run: `python benchmarks/bench_render.py [RUN_DIR]` (default: runs scenarios/wet_curve.yaml into a
temporary folder first). Times `Renderer.frame` per step of episode 0 (road, traffic, HUD, the
pixels copied out), excluding the MP4 encoder (ffmpeg runs in its own process); the baseline is
`render()` of highway-env's `highway-fast-v0` in rgb_array mode (off-screen), in this process.
At 20 fps a frame has 50 ms of wall time; the budget is 5 ms. Both wall time and this thread's
CPU time are reported: on a shared machine the wall time of single frames includes the time slices
other processes take (the median is unaffected by them, the p95 is not).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")


def cosim_frames_ms(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    from cosim.video import frames_of_run

    frames = frames_of_run(run_dir)
    next(frames)  # the first frame builds the road and the fonts
    wall, cpu = [], []
    t0, c0 = time.perf_counter(), time.thread_time()
    for _ in frames:
        t1, c1 = time.perf_counter(), time.thread_time()
        wall.append((t1 - t0) * 1e3)  # includes reading the step's data from the trace arrays
        cpu.append((c1 - c0) * 1e3)
        t0, c0 = t1, c1
    return np.array(wall), np.array(cpu)


def highway_env_frames_ms(n: int = 300) -> np.ndarray:
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the envs)

    env = gym.make("highway-fast-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    wall, cpu = [], []
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
        t0, c0 = time.perf_counter(), time.thread_time()
        env.render()
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.thread_time() - c0) * 1e3)
    env.close()
    return np.array(wall), np.array(cpu)


def main() -> None:
    if len(sys.argv) > 1:
        run_dir = Path(sys.argv[1])
    else:
        run_dir = Path(tempfile.mkdtemp()) / "wet_curve"
        subprocess.run([sys.executable, "-m", "cosim.cli", "run", "scenarios/wet_curve.yaml", "--out", str(run_dir)],
                       check=True, capture_output=True)
    ours = cosim_frames_ms(run_dir)
    base = highway_env_frames_ms()
    from cosim.render import SIZE_PX

    print(f"{run_dir}: {len(ours[0])} frames of {SIZE_PX[0]}x{SIZE_PX[1]}")
    print("| renderer | wall median ms/frame | wall p95 | CPU mean ms/frame | CPU p95 | CPU max |")
    print("|---|---|---|---|---|---|")
    for name, (w, c) in (("cosim.render (road, traffic, HUD)", ours), ("highway-env highway-fast-v0 render()", base)):
        print(f"| {name} | {np.median(w):.2f} | {np.percentile(w, 95):.2f} | {c.mean():.2f} | "
              f"{np.percentile(c, 95):.2f} | {c.max():.2f} |")
    print(f"ratio of CPU means cosim / highway-env: {ours[1].mean() / base[1].mean():.2f}")

if __name__ == "__main__":
    main()
