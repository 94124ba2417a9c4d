"""Training smoke run, resume, the CLI's help and errors, and an end-to-end benchmark."""

from __future__ import annotations

import json

import numpy as np
import pytest

from train import cli
from train.train import TrainConfig, latest_checkpoint, load_config, train

SCHEMA = {
    "scenario": str,
    "controller": str,
    "collided": bool,
    "impact_speed_kph": (int, float),
    "min_ttc_s": (int, float, type(None)),
    "min_gap_m": (int, float, type(None)),
    "warning_ttc_s": (int, float, type(None)),
    "brake_onset_ttc_s": (int, float, type(None)),
    "max_decel_mps2": (int, float),
    "max_jerk_mps3": (int, float),
    "false_activation": bool,
}


def tiny_config(**kw) -> TrainConfig:
    base = dict(
        algo="ppo",
        timesteps=512,
        n_envs=2,
        seed=3,
        vec_env="batched",
        env_kwargs={"scenario": "random", "radar": "fmcw_dbf"},
        eval_scenarios=("CCRs_30kph_100pct",),
        eval_freq=256,
        checkpoint_freq=256,
        policy_kwargs={"net_arch": [16, 16]},
        hyperparams={"n_steps": 128, "batch_size": 64, "n_epochs": 2},
    )
    base.update(kw)
    return TrainConfig(**base)


def test_training_smoke_run_saves_resumes_reloads_and_acts(tmp_path):
    import gymnasium as gym

    import env  # noqa: F401
    from controller.learned import LearnedController

    out = tmp_path / "run"
    train(tiny_config(), out, progress_bar=False)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["timesteps"] == 512 and meta["seed"] == 3
    assert meta["training_distribution"]["scenario"] == "random"
    assert {"command", "git_revision", "wall_time_s"} <= set(meta)
    assert meta["format"] == "radarbrake-policy/1"
    assert latest_checkpoint(out).steps == 512
    assert json.loads((out / "run.json").read_text())["status"] == "finished"
    assert not list(out.rglob("*.zip")) and not list(out.rglob("*.pkl"))  # nothing pickled

    # Resume continues from the newest checkpoint: the step count goes on, not over.
    train(tiny_config(timesteps=768), out, resume=True, progress_bar=False)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["timesteps"] == 768 and meta["resumed_from_steps"] == 512

    policy = LearnedController.load(out)
    e = gym.make("RadarBrake-v0", scenario="CCRs_30kph_100pct")
    obs, info = e.reset(seed=0)
    for _ in range(5):
        action = policy.act(obs)
        assert action.shape == (1,) and np.all(np.abs(action) <= 1.0)
        obs, _, terminated, truncated, info = e.step(action)
        if terminated or truncated:
            break


def test_config_files_load_and_bad_values_name_the_field(tmp_path):
    for algo in ("ppo", "sac"):
        assert load_config(algo).algo == algo
    assert load_config("ppo", timesteps=1000).timesteps == 1000
    with pytest.raises(ValueError, match="n_envs"):
        tiny_config(n_envs=0)
    bad = tmp_path / "bad.yaml"
    bad.write_text("algo: ppo\nlearning_rate: 0.1\n")
    with pytest.raises(ValueError, match="learning_rate"):
        load_config("ppo", bad)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="not a training run directory"):
        train(tiny_config(), tmp_path / "empty", resume=True, progress_bar=False)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        train(tiny_config(), tmp_path / "absent", resume=True, progress_bar=False)


@pytest.mark.parametrize(
    "changes, key",
    [
        (dict(hyperparams={"n_steps": 64, "learning_rat": 0.1}), "learning_rat"),
        (dict(policy_kwargs={"net_arc": [8]}), "net_arc"),
        (dict(normalize={"norm_obs": True, "clip": 5.0}), "clip"),
        (dict(env_kwargs=5), "env_kwargs"),
        (dict(env_kwargs={"scenario": "CCRs", "radr": "mfcw"}), "radr"),
        (dict(eval_scenarios="CCRs"), "eval_scenarios"),
        (dict(timesteps=10**400), "timesteps"),
        (dict(policy="CnnPolicy"), "policy"),
        (dict(normalize={"clip_obs": "abc"}), "clip_obs"),
        (dict(normalize={"norm_obs": "yes"}), "norm_obs"),
    ],
)
def test_unknown_hyperparameters_and_bad_sections_are_errors_naming_the_key(changes, key):
    with pytest.raises(ValueError, match=key):
        tiny_config(**changes)


@pytest.mark.parametrize(
    "changes",
    [dict(hyperparams={"n_steps": 0}), dict(hyperparams={"learning_rate": "fast"}),
     dict(env_kwargs={"scenario": "random", "radar_overrides": {"foo": 1}})],
)
def test_values_that_sb3_or_the_env_reject_are_one_value_error(tmp_path, changes):
    with pytest.raises(ValueError, match="do not fit"):
        train(tiny_config(**changes), tmp_path / "run", progress_bar=False)
    assert list((tmp_path / "run").iterdir()) == []  # so a corrected retry needs no --force


