"""The FMCW-DBF radar in traffic: regressions of D1-D4 (issue 13), elevation fades, occlusion.

Each multi-frame test states the rate main's radar reached before the fix.
"""

import math

import numpy as np
import pytest

from radar import FmcwDbfRadar, Scene, Target
from radar.scene import batch_scatterers

RADAR = FmcwDbfRadar()
EGO = 20.0  # m/s


def _found(dets, t: Target, range_tol=1.0, rate_tol=0.3, lateral_tol=None) -> bool:
    lat = t.width_m / 2.0 + 0.75 if lateral_tol is None else lateral_tol
    y = dets.range_m * np.sin(dets.azimuth_rad)
    return bool(np.any((np.abs(dets.range_m - t.range_m) <= range_tol)
                       & (np.abs(dets.range_rate_mps - t.range_rate_mps) <= rate_tol)
                       & (np.abs(y - t.y) <= lat)))


def _rate(scenes, which, rng, **tol) -> float:
    dets = RADAR.observe_batch(scenes, rng)
    return float(np.mean([_found(d, s.targets[which], **tol) for s, d in zip(scenes, dets,
                                                                            strict=True)]))


def test_d1_split_echoes_keep_their_own_rates():
    # A stopped in-lane object beside a next-lane one at the same range closing 2 m/s
    # faster: one group in each interval, split in two; each echo needs its own beat.
    # Main: the in-lane echo took the shared beat, right in about half the frames.
    rng = np.random.default_rng(1)
    scenes = [Scene([Target(r, 0.0, -EGO, 0.0, 10.0), Target(r, 3.5, -EGO - 2.0, 0.0, 10.0)])
              for r in rng.uniform(40.0, 50.0, 60)]
    assert _rate(scenes, 0, rng) >= 0.95
    assert _rate(scenes, 1, rng) >= 0.95


def test_extended_neighbour_does_not_lend_its_rate_to_the_in_lane_car():
    # A stopped in-lane car beside a next-lane car 2 m/s faster at 45-65 m: one group,
    # split in two; each car's face is several glinting scatterers, not a steering
    # vector, and the point-echo beats took a share of the neighbour's (main: rate
    # error above 0.3 m/s in 10-17 % of frames, p90 0.29-0.38 m/s over four seeds).
    rng = np.random.default_rng(13)
    scenes = [Scene([Target(r, 0.0, -EGO, 0.0, 10.0, width_m=1.8),
                     Target(r, 3.5, -EGO - 2.0, 0.0, 10.0, width_m=1.8)])
              for r in rng.uniform(45.0, 65.0, 80)]
    err = []
    for s, d in zip(scenes, RADAR.observe_batch(scenes, rng), strict=True):
        t = s.targets[0]
        y = d.range_m * np.sin(d.azimuth_rad)
        near = (np.abs(d.range_m - t.range_m) <= 1.5) & (np.abs(y - t.y) <= 1.65)
        if np.any(near):
            err.append(np.min(np.abs(d.range_rate_mps[near] - t.range_rate_mps)))
    assert len(err) >= 70
    assert np.percentile(err, 90) <= 0.2
    assert np.mean(np.array(err) > 0.3) <= 0.06


def test_d3_parked_pair_both_reported():
    # Two parked cars at y = +-3.15 m: main's guard (with the grating lobe in its
    # envelope) reported both in 0 of 200 frames at 18-50 m.
    rng = np.random.default_rng(2)
    scenes = [Scene([Target(r, 3.15, -EGO, 0.0, 10.0, width_m=1.8),
                     Target(r, -3.15, -EGO, 0.0, 10.0, width_m=1.8)])
              for r in rng.uniform(22.0, 40.0, 60)]
    dets = RADAR.observe_batch(scenes, rng)
    both = [all(_found(d, t, range_tol=1.5, rate_tol=0.5) for t in s)
            for s, d in zip(scenes, dets, strict=True)]
    assert np.mean(both) >= 0.85


