"""The per-cycle shortcuts of the FMCW chain give what the checked paths give.

The radar skips argument checks and conversions on its own data (issue 8's
per-call overhead): ``Detections.of_arrays``, ``noise.noise_unchecked``,
``fmcw_kernels.row_beats`` and ``RadarFrontEnd.observe`` without the batch
path's checks. Each is compared here with the checked form it replaces.
"""

from __future__ import annotations

import numpy as np
import pytest

from radar import fmcw_kernels
from radar.detections import Detections
from radar.noise import complex_noise, noise_unchecked
from radar.registry import make_radar
from radar.scene import Scene, Target


def _row_beats_reference(frame, interval, status, nu, nb):
    """The numpy form ``FmcwDbfRadar._row_beats`` had before the kernel."""
    keep = ((status == fmcw_kernels.GROUP_SINGLE) | (status == fmcw_kernels.GROUP_SUSPECT)
            ) & np.isfinite(nu)
    rows = (frame * 2 + interval)[keep]
    start = np.searchsorted(rows, np.arange(2 * nb + 1)).astype(np.int64)
    return start, np.ascontiguousarray(nu[keep], np.float64)


@pytest.mark.parametrize("seed", range(6))
def test_row_beats_equals_the_numpy_form(seed):
    rng = np.random.default_rng(seed)
    nb = int(rng.integers(1, 6))
    ng = int(rng.integers(0, 40))
    rows = np.sort(rng.integers(0, 2 * nb, ng))  # groups come in (frame, interval) order
    frame, interval = rows // 2, rows % 2
    status = rng.integers(0, 4, ng).astype(np.int64)
    nu = rng.normal(size=ng)
    nu[rng.random(ng) < 0.2] = np.nan
    got = fmcw_kernels.row_beats(frame, interval, status, nu, nb)
    want = _row_beats_reference(frame, interval, status, nu, nb)
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype and np.array_equal(g, w)


def test_of_arrays_matches_the_checked_constructor():
    r, v, a, s = (np.arange(3.0) + k for k in range(4))
    fast = Detections.of_arrays(r, v, a, s, {"split": np.zeros(3, bool)})
    slow = Detections(r, v, a, s, {"split": np.zeros(3, bool)})
    for name in ("range_m", "range_rate_mps", "azimuth_rad", "snr_db"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name))
    assert len(fast) == 3 and Detections.of_arrays(r, v, a, s).extras == {}
    assert len(Detections.empty()) == 0


def test_fmcw_detections_keep_the_of_arrays_contract():
    """The FMCW radar hands its kernel columns to ``of_arrays``: 1-D float64, one length."""
    rdr = make_radar("fmcw_dbf")
    scene = Scene([Target(x=40.0, y=0.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8),
                   Target(x=25.0, y=-4.0, vx=-20.0, vy=0.0, rcs_dbsm=-10.0)])
    dets = rdr.observe_batch([scene, Scene([]), scene], np.random.default_rng(3))
    assert len(dets[0]) >= 1 and len(dets[1]) == 0
    for d in dets:
        for name in ("range_m", "range_rate_mps", "azimuth_rad", "snr_db"):
            arr = getattr(d, name)
            assert arr.dtype == np.float64 and arr.ndim == 1 and arr.size == len(d)
        assert all(np.asarray(x).shape == (len(d),) for x in d.extras.values())


def test_noise_unchecked_draws_what_complex_noise_draws():
    a = complex_noise(np.random.default_rng(9), (2, 2, 8, 128), 3.5)
    b = noise_unchecked(np.random.default_rng(9), (2, 2, 8, 128), 3.5)
    assert a.dtype == b.dtype == np.complex64 and np.array_equal(a, b)


def test_observe_is_the_batch_of_one():
    rdr = make_radar("fmcw_dbf")
    scene = Scene([Target(x=30.0, y=1.0, vx=-3.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8)])
    one = rdr.observe(scene, np.random.default_rng(4))
    batch = rdr.observe_batch([scene], np.random.default_rng(4))[0]
    per_scene = rdr.observe(scene, [np.random.default_rng(4)])
    for d in (batch, per_scene):
        for name in ("range_m", "range_rate_mps", "azimuth_rad", "snr_db"):
            assert np.array_equal(getattr(one, name), getattr(d, name))
    with pytest.raises(ValueError, match="scene must be a radar.Scene"):
        rdr.observe([scene], np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"scenes\[1\] must be a radar.Scene"):
        rdr.observe_batch([scene, "road"], np.random.default_rng(0))
