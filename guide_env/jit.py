"""The compile options shared by every per-element kernel.

Per-step functions run without numba's reference counting: they allocate nothing, and NRT's atomic
increments on every array passed or read cost about ten times the model's own work.
"""

from __future__ import annotations

import numba as nb

hot = nb.njit(cache=True, _nrt=False)