def test_d2_high_snr_target_is_one_group_and_its_sidelobes_are_not_targets():
    # 60 dB point target: main's group spanned all 41 beams.
    rng = np.random.default_rng(3)
    scene = Scene([Target(6.0, 0.3, -3.0, 0.0, 10.0)])
    dets, inter = RADAR.process(RADAR.synthesize(scene, rng), return_intermediate=True)
    assert RADAR.point_target_snr_db(6.0, 10.0) > 60.0
    live = [g for g in inter.groups if not g.sidelobe]
    assert max(g.beams.max() - g.beams.min() + 1 for g in live) < 20
    assert len(dets) == 1 and _found(dets, scene.targets[0], lateral_tol=0.3)


def test_d2_two_strong_same_beat_targets_13_deg_apart_are_both_reported():
    # Main: both reported in 62 % of frames at 46 dB and 4 % at 51 dB.
    rng = np.random.default_rng(4)
    scenes = []
    for r in rng.uniform(18.0, 22.0, 40):
        a = math.radians(6.5)
        scenes.append(Scene([Target(r * math.cos(a), r * math.sin(a), -EGO * math.cos(a), 0.0,
                                    10.0),
                             Target(r * math.cos(a), -r * math.sin(a), -EGO * math.cos(a), 0.0,
                                    10.0)]))
    assert RADAR.point_target_snr_db(20.0, 10.0) > 45.0
    dets = RADAR.observe_batch(scenes, rng)
    both = [all(_found(d, t, lateral_tol=0.5) for t in s)
            for s, d in zip(scenes, dets, strict=True)]
    assert np.mean(both) >= 0.95


def test_d4_car_dead_ahead_is_detected_close_in():
    # A 1.8 m car dead ahead at 5-16 m: main missed 14-29 % of frames (mirror-image
    # split angles in the up and down intervals).
    rng = np.random.default_rng(5)
    scenes = [Scene([Target(r, 0.0, -EGO, 0.0, 10.0, width_m=1.8)])
              for r in rng.uniform(5.0, 16.0, 100)]
    assert _rate(scenes, 0, rng, range_tol=1.5, rate_tol=0.5) >= 0.97


def _snr_loss_db(target: Target, frames: int, rng) -> float:
    """Median of (detected SNR - the radar equation's SNR for the target's RCS), dB;
    -inf when it is not detected in most frames."""
    dets = RADAR.observe_batch([Scene([target])] * frames, rng)
    best = []
    for d in dets:
        near = np.abs(d.range_m - target.range_m) <= 1.5
        best.append(d.snr_db[near].max() if np.any(near) else -np.inf)
    ref = RADAR.point_target_snr_db(target.range_m, target.rcs_dbsm)
    return float(np.median(best) - ref)


@pytest.mark.parametrize("kind", ["gantry", "plate"])
def test_overhead_gantry_and_road_plate_fade_up_close_a_stopped_car_does_not(kind):
    rng = np.random.default_rng(6)
    if kind == "gantry":
        def obj(r):
            return Target(r, 0.0, -EGO, 0.0, 30.0, width_m=4.0, z_m=5.5, height_m=1.0)
        far, near = 100.0, 20.0
    else:
        def obj(r):
            return Target(r, 0.0, -EGO, 0.0, 5.0, width_m=2.4, z_m=0.0, height_m=0.02)
        far, near = 50.0, 5.0

    def car(r):
        return Target(r, 0.0, -EGO, 0.0, 10.0, width_m=1.8)

    # Far away the object is a strong stationary return, inside the elevation beam.
    far_loss = _snr_loss_db(obj(far), 20, rng)
    near_loss = _snr_loss_db(obj(near), 20, rng)
    car_near_loss = _snr_loss_db(car(near), 20, rng)
    assert far_loss > -12.0
    assert near_loss < far_loss - 15.0  # left the elevation beam
    assert car_near_loss > -6.0  # the car's return centre stays on the beam axis


