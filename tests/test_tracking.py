"""KalmanTracker: accuracy, association, clutter, missed detections, range-only, validation.

Detections here are the truth plus Gaussian noise of the tracker's stated
sigmas (the tracker's own input model, the target-extent term of the azimuth
included), optionally thinned by a detection
probability and mixed with Poisson clutter, so each test isolates the tracker.
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import ExtendedKalmanFilter
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from radar import KalmanTracker, TrackerConfig, Tracks, tracking
from radar.detections import Detections
from radar.ekf import measure, measurement_jacobian

DT = 0.05
CFG = TrackerConfig()
POINT = TrackerConfig(extent_sigma_m=0.0)  # point targets: the radar's angle noise alone
SIG_R, SIG_RR, SIG_AZ = CFG.range_sigma_m, CFG.range_rate_sigma_mps, CFG.azimuth_sigma_rad

# Poisson clutter: mean CLUTTER_PER_CYCLE false detections per cycle, uniform over
# range x range rate x azimuth in this box.
CLUTTER_BOX = ((2.0, 120.0), (-40.0, 20.0), (-0.35, 0.35))
CLUTTER_PER_CYCLE = 30.0
CLUTTER_DENSITY = CLUTTER_PER_CYCLE / np.prod([hi - lo for lo, hi in CLUTTER_BOX])


def polar(x, y, vx, vy):
    x, y, vx, vy = (np.atleast_1d(np.asarray(v, float)) for v in (x, y, vx, vy))
    r = np.hypot(x, y)
    return r, (x * vx + y * vy) / r, np.arctan2(y, x)


def detections(
    truth, rng, p_detect=1.0, clutter_rate=0.0, with_azimuth=True, config=CFG
) -> tuple[Detections, np.ndarray]:
    """Noisy detections of the truth (x, y, vx, vy arrays) with ``config``'s noise model;
    returns also which were detected."""
    r, rr, az = polar(*truth)
    n = r.size
    seen = rng.random(n) < p_detect
    r = r + SIG_R * rng.standard_normal(n)
    rr = rr + SIG_RR * rng.standard_normal(n)
    az = az + np.sqrt(config.azimuth_variance(r)) * rng.standard_normal(n)
    r, rr, az = r[seen], rr[seen], az[seen]
    if clutter_rate:
        k = rng.poisson(clutter_rate)
        (r0, r1), (v0, v1), (a0, a1) = CLUTTER_BOX
        r = np.concatenate([r, rng.uniform(r0, r1, k)])
        rr = np.concatenate([rr, rng.uniform(v0, v1, k)])
        az = np.concatenate([az, rng.uniform(a0, a1, k)])
    if not with_azimuth:
        az = np.full(r.size, np.nan)
    return Detections(r, rr, az, np.full(r.size, 20.0)), seen


def constant_velocity(x0, y0, vx, vy, k):
    t = k * DT
    return (np.asarray(x0) + np.asarray(vx) * t, np.asarray(y0) + np.asarray(vy) * t, vx, vy)


def rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


def nearest_confirmed(tracks: Tracks, x: float, y: float) -> int:
    conf = tracks.select(tracks.confirmed)
    return int(conf.id[np.argmin(np.hypot(conf.x - x, conf.y - y))])


# ------------------------------------------------------------------ accuracy


def test_constant_speed_track_halves_range_rate_and_lateral_errors():
    track_rr, track_y, raw_rr, raw_y = [], [], [], []
    for seed in range(25):
        rng = np.random.default_rng(seed)
        tracker = KalmanTracker(DT)
        for k in range(60):
            truth = constant_velocity(60.0, 1.5, -12.0, 0.3, k)
            dets, _ = detections(truth, rng)
            tracks = tracker.update(dets)
            if k >= 20:  # after 1 s
                assert len(tracks) == 1 and tracks.confirmed[0]
                _, rr_true, _ = polar(*truth)
                track_rr.append(tracks.range_rate_mps[0] - rr_true[0])
                track_y.append(tracks.y[0] - truth[1])
                raw_rr.append(dets.range_rate_mps[0] - rr_true[0])
                raw_y.append(dets.y_m[0] - truth[1])
    assert rms(track_rr) <= 0.5 * rms(raw_rr)
    assert rms(track_y) <= 0.5 * rms(raw_y)
    # and the raw errors are what the stated sigmas say (the test measures something)
    assert rms(raw_rr) == pytest.approx(SIG_RR, rel=0.1)


def test_covariance_is_consistent_with_the_actual_errors():
    # NEES of (x, y) over many runs: mean about 2 for an honest covariance (the
    # constant-speed truth has no process noise, so the filter is a little
    # conservative and the NEES lower).
    nees = []
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        tracker = KalmanTracker(DT)
        for k in range(40):
            truth = constant_velocity(45.0, -2.0, -8.0, 0.0, k)
            tracks = tracker.update(detections(truth, rng)[0])
        err = np.array([tracks.x[0] - truth[0], tracks.y[0] - truth[1]])
        cov = tracks.covariance[0, :2, :2]
        nees.append(err @ np.linalg.solve(cov, err))
    assert 0.5 < np.mean(nees) < 3.0


# The measurement model and its Jacobian, as the tracker uses them (radar/ekf.py).
_hx, _jacobian = measure, measurement_jacobian


@pytest.mark.parametrize("mode", ["quiet", "manoeuvre", "growing noise"])
@pytest.mark.parametrize("angles", ["all", "some missing", "none"])
def test_filter_matches_filterpy_extended_kalman_filter(mode, angles):
    """The tracker's EKF is the textbook one: step it beside filterpy's ExtendedKalmanFilter.

    "quiet": no manoeuvre adaptation, Q = quiet white acceleration. "manoeuvre":
    threshold 0, every update adds the manoeuvre noise, so Q = manoeuvre level.
    "some missing": every third detection has no azimuth (a 2-dof update of a
    full track, which leaves its lateral state alone: Schmidt-Kalman);
    "none": a range-only track (lateral state absent). "growing
    noise": quiet, with range and azimuth sigmas that grow as R^2 (SNR-limited).
    """
    if mode == "growing noise":
        cfg = TrackerConfig(maneuver_accel_sigma_mps2=CFG.process_accel_sigma_mps2,
                            range_sigma_at_100m_m=3.0, azimuth_sigma_at_100m_deg=2.0)
        sigma_a = cfg.process_accel_sigma_mps2
    elif mode == "quiet":
        cfg = TrackerConfig(maneuver_accel_sigma_mps2=CFG.process_accel_sigma_mps2)
        sigma_a = cfg.process_accel_sigma_mps2
    else:
        cfg = TrackerConfig(maneuver_nis_threshold=1e-12)
        sigma_a = cfg.maneuver_accel_sigma_mps2
    tracker = KalmanTracker(DT, cfg)
    rng = np.random.default_rng(7)
    truth0 = (35.0, 3.0, -6.0, -0.4) if angles != "none" else (35.0, 0.0, -6.0, 0.0)
    tracks = tracker.update(detections(truth0, rng, with_azimuth=angles != "none")[0])

    ekf = ExtendedKalmanFilter(dim_x=4, dim_z=3)
    ekf.x = np.array([[tracks.x[0]], [tracks.y[0]], [tracks.vx[0]], [tracks.vy[0]]])
    ekf.P = tracks.covariance[0].copy()
    ekf.F = np.array([[1, 0, DT, 0], [0, 1, 0, DT], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    ekf.Q = Q_discrete_white_noise(dim=2, dt=DT, var=sigma_a**2, block_size=2, order_by_dim=False)
    if angles == "none":  # no lateral state to diffuse
        ekf.Q[[1, 3], :] = 0.0
        ekf.Q[:, [1, 3]] = 0.0
    for k in range(1, 16):
        with_az = angles == "all" or (angles == "some missing" and k % 3)
        dets, _ = detections(constant_velocity(*truth0, k), rng, with_azimuth=with_az)
        tracks = tracker.update(dets)
        ekf.predict()
        # The azimuth variance includes the target's extent seen from the predicted range.
        r_pred = math.hypot(ekf.x[0, 0], ekf.x[1, 0])
        r3 = np.diag([cfg.range_variance(r_pred), SIG_RR**2, cfg.azimuth_variance(r_pred)])
        z = np.array([[dets.range_m[0]], [dets.range_rate_mps[0]], [dets.azimuth_rad[0]]])
        if with_az:
            ekf.update(z, _jacobian, _hx, R=r3)
        elif angles == "none":
            ekf.update(z[:2], lambda s: _jacobian(s)[:2], lambda s: _hx(s)[:2], R=r3[:2, :2])
        else:
            # A full track without an angle: Schmidt-Kalman, the lateral states (y, vy)
            # considered, not updated (zero gain rows), covariance in Joseph form.
            h, r2 = _jacobian(ekf.x)[:2], r3[:2, :2]
            gain = ekf.P @ h.T @ np.linalg.inv(h @ ekf.P @ h.T + r2)
            gain[[1, 3], :] = 0.0
            ekf.x = ekf.x + gain @ (z[:2] - _hx(ekf.x)[:2])
            i_kh = np.eye(4) - gain @ h
            ekf.P = i_kh @ ekf.P @ i_kh.T + gain @ r2 @ gain.T
        assert bool(tracks.has_azimuth[0]) == (angles != "none")
        state = np.array([tracks.x[0], tracks.y[0], tracks.vx[0], tracks.vy[0]])
        np.testing.assert_allclose(state, ekf.x[:, 0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(tracks.covariance[0], ekf.P, rtol=1e-7, atol=1e-12)


def test_manoeuvre_adaptation_follows_a_braking_lead():
    """Lead brakes at 6 m/s^2: the adaptive track keeps its id and follows the range rate."""

    def run(cfg, seed):
        rng = np.random.default_rng(seed)
        tracker = KalmanTracker(DT, cfg)
        x, v = 50.0, -3.0
        errors, ids = [], set()
        for k in range(100):
            if k >= 40:
                v -= 6.0 * DT
            x += v * DT
            tracks = tracker.update(detections((x, 0.4, v, 0.0), rng)[0])
            if k >= 10:
                conf = tracks.select(tracks.confirmed)
                ids.update(conf.id.tolist())
                if k >= 50 and len(conf):
                    errors.append(conf.range_rate_mps[0] - v)
        return rms(errors), ids

    quiet_only = TrackerConfig(maneuver_accel_sigma_mps2=CFG.process_accel_sigma_mps2)
    for seed in range(3):
        err, ids = run(CFG, seed)
        assert len(ids) == 1  # never lost nor duplicated
        assert err < 2.5 * SIG_RR
        lagging, quiet_ids = run(quiet_only, seed)
        # without adaptation the track lags the braking, or loses it and starts again
        assert lagging > 2.0 * err or len(quiet_ids) > 1


def test_dtheta_dr_matches_the_geometry_and_is_guarded_at_zero_range_rate():
    # A point target, seen from anywhere (it ends 0.5 m ahead, 1 m aside, outside any
    # +-10 deg view): the point model (no face clipped by the field of view).
    rng = np.random.default_rng(3)
    tracker = KalmanTracker(DT, TrackerConfig(face_width_m=0.0))
    for k in range(80):
        truth = constant_velocity(40.0, 3.0, -10.0, -0.5, k)
        tracks = tracker.update(detections(truth, rng)[0])
    x, y, vx, vy = truth
    r, rr, _ = polar(x, y, vx, vy)
    expected = (x * vy - y * vx) / (r[0] ** 2 * rr[0])
    assert tracks.dtheta_dr[0] == pytest.approx(expected, abs=0.1 * abs(expected))
    assert tracks.azimuth_rad[0] == pytest.approx(math.atan2(y, x), abs=3 * SIG_AZ)

    tracker.reset()
    for _ in range(40):  # same speed as the ego: dR/dt ~ 0
        tracks = tracker.update(detections((30.0, 1.0, 0.0, 0.0), rng)[0])
    assert abs(tracks.range_rate_mps[0]) < CFG.dtheta_dr_min_range_rate_mps
    assert tracks.dtheta_dr[0] == 0.0


# --------------------------------------------------------------- association


@pytest.mark.parametrize("seed", range(5))
def test_two_targets_crossing_close_keep_their_ids(seed, monkeypatch):
    # Point targets (no extent). Same range rate; 0.3 m (3 sigma) apart in range;
    # they swap sides laterally at t = 2 s, where their azimuths coincide: around
    # the crossing each detection falls inside both gates and the joint assignment
    # decides. (No two road users fit 0.3 m apart side by side, so the merge rule
    # would take them for one; this test of the assignment turns it off.)
    ambiguous = []

    def spy(cost):
        ambiguous.append(bool(((cost < 1e8).sum(axis=1) > 1).any()))
        return linear_sum_assignment(cost)

    monkeypatch.setattr(tracking, "linear_sum_assignment", spy)
    rng = np.random.default_rng(seed)
    tracker = KalmanTracker(DT, replace(POINT, merge_lateral_m=0.0))
    a0, b0 = (40.0, -2.0, -5.0, 1.0), (40.3, 2.0, -5.0, -1.0)
    id_a = id_b = None
    for k in range(80):
        a, b = constant_velocity(*a0, k), constant_velocity(*b0, k)
        truth = tuple(np.array([ai, bi]) for ai, bi in zip(a, b, strict=True))
        tracks = tracker.update(detections(truth, rng, config=POINT)[0])
        if k == 10:
            id_a, id_b = (
                nearest_confirmed(tracks, a[0], a[1]),
                nearest_confirmed(tracks, b[0], b[1]),
            )
            assert id_a != id_b
        if k > 10:
            assert tracks.confirmed.sum() == 2
            assert nearest_confirmed(tracks, a[0], a[1]) == id_a
            assert nearest_confirmed(tracks, b[0], b[1]) == id_b
    end = {int(i): float(y) for i, y in zip(tracks.id, tracks.y, strict=True)}
    assert end[id_a] == pytest.approx(a[1], abs=0.3) and end[id_b] == pytest.approx(b[1], abs=0.3)
    assert sum(ambiguous) >= 2  # the crossing really was ambiguous for the gates


def face_detections(cars, rng, spread=1.2) -> Detections:
    """A wide car's detections as the fmcw_dbf radar returns them: per cycle one or
    two (70 %) from anywhere across its 1.8 m rear face (lateral offsets from the
    centre line up to ``spread``, glint included: the radar's reach 1.9 m), all at
    the car's range and range rate (a split group shares its beat), and only those
    inside its +-10 deg field of view (``CFG.fov_half_angle_deg``). ``cars``:
    (x, y, vx, vy) tuples."""
    r_l, rr_l, az_l = [], [], []
    tan_fov = math.tan(math.radians(CFG.fov_half_angle_deg))
    for x, y, vx, vy in cars:
        r, rr, _ = polar(x, y, vx, vy)
        two = rng.random() < 0.7
        offsets = [-rng.uniform(0.2, spread), rng.uniform(0.2, spread)] if two else [
            rng.uniform(-spread, spread)]
        for off in offsets:
            if abs(y + off) > x * tan_fov:
                continue
            r_l.append(r[0] + SIG_R * rng.standard_normal())
            rr_l.append(rr[0] + SIG_RR * rng.standard_normal())
            az_l.append(math.atan2(y + off, x) + SIG_AZ * rng.standard_normal())
    n = len(r_l)
    return Detections(np.array(r_l), np.array(rr_l), np.array(az_l), np.full(n, 30.0))


@pytest.mark.parametrize("seed", range(3))
def test_a_wide_car_is_one_track_on_its_centre_line_with_a_steady_lateral_speed(seed):
    # A stopped car in the adjacent lane (y = 3.5 m) approached at 80 km/h from
    # 89 m. Taking each detection for the car's centre (angle noise alone), the
    # filter saw the face's spread as lateral motion (+-2-6 m/s), detections from
    # the car's other half fell outside the gate and started extra tracks, and
    # those coasted into the ego's path (fmcw_dbf, FA_adjacent_stopped_80kph).
    # From 25 m in the field of view shows only the face's inner part (to 15.6 m,
    # cycle 66, where it leaves the view): the track keeps its centre line there too.
    rng = np.random.default_rng(seed)
    tracker = KalmanTracker(DT)
    ids, y_err, vy_err = set(), [], []
    for k in range(66):
        car = constant_velocity(89.0, 3.5, -22.2, 0.0, k)
        tracks = tracker.update(face_detections([car], rng))
        conf = tracks.select(tracks.confirmed)
        ids.update(conf.id.tolist())
        if k >= 20:
            assert len(conf) == 1
            y_err.append(conf.y[0] - 3.5)
            vy_err.append(conf.vy[0])
    assert len(ids) == 1
    assert rms(y_err) < 0.3 and max(map(abs, y_err)) < 0.8
    assert rms(vy_err) < 0.3


def test_two_wide_cars_abreast_stay_two_tracks_on_their_own_centre_lines():
    # The gated detections a track was not assigned join the nearest track only:
    # two cars 3.5 m apart at one range and speed are never averaged together.
    rng = np.random.default_rng(5)
    tracker = KalmanTracker(DT)
    for k in range(80):
        cars = [constant_velocity(40.0, 0.0, -5.0, 0.0, k),
                constant_velocity(40.0, 3.5, -5.0, 0.0, k)]
        tracks = tracker.update(face_detections(cars, rng))
        if k >= 20:
            conf = tracks.select(tracks.confirmed)
            assert len(conf) == 2
            assert sorted(conf.y) == pytest.approx([0.0, 3.5], abs=0.8)


@pytest.mark.parametrize("seed", range(6))
def test_two_parked_cars_seen_in_turn_make_no_track_between_them(seed):
    # Two parked cars 6.3 m apart at one range (FA_parked_cars), which the radar
    # reports one at a time - in turn while they are first seen, then at random -
    # or neither (fmcw_dbf at 20-45 m: 25 %, 30 %, 45 % of cycles; it drops the
    # weaker of two echoes of one beat). A young track's chi-square gate spans
    # +-4 m laterally; the extent bound keeps it from taking the other car's
    # detections, which put a confirmed track between the cars, in the ego's path.
    rng = np.random.default_rng(seed)
    tracker = KalmanTracker(DT)
    for k in range(40):
        cars = [constant_velocity(60.0, y, -22.2, 0.0, k) for y in (3.15, -3.15)]
        pick = k % 2 if k < 6 else rng.choice(3, p=[0.3, 0.3, 0.4])  # left, right, neither
        tracks = tracker.update(face_detections(cars[pick:pick + 1], rng, spread=1.5))
        conf = tracks.select(tracks.confirmed)
        assert np.all(np.abs(conf.y) > 1.5), conf.as_table()


def test_poisson_clutter_makes_no_confirmed_false_track():
    # Clutter density CLUTTER_DENSITY ~ 4e-3 per (m * m/s * rad), 30 per cycle.
    rng = np.random.default_rng(11)
    tracker = KalmanTracker(DT)
    true_ids = set()
    for k in range(200):
        truth = constant_velocity(90.0, 0.8, -4.0, 0.0, k)
        tracks = tracker.update(detections(truth, rng, clutter_rate=CLUTTER_PER_CYCLE)[0])
        conf = tracks.select(tracks.confirmed)
        near = np.hypot(conf.x - truth[0], conf.y - truth[1]) < 2.0
        assert near.all(), f"false confirmed track at cycle {k}:\n{conf.select(~near).as_table()}"
        true_ids.update(conf.id.tolist())
    assert len(true_ids) == 1  # and the real target is tracked throughout under one id
    assert 1e-3 < CLUTTER_DENSITY < 1e-2


def test_the_same_clutter_is_confirmed_without_m_of_n():
    """Control for the clutter test: with 1-of-1 confirmation clutter does become tracks."""
    rng = np.random.default_rng(11)
    tracker = KalmanTracker(DT, TrackerConfig(confirm_m=1, confirm_n=1))
    false_tracks = 0
    for k in range(20):
        truth = constant_velocity(90.0, 0.8, -4.0, 0.0, k)
        tracks = tracker.update(detections(truth, rng, clutter_rate=CLUTTER_PER_CYCLE)[0])
        conf = tracks.select(tracks.confirmed)
        false_tracks += int((np.hypot(conf.x - truth[0], conf.y - truth[1]) > 2.0).sum())
    assert false_tracks > 100


@pytest.mark.parametrize("seed", range(4))
def test_track_survives_detection_probability_0_7(seed):
    rng = np.random.default_rng(seed)
    tracker = KalmanTracker(DT)
    ids = set()
    for k in range(200):
        truth = constant_velocity(80.0, -1.0, -3.0, 0.1, k)
        tracks = tracker.update(detections(truth, rng, p_detect=0.7)[0])
        if k >= 20:
            conf = tracks.select(tracks.confirmed)
            assert len(conf) == 1, f"cycle {k}: {len(conf)} confirmed tracks"
            ids.add(int(conf.id[0]))
    assert len(ids) == 1
    assert tracks.hits[tracks.confirmed][0] < tracks.age[tracks.confirmed][0]  # it did coast


def test_track_is_deleted_after_max_coast_misses():
    rng = np.random.default_rng(0)
    tracker = KalmanTracker(DT)
    for k in range(20):
        tracker.update(detections(constant_velocity(50.0, 0.0, -5.0, 0.0, k), rng)[0])
    empty = Detections.empty()
    for miss in range(1, CFG.max_coast_misses + 1):
        tracks = tracker.update(empty)
        assert len(tracks) == 1 and tracks.misses[0] == miss  # coasting
    assert len(tracker.update(empty)) == 0


def test_tentative_track_needs_m_of_n():
    rng = np.random.default_rng(0)
    cfg = TrackerConfig(confirm_m=3, confirm_n=4)
    truth = (50.0, 0.0, 0.0, 0.0)
    pattern = [True, False, True, True]  # 3 of 4: confirmed on the 4th cycle
    tracker = KalmanTracker(DT, cfg)
    for k, seen in enumerate(pattern):
        tracks = tracker.update(detections(truth, rng)[0] if seen else Detections.empty())
        assert bool(tracks.confirmed.any()) == (k == 3)
    tracker.reset()
    for seen in [True, False, False]:  # can no longer reach 3 hits by cycle 4: deleted
        tracks = tracker.update(detections(truth, rng)[0] if seen else Detections.empty())
    assert len(tracks) == 0


def test_ids_are_stable_ascending_and_restart_on_reset():
    rng = np.random.default_rng(0)
    tracker = KalmanTracker(DT)
    truth = (np.array([30.0, 60.0]), np.array([0.0, 3.0]), np.zeros(2), np.zeros(2))
    for _ in range(5):
        tracks = tracker.update(detections(truth, rng)[0])
    assert tracks.id.tolist() == [1, 2]
    assert tracks.id.dtype == np.int64 and tracks.age.tolist() == [4, 4]
    tracker.reset()
    assert len(tracker.tracks) == 0
    assert tracker.update(detections(truth, rng)[0]).id.tolist() == [1, 2]


def test_max_tracks_caps_births():
    rng = np.random.default_rng(0)
    tracker = KalmanTracker(DT, TrackerConfig(max_tracks=5))
    n = 12
    truth = (np.linspace(20, 100, n), np.zeros(n), np.zeros(n), np.zeros(n))
    tracks = tracker.update(detections(truth, rng)[0])
    assert len(tracks) == 5


# ---------------------------------------------------------------- range only


def test_range_only_tracks_from_nan_azimuth_detections():
    track_rr, raw_rr = [], []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        tracker = KalmanTracker(DT)
        for k in range(60):
            truth = (
                np.array([30.0, 70.0]) + np.array([-6.0, 2.0]) * k * DT,
                np.zeros(2),
                np.array([-6.0, 2.0]),
                np.zeros(2),
            )
            dets, _ = detections(truth, rng, with_azimuth=False)
            tracks = tracker.update(dets)
            if k >= 20:
                assert len(tracks) == 2 and tracks.confirmed.all()
                track_rr.extend(tracks.range_rate_mps - truth[2])
                raw_rr.extend(np.sort(dets.range_rate_mps) - np.sort(truth[2]))
    assert not tracks.has_azimuth.any()
    for name in ("y", "vy", "azimuth_rad", "dtheta_dr"):
        assert (getattr(tracks, name) == 0.0).all(), name
    assert (tracks.covariance[:, [1, 3], :] == 0).all()
    assert (tracks.covariance[:, :, [1, 3]] == 0).all()
    assert np.allclose(tracks.range_m, truth[0], atol=5 * SIG_R)
    assert rms(track_rr) <= 0.5 * rms(raw_rr)


def test_range_only_track_becomes_a_full_track_on_an_azimuth_detection():
    rng = np.random.default_rng(0)
    tracker = KalmanTracker(DT)
    for k in range(10):
        truth = constant_velocity(40.0, 2.0, -5.0, 0.0, k)
        tracks = tracker.update(detections(truth, rng, with_azimuth=False)[0])
    first_id = int(tracks.id[0])
    assert not tracks.has_azimuth[0]
    for k in range(10, 30):
        truth = constant_velocity(40.0, 2.0, -5.0, 0.0, k)
        tracks = tracker.update(detections(truth, rng)[0])
    assert len(tracks) == 1 and tracks.id[0] == first_id and tracks.has_azimuth[0]
    assert tracks.y[0] == pytest.approx(truth[1], abs=0.3)
    # and a full track updated by an angle-less detection keeps its lateral estimate
    y_before = tracks.y[0]
    tracks = tracker.update(
        detections(constant_velocity(40.0, 2.0, -5.0, 0.0, 30), rng, with_azimuth=False)[0]
    )
    assert tracks.has_azimuth[0] and tracks.misses[0] == 0
    assert tracks.y[0] == pytest.approx(y_before, abs=0.05)


# ---------------------------------------------------------------- validation


def test_per_radar_measurement_noise():
    """Each radar declares its errors; TrackerConfig.for_radar takes them over."""
    from radar import DualAntennaRadar, FmcwDbfConfig, FmcwDbfRadar, MfcwRadar
    from radar.base import MeasurementNoise

    fmcw = TrackerConfig.for_radar(FmcwDbfRadar().measurement_noise())
    assert fmcw == TrackerConfig()  # the defaults are the FMCW radar's
    mfcw_noise = MfcwRadar().measurement_noise()
    assert not mfcw_noise.measures_azimuth
    mfcw = TrackerConfig.for_radar(mfcw_noise, confirm_m=2)
    assert mfcw.azimuth_sigma_deg == CFG.azimuth_sigma_deg and mfcw.confirm_m == 2
    assert mfcw.range_variance(100.0) == pytest.approx(0.05**2 + 1.7**2)
    dual = TrackerConfig.for_radar(DualAntennaRadar().measurement_noise())
    assert dual.extent_sigma_m == 1.5 and dual.max_lateral_innovation_m == 2.5
    # the near-range face model clips with each radar's own view (+-15 deg here, not 10)
    assert dual.fov_half_angle_deg == DualAntennaRadar().config.fov_deg == 15.0
    wide = FmcwDbfRadar(FmcwDbfConfig(fov_half_angle_deg=8.0)).measurement_noise()
    assert TrackerConfig.for_radar(wide).fov_half_angle_deg == pytest.approx(8.0)
    # the SNR part grows as R^2: four times the sigma at twice the range
    grow = np.sqrt(dual.range_variance(np.array([50.0, 100.0])) - dual.range_sigma_m**2)
    assert grow[1] == pytest.approx(4.0 * grow[0])
    with pytest.raises(ValueError, match="MeasurementNoise"):
        TrackerConfig.for_radar({"range_sigma_m": 0.1})
    with pytest.raises(ValueError, match="range_sigma_at_100m_m"):
        MeasurementNoise(range_sigma_at_100m_m=-1.0)
    with pytest.raises(ValueError, match="half_field_of_view_deg"):
        MeasurementNoise(half_field_of_view_deg=90.0)


def test_gate_threshold_is_the_chi_square_quantile():
    cfg = TrackerConfig(gate_probability=0.99)
    assert cfg.gate_threshold(3) == pytest.approx(chi2.ppf(0.99, 3))
    assert cfg.gate_threshold(2) == pytest.approx(chi2.ppf(0.99, 2))


@pytest.mark.parametrize(
    "field, kwargs",
    [
        ("range_sigma_m", dict(range_sigma_m=0.0)),
        ("range_rate_sigma_mps", dict(range_rate_sigma_mps=float("nan"))),
        ("azimuth_sigma_deg", dict(azimuth_sigma_deg=-0.1)),
        ("process_accel_sigma_mps2", dict(process_accel_sigma_mps2="1")),
        ("maneuver_accel_sigma_mps2", dict(maneuver_accel_sigma_mps2=0.1)),
        ("maneuver_nis_smoothing", dict(maneuver_nis_smoothing=0.0)),
        ("gate_probability", dict(gate_probability=1.0)),
        ("confirm_m", dict(confirm_m=5, confirm_n=4)),
        ("confirm_n", dict(confirm_n=0)),
        ("max_coast_misses", dict(max_coast_misses=-1)),
        ("max_coast_misses", dict(max_coast_misses=2.5)),
        ("max_tracks", dict(max_tracks=0)),
        ("init_lateral_speed_sigma_mps", dict(init_lateral_speed_sigma_mps=float("inf"))),
        ("extent_sigma_m", dict(extent_sigma_m=-0.1)),
        ("range_sigma_at_100m_m", dict(range_sigma_at_100m_m=-0.1)),
        ("azimuth_sigma_at_100m_deg", dict(azimuth_sigma_at_100m_deg=31.0)),
        ("max_lateral_innovation_m", dict(max_lateral_innovation_m=0.0)),
        ("merge_lateral_m", dict(merge_lateral_m=float("nan"))),
        ("merge_range_m", dict(merge_range_m=-1.0)),
        ("merge_range_rate_mps", dict(merge_range_rate_mps=11.0)),
    ],
)
def test_bad_config_names_the_field(field, kwargs):
    with pytest.raises(ValueError, match=field):
        TrackerConfig(**kwargs)


def test_bad_tracker_arguments():
    with pytest.raises(ValueError, match="dt"):
        KalmanTracker(dt=0.0)
    with pytest.raises(ValueError, match="TrackerConfig"):
        KalmanTracker(DT, config={"confirm_m": 2})


@pytest.mark.parametrize(
    "bad, match",
    [
        ("not detections", "Detections"),
        (np.array([[40.0, -5.0, 0.0]]), "Detections"),
        (Detections([np.nan], [0.0], [0.0], [10.0]), "range_m"),
        (Detections([-1.0], [0.0], [0.0], [10.0]), "range_m"),
        (Detections([10.0], [np.inf], [0.0], [10.0]), "range_rate_mps"),
        (Detections([10.0], [0.0], [np.inf], [10.0]), "azimuth_rad"),
        (Detections([10.0], [0.0], [4.0], [10.0]), "azimuth_rad"),
    ],
)
def test_bad_input_is_a_clear_error(bad, match):
    with pytest.raises(ValueError, match=match):
        KalmanTracker(DT).update(bad)


def test_tracks_struct():
    empty = Tracks.empty()
    assert len(empty) == 0 and empty.covariance.shape == (0, 4, 4)
    rng = np.random.default_rng(0)
    tracker = KalmanTracker(DT)
    truth = (np.array([30.0, 60.0]), np.array([0.0, 3.0]), np.zeros(2), np.zeros(2))
    for _ in range(3):
        tracks = tracker.update(detections(truth, rng)[0])
    assert tracks.confirmed.dtype == bool and tracks.has_azimuth.dtype == bool
    one = tracks.select(tracks.id == 2)
    assert len(one) == 1 and one.x[0] == tracks.x[1] and one.covariance.shape == (1, 4, 4)
    assert "range_m" in tracks.as_table()
    with pytest.raises(ValueError, match="covariance"):
        Tracks(
            *(getattr(one, f) for f in one.__dataclass_fields__ if f != "covariance"),
            np.zeros((1, 3, 3)),
        )
    # tracks handed out are snapshots: later updates do not change them
    x_before = tracks.x.copy()
    tracker.update(detections(truth, rng)[0])
    assert np.array_equal(tracks.x, x_before)


def test_star_assignment_equals_scipy_or_defers_to_it():
    """``_assign_stars`` gives scipy's assignment wherever it answers, and answers the
    common conflicts (a track with two detections, a detection in two gates)."""
    from radar.tracking import _BIG_COST, _assign_stars

    rng = np.random.default_rng(11)
    answered = 0
    for trial in range(300):
        n, m = rng.integers(1, 7), rng.integers(1, 7)
        gated = rng.uniform(size=(n, m)) < (0.15 if trial % 2 else 0.35)
        cost = rng.normal(0.0, 3.0, (n, m))
        assigned = np.full(n, -7)
        if not _assign_stars(gated, cost, assigned):
            continue
        answered += 1
        rows, cols = linear_sum_assignment(np.where(gated, cost, _BIG_COST))
        want = np.full(n, -1)
        ok = gated[rows, cols]
        want[rows[ok]] = cols[ok]
        np.testing.assert_array_equal(assigned, want, err_msg=f"trial {trial}")
    assert 100 < answered < 300  # stars answered, other conflicts left to scipy
    # A tie within _STAR_TIE is left to scipy.
    gated = np.array([[True, True]])
    assert not _assign_stars(gated, np.array([[1.0, 1.0 + 1e-6]]), np.empty(1, np.int64))
    assert _assign_stars(gated, np.array([[1.0, 1.5]]), out := np.empty(1, np.int64))
    assert out[0] == 0


def test_scipy_assignment_overwrites_what_the_star_pass_left():
    """Where ``_assign_stars`` gives up, ``_assign`` decides every track afresh: whatever
    the star pass (or anything else) left in ``assigned`` never survives, so no
    detection is assigned to two tracks."""
    from radar.tracking import _BIG_COST, _assign, _assign_stars

    rng = np.random.default_rng(12)
    deferred = 0
    for trial in range(300):
        n, m = rng.integers(2, 7), rng.integers(1, 7)
        gated = rng.uniform(size=(n, m)) < 0.45
        cost = rng.normal(0.0, 3.0, (n, m))
        rows, cols = linear_sum_assignment(np.where(gated, cost, _BIG_COST))
        want = np.full(n, -1)
        ok = gated[rows, cols]
        want[rows[ok]] = cols[ok]
        star = np.full(n, -1, np.int64)
        if not _assign_stars(gated, cost, star):
            deferred += 1
            for left in (star, rng.integers(0, m, n)):  # the star pass's leftovers, or junk
                assigned = left.copy()
                _assign(gated, cost, assigned)
                np.testing.assert_array_equal(assigned, want, err_msg=f"trial {trial}")
                used = assigned[assigned >= 0]
                assert used.size == np.unique(used).size
    assert deferred > 50


def test_load_kernels_reaches_the_assignment_path_and_leaves_the_tracker_alone():
    tracker = KalmanTracker(dt=0.05)
    before = tracker.update(Detections([40.0], [-5.0], [0.01], [20.0]))
    assert tracker.load_kernels()
    # The scratch cycles ran on another tracker: this one's tracks, ids and clock stay.
    assert tracker._ambiguous_cycles == 0
    after = tracker.update(Detections([40.0], [-5.0], [0.01], [20.0]))
    assert len(before) == len(after) == 1
    assert after.id[0] == before.id[0] and after.hits[0] == before.hits[0] + 1
