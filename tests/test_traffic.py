"""Traffic agents: behaviours against closed-form kinematics, the radar's view, truth."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from env.traffic import (
    LANE_WIDTH_M,
    RETURN_HEIGHT_M,
    Agent,
    Braking,
    ConstantSpeed,
    CutIn,
    CutOut,
    LeadTruth,
    Stationary,
    Traffic,
    behaviour_from_dict,
    car,
    kph_to_mps,
    oncoming_car,
    parked_car,
    post_row,
)
from radar.scene import Target

DT = 0.05


def run(traffic: Traffic, seconds: float, ego_speed: float = 0.0, ego_x0: float = 0.0):
    """Step with an ego at constant speed; yields (t, ego_x) after each step."""
    ego_x = ego_x0
    for k in range(1, int(round(seconds / DT)) + 1):
        traffic.step(DT, ego_x, ego_speed)
        ego_x += ego_speed * DT
        yield k * DT, ego_x


def test_braking_lead_decelerates_and_stops_where_kinematics_say():
    v0, decel, start = kph_to_mps(50), 6.0, 1.0
    tr = Traffic([car(30.0, 0.0, 50.0, Braking(start_s=start, decel_mps2=decel))])
    speeds = []
    for t, _ in run(tr, 6.0):
        speeds.append(tr.vx[0])
        if t <= start + 1e-9:
            assert tr.vx[0] == pytest.approx(v0) and tr.ax[0] == 0.0
        elif t < start + v0 / decel - DT:
            assert tr.vx[0] == pytest.approx(v0 - decel * (t - start))
            assert tr.ax[0] == -decel
    assert np.all(np.diff(speeds) <= 0.0) and min(speeds) == 0.0
    assert tr.x[0] == pytest.approx(30.0 + v0 * start + v0**2 / (2 * decel), abs=1e-9)
    assert tr.ax[0] == 0.0  # at rest, no acceleration is reported


def test_braking_ramp_builds_up_linearly():
    v0, decel, ramp = 20.0, 6.0, 0.5
    tr = Traffic([Agent(40.0, speed_mps=v0, behaviour=Braking(0.0, decel, ramp))])
    list(run(tr, ramp))
    # Over the ramp the mean deceleration is half the full value.
    assert tr.vx[0] == pytest.approx(v0 - 0.5 * decel * ramp)
    assert tr.ax[0] == pytest.approx(-decel * (ramp - DT / 2) / ramp)


@settings(max_examples=40, deadline=None)
@given(
    v0=st.floats(1.0, 40.0),
    decel=st.floats(0.5, 10.0),
    start=st.floats(0.0, 2.0),
    floor=st.floats(0.0, 0.9),
)
def test_braking_never_reverses_and_stops_at_its_floor(v0, decel, start, floor):
    until = floor * v0
    tr = Traffic([Agent(10.0, speed_mps=v0, behaviour=Braking(start, decel, 0.0, until))])
    prev = v0
    for _ in run(tr, start + v0 / decel + 1.0):
        assert until - 1e-9 <= tr.vx[0] <= prev + 1e-12
        prev = tr.vx[0]
    assert tr.vx[0] == pytest.approx(until)
    # Distance matches the closed form to within half a step's timing error.
    t_end = start + v0 / decel + 1.0
    brake_dist = (v0**2 - until**2) / (2 * decel)
    t_brake = (v0 - until) / decel
    expected = 10.0 + v0 * start + brake_dist + until * (t_end - start - t_brake)
    assert tr.x[0] == pytest.approx(expected, abs=v0 * DT / 2 + 1e-6)


def test_cut_in_triggers_at_its_headway_and_reaches_the_ego_lane_then_brakes():
    v_ego, v_car, headway, lc = kph_to_mps(80), kph_to_mps(50), 1.5, 2.0
    gap0 = headway * v_ego + (v_ego - v_car) * 1.0  # reaches the headway after 1 s
    cut = CutIn(headway_s=headway, lane_change_s=lc, brake_decel_mps2=4.0, brake_delay_s=0.5)
    tr = Traffic([car(gap0, LANE_WIDTH_M, 50.0, cut)])
    t_trigger, peak_vy = None, 0.0
    for t, _ in run(tr, 6.0, v_ego):
        state = tr._states[0]
        if t_trigger is None and state.t_trigger is not None:
            t_trigger = state.t_trigger
        peak_vy = max(peak_vy, abs(tr.vy[0]))
        if t_trigger is not None and t >= t_trigger + lc - 1e-9:
            assert tr.y[0] == 0.0 and tr.vy[0] == 0.0  # in the ego lane
        if t_trigger is not None and t > t_trigger + lc + 0.5 + DT:
            assert tr.ax[0] == -4.0 or tr.vx[0] == 0.0  # then brakes
    assert t_trigger == pytest.approx(1.0, abs=DT + 1e-9)
    assert peak_vy == pytest.approx(math.pi / 2 * LANE_WIDTH_M / lc, rel=0.01)
    assert tr.vx[0] < v_car


def test_cut_in_does_not_trigger_when_the_ego_is_stopped_or_the_car_is_behind():
    tr = Traffic([car(5.0, LANE_WIDTH_M, 30.0, CutIn(headway_s=2.0))])
    list(run(tr, 2.0, ego_speed=0.0))
    assert tr.y[0] == LANE_WIDTH_M
    tr = Traffic([car(-20.0, LANE_WIDTH_M, 10.0, CutIn(headway_s=2.0))])
    list(run(tr, 1.0, ego_speed=20.0, ego_x0=0.0))
    assert tr.y[0] == LANE_WIDTH_M


def test_cut_out_reveals_the_stopped_car():
    v = kph_to_mps(80)
    lead = car(25.0, 0.0, 80.0, CutOut(start_s=1.0, lane_change_s=2.0))
    stopped = car(25.0 + 4.5 + v * 4.0, 0.0, 0.0)
    tr = Traffic([lead, stopped])
    leads = []
    for _, ego_x in run(tr, 4.0, v):
        leads.append(tr.lead(ego_x, v, 4.5, 1.8).index)
    assert leads[0] == 0 and leads[-1] == 1
    assert tr.y[0] == LANE_WIDTH_M and tr.vx[0] == pytest.approx(v)


def test_oncoming_car_closes_in_the_adjacent_lane_and_is_no_lead():
    tr = Traffic([oncoming_car(100.0, 50.0)])
    assert tr.vx[0] == pytest.approx(-kph_to_mps(50)) and tr.y[0] == LANE_WIDTH_M
    list(run(tr, 1.0, kph_to_mps(50)))
    assert tr.x[0] == pytest.approx(100.0 - kph_to_mps(50))
    assert not tr.lead(kph_to_mps(50), kph_to_mps(50), 4.5, 1.8).present
    sc = tr.scene(kph_to_mps(50), kph_to_mps(50), 150.0)
    assert sc.targets[0].vx == pytest.approx(-2 * kph_to_mps(50))


def test_scene_is_the_near_face_relative_to_the_radar_within_range_and_view():
    agents = [
        car(30.0, 0.5, 36.0),  # ahead in lane, 10 m/s
        car(-10.0, 0.0, 72.0),  # behind the ego
        car(400.0, 0.0, 0.0),  # beyond range
        car(5.0, 2 * LANE_WIDTH_M + 3.0, 0.0),  # off to the side, out of view
        *post_row(20.0, 20.0, 5.0, -4.0),
    ]
    tr = Traffic(agents)
    sc = tr.scene(ego_front_x=10.0, ego_speed_mps=20.0, max_range_m=150.0,
                  fov_half_rad=math.radians(30))
    assert len(sc) == 2
    lead, post = sc.targets
    assert (lead.x, lead.y, lead.vx, lead.vy) == pytest.approx((20.0, 0.5, -10.0, 0.0))
    assert lead.width_m == 1.8 and lead.rcs_dbsm == 10.0
    assert post.width_m == 0.0 and post.vx == -20.0 and post.x == pytest.approx(10.0)


def test_parked_cars_and_post_rows_are_where_asked():
    left, right = parked_car(50.0, +1, 2.25), parked_car(50.0, -1, 2.25)
    assert left.y_m - left.width_m / 2 == pytest.approx(2.25)
    assert right.y_m + right.width_m / 2 == pytest.approx(-2.25)
    row = post_row(10.0, 50.0, 8.0, -4.0)
    assert [p.x_m for p in row] == [10.0, 18.0, 26.0, 34.0, 42.0, 50.0]
    assert all(p.kind == "post" and p.radar_width_m == 0.0 for p in row)
    tr = Traffic([left, right])
    assert not tr.lead(0.0, 22.0, 4.5, 1.8).present  # the ego passes between them
    assert tr.contacts(52.0, 4.5, 1.8) == []


def test_lead_truth_and_contact():
    tr = Traffic([car(20.0, 0.9, 0.0), car(40.0, 0.0, 0.0)])  # 50 % overlap, then a full one
    lead = tr.lead(0.0, 10.0, 4.5, 1.8)
    assert (lead.index, lead.gap_m, lead.closing_speed_mps, lead.ttc_s) == (0, 20.0, 10.0, 2.0)
    assert tr.contacts(19.0, 4.5, 1.8) == []
    assert list(tr.contacts(20.0, 4.5, 1.8)) == [0]
    assert list(tr.contacts(26.0, 4.5, 1.8)) == [0]  # ego front past its rear: still touching
    assert tr.lead(0.0, 0.0, 4.5, 1.8).ttc_s == math.inf  # not closing


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(x_m=float("nan")), "x_m"),
        (dict(x_m=10.0, width_m=0.0), "width_m"),
        (dict(x_m=10.0, rcs_dbsm=80.0), "rcs_dbsm"),
        (dict(x_m=10.0, kind="bicycle"), "kind"),
        (dict(x_m=10.0, speed_mps=5.0, behaviour=Stationary()), "speed_mps"),
        (dict(x_m=10.0, speed_mps=-5.0, behaviour=Braking()), "speed_mps"),
        (dict(x_m=10.0, behaviour="braking"), "behaviour"),
    ],
)
def test_bad_agents_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Agent(**kwargs)


def test_bad_behaviours_name_the_field_and_dicts_round_trip():
    with pytest.raises(ValueError, match="decel_mps2"):
        Braking(decel_mps2=0.0)
    with pytest.raises(ValueError, match="lane_change_s"):
        CutIn(lane_change_s=0.0)
    with pytest.raises(ValueError, match="type"):
        behaviour_from_dict({"type": "teleport"})
    with pytest.raises(ValueError, match="decel"):
        behaviour_from_dict({"type": "braking", "decel": 3.0})
    for b in (Stationary(), ConstantSpeed(), Braking(1.0, 3.0, 0.2), CutIn(1.2), CutOut(2.0)):
        assert behaviour_from_dict(b.to_dict()) == b
    a = car(12, 3.5, 40, CutIn(headway_s=1.0, brake_decel_mps2=3.0), rcs_dbsm=7.0)
    assert Agent.from_dict(a.to_dict()) == a and isinstance(a.x_m, float)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-20.0, 200.0),
    y=st.floats(-10.0, 10.0),
    v=st.floats(-40.0, 40.0),
    rcs=st.floats(-40.0, 50.0),
    kind=st.sampled_from(["vehicle", "post", "plate", "gantry"]),
    ego_x=st.floats(0.0, 50.0),
)
def test_scene_targets_equal_validated_targets(x, y, v, rcs, kind, ego_x):
    """The scene skips Target's validation for speed; each target must still be one
    that Target's own constructor accepts and builds identically."""
    tr = Traffic([Agent(x, y, v, 4.5, 1.8, rcs, kind, ConstantSpeed())])
    for t in tr.scene(ego_x, 10.0, 150.0, math.radians(25)).targets:
        z, height = RETURN_HEIGHT_M.get(kind, (Target.z_m, Target.height_m))
        assert (t.z_m, t.height_m) == (z, height)
        assert Target(x - ego_x, y, v - 10.0, 0.0, rcs, t.width_m, z, height) == t
        assert all(isinstance(getattr(t, f), float) for f in ("x", "y", "vx", "vy", "rcs_dbsm"))


