"""Draw a map and sampled pedestrian trajectories to a PNG, in the style of the paper's Fig. 3.

Free space is light, walls and obstacles dark; entrances are arrows along their inward heading,
destinations labelled stars, the robot home a square. Each trajectory has its own colour and fades
from opaque at its entrance to pale at its end. Needs matplotlib (``pip install guideinit[plots]``).

Command line::

    python -m guide_env.viz.draw --domain II --pedestrians 12 --seed 0 --out domain_II.png
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from guide_env.config import Config
from guide_env.crowd.population import sample_arrivals, unguided_trajectories
from guide_env.domain import parse_domain
from guide_env.geometry import get_geometry
from guide_env.geometry.tables import Geometry
from guide_env.maps.model import MapSpec

DEFAULT_WIDTH_PX = 1200  # [px] width of the written image
DPI = 100
_PAD = 1.5  # [m] margin drawn around the map's bounds
TITLE_PX = 50  # [px] band above the map reserved for the title
_FADE_MIN = 0.12  # [-] opacity of a trajectory at its end
_FREE = "#f6f3ea"
_WALL = "#4a4a4a"
_OUTSIDE = "#d9d9d9"
_OBSTACLE = "#9a9a9a"


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            "drawing maps needs matplotlib: install it with `pip install guideinit[plots]`"
        ) from exc


def image_size(spec: MapSpec, width_px: int = DEFAULT_WIDTH_PX) -> tuple[int, int]:
    """(width, height) in pixels of the image :func:`draw_map` writes for ``spec``."""
    x0, y0, x1, y1 = spec.bounds
    aspect = (y1 - y0 + 2 * _PAD) / (x1 - x0 + 2 * _PAD)
    return width_px, max(1, round(width_px * aspect)) + TITLE_PX


def _polygon_path(polygon: Polygon) -> Any:
    from matplotlib.path import Path as MplPath

    polygon = orient(polygon, 1.0)  # holes clockwise: matplotlib fills by the winding rule
    vertices: list[np.ndarray] = []
    codes: list[np.ndarray] = []
    for ring in [polygon.exterior, *polygon.interiors]:
        xy = np.asarray(ring.coords)
        c = np.full(len(xy), MplPath.LINETO, dtype=np.uint8)
        c[0] = MplPath.MOVETO
        c[-1] = MplPath.CLOSEPOLY
        vertices.append(xy)
        codes.append(c)
    return MplPath(np.vstack(vertices), np.concatenate(codes))


def _trajectory_segments(track: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segments between consecutive valid positions of one ``(T+1, 2)`` track, and each
    segment's time fraction in [0, 1] along the track's recorded life."""
    valid = np.all(np.isfinite(track), axis=1)
    both = valid[:-1] & valid[1:]
    idx = np.flatnonzero(both)
    if idx.size == 0:
        return np.zeros((0, 2, 2)), np.zeros(0)
    segs = np.stack([track[idx], track[idx + 1]], axis=1)
    last = int(np.flatnonzero(valid)[-1])
    frac = idx / max(last, 1)
    return segs, frac


def draw_map(
    spec: MapSpec,
    geometry: Geometry | None = None,
    trajectories: np.ndarray | None = None,
    path: str | os.PathLike[str] = "map.png",
    title: str | None = None,
    width_px: int = DEFAULT_WIDTH_PX,
) -> Path:
    """Write a PNG of the map (and of ``trajectories``, ``(n, T+1, 2)`` with NaN once a pedestrian
    has left, as from ``unguided_trajectories``) to ``path``; returns the path.

    ``geometry`` adds the boundary of the walkable area (free space shrunk by the body margin) as
    a dashed line; the image is :func:`image_size` pixels.
    """
    _require_matplotlib()
    # The Agg canvas directly, not pyplot: no global state, and the caller's backend is untouched.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    width, height = image_size(spec, width_px)
    fig = Figure(figsize=(width / DPI, height / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0 - TITLE_PX / height))
    draw_floor(ax, spec, geometry)
    draw_trajectories(ax, trajectories)
    draw_places(ax, spec)
    fig.suptitle(title if title is not None else spec.name, fontsize=14, y=0.995, va="top")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI, format="png")
    return out


