"""Every expected failure at the command line is one clean line: exit 2 for usage, 1 otherwise.

The named cases come from the robustness issue; the fuzz throws >= 1,000
generated argument lists at the parser and the validation layers, with the
long-running work (training, episodes, plotting) replaced by stubs.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from train import cli

ROOT = Path(__file__).resolve().parents[1]
SAC_CONFIG = str(ROOT / "train" / "configs" / "sac.yaml")
SHIPPED_MODELS = str(ROOT / "train" / "models")
PPO_CONFIG = str(ROOT / "train" / "configs" / "ppo.yaml")


def _tiny_config_dict() -> dict:
    from train.train import TrainConfig

    cfg = dataclasses.asdict(TrainConfig(
        timesteps=128, n_envs=2, seed=1, eval_scenarios=("CCRs_30kph_100pct",),
        eval_freq=10**6, checkpoint_freq=64, policy_kwargs={"net_arch": [8]},
        hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    ))
    cfg["eval_scenarios"] = list(cfg["eval_scenarios"])
    return cfg


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Inputs a new user might pass: good, malformed, missing, garbage."""
    d = tmp_path_factory.mktemp("inputs")
    f = {"dir": d}
    f["file"] = d / "a_file.txt"
    f["file"].write_text("not a directory")
    f["under_file"] = f["file"] / "out"
    f["unwritable"] = Path("/proc/radarbrake-cannot-write-here")
    f["missing"] = d / "missing.yaml"
    f["malformed"] = d / "malformed.yaml"
    f["malformed"].write_text("algo: ppo\ntimesteps: [1, 2\n")
    f["duplicate"] = d / "duplicate.yaml"
    f["duplicate"].write_text("algo: ppo\ntimesteps: 1000\ntimesteps: 2000\n")
    f["env5"] = d / "env5.yaml"
    f["env5"].write_text("algo: ppo\nenv_kwargs: 5\n")
    f["unknown_hp"] = d / "unknown_hp.yaml"
    f["unknown_hp"].write_text("algo: ppo\nhyperparams: {n_steps: 64, learning_rat: 0.1}\n")
    f["binary"] = d / "binary.yaml"
    f["binary"].write_bytes(b"\xff\xfe\x00\x01")
    f["list"] = d / "list.yaml"
    f["list"].write_text("- 1\n- 2\n")
    f["tiny"] = d / "tiny.yaml"
    f["tiny"].write_text(yaml.safe_dump(_tiny_config_dict()))
    f["garbage_pkl"] = d / "garbage.pkl"
    f["garbage_pkl"].write_bytes(b"\x80\x04garbage")
    f["garbage_dir"] = d / "garbage_model"
    f["garbage_dir"].mkdir()
    (f["garbage_dir"] / "metadata.json").write_text('{"format": "radarbrake-policy/1"}')
    (f["garbage_dir"] / "policy.pt").write_bytes(b"PK\x03\x04junk")
    f["pickled_dir"] = d / "pickled_model"
    f["pickled_dir"].mkdir()
    (f["pickled_dir"] / "policy.zip").write_bytes(b"PK\x03\x04junk")
    (f["pickled_dir"] / "vecnormalize.pkl").write_bytes(b"\x80\x04junk")
    f["nonempty"] = d / "nonempty"
    f["nonempty"].mkdir()
    (f["nonempty"] / "old.txt").write_text("old run")
    f["not_a_run"] = d / "not_a_run"
    f["not_a_run"].mkdir()
    f["run"] = d / "run"  # a run directory with run.json and one checkpoint, no training
    _fake_run(f["run"])
    return f


def _fake_run(out: Path) -> None:
    from train.train import TrainConfig, make_vec_env, save_checkpoint

    out.mkdir()
    cfg = _tiny_config_dict()
    (out / "run.json").write_text(json.dumps({"status": "running", "config": cfg}))
    config = TrainConfig(**cfg)
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_vec_env(config))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, policy_kwargs={"net_arch": [8]})
    save_checkpoint(out, model, venv, "ppo")
    venv.close()


