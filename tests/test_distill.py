"""DAgger distillation: the config, the comfort teacher, the training distribution,
the frame stack, the student fit, the CLI run."""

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
    ComfortTeacher,
    collect_episode,
    fit_student,
    load_distill_config,
    make_student,
)

#: The experiment with the car's own estimate of the road (not the shipped policy's config).
CAPABILITY_CONFIG = CONFIG_FILE.parent / "dagger_capability.yaml"


def test_the_shipped_config_loads_and_keeps_held_out_families_out_of_training():
    cfg = load_distill_config()
    assert cfg.held_out_families and not set(cfg.held_out_families) & set(cfg.train_families)
    assert [cfg.beta(i) for i in range(3)] == [1.0, 0.5, 0.25]
    capability = load_distill_config(CAPABILITY_CONFIG)
    # No probe: under the env's mapping (a share of the nominal limit) a light probe shows
    # no road, so the experiment's teacher no longer probes.
    assert capability.capability_input and capability.teacher_probe_fraction == 0.0
    assert capability.held_out_families == cfg.held_out_families


@pytest.mark.parametrize("changes, match", [
    ({"held_out_families": ["CCRs"]}, "both trained on and held out"),
    ({"train_families": ["Nope"]}, "train_families"),
    ({"held_out_families": ["Nope"]}, "unknown family"),
    ({"teacher_onset_fraction": 0.0}, "teacher_onset_fraction"),
    ({"fault_presets": ["nope"]}, "fault_presets"),
    ({"beta_decay": 1.5}, "beta_decay"),
    ({"train_families": "CCRs"}, "must be a list"),
    ({"capability_input": "yes"}, "capability_input must be true or false"),
    ({"confirmed_tracks_only": 1}, "confirmed_tracks_only must be true or false"),
    ({"teacher_probe_fraction": 1.5}, "teacher_probe_fraction"),
    ({"capability_input": False, "teacher_probe_fraction": 0.05}, "needs capability_input"),
    ({"collect_workers": 2}, "needs episode_seeds"),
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


def oracle_onset_step(sc) -> int:
    """The cycle at which the oracle starts braking on ``sc`` (seed 0)."""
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
    return k


def test_the_teacher_brakes_shortly_before_the_oracle_gently_and_stops_in_the_window():
    sc = get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=5.0)
    teacher = ComfortTeacher(target_gap_m=1.5, onset_fraction=0.5)
    ep = collect_episode(sc, 0, teacher, None, 1.0, np.random.default_rng(0))
    assert not ep["collision"] and ep["final_speed_mps"] == 0.0
    assert 1.0 <= ep["final_gap_m"] <= 2.5  # the 0.5-3 m success window
    lead_s = (oracle_onset_step(sc) - onset_step(ep["label"])) * 0.05
    # Half the limit instead of all of it: v / 2 (1 / (g / 2) - 1 / g) = 0.7 s earlier at 14 m/s
    assert 0.4 <= lead_s <= 1.1
    braking = ep["label"][onset_step(ep["label"]):]
    assert np.all(braking > 0.0) and braking.max() < 0.6  # never the full brake on a dry road


def test_the_teachers_onset_is_blind_to_the_road_but_its_braking_is_not():
    # The action is a share of the nominal limit: on mu 0.55 (5.4 m/s^2) the road gives
    # the 5.1 m/s^2 the dry-road stop asks for, so the episode is the dry one; on mu 0.45
    # (4.4 m/s^2) the demand saturates and the teacher asks for more. (Under the old
    # mapping, a share of the road's limit, mu 0.55 already showed a larger share.)
    scenarios = [get_scenario("CCRs", ego_speed_kph=60.0, start_ttc_s=5.0, mu=mu)
                 for mu in (1.0, 0.55, 0.45)]
    dry, damp, wet = (collect_episode(sc, 0, ComfortTeacher(onset_fraction=0.5), None, 1.0,
                                      np.random.default_rng(0)) for sc in scenarios)
    np.testing.assert_array_equal(damp["label"], dry["label"])
    assert onset_step(dry["label"]) == onset_step(wet["label"])
    assert wet["label"].max() > dry["label"].max() + 0.2  # more demand where less grip
    assert not wet["collision"] and 0.5 <= wet["final_gap_m"] <= 3.0


def test_the_teacher_never_brakes_in_a_scene_without_a_threat():
    sc = get_scenario("FA_adjacent_stopped_80kph")
    ep = collect_episode(sc, 0, ComfortTeacher(), None, 1.0, np.random.default_rng(0))
    assert np.all(ep["label"] <= 0.0)


def test_the_training_distribution_draws_the_traffic_families_and_radar_faults():
    from env.scenarios import EXTRA_RANDOM_FAMILIES, random_scenario

    rng = np.random.default_rng(0)
    draws = [random_scenario(rng, EXTRA_RANDOM_FAMILIES, ("dropout30", "blockage12"), 0.5)
             for _ in range(120)]
    assert {d.family for d in draws} == set(EXTRA_RANDOM_FAMILIES)
    faulty = [d for d in draws if d.radar_faults is not None]
    assert 0.3 < len(faulty) / len(draws) < 0.7
    assert {d.name.rsplit(":", 1)[1] for d in faulty} == {"dropout30", "blockage12"}
    with pytest.raises(ValueError, match="unknown radar fault preset"):
        random_scenario(rng, ["CCRs"], ("nope",), 0.5)


def test_the_student_learns_a_separable_brake_rule():
    cfg = load_distill_config(epochs=30, learning_rate=3e-3, frame_lags=[0], capability_input=False,
                              teacher_probe_fraction=0.0)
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


def test_the_frame_stack_repeats_the_first_frame_then_lags_by_cycles():
    from controller.learned import FrameStack

    stack = FrameStack((0, 2))
    first = stack.push(np.array([1.0, 10.0]))
    np.testing.assert_array_equal(first, [1.0, 10.0, 1.0, 10.0])
    stack.push(np.array([2.0, 20.0]))
    np.testing.assert_array_equal(stack.push(np.array([3.0, 30.0])), [3.0, 30.0, 1.0, 10.0])
    np.testing.assert_array_equal(stack.push(np.array([4.0, 40.0])), [4.0, 40.0, 2.0, 20.0])
    stack.reset()
    np.testing.assert_array_equal(stack.push(np.array([5.0, 50.0])), [5.0, 50.0, 5.0, 50.0])
    for bad in ((), (1,), (0, 3, 3)):
        with pytest.raises(ValueError, match="lags"):
            FrameStack(bad)


def test_radarbrake_train_dagger_writes_a_policy_the_learned_controller_loads(tmp_path):
    from controller.learned import LearnedController, confirmed_tracks

    data = yaml.safe_load(CAPABILITY_CONFIG.read_text())
    data.update(iterations=2, episodes_per_iteration=2, epochs=1, net_arch=[8, 8],
                train_families=["CCRs", "FA_parked_cars"], frame_lags=[0, 3],
                action_feedback=True)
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
    assert meta["frame_lags"] == [0, 3] and meta["action_feedback"] is True
    assert meta["capability_input"] is True and meta["confirmed_tracks_only"] is True
    ctrl = LearnedController.load(out)
    assert ctrl.frames.lags == (0, 3) and ctrl.action_feedback
    assert ctrl.brake_estimate is not None and ctrl.confirmed_only
    env = RadarBrakeEnv(scenario="CCRs_50kph_100pct")
    obs, _ = env.reset(seed=0)
    ctrl.reset(env.scenario.capability)
    a = ctrl.act(obs)
    assert a.shape == (1,) and -1.0 <= a[0] <= 1.0
    # The controller acts on the input the student was trained on: two frames, each the
    # observation (confirmed tracks only) and the previous brake share (none before the
    # first cycle), then the brake-limit estimate (the nominal limit, not yet measured).
    frame = np.append(confirmed_tracks(obs), np.float32(0.0))
    student_input = np.concatenate([frame, frame, [1.0, 0.0]]).astype(np.float32)
    expected = ctrl.model.predict(ctrl.normalize(student_input), deterministic=True)[0]
    np.testing.assert_allclose(a, np.clip(expected, -1.0, 1.0))


@pytest.mark.parametrize("extra, word", [(["--resume", "somewhere"], "--resume"),
                                         (["--timesteps", "10"], "--timesteps")])
def test_dagger_refuses_resume_and_ppo_flags(extra, word, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "--algo", "dagger", *extra])
    assert exc.value.code == 2
    assert word in capsys.readouterr().err


def test_a_run_is_the_same_collected_in_worker_processes_or_in_this_one(tmp_path):
    # Each episode brings its own seeds and the student's weights, so the pool's order of
    # work cannot change the run.
    data = yaml.safe_load(CAPABILITY_CONFIG.read_text())
    data.update(iterations=2, episodes_per_iteration=3, epochs=1, net_arch=[8, 8],
                train_families=["CCRs"], fault_prob=0.0)
    assert data["episode_seeds"] is True
    outs = []
    for workers in (1, 2):
        config = tmp_path / f"w{workers}.yaml"
        config.write_text(yaml.safe_dump(dict(data, collect_workers=workers)))
        outs.append(tmp_path / f"student{workers}")
        assert cli.main(["train", "--config", str(config), "--out", str(outs[-1]),
                         "--no-progress"]) == 0
    for name in ("policy.pt", "vecnormalize.json"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
