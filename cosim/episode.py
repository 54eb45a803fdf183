"""One episode of a scenario: the step loop, recorded into a trace.

Per step k (one clock, Δt = the scenario's `dt_s`), each stage owned by one object:
road.advance (SUMO steps; the world side of V2X runs as its step listener) -> v2x.step
(the ego receives, verifies, updates its world model) -> scheduler.update (λ_k) ->
controller.act (δ_k) -> one trace row -> plant.step (x_{k+1}) -> road.write_back.
Where the world lives (this process or a world process) is the `world` factory's
business (`cosim.world`), chosen by the caller.
"""

from __future__ import annotations

import contextlib
import gc
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.base import Observation
from controllers.errors import ControllerError
from controllers.kinds import CONTROLLERS
from controllers.schedulers.base import SchedulerInputs
from controllers.schedulers.variants import build_scheduler
from controllers.vehicle import discrete_model
from cosim.errors import CosimError
from cosim.plant import Plant
from cosim.scenario import EpisodeSpec, Scenario, episode_rng
from cosim.trace import Trace, TraceRecorder
from cosim.world import WorldFactory, embedded_world

STATE_COLUMNS = ("e_y", "e_psi", "v_y", "r")
OWN_COLUMNS = ("t", "s", *STATE_COLUMNS, "delta", "lambda", "kappa", "mu_true")  # the loop's own trace columns
N_OWN_COLUMNS = len(OWN_COLUMNS)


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
    counters: dict[str, int] = field(default_factory=dict)  # every fallback / solver failure of the episode
    recorded: Trace | None = None  # the whole trace (`trace` is all of it, or every `recorded.stride`-th row)
    render: tuple[Any, Any] | None = None  # (RenderLog, route geometry) of a SUMO road, for videos (cosim.render)


def column_clash(*parts: dict[str, Any]) -> CosimError:
    """The error for a trace row whose stages wrote one column twice (the loop merged them and lost one)."""
    seen: set[str] = set()
    clash = sorted({k for part in parts for k in part if k in seen or seen.add(k)})
    return CosimError(f"trace columns {clash} are written by two stages of the step")


def build_controller(scenario: Scenario):
    """The controller of `controller.kind`; a controller's own complaint becomes one CosimError line."""
    try:
        return CONTROLLERS[scenario.controller.kind].build(scenario.params(), scenario.controller)
    except ControllerError as exc:
        raise CosimError(str(exc)) from None


