"""A recorded episode as one self-contained HTML file: the page's script and the episode's data
are inline, so it opens in any browser with no server and no network.

The data is compact: positions as centimetres (``uint16``, from the map's lower-left corner;
coarser for maps over 650 m), probabilities as bytes, each array base64-encoded; a 1000 s
episode at 0.1 arrivals/s is a few hundred kilobytes. The page itself is ``replay.html`` beside
this module; ``REPLAY_DATA`` in it is replaced by the episode.
"""

from __future__ import annotations

import base64
import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from guide_env.geometry.raycast import ray_distance
from guide_env.robot import RobotMode
from guide_env.viz.recording import EVENTS, HIDDEN_MODES, Recording

PLACEHOLDER = "/*REPLAY_DATA*/null"
SIGHT_RAYS = 72  # rays outlining a limited sensor's view in a replay


def _b64(values: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype=dtype).tobytes()).decode("ascii")


def _probability_bytes(p: np.ndarray) -> np.ndarray:
    return np.clip(np.round(p * 254), 0, 254).astype(np.uint8)


def _map_payload(rec: Recording) -> dict[str, Any]:
    spec = rec.world.spec
    rings = [spec.free_space.exterior, *spec.free_space.interiors]
    return {
        "name": spec.name,
        "bounds": [round(v, 3) for v in spec.bounds],
        "rings": [[round(c, 3) for xy in ring.coords for c in xy] for ring in rings],
        "entrances": [
            {"name": e.name, "x": e.position[0], "y": e.position[1], "heading": e.heading}
            for e in spec.entrances
        ],
        "destinations": [
            {"name": d.name, "x": d.position[0], "y": d.position[1]} for d in spec.destinations
        ],
        "home": list(spec.robot_home) if spec.robot_home is not None else None,
        # where the robot may be sent to wait (the home first), if it may
        "waiting": [[round(float(v), 3) for v in pose[:2]] for pose in rec.world.bodies.waiting],
    }


def replay_payload(rec: Recording) -> dict[str, Any]:
    """The data a replay page reads (see ``replay.html``)."""
    w, crowd = rec.world, rec.parts["crowd"]
    x0, y0, x1, y1 = w.spec.bounds
    scale = min(100.0, 65_000.0 / max(x1 - x0, y1 - y0, 1e-9))  # units per metre
    origin = np.array([x0, y0])

    def positions(xy: np.ndarray) -> str:
        return _b64(np.clip(np.round((xy - origin) * scale), 0, 65_535), "<u2")

    twins, _ = rec.twins()
    valid = np.isfinite(twins[:, :, 0])
    first = np.where(valid.any(axis=1), valid.argmax(axis=1), 0)
    count = valid.sum(axis=1)  # a twin is in the map on consecutive frames
    robots = np.stack(rec.robots)  # (frames, robots, 3)
    totals = np.array(rec.totals, dtype=float).reshape(-1, 3)
    return {
        "label": rec.label,
        "seed": rec.seed,
        "inflow": rec.inflow,
        "map": _map_payload(rec),
        "scale": scale,
        "step_dt": w.config.dt,
        "decision_period": w.config.decision_period,
        "hidden_modes": list(HIDDEN_MODES),
        "robot_modes": [m.name.lower() for m in RobotMode],
        "event_kinds": list(EVENTS),
        "n_frames": len(rec.steps),
        "n_robots": robots.shape[1],
        "n_destinations": w.geometry.n_destinations,
        "steps": _b64(np.asarray(rec.steps), "<i4"),
        "offsets": _b64(rec.offsets, "<i4"),
        "ids": _b64(rec.frame_rows("ids"), "<u4"),
        "xy": positions(rec.frame_rows("xy").reshape(-1, 2)),
        "mode": _b64(rec.frame_rows("mode"), "u1"),
        "p_uncertain": _b64(_probability_bytes(rec.frame_rows("p_uncertain")), "u1"),
        "p_destination": _b64(_probability_bytes(rec.frame_rows("p_destination")), "u1"),
        "robot_mode": _b64(robots[:, :, 0], "u1"),
        "robot_target": _b64(robots[:, :, 1], "<i4"),
        "robot_remaining": _b64(robots[:, :, 2], "<f4"),
        "robot_xy": _robot_positions(rec, positions),
        "sight": _sight(rec, positions),
        "saved": _b64(totals[:, 0], "<f4"),
        "undeployed": _b64(totals[:, 1], "<f4"),
        "guided": _b64(totals[:, 2], "<u2"),
        "events": rec.events,
        "pedestrians": {
            "destination": crowd.arrivals.dest.tolist(),
            "entry_time": np.round(crowd.arrivals.entry_step * w.config.dt, 2).tolist(),
            "twin_time": [_finite(t) for t in rec.parts["twin_time"]],
            "actual_time": [_finite(t) for t in rec.parts["actual_time"]],
        },
        "twin_first": _b64(first, "<i4"),
        "twin_count": _b64(count, "<i4"),
        "twin_xy": positions(twins[valid].reshape(-1, 2)),
    }


def _robot_positions(rec: Recording, positions: Any) -> str | None:
    """Every frame's robot positions, as the pedestrians' (None: the robots have no body)."""
    xy = np.stack(rec.poses)[:, :, :2].reshape(-1, 2)
    return None if np.isnan(xy).all() else positions(xy)


def _sight(rec: Recording, positions: Any) -> dict[str, Any] | None:
    """What each robot's sensor sees in every frame, if it sees only what is in sight: the
    outline of its view (:data:`SIGHT_RAYS` rays, walls occluding), as positions."""
    cfg = rec.world.config
    if cfg.sensing != "line_of_sight":
        return None
    poses = np.stack(rec.poses).reshape(-1, 3)
    rays = SIGHT_RAYS + 1 if cfg.sensor_fov < 2 * math.pi else SIGHT_RAYS
    outline = np.empty((len(poses), rays + 1, 2))
    angles = np.linspace(-cfg.sensor_fov / 2, cfg.sensor_fov / 2, rays)
    walls = rec.world.geometry.walls
    for k, (x, y, h) in enumerate(poses):
        outline[k, 0] = x, y  # the wedge's apex
        for j, a in enumerate(angles):
            dx, dy = math.cos(h + a), math.sin(h + a)
            r = ray_distance(x, y, dx, dy, walls, cfg.sensor_range)
            outline[k, j + 1] = x + r * dx, y + r * dy
    return {"points": rays + 1, "xy": positions(outline.reshape(-1, 2))}


def _finite(t: float) -> float | None:
    return round(float(t), 2) if math.isfinite(t) else None


def replay_html(rec: Recording, title: str | None = None) -> str:
    """The replay page of ``rec``, as one HTML document."""
    page = resources.files("guide_env.viz").joinpath("replay.html").read_text(encoding="utf-8")
    payload = {**replay_payload(rec), "title": title or _title(rec)}
    # no "<" in the script: names in the data cannot end it or open a comment
    data = json.dumps(payload, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    if PLACEHOLDER not in page:
        raise RuntimeError("replay.html has lost its data placeholder")
    return page.replace(PLACEHOLDER, data)


def _title(rec: Recording) -> str:
    who = f"{rec.label}, " if rec.label else ""
    return f"{who}{rec.world.spec.name}, inflow {rec.inflow:g}/s, seed {rec.seed}"


def write_replay(rec: Recording, path: str | Path, title: str | None = None) -> Path:
    """Write ``rec``'s replay page to ``path`` (its folder is made); returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(replay_html(rec, title), encoding="utf-8")
    return out
