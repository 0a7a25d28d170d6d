"""pi-V0 and pi-Vt on constructed scenarios, and their forward model."""

from __future__ import annotations

import numpy as np
import pytest

import baselines
from baselines.forward import ForwardModel, Futures
from guide_env.build import build_world
from guide_env.maps import map_from_dict
from guide_env.perception.sight import sensor_params
from guide_env.robot import RobotMode
from guide_env.view import PedestriansView, RobotView
from guide_env.world import Action

# A hall holding every destination, and a wing far beyond a long corridor holding none.
HALL_AND_WING = {
    "format": "guideinit-map/1",
    "name": "hall and far wing",
    "free_space": [
        [[0, 0], [12, 0], [12, 12], [0, 12]],
        [[12, 5.2], [30, 5.2], [30, 6.8], [12, 6.8]],
        [[30, 0], [40, 0], [40, 12], [30, 12]],
    ],
    "entrances": [{"name": "west", "position": [0, 6], "heading_deg": 0}],
    "destinations": [
        {"name": "a", "position": [3, 9]},
        {"name": "b", "position": [6, 10]},
        {"name": "c", "position": [4.5, 3]},
    ],
}
G = 3
GOAL_DIRECTED = np.r_[np.full(G, 1 / G), np.zeros(G)]
LOST = np.r_[np.zeros(G), np.full(G, 1 / G)]
NEAR_GOALS = ((4.5, 6.5), (0.0, 1.2), GOAL_DIRECTED)  # a few metres from every destination
LOST_FAR = ((36.0, 6.0), (1.2, 0.0), LOST)  # searching in the wing, far from all of them


@pytest.fixture(scope="module")
def world():
    return build_world(map_from_dict(HALL_AND_WING, "hall_and_wing"), n_robots=1)


def _heading(velocity: np.ndarray, n_dir: int = 72) -> np.ndarray:
    """A heading belief sure of each velocity's sector."""
    sector = np.floor(
        np.arctan2(velocity[:, 1], velocity[:, 0]) % (2 * np.pi) / (2 * np.pi) * n_dir
    )
    return np.eye(n_dir)[sector.astype(int) % n_dir]


def _view(peds) -> RobotView:
    n = len(peds)
    belief = np.array([p[2] for p in peds], dtype=float)
    velocity = np.array([p[1] for p in peds], dtype=float)
    return RobotView(
        time=100.0,
        decision=66,
        robot=0,
        mode=RobotMode.AVAILABLE,
        target=-1,
        remaining_time=0.0,
        pedestrians=PedestriansView(
            ids=np.arange(n),
            position=np.array([p[0] for p in peds], dtype=float),
            velocity=velocity,
            time_in_map=np.full(n, 30.0),
            belief=belief,
            heading=_heading(velocity),
            served=np.zeros(n, dtype=bool),
            attempted=np.zeros(n, dtype=bool),
            other_target=np.zeros(n, dtype=bool),
            offerable=np.ones(n, dtype=bool),
        ),
        slots=np.arange(n),
        action_mask=np.r_[True, np.ones(n, dtype=bool), False],
    )


@pytest.mark.parametrize("name", ["v0", "vt"])
def test_declines_near_goals_and_serves_the_lost_far_away(world, name):
    agent = baselines.make(name, world, seed=0, k=40)  # more samples: a steadier estimate
    for _ in range(5):  # each call draws new futures
        assert agent.act(_view([NEAR_GOALS])).kind == "keep"
        a = agent.act(_view([LOST_FAR]))
        assert (a.kind, a.target) == ("initiate", 0)
        b = agent.act(_view([NEAR_GOALS, LOST_FAR]))
        assert (b.kind, b.target) == ("initiate", 1)


def test_vt_initiates_at_once_when_waiting_cannot_change_the_decision(world):
    """A pedestrian certainly lost, far from every goal: later observations cannot make guiding
    less worthwhile, and waiting only costs the saving."""
    agent = baselines.make("vt", world, seed=3)
    f = agent.futures(_view([LOST_FAR]), np.array([0]))
    v, _ = agent.values(f)
    assert np.argmax(v[0]) == 0 and v[0, 0] > 0
    assert v[0, 0] >= v[0, -1]  # value decays with the deferral


