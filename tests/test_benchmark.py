"""Benchmark tables and plots from records (the env-driven runner is tested with the env)."""

from __future__ import annotations

import pytest

from train.benchmark import (
    _grid_points,
    _points,
    load_records,
    markdown_table,
    paired_against,
    summarize,
    write_outputs,
)
from train.scoring import (
    FALSE_ACTIVATION_DECEL_MPS2,
    RECORD_FIELDS,
    compare_with_oracle,
    wilson_interval,
)


def _rec(
    scenario,
    controller,
    seed,
    collided=False,
    impact=0.0,
    threat=True,
    decel=8.0,
    jerk=20.0,
    onset=1.5,
    family="CCRs",
    speed=50.0,
    suite="euroncap",
):
    r = {
        "scenario": scenario,
        "controller": controller,
        "collided": collided,
        "impact_speed_kph": impact,
        "min_ttc_s": 0.5,
        "min_gap_m": 0.0 if collided else 1.0,
        "warning_ttc_s": onset + 0.5,
        "brake_onset_ttc_s": onset,
        "max_decel_mps2": decel,
        "max_jerk_mps3": jerk,
        "false_activation": (not threat) and decel >= FALSE_ACTIVATION_DECEL_MPS2,
        "brake_onset_time_s": 4.0 - onset,
        "onset_vs_oracle_s": None,
        "stop_gap_m": None if collided else 1.0,
        "speed_loss_kph": 0.0 if threat else decel,
        "mean_decel_mps2": decel / 2,
        "mean_jerk_mps3": jerk / 2,
        "nuisance_braking": None,
        "unavoidable": False,
        "decel_1mps2_time_s": 4.0 - onset + 0.2,
        "suite": suite,
        "seed": seed,
        "radar": "fmcw_dbf",
        "family": family,
        "variant": scenario.replace(f"_{speed:g}kph", ""),
        "ego_speed_kph": speed,
        "target_speed_kph": 0.0,
        "threat_expected": threat,
    }
    r.update(_points(r))
    return r


@pytest.fixture
def records():
    out = []
    for seed in (0, 1):
        out += [
            _rec("CCRs_50kph_100pct", "ttc", seed, decel=5.3, jerk=10.0, onset=3.7),
            _rec("CCRs_50kph_100pct", "oracle", seed, decel=9.8, jerk=26.0, onset=1.1),
            _rec(
                "CCRs_80kph_100pct",
                "ttc",
                seed,
                collided=seed == 1,
                impact=20.0,
                onset=3.9,
                speed=80.0,
            ),
            _rec("CCRs_80kph_100pct", "oracle", seed, speed=80.0, onset=1.5),
            _rec(
                "FA_parked_cars_80kph",
                "ttc",
                seed,
                threat=False,
                decel=3.0 * seed,
                family="FA_parked_cars",
                speed=80.0,
                suite="false_activation",
            ),
            _rec(
                "FA_parked_cars_80kph",
                "oracle",
                seed,
                threat=False,
                decel=0.0,
                family="FA_parked_cars",
                speed=80.0,
                suite="false_activation",
            ),
        ]
    return compare_with_oracle(out)


def test_points_follow_the_scoring_rules():
    assert _points(_rec("CCRs_50kph", "x", 0, collided=True, impact=10.0))["ncap_points"] == 0.75
    assert _points(_rec("FA", "x", 0, threat=False, family="FA_parked_cars"))["ncap_points"] is None
    assert _grid_points({"collided": True, "impact_speed_kph": 4.0, "ego_speed_kph": 50.0}) == 0.75
    assert _grid_points({"collided": True, "impact_speed_kph": 45.0, "ego_speed_kph": 50.0}) == 0.0


def test_summary_rates_intervals_and_points(records):
    rows = {(r["suite"], r["controller"]): r for r in summarize(records)}
    ttc = rows[("euroncap", "ttc")]
    assert ttc["threat_runs"] == 4 and ttc["collisions"] == 1
    assert ttc["collision_ci"] == pytest.approx(wilson_interval(1, 4))
    assert ttc["mean_impact_kph"] == 20.0
    # 20 km/h into a stopped car at 80 km/h is a quarter of the test speed: 0.75 points.
    assert ttc["ncap_points"] == pytest.approx(3.75) and ttc["ncap_max"] == 4
    fa = rows[("false_activation", "ttc")]
    assert fa["false_activations"] == 1 and fa["benign_runs"] == 2
    assert rows[("false_activation", "oracle")]["false_activations"] == 0
    assert rows[("all", "ttc")]["runs"] == 6
    assert ttc["median_onset_ttc_s"] == pytest.approx(3.8)


