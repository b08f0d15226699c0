"""A PNG of a floor's forecast: every robot's path, its start and its pose at the horizon (and, for a
back-test, the path it was logged on, dashed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


def plot_floor(forecast: pd.DataFrame, path: str | Path, logged: pd.DataFrame | None = None) -> None:
    """Draw ``forecast`` (``robot_id, step, x, y, theta``) to ``path`` (PNG, written atomically).

    ``logged``: the same table of what happened (a back-test), drawn dashed in each robot's colour.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pincode.core.atomic import atomic_path

    fig, ax = plt.subplots(figsize=(9, 6), dpi=110)
    truth = dict(tuple(logged.sort_values("step").groupby("robot_id", sort=False))) if logged is not None else {}
    for robot, track in forecast.sort_values("step").groupby("robot_id", sort=False):
        xy = track[["x", "y"]].to_numpy()
        (line,) = ax.plot(xy[:, 0], xy[:, 1], lw=1.2, alpha=0.8)
        if robot in truth:
            ax.plot(truth[robot]["x"], truth[robot]["y"], "--", lw=0.9, alpha=0.7, color=line.get_color())
        ax.plot(*xy[0], "o", ms=3, color=line.get_color())
        end = track.iloc[-1]
        ax.arrow(
            end.x,
            end.y,
            0.8 * np.cos(end.theta),
            0.8 * np.sin(end.theta),
            width=0.08,
            color=line.get_color(),
            length_includes_head=True,
        )
    horizon = int(forecast["step"].max())
    dashed = ", dashed: logged" if truth else ""
    ax.set(
        title=f"forecast of {forecast['robot_id'].nunique()} robots over {horizon} s "
        f"(dot: start, arrow: heading at {horizon} s{dashed})",
        xlabel="x [m]",
        ylabel="y [m]",
        aspect="equal",
    )
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