def test_value_agents_never_act_while_the_robot_is_busy(world):
    busy = _view([LOST_FAR])._replace(mode=RobotMode.SWITCHING, target=5)
    for name in ("v0", "vt"):
        assert baselines.make(name, world).act(busy).kind == "keep"


def test_forward_model_futures_are_consistent(world):
    cfg = world.config
    fm = ForwardModel(world.geometry, cfg, np.array([0, 3, 6, 81]), seed=1)
    v = _view([NEAR_GOALS, LOST_FAR]).pedestrians
    f = fm.sample(v.position, v.velocity, v.time_in_map, v.belief, v.heading, 20)
    assert f.unguided.shape == (2, 20) and f.guided.shape == (2, 20, 4)
    np.testing.assert_allclose(f.posterior.sum(axis=-1), 1.0, atol=1e-9)
    assert np.all(f.hypothesis[1] >= G)  # the lost candidate's samples are all uncertain
    # A guided future needs at least the switch and the explanation (40 s), unless it failed.
    failed = f.guided == f.unguided[:, :, None]
    assert np.all(f.guided[~failed] >= 40.0)
    assert np.all(f.unguided >= 0)
    # Guidance of the lost one saves time on average; the one near its goals is there before
    # the switch is done, so guiding it saves nothing.
    gain = (f.unguided[:, :, None] - f.guided).mean(axis=1)
    assert gain[1, 0] > 0 and np.all(gain[0] <= 0)
    # Draws come from the agent's stream: a new call samples new futures, a new model repeats.
    again = ForwardModel(world.geometry, cfg, np.array([0, 3, 6, 81]), seed=1)
    g = again.sample(v.position, v.velocity, v.time_in_map, v.belief, v.heading, 20)
    np.testing.assert_array_equal(f.unguided, g.unguided)
    assert not np.array_equal(
        f.unguided,
        fm.sample(v.position, v.velocity, v.time_in_map, v.belief, v.heading, 20).unguided,
    )


def test_estimator_choice_is_checked(world):
    with pytest.raises(ValueError, match="estimator"):
        baselines.make("vt", world, estimator="mode")
    assert baselines.make("vt", world, estimator="trimmed", k=20).k == 20


# A corridor from the south meets a crossing corridor: west, one far goal at the end of a long
# dead end; east, three goals close to the junction.
FORK = {
    "format": "guideinit-map/1",
    "name": "fork",
    "free_space": [[[44, 0], [46, 0], [46, 21], [44, 21]], [[0, 19], [60, 19], [60, 21], [0, 21]]],
    "entrances": [{"name": "south", "position": [45, 0], "heading_deg": 90}],
    "destinations": [
        {"name": "far west", "position": [1.5, 20]},
        {"name": "east 1", "position": [51, 20]},
        {"name": "east 2", "position": [54, 20.2]},
        {"name": "east 3", "position": [58.5, 19.8]},
    ],
}

# A one-way corridor whose single outlet is a room holding every goal: walking it tells nothing
# until the room is near.
ONE_WAY = {
    "format": "guideinit-map/1",
    "name": "one-way corridor",
    "free_space": [[[0, 4], [70, 4], [70, 6], [0, 6]], [[70, 0], [82, 0], [82, 10], [70, 10]]],
    "entrances": [{"name": "west", "position": [0, 5], "heading_deg": 0}],
    "destinations": [
        {"name": "a", "position": [80, 8.5]},
        {"name": "b", "position": [80.5, 1.5]},
        {"name": "c", "position": [76, 9]},
        {"name": "d", "position": [74, 1.2]},
    ],
}


def _world(data, **config):
    return build_world(map_from_dict(data, "test map"), n_robots=1, **config)


