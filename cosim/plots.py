"""Figures: the paper's Fig. 1 layout (e_y, e_psi, delta over time), plus lambda and mu when they vary."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _varies(results, key: str) -> bool:
    vals = np.concatenate([r.trace[key] for r in results if key in r.trace]) if results else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    return len(vals) > 0 and float(vals.max() - vals.min()) > 0


def plot_episodes(results, path: Path, title: str = "", labels: list[str] | None = None) -> None:
    """e_y, e_psi and delta against time for each episode; lambda and mu panels if they change."""
    extra = [k for k in ("lambda", "mu_true") if _varies(results, k)]
    panels = [("e_y", "$e_y$ [m]"), ("e_psi", r"$e_\psi$ [rad]"), ("delta", r"$\delta$ [rad]")]
    panels += [(k, {"lambda": r"$\lambda$", "mu_true": r"$\mu$ (true)"}[k]) for k in extra]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 1.9 * len(panels) + 0.6), sharex=True)
    many = len(results) > 6
    for i, res in enumerate(results):
        t = res.trace["t"]
        label = labels[i] if labels else None
        for ax, (key, _) in zip(axes, panels, strict=True):
            if key in res.trace:
                ax.plot(t, res.trace[key], lw=0.8 if many else 1.3, alpha=0.6 if many else 1.0, label=label)
    for ax, (_, ylabel) in zip(axes, panels, strict=True):
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    if labels:
        axes[0].legend(fontsize=8, ncol=min(4, len(labels)))
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
