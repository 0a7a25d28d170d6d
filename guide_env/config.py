"""The one typed configuration object: every model parameter, with its unit, and its checks.

Angles are radians inside the code; the defaults are the paper's values (docs/MODEL.md section 9).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from guide_env.field_rules import Choice, ConfigError, Number

__all__ = [
    "ROBOT_MOTIONS",
    "RULES",
    "SENSINGS",
    "WAITINGS",
    "Choice",
    "Config",
    "ConfigError",
    "Number",
    "as_ran",
]

OBSERVATION_MODELS = ("model", "paper", "oracle")
# what occupies the robot per service: the switch alone (the paper's tables), or the switch and
# then the guidance with the robot present (the first release's sequential accounting)
ROBOT_OCCUPANCIES = ("switch", "switch_and_guide")
# how the robot gets to a visitor: the paper's lump sum, or a body that drives (section 3.3)
ROBOT_MOTIONS = ("lump", "drive")
# what the robot's tracker sees: everyone in the building (the paper's), or what is in sight
SENSINGS = ("global", "line_of_sight")
# where an available robot waits: where its last service left it, or where it is sent among the
# map's waiting points (section 3.4)
WAITINGS = ("in_place", "points")
# fields added to Config since the first release, with the value every run before them had: a
# saved configuration that lacks one ran so
FIRST_RELEASE = {"robot_occupancy": "switch_and_guide"}
INFLOW_STREAM = 0x1F10  # the episode-inflow draw's own stream (apart from every crowd stream)
MAX_ARRIVALS = 100_000  # [-] expected arrivals per episode (inflow * duration): memory and time
MAX_DIRECTIONS = 720  # [-] heading sectors at most (the crowd kernel scores a look on the stack)


@dataclass(frozen=True)
class Config:
    """All parameters of the crowd model and its discretisation.

    Construct with keyword overrides, e.g. ``Config(inflow=0.1)``; unknown names and bad values
    raise :class:`ConfigError` naming the field. :data:`RULES` holds each field's admissible
    values.
    """

    # --- time ---
    dt: float = 0.5  # [s] pedestrian model step
    duration: float = 1000.0  # [s] window in which pedestrians arrive
    max_travel_time: float = 1200.0  # [s] a pedestrian still searching then gives up (censored)
    # --- arrivals ---
    inflow: float = 0.05  # [1/s] Poisson arrival rate
    inflow_max: float = 0.0  # [1/s] above inflow: each episode's rate is drawn uniformly from
    # [inflow, inflow_max] by its seed (a training mix of densities); else each one is inflow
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
    # --- robot perception (docs/MODEL.md section 4) ---
    sigma_pos: float = 0.1  # [m] laser tracking noise per axis, per scan
    scan_rate: float = 10.0  # [Hz] laser scans, filtered into one tracked position per step
    detector_window: int = 3  # [-] h: velocity estimates (one per step) per detector output
    straight_threshold: float = math.radians(15.0)  # [rad] delta: max circular std of "straight"
    turn_probability_certain: float = 0.05  # [-] eps: P(not straight) of a goal-directed walker
    # (calibrated, docs/MODEL.md section 4.5: tracked route walkers turn in 0.1-4% of windows)
    direction_concentration: float = 32.0  # [-] beta: von Mises kappa of a walker's direction
    # (calibrated, docs/MODEL.md section 4.5: about 10 degrees of spread; tracking error 2-5 deg)
    decision_period: float = 1.5  # [s] between belief updates and robot decisions
    observation_model: str = "model"  # how the belief scores tracks: "model" (the pedestrian
    # model's own likelihood, per step) or "paper" (the paper's straight/turn detector windows);
    # "oracle", a diagnostic: every belief is each pedestrian's true destination and certainty
    # --- robot and guidance (docs/MODEL.md section 3) ---
    switch_cost: float = 20.0  # [s] C_init,P^R: preparing and approaching; the target walks on
    guide_cost: float = 20.0  # [s] C_init,J^HR: grounding and explaining; the target stands
    robot_occupancy: str = "switch"  # the robot's time per service: "switch" (switch_cost;
    # the visitor then stands guide_cost while the robot is back at its task) or
    # "switch_and_guide" (switch_cost, then guide_cost with the robot beside the visitor)
    kappa: float = 0.0  # [-] weight of robot deployed seconds against saved pedestrian seconds
    # --- the visitor's answer (docs/MODEL.md section 3.2) ---
    acceptance: float = 1.0  # [-] chance that a visitor accepts an offer (1: everyone does)
    refusal_stop: float = 3.0  # [s] a visitor who declines stands this long, then walks on
    # --- the robot's body (docs/MODEL.md section 3.3) ---
    robot_motion: str = "lump"  # "lump": a switch takes switch_cost wherever the visitor is
    # (the paper's); "drive": drive_prep, then driving to the visitor at robot_speed
    robot_speed: float = 1.0  # [m/s] driving speed
    drive_prep: float = 2.0  # [s] a driving switch's preparation before it moves off
    reach: float = 1.5  # [m] the robot can speak to a visitor this close and in sight
    approach_limit: float = 60.0  # [s] a drive that has not reached its visitor by then fails
    # --- the robot's sensor (docs/MODEL.md section 4.7) ---
    sensing: str = "global"  # "global": the tracker sees everyone in the building (the
    # paper's); "line_of_sight": a sensor at the (driving) robot, its range and view, walls
    sensor_range: float = 10.0  # [m] farthest a visitor is seen
    sensor_fov: float = math.radians(270.0)  # [rad] full field of view about the heading
    waiting: str = "in_place"  # "in_place": an available robot stays where it is; "points":
    # its actions include driving to one of the map's waiting points (section 3.4)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = RULES[f.name].check(f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, value)  # frozen: numpy scalars stored as Python's
        self._check_relations()

    def _check_relations(self) -> None:
        """What no single field's range can say."""
        for name, least in (
            ("decision_period", 1),
            ("switch_cost", 1),
            ("guide_cost", 1),
            ("refusal_stop", 0),
            ("drive_prep", 0),
            ("approach_limit", 1),
        ):
            ratio = getattr(self, name) / self.dt
            if round(ratio) < least or abs(ratio - round(ratio)) > 1e-9:
                raise ConfigError(
                    f"config field {name!r} ({getattr(self, name)}) must be a whole number "
                    f"(>= {least}) of model steps of dt = {self.dt} s",
                    name,
                )
        if self.sensing == "line_of_sight" and not self.drives:
            raise ConfigError(
                "config field 'sensing' ('line_of_sight') needs a robot with a position: "
                "robot_motion='drive'",
                "sensing",
                "robot_motion",
            )
        if self.waiting == "points" and not self.drives:
            raise ConfigError(
                "config field 'waiting' ('points') needs a robot with a position: "
                "robot_motion='drive'",
                "waiting",
                "robot_motion",
            )
        if self.approach_limit <= self.drive_prep:
            raise ConfigError(
                f"config field 'approach_limit' ({self.approach_limit}) must exceed "
                f"'drive_prep' ({self.drive_prep}): a drive needs time to move",
                "approach_limit",
            )
        if self.max_steps < 1:
            raise ConfigError(
                f"config field 'max_travel_time' ({self.max_travel_time}) must be at least one "
                f"model step of dt = {self.dt} s",
                "max_travel_time",
            )
        if self.n_decisions < 1:
            raise ConfigError(
                f"config field 'duration' ({self.duration}) leaves no decision of "
                f"decision_period = {self.decision_period} s",
                "duration",
            )
        if 0 < self.inflow_max < self.inflow:
            raise ConfigError(
                f"config field 'inflow_max' ({self.inflow_max}) must be 0 (off) or at least "
                f"'inflow' ({self.inflow})",
                "inflow_max",
            )
        expected = max(self.inflow, self.inflow_max) * self.duration
        if expected > MAX_ARRIVALS:
            raise ConfigError(
                f"config fields 'inflow' ({self.inflow}) and 'duration' ({self.duration}) give "
                f"{expected:.6g} expected arrivals per episode, more than {MAX_ARRIVALS:,}",
                "inflow",
                "duration",
            )
        if self.cell_size > self.body_margin:
            raise ConfigError(
                f"config field 'cell_size' ({self.cell_size}) must not exceed 'body_margin' "
                f"({self.body_margin}): a pedestrian's cell centre must stay on its side of a wall",
                "cell_size",
            )
        if self.arrival_radius <= self.step_length / 2:
            raise ConfigError(
                f"config field 'arrival_radius' ({self.arrival_radius}) must exceed half a step "
                f"({self.step_length / 2}), or walkers could step over their destination",
                "arrival_radius",
            )

    # --- derived quantities (never stored, so they cannot disagree) ---
    def episode_inflow(self, seed: int) -> float:
        """[1/s] the arrival rate of episode ``seed``: ``inflow``, or with ``inflow_max`` above
        it a uniform draw from [inflow, inflow_max] that depends on the seed alone."""
        if self.inflow_max <= self.inflow:
            return self.inflow
        u = np.random.default_rng(np.random.SeedSequence([int(seed), INFLOW_STREAM])).random()
        return self.inflow + (self.inflow_max - self.inflow) * float(u)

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
    def refusal_steps(self) -> int:
        """[-] steps a visitor who declines an offer stands."""
        return round(self.refusal_stop / self.dt)

    @property
    def drives(self) -> bool:
        """Whether the robot drives to its visitors (``robot_motion="drive"``)."""
        return self.robot_motion == "drive"

    @property
    def prep_steps(self) -> int:
        """[-] steps a driving switch prepares before the robot moves."""
        return round(self.drive_prep / self.dt)

    @property
    def approach_steps(self) -> int:
        """[-] steps after which a driving switch that has not reached its visitor fails."""
        return round(self.approach_limit / self.dt)

    @property
    def drive_step(self) -> float:
        """[m] distance driven in one step."""
        return self.robot_speed * self.dt

    @property
    def robot_guides(self) -> bool:
        """Whether the robot stays through the guidance (``robot_occupancy="switch_and_guide"``)."""
        return self.robot_occupancy == "switch_and_guide"

    @property
    def service_steps(self) -> int:
        """[-] steps one completed service occupies the robot."""
        return self.switch_steps + (self.guide_steps if self.robot_guides else 0)

    @property
    def service_cost(self) -> float:
        """[s] robot time one completed service takes (what kappa prices)."""
        return self.switch_cost + (self.guide_cost if self.robot_guides else 0.0)

    @property
    def offer_cost(self) -> float:
        """[s] the robot's expected time for an offer that reaches its visitor: a service's if
        accepted, the switch's alone if declined (``acceptance``)."""
        if not self.robot_guides:
            return self.switch_cost
        return self.switch_cost + self.acceptance * self.guide_cost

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
            raise ConfigError(
                f"unknown config field(s) {unknown}; known fields: {sorted(known)}", *unknown
            )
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


