"""SAC training exactly as the paper's SAC section, resumable, one process per seed.

MlpPolicy [256, 256] ReLU, replay buffer 50 000, learning_starts 1 000,
batch 256, 150 000 steps, the rest SB3's defaults. Every `checkpoint_every`
steps the model and its replay buffer are saved atomically; a rerun picks up
from the last checkpoint. Episode returns go to `monitor.csv` (SB3 Monitor),
progress lines to `progress.log` and stdout.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import platform
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from controllers.files import atomic_write
from controllers.sac.checkpoints import provenance_path, save_actor, weights_path, write_json

NOMINAL_X0 = (0.2, 0.05, 0.0, 0.0)
VERSIONED_PACKAGES = ("torch", "stable-baselines3", "gymnasium", "numpy")


@dataclass(frozen=True)
class TrainConfig:
    """The paper's hyperparameters; everything else is SB3's SAC default."""

    total_timesteps: int = 150_000
    buffer_size: int = 50_000
    learning_starts: int = 1_000
    batch_size: int = 256
    net_arch: tuple[int, ...] = (256, 256)
    checkpoint_every: int = 10_000
    log_every: int = 2_000
    torch_threads: int = 1
    extra: dict[str, Any] = field(default_factory=dict)


def silent_logger():
    """SB3's logger with no outputs, for `model.set_logger` before `learn`. With verbose=0 SB3's default logger
    writes nothing either, but makes an empty `/tmp/SB3-<time>` folder at every `learn` call; progress is ours
    (`progress.log`, `monitor.csv`)."""
    from stable_baselines3.common.logger import Logger

    return Logger(folder=None, output_formats=[])


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        versions[name] = metadata.version(name)
    return versions


def evaluate_nominal(actor_act, steps: int = 400) -> dict[str, float]:
    """Deterministic rollout on the paper's nominal task (x0 = (0.2, 0.05, 0, 0))."""
    from controllers.vehicle import VehicleParams, discrete_model

    model = discrete_model(VehicleParams())
    x = np.array(NOMINAL_X0)
    e_y, deltas = [], []
    for _ in range(steps):
        delta = actor_act(x)
        x = model.step(x, delta)
        e_y.append(x[0])
        deltas.append(abs(delta))
    e = np.asarray(e_y)
    return {
        "rmse_ey": float(np.sqrt(np.mean(e**2))),
        "max_abs_ey": float(max(abs(NOMINAL_X0[0]), np.max(np.abs(e)))),
        "mean_abs_delta": float(np.mean(deltas)),
        "final_ey": float(e[-1]),
    }


class _Progress:
    """SB3 callback: progress lines and atomic checkpoints (model + replay buffer)."""

    def __new__(cls, *args, **kwargs):  # built lazily so importing this module needs no SB3
        from stable_baselines3.common.callbacks import BaseCallback

        class Progress(BaseCallback):
            def __init__(self, seed: int, run_dir: Path, config: TrainConfig, wall_before_s: float) -> None:
                super().__init__()
                self.seed, self.run_dir, self.config = seed, run_dir, config
                self.wall_before_s = wall_before_s
                self.t0 = time.perf_counter()
                self.steps0 = 0

            def _on_training_start(self) -> None:
                self.steps0 = self.num_timesteps

            def wall_s(self) -> float:
                return self.wall_before_s + time.perf_counter() - self.t0

            def _on_step(self) -> bool:
                n = self.num_timesteps
                if n % self.config.log_every == 0:
                    self._log(n)
                if n % self.config.checkpoint_every == 0 and n < self.config.total_timesteps:
                    save_checkpoint(self.model, self.run_dir, self.wall_s())
                return True

            def _log(self, n: int) -> None:
                rate = (n - self.steps0) / max(time.perf_counter() - self.t0, 1e-9)
                eta_min = (self.config.total_timesteps - n) / max(rate, 1e-9) / 60
                returns = [ep["r"] for ep in list(self.model.ep_info_buffer)[-10:]]
                mean_ret = float(np.mean(returns)) if returns else float("nan")
                line = (
                    f"seed {self.seed}: {n:>7d}/{self.config.total_timesteps} steps "
                    f"{rate:6.1f} steps/s  mean return (last 10 ep) {mean_ret:9.3f}  ETA {eta_min:5.1f} min"
                )
                print(line, flush=True)
                with open(self.run_dir / "progress.log", "a") as fh:
                    fh.write(line + "\n")

        return Progress(*args, **kwargs)


def save_checkpoint(model: Any, run_dir: Path, wall_s: float) -> None:
    """Model, replay buffer and wall time, each written to a temp file then renamed (buffer first)."""
    atomic_write(run_dir / "replay.pkl", model.save_replay_buffer)
    atomic_write(run_dir / "checkpoint.zip", model.save)
    write_json(run_dir / "checkpoint.json", {"num_timesteps": int(model.num_timesteps), "wall_s": wall_s})


