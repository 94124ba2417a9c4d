"""Up/down pairing of the FMCW-DBF radar (issue 13, item 5): one assignment per frame with
a no-pair option, and the stationary world's rate consistency against mispairs of posts.

The echo-level tests build the echoes of a frame by hand (beats from ranges and rates,
angles from the geometry) and run the radar's pairing stage on them; the scene-level
tests count mispairs from the detections' own beats (each detection carries the up and
down beat it was measured from).
"""

import math

import numpy as np

from radar import FmcwDbfRadar, Scene, Target, fmcw_pairing
from radar.fmcw_tables import EchoTable

RADAR = FmcwDbfRadar()
CFG = RADAR.config
EGO = 20.0  # m/s


def _echo_table(echoes: list[tuple[int, float, float, float, float]]) -> EchoTable:
    """(interval, range m, range rate m/s, azimuth deg, SNR dB) per echo, one frame."""
    iv = np.array([e[0] for e in echoes], np.int64)
    r, rr, az, snr_db = (np.array([e[k] for e in echoes]) for k in range(1, 5))
    fr, fd = CFG.range_to_beat_hz(r), CFG.speed_to_doppler_hz(-rr)
    n = len(echoes)
    return EchoTable(group=np.arange(n), frame=np.zeros(n, np.int64), interval=iv,
                     nu=np.where(iv == 0, fr - fd, fr + fd) / CFG.sample_rate_hz,
                     u=np.sin(np.radians(az)), snr=10.0 ** (snr_db / 10.0),
                     width_deg=np.full(n, 3.8), split=np.zeros(n, bool))


def _post(x: float, y: float = -3.8) -> tuple[float, float, float]:
    """Range, range rate and azimuth (deg) of a post at (x, y) seen at the ego speed."""
    r = math.hypot(x, y)
    return r, -EGO * x / r, math.degrees(math.atan2(y, x))


def _pair(echoes: EchoTable):
    power = np.zeros((1, 2, RADAR.beat_hz.size, RADAR.beam_angles_deg.size), np.float32)
    dets, _ = RADAR._pair_and_measure(echoes, 1, power)
    return dets[0]


def _row_with_lone_halves(snr_db: float = 25.0):
    """Posts at x = 30, 40, 50 and 55 m (both halves), one at 45 m that lost its down
    echo and one at 65 m that lost its up echo. The 55 m post's halves can each also
    pair with one of the lone halves (angles within the gate, equal levels)."""
    rows = []
    for x in (30.0, 40.0, 50.0, 55.0):
        r, rr, az = _post(x)
        rows += [(0, r, rr, az, snr_db), (1, r, rr, az, snr_db)]
    r, rr, az = _post(45.0)
    rows.append((0, r, rr, az, snr_db))
    r, rr, az = _post(65.0)
    rows.append((1, r, rr, az, snr_db))
    return rows


def test_competing_pairings_of_posts_prefer_the_stationary_consistent_one():
    # Main's assignment paired as many echoes as it could: the 55 m post's halves each
    # went to a lone half of its neighbours (two ghosts, rates off by about 4 m/s, the
    # 55 m post missed) instead of one consistent pair and two leftovers.
    dets = _pair(_echo_table(_row_with_lone_halves()))
    truth = [_post(x) for x in (30.0, 40.0, 50.0, 55.0)]
    assert len(dets) == 4
    for (r, rr, _), got_r, got_rr in zip(truth, dets.range_m, dets.range_rate_mps,
                                         strict=True):
        assert abs(got_r - r) < 0.05 and abs(got_rr - rr) < 0.05


def test_a_moving_target_among_posts_keeps_its_own_rate():
    # The stationary world is a preference, not a constraint: a car closing at 5 m/s at
    # 57 m, its angle between the posts', still pairs with its own rate.
    rows = _row_with_lone_halves()
    car = (57.0, -5.0, -3.6, 25.0)
    rows += [(0, *car), (1, *car)]
    dets = _pair(_echo_table(rows))
    hit = np.abs(dets.range_m - 57.0) < 0.1
    assert hit.sum() == 1
    assert abs(dets.range_rate_mps[hit][0] + 5.0) < 0.05


def test_a_mover_whose_echo_also_fits_a_post_keeps_its_own_pair():
    # A post at about the mover's angle whose up echo hides under the mover's (same up
    # beat): the mover's up echo with the post's down echo is exactly stationary. That
    # mix matches worse (0.9 tolerances apart, 3 dB) than the mover's own pair, which is
    # therefore not penalised as a rival of a stationary pair: the mover keeps its pair
    # (the checkpoint's penalty on every pair that shares an echo with a consistent one
    # paired the mix instead and lost the mover).
    rows = _row_with_lone_halves()
    r_m, rr_m, az_m = 57.0, -5.0, -3.0
    rows += [(0, r_m, rr_m, az_m, 25.0), (1, r_m, rr_m, az_m, 25.0)]
    echoes = _echo_table(rows)
    az_p = az_m + 0.9
    fb_up_m = CFG.range_to_beat_hz(r_m) - CFG.speed_to_doppler_hz(-rr_m)
    fd_p = CFG.speed_to_doppler_hz(EGO * math.cos(math.radians(az_p)))
    post_down = EchoTable(group=np.array([len(rows)]), frame=np.zeros(1, np.int64),
                          interval=np.ones(1, np.int64),
                          nu=np.array([fb_up_m + 2.0 * fd_p]) / CFG.sample_rate_hz,
                          u=np.sin(np.radians([az_p])), snr=np.array([10.0 ** 2.2]),
                          width_deg=np.full(1, 3.8), split=np.zeros(1, bool))
    both = EchoTable(**{k: np.concatenate([getattr(echoes, k), getattr(post_down, k)])
                        for k in echoes.__dataclass_fields__})
    dets = _pair(both)
    hit = np.abs(dets.range_m - r_m) < 0.1
    assert hit.sum() == 1
    assert abs(dets.range_rate_mps[hit][0] - rr_m) < 0.05