def test_stopped_car_behind_a_lead_is_shadowed_and_revealed_by_the_cut_out():
    rng = np.random.default_rng(7)
    stopped = Target(60.0, 0.0, -EGO, 0.0, 10.0, width_m=1.8)

    def lead_at(y):
        return Target(30.0, y, -2.0, 0.0, 10.0, width_m=1.8)

    def seen(y):
        scenes = [Scene([lead_at(y), stopped])] * 40
        return _rate(scenes, 1, rng, range_tol=1.5, rate_tol=0.5)

    assert seen(0.0) <= 0.05  # hidden behind the lead
    assert seen(3.5) >= 0.85  # the lead has cut out
    # Half covered: the lateral scatterers in the clear survive.
    row_t = batch_scatterers([Scene([lead_at(1.0), stopped])])
    behind = row_t.range_m > 50.0
    full = batch_scatterers([Scene([stopped])]).rcs_m2
    kept = row_t.rcs_m2[behind].sum() / full.sum()
    assert 0.1 < kept < 0.9


def test_occlusion_needs_the_line_of_sight_through_the_body():
    # A gantry above a lead car is not shadowed by it; a road plate behind it is.
    lead = Target(20.0, 0.0, -2.0, 0.0, 10.0, width_m=1.8)
    gantry = Target(60.0, 0.0, -EGO, 0.0, 30.0, width_m=4.0, z_m=5.5)
    plate = Target(60.0, 0.0, -EGO, 0.0, 5.0, width_m=2.4, z_m=0.0, height_m=0.02)
    for obj, clear in ((gantry, True), (plate, False)):
        alone = batch_scatterers([Scene([obj])]).rcs_m2.sum()
        sc = batch_scatterers([Scene([lead, obj])])
        kept = sc.rcs_m2[sc.range_m > 40.0].sum() / alone
        assert (kept > 0.99) if clear else (kept < 0.01)


def test_target_height_defaults_keep_existing_callers_unchanged():
    t = Target(30.0, 1.0, -5.0, 0.0, 10.0)
    assert (t.z_m, t.height_m, t.depth_m) == (0.5, 1.0, 0.0)
    sc = batch_scatterers([Scene([t])])
    assert sc.range_m[0] == pytest.approx(t.range_m) and sc.elevation_rad[0] == 0.0
    with pytest.raises(ValueError, match="z_m"):
        Target(30.0, 1.0, -5.0, 0.0, 10.0, z_m=100.0)
    with pytest.raises(ValueError, match="height_m"):
        Target(30.0, 1.0, -5.0, 0.0, 10.0, height_m=-1.0)


def test_extended_target_fluctuates_from_cycle_to_cycle_a_point_does_not():
    rng = np.random.default_rng(8)
    car = Target(40.0, 0.0, -EGO, 0.0, 10.0, width_m=1.8)
    point = Target(40.0, 0.0, -EGO, 0.0, 10.0)
    spread = {}
    for name, t in (("car", car), ("point", point)):
        d = RADAR.observe_batch([Scene([t])] * 60, rng)
        snr = np.array([x.snr_db.max() for x in d if len(x)])
        spread[name] = np.std(snr)
    assert spread["point"] < 0.7  # noise only at 36 dB
    assert spread["car"] > 2.0  # Rician (K = 0 dB) power fluctuation


def test_very_close_target_gives_no_ghosts():
    # Issue 12: a target at 0.2-0.5 m gave 10-21 ghost detections per frame.
    rng = np.random.default_rng(9)
    for r in (0.2, 0.3, 0.5):
        dets = RADAR.observe_batch([Scene([Target(r, 0.0, -1.0, 0.0, 10.0)])] * 10, rng)
        assert np.mean([len(d) for d in dets]) <= 1.0


def test_guardrail_posts_pair_without_many_ghosts():
    # Posts every 10 m on both sides at 80 km/h: main mispaired neighbouring posts into
    # 1.3 ghosts per frame (rates off by about 6 m/s).
    rng = np.random.default_rng(10)
    ego = 80.0 / 3.6
    scenes = []
    for off in rng.uniform(0.0, 10.0, 50):
        scenes.append(Scene([Target(float(x), y, -ego, 0.0, -5.0)
                             for x in np.arange(5.0, 110.0, 10.0) + off for y in (-3.8, 3.8)
                             if abs(math.degrees(math.atan2(y, x))) <= 9.5]))
    ghosts = 0
    for scene, dets in zip(scenes, RADAR.observe_batch(scenes, rng), strict=True):
        explained = np.zeros(len(dets), bool)
        for t in scene:
            y = dets.range_m * np.sin(dets.azimuth_rad)
            explained |= ((np.abs(dets.range_m - t.range_m) <= 1.5)
                          & (np.abs(dets.range_rate_mps - t.range_rate_mps) <= 0.5)
                          & (np.abs(y - t.y) <= 0.75))
        ghosts += int(np.sum(~explained))
    assert ghosts / len(scenes) <= 0.5



