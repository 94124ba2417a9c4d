"""radar.interference: the compiled burst detector against its numpy reference form, and the
repair touching only the rows it flags."""

import math

import numpy as np
import pytest

from radar.interference import (
    MitigationConfig,
    burst_flags_numpy,
    corrupted_samples,
    mitigate,
    with_guard,
)


def _reference_flags(signal: np.ndarray, config: MitigationConfig) -> np.ndarray:
    """The detector in numpy: every row's median taken, no pre-test."""
    return with_guard(burst_flags_numpy(signal, config), config.guard_samples)


def _rows(rng, k, n, rows=20):
    """Noise, a few tones of random level, sparse impulses and an all-zero row: rows where
    the median pre-test passes and rows where the median must be taken."""
    t = np.arange(n)
    x = rng.standard_normal((rows, k, n)) + 1j * rng.standard_normal((rows, k, n))
    for _ in range(int(rng.integers(0, 4))):
        x += rng.uniform(0, 300) * np.exp(2j * np.pi * (rng.uniform(-0.4, 0.4) * t
                                                        + rng.uniform(0, 1, (1, k, 1))))
    burst = rng.random((rows, 1, n)) < 0.03
    x = x + burst * rng.uniform(0, 30) * np.exp(2j * np.pi * rng.random(x.shape))
    x[0] = 0.0
    return x


@pytest.mark.parametrize("dtype", [np.complex64, np.complex128])
def test_compiled_detector_flags_exactly_what_the_numpy_form_flags(dtype):
    rng = np.random.default_rng(7)
    flagged = 0
    for trial in range(60):
        k = int(rng.choice([1, 2, 8]))
        n = int(rng.choice([16, 125, 128]))
        x = _rows(rng, k, n).astype(dtype)
        for method in ("zero", "interpolate"):
            cfg = MitigationConfig(method=method, threshold=float(rng.choice([20.0, 4.0, 2.5])),
                                   guard_samples=int(rng.integers(0, 3)))
            want = _reference_flags(x, cfg)
            assert np.array_equal(corrupted_samples(x, cfg), want), (trial, k, n, method)
            flagged += int(want.any(axis=-1).sum())
    assert flagged > 100  # the medians were needed, not only the pre-test


def test_repair_touches_only_flagged_rows_and_a_frame_is_repaired_as_alone():
    rng = np.random.default_rng(3)
    n, k = 128, 8
    x = ((rng.standard_normal((6, 2, k, n)) + 1j * rng.standard_normal((6, 2, k, n)))
         * math.sqrt(0.5)).astype(np.complex64)
    x[2, 1, :, 40] += 400.0 * np.exp(2j * np.pi * 0.1 * np.arange(k))  # a burst
    x[4, 0, :, 90:93] += 300.0
    cfg = MitigationConfig(method="interpolate", pulse_bandwidth=0.77)
    out, frac = mitigate(x, cfg)
    hit_rows = frac > 0
    assert hit_rows[2, 1] and hit_rows[4, 0]
    assert np.array_equal(out[~hit_rows], x[~hit_rows])  # bit for bit
    assert np.abs(out[2, 1, :, 40]).max() < 20.0
    for f in (2, 4):
        alone, _ = mitigate(x[f:f + 1], cfg)
        assert np.array_equal(alone[0], out[f])
