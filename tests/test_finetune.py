"""PPO fine-tuning of the DAgger student (train/finetune.py): the same policy, the same
input, a critic-only warm-up, and a short run end to end."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from controller.learned import LearnedController
from env.brake_env import RadarBrakeEnv
from env.scenarios import get_scenario
from train.finetune import (
    FinetuneConfig,
    StudentVecEnv,
    actor_parameters,
    build_model,
    finetune,
    load_finetune_config,
    read_student,
)

MODELS = Path(__file__).resolve().parents[1] / "train" / "models"
FAMILIES = ("CCRs", "FMVSS127_stopped", "FA_adjacent_stopped")


def _short_config(**changes) -> FinetuneConfig:
    """A run of a few hundred steps on the shipped student."""
    base = load_finetune_config(init_from=str(MODELS))
    hyper = {**base.hyperparams, "n_steps": 64, "batch_size": 64, "n_epochs": 2}
    fields = dict(train_families=FAMILIES, n_envs=2, timesteps=256, hyperparams=hyper,
                  value_warmup_rollouts=1, eval_scenarios=("CCRs_50kph_100pct",),
                  eval_freq=128)
    fields.update(changes)
    return dataclasses.replace(base, **fields)


def _twin_episode(scenario: str, seed: int, brake_hold: bool = True):
    """The student in PPO on a one-env StudentVecEnv, and LearnedController on a twin
    RadarBrakeEnv, both reset on ``scenario`` and ``seed``:
    (venv, model, ctrl, twin, x, raw), x and raw their first observations."""
    student = read_student(MODELS)
    sc = get_scenario(scenario)
    venv = StudentVecEnv(1, student, scenarios=[sc], seed=seed, brake_hold=brake_hold)
    model = build_model(_short_config(n_envs=1), student, venv)
    ctrl = LearnedController.load(MODELS, brake_hold=brake_hold)
    twin = RadarBrakeEnv(scenario=sc)
    raw, _ = twin.reset(seed=seed)
    ctrl.reset(sc.capability)
    return venv, model, ctrl, twin, venv.reset(), raw


def test_the_student_in_ppo_acts_as_the_learned_controller_on_the_same_episode():
    """Episode by episode, the PPO model's deterministic action on the env's input equals
    LearnedController's on the raw observation of a twin env (same scenario and seed)."""
    venv, model, ctrl, twin, x, raw = _twin_episode("CCRs_50kph_100pct", 7)
    actions = []
    for _ in range(400):
        a_ppo, _ = model.predict(x, deterministic=True)
        a_ctrl = ctrl.act(raw)
        np.testing.assert_allclose(a_ppo[0], a_ctrl, atol=1e-6)
        actions.append(float(a_ctrl[0]))
        x, _, done, _ = venv.step(a_ppo)
        raw, _, terminated, truncated, _ = twin.step(a_ctrl)
        assert bool(done[0]) == (terminated or truncated)
        if done[0]:
            break
    assert done[0] and max(actions) > 0.0 and min(actions) < 0.0  # it braked, and coasted


def test_the_value_warmup_leaves_the_actor_unchanged_and_trains_the_critic():
    student = read_student(MODELS)
    config = _short_config(value_warmup_rollouts=1)
    venv = StudentVecEnv(2, student, families=FAMILIES, reward_scale=config.reward_scale,
                         seed=3)
    model = build_model(config, student, venv)

    def actor() -> list[np.ndarray]:
        return [p.detach().numpy().copy() for p in actor_parameters(model.policy)]

    def critic() -> list[np.ndarray]:
        return [p.detach().numpy().copy() for p in model.policy.value_net.parameters()]

    actor0, critic0 = actor(), critic()
    model.learn(total_timesteps=128)  # one rollout of 2 x 64 steps: the warm-up update
    assert model.warmup_updates_done == 1
    for a, b in zip(actor0, actor(), strict=True):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, b) for a, b in zip(critic0, critic(), strict=True))
    model.learn(total_timesteps=128, reset_num_timesteps=False)  # after it, the actor learns
    assert any(not np.array_equal(a, b) for a, b in zip(actor0, actor(), strict=True))