def test_paired_comparison_uses_only_runs_both_avoid(records):
    (oracle,) = paired_against(records, reference="ttc")
    assert oracle["controller"] == "oracle" and oracle["both_avoid"] == 3
    assert oracle["reference_peak_decel_mps2"] == pytest.approx((5.3 + 5.3 + 8.0) / 3)


def test_outputs_are_written_and_the_json_matches_the_schema(records, tmp_path):
    traces = {
        c: {
            "time_s": [0.0, 0.05, 0.1],
            "gap_m": [10.0, 9.0, float("inf")],
            "ego_speed_mps": [13.9, 13.5, 13.0],
            "decel_mps2": [0.0, 4.0, 8.0],
            "brake_demand_mps2": [0.0, 9.8, 9.8],
        }
        for c in ("ttc", "oracle")
    }
    meta = {
        "suite": "all",
        "radar": "fmcw_dbf",
        "seeds": [0, 1],
        "episodes": len(records),
        "showcase": "CCRs_50kph_100pct",
    }
    paths = write_outputs(records, traces, tmp_path, meta)
    back = load_records(paths["json"])
    assert back == records
    assert all(set(RECORD_FIELDS) <= set(r) for r in back)
    md = paths["md"].read_text()
    assert "| euroncap | ttc | " in md and "| 1/4 = 25% [" in md
    # The TTC AEB braked 2.6 s before the oracle in every CCRs run: nuisance, 4 of 4.
    assert "| 4/4 = 100% [" in md
    assert "## Per-seed outcomes where the seeds disagree" in md
    assert "| CCRs_80kph_100pct | ttc | nuisance | hit 20 |" in md
    assert "| FA_parked_cars_80kph | ttc | ok | FA 3.0 |" in md
    assert "runs both avoid" in md
    for key in ("grid", "series", "bars"):
        assert paths[key].stat().st_size > 5000
    assert markdown_table(records, meta) == md


def test_a_kill_while_plotting_leaves_the_old_json_and_table(records, tmp_path, monkeypatch):
    import train.benchmark as tb

    meta = {"suite": "all", "radar": "fmcw_dbf", "seeds": [0, 1], "episodes": 12}
    old = write_outputs(records[:6], {}, tmp_path, {**meta, "episodes": 6})
    old_json, old_md = old["json"].read_text(), old["md"].read_text()

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(tb, "plot_metric_bars", killed)  # dies after the outcome grid
    with pytest.raises(KeyboardInterrupt):
        write_outputs(records, {}, tmp_path, meta)
    # The JSON is written last: a new benchmark.json never sits beside old plots.
    assert old["json"].read_text() == old_json and old["md"].read_text() == old_md
    assert not list(tmp_path.glob("*.tmp*")) and not list(tmp_path.glob(".*"))


def test_out_that_is_a_file_fails_before_any_episode(tmp_path, monkeypatch, capsys):
    import train.benchmark as tb
    from train import cli

    def no_episode(job):
        raise AssertionError("an episode ran")

    monkeypatch.setattr(tb, "run_episode", no_episode)
    target = tmp_path / "benchmark.json"
    target.write_text("[]")
    with pytest.raises(ValueError, match="not a directory"):
        tb.run_benchmark("CCRs_30kph_100pct", ["ttc"], seeds=1, out_dir=target, n_workers=1)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["benchmark", "--suite", "CCRs_30kph_100pct", "--out", str(target)])
    assert exit_info.value.code == 1  # one line on stderr, no traceback
    assert "not a directory" in capsys.readouterr().err
    with pytest.raises(ValueError, match="backend"):
        tb.run_benchmark("CCRs_30kph_100pct", ["ttc"], backend="threads")


def test_workers_from_a_script_read_from_stdin_do_not_hang(tmp_path):
    # Spawned workers re-import __main__; "<stdin>" cannot be, and a pool of workers
    # that die at start waited for ever. The runner falls back to this process.
    import subprocess
    import sys

    script = (
        "import warnings\n"
        "from train.benchmark import run_benchmark\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    rs = run_benchmark('CCRs_20kph_100pct', ['ttc'], seeds=2, n_workers=2,\n"
        "                       progress=False)\n"
        "print(len(rs), any('stdin' in str(x.message) for x in w))\n"
    )
    out = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True,
                         timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2", "True"]


@pytest.mark.slow
def test_ray_backend_gives_the_process_backends_records():
    ray = pytest.importorskip("ray")
    from train.benchmark import run_benchmark

    args = dict(suite="CCRs_30kph_100pct,CutOut_50kph", controllers=["ttc", "oracle"],
                seeds=[1], progress=False)
    local = run_benchmark(**args, n_workers=1)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = run_benchmark(**args, backend="ray")
        assert ray.is_initialized()  # a Ray the caller started stays up
    finally:
        ray.shutdown()
    assert remote == local


