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
    assert latest_checkpoint(out)[2] == 512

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
    with pytest.raises(ValueError, match="no checkpoint"):
        train(tiny_config(), tmp_path / "empty", resume=True, progress_bar=False)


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