def test_algo_flag_contradicting_the_config_file_is_a_usage_error(tmp_path, capsys):
    from train.train import CONFIG_DIR, ConfigMismatch

    with pytest.raises(ConfigMismatch, match="sac"):
        load_config("ppo", CONFIG_DIR / "sac.yaml")
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--algo", "ppo", "--config", str(CONFIG_DIR / "sac.yaml"),
                  "--out", str(tmp_path / "o")])
    assert exit_info.value.code == 2
    assert "contradicts" in capsys.readouterr().err


def test_a_fresh_run_refuses_a_non_empty_out_unless_forced(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "checkpoints").mkdir()
    with pytest.raises(ValueError, match="not empty.*--resume.*--force"):
        train(tiny_config(), out, progress_bar=False)
    train(tiny_config(timesteps=256), out, force=True, progress_bar=False)
    assert (out / "notes.txt").read_text() == "mine"  # --force clears only the run's own files
    assert latest_checkpoint(out).steps == 256


def test_resume_skips_a_corrupt_checkpoint_for_the_previous_complete_one(tmp_path):
    from train.train import CHECKPOINT_PARAMS, read_run

    out = tmp_path / "run"
    fast = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    train(tiny_config(timesteps=256, checkpoint_freq=128, hyperparams=fast), out,
          progress_bar=False)
    ckpts = sorted((out / "checkpoints").glob("step_*"))
    assert [p.name for p in ckpts] == ["step_000000000128", "step_000000000256"]
    newest = ckpts[-1] / CHECKPOINT_PARAMS
    newest.write_bytes(newest.read_bytes()[:100])  # a full disk truncated it
    with pytest.warns(UserWarning, match="skipping checkpoint.*truncated"):
        assert latest_checkpoint(out).steps == 128
    # A stray half-written temporary directory is never taken for a checkpoint.
    (out / "checkpoints" / ".tmp-step_000000000384-x").mkdir()
    with pytest.warns(UserWarning):
        train(read_run(out)["config"], out, resume=True, progress_bar=False)
    assert json.loads((out / "metadata.json").read_text())["resumed_from_steps"] == 128


def _tiny_yaml(path, **kw) -> str:
    import dataclasses

    import yaml

    cfg = dataclasses.asdict(tiny_config(**kw))
    cfg["eval_scenarios"] = list(cfg["eval_scenarios"])
    path.write_text(yaml.safe_dump(cfg))
    return str(path)


