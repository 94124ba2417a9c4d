"""radar.two_echo (the batched two-echo fit) against a plain one-snapshot search; radar.phasors."""

import math

import numpy as np

from radar import phasors, two_echo

ELEM = (np.arange(8) - 3.5) * 2.0
MIN_SEP = math.radians(0.5)


def plain_fit(proj, y, grid):
    """The search written out for one snapshot: every grid pair, then the zooms."""

    def power(u1, u2):
        a = proj @ np.exp(2j * np.pi * np.outer(ELEM, [u1, u2]))
        coef = np.linalg.lstsq(a, y, rcond=None)[0]
        return float(np.real(np.vdot(a @ coef, y)))

    def single(u):
        a = proj @ np.exp(2j * np.pi * ELEM * u)
        return abs(np.vdot(a, y)) ** 2 / np.vdot(a, a).real

    s = [single(u) for u in grid]
    best, pair = -np.inf, None
    ang = np.arcsin(grid)
    for i in range(grid.size):
        for j in range(i + 1, grid.size):
            if ang[j] - ang[i] >= MIN_SEP and (p := power(grid[i], grid[j])) > best:
                best, pair = p, (grid[i], grid[j])
    step = float(np.median(np.diff(grid)))
    u1, u2 = pair
    for _ in range(two_echo.ZOOMS):
        d = np.linspace(-step, step, two_echo.ZOOM_POINTS)
        cands = [(power(a, b), a, b) for a in u1 + d for b in u2 + d
                 if np.arcsin(np.clip(b, -1, 1)) - np.arcsin(np.clip(a, -1, 1)) >= MIN_SEP]
        p, a, b = max(cands, key=lambda c: c[0])
        if p > best:
            best, u1, u2 = p, a, b
        step /= two_echo.ZOOM_SHRINK
    return max(s), grid[int(np.argmax(s))], best, (u1, u2)


def snapshots(rng, q, with_projection):
    """Two echoes 1-4 deg apart plus noise; optionally a third echo projected out."""
    ys, projs, grids, n = [], [], [], []
    for _ in range(q):
        th = np.radians(rng.uniform(-6, 2))
        us = np.sin([th, th + np.radians(rng.uniform(1.0, 4.0))])
        amp = rng.normal(size=2) + 1j * rng.normal(size=2)
        y = np.exp(2j * np.pi * np.outer(ELEM, us)) @ amp * 10
        y += rng.normal(size=8) + 1j * rng.normal(size=8)
        proj = np.eye(8, dtype=complex)
        if with_projection:
            b = np.exp(2j * np.pi * ELEM * np.sin(np.radians(8.0)))[:, None]
            proj = proj - b @ np.linalg.pinv(b)
        lo = np.degrees(th) - rng.uniform(1, 3)
        grid = np.sin(np.radians(np.arange(lo, lo + rng.uniform(6, 10), 0.2)))
        ys.append(proj @ y)
        projs.append(proj)
        grids.append(grid)
        n.append(grid.size)
    width = max(n)
    padded = np.array([np.r_[g, np.full(width - g.size, g[0])] for g in grids])
    return np.array(projs), np.array(ys), padded, np.array(n), grids


def test_batched_fit_finds_what_a_plain_search_finds():
    rng = np.random.default_rng(0)
    for with_projection in (False, True):
        proj, y, grid, n, grids = snapshots(rng, 4, with_projection)
        fit = two_echo.fit_pairs(ELEM, proj, y, grid, n, MIN_SEP)
        for q in range(4):
            s_pow, s_u, p_pow, (u1, u2) = plain_fit(proj[q], y[q], grids[q])
            assert fit.has_pair[q]
            assert fit.single_u[q] == s_u
            np.testing.assert_allclose(fit.single_power[q], s_pow, rtol=1e-9)
            np.testing.assert_allclose(fit.pair_power[q], p_pow, rtol=1e-9)
            np.testing.assert_allclose(fit.pair_u[q], [u1, u2], atol=1e-12)


def test_batch_and_padding_leave_each_fit_as_it_is_alone():
    rng = np.random.default_rng(1)
    q = 73  # grids of different lengths, padded to the longest
    proj, y, grid, n, _ = snapshots(rng, q, with_projection=False)
    fit = two_echo.fit_pairs(ELEM, proj, y, grid, n, MIN_SEP)
    for i in (0, 5, q - 1):
        alone = two_echo.fit_pairs(ELEM, proj[i:i + 1], y[i:i + 1], grid[i:i + 1, :n[i]],
                                   n[i:i + 1], MIN_SEP)
        np.testing.assert_allclose(fit.pair_u[i], alone.pair_u[0], atol=1e-12)
        np.testing.assert_allclose(fit.pair_power[i], alone.pair_power[0], rtol=1e-12)
        assert fit.has_pair[i] == alone.has_pair[0]


def test_amplitudes_are_the_least_squares_solution():
    rng = np.random.default_rng(2)
    proj, y, _, _, _ = snapshots(rng, 5, with_projection=True)
    us = np.sin(np.radians(rng.uniform(-5, 5, (5, 2))))
    amps = two_echo.ls_amplitudes(ELEM, proj, y, us)
    one = two_echo.ls_amplitudes(ELEM, proj, y, us[:, :1])
    for q in range(5):
        a = proj[q] @ np.exp(2j * np.pi * np.outer(ELEM, us[q]))
        np.testing.assert_allclose(amps[q], np.linalg.lstsq(a, y[q], rcond=None)[0], rtol=1e-9)
        np.testing.assert_allclose(one[q], np.linalg.lstsq(a[:, :1], y[q], rcond=None)[0],
                                   rtol=1e-9)


def test_cis_is_accurate_for_large_phases_and_complex64():
    cycles = np.random.default_rng(3).uniform(-60.0, 60.0, 1000)  # up to 380 rad
    out = phasors.cis(cycles)
    assert out.dtype == np.complex64
    assert np.max(np.abs(out - np.exp(2j * np.pi * cycles))) < 2e-6
    small = cycles / 40.0
    assert np.max(np.abs(phasors.cis(small, reduce=False) - np.exp(2j * np.pi * small))) < 2e-6