def run_episode(scenario: Scenario, spec: EpisodeSpec, world: WorldFactory = embedded_world) -> EpisodeResult:
    """Run one episode; a CosimError mid-run is kept in `error` with the partial trace."""
    steps = scenario.n_steps
    controller = build_controller(scenario)
    scheduler = build_scheduler(scenario.scheduler, discrete_model(scenario.params()))
    n_preview = CONTROLLERS[scenario.controller.kind].preview(scenario.controller)
    rec = TraceRecorder(steps)
    controller.reset()
    scheduler.reset()
    x = np.array(spec.x0, dtype=float)
    delta_prev = kappa_prev = 0.0
    error = summary = road = None
    done = 0  # steps whose plant update happened: x is x_done
    t_loop = 0.0
    no_v2x: dict[str, float] = {}
    try:
        with contextlib.ExitStack() as stack:
            env = world(scenario, spec, stack)
            road, v2x = env.road, env.v2x
            if v2x is not None and scheduler.residual is not None:
                v2x.share_residual(scheduler.residual)  # one filter for both readers of the residual
            plant = Plant(scenario.params(), scenario.plant, episode_rng(spec), getattr(road, "mu_at", None))
            try:
                stack.enter_context(_setup_frozen())
                t_loop = time.perf_counter()
                for k in range(steps):
                    sample = road.advance(k)
                    own = (x, delta_prev, kappa_prev)  # the ego's own evidence for the misbehaviour check
                    status = v2x.step(k, sample.t_s, sample.s_m, own) if v2x is not None else None
                    friction = status.friction_ahead if status is not None else None
                    lam = scheduler.update(SchedulerInputs(
                        t_s=sample.t_s, x=x, delta_prev_rad=delta_prev, kappa_prev=kappa_prev,
                        friction_ahead=friction, weather=status.weather if status is not None else None,
                        mu_true=sample.mu_true, v2x_silent_s=status.silent_s if status is not None else None))
                    preview = road.preview(sample.s_m, n_preview)
                    delta, info = controller.act(Observation(
                        x=x, delta_prev_rad=delta_prev, kappa_preview=preview, lam=lam,
                        mu_estimate=friction.mu if friction is not None else None, friction_ahead=friction))
                    extra, gains = sample.extra, scheduler.last_gains
                    v2x_cols = status.trace if status is not None else no_v2x
                    row = {"t": sample.t_s, "s": sample.s_m, "e_y": x[0], "e_psi": x[1], "v_y": x[2], "r": x[3],
                           "delta": delta, **info, "lambda": lam, "kappa": sample.kappa, "mu_true": sample.mu_true,
                           **extra, **gains, **v2x_cols}
                    if len(row) != N_OWN_COLUMNS + len(info) + len(extra) + len(gains) + len(v2x_cols):
                        raise column_clash(dict.fromkeys(OWN_COLUMNS), info, extra, gains, v2x_cols)
                    rec.record(k, row)
                    x = plant.step(x, delta, sample.kappa, sample.mu_true, sample.s_m)
                    done = k + 1
                    road.write_back(x)
                    delta_prev, kappa_prev = delta, sample.kappa
                t_loop = time.perf_counter() - t_loop
            finally:  # before the stack closes the bus
                if v2x is not None:
                    summary = v2x.summary()
            disturbed = v2x.lockstep_error(summary["markers"]) if v2x is not None else None
            if disturbed is not None:  # another sender on the bus: the run is never a success
                raise CosimError(disturbed)
    except CosimError as exc:
        error = str(exc)
    except KeyboardInterrupt:
        error = f"interrupted (SIGINT) after {done} of {steps} steps"
        raise EpisodeInterrupted(_result(spec, scenario, rec, x, done, error, road, summary, controller,
                                         scheduler, 0.0)) from None
    return _result(spec, scenario, rec, x, done, error, road, summary, controller, scheduler, t_loop)


@contextlib.contextmanager
def _setup_frozen() -> Iterator[None]:
    """The objects alive when the loop starts (SUMO's and Zenoh's bindings, modules, the scenario, the
    controllers) left out of the cyclic collector's scans while it runs: a full collection then walks only
    what the loop made. Frozen objects that become garbage are collected after it. A process that froze
    its heap itself (a fork server, say) is left as it is."""
    if gc.get_freeze_count():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


class EpisodeInterrupted(KeyboardInterrupt):
    """Ctrl-C during an episode: still an interrupt for whoever does not look, the partial result for who does."""

    def __init__(self, result: EpisodeResult) -> None:
        super().__init__(result.error)
        self.result = result


def _result(spec, scenario, rec, x, done, error, road, summary, controller, scheduler, t_loop) -> EpisodeResult:
    """The episode's result from where its loop stopped (x is x_done): last row, metrics, V2X summary, counters."""
    route_xy = road.route_xy() if road is not None else None
    log = getattr(road, "render_log", None)
    render = (log, road.route_geometry()) if log is not None and route_xy is not None else None
    rec.record(done, {"t": done * scenario.dt_s, **dict(zip(STATE_COLUMNS, x, strict=True))})
    recorded = rec.result()
    trace = recorded.columns
    if summary is not None:  # what the world side sent, as the trace has it (the same in split mode)
        sent = {c: int(recorded.nansum(c)) for c in ("v2x_sent", "v2x_lost", "v2x_dropped") if c in trace}
        summary = {"v2x": {**summary, "sent": sent}}
    metrics = recorded.metrics()
    counters = {**controller.counters, **scheduler.counters}
    return EpisodeResult(spec, trace, metrics, error, route_xy, t_loop if error is None else 0.0, summary,
                         counters=counters, render=render, recorded=recorded)
