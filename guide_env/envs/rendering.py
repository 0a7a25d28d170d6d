"""What the adapters share about drawing: the ``render_mode`` check, ``render()`` of their
worlds and ``close()`` of their windows (the frames themselves: :mod:`guide_env.viz.render`)."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np

from guide_env.viz.render import Display
from guide_env.world import GuidanceWorld


class Screens:
    """One :class:`~guide_env.viz.render.Display` per world an env steps, in ``render_mode``
    (one of ``modes``, or None: nothing is drawn)."""

    def __init__(
        self, render_mode: str | None, modes: Sequence[str], fps: float, count: int = 1
    ) -> None:
        if render_mode is not None and render_mode not in modes:
            raise ValueError(
                f"render_mode must be one of {list(modes)} or None, got {render_mode!r}"
            )
        self.mode = render_mode
        self.displays = [Display(render_mode, fps) for _ in range(count)] if render_mode else []

    @property
    def live(self) -> bool:
        """A window is shown at every reset and step (``human``)."""
        return self.mode == "human"

    def draw(
        self, worlds: Sequence[GuidanceWorld], started: bool
    ) -> list[np.ndarray | None] | None:
        """Each world's frame (None in a window), or None without a render mode."""
        if self.mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to make()")
            return None
        if not started:
            raise RuntimeError("call reset() before render()")
        return [d(w) for d, w in zip(self.displays, worlds, strict=True)]

    def close(self) -> None:
        for display in self.displays:
            display.close()
