"""Figures of a sweep and of single episodes, written as PNGs on the Agg canvas (no pyplot: no
global state, and the caller's matplotlib backend is untouched).

- :func:`write_plots`: per domain, saved time and guided count per policy and inflow with their
  95% confidence intervals (``saved_<domain>.png``), and the trade-off of undeployed time against
  saved time, one point per policy per (domain, inflow) cell (``tradeoff.png``);
- :func:`plot_episode`: one episode's true pedestrian trajectories on the map, with the guided
  pedestrians' positions when guidance began marked by stars.

Needs matplotlib (``pip install guideinit[plots]``).
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import Agent, run_episode
from guide_env.domain import Domain, parse_domain
from guide_env.viz.recording import EpisodeRecorder
from guide_env.world import GuidanceWorld
from harness.buildings import building_kind

DPI = 100
_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            "plotting needs matplotlib: install it with `pip install guideinit[plots]`"
        ) from exc


def safe_name(domain: str | Domain) -> str:
    """A filesystem-safe name for ``domain``: the canonical id of a built-in domain, else the
    map file's stem with every run of characters other than letters, digits, ``_``, ``.`` and
    ``-`` replaced by ``_``."""
    parsed = parse_domain(domain)
    if parsed.builtin is not None:
        return parsed.builtin
    stem = Path(parsed.name).stem or parsed.name
    return _SAFE.sub("_", stem).strip("._") or "domain"


def _new_figure(width_in: float, height_in: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically (temporary file + ``os.replace``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fig.savefig(tmp, dpi=DPI, format="png")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _yerr(stat: dict[str, float]) -> tuple[float, float]:
    """Lower and upper error-bar lengths of a ``describe`` entry (never negative)."""
    m = stat["mean"]
    return max(0.0, m - stat["ci_low"]), max(0.0, stat["ci_high"] - m)


def _colours(policies: Sequence[str]) -> dict[str, Any]:
    import matplotlib as mpl

    palette = mpl.colormaps["tab10"]
    return {p: palette(i % 10) for i, p in enumerate(policies)}


def _cells(summary: dict[str, Any]) -> dict[tuple[str, float, str], dict[str, Any]]:
    return {(c["domain"], float(c["inflow"]), c["policy"]): c for c in summary["cells"]}


def _plot_saved(summary: dict[str, Any], domain: str, path: Path) -> Path | None:
    """Saved time (top row) and guided count (bottom row) per policy, one column per inflow."""
    cells = _cells(summary)
    policies = list(summary["policies"])
    inflows = [
        f for f in summary["inflows"] if any((domain, float(f), p) in cells for p in policies)
    ]
    if not inflows:
        return None
    colours = _colours(policies)
    fig = _new_figure(max(4.5, 3.2 * len(inflows)), 6.5)
    rows = (("saved_time", "saved time [s]"), ("guided", "guided [pedestrians]"))
    axes = fig.subplots(2, len(inflows), squeeze=False, sharex=True)
    x = np.arange(len(policies))
    for j, f in enumerate(inflows):
        for i, (metric, label) in enumerate(rows):
            ax = axes[i][j]
            for k, p in enumerate(policies):
                c = cells.get((domain, float(f), p))
                if c is None or metric not in c["metrics"]:
                    continue
                s = c["metrics"][metric]
                lo, hi = _yerr(s)
                ax.bar(x[k], s["mean"], width=0.7, color=colours[p], alpha=0.85)
                ax.errorbar(
                    x[k], s["mean"], yerr=[[lo], [hi]], fmt="none", ecolor="black", capsize=4
                )
            ax.axhline(0.0, color="#777777", linewidth=0.8)
            ax.grid(axis="y", alpha=0.3)
            if i == 0:
                ax.set_title(f"inflow {float(f):g} ped/s", fontsize=10)
            if j == 0:
                ax.set_ylabel(label)
            ax.set_xticks(x)
            ax.set_xticklabels(policies, rotation=30, ha="right", fontsize=8)
    level = summary.get("bootstrap", {}).get("level", 0.95)
    fig.suptitle(f"Domain {domain}: mean over seeds, {level:.0%} bootstrap CI", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def _plot_tradeoff(summary: dict[str, Any], records: Sequence[dict[str, Any]], path: Path) -> Path:
    """Undeployed time (x) against saved time (y): one point per policy per (domain, inflow)
    cell with both intervals as error bars; each seed's record a faint dot behind."""
    policies = list(summary["policies"])
    colours = _colours(policies)
    markers = "osD^vP*Xh<>"
    domains = list(summary["domains"])
    fig = _new_figure(8.0, 6.0)
    ax = fig.add_subplot(1, 1, 1)
    for r in records:
        if r.get("policy") in colours and "undeployed_time" in r and "saved_time" in r:
            ax.plot(
                r["undeployed_time"],
                r["saved_time"],
                ".",
                color=colours[r["policy"]],
                alpha=0.25,
                markersize=4,
                zorder=1,
            )
    labelled: set[tuple[str, float]] = set()
    for c in summary["cells"]:
        m = c["metrics"]
        if "undeployed_time" not in m or "saved_time" not in m:
            continue
        u, s = m["undeployed_time"], m["saved_time"]
        xlo, xhi = _yerr(u)
        ylo, yhi = _yerr(s)
        d = domains.index(c["domain"]) if c["domain"] in domains else 0
        ax.errorbar(
            u["mean"],
            s["mean"],
            xerr=[[xlo], [xhi]],
            yerr=[[ylo], [yhi]],
            fmt=markers[d % len(markers)],
            color=colours.get(c["policy"], "black"),
            markeredgecolor="black",
            markeredgewidth=0.5,
            capsize=3,
            zorder=3,
        )
        key = (c["domain"], float(c["inflow"]))
        if key in labelled:
            continue
        labelled.add(key)  # one label per cell, beside its first policy's point
        ax.annotate(
            f"{c['domain']} @{float(c['inflow']):g}",
            (u["mean"], s["mean"]),
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=7,
            color="#444444",
            zorder=4,
        )
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], marker="o", linestyle="none", color=colours[p], label=p) for p in policies
    ]
    handles += [
        Line2D([], [], marker=markers[i % len(markers)], linestyle="none", color="grey", label=d)
        for i, d in enumerate(domains)
    ]
    ax.legend(handles=handles, fontsize=8, loc="best", title="policy / domain")
    ax.axhline(0.0, color="#777777", linewidth=0.8)
    ax.grid(alpha=0.3)
    ax.set_xlabel("undeployed time [s] (background task lost)")
    ax.set_ylabel("saved time [s] (pedestrians' gain)")
    level = summary.get("bootstrap", {}).get("level", 0.95)
    ax.set_title(f"Trade-off per policy and cell (mean, {level:.0%} bootstrap CI)", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def _plot_buildings(summary: dict[str, Any], records: Sequence[dict[str, Any]], path: Path) -> Path:
    """Per kind of generated building (a panel each, inflows side by side): each map's mean
    saved time per policy as a dot, the mean over maps and seeds with its interval as a bar."""
    policies = list(summary["policies"])
    colours = _colours(policies)
    rows = summary["buildings"]
    fig = _new_figure(max(4.5, 3.4 * len(rows)), 4.5)
    axes = fig.subplots(1, len(rows), squeeze=False)[0]
    for ax, row in zip(axes, rows, strict=True):
        per_map: dict[tuple[str, str], list[float]] = {}
        for r in records:
            if building_kind(r["domain"]) == row["kind"] and float(r["inflow"]) == row["inflow"]:
                per_map.setdefault((r["policy"], r["domain"]), []).append(r["saved_time"])
        for k, p in enumerate(policies):
            e = row["policies"].get(p)
            if e is None:
                continue
            s = e["saved_time"]
            lo, hi = _yerr(s)
            ax.bar(k, s["mean"], width=0.7, color=colours[p], alpha=0.5)
            ax.errorbar(k, s["mean"], yerr=[[lo], [hi]], fmt="none", ecolor="black", capsize=4)
            dots = [np.mean(v) for (q, _), v in per_map.items() if q == p]
            jitter = np.linspace(-0.25, 0.25, len(dots)) if len(dots) > 1 else [0.0]
            ax.plot(
                k + np.asarray(jitter),
                dots,
                ".",
                color=colours[p],
                markeredgecolor="black",
                markeredgewidth=0.3,
                markersize=5,
            )
        ax.set_xticks(range(len(policies)))
        ax.set_xticklabels(policies, rotation=30, ha="right", fontsize=8)
        ax.set_title(f"{row['kind']}, {row['maps']} maps, {row['inflow']:g} ped/s", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("saved time [s]")
    fig.suptitle(
        "Across generated buildings: a dot per map (mean over seeds);\n"
        "bars: mean over maps and seeds, 95% interval over both",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, path)


def write_plots(
    summary: dict[str, Any], records: list[dict[str, Any]], out_dir: Path
) -> list[Path]:
    """Write the sweep's figures into ``out_dir`` and return their paths: ``saved_<domain>.png``
    per domain (saved time and guided count per policy, a column per inflow, 95% CI error bars;
    a map-file domain is named by :func:`safe_name`) and ``tradeoff.png`` (undeployed against
    saved time per policy and cell). ``summary`` is :func:`~harness.stats.summarise`
    's output (as in ``summary.json``), ``records`` the per-episode records behind it (drawn as
    faint per-seed dots; may be empty). Generated maps get ``buildings.png`` across each kind's
    maps instead of a figure each."""
    _require_matplotlib()
    out_dir = Path(out_dir)
    written: list[Path] = []
    used: set[str] = set()
    generated = {d for d in summary["domains"] if building_kind(d) is not None}
    if generated:  # one figure across each kind's buildings instead of one per map
        written.append(_plot_buildings(summary, records, out_dir / "buildings.png"))
        summary = {
            **summary,
            "domains": [d for d in summary["domains"] if d not in generated],
            "cells": [c for c in summary["cells"] if c["domain"] not in generated],
        }
        records = [r for r in records if r.get("domain") not in generated]
        if not summary["cells"]:
            return written
    for domain in summary["domains"]:
        name = safe_name(domain)
        base, k = name, 2
        while name in used:  # two map files with the same stem
            name, k = f"{base}_{k}", k + 1
        used.add(name)
        p = _plot_saved(summary, domain, out_dir / f"saved_{name}.png")
        if p is not None:
            written.append(p)
    written.append(_plot_tradeoff(summary, records, out_dir / "tradeoff.png"))
    return written


def record_episode(world: GuidanceWorld, agent: Agent | list[Agent], seed: int) -> dict[str, Any]:
    """Run one episode of ``agent`` (driving robot 0; a list: one per robot) on ``world`` with
    a recorder watching
    (:class:`~guide_env.viz.recording.EpisodeRecorder`, as replays are made): ``tracks``
    ``(n, D, 2)``, each pedestrian's true position at the start and after every decision (NaN
    where absent), ``steps`` ``(D,)`` the model step of each, and ``services``, robot 0's
    attempted switches as dicts (target, start_step, guide_step, outcome)."""
    recorder = EpisodeRecorder()
    run_episode(world, agent if isinstance(agent, list) else [agent], seed, recorder)
    rec = recorder.recordings[-1]
    return {
        "tracks": rec.tracks(),
        "steps": np.asarray(rec.steps, dtype=np.int64),
        "services": rec.services(),
    }


def _position_at(tracks: np.ndarray, steps: np.ndarray, ped: int, step: int) -> np.ndarray | None:
    """``ped``'s recorded position at the first record at or after model ``step`` (the guided
    stand still while guided, so that is where guidance began), else its last recorded one."""
    track = tracks[ped]
    valid = np.all(np.isfinite(track), axis=1)
    after = np.flatnonzero(valid & (steps >= step))
    if after.size:
        return track[after[0]]
    before = np.flatnonzero(valid)
    return track[before[-1]] if before.size else None


# How an episode plot marks a service: (marker, size, colour, legend), by how it ended
SERVICE_MARKS = {
    "guided": ("*", 16, "#ffd700", "guidance began"),
    "refused": ("o", 9, "#dd6b20", "offer declined"),
    "lost": ("X", 10, "#762a83", "switch failed / aborted"),
}


def _service_mark(sv: dict) -> tuple[str, int]:
    """A service's mark and the model step it is drawn at: where guidance began or the offer
    was declined, else (a switch that failed or was aborted) where it started."""
    if sv["outcome"] == "refused":
        return "refused", sv["guide_step"]
    if sv["guide_step"] >= 0:
        return "guided", sv["guide_step"]
    return "lost", sv["start_step"]


def plot_episode(
    world: GuidanceWorld, agent: Agent | list[Agent], seed: int, path: str | os.PathLike[str]
) -> Path:
    """Run one episode (see :func:`record_episode`) and draw it to the PNG ``path``: the map,
    every pedestrian's true trajectory (sampled once per decision), and a star where each guided
    pedestrian stood when guidance began (a circle where the offer was declined; a cross where a
    switch failed or was aborted, at its start). Returns the path."""
    _require_matplotlib()
    from matplotlib.lines import Line2D

    from guide_env.viz import draw as mdraw

    rec = record_episode(world, agent, seed)
    tracks, steps, services = rec["tracks"], rec["steps"], rec["services"]
    n_guided = sum(sv["outcome"] == "completed" for sv in services)
    n_refused = sum(sv["outcome"] == "refused" for sv in services)
    title = (
        f"{world.spec.name}: seed {seed}, {tracks.shape[0]} pedestrians, "
        f"{len(services)} switches, {n_guided} guided"
    ) + (f", {n_refused} declined" if n_refused else "")
    width, height = mdraw.image_size(world.spec)
    fig = _new_figure(width / DPI, height / DPI)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0 - mdraw.TITLE_PX / height))
    mdraw.draw_floor(ax, world.spec, world.geometry)
    mdraw.draw_trajectories(ax, tracks if tracks.shape[1] >= 2 else None)
    mdraw.draw_places(ax, world.spec)
    drawn = {"guided", "lost"}  # always in the legend; a declined offer where there was one
    for sv in services:
        kind, step = _service_mark(sv)
        pos = _position_at(tracks, steps, sv["target"], step)
        if pos is None:
            continue
        marker, size, colour, _ = SERVICE_MARKS[kind]
        drawn.add(kind)
        ax.plot(*pos, marker=marker, markersize=size, color=colour, linestyle="none")
        ax.lines[-1].set(markeredgecolor="black", markeredgewidth=0.8, zorder=7)
    handles = [
        Line2D([], [], marker=m, markersize=0.75 * size, color=colour, label=label)
        for kind, (m, size, colour, label) in SERVICE_MARKS.items()
        if kind in drawn
    ]
    for h in handles:
        h.set(linestyle="none", markeredgecolor="black")
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.85)
    fig.suptitle(title, fontsize=12, y=0.995, va="top")
    return _save(fig, Path(path))
