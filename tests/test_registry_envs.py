"""Every GuideInit id in Gymnasium's registry, and the PettingZoo env, through the same checks:
the peers' checkers, same seed same episode (observations, rewards, infos with their masks and
metrics) and another seed another, every render mode, and pickling (after reset and mid-episode).
The ids come from the registry itself, so an id registered later is checked too, at every
version; ``GuideInit-Custom-v*`` runs a small map file."""

from __future__ import annotations

import inspect
import math
import pickle
import sys
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test
from scenarios import TWO_ROOMS

import guide_env
from guide_env.envs.parallel import GuidanceParallelEnv
from guide_env.envs.vector import AUTORESET_MODES, GuidanceVectorEnv
from guide_env.maps import map_from_dict, save_map
from guide_env.viz.render import Renderer

ENV_IDS = sorted(env_id for env_id in gym.registry if env_id.startswith("GuideInit"))
QUICK = {"duration": 60.0, "inflow": 0.2}  # 40 decisions, a dozen visitors
# Our episodes end by themselves at `duration`: no TimeLimit wrapper is needed; and Gymnasium
# tells whoever makes an older version's id that a newer one exists.
ALLOWED_WARNINGS = ("max_episode_steps", "is out of date. You should consider upgrading")


@pytest.fixture(scope="module")
def map_file(tmp_path_factory: pytest.TempPathFactory) -> str:
    path = tmp_path_factory.mktemp("maps") / "two_rooms.json"
    save_map(map_from_dict(TWO_ROOMS, "<two rooms>"), path)
    return str(path)


def _make(env_id: str, map_file: str, **kwargs: Any) -> gym.Env:
    """The registered env; an id registered without a map is given the fixture map, and one
    over generated maps a pool of two."""
    kwargs.update(_map_kwargs(env_id, map_file))
    return gym.make(env_id, **QUICK, **kwargs)


def _map_kwargs(env_id: str, map_file: str) -> dict[str, Any]:
    registered = gym.spec(env_id).kwargs
    if "kind" in registered:
        return {"pool": 2}
    return {"domain": map_file} if registered.get("domain") is None else {}


def _valid(mask: np.ndarray, rng: np.random.Generator) -> int:
    return int(rng.choice(np.flatnonzero(mask)))