def test_split_window_crowded_by_other_groups_is_fitted_unprojected():
    # Two echoes 1.7 deg apart in a suspect group's window, and six weak groups at the
    # same beat outside it (posts on both sides): projecting all six out leaves two
    # dimensions, where every pair explains the same power, and main's fit returned
    # one echo at -0.19 deg. Fitted unprojected, both echoes are found.
    from radar import fmcw as f
    from radar import fmcw_split

    r, cfg = RADAR, RADAR.config
    angs = np.array([0.0, -9.0, -7.0, -5.5, 5.5, 7.0, 9.0])
    ng = angs.size
    j = np.abs(r.beam_angles_deg[None, :] - angs[:, None]).argmin(axis=1)
    gain = r.processing_gain / r.noise_power / np.sum(r._window) ** 2
    c = math.sqrt(1e3 / gain)  # 30 dB
    echoes = [(c, -0.8), (0.9j * c, 0.9)] + [(0.05 * c, a) for a in angs[1:]]
    y = sum(a * np.exp(2j * np.pi * r._elem * math.sin(math.radians(t))) for a, t in echoes)
    zeros = np.zeros(ng, np.int64)
    n_src, u, snr, _ = fmcw_split.split_groups(
        np.array([0]), zeros, zeros, np.full(ng, 50), j - 1, j + 1, j, angs - 1.9, angs + 1.9,
        np.full(ng, 3.8), np.zeros((ng, r.beam_angles_deg.size), np.float32),
        np.sin(np.radians(angs)), y[None], r._elem, r.beam_angles_deg, r._std_rows,
        f._SPLIT_MARGIN_BEAMWIDTHS * r.beamwidth_deg, cfg.fov_half_angle_deg, f._SPLIT_GRID_DEG,
        cfg.group_tolerance_bins + 2, r.threshold, cfg.min_split_separation_deg,
        cfg.max_group_width_deg, r.noise_power * np.sum(r._window**2), r._glrt_thresholds, gain,
        f._MAX_SPLIT_LEVEL_RATIO, f._MAX_SPLIT_CANCELLATION, np.ones(ng, np.float32),
        np.zeros((ng, 8), complex), 1, r._std_du, r._std_resp, r._env_du, r._env_resp, 2.0,
        r.beat_hz, float(cfg.beat_to_range_m(1.0)), f._SPLIT_FACE_WIDTH_M, f._SPLIT_FACE_DIFFUSE)
    assert n_src[0] == 2
    np.testing.assert_allclose(np.degrees(np.arcsin(u[0])), [-0.8, 0.9], atol=0.05)
    np.testing.assert_allclose(10.0 * np.log10(snr[0]), [30.0, 29.1], atol=0.3)


def _post_scenes(rng, frames: int, ego: float) -> list[Scene]:
    return [Scene([Target(float(x), y, -ego, 0.0, -5.0)
                   for x in np.arange(5.0, 110.0, 10.0) + off for y in (-3.8, 3.8)
                   if abs(math.degrees(math.atan2(y, x))) <= 9.5])
            for off in rng.uniform(0.0, 10.0, frames)]


