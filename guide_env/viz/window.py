"""The live window of ``render_mode="human"``: the renderer's frames shown with pygame (the
``render`` extra) at the environment's ``render_fps``, the episode's state in the title bar.

Headless machines run it with SDL's dummy video driver (``SDL_VIDEODRIVER=dummy``), which is
how the tests draw it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from guide_env.view import RobotView


def _pygame() -> Any:
    try:
        import pygame
    except ImportError as exc:
        raise DependencyNotInstalled(
            'render_mode="human" draws with pygame, which is not installed: '
            'pip install "guideinit[render]"'
        ) from exc
    return pygame


class Window:
    """One window, opened at the first frame, sized to it."""

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self._pygame = _pygame()
        self._screen = None
        self._clock = None
        self.closed = False  # by the user: the episode runs on without a window

    def show(self, frame: np.ndarray, view: RobotView, saved: float) -> None:
        """Draw ``frame`` (an RGB array) and wait out the frame period."""
        pg = self._pygame
        if self.closed:
            return
        if self._screen is None:
            pg.init()
            pg.display.init()
            self._screen = pg.display.set_mode((frame.shape[1], frame.shape[0]))
            self._clock = pg.time.Clock()
        surface = pg.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self._screen.blit(surface, (0, 0))
        target = f", target {view.target}" if view.target >= 0 else ""
        pg.display.set_caption(
            f"GuideInit  t = {view.time:.1f} s  robot {view.mode.name.lower()}{target}  "
            f"saved {saved:.1f} s"
        )
        if any(event.type == pg.QUIT for event in pg.event.get()):  # keeps it responsive too
            self.close()
            self.closed = True
            return
        pg.display.flip()
        self._clock.tick(self.fps)

    def image(self) -> np.ndarray:
        """What the window shows now, as an RGB array (rows, columns, 3)."""
        if self._screen is None:
            raise RuntimeError("the window has shown nothing yet")
        return self._pygame.surfarray.array3d(self._screen).swapaxes(0, 1)

    def close(self) -> None:
        if self._screen is not None:
            self._pygame.display.quit()
            self._screen = None
