"""The plain-weights policy format: exact conversion, nothing unpickled, pickles only on trust."""

from __future__ import annotations

import json
import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from controller import policy_io
from controller.learned import LearnedController

SHIPPED = Path(__file__).resolve().parents[1] / "train" / "models"
DATA = Path(__file__).resolve().parent / "data"
#: The 800k-step PPO policy shipped until the plain format, as `radarbrake convert-policy`
#: wrote it (a copy, so the check survives a new shipped policy).
CONVERTED = DATA / "ppo_800k_converted"
#: Observations (160 from policy rollouts of 5 library scenarios, 96 uniform in the
#: observation box) and the pickled policy's outputs on them, recorded once from
#: train/models/policy.zip + vecnormalize.pkl before they were converted and removed.
REFERENCE = DATA / "shipped_policy_reference.npz"
PICKLED_SHA256 = "33971100cc5ecb1862001942603fa24479f5ef47373f8766b9f3a0c3f592643d"


def act(ctrl: LearnedController, obs: np.ndarray) -> np.ndarray:
    return ctrl.act(obs)


#: The reference outputs were recorded on one CPU; torch's float32 matmul kernels differ
#: by ISA (AVX-512 vs AVX2 accumulate in another order), which moves the last bits
#: (seen: 5e-7 on an AMD EPYC). Across machines the outputs must agree to float32
#: rounding of a 2-layer MLP; on one machine they are compared bit for bit below.
CROSS_CPU_ATOL = 2e-6


def assert_same_outputs(actual: np.ndarray, recorded: np.ndarray) -> None:
    np.testing.assert_allclose(actual, recorded, rtol=0, atol=CROSS_CPU_ATOL)


def test_the_converted_policy_acts_exactly_as_the_pickled_one_did():
    ref = np.load(REFERENCE)
    policy = LearnedController.load(CONVERTED)
    assert policy.source["metadata"]["converted_from"]["files"]["policy.zip"] == PICKLED_SHA256
    normalized = np.array([policy.normalize(o) for o in ref["obs"]])
    np.testing.assert_array_equal(normalized, ref["normalized"])
    with torch.no_grad():
        mean = policy.model.get_distribution(torch.as_tensor(normalized)).mode().numpy()
    assert_same_outputs(mean, ref["mean_actions"])
    actions = np.array([act(policy, o) for o in ref["obs"]])
    assert_same_outputs(actions, ref["actions"])
    # On this machine, act() is exactly the policy's deterministic mode of that one
    # observation, clipped (a batch of one: batch size changes the kernel's rounding).
    with torch.no_grad():
        dist = policy.model.get_distribution
        modes = [dist(torch.as_tensor(x[None])).mode().numpy()[0] for x in normalized]
        one_by_one = np.array(modes)
    np.testing.assert_array_equal(actions, np.clip(one_by_one, -1.0, 1.0))
    assert 0.2 < float(np.mean(ref["actions"] > 0)) < 0.8  # the batch exercises both outcomes


def test_the_shipped_policy_is_plain_weights_and_loads_without_unpickling(monkeypatch):
    import pickle

    assert not list(SHIPPED.glob("*.zip")) and not list(SHIPPED.glob("*.pkl"))

    def refuse(*a, **k):
        raise AssertionError("pickle.load was called")

    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    policy = LearnedController.load(SHIPPED)
    ref = np.load(REFERENCE)
    actions = np.array([act(policy, o) for o in ref["obs"]])
    assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)


def test_weights_are_read_with_weights_only_so_a_pickle_payload_never_runs(tmp_path):
    d = tmp_path / "evil"
    shutil.copytree(CONVERTED, d)
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    torch.save({"x": Payload()}, d / policy_io.WEIGHTS_FILE)
    meta = json.loads((d / policy_io.METADATA_FILE).read_text())
    meta["files"][policy_io.WEIGHTS_FILE] = policy_io.sha256_file(d / policy_io.WEIGHTS_FILE)
    (d / policy_io.METADATA_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="not a torch weights file"):
        LearnedController.load(d)
    assert not marker.exists()


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda d: (d / "policy.pt").write_bytes(b"garbage"), "digest"),
        (lambda d: (d / "vecnormalize.json").unlink(), "missing vecnormalize.json"),
        (lambda d: (d / "metadata.json").write_text("{not json"), "not valid JSON"),
        (lambda d: (d / "metadata.json").write_text('{"format": "other"}'), "format"),
    ],
)
def test_a_damaged_policy_directory_is_one_clear_error(tmp_path, damage, message):
    d = tmp_path / "m"
    shutil.copytree(CONVERTED, d)
    damage(d)
    with pytest.raises(ValueError, match=message):
        LearnedController.load(d)