def draw_floor(ax: Any, spec: MapSpec, geometry: Geometry | None = None) -> None:
    """Free space, walls, obstacles and (with ``geometry``) the walkable boundary on ``ax``:
    the base every map figure is drawn on."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import PathPatch

    x0, y0, x1, y1 = spec.bounds
    ax.set_xlim(x0 - _PAD, x1 + _PAD)
    ax.set_ylim(y0 - _PAD, y1 + _PAD)
    ax.set_aspect("equal", adjustable="box")
    ax.set_axis_off()
    ax.add_patch(
        PathPatch(
            _polygon_path(spec.free_space.envelope.buffer(_PAD, join_style="mitre")),
            facecolor=_OUTSIDE,
            edgecolor="none",
            zorder=0,
        )
    )
    ax.add_patch(
        PathPatch(
            _polygon_path(spec.free_space),
            facecolor=_FREE,
            edgecolor=_WALL,
            linewidth=2.2,
            zorder=1,
        )
    )
    for ring in spec.free_space.interiors:
        ax.add_patch(
            PathPatch(
                _polygon_path(Polygon(ring)),
                facecolor=_OBSTACLE,
                edgecolor=_WALL,
                linewidth=1.5,
                zorder=1.2,
            )
        )
    if geometry is not None and geometry.walkable_walls.size:
        segs = geometry.walkable_walls.reshape(-1, 2, 2)
        ax.add_collection(
            LineCollection(
                segs, colors="#b8ab85", linewidths=0.8, linestyles=(0, (3, 3)), zorder=1.5
            )
        )


def draw_trajectories(ax: Any, trajectories: np.ndarray | None) -> None:
    """Each track in its own colour, fading from opaque at entry to pale at its last position."""
    if trajectories is None:
        return
    import matplotlib as mpl
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba

    tracks = np.asarray(trajectories, dtype=np.float64)
    if tracks.ndim != 3 or tracks.shape[2] != 2:
        raise ValueError(f"trajectories must have shape (n, T+1, 2), got {tracks.shape}")
    palette = mpl.colormaps["tab10"]
    for i, track in enumerate(tracks):
        segs, frac = _trajectory_segments(track)
        if segs.shape[0] == 0:
            continue
        rgba = np.tile(to_rgba(palette(i % 10)), (segs.shape[0], 1))
        rgba[:, 3] = 1.0 - (1.0 - _FADE_MIN) * frac
        ax.add_collection(LineCollection(segs, colors=rgba, linewidths=1.6, zorder=2))
        start = track[0]
        if np.all(np.isfinite(start)):
            ax.plot(*start, "o", color=palette(i % 10), markersize=3, zorder=2.5)


def draw_places(ax: Any, spec: MapSpec) -> None:
    """Entrances as arrows along their inward heading, destinations as labelled stars and the
    robot home as a square, on ``ax``."""
    span = max(spec.bounds[2] - spec.bounds[0], spec.bounds[3] - spec.bounds[1])
    arrow = max(1.2, 0.05 * span)  # [m]
    label = {
        "fontsize": 8,
        "zorder": 6,
        "bbox": {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8},
    }
    for e in spec.entrances:
        x, y = e.position
        dx, dy = arrow * math.cos(e.heading), arrow * math.sin(e.heading)
        ax.annotate(
            "",
            xy=(x + dx, y + dy),
            xytext=(x, y),
            arrowprops={"arrowstyle": "-|>", "color": "#1b7837", "lw": 2.5, "mutation_scale": 18},
            zorder=5,
        )
        # The label sits just past the arrow's tip and extends inward, so it is never clipped.
        c, s = math.cos(e.heading), math.sin(e.heading)
        ha = "left" if c > 0.5 else "right" if c < -0.5 else "center"
        va = "bottom" if s > 0.5 else "top" if s < -0.5 else "center"
        ax.text(x + 1.15 * dx, y + 1.15 * dy, e.name, color="#1b7837", ha=ha, va=va, **label)
    for d in spec.destinations:
        x, y = d.position
        ax.plot(
            x,
            y,
            marker="*",
            markersize=15,
            color="#d6604d",
            markeredgecolor="black",
            markeredgewidth=0.6,
            zorder=5,
        )
        ax.text(x, y + 0.9, d.name, color="#8c2d04", ha="center", va="bottom", **label)
    if spec.robot_home is not None:
        x, y = spec.robot_home
        ax.plot(
            x,
            y,
            marker="s",
            markersize=10,
            color="#2166ac",
            markeredgecolor="black",
            markeredgewidth=0.6,
            zorder=5,
        )
        ax.text(x, y - 0.8, "robot home", color="#2166ac", ha="center", va="top", **label)


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m guide_env.viz.draw",
        description="Draw a map with sampled unguided pedestrian trajectories to a PNG.",
    )
    parser.add_argument(
        "--domain",
        default="I",
        help="built-in domain id (I, II, III) or a map file path (default: I)",
    )
    parser.add_argument(
        "--pedestrians",
        type=int,
        default=12,
        help="number of sampled pedestrians to draw (default: 12; 0 for none)",
    )
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default: 0)")
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="model steps to record per pedestrian (default: the give-up age)",
    )
    parser.add_argument(
        "--out",
        default=None,
        help="output PNG path (default: domain_<name>.png in the current dir)",
    )
    parser.add_argument("--title", default=None, help="title (default: the map's name)")
    parser.add_argument(
        "--width",
        type=int,
        default=DEFAULT_WIDTH_PX,
        help=f"image width in pixels (default: {DEFAULT_WIDTH_PX})",
    )
    args = parser.parse_args(argv)
    if args.pedestrians < 0:
        parser.error("--pedestrians must be >= 0")
    if args.steps is not None and args.steps < 1:
        parser.error("--steps must be >= 1")
    if args.width < 100:
        parser.error("--width must be >= 100 pixels")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse(argv)
    config = Config()
    domain = parse_domain(args.domain)
    spec = domain.load(config)
    geometry = get_geometry(spec, config)
    tracks = None
    if args.pedestrians > 0:
        arrivals = sample_arrivals(geometry, config, args.seed, count=args.pedestrians)
        tracks = unguided_trajectories(geometry, config, arrivals, args.steps)
    out = args.out or f"domain_{domain.builtin or Path(domain.name).stem}.png"
    written = draw_map(spec, geometry, tracks, out, args.title, args.width)
    print(written)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
