"""Learning curves of training runs: ``python -m agents.curves RUN [RUN ...] --out curves.png``.

Each panel shows a run's mean return on its validation episodes at every evaluation, with the
scripted references (``references.json``: the same episodes) as dashed lines.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def learning_curve(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """Timesteps and mean validation return [s] of every evaluation of a run."""
    scale = json.loads((run / "run_config.json").read_text())["hyperparameters"]["reward_scale"]
    with np.load(run / "evaluations.npz") as data:
        return data["timesteps"], data["results"].mean(axis=1) / scale


def draw_curve(ax: Any, run: Path, title: str = "") -> None:
    """One run's curve and its references on a matplotlib axis."""
    steps, returns = learning_curve(run)
    ax.plot(steps, returns, marker=".", color="C0", label="learned")
    refs_path = run / "references.json"
    refs = json.loads(refs_path.read_text()) if refs_path.exists() else {}
    for i, (name, value) in enumerate(refs.items()):
        ax.axhline(value, ls="--", lw=1, color=f"C{i + 1}", label=name)
    ax.set_title(title or run.name, fontsize=9)
    ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:g}k")
    ax.set_xlabel("timesteps (decisions with a choice)")
    ax.set_ylabel("mean validation return (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def save_curves(runs: Sequence[Path], path: Path, titles: Sequence[str] | None = None) -> bool:
    """A PNG with one panel per run; False (nothing written) without matplotlib or without
    evaluations yet."""
    runs = [r for r in runs if (r / "evaluations.npz").exists()]
    if not runs:
        return False
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # plots are an optional extra
        return False
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.4), dpi=120, squeeze=False)
    for i, (ax, run) in enumerate(zip(axes[0], runs, strict=True)):
        draw_curve(ax, run, titles[i] if titles else "")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="training run folders")
    parser.add_argument("--titles", nargs="+", help="one panel title per run")
    parser.add_argument("--out", type=Path, required=True, help="PNG file to write")
    args = parser.parse_args(argv)
    if args.titles and len(args.titles) != len(args.runs):
        parser.error("give one title per run")
    if not save_curves(args.runs, args.out, args.titles):
        parser.error("no run has evaluations yet (or matplotlib is not installed)")
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