def assert_same(a: Any, b: Any, where: str = "output") -> None:
    """Equal in type, keys, dtype, shape and every value (NaN equals NaN)."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys {sorted(a)} vs {sorted(b)}"
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), f"{where}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert (a.dtype, a.shape) == (b.dtype, b.shape), f"{where}: dtype or shape differ"
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, float):
        assert a == b or (math.isnan(a) and math.isnan(b)), f"{where}: {a!r} vs {b!r}"
    else:
        assert a == b, f"{where}: {a!r} vs {b!r}"


def _unexpected(records: list[warnings.WarningMessage]) -> list[str]:
    messages = [str(w.message) for w in records]
    return [m for m in messages if not any(allowed in m for allowed in ALLOWED_WARNINGS)]


def _lockstep(env_a: Any, env_b: Any, first: tuple, n_steps: int, seed: int = 0) -> int:
    """Step two Gymnasium envs with the same valid random actions, comparing every output;
    returns how many actions were initiations or aborts."""
    rng = np.random.default_rng(seed)
    info, acted = first[1], 0
    for step in range(n_steps):
        action = _valid(info["action_mask"], rng)
        acted += action != 0
        out_a, out_b = env_a.step(action), env_b.step(action)
        assert_same(out_a, out_b, f"step {step}")
        info = out_a[4]
        if out_a[2] or out_a[3]:
            break
    return acted


def test_registry_holds_every_id_at_every_version():
    assert set(ENV_IDS) == set(guide_env.ENV_IDS) | set(guide_env.PROCEDURAL_IDS)
    names = ("DomainI", "DomainII", "DomainIII", "Custom", "Procedural")
    assert set(ENV_IDS) == {f"GuideInit-{n}-{v}" for n in names for v in ("v0", "v1")}
    assert guide_env.PROCEDURAL_ID == "GuideInit-Procedural-v1"


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env(env_id, map_file, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # the checker makes one env per render mode
    env = _make(env_id, map_file)
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        gym_check_env(env.unwrapped, skip_render_check=False)
    assert _unexpected(records) == []


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_stable_baselines3_check_env(env_id, map_file):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = _make(env_id, map_file)
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        sb3_checker.check_env(env.unwrapped, warn=True)
    assert _unexpected(records) == []


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_episode(env_id, map_file):
    env_a, env_b = _make(env_id, map_file), _make(env_id, map_file)
    first = env_a.reset(seed=7)
    assert_same(first, env_b.reset(seed=7), "reset")
    acted = _lockstep(env_a, env_b, first, n_steps=10_000)
    assert env_a.unwrapped.world.done and acted > 0  # a whole episode, the actions mattered
    a, b = [env_a.reset(seed=7)[0]], [env_b.reset(seed=8)[0]]  # another seed, another episode
    for _ in range(20):
        a.append(env_a.step(0)[0])
        b.append(env_b.step(0)[0])
    assert any(not np.array_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_render_mode(env_id, map_file, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # "human" must work without a display
    modes = _make(env_id, map_file).metadata["render_modes"]
    assert modes
    for mode in modes:
        env = _make(env_id, map_file, render_mode=mode)
        env.reset(seed=0)
        for _ in range(10 if mode == "rgb_array" else 2):  # a human frame waits 1 / render_fps
            env.step(0)
        _check_render(env.unwrapped, mode, env.render())
        env.close()


def _check_render(env: Any, mode: str, frame: Any) -> None:
    """An ``rgb_array`` frame is an image of the scene; ``human`` returns None and its window
    shows the frame of the same moment."""
    if mode == "rgb_array":
        assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
        assert frame.ndim == 3 and frame.shape[2] == 3 and min(frame.shape[:2]) > 50
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # walls, floor, goals, people
        return
    assert mode == "human" and frame is None
    world = env.world
    shown = env._screens.displays[0].window.image()
    np.testing.assert_array_equal(shown, Renderer(world).frame(world.view(0), world))


def test_human_render_without_pygame_names_the_extra(map_file, monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # as if it were not installed
    env = _make("GuideInit-Custom-v0", map_file, render_mode="human")
    with pytest.raises(gym.error.DependencyNotInstalled, match=r"guideinit\[render\]"):
        env.reset(seed=0)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_pickled_env_runs_the_same_episode(env_id, map_file):
    """Pickled just after reset, and again mid-episode with a crowd under way."""
    env = _make(env_id, map_file)
    first = env.reset(seed=3)
    _lockstep(env, pickle.loads(pickle.dumps(env)), first, n_steps=10)
    obs, *_, info = env.step(0)
    _lockstep(env, pickle.loads(pickle.dumps(env)), (obs, info), n_steps=20)


# ---- the PettingZoo env -----------------------------------------------------------------------


def _parallel(map_file: str, n_robots: int = 2, **kwargs: Any) -> Any:
    return guide_env.parallel_env(domain=map_file, n_robots=n_robots, **QUICK, **kwargs)


def _parallel_lockstep(env_a: Any, env_b: Any, first: tuple, n_steps: int) -> None:
    rng = np.random.default_rng(0)
    infos = first[1]
    for step in range(n_steps):
        if not env_a.agents:
            break
        actions = {a: _valid(infos[a]["action_mask"], rng) for a in env_a.agents}
        out_a, out_b = env_a.step(actions), env_b.step(actions)
        assert_same(out_a, out_b, f"step {step}")
        assert env_a.agents == env_b.agents
        infos = out_a[4]


def test_parallel_api_on_a_map_file(map_file):
    parallel_api_test(_parallel(map_file), num_cycles=50)


def test_parallel_seed_test(map_file):
    # PettingZoo 1.24's test has no num_cycles (it runs its own 500 cycles: the episode of a
    # 60 s world ends well before); later releases take one.
    cycles = (
        {"num_cycles": 50}
        if "num_cycles" in inspect.signature(parallel_seed_test).parameters
        else {}
    )
    parallel_seed_test(lambda: _parallel(map_file), **cycles)


@pytest.mark.parametrize("domain", ["II", "map file"])
def test_parallel_same_seed_same_episode(domain, map_file):
    domain = map_file if domain == "map file" else domain
    env_a = guide_env.parallel_env(domain=domain, n_robots=2, **QUICK)
    env_b = guide_env.parallel_env(domain=domain, n_robots=2, **QUICK)
    first = env_a.reset(seed=11)
    assert_same(first, env_b.reset(seed=11), "reset")
    _parallel_lockstep(env_a, env_b, first, n_steps=10_000)
    assert not env_a.agents  # the whole episode ran


def test_parallel_pickled_reset_env_runs_the_same_episode(map_file):
    env = _parallel(map_file)
    first = env.reset(seed=5)
    twin = pickle.loads(pickle.dumps(env))
    _parallel_lockstep(env, twin, first, n_steps=20)


def test_parallel_every_render_mode(map_file, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    for mode in GuidanceParallelEnv.metadata["render_modes"]:
        env = _parallel(map_file, render_mode=mode)
        env.reset(seed=0)
        env.step({a: 0 for a in env.agents})
        _check_render(env, mode, env.render())
        env.close()


def test_map_file_is_the_fixture(map_file):
    assert Path(map_file).is_file()
    env = _make("GuideInit-Custom-v0", map_file).unwrapped
    assert env.world.geometry.n_destinations == len(TWO_ROOMS["destinations"])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_builds_the_native_vector_env(env_id: str, map_file: str) -> None:
    """Every id has its vector_entry_point: gym.make_vec gives the native vector env (over a
    pool of generated maps too), with the single env's spaces batched."""
    extra = _map_kwargs(env_id, map_file)
    env = gym.make_vec(env_id, num_envs=2, **QUICK, **extra)
    assert gym.spec(env_id).vector_entry_point is not None
    assert isinstance(env, GuidanceVectorEnv)
    single = gym.make(env_id, **QUICK, **extra)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space.shape == (2, *single.observation_space.shape)
    assert env.metadata["autoreset_mode"] == AUTORESET_MODES["NextStep"]
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["action_mask"].dtype == np.int8 and info["_action_mask"].all()
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert reward.shape == terminated.shape == truncated.shape == (2,)
    assert terminated.dtype == truncated.dtype == np.bool_
    env.close()