def test_lead_truth_is_the_dataclass_built_by_its_constructor():
    """``Traffic.lead`` builds its LeadTruth without the frozen dataclass's __init__."""
    tr = Traffic([car(30.0, 0.2, 20.0, Braking(0.0, 4.0)), car(60.0, 0.0, 0.0)])
    tr.step(DT, 0.0, 25.0)
    lead = tr.lead(1.0, 25.0, 4.5, 1.8)
    built = LeadTruth(0, tr.x[0] - 1.0, 25.0 - tr.vx[0], (tr.x[0] - 1.0) / (25.0 - tr.vx[0]),
                      tr.vx[0], tr.ax[0])
    assert lead == built and hash(lead) == hash(built) and repr(lead) == repr(built)
    assert tr.lead(100.0, 25.0, 4.5, 1.8) == LeadTruth(-1, math.inf, 0.0, math.inf, 0.0, 0.0)


def test_indexed_lookups_match_a_brute_force_search():
    """scene/lead/contacts skip stationary agents by index; compare with checking them all."""
    rng = np.random.default_rng(4)
    agents = [*post_row(3.0, 300.0, 7.0, -4.0), *post_row(0.5, 300.0, 11.0, 0.5),
              parked_car(80.0, 1, 1.0), car(40.0, 0.3, 30.0), oncoming_car(200.0, 40.0),
              car(30.0, LANE_WIDTH_M, 60.0, CutIn(headway_s=1.0))]
    tr = Traffic(agents)
    brute = Traffic([])
    ego_x, v, touched = 0.0, 20.0, 0
    for _ in range(150):
        tr.step(DT, ego_x, v)
        ego_x += v * DT
        brute.agents, brute.length, brute.width = tr.agents, tr.length, tr.width
        brute.x, brute.y, brute.vx, brute.vy, brute.ax = tr.x, tr.y, tr.vx, tr.vy, tr.ax
        brute.rcs_dbsm, brute.radar_width = tr.rcs_dbsm, tr.radar_width
        brute.return_height, brute.drivable = tr.return_height, tr.drivable
        brute._moving = list(range(len(agents)))  # everything treated as moving
        brute._static_x, brute._static_i, brute._in_lane = [], [], {}
        width = float(rng.choice([1.8, 2.5]))
        assert tr.lead(ego_x, v, 4.5, width) == brute.lead(ego_x, v, 4.5, width)
        assert tr.contacts(ego_x, 4.5, width) == brute.contacts(ego_x, 4.5, width)
        touched += bool(tr.contacts(ego_x, 4.5, width))
        key = lambda t: (t.x, t.y)  # noqa: E731
        assert sorted(tr.scene(ego_x, v, 110.0).targets, key=key) == sorted(
            brute.scene(ego_x, v, 110.0).targets, key=key)
    assert touched > 10  # the ego runs over the posts in its lane now and then
