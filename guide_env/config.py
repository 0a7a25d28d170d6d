"""The one typed configuration object: every model parameter, with its unit, and its checks.

Angles are radians inside the code; the defaults are the paper's values (see SPEC sections 2-3).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any


OBSERVATION_MODELS = ("model", "paper")


class ConfigError(ValueError):
    """A configuration field has a value the model cannot use."""


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ConfigError(f"config field {name!r} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Config:
    """All parameters of the crowd model and its discretisation.

    Construct with keyword overrides, e.g. ``Config(inflow=0.1)``; unknown names and bad values
    raise :class:`ConfigError` naming the field.
    """

    # --- time ---
    dt: float = 0.5  # [s] pedestrian model step
    duration: float = 1000.0  # [s] window in which pedestrians arrive
    max_travel_time: float = 1200.0  # [s] a pedestrian still searching then gives up (censored)
    # --- arrivals ---
    inflow: float = 0.05  # [1/s] Poisson arrival rate
    # --- pedestrian model (Turner & Penn style exploration) ---
    speed: float = 1.2  # [m/s] walking speed
    label_radius: float = 5.0  # [m] a destination this close, visible and in view is labelled
    fov: float = math.radians(170.0)  # [rad] full field of view
    look_rate: float = (
        1.0 / 3.0
    )  # [1/step] lambda: a look happens with probability 1 - exp(-lambda)
    arrival_radius: float = 1.0  # [m] within this distance of the destination a pedestrian arrives
    # --- discretisation of perception ---
    body_margin: float = 0.3  # [m] pedestrians keep this clearance from walls
    cell_size: float = 0.1  # [m] resolution of the visibility and route tables
    n_directions: int = 72  # [-] heading directions (5 degree sectors)
    isovist_tolerance: float = 0.25  # [m] a cell's tabled isovist radius is used where it varies
    # less than this across the cell; elsewhere (rays grazing a corner) it is cast exactly
    max_cells: int = 2_000_000  # [-] largest grid a map may need at cell_size
    # --- robot perception (SPEC section 4) ---
    sigma_pos: float = 0.1  # [m] laser tracking noise per axis, per scan
    scan_rate: float = 10.0  # [Hz] laser scans, filtered into one tracked position per step
    detector_window: int = 3  # [-] h: velocity estimates (one per step) per detector output
    straight_threshold: float = math.radians(15.0)  # [rad] delta: max circular std of "straight"
    turn_probability_certain: float = 0.05  # [-] eps: P(not straight) of a goal-directed walker
    # (calibrated, SPEC section 4: tracked route walkers turn in 0.1-4% of windows)
    direction_concentration: float = 32.0  # [-] beta: von Mises kappa of a walker's direction
    # (calibrated, SPEC section 4: about 10 degrees of spread; tracked error is 2-5 degrees rms)
    decision_period: float = 1.5  # [s] between belief updates and robot decisions
    observation_model: str = "model"  # how the belief scores tracks: "model" (the pedestrian
    # model's own likelihood, per step) or "paper" (the paper's straight/turn detector windows)
    # --- robot and guidance (SPEC section 3) ---
    switch_cost: float = 20.0  # [s] C_init,P^R: preparing and approaching; the target walks on
    guide_cost: float = 20.0  # [s] C_init,J^HR: grounding and explaining; the target stands
    kappa: float = 0.0  # [-] weight of robot deployed seconds against saved pedestrian seconds

    def __post_init__(self) -> None:
        for name in (
            "dt",
            "duration",
            "max_travel_time",
            "speed",
            "label_radius",
            "fov",
            "arrival_radius",
            "body_margin",
            "cell_size",
            "isovist_tolerance",
        ):
            _positive(name, getattr(self, name))
        if not (
            isinstance(self.inflow, int | float) and math.isfinite(self.inflow) and self.inflow >= 0
        ):
            raise ConfigError(
                f"config field 'inflow' must be a finite number >= 0, got {self.inflow!r}"
            )
        if not (math.isfinite(self.look_rate) and self.look_rate >= 0):
            raise ConfigError(f"config field 'look_rate' must be >= 0, got {self.look_rate!r}")
        if self.fov > 2 * math.pi:
            raise ConfigError(
                f"config field 'fov' is in radians and at most 2*pi, got {self.fov!r}"
            )
        if not (isinstance(self.n_directions, int) and 8 <= self.n_directions <= 720):
            raise ConfigError(
                "config field 'n_directions' must be an integer in [8, 720], "
                f"got {self.n_directions!r}"
            )
        if not (isinstance(self.detector_window, int) and self.detector_window >= 2):
            raise ConfigError(
                f"config field 'detector_window' must be an integer >= 2, "
                f"got {self.detector_window!r}"
            )
        if not (0.0 < self.turn_probability_certain < 1.0):
            raise ConfigError(
                "config field 'turn_probability_certain' must be in (0, 1), "
                f"got {self.turn_probability_certain!r}"
            )
        if self.observation_model not in OBSERVATION_MODELS:
            raise ConfigError(
                f"config field 'observation_model' must be one of {OBSERVATION_MODELS}, "
                f"got {self.observation_model!r}"
            )
        if not (math.isfinite(self.kappa) and self.kappa >= 0):
            raise ConfigError(f"config field 'kappa' must be >= 0, got {self.kappa!r}")
        for name in ("decision_period", "switch_cost", "guide_cost"):
            ratio = getattr(self, name) / self.dt
            if abs(ratio - round(ratio)) > 1e-9:
                raise ConfigError(
                    f"config field {name!r} ({getattr(self, name)}) must be a whole number of "
                    f"model steps of dt = {self.dt} s"
                )
        if self.cell_size > self.body_margin:
            raise ConfigError(
                f"config field 'cell_size' ({self.cell_size}) must not exceed 'body_margin' "
                f"({self.body_margin}): a pedestrian's cell centre must stay on its side of a wall"
            )
        if self.arrival_radius <= self.step_length / 2:
            raise ConfigError(
                f"config field 'arrival_radius' ({self.arrival_radius}) must exceed half a step "
                f"({self.step_length / 2}), or walkers could step over their destination"
            )

    # --- derived quantities (never stored, so they cannot disagree) ---
    @property
    def step_length(self) -> float:
        """[m] distance walked in one step."""
        return self.speed * self.dt

    @property
    def look_probability(self) -> float:
        """[-] chance of a voluntary look in one step."""
        return 1.0 - math.exp(-self.look_rate)

    @property
    def max_steps(self) -> int:
        """[-] steps after which a searching pedestrian gives up."""
        return round(self.max_travel_time / self.dt)

    @property
    def n_decisions(self) -> int:
        """[-] robot decisions in an episode."""
        return math.ceil(self.duration / self.decision_period - 1e-9)

    @property
    def switch_steps(self) -> int:
        """[-] steps a task switch (preparing and approaching) takes."""
        return round(self.switch_cost / self.dt)

    @property
    def guide_steps(self) -> int:
        """[-] steps the grounding and route explanation take."""
        return round(self.guide_cost / self.dt)

    @property
    def half_fov_sectors(self) -> int:
        """[-] heading sectors on each side of the current heading inside the field of view."""
        return math.floor(self.fov / 2 / (2 * math.pi / self.n_directions) + 1e-9)

    @property
    def entry_inset(self) -> float:
        """[m] how far inside the boundary an entering pedestrian is placed."""
        return self.body_margin + 2 * self.cell_size

    @property
    def placement_clearance(self) -> float:
        """[m] wall clearance entry points and destinations need to be reachable on the grid."""
        return self.body_margin + self.cell_size

    @property
    def steps_per_decision(self) -> int:
        """[-] model steps between two robot decisions."""
        return round(self.decision_period / self.dt)

    @property
    def scans_per_step(self) -> int:
        """[-] laser scans averaged into one tracked position."""
        return max(1, round(self.scan_rate * self.dt))

    def replace(self, **overrides: Any) -> Config:
        """A copy with some fields changed; unknown names raise :class:`ConfigError`."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ConfigError(f"unknown config field(s) {unknown}; known fields: {sorted(known)}")
        return dataclasses.replace(self, **overrides)

    def geometry_key(self) -> dict[str, float]:
        """The fields that shape the precomputed geometry (and so its cache key)."""
        return {
            "cell_size": self.cell_size,
            "n_directions": self.n_directions,
            "body_margin": self.body_margin,
            "label_radius": self.label_radius,
            "isovist_tolerance": self.isovist_tolerance,
        }

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}