def test_vt_waits_before_a_fork_that_will_separate_the_hypotheses():
    """4 m before the junction, mostly goal-directed: whichever way it turns will tell whether
    guiding is worth it. pi-V0 decides on today's mixed value; pi-Vt waits to see the turn."""
    world = _world(FORK)
    g = 4
    belief = np.r_[np.full(g, 0.7 / g), np.full(g, 0.3 / g)]
    view = _view([((45.0, 15.0), (0.0, 1.2), belief)])
    keeps = {}
    for name in ("vt", "vt:margin=0", "v0"):
        agent = baselines.make(name, world, seed=1, k=40)
        keeps[name] = [agent.act(view).kind for _ in range(12)].count("keep")
    # the margin discounts a deferral's gain by its noise: the default waits on most decisions,
    # without the margin on nearly all; pi-V0 initiates on most
    assert keeps["vt"] >= 6 and keeps["vt:margin=0"] >= 10 and keeps["v0"] <= 5, keeps


# The same corridor twice as long: more decisions far from anything that tells the goals apart.
LONG_ONE_WAY = {
    **ONE_WAY,
    "name": "long one-way corridor",
    "free_space": [
        [[0, 4], [140, 4], [140, 6], [0, 6]],
        [[140, 0], [152, 0], [152, 10], [140, 10]],
    ],
    "destinations": [
        {"name": d["name"], "position": [d["position"][0] + 70, d["position"][1]]}
        for d in ONE_WAY["destinations"]
    ],
}


@pytest.mark.parametrize(
    ("corridor", "hall_x", "episodes"), [(ONE_WAY, 70.0, 8), (LONG_ONE_WAY, 140.0, 3)]
)
def test_vt_matches_v0_where_observations_tell_nothing(corridor, hall_x, episodes):
    """In a one-way corridor with a single outlet, pi-Vt at its default settings decides as
    pi-V0 (with as many samples) on 90% of the decisions where nothing within the plan's reach
    can tell anything: by the end of a switch begun at the last deferral, no candidate is
    within labelling range of the room (the room is where searching, labelling and arriving
    begin, and where a guidance's outcome starts to depend on when it began). Both draw the
    same futures (one seed, asked at the same decisions), so what differs is only the value of
    waiting and the second service; the keep-course episodes leave the robot free at every
    decision."""
    world = _world(corridor, inflow=0.05)
    vt = baselines.make("vt", world, seed=0)
    v0 = baselines.make("v0", world, seed=0, k=vt.k)
    cfg = world.config
    reach = (vt.max_deferral - cfg.decision_period + cfg.switch_cost) * cfg.speed + 5.0  # [m]
    agree = total = 0
    for episode in range(episodes):
        world.reset(episode)
        v0.reset(episode)
        vt.reset(episode)
        while not world.done:
            view = world.view(0)
            peds = view.pedestrians
            if len(peds) and np.all(peds.position[:, 0] < hall_x - reach):
                a, b = v0.act(view), vt.act(view)
                total += 1
                agree += (a.kind, a.target) == (b.kind, b.target)
            world.decide([Action.keep()])
    assert total > 100
    assert agree / total >= 0.9, (agree, total)


def test_vt_parameters_are_one_argument_away(world):
    vt = baselines.make("vt", world)
    # every decision (1.5 s = 3 steps) below 20 s, then the first decision a service (the
    # robot's 20 s switch) after each of them, where the second service starts
    np.testing.assert_array_equal(vt.deferral_steps, [*range(0, 40, 3), *range(42, 82, 3)])
    assert (vt.k, vt.value, vt.second_at, vt.margin) == (20, "realized", "after_first", 1.0)
    literal = baselines.make("vt:value=mean,second_at=one_service,k=10", world)
    np.testing.assert_array_equal(literal.deferral_steps, [*range(0, 40, 3), 42])
    assert literal.margin == 0.0
    with pytest.raises(ValueError, match="margin"):
        baselines.make("vt", world, value="mean", margin=1.0)
    with pytest.raises(ValueError, match="k must be >= 2"):
        baselines.make("vt", world, k=1)  # the realized value decides on the other samples
    short = baselines.make("vt", world, k=20, max_deferral=6.0, horizon=1, estimator="median")
    np.testing.assert_array_equal(short.deferral_steps, [0, 3, 6, 9, 42, 45, 48, 51])
    v, second = short.values(short.futures(_view([LOST_FAR]), np.array([0])))
    assert v.shape == (1, 4) and np.all(second == 0)  # one service planned: no second term
    with pytest.raises(ValueError, match="horizon"):
        baselines.make("vt", world, horizon=3)