def test_cli_takes_the_backend_and_the_ray_address_and_defaults_to_three_seeds():
    from train import cli

    args = cli.build_parser("benchmark").parse_args(
        ["benchmark", "--backend", "ray", "--ray-address", "ray://head:10001"])
    assert (args.backend, args.ray_address, args.seeds) == ("ray", "ray://head:10001", 3)
    with pytest.raises(SystemExit):
        cli.build_parser("benchmark").parse_args(["benchmark", "--backend", "threads"])


def test_fault_conditions_run_over_the_grid_and_are_scored_apart(tmp_path):
    import train.benchmark as tb
    from radar import RadarFaults

    records = tb.run_benchmark("CCRs_30kph_100pct", ["ttc", "oracle"], seeds=1, n_workers=1,
                               progress=False, faults="none,dropout30")
    assert [(r["faults"], r["controller"]) for r in records] == [
        ("none", "ttc"), ("none", "oracle"), ("dropout30", "ttc"), ("dropout30", "oracle")]
    # The oracle reads truth, so the radar's faults leave its run unchanged.
    assert records[1]["min_gap_m"] == records[3]["min_gap_m"]
    rows = {(r["suite"], r["controller"]) for r in tb.summarize(records)}
    assert any(s.endswith("[dropout30]") and c == "ttc" for s, c in rows)
    with pytest.raises(ValueError, match="unknown radar fault preset 'mud'"):
        tb.run_benchmark("CCRs_30kph_100pct", ["ttc"], seeds=1, n_workers=1, faults="mud")
    custom = tb.resolve_faults([RadarFaults(blockage_db=6.0), "none"])
    assert [n for n, _ in custom] == ["custom0", "none"]


def test_radar_overrides_reach_the_env_and_fail_fast():
    import train.benchmark as tb

    with pytest.raises(ValueError, match="radar_overrides"):
        tb.run_benchmark("CCRs_30kph_100pct", ["ttc"], seeds=1, n_workers=1,
                         radar_overrides={"no_such_field": 1})
    with pytest.raises(ValueError, match="interference_mitigation"):
        tb.run_benchmark("CCRs_30kph_100pct", ["ttc"], seeds=1, n_workers=1,
                         radar_overrides={"interference_mitigation": "clip"})
    recs = tb.run_benchmark("CCRs_30kph_100pct", ["ttc"], seeds=1, n_workers=1, progress=False,
                            faults="interferer1",
                            radar_overrides={"interference_mitigation": "zero"})
    assert recs[0]["faults"] == "interferer1" and not recs[0]["collided"]


def test_paired_onset_is_the_summary_onset_on_the_runs_both_avoid():
    """One sign everywhere: seconds, negative = braked before the oracle; a run the
    controller or the reference collides in does not count."""

    def rec(ctrl, scenario, onset, collided=False):
        return {"scenario": scenario, "seed": 0, "controller": ctrl, "threat_expected": True,
                "collided": collided, "max_decel_mps2": 5.0, "max_jerk_mps3": 10.0,
                "onset_vs_oracle_s": onset}

    records = [rec("ttc", "a", -2.0), rec("ttc", "b", -1.0), rec("ttc", "c", -3.0, True),
               rec("rule", "a", -0.5), rec("rule", "b", -1.5), rec("rule", "c", 4.0),
               rec("oracle", "a", 0.0), rec("oracle", "b", 0.0), rec("oracle", "c", 0.0)]
    rows = {r["controller"]: r for r in paired_against(records, reference="ttc")}
    assert rows["rule"]["both_avoid"] == 2
    assert rows["rule"]["onset_minus_oracle_s"] == pytest.approx(-1.0)  # not +4 from "c"


def test_benchmarks_command_passes_seed_and_refuses_it_for_unseeded(tmp_path, monkeypatch):
    import benchmarks.__main__ as bench_main
    import benchmarks.radar_traffic as rt

    seen = {}
    monkeypatch.setattr(rt, "run", lambda quick=False, seed=0, out_dir=None: seen.update(
        quick=quick, seed=seed) or {"ok": 1})
    assert bench_main.main(["radar_traffic", "--seed", "3", "--quick", "--out",
                            str(tmp_path)]) == 0
    assert seen == {"quick": True, "seed": 3}
    with pytest.raises(SystemExit):
        bench_main.main(["tracker_cost", "--seed", "3", "--out", str(tmp_path)])