def _pickled_model(tmp_path: Path) -> Path:
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import env  # noqa: F401

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("RadarBrake-v0", scenario="CCRs")]))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, policy_kwargs={"net_arch": [8]})
    d = tmp_path / "old"
    d.mkdir()
    model.save(str(d / "policy.zip"))
    venv.save(str(d / "vecnormalize.pkl"))
    return d


def test_a_pickled_model_loads_only_with_trust_pickle_and_a_warning(tmp_path):
    d = _pickled_model(tmp_path)
    with pytest.raises(ValueError, match="trust-pickle"):
        LearnedController.load(d)
    with pytest.warns(UserWarning, match="unpickling"):
        old = LearnedController.load(d, trust_pickle=True)
    # Converting keeps the actions exactly.
    from train import cli

    argv = ["convert-policy", str(d), "--out", str(tmp_path / "new"), "--trust-pickle"]
    assert cli.main(argv) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the converted policy loads without any warning
        new = LearnedController.load(tmp_path / "new")
    rng = np.random.default_rng(0)
    space = new.model.observation_space
    for obs in rng.uniform(space.low, space.high, size=(32, space.shape[0])).astype(np.float32):
        np.testing.assert_array_equal(act(old, obs), act(new, obs))


def test_a_garbage_model_file_is_a_clear_error_even_when_trusted(tmp_path):
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"\x00not a zip")
    with pytest.raises(ValueError, match="pickled SB3 model"):
        LearnedController.load(bad)
    (tmp_path / "vecnormalize.pkl").write_bytes(b"garbage")
    with pytest.warns(UserWarning), pytest.raises(ValueError, match="could not load"):
        LearnedController.load(bad, trust_pickle=True)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_saved_plain_policy_rebuilds_the_same_network_for_ppo_and_sac(tmp_path, algo):
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import env  # noqa: F401
    from train.policy_export import save_policy_dir

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("RadarBrake-v0", scenario="CCRs")]))
    kwargs = {"net_arch": [16, 8], "activation_fn": torch.nn.ReLU}
    if algo == "ppo":
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0,
                    policy_kwargs=kwargs)
        model.set_logger(Logger(None, []))  # no empty /tmp/SB3-<time> dir per learn()
        model.learn(64)
    else:
        model = SAC("MlpPolicy", venv, learning_starts=16, batch_size=16, seed=0,
                    policy_kwargs=kwargs)
        model.set_logger(Logger(None, []))
        model.learn(32)
    save_policy_dir(tmp_path, model, policy_io.stats_to_json(venv), algo, {"note": "test"})
    ctrl = LearnedController.load(tmp_path)
    assert ctrl.algo == algo and ctrl.source["metadata"]["note"] == "test"
    venv.training = False
    rng = np.random.default_rng(2)
    space = model.observation_space
    for obs in rng.uniform(space.low, space.high, size=(16, space.shape[0])).astype(np.float32):
        np.testing.assert_array_equal(ctrl.normalize(obs), venv.normalize_obs(obs))
        expect, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        np.testing.assert_array_equal(act(ctrl, obs), np.clip(expect, -1, 1).reshape(1))


def test_a_failed_policy_write_leaves_the_previous_policy_loadable(tmp_path, monkeypatch):
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import env  # noqa: F401
    import train.atomic_io as atomic_io
    from train.policy_export import save_policy_dir

    d = tmp_path / "m"
    shutil.copytree(CONVERTED, d)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    ref = np.load(REFERENCE)
    actions_before = np.array([act(LearnedController.load(d), o) for o in ref["obs"]])
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("RadarBrake-v0", scenario="CCRs")]))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, policy_kwargs={"net_arch": [8]})

    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic_io.os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space"):
        save_policy_dir(d, model, policy_io.stats_to_json(venv), "ppo")
    monkeypatch.undo()
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before  # no temporary file left
    policy = LearnedController.load(d)
    np.testing.assert_array_equal(np.array([act(policy, o) for o in ref["obs"]]), actions_before)