def test_vt_serves_first_the_candidate_whose_value_decays_faster(world):
    """Given futures where A's saving is larger now but lasts, and B's is smaller but falls
    fast, pi-Vt serves B first (then A, a service later, still worth it); greedy pi-V0 takes
    A."""

    vt = baselines.make("vt", world, seed=0)
    v0 = baselines.make("v0", world, seed=0)
    t = vt.deferral_steps * world.config.dt  # [s] deferrals, the last one a second service
    k = 10
    saving = {0: 60.0 - 0.25 * t, 1: 50.0 - 1.25 * t}  # A decays slowly, B fast
    unguided = np.full((2, k), 100.0)
    guided = np.stack([np.tile(100.0 - saving[c], (k, 1)) for c in (0, 1)])
    prior = np.tile(LOST, (2, 1))
    futures = Futures(
        hypothesis=np.full((2, k), G),
        unguided=unguided,
        guided=guided,
        posterior=np.broadcast_to(prior[:, None, None, :], (2, k, vt.observed, 2 * G)).copy(),
        prior=prior,
        gone=np.zeros((2, k, len(t)), dtype=bool),
        robot_time=np.full((2, k, len(t)), vt.config.offer_cost),
    )
    view = _view([LOST_FAR, LOST_FAR])
    vt.futures = lambda view, rows, **_: futures
    v0.futures = lambda view, rows, **_: Futures(
        futures.hypothesis,
        unguided,
        guided[:, :, :1],
        futures.posterior[:, :, :1],
        prior,
        futures.gone[:, :, :1],
        futures.robot_time[:, :, :1],
    )
    assert vt.act(view).target == 1
    assert v0.act(view).target == 0


@pytest.mark.parametrize("observation_model", ["model", "paper"])
def test_forward_model_observes_futures_with_the_robots_own_perception(world, observation_model):
    """The beliefs a sampled future would lead to are those the robot's perception computes, as
    the episode kernel runs it, on the same tracked path, also when the detector window (2) is
    not a decision (3 steps)."""
    from perception_driver import Driver

    from baselines.forward import _posteriors, future_tracks

    cfg = world.config.replace(detector_window=2, observation_model=observation_model)
    geometry = world.geometry
    n_steps = 24  # stays in the hall
    turn = np.r_[np.zeros(8), np.full(n_steps - 7, np.pi / 2)]  # east past c, then north
    path = np.empty((1, n_steps + 1, 2))
    path[0, 0] = (1.5, 1.5)
    for t in range(1, n_steps + 1):
        path[0, t] = path[0, t - 1] + cfg.step_length * np.array([np.cos(turn[t]), np.sin(turn[t])])
    deferrals = np.arange(0, n_steps + 1, cfg.steps_per_decision)
    driver = Driver(geometry, cfg, seed=5, n=1)
    robot = driver.perception
    present = np.ones(1, bool)
    driver.step(0, path[0, :1, 0], path[0, :1, 1], present)
    start = robot.tracked_positions.copy(), robot.beliefs.copy(), robot.headings.copy()
    expected = [robot.beliefs.copy()]
    for t in range(1, n_steps + 1):
        driver.step(t, path[0, t : t + 1, 0], path[0, t : t + 1, 1], present)
        if t % cfg.steps_per_decision == 0:
            driver.decide(present)
            expected.append(robot.beliefs.copy())
    tracks = future_tracks(cfg, robot.state.keys, *start)
    everyone = (sensor_params(cfg), np.zeros(3))  # the paper's tracker, from anywhere
    args = (path, tracks, deferrals, cfg.steps_per_decision, *everyone)
    out = _posteriors(driver.tables, robot.params, *args)
    np.testing.assert_array_equal(out[0], np.concatenate(expected))
    assert not np.allclose(out[0, 0], out[0, -1])  # the path told the belief something
