"""Top-down drawings of a world and of trajectories on it (matplotlib, headless)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from minav_core.figures import save_figure  # noqa: E402, F401  (the stages save their drawings with it)

from .maps import OBSTACLE, WALL  # noqa: E402

_MAP_COLOURS = ListedColormap(["#ffffff", "#8a6d4b", "#3b3b3b"])  # free, obstacle, wall


def draw_map(ax, world) -> None:
    """Walls dark, obstacles brown, floor white, in world metres (x east, y north)."""
    codes = np.zeros(world.grid.shape, dtype=np.int8)
    codes[world.grid == OBSTACLE] = 1
    codes[world.grid == WALL] = 2
    ax.imshow(codes, cmap=_MAP_COLOURS, vmin=0, vmax=2, extent=world.extent, origin="upper",
              interpolation="nearest")
    ax.set_xlim(world.extent[0], world.extent[1])
    ax.set_ylim(world.extent[2], world.extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_trajectories(ax, pose: np.ndarray, episode_ends: np.ndarray, *, cmap: str = "viridis",
                      linewidth: float = 0.6, alpha: float = 0.6) -> None:
    """One polyline per episode (no segment across a reset), coloured by episode order."""
    xy = np.asarray(pose, dtype=float)[:, :2]
    ends = np.asarray(episode_ends, dtype=np.int64)
    if len(xy) < 2:
        return
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    episode = np.searchsorted(ends, np.arange(len(xy) - 1), side="right")
    keep = np.ones(len(segments), dtype=bool)
    keep[ends[:-1] - 1] = False  # the step from an episode's last frame to the next episode's first
    lines = LineCollection(segments[keep], cmap=cmap, linewidths=linewidth, alpha=alpha)
    lines.set_array(episode[keep].astype(float))
    ax.add_collection(lines)


def draw_points(ax, xy: np.ndarray, **style) -> None:
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    ax.scatter(xy[:, 0], xy[:, 1], **style)


def new_figure(world, width_in: float = 6.0):
    xmin, xmax, ymin, ymax = world.extent
    fig, ax = plt.subplots(figsize=(width_in, width_in * (ymax - ymin) / (xmax - xmin) + 0.6))
    draw_map(ax, world)
    return fig, ax
