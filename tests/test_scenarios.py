"""The scenario library: protocol contents, truth labels, validation, YAML, randomisation."""

import math

import numpy as np
import pytest

from env.scenarios import (
    FAMILIES,
    RANDOM_FAMILIES,
    Scenario,
    dump_scenarios,
    get_scenario,
    load_scenarios,
    random_scenario,
    scenario_names,
    scenarios_for,
    suite,
    with_ego_speed,
)
from env.traffic import G, Traffic, car, kph_to_mps

DT = 0.05


def no_brake_contact_time(sc: Scenario) -> float | None:
    """Truth-only run with the ego holding its speed: when does it first touch anything?"""
    tr = Traffic(sc.agents)
    v = sc.ego_speed_mps
    for k in range(1, int(math.ceil(sc.duration_s / DT)) + 1):
        tr.step(DT, v * (k - 1) * DT, v)
        if tr.contacts(v * k * DT, sc.ego_length_m, sc.ego_width_m):
            return k * DT
    return None


def by_family(scenarios, family):
    return [s for s in scenarios if s.family == family]


def test_euroncap_suite_follows_the_protocol():
    s = suite("euroncap")
    ccrs = by_family(s, "CCRs")
    assert sorted({x.ego_speed_kph for x in ccrs}) == list(range(10, 85, 5))
    assert {x.params_dict["overlap_pct"] for x in ccrs} == {-75.0, -50.0, 50.0, 75.0, 100.0}
    assert len(ccrs) == 75
    x = get_scenario("CCRs_50kph_75pct")
    (target,) = x.agents
    assert target.x_m == pytest.approx(kph_to_mps(50) * 4.0) and target.speed_mps == 0.0
    assert target.y_m == pytest.approx(0.25 * x.ego_width_m)
    (right,) = get_scenario("CCRs_50kph_-50pct").agents
    assert right.y_m == pytest.approx(-0.5 * x.ego_width_m)  # negative overlap: to the right
    ccrm = by_family(s, "CCRm")
    assert sorted({x.ego_speed_kph for x in ccrm}) == list(range(30, 85, 5))
    assert {x.params_dict["overlap_pct"] for x in ccrm} == {-75.0, -50.0, 50.0, 75.0, 100.0}
    for x in ccrm:
        (target,) = x.agents
        assert target.speed_mps == pytest.approx(kph_to_mps(20))
        assert target.x_m == pytest.approx((x.ego_speed_mps - kph_to_mps(20)) * 4.0)  # TTC 4 s
        assert x.end_when_slower_than_lead
    assert get_scenario("CCRm_60kph").params_dict["overlap_pct"] == 100.0  # name unchanged
    assert get_scenario("CCRm_60kph_-50pct").agents[0].y_m == pytest.approx(-0.9)
    ccrb = by_family(s, "CCRb")
    assert {(x.params_dict["gap_m"], x.params_dict["decel_mps2"]) for x in ccrb} == {
        (12.0, 2.0), (12.0, 6.0), (40.0, 2.0), (40.0, 6.0)}
    assert len(ccrb) == 4 * 5
    for x in ccrb:
        (target,) = x.agents
        assert x.ego_speed_kph == 50.0 and target.speed_mps == pytest.approx(kph_to_mps(50))
        assert target.behaviour.decel_mps2 == x.params_dict["decel_mps2"]
    assert len(s) == 75 + 55 + 20


def test_euroncap_2026_high_speed_range():
    s = suite("euroncap_2026")
    ccrm = by_family(s, "CCRm")
    assert max(x.ego_speed_kph for x in ccrm) == 130.0
    assert {x.params_dict["target_speed_kph"] for x in ccrm} == {20.0, 70.0}
    ccrb = by_family(s, "CCRb_headway")
    assert sorted(x.ego_speed_kph for x in ccrb) == list(range(30, 140, 10))
    for x in ccrb:
        (lead,) = x.agents
        assert lead.x_m == pytest.approx(x.ego_speed_mps * 1.0)  # 1 s headway
        assert lead.behaviour.decel_mps2 == 4.0 and lead.speed_mps == x.ego_speed_mps


def test_fmvss127_suite():
    s = suite("fmvss127")
    assert [x.ego_speed_kph for x in by_family(s, "FMVSS127_stopped")] == list(range(10, 110, 10))
    assert [x.ego_speed_kph for x in by_family(s, "FMVSS127_slower")] == list(range(40, 110, 10))
    braking = by_family(s, "FMVSS127_braking")
    assert len(braking) == 12
    for x in braking:
        (lead,) = x.agents
        assert x.ego_speed_kph in (50.0, 80.0, 100.0) and lead.x_m in (12.0, 40.0)
        assert lead.behaviour.decel_mps2 / G in (pytest.approx(0.3), pytest.approx(0.5))
        assert lead.speed_mps == pytest.approx(x.ego_speed_mps)
    between, plate = [x for x in s if not x.threat_expected]
    assert between.name == "FMVSS127_pass_between_80kph" and len(between.agents) == 2
    assert plate.name == "FMVSS127_plate_80kph" and plate.agents[0].kind == "plate"


