"""The two-beat fit's pruned pair scan picks what the exhaustive scan picks, bit for bit."""

import numpy as np
import pytest

from radar.fmcw_kernels import _grid_pair, _tone, _tone_columns, _tones, _two_tone_power

N, K = 128, 8
TIME = np.arange(N) - (N - 1) / 2.0
GRID = np.arange(-1.5, 1.501, 0.05)


def _exhaustive(z, p, nus, grid_bins, min_sep_bins, max_cancellation):
    """The scan the kernel replaced: every admissible pair, the first of equal maxima."""
    best, bi, bj = -1.0, -1, -1
    for i in range(nus.size):
        for j in range(i + 1, nus.size):
            if grid_bins[j] - grid_bins[i] < min_sep_bins:
                continue
            jj = _two_tone_power(z[i], z[j], p[i], p[j], nus[j] - nus[i], N, max_cancellation)
            if jj > best:
                best, bi, bj = jj, i, j
    return bi, bj, best


def _samples(rng, beats, amps, noise):
    """K x N complex64 samples: tones at ``beats`` (cycles per sample) with random
    spatial signatures, plus complex white noise."""
    x = noise * (rng.standard_normal((K, N)) + 1j * rng.standard_normal((K, N)))
    for nu, a in zip(beats, amps, strict=True):
        sig = a * np.exp(2j * np.pi * rng.uniform(size=K))
        x += np.outer(sig, np.exp(2j * np.pi * nu * TIME))
    return x.astype(np.complex64)


def test_pruned_pair_scan_equals_the_exhaustive_scan():
    rng = np.random.default_rng(3)
    cases = 0
    for trial in range(60):
        nu0 = rng.uniform(0.05, 0.45)
        sep = rng.uniform(0.0, 1.2) / N
        beats = [nu0, nu0 + sep] if trial % 3 else [nu0]
        amps = [1.0, rng.uniform(0.05, 1.0)][: len(beats)]
        xs = _samples(rng, beats, amps, noise=10.0 ** rng.uniform(-3, 0))
        nus = nu0 + GRID / N
        z = np.empty((GRID.size, K), np.complex128)
        p = np.empty(GRID.size)
        _tone_columns(xs, TIME, nus, np.empty(N, np.complex64), z, p)
        for max_cancellation in (2.0, np.inf):
            got = _grid_pair(z, p, nus, GRID, 0.15, N, max_cancellation)
            want = _exhaustive(z, p, nus, GRID, 0.15, max_cancellation)
            assert got == want, (trial, got, want)
            cases += 1
    assert cases == 120


def test_a_non_uniform_grid_falls_back_to_the_full_scan():
    rng = np.random.default_rng(5)
    grid = np.sort(rng.uniform(-1.5, 1.5, 40))
    xs = _samples(rng, [0.2, 0.2 + 0.4 / N], [1.0, 0.5], noise=0.1)
    nus = 0.2 + grid / N
    z = np.empty((grid.size, K), np.complex128)
    p = np.empty(grid.size)
    _tone_columns(xs, TIME, nus, np.empty(N, np.complex64), z, p)
    assert _grid_pair(z, p, nus, grid, 0.15, N, 2.0) == _exhaustive(z, p, nus, grid, 0.15, 2.0)


@pytest.mark.parametrize("count", [1, 4, 5, 7, 61])
def test_side_by_side_tones_equal_one_tone_at_a_time(count):
    # Blocks of four tones and the remainder: every tone the bits of one alone.
    nus = np.resize(np.array([0.013, -0.2, 0.37, 0.0, 0.4999, -0.123456789]), count)
    nus = nus + 1e-3 * np.arange(count)
    many = np.empty((nus.size, N), np.complex64)
    _tones(nus, TIME, many)
    one = np.empty(N, np.complex64)
    for g, nu in enumerate(nus):
        _tone(nu, TIME, one)
        assert np.array_equal(many[g].view(np.uint32), one.view(np.uint32))
