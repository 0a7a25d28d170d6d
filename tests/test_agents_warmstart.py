"""The warm start from hindsight labels: what it records, what it fits, how a run uses it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")  # the rl extra

import torch as th
from sb3_contrib import MaskablePPO
from scenarios import TINY_HYPERPARAMS, training_files

import baselines
from agents.policy import N_ROBOT, MaskableSlotActorCriticPolicy
from agents.training import EnvFactory, TrainError, TrainSettings, load_hyperparams, train
from agents.warmstart import CAP, Demonstrations, collect, fit
from guide_env.build import build_world
from guide_env.config import Config
from guide_env.envs.codec import BODY_FEATURES, SLOT_FEATURES

WORLD = {"duration": 200.0}
INFLOW = 0.1
SCALE = 0.01
GAMMA = 0.9
AGE = SLOT_FEATURES.index("time_in_map")
HYPERPARAMS = (
    TINY_HYPERPARAMS
    + """\
  vec_env: dummy
  warm_start_episodes: 2
  warm_start_epochs: 2
"""
)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    return training_files(tmp_path_factory.mktemp("warm"), HYPERPARAMS)


def _settings(files: dict[str, str], **kw: object) -> TrainSettings:
    base = {
        "domain": files["map"],
        "hyperparams": files["hp"],
        "world": Config(inflow=INFLOW, **WORLD),
    }
    return TrainSettings(**{**base, **kw})  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def demos(files: dict[str, str]) -> Demonstrations:
    return collect(EnvFactory(_settings(files), SCALE, rank=7), 8, GAMMA, progress=False)


def test_every_choice_is_labelled_with_the_twins_remaining_search(demos, files) -> None:
    world = build_world(files["map"], 1, inflow=INFLOW, **WORLD)
    n_slots = demos.candidates.shape[1]
    slots = demos.obs[:, N_ROBOT:].reshape(len(demos), n_slots, -1)
    assert len(set(demos.episode_seeds.tolist())) == 8 and len(demos) > 40
    checked = 0
    for seed in np.unique(demos.episode_seeds):
        world.reset(int(seed))
        rows = np.flatnonzero(demos.episode_seeds == seed)
        for row in rows:
            present = slots[row, :, 0] > 0
            assert np.array_equal(present, demos.pedestrians[row] >= 0)
            assert demos.candidates[row].any() and not (demos.candidates[row] & ~present).any()
            for k in np.flatnonzero(present):
                age = slots[row, k, AGE] * world.config.max_travel_time
                twin = world.twin_time[demos.pedestrians[row, k]]
                assert demos.remaining[row, k] == pytest.approx(twin - age, abs=1e-3)
                checked += 1
            assert not demos.remaining[row, ~present].any()
        # the return is the discounted sum of what followed, within the episode
        r, g = demos.rewards[rows], demos.returns[rows]
        assert g[-1] == pytest.approx(r[-1], abs=1e-5)
        np.testing.assert_allclose(g[:-1], r[:-1] + GAMMA * g[1:], atol=1e-4)
        # the behaviour is pi-Now: its episode's saved time, scaled as the learner sees it
        now = baselines.run_episode(world, [baselines.make("now", world)], int(seed))
        assert r.sum() == pytest.approx(now["saved_time"] * SCALE, abs=1e-3)
    assert checked > 50


def _policy(files: dict[str, str]) -> MaskableSlotActorCriticPolicy:
    env = EnvFactory(_settings(files), SCALE)()
    model = MaskablePPO(
        MaskableSlotActorCriticPolicy,
        env,
        seed=0,
        device="cpu",
        policy_kwargs={"hidden": 32, "n_slots": 24},
    )
    return model.policy


def _choices(policy, obs: np.ndarray, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with th.no_grad():
        logits = policy.mlp_extractor.forward_actor(th.as_tensor(obs)).numpy()
    slot = np.where(candidates, logits[:, 1:-1], -np.inf)
    return slot.argmax(axis=1), logits[:, 0] > slot.max(axis=1)


def test_the_fit_ranks_candidates_by_their_labels_and_learns_when_to_keep(demos, files) -> None:
    """Labels made from an observed feature (the visitor's time in the map): the fitted policy
    must pick a candidate with (nearly) the largest label and keep course when none passes the
    threshold, which the untrained policy does not."""
    n_slots = demos.candidates.shape[1]
    slots = demos.obs[:, N_ROBOT:].reshape(len(demos), n_slots, -1)
    label = np.where(demos.pedestrians >= 0, np.minimum(slots[:, :, AGE] * 3000.0, CAP), 0.0)
    best = np.where(demos.candidates, label, -np.inf).max(axis=1)
    threshold = float(np.median(best))
    synthetic = Demonstrations(**{**demos.__dict__, "remaining": label.astype(np.float32)})
    several = demos.candidates.sum(axis=1) > 1
    rows = np.arange(len(demos))

    def near_best(policy: MaskableSlotActorCriticPolicy) -> tuple[float, float]:
        choice, keeps = _choices(policy, demos.obs, demos.candidates)
        near = label[rows, choice] >= best - 5.0  # [s]
        return float(near[several].mean()), float(np.mean(keeps == (best < threshold)))

    policy = _policy(files)
    before, _ = near_best(policy)
    losses = fit(
        policy,
        synthetic,
        epochs=80,
        tau=20.0,
        threshold=threshold,
        learning_rate=3e-3,
        batch_size=8,
        progress=False,
    )
    after, keeps = near_best(policy)
    assert several.sum() >= 20
    assert losses[-1] < 0.1 * losses[0]
    assert before < 0.7 and after > 0.85
    assert keeps > 0.85
    with pytest.raises(ValueError, match="tau"):
        fit(policy, synthetic, epochs=1, tau=0.0, threshold=0.0, progress=False)


def test_a_warm_started_run_checkpoints_the_fit_and_does_not_refit_on_resume(
    files, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import agents.training as training

    out = tmp_path / "run"
    train(_settings(files, timesteps=64), out, progress_bar=False)
    assert json.loads((out / "warm_start.json").read_text())["loss_per_epoch"]
    assert (out / "checkpoints" / "model_0_steps.zip").is_file()
    with np.load(out / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [0, 64]  # 0: the warm-started policy
    # the warm start changed the policy: the checkpoint at 0 is not a fresh network
    fitted = MaskablePPO.load(out / "checkpoints" / "model_0_steps.zip", device="cpu").policy
    fresh = _policy(files)
    head = "mlp_extractor.slot_head.weight"
    assert not th.equal(fitted.state_dict()[head], fresh.state_dict()[head])

    def no_refit(*args: object, **kwargs: object) -> None:
        raise AssertionError("a resumed run fitted its warm start again")

    monkeypatch.setattr(training, "warm_start", no_refit)
    train(_settings(files, timesteps=128), out, progress_bar=False)
    assert MaskablePPO.load(out / "final_model.zip", device="cpu").num_timesteps == 128


def test_warm_start_hyperparameters_are_checked(files, tmp_path: Path) -> None:
    for text, message in (
        ("warm_start_episodes: -1", "warm_start_episodes must be an integer >= 0"),
        ("warm_start_tau: 0.0", "warm_start_tau must be > 0"),
        ("warm_start_threshold: soon", "warm_start_threshold must be a number"),
        ("policy: MlpPolicy", "needs policy SlotPolicy"),
    ):
        bad = tmp_path / "bad.yml"
        key = text.split(":")[0]
        lines = [x for x in HYPERPARAMS.splitlines() if not x.strip().startswith(key + ":")]
        bad.write_text("\n".join([*lines, f"  {text}"]) + "\n")
        with pytest.raises(TrainError, match=message):
            load_hyperparams(_settings(files, hyperparams=str(bad)))


def test_with_waiting_points_the_fit_learns_where_the_rule_waits(files) -> None:
    """Where the robot may be sent to wait, pi-Now's choices include its waiting rule's moves
    (made only when nobody can be offered guidance); the fitted policy makes the same move
    there, and keeps course where the rule stayed."""
    world = Config(inflow=INFLOW, robot_motion="drive", waiting="points", **WORLD)
    source = EnvFactory(_settings(files, world=world), SCALE, rank=3)
    demos = collect(source, 6, GAMMA, progress=False)
    moved = demos.moves >= 0
    assert moved.sum() >= 3 and not demos.candidates[moved].any()
    env = source()
    model = MaskablePPO(
        MaskableSlotActorCriticPolicy,
        env,
        seed=0,
        device="cpu",
        policy_kwargs={"hidden": 32, "n_slots": 24, "n_robot": N_ROBOT + len(BODY_FEATURES)},
    )
    policy = model.policy
    n_slots = policy.mlp_extractor.n_slots
    assert policy.mlp_extractor.latent_dim_pi == env.action_space.n == n_slots + 5 + 2
    fit(policy, demos, epochs=60, tau=20.0, threshold=0.0, learning_rate=3e-3, batch_size=16)
    idle = ~demos.candidates.any(axis=1)  # nobody to offer: keep course or move
    with th.no_grad():
        logits = policy.mlp_extractor.forward_actor(th.as_tensor(demos.obs[idle])).numpy()
    choice = np.concatenate([logits[:, :1], logits[:, 1 + n_slots : -1]], axis=1).argmax(axis=1)
    expected = np.where(demos.moves[idle] >= 0, demos.moves[idle] + 1, 0)
    assert np.mean(choice == expected) > 0.9