def test_friction_variants_cover_wet_and_snow_for_ccrs_ccrm_and_fmvss127():
    s = suite("friction")
    assert {x.mu for x in s} == {0.3, 0.5, 0.7}
    for mu in (0.3, 0.5, 0.7):
        fams = {x.family for x in s if x.mu == mu}
        assert {"CCRs", "CCRm", "FMVSS127_stopped", "FMVSS127_slower",
                "FMVSS127_braking"} <= fams
    assert get_scenario("CCRs_70kph_100pct_mu=0.5").mu == 0.5


def test_default_and_quick_suites():
    from env.scenarios import DEFAULT_PARTS, SUITE_NAMES, suite_parts

    default = suite("default")
    assert len(default) >= 400 and suite("all") == default
    assert len({x.name for x in default}) == len(default)
    assert sum(not x.threat_expected for x in default) >= 30
    parts = suite_parts("default")
    assert [p for p, _ in parts][0] == DEFAULT_PARTS[0] and len(parts) == len(default)
    quick = suite("quick")
    assert 20 <= len(quick) <= 40 and {x.name for x in quick} <= {x.name for x in default}
    assert any(not x.threat_expected for x in quick) and any(x.mu < 1.0 for x in quick)
    early = suite("early_start")
    assert all(x.params_dict["start_ttc_s"] >= 8.0 for x in early)
    assert {"quick", "default", "cut_in_out", "traffic"} <= set(SUITE_NAMES)
    from train import benchmark_cmd

    assert benchmark_cmd.SUITE_NAMES is SUITE_NAMES  # one list, imported


def test_false_activation_suite_has_the_listed_scenes_and_no_threat():
    s = suite("false_activation")
    fams = {x.family for x in s}
    assert {"FA_adjacent_stopped", "FA_parked_cars", "FA_roadside_posts", "FA_oncoming",
            "FA_abreast"} <= fams
    assert not any(x.threat_expected for x in s)
    parked = get_scenario("FA_parked_cars_80kph")
    assert parked.ego_speed_kph == 80.0 and len(parked.agents) == 2
    posts = get_scenario("FA_roadside_posts_80kph")
    assert len(posts.agents) > 20 and all(a.kind == "post" for a in posts.agents)
    abreast = get_scenario("FA_abreast_60kph")
    keeps, stops = abreast.agents
    assert keeps.y_m == 0.0 and keeps.speed_mps == stops.speed_mps == abreast.ego_speed_mps
    assert stops.behaviour.type == "braking"
    assert all(x.threat_expected for x in suite("euroncap") + suite("friction"))
    assert len(s) >= 30


@pytest.mark.parametrize("sc", suite("all"), ids=lambda s: s.name)
def test_threat_label_matches_a_no_brake_run(sc):
    t = no_brake_contact_time(sc)
    assert (t is not None) == sc.threat_expected
    if sc.family in ("CCRs", "CCRm", "FMVSS127_stopped", "FMVSS127_slower",
                     "StoppedBesideMoving", "MotorcycleBesideCar"):
        assert t == pytest.approx(sc.params_dict["start_ttc_s"], abs=DT + 1e-9)


def test_cut_in_and_cut_out_scenes():
    s = suite("cut_in_out")
    assert {x.family for x in s} == {"CutIn", "CutOut"} and all(x.threat_expected for x in s)
    out = get_scenario("CutOut_80kph")
    assert [a.label for a in out.agents] == ["cut_out", "stopped"]


def test_yaml_round_trip_is_exact(tmp_path):
    everything = suite("all")
    assert load_scenarios(dump_scenarios(everything)) == everything
    path = tmp_path / "one.yaml"
    sc = get_scenario("CutIn_80kph_50kph")
    path.write_text(sc.to_yaml())
    assert load_scenarios(path) == [sc] and Scenario.from_yaml(sc.to_yaml()) == sc