def test_lone_halves_of_near_threshold_posts_do_not_pair_into_ghosts_between_posts():
    # A far post near the threshold loses one interval's echo; its other echo then paired
    # with the lone half of its neighbour 10 m away: a ghost half way between them, its
    # rate off the stationary world's by about 6 m/s. Main: 0.18-0.20 such ghosts per
    # frame at 80 km/h; the stationary partner confirmed in the other map stops it.
    ego = 80.0 / 3.6
    mispaired = 0
    frames = 0
    for seed in (10, 12):
        rng = np.random.default_rng(seed)
        scenes = _post_scenes(rng, 60, ego)
        for scene, dets in zip(scenes, RADAR.observe_batch(scenes, rng), strict=True):
            r = np.array([t.range_m for t in scene])
            between = np.min(np.abs(dets.range_m[:, None] - r[None, :]), axis=1) > 1.5
            moving = np.abs(dets.range_rate_mps + ego * np.cos(dets.azimuth_rad)) > 2.0
            mispaired += int(np.sum(between & moving))
            frames += 1
    assert mispaired / frames <= 0.12


def test_lone_stationary_half_needs_an_unexplained_confirmed_partner_of_its_level():
    from radar import fmcw_pairing

    power = np.zeros((1, 2, 40, 5), np.float32)
    power[0, 1, 20, 2] = 8.0  # the down map holds 8 x noise at bin 20, beam 2
    frame, interval = np.zeros(2, np.int64), np.array([0, 1])
    beam, u = np.array([2, 2]), np.zeros(2)

    def lone(snr_up, down_bin):
        return fmcw_pairing.lone_stationary_halves(
            power, frame, interval, np.array([10.0, down_bin]), np.array([20.3, np.nan]),
            beam, u, np.array([snr_up, 20.0]), 1.5, 0.06, 4.6, 115.0, 10.0)[0]

    assert lone(20.0, 30.0)  # confirmed, and no down echo near bin 20
    assert not lone(20.0, 20.5)  # a down echo explains the level: it pairs on its own
    assert not lone(200.0, 30.0)  # too strong for its partner to hide below the threshold
    power[0, 1, 20, 2] = 3.0
    assert not lone(20.0, 30.0)  # not confirmed


def _pairs_of_two_echoes(snr_up_db: float, snr_down_db: float, angle_gap_deg: float) -> int:
    """Detections the pairing makes of one up and one down echo (a target at 40 m closing
    at 20 m/s) with the given SNRs and angles ``angle_gap_deg`` apart."""
    from radar.fmcw_tables import EchoTable

    cfg = RADAR.config
    fr, fd = cfg.range_to_beat_hz(40.0), cfg.speed_to_doppler_hz(20.0)
    u = np.sin(np.radians([2.0, 2.0 + angle_gap_deg]))
    echoes = EchoTable(
        group=np.array([0, 1]), frame=np.zeros(2, np.int64), interval=np.array([0, 1]),
        nu=np.array([fr - fd, fr + fd]) / cfg.sample_rate_hz, u=u,
        snr=10.0 ** (np.array([snr_up_db, snr_down_db]) / 10.0), width_deg=np.full(2, 3.8),
        split=np.zeros(2, bool))
    power = np.zeros((1, 2, RADAR.beat_hz.size, RADAR.beam_angles_deg.size), np.float32)
    dets, _ = RADAR._pair_and_measure(echoes, 1, power)
    return len(dets[0])


def test_pairing_gates_scale_with_the_echoes_angle_noise_and_need_equal_levels():
    # Two weak halves (13 dB) of a post whose angles came out 1.3 deg apart: main's fixed
    # 1 deg gate refused them and each paired with a neighbouring post's lone half into a
    # ghost. Strong echoes are held to the 1 deg gate; a 38 dB echo never pairs with a
    # 10 dB one (one object's halves carry the same power: main paired them into a ghost).
    assert _pairs_of_two_echoes(13.0, 13.0, 1.3) == 1
    assert _pairs_of_two_echoes(30.0, 30.0, 1.3) == 0
    assert _pairs_of_two_echoes(38.0, 36.0, 0.3) == 1
    assert _pairs_of_two_echoes(38.0, 10.0, 0.3) == 0


def _echoes(group, u_deg, snr_db, split):
    from radar.fmcw_tables import EchoTable

    n = len(group)
    z = np.zeros(n, np.int64)
    return EchoTable(group=np.array(group, np.int64), frame=z, interval=z,
                     nu=np.full(n, 0.1), u=np.sin(np.radians(u_deg)),
                     snr=10.0 ** (np.array(snr_db) / 10.0), width_deg=np.full(n, 3.8),
                     split=np.array(split))


