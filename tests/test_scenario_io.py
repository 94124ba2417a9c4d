"""Scenario YAML: the schema, clean errors naming the key, honoured edits, and a fuzz."""

from __future__ import annotations

import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from env.scenario_io import dump_scenarios, load_scenarios, safe_load_yaml
from env.scenarios import Scenario, get_scenario, suite, with_ego_speed


def _edited_dump() -> dict:
    doc = yaml.safe_load(dump_scenarios([get_scenario("CCRs_50kph_100pct")]))
    entry = doc["scenarios"][0]
    entry["agents"][0]["x_m"] = 30.0
    entry["mu"] = 0.5
    return doc


def test_edits_to_a_dumped_scenario_are_honoured_and_survive_a_speed_change():
    (sc,) = load_scenarios(yaml.safe_dump(_edited_dump()))
    assert sc.mu == 0.5 and sc.agents[0].x_m == 30.0
    # It no longer claims the family (which would rebuild it and drop the edits).
    assert sc.family == "" and sc.params == ()
    faster = with_ego_speed(sc, 60.0)
    assert faster.mu == 0.5 and faster.agents[0].x_m == 30.0 and faster.ego_speed_kph == 60.0


def test_an_unedited_dump_keeps_its_family_and_round_trips_exactly(tmp_path):
    everything = suite("all")
    path = tmp_path / "all.yml"
    path.write_text(dump_scenarios(everything))
    loaded = load_scenarios(path)
    assert loaded == everything and all(s.family for s in loaded)
    assert load_scenarios(str(path)) == everything


@pytest.mark.parametrize(
    "text, message",
    [
        ("scenarios:\n  - name: x\n    name: y\n", r"duplicate key 'name'"),
        ("- {family: CCRs, params: {ego_speed_kph: 40, ego_speed_kph: 50}}", "duplicate key"),
        ("scenarios: [\n  {name: x\n", r"malformed YAML.*line"),
        ("- {name: x, agents: []}", r"scenarios\[0\].*needs the field 'ego_speed_kph'"),
        ("- {name: x, ego_speed_kph: 30, agents: [{y_m: 0}]}", r"agents\[0\].*'x_m'"),
        ("- {name: x, ego_speed_kph: fast, agents: []}", r"scenarios\[0\]\.ego_speed_kph.*number"),
        ("- {name: x, ego_speed_kph: .nan, agents: []}", r"ego_speed_kph.*finite"),
        ("- {name: x, ego_speed_kph: 30, agents: [{x_m: far}]}", r"agents\[0\]\.x_m"),
        ("- {name: x, ego_speed_kph: 30, agents: 5}", r"scenarios\[0\]\.agents"),
        ("- {name: x, ego_speed_kph: 30, agents: [], colour: red}", r"colour"),
        ("- {name: x, ego_speed_kph: 30, threat_expected: 1, agents: []}", "threat_expected"),
        ("- {name: x, ego_speed_kph: 30, agents: [{x_m: 9, behaviour: {type: warp}}]}", "warp"),
        ("- {name: x, ego_speed_kph: 30, agents: [{x_m: 9, behaviour: {type: braking, "
         "decel_mps2: hard}}]}", r"behaviour\.decel_mps2"),
        ("- {family: CCRs, params: {ego_speed_kph: 40, speed: 3}}", r"scenarios\[0\].*speed"),
        ("- {family: CCRs, params: [1, 2]}", r"params"),
        ("- {family: 5}", r"family"),
        ("- {suite: everything}", "unknown suite"),
        ("- {suite: all, name: x}", "suite"),
        ("scenarios: 5", "'scenarios' must be a list"),
        ("scenarios: []\nextra: 1", "extra"),
        ("", "empty"),
        ("- CCRs", "must be a mapping"),
        ("{1: 2}", "keys must be strings"),
    ],
)
def test_bad_documents_are_one_value_error_naming_the_key(text, message):
    with pytest.raises(ValueError, match=message):
        load_scenarios(text)


