"""One episode of a scenario: the step loop of DESIGN.md, recorded into a trace."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.base import Observation
from controllers.schedulers.base import SchedulerInputs
from cosim import registry
from cosim.metrics import episode_metrics
from cosim.plant import Plant
from cosim.scenario import EpisodeSpec, Scenario, episode_rng

STATE_COLUMNS = ("e_y", "e_psi", "v_y", "r")


@dataclass
class EpisodeResult:
    """Trace rows k = 0..T (row T holds x_T; its command columns are NaN) and the paper's metrics."""

    spec: EpisodeSpec
    trace: dict[str, np.ndarray]
    metrics: dict[str, Any]
    error: str | None = None
    route_xy: np.ndarray | None = None  # the road's polyline, for the map plot
    loop_s: float = 0.0  # wall time of the step loop (not part of any output: benchmarks only)
    summary: dict[str, Any] | None = None  # e.g. V2X message counts and rejections by reason
    render: tuple[Any, Any] | None = None  # (RenderLog, route geometry) of a SUMO road, for videos (cosim.render)


class TraceRecorder:
    """Column-wise trace; info keys may appear at any step (missing entries are NaN)."""

    def __init__(self, steps: int) -> None:
        self.steps = steps
        self.columns: dict[str, np.ndarray] = {}
        self.rows = 0

    def record(self, k: int, values: dict[str, float]) -> None:
        for key, value in values.items():
            col = self.columns.get(key)
            if col is None:
                col = self.columns[key] = np.full(self.steps + 1, np.nan)
            col[k] = value
        self.rows = max(self.rows, k + 1)

    def result(self) -> dict[str, np.ndarray]:
        return {key: col[: self.rows] for key, col in self.columns.items()}


def run_episode(scenario: Scenario, spec: EpisodeSpec, session=None) -> EpisodeResult:
    """Run one episode; a CosimError mid-run is kept in `error` with the partial trace.

    `session`: a Zenoh session connected to a world process (split mode, `cosim.split`).
    """
    from cosim.errors import CosimError

    steps = scenario.n_steps
    controller = registry.build_controller(scenario)
    scheduler = registry.build_scheduler(scenario)
    road, link = registry.build_world(scenario, spec, session)
    plant = Plant(scenario.params(), scenario.plant, episode_rng(spec))
    n_preview = registry.preview_steps(scenario)
    rec = TraceRecorder(steps)
    controller.reset()
    scheduler.reset()
    x = np.array(spec.x0, dtype=float)
    delta_prev = kappa_prev = 0.0
    error = None
    done = 0  # steps whose plant update happened: x is x_done
    t_loop = 0.0
    summary = None
    try:
        road.start()
        if link is not None:
            link.start(road.route_geometry())
        t_loop = time.perf_counter()
        for k in range(steps):
            sample = road.advance(k)
            v2x = link.step(k, sample) if link is not None else None
            friction = v2x.friction_ahead if v2x is not None else None
            lam = scheduler.update(SchedulerInputs(
                t_s=sample.t_s, x=x, delta_prev_rad=delta_prev, kappa_prev=kappa_prev, friction_ahead=friction,
                weather=v2x.weather if v2x is not None else None, mu_true=sample.mu_true))
            preview = road.preview(sample.s_m, n_preview)
            delta, info = controller.act(Observation(x=x, delta_prev_rad=delta_prev, kappa_preview=preview,
                                                     authority=lam,
                                                     mu_estimate=friction.mu if friction is not None else None,
                                                     friction_ahead=friction))
            rec.record(k, {"t": sample.t_s, "s": sample.s_m, **dict(zip(STATE_COLUMNS, x, strict=True)),
                           "delta": delta, **info, "lambda": lam, "kappa": sample.kappa,
                           "mu_true": sample.mu_true, **sample.extra, **scheduler.last_gains,
                           **(v2x.trace if v2x is not None else {})})
            x = plant.step(x, delta, sample.kappa, sample.mu_true)
            done = k + 1
            road.write_back(x)
            delta_prev, kappa_prev = delta, sample.kappa
        t_loop = time.perf_counter() - t_loop
    except CosimError as exc:
        error = str(exc)
    finally:
        if link is not None:
            summary = link.summary()
            link.close()
        road.close()
    route_xy = road.route_xy()
    log = getattr(road, "render_log", None)
    render = (log, road.route_geometry()) if log is not None and route_xy is not None else None
    rec.record(done, {"t": done * scenario.dt_s, **dict(zip(STATE_COLUMNS, x, strict=True))})
    trace = rec.result()
    if summary is not None:  # what the world side sent, as the trace has it (the same in split mode)
        sent = {c: int(np.nansum(trace[c])) for c in ("v2x_sent", "v2x_lost", "v2x_dropped") if c in trace}
        summary = {"v2x": {**summary, "sent": sent}}
    e_y = trace["e_y"][1:]
    delta = trace["delta"][:-1] if "delta" in trace else np.zeros(0)
    metrics = episode_metrics(e_y, delta) if len(e_y) else {}
    return EpisodeResult(spec, trace, metrics, error, route_xy, t_loop if error is None else 0.0, summary,
                         render)