def test_echo_guard_keeps_a_split_echo_that_the_neighbour_group_resolved_too():
    # A valley cut one run (in-lane car 0.6 deg, 22 dB; next-lane car 3.6 deg, 31 dB)
    # into two groups of adjacent bins, and each group's split found both echoes. Main
    # dropped the in-lane echo of both groups as the other group's main lobe (frames of
    # 'beside 2' at 50 m without an in-lane detection).
    from types import SimpleNamespace

    g = SimpleNamespace(bin=np.array([62, 61]))
    pair = _echoes([0, 0, 1, 1], [0.6, 3.6, 0.6, 3.6], [22.0, 31.0, 22.0, 31.0], [True] * 4)
    assert not RADAR._echo_sidelobes(pair, g).any()
    # A lone weak echo of another group under the strong one's main lobe still is one.
    lone = _echoes([0, 1], [3.6, 0.6], [31.0, 22.0], [True, False])
    assert RADAR._echo_sidelobes(lone, g).tolist() == [False, True]


def _parked_pair_in_lane_ghosts(seed: int, frames: int) -> int:
    rng = np.random.default_rng(seed)
    scenes = [Scene([Target(r, 3.2, -EGO, 0.0, 10.0, width_m=1.8),
                     Target(r, -3.2, -EGO, 0.0, 10.0, width_m=1.8)])
              for r in rng.uniform(22.0, 28.0, frames)]
    out = 0
    for d in RADAR.observe_batch(scenes, rng):
        out += int(np.sum(np.abs(d.range_m * np.sin(d.azimuth_rad)) < 1.75))
    return out


def test_parked_pair_glinting_faces_leave_no_in_lane_ghost():
    # Each parked car's 1.8 m face spans 4 deg at 25 m, more than a beam; its glint fitted
    # as a point pair put a second echo a beam toward boresight, about 10 dB down in both
    # intervals, which paired into an in-lane ghost. The split must beat one face (of its
    # level's spread) first. Before: 4 ghosts in these 24 frames (16 in 200).
    assert _parked_pair_in_lane_ghosts(2, 24) <= 2


def test_a_single_echo_in_a_far_groups_lobe_is_not_reported_at_a_blown_up_level():
    # A parked car at -7.2 deg whose face nulled at its centre (two lobes, the right one a
    # suspect group): its single-echo fallback landed at boresight, inside a far sidelobe
    # group's main lobe that the projection had removed, and its least-squares amplitude
    # on the small projected column read 59 dB, 17 dB above anything the car can return
    # (frame 12 of these). Before: that frame reported an in-lane 59 dB detection.
    rng = np.random.default_rng(2026)
    scenes = [Scene([Target(r, -3.2, -EGO, 0.0, 10.0, width_m=1.8)])
              for r in 25.0 + rng.uniform(-1.0, 1.0, 128)][:64]
    most = float(RADAR.point_target_snr_db(25.0, 10.0)) + 10.0
    for d in RADAR.observe_batch(scenes, rng):
        assert not np.any(d.snr_db > most)


def _motorcycle_scenes(rng, r: float, frames: int) -> list[Scene]:
    # A 0.5 m, 5 dBsm motorcycle in lane beside a car in the next lane, same range and speed.
    return [Scene([Target(x, 0.0, -5.0, 0.0, 5.0, width_m=0.5),
                   Target(x, 3.5, -5.0, 0.0, 10.0, width_m=1.8)])
            for x in r + rng.uniform(-1.0, 1.0, frames)]


