"""`cosim render RUN_DIR` and `cosim run --video`: an episode of a run folder as MP4 (and GIF).

Reads what the run wrote: `trace.csv` (t, s, e_y, e_psi, delta, lambda, mu_true, mu_est, the
ego's SUMO x, y, V2X accepted / rejected per step), `scenario.yaml` (the straight road's
friction) and, for SUMO roads, `render_<episode>.npz` (route, lane spans, traffic, surface:
`cosim.render_log`). One frame per trace row k = 0..T-1 at 20 fps (one step of 0.05 s per frame).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from cosim.errors import CosimError
from cosim.render_log import save, side_file


def write_side_files(run_dir: Path, results) -> None:
    """`render_<episode>.npz` for every episode that ran on a SUMO road (called by `cosim run`)."""
    for res in results:
        if res.render is not None:
            log, route = res.render
            save(side_file(run_dir, res.spec.index), log, route)


def read_trace(run_dir: Path, episode: int) -> dict[str, np.ndarray]:
    path = run_dir / "trace.csv"
    if not run_dir.is_dir():
        raise CosimError(f"{run_dir}: not a run folder (expected a directory written by `cosim run`)")
    if not path.is_file():
        raise CosimError(f"{run_dir}: no trace.csv (run with outputs.trace: true to render it)")
    with path.open() as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if not header or "episode" not in header or "e_y" not in header:
            raise CosimError(f"{path}: expected a cosim trace (columns episode, k, t, e_y, ...)")
        rows = [r for r in reader if r and r[0] == str(episode)]
    if not rows:
        raise CosimError(f"{path}: no rows of episode {episode}")
    cols = {}
    for j, name in enumerate(header):
        cols[name] = np.array([float(r[j]) if r[j] != "" else np.nan for r in rows])
    return cols


def frames_of_run(run_dir: Path, episode: int = 0) -> Iterator[np.ndarray]:
    """The episode's frames, one per step (the last trace row holds only x_T: no frame)."""
    import yaml

    from cosim.render import Renderer, RoadPicture, hud_lines

    run_dir = Path(run_dir)
    tr = read_trace(run_dir, episode)
    steps = max(len(tr["t"]) - 1, 1)
    side = side_file(run_dir, episode)
    if side.is_file():
        with np.load(side) as d:
            data = {k: d[k] for k in d.files}
        road = RoadPicture(data["route_xy"], data["route_s"], data["span_s"])
        offsets = np.concatenate([[0], np.cumsum(data["traffic_counts"])])
        step_m, grid = float(data["heading_step_m"]), data["heading_grid"]
        mu_every, span_mu = int(data["mu_every"]), data["span_mu"]
    else:
        scen = run_dir / "scenario.yaml"
        if not scen.is_file():
            raise CosimError(f"{run_dir}: no scenario.yaml (expected a run folder written by `cosim run`)")
        road_cfg = (yaml.safe_load(scen.read_text()) or {}).get("road", {})
        if road_cfg.get("kind", "straight") != "straight":
            raise CosimError(f"{run_dir}: no {side.name} for this SUMO run (run it again with this cosim)")
        road = RoadPicture.straight(float(np.nanmax(tr["s"])) + 200.0)
        mu = float(road_cfg.get("mu", 1.0))
        offsets = None
    renderer = Renderer(road, front_bumper=offsets is not None)  # SUMO positions are front bumpers
    acc = rej = 0
    col = tr.get
    nan = np.full(len(tr["t"]), np.nan)
    accepted, rejected = np.nan_to_num(col("v2x_accepted", nan)), np.nan_to_num(col("v2x_rejected", nan))
    try:
        for k in range(steps):
            e_y, e_psi, s = tr["e_y"][k], tr["e_psi"][k], tr["s"][k]
            if offsets is not None:
                xy = (tr["x"][k], tr["y"][k])
                heading = float(np.interp(s, np.arange(len(grid)) * step_m, grid)) + e_psi
                traffic = data["traffic_xyh"][offsets[k]:offsets[k + 1]] if k + 1 < len(offsets) else np.zeros((0, 3))
                mus = span_mu[min(k // mu_every, len(span_mu) - 1)]
            else:
                xy, heading, traffic, mus = (s, e_y), e_psi, np.zeros((0, 3)), np.array([mu])
            a, r = int(accepted[k]), int(rejected[k])
            acc, rej = acc + a, rej + r
            delta = col("delta", nan)[k]
            hud = hud_lines(tr["t"][k], e_y, delta, col("lambda", nan)[k], col("mu_true", nan)[k],
                            col("mu_est", nan)[k], acc, rej)
            yield renderer.frame(xy, heading, 0.0 if math.isnan(delta) else delta, traffic, mus, hud, (a, r))
    finally:
        renderer.close()


def render_run(run_dir: Path, out: Path | None = None, gif: bool = False, episode: int = 0) -> list[Path]:
    """Write `video.mp4` (and `video.gif`) of one episode into the run folder (or `out`); return the paths."""
    from cosim.render import write_gif, write_mp4

    run_dir = Path(run_dir)
    read_trace(run_dir, episode)  # a bad folder fails before any encoder starts
    mp4 = Path(out) if out else run_dir / ("video.mp4" if episode == 0 else f"video_{episode}.mp4")
    if gif:
        gif_frames: list[np.ndarray] = []

        def keep(frames):
            for f in frames:
                gif_frames.append(f[::2, ::2].copy())  # half size: what the GIF shows
                yield f

        write_mp4(mp4, keep(frames_of_run(run_dir, episode)))
        write_gif(mp4.with_suffix(".gif"), gif_frames, scale=1)
        return [mp4, mp4.with_suffix(".gif")]
    write_mp4(mp4, frames_of_run(run_dir, episode))
    return [mp4]