def test_yaml_accepts_families_names_and_suites():
    text = """
scenarios:
  - family: CCRs
    params: {ego_speed_kph: 42, overlap_pct: 50}
  - name: CCRb_50kph_40m_6mps2
  - suite: false_activation
  - name: custom_stopped
    ego_speed_kph: 30
    mu: 0.5
    threat_expected: true
    agents:
      - {x_m: 33.3, behaviour: {type: stationary}}
"""
    out = load_scenarios(text)
    assert out[0] == get_scenario("CCRs", ego_speed_kph=42, overlap_pct=50)
    assert out[1] == get_scenario("CCRb_50kph_40m_6mps2")
    assert out[2:-1] == suite("false_activation")
    assert out[-1].mu == 0.5 and out[-1].agents[0].x_m == 33.3
    with pytest.raises(ValueError, match=r"scenarios\[0\].*mu"):
        load_scenarios("- {name: x, ego_speed_kph: 30, mu: 9, agents: []}")


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(mu=2.0), "mu"),
        (dict(duration_s=0.0), "duration_s"),
        (dict(ego_speed_kph=-1.0), "ego_speed_kph"),
        (dict(threat_expected="yes"), "threat_expected"),
        (dict(noise_figure_offset_db=float("nan")), "noise_figure_offset_db"),
        (dict(actuator_tau_s=3.0), "actuator_tau_s"),
        (dict(agents=[(10, 0)]), r"agents\[0\]"),
        (dict(agents=[car(-2.0)]), r"agents\[0\] overlaps the ego"),
        (dict(name=""), "name"),
    ],
)
def test_bad_scenarios_name_the_field(kwargs, field):
    base = dict(name="s", ego_speed_kph=50.0, agents=(car(30.0),))
    base.update(kwargs)
    with pytest.raises(ValueError, match=field):
        Scenario(**base)


def test_unknown_names_and_parameters_list_the_valid_ones():
    with pytest.raises(ValueError, match="CCRs_50kph_100pct.*FA_parked_cars_80kph") as err:
        get_scenario("CCRs_51kph_100pct")
    assert "CCRm" in str(err.value) and "random" in str(err.value)
    with pytest.raises(ValueError, match="overlap_pct"):
        get_scenario("CCRs", overlap=50)
    with pytest.raises(ValueError, match="CCRs.ego_speed_kph"):
        get_scenario("CCRs", ego_speed_kph=500)
    with pytest.raises(ValueError, match="ego_speed_kph must exceed"):
        get_scenario("CCRm", ego_speed_kph=15)
    with pytest.raises(ValueError, match="valid suites"):
        suite("nope")


def test_lookup_by_family_name_and_speed():
    assert len(scenario_names()) == len(suite("all")) == len(set(scenario_names()))
    at50 = scenarios_for("CCRs", ego_speed_kph=50.0, mu=1.0, start_ttc_s=4.0)
    assert sorted(s.name for s in at50) == [
        "CCRs_50kph_-50pct", "CCRs_50kph_-75pct", "CCRs_50kph_100pct", "CCRs_50kph_50pct",
        "CCRs_50kph_75pct"]
    (odd,) = scenarios_for("CCRs", ego_speed_kph=52.0)
    assert odd.name == "CCRs_52kph_100pct"
    assert odd.agents[0].x_m == pytest.approx(kph_to_mps(52) * 4)
    fm80 = scenarios_for("fmvss127", ego_speed_kph=80)
    assert {s.family for s in fm80} == {"FMVSS127_stopped", "FMVSS127_slower",
                                        "FMVSS127_braking", "FA_parked_cars",
                                        "FMVSS127_plate"} and len(fm80) == 8
    faster = with_ego_speed(get_scenario("CCRs_50kph_100pct"), 70.0)
    assert faster == get_scenario("CCRs_70kph_100pct")
    assert get_scenario("CCRs_50kph_100pct", mu=0.5).name == "CCRs_50kph_100pct_mu=0.5"
    custom = Scenario("c", 40.0, (car(20.0),))
    assert with_ego_speed(custom, 30.0).agents == custom.agents


def test_random_distribution_is_seeded_and_covers_its_ranges():
    a = random_scenario(np.random.default_rng(3))
    assert a == random_scenario(np.random.default_rng(3))
    assert get_scenario("random", rng=np.random.default_rng(3)) == a
    draws = [random_scenario(np.random.default_rng(i)) for i in range(400)]
    assert {d.family for d in draws} == set(RANDOM_FAMILIES)
    assert set(RANDOM_FAMILIES) < set(FAMILIES)
    mus = np.array([d.mu for d in draws])
    assert mus.min() >= 0.3 and mus.max() <= 1.0 and mus.min() < 0.35 and mus.max() > 0.95
    taus = np.array([d.actuator_tau_s for d in draws])
    dead = np.array([d.dead_time_s for d in draws])
    assert 0.15 <= taus.min() < 0.2 and 0.4 < taus.max() <= 0.45
    assert 0.05 <= dead.min() and dead.max() <= 0.25 and np.ptp(dead) > 0.15
    noise = np.array([d.noise_figure_offset_db for d in draws])
    assert set(noise) == {-3.0, 0.0, 3.0, 6.0}
    rcs = np.array([d.agents[0].rcs_dbsm for d in draws if d.agents[0].kind == "vehicle"])
    assert np.ptp(rcs) > 15.0
    threat = np.array([d.threat_expected for d in draws])
    assert 0.3 < threat.mean() < 0.8
    assert all(d.name.startswith("random:") for d in draws)
    with pytest.raises(ValueError, match="Generator"):
        random_scenario(3)
    only = {random_scenario(np.random.default_rng(i), ["CCRs"]).family for i in range(5)}
    assert only == {"CCRs"}