@pytest.fixture
def stubs(monkeypatch, tmp_path):
    """Replace the long-running work with stubs that record that they ran; work in a
    scratch directory, since default and fuzzed relative --out paths get created."""
    monkeypatch.chdir(tmp_path)
    import train.benchmark as benchmark
    import train.convert_cmd as convert_cmd  # noqa: F401
    import train.policy_export as policy_export
    import train.radar_demo as radar_demo
    import train.train as train_mod

    ran: list[str] = []

    def fake_training(config, out, run_info, ckpt, **kw):
        ran.append("train")
        return out / "metadata.json"

    def fake_benchmark(*a, out_dir, **kw):
        ran.append("benchmark")
        Path(out_dir, "benchmark.md").write_text("| controller |\n")
        return []

    monkeypatch.setattr(train_mod, "run_training", fake_training)
    monkeypatch.setattr(benchmark, "run_benchmark", fake_benchmark)
    monkeypatch.setattr(radar_demo, "run", lambda args: ran.append("radar") or 0)
    monkeypatch.setattr(policy_export, "convert_pickled",
                        lambda *a, **k: ran.append("convert") or Path("x"))
    return ran


def _run(argv, capsys):
    """(exit code, stderr) of one command; any exception other than SystemExit fails."""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err


# --------------------------------------------------------------------------- named cases


def _named_cases(f):
    under, unw = f["under_file"], f["unwritable"]
    cases = [
        # (argv, expected exit code, text the message must contain)
        (["benchmark", "--out", f["file"]], 1, "not a directory"),
        (["radar", "--seed", "-1", "--out", f["dir"] / "r"], 2, "integer >= 0"),
        (["train", "--timesteps", "1e400"], 2, "positive integer"),
        (["train", "--timesteps", "nan"], 2, "positive integer"),
        (["train", "--config", f["malformed"], "--out", f["dir"] / "t1"], 1, "malformed YAML"),
        (["train", "--config", f["duplicate"], "--out", f["dir"] / "t2"], 1, "duplicate key"),
        (["train", "--config", f["binary"], "--out", f["dir"] / "t3"], 1, "error"),
        (["train", "--config", f["list"], "--out", f["dir"] / "t4"], 1, "mapping"),
        (["train", "--config", f["env5"], "--out", f["dir"] / "t5"], 1, "env_kwargs"),
        (["train", "--config", f["unknown_hp"], "--out", f["dir"] / "t6"], 1, "learning_rat"),
        (["train", "--config", f["missing"], "--out", f["dir"] / "t7"], 1, "does not exist"),
        (["train", "--algo", "ppo", "--config", SAC_CONFIG, "--out", f["dir"] / "t8"], 2,
         "contradicts"),
        (["train", "--resume", f["file"]], 1, "not a training run directory"),
        (["train", "--resume", f["missing"]], 1, "does not exist"),
        (["train", "--resume", f["not_a_run"]], 1, "no run.json"),
        (["train", "--resume", f["run"], "--config", PPO_CONFIG], 2, "cannot change"),
        (["train", "--resume", f["run"], "--out", f["dir"] / "x"], 2, "drop --out"),
        (["train", "--out", f["nonempty"]], 1, "not empty"),
        (["benchmark", "--model", f["garbage_pkl"], "--out", f["dir"] / "b1"], 1,
         "pickled SB3 model"),
        (["benchmark", "--model", f["garbage_dir"], "--out", f["dir"] / "b2"], 1, "garbage_model"),
        (["benchmark", "--model", f["pickled_dir"], "--out", f["dir"] / "b3"], 1, "trust-pickle"),
        (["benchmark", "--model", f["missing"], "--out", f["dir"] / "b4"], 1, "does not exist"),
        (["benchmark", "--seeds", "1e400"], 2, "positive integer"),
        (["demo", "--workers", "0"], 2, "positive integer"),
        (["demo", "--workers", "two"], 2, "positive integer"),
        (["convert-policy", f["pickled_dir"], "--out", f["dir"] / "c1"], 2, "--trust-pickle"),
        (["convert-policy", f["missing"], "--out", f["dir"] / "c2", "--trust-pickle"], 1,
         "does not exist"),
    ]
    for command in (["radar"], ["train"], ["benchmark"], ["baseline"], ["demo"],
                    ["convert-policy", f["pickled_dir"], "--trust-pickle"]):
        for bad in (under, unw, f["file"]):
            cases.append(([*command, "--out", bad], 1, "--out"))
    return cases


def test_the_issue_cases_are_each_one_clean_line_with_the_right_exit_code(files, stubs, capsys):
    failures = []
    cases = _named_cases(files)
    for argv, want, text in cases:
        code, err = _run(argv, capsys)
        last = err.strip().splitlines()[-1] if err.strip() else ""
        ok = code == want and text in last and last.startswith("radarbrake")
        ok = ok and len(err.strip().splitlines()) == 1  # one line, usage errors included
        if not ok:
            failures.append((argv, code, err))
    assert not failures, failures
    assert stubs == []  # no case reached the long-running work
    assert len(cases) >= 40


