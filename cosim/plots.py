"""Figures: the paper's Fig. 1 layout (e_y, e_psi, delta over time), plus lambda and mu when they vary."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def save(fig, path: Path) -> None:
    """Write a figure byte-reproducibly (no software/date metadata) and release it."""
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def _varies(results, key: str) -> bool:
    arrays = [r.trace[key] for r in results if key in r.trace]
    vals = np.concatenate(arrays) if arrays else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    return len(vals) > 0 and float(vals.max() - vals.min()) > 0


def plot_episodes(results, path: Path, title: str = "", labels: list[str] | None = None) -> None:
    """e_y, e_psi and delta against time for each episode; lambda and mu panels if they change."""
    blended = any("alpha" in r.trace for r in results)  # lambda only acts on the hybrid
    extra = [k for k in ("lambda", "mu_true") if _varies(results, k) and (k != "lambda" or blended)]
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
    save(fig, path)


def plot_ablation_traces(series: list[tuple[str, dict]], path: Path, title: str) -> None:
    """lambda(t) and e_y(t) of each variant on one scenario."""
    fig, (ax_l, ax_e) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for name, tr in series:
        t = np.asarray(tr["t"], dtype=float)
        if "lambda" in tr and name.startswith("hybrid"):
            ax_l.plot(t[: len(tr["lambda"])], np.asarray(tr["lambda"], dtype=float), label=name, lw=1.2)
        ax_e.plot(t, np.asarray(tr["e_y"], dtype=float), label=name, lw=1.1)
    ax_l.set_ylabel(r"$\lambda$")
    ax_e.set_ylabel("$e_y$ [m]")
    ax_e.set_xlabel("t [s]")
    for ax in (ax_l, ax_e):
        ax.grid(alpha=0.3)
    ax_e.legend(fontsize=7, ncol=4)
    ax_l.set_title(title)
    save(fig, path)


def plot_ablation_chart(rows: list[dict], path: Path) -> None:
    """Grouped horizontal bars: RMSE, mean max|e_y| and divergences per variant, a row group per scenario.

    The scenarios run down the page in the suite's order, so the figure grows in height with the suite
    (at 23 scenarios a chart of columns was 75 cm wide) and every name stays level and readable.
    """
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    metrics = [("rmse_ey_mean", "RMSE(e_y) [m] (convergent)"), ("max_abs_ey_mean", "mean max|e_y| [m]"),
               ("diverged", "diverged episodes")]
    n_v = max(len(variants), 1)
    fig, axes = plt.subplots(1, len(metrics), sharey=True,
                             figsize=(12, max(3.0, 0.085 * len(scenarios) * n_v + 1.4)))
    height = 0.8 / n_v
    y = np.arange(len(scenarios))
    table = {(r["scenario"], r["variant"]): r for r in rows}
    for ax, (key, label) in zip(axes, metrics, strict=True):
        for i, v in enumerate(variants):
            vals = [table.get((s, v), {}).get(key) for s in scenarios]
            ax.barh(y + (i - n_v / 2 + 0.5) * height, [np.nan if a is None else a for a in vals], height, label=v)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3, axis="x")
        ax.tick_params(axis="x", labelsize=7)
    axes[0].set_yticks(y, scenarios, fontsize=7)
    axes[0].set_ylim(len(scenarios) - 0.5, -0.5)  # the first scenario at the top
    axes[-1].legend(fontsize=7, loc="best")
    save(fig, path)


def plot_route_map(result, path: Path, title: str = "", dry_mu: float = 0.95) -> None:
    """The route (grey), the ego's path coloured by |e_y|, and where the surface under it was wet (mu < dry_mu)."""
    from matplotlib.collections import LineCollection

    tr = result.trace
    xy = result.route_xy
    fig, ax = plt.subplots(figsize=(8, 6))
    ax.plot(xy[:, 0], xy[:, 1], color="0.75", lw=6, solid_capstyle="round", label="route", zorder=1)
    x, y = tr["x"], tr["y"]
    ok = np.isfinite(x) & np.isfinite(y)
    mu = tr.get("mu_true", np.full(len(x), np.nan))
    wet = ok & (mu < dry_mu)
    if np.any(wet):
        ax.scatter(x[wet], y[wet], s=60, color="tab:blue", alpha=0.25, lw=0, label=f"wet (mu < {dry_mu})", zorder=2)
    pts = np.column_stack([x[ok], y[ok]])
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    err = np.abs(tr["e_y"][ok][:-1])
    lc = LineCollection(segs, cmap="inferno_r", linewidths=2.5, zorder=3)
    lc.set_array(err)
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, label="|e_y| [m]", shrink=0.8)
    ax.plot(*pts[0], "o", color="tab:green", zorder=4, label="start")
    ax.plot(*pts[-1], "s", color="tab:red", zorder=4, label="end")
    margin = 60.0
    ax.set_xlim(pts[:, 0].min() - margin, pts[:, 0].max() + margin)
    ax.set_ylim(pts[:, 1].min() - margin, pts[:, 1].max() + margin)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    save(fig, path)


def plot_v2x_timeline(result, path: Path, title: str = "") -> None:
    """Messages over the route: true vs estimated friction ahead, the estimate's age, and per-step counts."""
    tr = result.trace
    s = tr["s"]
    fig, (ax_mu, ax_age, ax_n) = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    ax_mu.plot(s, tr["mu_true"], color="k", lw=1.5, label=r"$\mu$ under the ego (truth)")
    ax_mu.plot(s, tr["mu_est"], color="tab:blue", lw=1.2, label=r"$\mu$ ahead (V2X world model)")
    if "lambda" in tr and "alpha" in tr:
        ax_l = ax_mu.twinx()
        ax_l.plot(s, tr["lambda"], color="tab:orange", lw=1.0, alpha=0.8, label=r"$\lambda$")
        ax_l.set_ylabel(r"$\lambda$", color="tab:orange")
    ax_mu.set_ylabel(r"$\mu$")
    ax_mu.legend(fontsize=8, loc="lower left")
    ax_age.plot(s, tr["mu_est_age"], color="tab:purple", lw=1.0)
    ax_age.set_ylabel("estimate age [s]")
    for key, color, marker in (("v2x_accepted", "tab:green", "o"), ("v2x_rejected", "tab:red", "x"),
                               ("v2x_lost", "0.5", ".")):
        if key in tr:
            vals = tr[key]
            hit = np.isfinite(vals) & (vals > 0)
            ax_n.scatter(s[hit], vals[hit], s=10, color=color, marker=marker, label=key.removeprefix("v2x_"))
    ax_n.set_ylabel("messages / step")
    ax_n.set_xlabel("s along the route [m]")
    ax_n.legend(fontsize=8, ncol=3)
    for ax in (ax_mu, ax_age, ax_n):
        ax.grid(alpha=0.3)
    if title:
        ax_mu.set_title(title)
    save(fig, path)
