"""The agent interface, the heuristic baselines, the registry and the runner."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scenarios import CROSSING, TWO_ROOMS

import baselines
from baselines.agent import Agent
from baselines.runner import run_episode
from baselines.simple import TIE, KeepAgent, NowAgent, UncertaintyAgent
from guide_env.build import build_world
from guide_env.crowd.kernels import EXPLORE, ROUTE
from guide_env.envs.parallel import GuidanceParallelEnv
from guide_env.maps import MapSpec, map_from_dict
from guide_env.robot import RobotMode
from guide_env.view import RobotView
from guide_env.world import Action, GuidanceWorld
from harness import policies

ROOT = Path(__file__).resolve().parent.parent
SHORT = {"duration": 300.0, "inflow": 0.1}  # [s], [1/s]: busy, short episodes
SCRIPTED_NAMES = ["keep", "now", "uncertainty", "v0", "vt"]  # baselines' table, in its order


@pytest.fixture(scope="module")
def maps() -> dict[str, MapSpec]:
    """The shared small scenarios as maps (``build_world`` and the envs take a map as well as an
    id or a path)."""
    return {
        name: map_from_dict(data, name)
        for name, data in (("two_rooms", TWO_ROOMS), ("crossing", CROSSING))
    }


def _episode(world: GuidanceWorld, agent: Agent, seed: int) -> list[tuple[RobotView, Action]]:
    """Every (view, action) of one single-robot episode, asserting each action was valid."""
    world.reset(seed)
    agent.reset(episode=seed)
    record = []
    while not world.done:
        view = world.view(0)
        action = agent.act(view)
        (outcome,) = world.decide([action])
        assert not outcome.invalid, outcome.reason
        record.append((view, action))
    return record


def _opportunity(view: RobotView) -> bool:
    """The robot could initiate now: it is available and someone unserved is in the map."""
    return view.mode == RobotMode.AVAILABLE and bool(np.any(~view.pedestrians.served))


# --- pi-Now ---


@pytest.mark.parametrize("scenario", ["two_rooms", "crossing"])
def test_now__initiates_at_first_opportunity_to_longest_present(maps, scenario):
    world = build_world(maps[scenario], n_robots=1, **SHORT)
    record = _episode(world, baselines.make("now", world), seed=4)
    first_present = next(k for k, (v, _) in enumerate(record) if len(v.pedestrians))
    first_initiation = next(k for k, (_, a) in enumerate(record) if a.kind == "initiate")
    assert first_initiation == first_present
    n_initiations = 0
    for view, action in record:
        assert action.kind != "abort"
        if not _opportunity(view):
            assert action == Action.keep()
            continue
        assert action.kind == "initiate"  # every opportunity is taken
        peds = view.pedestrians
        entry = view.time - peds.time_in_map  # [s] when each one entered
        unserved = ~peds.served
        assert entry[peds.ids == action.target][0] == entry[unserved].min()
        assert not peds.served[peds.ids == action.target][0]
        n_initiations += 1
    assert n_initiations == world.metrics()["attempted_switches"] > 2


def test_now__previously_attempted_pedestrian_stays_eligible(maps):
    """Decision: an aborted target is not served, so it is still the earliest unserved one."""
    world = build_world(maps["two_rooms"], n_robots=1, **SHORT)
    world.reset(4)
    while np.count_nonzero(world.present()) < 2:
        world.decide([Action.keep()])
    oldest = int(world.view().pedestrians.ids[0])
    world.decide([Action.initiate(oldest)])
    world.decide([Action.abort()])
    view = world.view()
    assert view.mode == RobotMode.AVAILABLE
    assert view.pedestrians.attempted[view.pedestrians.ids == oldest][0]
    agent = baselines.make("now", world)
    agent.reset(episode=4)
    assert agent.act(view) == Action.initiate(oldest)


def test_now__two_robots_never_ask_for_each_others_target(maps):
    world = build_world(maps["two_rooms"], n_robots=2, **SHORT)
    agents = [baselines.make("now", world, robot=r) for r in range(2)]
    world.reset(5)
    for agent in agents:
        agent.reset(episode=5)
    refused = 0
    while not world.done:
        views = [world.view(r) for r in range(2)]
        actions = [agent.act(view) for agent, view in zip(agents, views, strict=True)]
        for view, action in zip(views, actions, strict=True):
            if action.kind == "initiate":  # the view says whose target is taken
                assert not view.pedestrians.other_target[view.pedestrians.row_of(action.target)]
        outcomes = world.decide(actions)
        # only a pick at the same decision collides: robot 0 acts first and gets the pedestrian
        assert not outcomes[0].invalid
        if outcomes[1].invalid:
            assert "another robot's target" in outcomes[1].reason
            assert actions[1].target == actions[0].target
            refused += 1
    assert refused, "the scenario should make both robots pick one pedestrian"
    assert sum(r.attempted_switches for r in world.robots[1:]) > 0


# --- pi-UncertaintyDetect ---


@pytest.mark.parametrize("domain", ["I", "II", "III"])
def test_uncertainty__initiates_only_above_threshold_and_always_then(domain):
    world = build_world(domain, n_robots=1)
    record = _episode(world, baselines.make("uncertainty", world), seed=3)
    n_initiations = 0
    for view, action in record:
        assert action.kind != "abort"
        peds = view.pedestrians
        p = np.where(peds.served, -1.0, peds.p_uncertain)
        if view.mode != RobotMode.AVAILABLE or not np.any(p > 0.9):
            assert action == Action.keep()
            continue
        assert action.kind == "initiate"
        row = int(np.flatnonzero(peds.ids == action.target)[0])
        assert p[row] > 0.9 and p[row] >= p.max() - TIE
        assert not np.any(p[:row] >= p.max() - TIE)  # the earliest of the (near) ties
        n_initiations += 1
    assert n_initiations == world.metrics()["attempted_switches"] > 5


def test_uncertainty__threshold_is_a_parameter(maps):
    world = build_world(maps["two_rooms"], n_robots=1, **SHORT)
    strict = _episode(world, baselines.make("uncertainty", world, threshold=0.99), seed=4)
    targets = [
        v.pedestrians.p_uncertain[v.pedestrians.ids == a.target][0]
        for v, a in strict
        if a.kind == "initiate"
    ]
    assert targets and min(targets) > 0.99
    with pytest.raises(ValueError, match="threshold"):
        UncertaintyAgent(world, threshold=1.5)


# --- keep and the runner ---


def test_keep__never_initiates(maps):
    world = build_world(maps["crossing"], n_robots=1, **SHORT)
    m = run_episode(world, [baselines.make("keep", world)], seed=2)
    assert m["attempted_switches"] == m["guided"] == m["invalid_actions"] == 0
    assert m["saved_time"] == 0.0 and m["deployed_time"] == 0.0
    assert m["undeployed_time"] == pytest.approx(world.n_decisions * world.config.decision_period)
    assert m["actual_mean"] == m["unguided_mean"] and m["arrivals"] > 10


@pytest.mark.parametrize("name", ["keep", "now", "uncertainty"])
@pytest.mark.parametrize("scenario", ["two_rooms", "crossing"])
def test_run_episode__metrics_are_consistent_and_reproducible(maps, scenario, name):
    world = build_world(maps[scenario], n_robots=1, **SHORT)
    agent = baselines.make(name, world, seed=1)
    m = run_episode(world, [agent], seed=7)
    assert m["invalid_actions"] == 0
    assert m["attempted_switches"] >= m["guided"] >= 0
    assert m["arrivals"] == m["arrived"] + m["censored"]
    assert m["deployed_time"] + m["undeployed_time"] >= world.config.duration
    if name != "keep":
        assert m["attempted_switches"] > 0
    assert run_episode(world, [agent], seed=7) == m


class _AlwaysAbort(Agent):
    name = "always-abort"

    def act(self, view: RobotView) -> Action:
        return Action.abort()


def test_run_episode__counts_invalid_actions_and_checks_agents(maps):
    world = build_world(maps["two_rooms"], n_robots=1, **SHORT)
    m = run_episode(world, [_AlwaysAbort(world)], seed=0)
    assert m["invalid_actions"] == world.n_decisions  # never switching: nothing to abort
    with pytest.raises(ValueError, match="robots"):
        run_episode(world, [KeepAgent(world), KeepAgent(world)], seed=0)
    two = build_world(maps["two_rooms"], n_robots=2, **SHORT)
    with pytest.raises(ValueError, match="built for robot"):
        run_episode(two, [KeepAgent(two, robot=1), KeepAgent(two, robot=0)], seed=0)


# --- the registry ---


def test_registry__names_in_table_order():
    assert baselines.names() == SCRIPTED_NAMES
    assert policies.names() == [*SCRIPTED_NAMES, "ppo"]


@pytest.mark.parametrize("imports", ["baselines, harness.policies", "harness.policies, baselines"])
def test_registry__names_do_not_depend_on_what_is_imported_first(imports):
    # a fresh interpreter: this one has imported both already, which would hide a side effect
    code = (
        f"import json, sys, {imports}\nprint(json.dumps([baselines.names(),"
        " harness.policies.names(), 'agents.learned' in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == [SCRIPTED_NAMES, [*SCRIPTED_NAMES, "ppo"], False]


def test_registry__make_from_env_wrapped_env_parallel_env_and_world(maps):
    env = gym.make("GuideInit-Custom-v1", domain=maps["two_rooms"], **SHORT)
    world = env.unwrapped.world
    for source in (env, env.unwrapped, world):
        agent = baselines.make("now", source, seed=3)
        assert isinstance(agent, NowAgent) and agent.seed == 3 and agent.robot == 0
        assert agent.spec is world.spec and agent.geometry is world.geometry
        assert agent.config is world.config
        assert all(value is not world for value in vars(agent).values())
    parallel = GuidanceParallelEnv(domain=maps["two_rooms"], n_robots=2, **SHORT)
    agent = baselines.make("uncertainty", parallel, robot=1, threshold=0.95)
    assert isinstance(agent, UncertaintyAgent) and agent.robot == 1 and agent.threshold == 0.95
    assert agent.config is parallel.world.config
    with pytest.raises(ValueError, match="robot"):
        baselines.make("keep", world, robot=1)
    with pytest.raises(TypeError, match="GuidanceWorld"):
        baselines.make("keep", object())


def test_registry__unknown_name_lists_known_ones(maps):
    world = build_world(maps["two_rooms"], n_robots=1, **SHORT)
    with pytest.raises(ValueError, match="unknown agent 'nope'") as info:
        baselines.make("nope", world)
    for name in baselines.names():
        assert name in str(info.value)


def test_registry__settings_follow_the_name(maps):
    world = build_world(maps["two_rooms"], n_robots=1, **SHORT)
    strict = baselines.make("uncertainty:threshold=0.99", world)
    assert strict.threshold == 0.99
    vt = baselines.make("vt:horizon=1,k=20,value=realized", world)
    assert (vt.horizon, vt.k, vt.value) == (1, 20, "realized")
    assert baselines.make("vt:k=5", world, k=7).k == 7  # a keyword of the caller wins
    with pytest.raises(ValueError, match=r"agent 'vt:hor=1': no parameter 'hor'; it takes k"):
        baselines.make("vt:hor=1", world)
    with pytest.raises(ValueError, match="key=value"):
        baselines.make("vt:horizon", world)
    with pytest.raises(ValueError, match="no parameter 'seed'"):
        baselines.make("now:seed=3", world)  # set by the harness, never by name
    with pytest.raises(ValueError, match="k must be int, got 'abc'"):
        baselines.make("vt:k=abc", world)  # each value of its default's type
    with pytest.raises(ValueError, match="margin must be a number"):
        baselines.make("vt:margin=high", world)
    with pytest.raises(ValueError, match="'k' is given twice"):
        baselines.make("vt:k=10,k=20", world)


def test_registry__register_checks_names_and_classes(monkeypatch, maps):
    monkeypatch.setattr(baselines.SCRIPTED, "_own", dict(baselines.SCRIPTED._own))
    baselines.register("now", NowAgent)  # the same class again: a no-op
    baselines.register("always-abort", _AlwaysAbort)
    assert baselines.names() == [*SCRIPTED_NAMES, "always-abort"]
    with pytest.raises(ValueError, match="already registered"):
        baselines.register("now", KeepAgent)
    with pytest.raises(TypeError, match="subclass"):
        baselines.register("bad", dict)  # type: ignore[arg-type]
    # one's own agent, registered on baselines after the harness extended it, is a policy too
    assert policies.names() == [*SCRIPTED_NAMES, "always-abort", "ppo"]
    world = build_world(maps["two_rooms"], n_robots=1, **SHORT)
    assert isinstance(policies.make("always-abort", world), _AlwaysAbort)
    baselines.register("ppo", KeepAgent)  # free in baselines, so taken twice in the harness
    with pytest.raises(ValueError, match="'ppo' is registered to both"):
        policies.names()


# --- world actions through the Gymnasium env ---


def test_action_of__maps_kinds_and_unslotted_pedestrians(maps):
    env = gym.make("GuideInit-Custom-v1", domain=maps["two_rooms"], n_slots=1, **SHORT)
    env.reset(seed=1)
    world, codec = env.unwrapped.world, env.unwrapped.codec
    while np.count_nonzero(world.present()) < 2:
        env.step(0)
    view = env.unwrapped.view()
    slotted = int(view.slots[0])
    unslotted = int(next(i for i in view.pedestrians.ids if i != slotted))
    assert codec.action_of(Action.keep(), view) == 0
    assert codec.action_of(Action.abort(), view) == 2
    assert codec.action_of(Action.initiate(slotted), view) == 1
    assert codec.action_of(Action.initiate(unslotted), view) == 0
    with pytest.raises(ValueError, match="kind"):
        codec.action_of(Action("dance"), view)


@pytest.mark.parametrize("name", ["now", "uncertainty"])
def test_action_of__gymnasium_episode_equals_world_episode(maps, name):
    env = gym.make("GuideInit-Custom-v1", domain=maps["two_rooms"], **SHORT)
    agent = baselines.make(name, env, seed=2)
    _, info = env.reset(seed=11)
    episode_seed = info["episode_seed"]
    agent.reset(episode=episode_seed)
    through_env, done = [], False
    while not done:
        view = env.unwrapped.view()
        action = agent.act(view)
        discrete = env.unwrapped.codec.action_of(action, view)
        assert env.unwrapped.codec.decode(discrete, view.slots) == action
        *_, done, _, info = env.step(discrete)
        assert not info["invalid_action"]
        through_env.append(action)
    world = build_world(maps["two_rooms"], n_robots=1, **SHORT)
    direct = _episode(world, baselines.make(name, world, seed=2), seed=episode_seed)
    assert through_env == [a for _, a in direct]
    assert any(a.kind == "initiate" for a in through_env)
    assert info["metrics"] == world.metrics()


# --- no hidden state ---


def _hidden_twin(world: GuidanceWorld, agent: Agent) -> tuple[GuidanceWorld, Agent]:
    """Copies of the world and agent (copied together, so an agent that kept the world would
    keep the copy) whose present pedestrians have other destinations and route knowledge behind
    identical tracks and beliefs."""
    other, twin = copy.deepcopy((world, agent))
    s = other.crowd.state
    present = np.flatnonzero(other.present())
    s.dest[present] = (np.roll(s.dest[present], 1) + 1) % other.geometry.n_destinations
    walking = present[np.isin(s.mode[present], (EXPLORE, ROUTE))]
    s.mode[walking] = np.where(s.mode[walking] == EXPLORE, ROUTE, EXPLORE)
    return other, twin


def _hidden_state_mismatches(agent: Agent, world: GuidanceWorld, n_decisions: int = 60) -> int:
    """Decisions (with someone in the map) at which the agent, copied with the world just before
    acting, chose differently on the copy whose hidden state was replaced."""
    world.reset(8)
    agent.reset(episode=8)
    mismatches = 0
    for _ in range(n_decisions):
        view = world.view(0)
        if len(view.pedestrians):
            other, twin = _hidden_twin(world, agent)
            twin_view = other.view(0)
            np.testing.assert_array_equal(twin_view.pedestrians.belief, view.pedestrians.belief)
            np.testing.assert_array_equal(twin_view.pedestrians.position, view.pedestrians.position)
            action = agent.act(view)
            mismatches += twin.act(twin_view) != action
        else:
            action = agent.act(view)
        world.decide([action])
    return mismatches


class _Cheater(Agent):
    """Reads hidden route knowledge: what the no-hidden-state check must catch."""

    name = "cheater"

    def __init__(self, world: GuidanceWorld, seed: int = 0, robot: int = 0) -> None:
        super().__init__(world, seed, robot)
        self._world = world

    def act(self, view: RobotView) -> Action:
        lost = view.pedestrians.ids[self._world.crowd.state.mode[view.pedestrians.ids] == EXPLORE]
        if view.mode == RobotMode.AVAILABLE and lost.size:
            return Action.initiate(int(lost[0]))
        return Action.keep()


@pytest.mark.parametrize("name", baselines.names())
def test_no_hidden_state__actions_ignore_destinations_and_route_knowledge(name):
    world = build_world("III", n_robots=1, duration=90.0, inflow=0.1)
    assert _hidden_state_mismatches(baselines.make(name, world, seed=0), world) == 0


def test_no_hidden_state__check_catches_an_agent_reading_the_world():
    world = build_world("III", n_robots=1, duration=90.0, inflow=0.1)
    assert _hidden_state_mismatches(_Cheater(world), world) > 0