def test_paths_must_be_yaml_files_that_exist(tmp_path):
    txt = tmp_path / "scenarios.txt"
    txt.write_text(dump_scenarios([get_scenario("CCRm_60kph")]))
    for source in (txt, str(txt)):
        with pytest.raises(ValueError, match=r"must end in \.yaml or \.yml"):
            load_scenarios(source)
    with pytest.raises(ValueError, match="does not exist"):
        load_scenarios(tmp_path / "missing.yaml")
    with pytest.raises(ValueError, match="does not exist"):
        load_scenarios(str(tmp_path / "missing.yaml"))
    binary = tmp_path / "bad.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match="UTF-8"):
        load_scenarios(binary)


def test_safe_load_refuses_python_tags():
    with pytest.raises(ValueError, match="malformed YAML"):
        safe_load_yaml("!!python/object/apply:os.system ['true']")


# --------------------------------------------------------------------------- the fuzz

_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
_KEYS = st.sampled_from(
    ["name", "ego_speed_kph", "agents", "mu", "duration_s", "threat_expected", "family",
     "params", "suite", "x_m", "y_m", "speed_mps", "behaviour", "type", "decel_mps2",
     "kind", "label", "max_brake_mps2", "scenarios", "bogus"]
)
_VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(_KEYS, inner, max_size=5)
    ),
    max_leaves=12,
)
_BASE = dump_scenarios([get_scenario("CutIn_80kph_50kph"), get_scenario("CCRb_50kph_12m_6mps2")])
_BASE_DOC = yaml.safe_load(_BASE)
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_PATHS = [
    ("name",), ("ego_speed_kph",), ("mu",), ("agents",), ("agents", 0), ("agents", 0, "x_m"),
    ("agents", 0, "behaviour"), ("agents", 0, "behaviour", "type"),
    ("agents", 0, "behaviour", "headway_s"), ("params",), ("params", "ego_speed_kph"),
    ("family",), ("threat_expected",), ("max_brake_mps2",), ("agents", 1),
]


def _mutate(doc: dict, path: tuple, value) -> dict:
    import copy

    out = copy.deepcopy(doc)
    node = out["scenarios"][0]
    for key in path[:-1]:
        if isinstance(node, list) and isinstance(key, int) and key < len(node):
            node = node[key]
        elif isinstance(node, dict) and key in node:
            node = node[key]
        else:
            return out
    last = path[-1]
    if isinstance(node, dict) or (isinstance(node, list) and isinstance(last, int)
                                  and last < len(node)):
        node[last] = value
    return out


def _text_mutation(data: st.DataObject) -> str:
    text = _BASE
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(text)))
        j = data.draw(st.integers(i, min(len(text), i + 6)))
        text = text[:i] + data.draw(st.sampled_from(["", ":", "- ", "{", "]", "\n  ", "x", "&a",
                                                     "*a", "!!str ", "'", "9e999"])) + text[j:]
    return text


def _check_clean(text: str) -> str:
    try:
        out = load_scenarios(text)
    except ValueError as exc:
        assert str(exc) and "\n" not in str(exc).strip() or "line" in str(exc)
        return "error"
    assert out and all(isinstance(s, Scenario) for s in out)
    for s in out:
        assert math.isfinite(s.ego_speed_kph) and all(math.isfinite(a.x_m) for a in s.agents)
    return "loaded"


@settings(max_examples=1000, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.data())
def test_fuzzed_yaml_documents_load_or_give_a_clean_value_error(data):
    kind = data.draw(st.sampled_from(["mutated", "random", "text"]))
    if kind == "mutated":
        path = data.draw(st.sampled_from(_PATHS))
        doc = _mutate(_BASE_DOC, path, data.draw(_VALUES))
        text = yaml.dump(doc, Dumper=_DUMPER)
    elif kind == "random":
        doc = data.draw(st.one_of(_VALUES, st.lists(_VALUES, max_size=3)))
        text = yaml.dump(doc, Dumper=_DUMPER)
    else:
        text = _text_mutation(data)
    _check_clean(text)
