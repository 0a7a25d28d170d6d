"""Where GuideInit keeps files between runs (no heavy imports: read before any kernel exists)."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """``$GUIDEINIT_CACHE`` if set, else ``~/.cache/guideinit``."""
    root = os.environ.get("GUIDEINIT_CACHE") or Path.home() / ".cache" / "guideinit"
    return Path(root)
