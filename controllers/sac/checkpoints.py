"""Compact actor weights: export from an SB3 SAC model, locate the committed ones.

The deterministic SAC action needs only the actor's mean path: the two hidden
layers (`latent_pi`) and the mean head (`mu`). Those six arrays (~270 KB as
float32) are what we commit, beside a provenance file that records how they
were made.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from controllers.files import atomic_write

WEIGHTS_DIR = Path(__file__).with_name("weights")
LAYER_KEYS = ("w0", "b0", "w1", "b1", "w2", "b2")


def weights_path(seed: int, weights_dir: Path | None = None) -> Path:
    return (weights_dir or WEIGHTS_DIR) / f"seed_{seed}.npz"


def provenance_path(seed: int, weights_dir: Path | None = None) -> Path:
    return (weights_dir or WEIGHTS_DIR) / f"seed_{seed}.provenance.json"


def actor_arrays(model: Any) -> dict[str, np.ndarray]:
    """The mean path of an SB3 SAC actor as float32 arrays (torch layout: out x in)."""
    linears = [m for m in model.policy.actor.latent_pi if hasattr(m, "weight")] + [model.policy.actor.mu]
    if len(linears) != 3:
        raise ValueError(f"expected a 2-hidden-layer actor, found {len(linears) - 1} hidden layers")
    arrays: dict[str, np.ndarray] = {}
    for i, lin in enumerate(linears):
        arrays[f"w{i}"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"b{i}"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    low, high = model.action_space.low, model.action_space.high
    arrays["action_low"] = np.asarray(low, dtype=np.float32)
    arrays["action_high"] = np.asarray(high, dtype=np.float32)
    return arrays


def save_actor(model: Any, path: Path) -> None:
    arrays = actor_arrays(model)
    atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays))


def load_actor_arrays(path: Path) -> dict[str, np.ndarray]:
    from controllers.errors import ControllerError

    if not path.is_file():
        raise ControllerError(f"SAC weights not found: {path} (train with `cosim train` or check the seed)")
    with np.load(path) as data:
        missing = [k for k in (*LAYER_KEYS, "action_low", "action_high") if k not in data]
        if missing:
            raise ControllerError(f"SAC weights {path} lack arrays {missing}")
        return {k: data[k] for k in data.files}


def write_json(path: Path, payload: dict[str, Any]) -> None:
    atomic_write(path, json.dumps(payload, indent=2, sort_keys=True) + "\n")
