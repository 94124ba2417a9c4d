"""radar.testing: matching, readable failures, any radar (NaN azimuth skips the angle check)."""

import math
from collections.abc import Sequence

import numpy as np
import pytest

import radar
from radar import Detections, Scene, Target, testing
from radar.base import RadarFrontEnd


class ScriptedRadar(RadarFrontEnd):
    """A test double: reports given detections whatever the signal (to exercise the helpers)."""

    signal_ndim = 1

    def __init__(self, detections: Detections):
        self._dets = detections

    @property
    def cycle_time_s(self) -> float:
        return 0.05

    half_field_of_view_rad = 0.17

    def _synthesize_batch(self, scenes: Sequence[Scene], rng: np.random.Generator) -> np.ndarray:
        return np.zeros((len(scenes), 4), np.complex64)

    def _process_batch(self, signals, return_intermediate):
        out = [self._dets for _ in range(signals.shape[0])]
        return (out, [None] * len(out)) if return_intermediate else out


SCENE = Scene([Target(40.0, 0.0, -8.0, 0.0, 10.0), Target(60.0, 3.0, 0.0, 0.0, 10.0)])


def dets_for(rows):
    r, v, a, s = (np.array(c, dtype=float) for c in zip(*rows, strict=True)) if rows else (
        np.zeros(0),) * 4
    return Detections(r, v, a, s)


def truth_row(t, dr=0.0, dv=0.0, da=0.0, snr=30.0):
    return (t.range_m + dr, t.range_rate_mps + dv, t.azimuth_rad + da, snr)


def test_testing_is_reachable_as_radar_testing():
    assert radar.testing is testing


def test_matching_is_one_to_one_with_errors():
    a, b = SCENE.targets
    d = dets_for([truth_row(b, dr=0.1), truth_row(a, dv=-0.2, da=math.radians(0.1))])
    table = testing.match_detections(SCENE, d)
    assert table.ok
    assert [(m.target, m.detection) for m in table.matches] == [(0, 1), (1, 0)]
    np.testing.assert_allclose(table.errors()[:, :2], [[0.0, -0.2], [0.1, 0.0]], atol=1e-9)


def test_missed_and_ghost_appear_in_a_readable_failure():
    a, _ = SCENE.targets
    ghost = (90.0, 5.0, 0.05, 12.0)
    d = dets_for([truth_row(a, dr=0.4), ghost])
    with pytest.raises(AssertionError) as err:
        testing.assert_detects(ScriptedRadar(d), SCENE, np.random.default_rng(0),
                               range_tol=0.5, rate_tol=0.5)
    text = str(err.value)
    assert "ScriptedRadar" in text
    assert "1 matched, 1 missed, 1 ghost" in text
    assert "missed targets" in text and "ghosts" in text
    assert "+0.400" in text  # the match's range error
    assert "90.000" in text  # the ghost's range


def test_out_of_tolerance_estimate_is_a_miss_plus_a_ghost_and_flagged():
    a, b = SCENE.targets
    d = dets_for([truth_row(a), truth_row(b, dr=0.8)])
    table = testing.match_detections(SCENE, d, range_tol=0.5)
    assert table.missed == (1,) and table.ghosts == (1,)
    assert "+0.800!" in str(table)


def test_nan_azimuth_skips_the_angle_check():
    a, b = SCENE.targets
    rows = [truth_row(a), truth_row(b)]
    d = Detections([r[0] for r in rows], [r[1] for r in rows], [np.nan, np.nan], [30, 30])
    table = testing.assert_detects(ScriptedRadar(d), SCENE, np.random.default_rng(0),
                                   azimuth_tol=math.radians(0.01))
    assert len(table.matches) == 2
    assert np.all(np.isnan(table.errors()[:, 2]))


def test_angle_is_checked_when_measured():
    a, b = SCENE.targets
    d = dets_for([truth_row(a, da=math.radians(2.0)), truth_row(b)])
    with pytest.raises(AssertionError, match="missed"):
        testing.assert_detects(ScriptedRadar(d), SCENE, np.random.default_rng(0),
                               azimuth_tol=math.radians(1.0))


def test_expected_subset_and_ghost_allowance():
    a, b = SCENE.targets
    d = dets_for([truth_row(a), (90.0, 0.0, 0.0, 12.0)])
    testing.assert_detects(ScriptedRadar(d), SCENE, np.random.default_rng(0), expected=[0],
                           max_ghosts=1)
    with pytest.raises(AssertionError):
        testing.assert_detects(ScriptedRadar(d), SCENE, np.random.default_rng(0), expected=[0])


def test_assert_no_ghosts():
    a, _ = SCENE.targets
    clean = ScriptedRadar(dets_for([truth_row(a)]))
    testing.assert_no_ghosts(clean, SCENE, np.random.default_rng(0))  # a miss is allowed
    haunted = ScriptedRadar(dets_for([truth_row(a), (15.0, 1.0, 0.0, 12.0)]))
    with pytest.raises(AssertionError, match="ghost"):
        testing.assert_no_ghosts(haunted, SCENE, np.random.default_rng(0))


def test_bad_arguments_name_themselves():
    with pytest.raises(ValueError, match="range_tol"):
        testing.match_detections(SCENE, Detections.empty(), range_tol=0.0)
    with pytest.raises(ValueError, match="expected"):
        testing.match_detections(SCENE, Detections.empty(), expected=[5])
    with pytest.raises(ValueError, match="detections"):
        testing.match_detections(SCENE, [1, 2])


def test_works_with_the_fmcw_radar():
    fmcw = radar.make_radar("fmcw_dbf")
    table = testing.assert_detects(fmcw, SCENE, np.random.default_rng(1), range_tol=0.3,
                                   rate_tol=0.3, azimuth_tol=math.radians(0.5))
    assert len(table.matches) == 2