def test_valid_commands_reach_the_work_and_return_zero(files, stubs, capsys):
    d = files["dir"]
    for argv in (
        ["radar", "--out", d / "ok_radar", "--seed", "3"],
        ["train", "--config", files["tiny"], "--out", d / "ok_train", "--no-progress"],
        ["train", "--resume", files["run"], "--timesteps", "256", "--no-progress"],
        ["benchmark", "--suite", "CCRs_30kph_100pct", "--out", d / "ok_bench", "--no-progress"],
        ["benchmark", "--model", SHIPPED_MODELS, "--out", d / "ok_model", "--no-progress"],
    ):
        code, err = _run(argv, capsys)
        assert code == 0, (argv, err)
    assert stubs == ["radar", "train", "train", "benchmark", "benchmark"]


# --------------------------------------------------------------------------- the fuzz

_VALUES = [
    "-1", "0", "1", "2", "8e5", "1e400", "-1e400", "nan", "inf", "1.5", "abc", "", "0x10",
    "99999999999999999999999", "--", "-", " 3", "ppo", "sac", "dqn", "all", "euroncap",
    "CCRs_30kph_100pct,nonsense", "stopping_distance", "learned,oracle", "magic", "fmcw_dbf",
    "lidar", "mfcw",
]
_FILE_KEYS = ["file", "under_file", "unwritable", "missing", "malformed", "duplicate", "env5",
              "unknown_hp", "binary", "list", "tiny", "garbage_pkl", "garbage_dir", "pickled_dir",
              "nonempty", "not_a_run", "run", "dir"]
_FLAGS = {
    "radar": ["--out", "--seed"],
    "train": ["--algo", "--config", "--timesteps", "--n-envs", "--seed", "--out", "--resume",
              "--force", "--no-progress"],
    "benchmark": ["--suite", "--controllers", "--radar", "--seeds", "--workers", "--model",
                  "--out", "--no-progress", "--trust-pickle"],
    "baseline": ["--suite", "--controllers", "--radar", "--seeds", "--workers", "--model",
                 "--out", "--no-progress", "--trust-pickle"],
    "demo": ["--out", "--workers", "--suite", "--no-progress"],
    "convert-policy": ["--out", "--trust-pickle", "--algo"],
}
_SWITCHES = {"--force", "--no-progress", "--trust-pickle"}
#: Free text, kept relative (the test runs in a scratch directory): no absolute or parent paths.
_TEXT = st.text(max_size=6).filter(lambda t: not t.startswith(("/", "~")) and ".." not in t)


@st.composite
def _argv(draw, files):
    command = draw(st.sampled_from([*_FLAGS, "fly", "--help-me"]))
    argv = [command]
    if command == "convert-policy" and draw(st.booleans()):
        argv.append(str(files[draw(st.sampled_from(_FILE_KEYS))]))
    for _ in range(draw(st.integers(0, 5))):
        flag = draw(st.sampled_from(_FLAGS.get(command, ["--out"]) + ["--bogus"]))
        argv.append(flag)
        if flag in _SWITCHES:
            continue
        if draw(st.booleans()):
            argv.append(str(files[draw(st.sampled_from(_FILE_KEYS))]))
        elif draw(st.integers(0, 9)) > 0:
            argv.append(draw(st.sampled_from(_VALUES) | _TEXT))
    return argv


def test_fuzzed_argument_lists_never_give_a_traceback(files, stubs, capsys):
    import train.train as train_mod

    codes: dict[int, int] = {}
    fresh = iter(range(10**6))

    @settings(max_examples=1000, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(argv=_argv(files))
    def check(argv):
        # A fresh output directory for arguments that would start a new run.
        argv = [a if a != str(files["dir"]) else str(files["dir"] / f"fz{next(fresh)}")
                for a in argv]
        code, err = _run(argv, capsys)
        assert code in (0, 1, 2), (argv, code, err)
        if code:
            # One line (an echoed argument's own newlines are folded into it).
            lines = err.strip().split("\n")
            assert len(lines) == 1 and lines[0].startswith("radarbrake"), (argv, err)
            assert "error:" in lines[0], (argv, err)
        codes[code] = codes.get(code, 0) + 1

    check()
    assert sum(codes.values()) >= 1000 and set(codes) >= {1, 2}
    assert train_mod.run_training is not None
