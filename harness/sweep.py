"""Episode sweeps: keys, one episode per key and resumable records; a backend runs the episodes
(:mod:`harness.local_backend`: this process and a process pool, :mod:`harness.ray_backend`:
Ray tasks).

Every episode is a pure function of its key ``(policy, domain, inflow, seed)`` and the sweep's
configuration: the world is reset with ``seed`` (so seed ``s`` of a domain and inflow meets the
same pedestrians under every policy: common random numbers) and the agent is built with the
fixed ``agent_seed``, reset per episode by ``baselines.run_episode``. Hence results do not depend
on how episodes are spread over worker processes, and an interrupted sweep resumes by skipping
the keys already in ``episodes.jsonl``.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import baselines
from agents.seeds import VALIDATION_END, VALIDATION_START
from guide_env.build import build_world
from guide_env.config import Config, as_ran
from guide_env.domain import Domain, parse_domain, parse_domains
from guide_env.maps.builtin import BUILTIN_DOMAINS
from guide_env.world import MAX_ROBOTS, GuidanceWorld
from harness import policies
from harness.provenance import argument_files, map_hash, sha256

DEFAULT_POLICIES: tuple[str, ...] = ("now", "uncertainty", "v0", "vt")
DEFAULT_INFLOWS: tuple[float, ...] = (0.025, 0.05, 0.1)
CONFIG_FILE = "config.json"
EPISODES_FILE = "episodes.jsonl"
KEY_FIELDS: tuple[str, ...] = ("policy", "domain", "inflow", "seed")
WALL_FIELDS: tuple[str, ...] = ("wall_time",)
MAX_SEEDS = 10_000  # per cell; every key of a sweep is held in memory
VALIDATION_SEED = VALIDATION_START  # the first held-out episode, apart from benchmark and training
DEFAULT_MAPS = 30  # generated buildings per family (procedural:KIND) in a sweep
# config.json's copies of world fields that its world_config holds too (kept for its readers)
SWEEP_WORLD_COPIES: tuple[str, ...] = ("duration", "kappa", "overrides")


class SweepError(ValueError):
    """A sweep cannot start: a bad argument, an unusable map or a conflicting output folder."""


class EpisodeKey(NamedTuple):
    """What identifies an episode within a sweep; records are sorted by it."""

    policy: str
    domain: str
    inflow: float
    seed: int


@dataclass(frozen=True)
class SweepConfig:
    """Everything a sweep's results depend on (the number of workers is deliberately absent).

    ``world`` is every episode's world ``Config`` but for its inflow, which is the episode
    key's; ``agent_seed`` is the seed every agent is built with. The episodes are seeds
    ``first_seed .. first_seed + seeds - 1``: the benchmark's from 0, held-out validation ones
    (for choosing an agent's settings) from :data:`VALIDATION_SEED`. ``robots`` robots share
    each building, each run by its own agent of the episode's policy (a fleet).
    """

    policies: tuple[str, ...] = DEFAULT_POLICIES
    domains: tuple[Domain, ...] = tuple(parse_domain(d) for d in BUILTIN_DOMAINS)
    inflows: tuple[float, ...] = DEFAULT_INFLOWS
    seeds: int = 10
    agent_seed: int = 0
    world: Config = field(default_factory=Config)
    first_seed: int = 0
    robots: int = 1

    def __post_init__(self) -> None:  # domains may be given by name
        object.__setattr__(self, "domains", tuple(parse_domain(d) for d in self.domains))

    def keys(self) -> list[EpisodeKey]:
        """All episode keys of the sweep, sorted."""
        return sorted(
            EpisodeKey(p, d.name, float(f), s)
            for p in self.policies
            for d in self.domains
            for f in self.inflows
            for s in self.seed_range()
        )

    def seed_range(self) -> range:
        """The episode seeds of every cell."""
        return range(self.first_seed, self.first_seed + self.seeds)

    def domain(self, name: str | Domain) -> Domain:
        """The sweep's domain of this name (an episode key's)."""
        for d in self.domains:
            if name in (d, d.name):
                return d
        raise KeyError(f"the sweep runs no domain {name!r}")

    def world_at(self, inflow: float) -> Config:
        """The world ``Config`` of an episode at ``inflow``."""
        return self.world.replace(inflow=float(inflow))

    def to_dict(self) -> dict[str, Any]:
        """The configuration as saved to ``config.json``: the sweep's arguments, the full world
        ``Config`` (without the per-episode inflow), the agent names' classes and, for map
        files, a SHA-256 of their content, so a resumed run can prove it is the same sweep.
        ``duration``, ``kappa`` and ``overrides`` (the other fields off their defaults) repeat
        what ``world_config`` says, as earlier sweeps wrote them."""
        world = self.world.to_dict()
        world.pop("inflow")
        defaults = Config().to_dict()
        base = {
            "policies": list(self.policies),
            "domains": [d.name for d in self.domains],
            "inflows": [float(f) for f in self.inflows],
            "seeds": self.seeds,
            "agent_seed": self.agent_seed,
            "duration": self.world.duration,
            "kappa": self.world.kappa,
            "overrides": {
                k: v for k, v in world.items() if k not in SWEEP_WORLD_COPIES and v != defaults[k]
            },
            "world_config": world,
            "map_files": {
                d.name: map_hash(d, self.world) for d in self.domains if d.builtin is None
            },
            "policy_files": {str(f): sha256(f) for p in self.policies for f in argument_files(p)},
        }
        if self.first_seed:  # written only when set, so earlier sweeps' configs still compare
            base["first_seed"] = self.first_seed
        if self.robots != 1:  # the same: a fleet's only
            base["robots"] = self.robots
        # JSON round trip: tuples become lists, so a saved config compares equal to a new one
        return json.loads(json.dumps(base, sort_keys=True))


def canonical_domains(
    domains: Iterable[str], maps: int = DEFAULT_MAPS, pool: int = 0
) -> tuple[Domain, ...]:
    """The ``--domain`` arguments parsed (:func:`guide_env.domain.parse_domains`: ``all``, a
    family's first ``maps`` maps of pool ``pool``, duplicates dropped); a malformed
    ``procedural:`` name raises :class:`SweepError`."""
    try:
        return parse_domains(domains, maps, pool)
    except ValueError as exc:
        raise SweepError(f"argument --domain: {exc}") from exc


def validate_robots(config: SweepConfig) -> None:
    """Refuse a fleet of fewer than one or more than :data:`MAX_ROBOTS` robots."""
    if not 1 <= config.robots <= MAX_ROBOTS:
        raise SweepError(f"argument --robots: must be in [1, {MAX_ROBOTS}], got {config.robots}")


def validate(config: SweepConfig) -> None:
    """Check every argument before any episode runs, so a bad sweep fails at once and names
    the problem. Builds each domain's world once (which also fills the geometry cache before
    workers start). Raises :class:`SweepError`, or the ``ConfigError`` of a bad world field
    (checked first, before any map is read)."""
    for f in config.inflows:
        config.world_at(f)
    if not config.policies:
        raise SweepError("no policy given")
    for p in config.policies:
        try:
            policies.agent_class(p)
        except ValueError as exc:
            raise SweepError(f"policy {p!r}: {exc}") from exc
    if not 1 <= config.seeds <= MAX_SEEDS:
        raise SweepError(f"argument --seeds: must be in [1, {MAX_SEEDS}], got {config.seeds}")
    if not 0 <= config.first_seed <= VALIDATION_END - config.seeds:
        raise SweepError(f"the first seed must be in [0, 2**32 - seeds], got {config.first_seed}")
    validate_robots(config)
    if not config.inflows:
        raise SweepError("no inflow given")
    if not config.domains:
        raise SweepError("no domain given")
    for d in config.domains:
        if d.path is not None and not d.path.is_file():
            raise SweepError(
                f"unknown domain {d.name!r}: neither a built-in domain "
                f"({', '.join(BUILTIN_DOMAINS)}, all), a generated one (procedural:KIND[:SEED], "
                "KIND rooms, corridors or open) nor a readable map file"
            )
        if d.is_family:
            raise SweepError(f"domain {d.name!r} is a family: give its maps (canonical_domains)")
        try:
            world = build_world(d, config.robots, config=config.world_at(config.inflows[0]))
        except (ValueError, OSError) as exc:  # MapError and ConfigError are ValueErrors
            raise SweepError(f"domain {d.name!r} cannot be used: {exc}") from exc
        for p in config.policies:  # e.g. a missing model, or one trained for another map
            try:
                agents_for(config, p, world)
            except (ValueError, OSError) as exc:
                raise SweepError(f"policy {p!r} cannot run on domain {d.name!r}: {exc}") from exc


_WORLDS: dict[tuple[Domain, Config, int], GuidanceWorld] = {}


def world_for(config: SweepConfig, domain: str | Domain, inflow: float) -> GuidanceWorld:
    """This process's world for a domain (by its name in the sweep) and inflow, built once:
    ``world.reset(seed)`` makes an episode independent of what ran before in the same world."""
    key = (config.domain(domain), config.world_at(inflow), config.robots)
    world = _WORLDS.get(key)
    if world is None:
        world = _WORLDS[key] = build_world(key[0], config.robots, config=key[1])
    return world


def agents_for(config: SweepConfig, policy: str, world: GuidanceWorld) -> list[baselines.Agent]:
    """The agents of ``policy`` for every robot of ``world`` (a sweep's): one each, built with
    the sweep's agent seed (each robot draws apart: its index keys its stream)."""
    return [
        policies.make(policy, world, seed=config.agent_seed, robot=r) for r in range(config.robots)
    ]


def run_episode_key(key: EpisodeKey, config: SweepConfig) -> dict[str, Any]:
    """Run one episode and return its record: the key's fields, every metric of
    ``baselines.run_episode`` and ``wall_time`` (seconds, the only non-deterministic field)."""
    start = time.perf_counter()
    world = world_for(config, key.domain, key.inflow)
    metrics = baselines.run_episode(world, agents_for(config, key.policy, world), seed=key.seed)
    record: dict[str, Any] = dict(key._asdict())
    for name, value in metrics.items():
        record[name] = int(value) if isinstance(value, int) else float(value)
    record["wall_time"] = time.perf_counter() - start
    return record


def record_key(record: dict[str, Any]) -> EpisodeKey:
    """The key of a record read back from ``episodes.jsonl``."""
    return EpisodeKey(
        str(record["policy"]), str(record["domain"]), float(record["inflow"]), int(record["seed"])
    )


def load_records(path: Path) -> list[dict[str, Any]]:
    """Records of ``episodes.jsonl``. A truncated last line (an interrupted write) is ignored
    and cut from the file so later appends start on a fresh line; a damaged line elsewhere is an
    error. Duplicated keys keep their first record."""
    if not path.exists():
        return []
    data = path.read_bytes()
    complete, _, tail = data.rpartition(b"\n")
    records: list[dict[str, Any]] = []
    seen: set[EpisodeKey] = set()
    for number, line in enumerate(complete.split(b"\n") if complete else [], start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            key = record_key(record)
        except (ValueError, KeyError, TypeError) as exc:
            raise SweepError(f"{path}: line {number} is not an episode record: {exc}") from exc
        if key not in seen:
            seen.add(key)
            records.append(record)
    # ``tail`` is the text after the last newline: an interrupted write, redone on resume
    good_end = len(data) - len(tail)
    if good_end < len(data):
        with path.open("r+b") as fh:
            fh.truncate(good_end)
            fh.flush()
            os.fsync(fh.fileno())
    return records


def prepare_out(config: SweepConfig, out: Path) -> list[dict[str, Any]]:
    """Create ``out`` with ``config.json``, or check an existing one matches ``config`` (a
    resumed run); return the records already done that belong to this sweep."""
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / CONFIG_FILE
    wanted = config.to_dict()
    episodes = out / EPISODES_FILE
    if cfg_path.exists():
        try:
            saved = json.loads(cfg_path.read_text())
        except ValueError as exc:
            raise SweepError(f"{cfg_path} is not valid JSON: {exc}") from exc
        diff = config_differences(saved, wanted)
        if diff:
            raise SweepError(
                f"refusing to resume in {out}: its {CONFIG_FILE} differs from this run's "
                f"configuration (fields: {', '.join(diff)}); use another --out or the same "
                "arguments"
            )
    elif episodes.exists() and episodes.stat().st_size:
        raise SweepError(
            f"refusing to resume in {out}: {EPISODES_FILE} exists but no {CONFIG_FILE}"
        )
    else:
        write_atomic(cfg_path, json.dumps(wanted, indent=2, sort_keys=True) + "\n")
    wanted_keys = set(config.keys())
    return [r for r in load_records(episodes) if record_key(r) in wanted_keys]


def config_differences(saved: Any, wanted: dict[str, Any]) -> list[str]:
    """The fields in which a saved ``config.json`` differs from ``wanted`` (a fresh
    :meth:`SweepConfig.to_dict`). The copies of world fields are left out: world_config says
    the same, whichever fields an earlier sweep listed as ``overrides``; a field its
    world_config lacks (added to ``Config`` since) ran as the first release had it."""
    if not isinstance(saved, dict):
        return ["(not a JSON object)"]
    keys = (set(saved) | set(wanted)) - set(SWEEP_WORLD_COPIES) - {"world_config"}
    diff = sorted(k for k in keys if saved.get(k) != wanted.get(k))
    ours, theirs = wanted["world_config"], saved.get("world_config")
    if not isinstance(theirs, dict):
        return sorted([*diff, "world_config"])
    ran = as_ran(theirs)
    changed = (f for f in set(ours) | set(theirs) if ran.get(f) != ours.get(f))
    return diff + sorted(f"world_config.{f}" for f in changed)


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``, so a reader never
    sees a half-written file."""
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _append(fh: Any, record: dict[str, Any]) -> None:
    fh.write(json.dumps(record, sort_keys=True) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


class Backend(Protocol):
    """Runs episodes: ``backend(keys, config, deliver, starting)`` calls ``deliver(record)``
    in this process with each key's record (``run_episode_key(key, config)``) as it finishes,
    and ``starting(n)`` once, when the last ``n`` episodes start.
    :class:`harness.local_backend.LocalBackend` and :class:`harness.ray_backend.RayBackend`
    are the two."""

    def __call__(
        self,
        keys: list[EpisodeKey],
        config: SweepConfig,
        deliver: Callable[[dict[str, Any]], None],
        starting: Callable[[int], None],
    ) -> None: ...


def run_sweep(
    config: SweepConfig,
    out: Path,
    backend: Backend,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    pending_hook: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the episodes of ``config`` not yet in ``out/episodes.jsonl`` with ``backend``,
    appending each record as it finishes, and return all the sweep's records sorted by key.
    ``pending_hook(done, total)`` is called once when the remaining episodes start,
    ``on_record`` after each episode."""
    records = prepare_out(config, out)
    done = {record_key(r) for r in records}
    todo = [k for k in config.keys() if k not in done]
    total = len(done) + len(todo)
    with (out / EPISODES_FILE).open("a", encoding="utf-8") as fh:

        def deliver(record: dict[str, Any]) -> None:
            _append(fh, record)
            records.append(record)
            if on_record is not None:
                on_record(record)

        def starting(remaining: int) -> None:
            if pending_hook is not None:
                pending_hook(total - remaining, total)

        backend(todo, config, deliver, starting)
    return sorted(records, key=record_key)


def strip_wall(record: dict[str, Any]) -> dict[str, Any]:
    """A record without its wall-time fields: what must be identical between runs."""
    return {k: v for k, v in record.items() if k not in WALL_FIELDS}