ANSWERS = {"acceptance": 0.5}  # half the visitors decline offers
BODY = {"robot_motion": "drive"}  # the robot drives to its visitors
SIGHT = {**BODY, "sensing": "line_of_sight"}  # and sees only what is in sight
WAITING = {**SIGHT, "waiting": "points"}  # and may be sent to waiting points


@pytest.mark.parametrize(
    "options",
    [ANSWERS, BODY, SIGHT, WAITING],
    ids=["declining", "driving", "seeing", "waiting"],
)
def test_the_checkers_pass_with_the_options_on(map_file, options):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    for env_id in ("GuideInit-DomainII-v1", "GuideInit-Custom-v1"):
        with warnings.catch_warnings(record=True) as records:
            warnings.simplefilter("always")
            gym_check_env(_make(env_id, map_file, **options).unwrapped)
            sb3_checker.check_env(_make(env_id, map_file, **options).unwrapped, warn=True)
        assert _unexpected(records) == []
    parallel_api_test(_parallel(map_file, **options), num_cycles=50)


def test_the_vector_env_counts_refusals(map_file):
    """Random valid offers in worlds where nobody accepts: every reported episode declines
    what it offered (none guided), as the single env does."""
    env = gym.make_vec("GuideInit-DomainII-v1", num_envs=2, **QUICK, acceptance=0.0)
    rng = np.random.default_rng(0)
    _, info = env.reset(seed=0)
    reports = []
    for _ in range(200):
        actions = np.array([_valid(m[:-1], rng) for m in info["action_mask"]])  # no abort
        info = env.step(actions)[4]
        if "metrics" in info:  # batched as Gymnasium does: per key, an array over the envs
            ended = np.flatnonzero(info["_metrics"])
            reports += [{k: v[j] for k, v in info["metrics"].items()} for j in ended]
        if len(reports) >= 2:
            break
    assert len(reports) >= 2
    for report in reports:
        assert report["guided"] == 0 and report["refused_offers"] > 0
        assert report["saved_time"] == -3.0 * report["refused_offers"]
    env.close()
