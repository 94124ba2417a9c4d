"""DAgger distillation: the config, the leading teacher, the student fit, the CLI run."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from controller.oracle import OracleController, WorldMirror
from env.brake_env import RadarBrakeEnv
from env.scenarios import get_scenario
from train import cli
from train.distill import (
    CONFIG_FILE,
    LeadTeacher,
    collect_episode,
    fit_student,
    load_distill_config,
    make_student,
)


def test_the_shipped_config_loads_and_keeps_held_out_families_out_of_training():
    cfg = load_distill_config()
    assert cfg.held_out_families and not set(cfg.held_out_families) & set(cfg.train_families)
    assert [cfg.beta(i) for i in range(3)] == [1.0, 0.5, 0.25]


@pytest.mark.parametrize("changes, match", [
    ({"held_out_families": ["CCRs"]}, "both trained on and held out"),
    ({"train_families": ["Nope"]}, "train_families"),
    ({"held_out_families": ["Nope"]}, "unknown family"),
    ({"teacher_lead_s": -0.1}, "teacher_lead_s"),
    ({"beta_decay": 1.5}, "beta_decay"),
    ({"train_families": "CCRs"}, "must be a list"),
])
def test_bad_config_values_name_the_field(changes, match):
    with pytest.raises(ValueError, match=match):
        load_distill_config(**changes)


def test_an_unknown_yaml_key_is_an_error_naming_it(tmp_path):
    data = yaml.safe_load(CONFIG_FILE.read_text())
    data["n_envs"] = 4
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="n_envs"):
        load_distill_config(path)


def onset_step(labels: np.ndarray) -> int:
    return int(np.argmax(labels > 0.0))


def test_the_teacher_brakes_its_lead_before_the_oracle_and_stops_in_the_window():
    sc = get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=5.0)
    lead_steps = 6
    teacher = LeadTeacher(lead_steps, margin_m=1.5)
    ep = collect_episode(sc, 0, teacher, None, 1.0, np.random.default_rng(0))
    assert not ep["collision"]
    # The oracle on the same run (it reads the same truth through the mirror).
    e = RadarBrakeEnv(scenario=sc)
    obs, info = e.reset(seed=0)
    oracle = OracleController()
    oracle.reset(sc.capability)
    mirror = WorldMirror(sc, e.dt)
    truth = mirror.reset(info)
    k = 0
    while oracle.act_with_truth(obs, truth)[0] <= 0.0:
        obs, _, term, trunc, info = e.step(np.array([-1.0], np.float32))
        assert not (term or trunc)
        truth = mirror.step(info)
        k += 1
    lead = k - onset_step(ep["label"])
    assert lead_steps <= lead <= lead_steps + 3  # plus the 1 m of extra margin at 14 m/s
    assert np.all(ep["label"][onset_step(ep["label"]):] > 0.0)  # latched to the stop


def test_the_student_learns_a_separable_brake_rule():
    cfg = load_distill_config(epochs=30, learning_rate=3e-3)
    import gymnasium as gym

    space = gym.spaces.Box(-100.0, 100.0, (3,), np.float32)
    act = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    student = make_student(cfg, space, act)
    rng = np.random.default_rng(1)
    obs = rng.normal(10.0, 5.0, (2000, 3)).astype(np.float32)
    label = np.where(obs[:, 1] > 12.0, 1.0, -1.0).astype(np.float32)
    fit_student(student, obs, label, cfg, np.random.default_rng(2))
    test = rng.normal(10.0, 5.0, (300, 3)).astype(np.float32)
    agree = np.mean([(student.act(o)[0] > 0.0) == (o[1] > 12.0) for o in test])
    assert agree > 0.95


def test_radarbrake_train_dagger_writes_a_policy_the_learned_controller_loads(tmp_path):
    from controller.learned import LearnedController

    data = yaml.safe_load(CONFIG_FILE.read_text())
    data.update(iterations=2, episodes_per_iteration=2, epochs=1, net_arch=[8, 8],
                train_families=["CCRs", "FA_parked_cars"])
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(data))
    out = tmp_path / "student"
    assert cli.main(["train", "--config", str(config), "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["format"] == "radarbrake-policy/1"
    assert meta["command"].startswith("radarbrake train --config")
    assert [h["beta"] for h in meta["history"]] == [1.0, 0.5]
    assert meta["held_out_families"] == data["held_out_families"]
    assert list((out / "tb").iterdir())  # TensorBoard events
    ctrl = LearnedController.load(out)
    obs, _ = RadarBrakeEnv(scenario="CCRs_50kph_100pct").reset(seed=0)
    a = ctrl.act(obs)
    assert a.shape == (1,) and -1.0 <= a[0] <= 1.0


@pytest.mark.parametrize("extra, word", [(["--resume", "somewhere"], "--resume"),
                                         (["--timesteps", "10"], "--timesteps")])
def test_dagger_refuses_resume_and_ppo_flags(extra, word, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "--algo", "dagger", *extra])
    assert exc.value.code == 2
    assert word in capsys.readouterr().err