def _spawn_training(args, cwd):
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "train.cli", "train", *args, "--no-progress"],
        cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def _wait_for_checkpoint(out, proc, timeout_s=180.0):
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if list((out / "checkpoints").glob("step_*")):
            return
        if proc.poll() is not None:
            raise AssertionError(f"training ended early: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("no checkpoint appeared")


def test_training_killed_with_sigkill_resumes_to_the_same_steps_and_config(tmp_path):
    import signal
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    config = _tiny_yaml(tmp_path / "tiny.yaml", timesteps=640, checkpoint_freq=128,
                        eval_freq=10**6, hyperparams={"n_steps": 64, "batch_size": 64,
                                                      "n_epochs": 1})
    out = tmp_path / "run"
    proc = _spawn_training(["--config", config, "--out", str(out)], root)
    _wait_for_checkpoint(out, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    recorded = json.loads((out / "run.json").read_text())
    assert recorded["status"] == "running" and recorded["config"]["timesteps"] == 640
    assert not (out / "metadata.json").exists()
    start = latest_checkpoint(out).steps
    assert 128 <= start < 640

    assert cli.main(["train", "--resume", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["timesteps"] == 640 and meta["resumed_from_steps"] == start
    assert meta["config"] == recorded["config"]  # the run's own config, not the default
    assert "--config" in meta["command"] and "--resume" not in meta["command"]
    assert "--resume" in json.loads((out / "run.json").read_text())["resume_commands"][0]


def test_sigint_saves_a_checkpoint_and_exits_130(tmp_path, capsys):
    import os
    import signal
    import threading
    import time

    config = _tiny_yaml(tmp_path / "tiny.yaml", timesteps=100_000, checkpoint_freq=128,
                        eval_freq=10**6, hyperparams={"n_steps": 64, "batch_size": 64,
                                                      "n_epochs": 1})
    out = tmp_path / "run"
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN when the suite runs in the background

    def interrupt_after_first_checkpoint():
        # A checkpoint exists only inside learn(), where the run's SIGINT handler is set.
        deadline = time.monotonic() + 60.0
        while not list((out / "checkpoints").glob("step_*")) and time.monotonic() < deadline:
            time.sleep(0.02)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt_after_first_checkpoint, daemon=True).start()
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["train", "--config", config, "--out", str(out), "--no-progress"])
    assert exit_info.value.code == 130
    err = capsys.readouterr().err
    assert err.startswith("radarbrake train: interrupted: saved a checkpoint") and "--resume" in err
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    # The periodic checkpoint that was waited for, plus the one saved on SIGINT.
    assert latest_checkpoint(out).steps >= 128
    assert len(list((out / "checkpoints").glob("step_*"))) >= 2
    assert signal.getsignal(signal.SIGINT) is before  # the caller's handler restored


@pytest.mark.parametrize("command", [None, "radar", "train", "benchmark", "baseline", "demo"])
def test_help_works_for_the_command_and_every_subcommand(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"] if command is None else [command, "--help"])
    assert exit_info.value.code == 0
    assert "usage: radarbrake" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["benchmark", "--seeds", "0"], "positive integer"),
        (["benchmark", "--radar", "lidar"], "invalid choice"),
        (["benchmark", "--suite", "nonsense", "--out", "x"], "unknown scenario"),
        (["benchmark", "--controllers", "magic", "--out", "x"], "magic"),
        (["train", "--algo", "dqn"], "invalid choice"),
        (["train", "--timesteps", "-5"], "positive integer"),
        (["no-such-command"], "invalid choice"),
    ],
)
def test_bad_arguments_give_a_clear_message_and_a_non_zero_exit(
    argv, message, capsys, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code not in (0, None)
    captured = capsys.readouterr()
    assert message in captured.err + str(exit_info.value.code)


def test_benchmark_over_two_scenarios_writes_json_that_matches_the_schema(tmp_path, capsys):
    out = tmp_path / "bench"
    code = cli.main(
        [
            "benchmark",
            "--suite",
            "CCRs_30kph_100pct,FA_adjacent_stopped_50kph",
            "--controllers",
            "stopping_distance,oracle",
            "--seeds",
            "1",
            "--workers",
            "1",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    records = json.loads((out / "benchmark.json").read_text())
    assert len(records) == 4
    for rec in records:
        for key, kind in SCHEMA.items():
            assert isinstance(rec[key], kind), (key, rec[key])
    assert {r["scenario"] for r in records} == {"CCRs_30kph_100pct", "FA_adjacent_stopped_50kph"}
    for name in ("benchmark.md", "outcome_grid.png", "time_series.png", "metrics.png"):
        assert (out / name).stat().st_size > 0
    assert "| controller |" in capsys.readouterr().out


def test_a_failed_checkpoint_write_leaves_the_previous_checkpoint_whole(tmp_path, monkeypatch):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from train.train import CHECKPOINT_STATS, make_vec_env, save_checkpoint

    config = tiny_config()
    venv = VecNormalize(make_vec_env(config))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, policy_kwargs={"net_arch": [8]})
    model.num_timesteps = 256
    first = save_checkpoint(tmp_path, model, venv, "ppo")
    before = {p.name: p.read_bytes() for p in first.path.iterdir()}

    def full_disk(obj, f, *a, **k):
        f.write(b"half a checkpoint")
        raise OSError(28, "No space left on device")

    model.num_timesteps = 512
    monkeypatch.setattr(torch, "save", full_disk)
    with pytest.raises(OSError, match="No space"):
        save_checkpoint(tmp_path, model, venv, "ppo")
    monkeypatch.undo()
    assert [p.name for p in (tmp_path / "checkpoints").iterdir()] == [first.path.name]
    assert {p.name: p.read_bytes() for p in first.path.iterdir()} == before
    assert latest_checkpoint(tmp_path).steps == 256

    # A unit whose statistics are missing (killed between writes, in the old layout) is
    # never resumed with fresh statistics: it is skipped, and with none left it is an error.
    (first.path / CHECKPOINT_STATS).unlink()
    with pytest.warns(UserWarning, match="vecnormalize.json is missing"):
        assert latest_checkpoint(tmp_path) is None
    venv.close()


_CFG_KEYS = ["algo", "timesteps", "n_envs", "seed", "vec_env", "env_kwargs", "eval_scenarios",
             "eval_freq", "checkpoint_freq", "policy", "policy_kwargs", "hyperparams",
             "normalize", "scenario", "radar", "net_arch", "n_steps", "gamma", "clip_obs",
             "norm_obs", "learning_rate", "activation_fn", "bogus"]


def test_fuzzed_training_configs_load_or_give_a_clean_value_error(tmp_path):
    import yaml
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    scalars = st.one_of(st.none(), st.booleans(), st.integers(-(10**20), 10**20), st.floats(),
                        st.text(max_size=5))
    values = st.recursive(
        scalars,
        lambda inner: st.one_of(st.lists(inner, max_size=3),
                                st.dictionaries(st.sampled_from(_CFG_KEYS), inner, max_size=4)),
        max_leaves=10,
    )
    path = tmp_path / "config.yaml"
    outcomes = {"loaded": 0, "error": 0}

    @settings(max_examples=200, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.dictionaries(st.sampled_from(_CFG_KEYS), values, max_size=6),
           st.sampled_from([None, "ppo", "sac"]))
    def check(doc, algo):
        path.write_text(yaml.safe_dump(doc))
        try:
            load_config(algo, path)
            outcomes["loaded"] += 1
        except ValueError:
            outcomes["error"] += 1

    check()
    assert sum(outcomes.values()) >= 200 and outcomes["error"] > 0