def test_motorcycle_beside_a_car_is_fitted_against_the_cars_whole_face():
    # The split's point pair gave the motorcycle's echo part of the car face's glint: it
    # was fitted between the two, 1-1.4 m into the lane at 60 m (an in-path ghost and a
    # miss). Main: 0.09-0.12 in-path ghosts per frame at 40-60 m and Pd 0.72-0.78; the
    # motorcycle fitted against the face's span: 0.02-0.03 and 0.81-0.85 (benchmark).
    rng = np.random.default_rng(3)
    found = ghosts = frames = 0
    for r in (40.0, 60.0):
        scenes = _motorcycle_scenes(rng, r, 64)
        for scene, dets in zip(scenes, RADAR.observe_batch(scenes, rng), strict=True):
            found += _found(dets, scene.targets[0], range_tol=1.5, rate_tol=0.5)
            y = dets.range_m * np.sin(dets.azimuth_rad)
            ours = np.zeros(len(dets), bool)
            for t in scene:
                ours |= ((np.abs(dets.range_m - t.range_m) <= 1.5)
                         & (np.abs(dets.range_rate_mps - t.range_rate_mps) <= 0.5)
                         & (np.abs(y - t.y) <= t.width_m / 2.0 + 0.75))
            ghosts += int(np.sum(~ours & (np.abs(y) < 1.75)))
            frames += 1
    assert ghosts / frames <= 0.035  # main: 0.055 on these frames
    assert found / frames >= 0.82  # main: 0.79


def _in_lane_beside_a_car(kind: str, seed: int) -> tuple[Scene, np.random.Generator]:
    # Frame ``seed`` of a family: a motorcycle (0.5 m, 5 dBsm) in lane beside a car in the
    # next lane at 25-40 m, same speed, or a stopped in-lane car beside a stopped
    # next-lane car at 30-50 m; its own generator for the range and the frame.
    rng = np.random.default_rng([13, seed])
    if kind == "motorcycle":
        x = rng.uniform(25.0, 40.0)
        return Scene([Target(x, 0.0, -5.0, 0.0, 5.0, width_m=0.5),
                      Target(x, 3.5, -5.0, 0.0, 10.0, width_m=1.8)]), rng
    x = rng.uniform(30.0, 50.0)
    return Scene([Target(x, 0.0, -EGO, 0.0, 10.0, width_m=1.8),
                  Target(x, 3.5, -EGO, 0.0, 10.0, width_m=1.8)]), rng


@pytest.mark.parametrize("kind, seeds", [("motorcycle", (81, 119, 164, 173, 249, 278)),
                                         ("car", (135, 149, 213))])
def test_faded_in_lane_target_beside_a_glinting_face_is_split_off(kind, seeds):
    # The in-lane target's echo, 10-15 dB under the next-lane car's in one group: the
    # group's best point pair was two points inside the car's glinting face (in
    # antiphase, rejected), or a pair that the face alone explained, so the split gave
    # one echo at the car. A glinting face and a point beside it are tried then
    # (fmcw_split._face_and_point). Main missed the in-lane target in each of these
    # frames (of 300 per family, main found the motorcycle in 251 and the car in 276).
    frames = [_in_lane_beside_a_car(kind, s) for s in seeds]
    dets = RADAR.observe_batch([f[0] for f in frames], [f[1] for f in frames])
    for (scene, _), d in zip(frames, dets, strict=True):
        assert _found(d, scene.targets[0], range_tol=1.5, rate_tol=0.5)


def test_a_lone_glinting_face_is_not_split_into_a_face_and_a_point():
    # A car dead ahead at 15-55 m: its face glints, and a point beside the face model
    # (its misfit at the face's edges) must not become a second echo. Without the face
    # point's offset and share tests: 0.05 ghosts per frame here (benchmark: 0.055-0.09
    # at 20-50 m).
    rng = np.random.default_rng(17)
    scenes = [Scene([Target(x, 0.0, -EGO, 0.0, 10.0, width_m=1.8)])
              for x in rng.uniform(15.0, 55.0, 96)]
    ghosts = 0
    for scene, d in zip(scenes, RADAR.observe_batch(scenes, rng), strict=True):
        t = scene.targets[0]
        y = d.range_m * np.sin(d.azimuth_rad)
        ours = ((np.abs(d.range_m - t.range_m) <= 1.5)
                & (np.abs(d.range_rate_mps - t.range_rate_mps) <= 0.5)
                & (np.abs(y - t.y) <= t.width_m / 2.0 + 0.75))
        ghosts += int(np.sum(~ours))
    assert ghosts / len(scenes) <= 0.04  # main: 0.03