def test_weak_post_pairs_are_consistent_within_their_rate_noise():
    # A post pair at 12 dB is off the stationary speed by about 0.5 m/s from noise alone
    # (twice the Cramer-Rao bound of its rate); main's fixed 0.3 m/s tolerance did not
    # count it as stationary, so a mispair with a neighbour could win.
    speed = np.array([20.0, 20.0, 20.0, 20.5, 26.0])
    snr = np.full(5, 10.0 ** 1.2)
    stat, s_frame = RADAR._stationary_consistent(np.zeros(5, np.int64), speed, 1, snr, snr)
    assert stat.tolist() == [True, True, True, True, False]
    assert abs(s_frame[0] - 20.0) < 0.3
    # Strong echoes are held to the tight tolerance.
    strong = np.full(5, 1e4)
    stat, _ = RADAR._stationary_consistent(np.zeros(5, np.int64), speed, 1, strong, strong)
    assert stat.tolist() == [True, True, True, False, False]


def test_assignment_leaves_echoes_unpaired_rather_than_pair_them_badly():
    # One frame, up echoes 0, 1 and down echoes 0, 1: a good pair (0, 0) at cost 0.2,
    # or two poor ones (0, 1) and (1, 0) at 1.9 each. Paired as many as possible, the
    # two poor ones win; with a no-pair cost of 1 per echo, the good pair and two
    # leftovers (2.2 against 3.8) do.
    ci, cj = np.array([0, 0, 1]), np.array([0, 1, 0])
    cost = np.array([0.2, 1.9, 1.9])
    one = np.ones(1, np.int64) * 2
    zero = np.zeros(1, np.int64)
    frame_of_up = np.zeros(2, np.int64)
    pick = fmcw_pairing.assign_pairs(ci, cj, cost, frame_of_up, zero, zero, one, one, 1.0)
    assert pick.tolist() == [0]
    # A lone candidate is made below twice the no-pair cost, not above it.
    for c, made in ((1.9, True), (2.1, False)):
        got = fmcw_pairing.assign_pairs(np.array([0]), np.array([0]), np.array([c]),
                                        np.zeros(1, np.int64), zero, zero,
                                        np.ones(1, np.int64), np.ones(1, np.int64), 1.0)
        assert (got.size == 1) == made
    # Frames are independent: frame 1's candidates do not compete with frame 0's.
    got = fmcw_pairing.assign_pairs(
        np.array([0, 1]), np.array([0, 1]), np.array([0.5, 0.5]), np.array([0, 1]),
        np.array([0, 1]), np.array([0, 1]), np.array([1, 1]), np.array([1, 1]), 1.0)
    assert sorted(got.tolist()) == [0, 1]


def mispairs(scene: Scene, dets) -> int:
    """Detections whose up beat is one target's and down beat another's (within half a bin),
    and neither beat pair is one target's own."""
    fr = np.array([CFG.range_to_beat_hz(t.range_m) for t in scene])
    fd = np.array([CFG.speed_to_doppler_hz(-t.range_rate_mps) for t in scene])
    n = 0
    for bu, bd in zip(dets.extras["beat_up_hz"], dets.extras["beat_down_hz"], strict=True):
        iu = np.abs(bu - (fr - fd)) <= 0.5 * CFG.bin_hz
        idn = np.abs(bd - (fr + fd)) <= 0.5 * CFG.bin_hz
        n += bool(iu.any() and idn.any() and not (iu & idn).any())
    return n


def _posts_with_car(rng: np.random.Generator, frames: int, ego: float) -> list[Scene]:
    """A stopped car in lane at 50-65 m and -5 dBsm posts every 10 m at y = +-3.8 m."""
    scenes = []
    for _ in range(frames):
        r = rng.uniform(50.0, 65.0)
        posts = [Target(float(x), y, -ego, 0.0, -5.0)
                 for x in np.arange(5.0, 115.0, 10.0) + (r % 10.0) for y in (-3.8, 3.8)
                 if abs(math.degrees(math.atan2(y, x))) <= 9.5]
        scenes.append(Scene([Target(r, 0.0, -ego, 0.0, 10.0, width_m=1.8)] + posts))
    return scenes


def test_roadside_posts_at_50_65_m_are_not_mispaired_into_ghosts_at_wrong_rates():
    # Posts near the threshold at 50-65 m: main paired a post's half with a neighbouring
    # post's (10 m away) in 0.05-0.09 detections per frame (rate off by 3-6 m/s).
    n = frames = 0
    for seed, ego in ((20, 80.0 / 3.6), (21, 120.0 / 3.6)):
        rng = np.random.default_rng(seed)
        scenes = _posts_with_car(rng, 64, ego)
        for scene, dets in zip(scenes, RADAR.observe_batch(scenes, rng), strict=True):
            n += mispairs(scene, dets)
            frames += 1
    assert n / frames <= 0.03
