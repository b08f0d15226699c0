"""The report's figures as PNG (matplotlib's object API on the Agg canvas; no pyplot global state).

- :func:`plot_trajectories`: a few validation windows, ground truth (blue), PINCoDE (red) and the
  unicycle (cyan) as in the paper's figures, with heading arrows every ``arrow_every_s`` seconds;
- :func:`plot_ade_vs_horizon`: ADE against horizon, one line per model;
- :func:`plot_error_histogram`: the distribution of per-trajectory ADE (one robot in one window).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

COLOURS = {"truth": "tab:blue", "pincode": "tab:red", "unicycle": "c", "constant_velocity": "tab:gray"}


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: str | Path) -> Path:
    from pincode.core.atomic import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    return path


def _colour(name: str, index: int) -> str:
    if name in COLOURS:
        return COLOURS[name]
    if name.startswith("pincode") and "no_physics" not in name:
        return COLOURS["pincode"]
    palette = ("tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "k")
    return palette[index % len(palette)]


def plot_trajectories(
    truth: np.ndarray,
    predictions: dict[str, np.ndarray],
    path: str | Path,
    window_ids: Sequence[int] | np.ndarray | None = None,
    arrow_every_s: int = 5,
    dt_s: float = 1.0,
) -> Path:
    """One panel per window: every robot's path for the truth and each model in ``predictions``.

    ``truth``: ``(k, R, T, 3)``; ``predictions``: name -> ``(k, R, T, 3)`` (draw two or three models).
    Arrows every ``arrow_every_s`` seconds point along the heading; their length is the distance
    covered in the next half interval (proportional to the speed, as in the paper; none at standstill).
    """
    k = truth.shape[0]
    fig = _figure(5.0 * max(k, 1), 5.0)
    every = max(1, round(arrow_every_s / dt_s))
    series = [("ground truth", "truth", truth)] + [(n, n, p) for n, p in predictions.items()]
    for i in range(k):
        ax = fig.add_subplot(1, max(k, 1), i + 1)
        for j, (label, key, poses) in enumerate(series):
            colour = _colour(key, j)
            for r in range(poses.shape[1]):
                xy = poses[i, r, :, :2]
                ax.plot(
                    xy[:, 0],
                    xy[:, 1],
                    color=colour,
                    lw=2.6 if key == "truth" else 1.2,
                    alpha=0.9,
                    label=label if r == 0 else None,
                )
                step = np.linalg.norm(np.diff(xy, axis=0), axis=-1)  # (T-1,) metres per sample
                at = np.arange(0, step.shape[0], every)
                length = 0.5 * every * step[at]
                sel = poses[i, r, at]
                moving = length > 1e-3
                if moving.any():
                    ax.quiver(
                        sel[moving, 0],
                        sel[moving, 1],
                        length[moving] * np.cos(sel[moving, 2]),
                        length[moving] * np.sin(sel[moving, 2]),
                        color=colour,
                        angles="xy",
                        scale_units="xy",
                        scale=1.0,
                        width=0.004,
                        alpha=0.8,
                    )
            ax.plot(poses[i, :, 0, 0], poses[i, :, 0, 1], "o", color="k", ms=3)
        title = f"window {int(window_ids[i])}" if window_ids is not None else f"example {i}"
        ax.set_title(f"{title}, {(truth.shape[2] - 1) * dt_s:g} s")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        if i == 0:
            ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def plot_ade_vs_horizon(ade_by_model: dict[str, dict[int, float]], path: str | Path) -> Path:
    """ADE [m] against horizon [s], one line per model (``name -> {horizon: ade}``)."""
    fig = _figure(7.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    for j, (name, values) in enumerate(ade_by_model.items()):
        hs = sorted(values)
        ax.plot(
            hs,
            [values[h] for h in hs],
            marker="o",
            label=name,
            color=_colour(name, j),
            lw=2.2 if name.startswith("pincode") or name == "unicycle" else 1.2,
        )
    ax.set_xlabel("horizon [s]")
    ax.set_ylabel("ADE [m]")
    ax.set_title("ADE against horizon")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_error_histogram(errors: dict[str, np.ndarray], horizon_s: int, path: str | Path, bins: int = 40) -> Path:
    """Histogram of per-trajectory ADE [m] at ``horizon_s`` for each model in ``errors``."""
    fig = _figure(7.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    finite = [e[np.isfinite(e)] for e in errors.values() if e.size]
    top = max((float(np.quantile(e, 0.99)) for e in finite if e.size), default=1.0) or 1.0
    edges = np.linspace(0.0, top, bins + 1)
    for j, (name, e) in enumerate(errors.items()):
        ax.hist(
            np.clip(e, 0, top),
            bins=edges,
            histtype="step",
            lw=1.8,
            color=_colour(name, j),
            label=f"{name} (median {np.median(e):.2f} m)",
        )
    ax.set_xlabel(f"per-trajectory ADE at {horizon_s} s [m] (clipped at the 99th percentile)")
    ax.set_ylabel("trajectories (robot-windows)")
    ax.set_title("Distribution of per-trajectory errors")
    ax.legend(fontsize=8)
    return _save(fig, path)