def test_a_short_finetune_saves_a_policy_the_learned_controller_loads(tmp_path):
    config = _short_config()
    path = finetune(config, tmp_path, progress_bar=False, command="test")
    meta = json.loads(path.read_text())
    shipped = json.loads((MODELS / "metadata.json").read_text())
    assert meta["frame_lags"] == shipped["frame_lags"] and meta["timesteps"] >= 256
    assert meta["init_from"]["policy.pt"] == shipped["files"]["policy.pt"]
    assert (tmp_path / "vecnormalize.json").read_text() == (
        MODELS / "vecnormalize.json").read_text()  # the student's frozen statistics
    assert (tmp_path / "eval" / "evaluations.npz").is_file() and any((tmp_path / "tb").iterdir())
    ctrl = LearnedController.load(tmp_path)
    assert ctrl.frames.lags == (0, 4, 10)
    env = RadarBrakeEnv(scenario="CCRs_50kph_100pct")
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    for _ in range(5):
        a = ctrl.act(obs)
        assert a.shape == (1,) and np.isfinite(a).all()
        obs, *_ = env.step(a)
    # The run is deterministic: the same config gives the same weights.
    again = finetune(config, tmp_path / "again", progress_bar=False, command="test")
    assert json.loads(again.read_text())["files"] == meta["files"]


def test_finetune_config_refuses_bad_values():
    with pytest.raises(ValueError, match="both trained on and held out"):
        _short_config(held_out_families=("CCRs",))
    with pytest.raises(ValueError, match="hyperparams has unknown key"):
        _short_config(hyperparams={"n_step": 64})
    with pytest.raises(ValueError, match="log_std_init"):
        _short_config(log_std_init=5.0)
    with pytest.raises(ValueError, match="eval_scenarios"):
        _short_config(eval_scenarios=("NoSuchScenario_1kph",))


def test_train_cli_refuses_init_from_with_another_algorithm(tmp_path, capsys):
    from train.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["train", "--algo", "sac", "--init-from", str(MODELS), "--out", str(tmp_path)])
    assert exit_.value.code == 2
    assert "--init-from fine-tunes with ppo" in capsys.readouterr().err


@pytest.mark.parametrize("brake_hold", [True, False])
def test_the_fine_tuning_env_applies_the_brake_hold_as_the_controller_does(brake_hold):
    """FMVSS 127 lead braking 0.3 g from 12 m at 80 km/h, seed 2, where the hold engages
    in the controller (tests/test_brake_hold.py): driven by the PPO model's deterministic
    action, the fine-tuning env runs the controller's episode, hold and all (and, both
    without it, the policy's own)."""
    venv, model, ctrl, twin, x, raw = _twin_episode("FMVSS127_braking_80kph_12m_0.3g", 2,
                                                    brake_hold)
    held = []
    for _ in range(600):
        a_ppo, _ = model.predict(x, deterministic=True)
        a_ctrl = ctrl.act(raw)
        x, _, done, infos = venv.step(a_ppo)
        raw, _, terminated, truncated, _ = twin.step(a_ctrl)
        if not done[0]:  # the same episode, observation by observation
            np.testing.assert_array_equal(venv._raw[0], raw)
        held.append(infos[0]["held"])
        assert bool(done[0]) == (terminated or truncated)
        if done[0]:
            break
    assert done[0]
    assert any(held) == brake_hold


def test_the_brake_hold_setting_is_validated():
    with pytest.raises(ValueError, match="brake_hold"):
        dataclasses.replace(load_finetune_config(init_from=str(MODELS)), brake_hold="yes")
    assert load_finetune_config().brake_hold is True