def make_env(run_dir: Path, resume: bool):
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    from controllers.sac.env import ENV_ID, register_env

    register_env()
    return Monitor(gym.make(ENV_ID), str(run_dir / "monitor.csv"), override_existing=not resume)


def train_seed(
    seed: int,
    out_root: Path,
    config: TrainConfig = TrainConfig(),
    weights_dir: Path | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """Train (or resume, or skip if finished) one seed; export the actor; return its provenance."""
    import torch
    from stable_baselines3 import SAC

    from controllers.sac.inference import SacActor

    torch.set_num_threads(config.torch_threads)
    run_dir = out_root / f"seed_{seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    prov_file = provenance_path(seed, weights_dir)
    if prov_file.is_file() and json.loads(prov_file.read_text()).get("config") == _config_dict(config):
        print(f"seed {seed}: already trained ({prov_file}), skipping", flush=True)
        return json.loads(prov_file.read_text())

    ckpt = run_dir / "checkpoint.zip"
    resume = ckpt.is_file() and (run_dir / "checkpoint.json").is_file()
    env = make_env(run_dir, resume)
    wall_before = 0.0
    if resume:
        state = json.loads((run_dir / "checkpoint.json").read_text())
        wall_before = float(state["wall_s"])
        model = SAC.load(ckpt, env=env, device="cpu")
        model.load_replay_buffer(run_dir / "replay.pkl")
        print(f"seed {seed}: resuming at step {model.num_timesteps}", flush=True)
    else:
        model = SAC(
            "MlpPolicy",
            env,
            buffer_size=config.buffer_size,
            learning_starts=config.learning_starts,
            batch_size=config.batch_size,
            policy_kwargs={"net_arch": list(config.net_arch)},
            seed=seed,
            device="cpu",
            verbose=0,
        )
    model.set_logger(silent_logger())
    callback = _Progress(seed, run_dir, config, wall_before)
    remaining = config.total_timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=False)
    wall_s = callback.wall_s()

    out = weights_path(seed, weights_dir)
    save_actor(model, out)
    shutil.copyfile(run_dir / "monitor.csv", out.with_name(f"seed_{seed}.returns.csv"))  # the episode returns
    actor = SacActor.from_file(out)
    provenance = {
        "seed": seed,
        "command": command or " ".join(sys.argv),
        "config": _config_dict(config),
        "algorithm": "stable_baselines3.SAC MlpPolicy, SB3 defaults except the config above",
        "env_id": "cosim/LateralBicycle-v0",
        "versions": package_versions(),
        "num_timesteps": int(model.num_timesteps),
        "wall_time_s": round(wall_s, 1),
        "resumed": resume,
        "final_evaluation_nominal": evaluate_nominal(actor.act),
        "weights_file": out.name,
        "weights_bytes": out.stat().st_size,
    }
    write_json(prov_file, provenance)
    print(f"seed {seed}: done in {wall_s / 60:.1f} min, nominal {provenance['final_evaluation_nominal']}", flush=True)
    return provenance


def reevaluate(seed: int, weights_dir: Path | None = None) -> dict[str, Any]:
    """Recompute a committed actor's nominal evaluation with the current numpy inference; update its provenance.

    The evaluation is a function of the weights and of the inference code; after a change to the
    latter, this keeps the provenance true without retraining.
    """
    from controllers.sac.inference import SacActor

    prov_file = provenance_path(seed, weights_dir)
    provenance = json.loads(prov_file.read_text())
    provenance["final_evaluation_nominal"] = evaluate_nominal(SacActor.from_file(weights_path(seed, weights_dir)).act)
    write_json(prov_file, provenance)
    return provenance


def _config_dict(config: TrainConfig) -> dict[str, Any]:
    d = asdict(config)
    d["net_arch"] = list(config.net_arch)
    for transient in ("log_every", "checkpoint_every", "torch_threads"):
        d.pop(transient)
    return d


def _train_one(args: tuple) -> dict[str, Any]:
    return train_seed(*args)


def train_seeds(
    seeds: list[int],
    out_root: Path,
    config: TrainConfig = TrainConfig(),
    workers: int = 2,
    weights_dir: Path | None = None,
    command: str | None = None,
) -> list[dict[str, Any]]:
    """Train several seeds, `workers` processes at a time (spawned: torch and fork do not mix)."""
    jobs = [(s, out_root, config, weights_dir, command) for s in seeds]
    if workers <= 1 or len(seeds) == 1:
        return [_train_one(j) for j in jobs]
    with mp.get_context("spawn").Pool(min(workers, len(seeds))) as pool:
        return list(pool.imap(_train_one, jobs))