def as_ran(saved: dict[str, Any]) -> dict[str, Any]:
    """A saved configuration's fields as its run had them: a field it lacks (added to
    ``Config`` since) at the value runs had before the field existed, else at its default."""
    return {**Config().to_dict(), **FIRST_RELEASE, **saved}


RULES: dict[str, Number | Choice] = {
    "dt": Number("[0.01, 10]", "s"),  # finer steps multiply every step count; coarser outrun rooms
    "duration": Number("(0, 86400]", "s"),  # at most a day
    "max_travel_time": Number("(0, 86400]", "s"),
    "inflow": Number("[0, inf)", "1/s"),  # 0: an episode without arrivals
    "inflow_max": Number("[0, inf)", "1/s"),  # 0: off
    "speed": Number("(0, 10]", "m/s"),
    "label_radius": Number("(0, inf)", "m"),
    "fov": Number("(0, 2pi]", "rad"),
    "look_rate": Number("[0, 10]", "1/step"),  # 10: a look in all but 5e-5 of steps; and
    # exp(-look_rate * detector_window) must stay a normal float for the belief's logarithms
    "arrival_radius": Number("(0, inf)", "m"),
    "body_margin": Number("(0, inf)", "m"),
    "cell_size": Number("(0, inf)", "m"),
    "n_directions": Number(f"[8, {MAX_DIRECTIONS}]", integer=True),
    "isovist_tolerance": Number("(0, inf)", "m"),
    "max_cells": Number("[1, 2147483647]", integer=True),  # cells are indexed with int32
    "sigma_pos": Number("[0, 10]", "m"),  # 0: exact tracks; metres of noise say nothing
    "scan_rate": Number("(0, 1000]", "Hz"),
    "detector_window": Number("[2, 60]", integer=True),
    "straight_threshold": Number("(0, pi]", "rad"),
    "turn_probability_certain": Number("(0, 1)"),
    "direction_concentration": Number("[0, inf)"),  # 0: a walker's direction says nothing
    "decision_period": Number("(0, 600]", "s"),  # the costs and the decision period size the
    "switch_cost": Number("(0, 600]", "s"),  # forward model's recorded horizon
    "guide_cost": Number("(0, 600]", "s"),
    "observation_model": Choice(OBSERVATION_MODELS),
    "robot_occupancy": Choice(ROBOT_OCCUPANCIES),
    "kappa": Number("[0, inf)"),
    "acceptance": Number("[0, 1]"),
    "refusal_stop": Number("[0, 600]", "s"),
    "robot_motion": Choice(ROBOT_MOTIONS),
    "robot_speed": Number("(0, 10]", "m/s"),
    "drive_prep": Number("[0, 600]", "s"),
    "reach": Number("(0, 100]", "m"),
    "approach_limit": Number("(0, 3600]", "s"),
    "sensing": Choice(SENSINGS),
    "sensor_range": Number("(0, 1000]", "m"),
    "sensor_fov": Number("(0, 2pi]", "rad"),
    "waiting": Choice(WAITINGS),
}
"""Every field's admissible values; :meth:`Config.__post_init__` checks each against its rule."""
