"""radar.small_svd (the Jacobi thin SVD) against LAPACK's; the split's face test that uses it."""

import numpy as np
import pytest

from radar import fmcw_split
from radar.small_svd import thin_svd

ELEM = (np.arange(8) - 3.5) * 2.0


def _face(rng, points, with_projection):
    """Steering vectors across a face (nearly collinear: the ill-conditioned case), maybe
    after a far echo's projection."""
    centre = rng.uniform(-0.3, 0.3)
    du = rng.uniform(0.002, 0.1)
    a = np.exp(2j * np.pi * np.outer(ELEM, centre + du * np.linspace(-0.5, 0.5, points)))
    if with_projection:
        b = np.exp(2j * np.pi * ELEM * rng.uniform(-0.3, 0.3))[:, None]
        a = (np.eye(8) - b @ b.conj().T / 8.0) @ a
    return a


@pytest.mark.parametrize("shape", [(8, 1), (8, 3), (8, 5), (8, 8), (3, 5), (8, 11)])
def test_thin_svd_matches_lapack(shape):
    rng = np.random.default_rng(0)
    for trial in range(60):
        if trial % 2 and shape[0] == 8 and shape[1] <= 8:
            a = _face(rng, shape[1], with_projection=trial % 4 == 1)
        else:
            a = rng.normal(size=shape) + 1j * rng.normal(size=shape)
        left, sv = thin_svd(a)
        ref_left, ref_sv, _ = np.linalg.svd(a, full_matrices=False)
        np.testing.assert_allclose(sv, ref_sv, rtol=0, atol=1e-13 * ref_sv[0])
        assert np.all(np.diff(sv) <= 0.0)
        # Each left vector (up to its phase) of a distinct, nonzero singular value.
        for i in range(sv.size):
            gaps = np.abs(ref_sv - ref_sv[i])
            gaps[i] = np.inf
            if ref_sv[i] > 1e-8 * ref_sv[0] and gaps.min() > 1e-6 * ref_sv[0]:
                np.testing.assert_allclose(abs(np.vdot(left[:, i], ref_left[:, i])), 1.0,
                                           atol=1e-8)
        # The decomposition reproduces the columns' span: left left^H a = a.
        kept = left[:, sv > 1e-12 * sv[0]]
        np.testing.assert_allclose(kept @ (kept.conj().T @ a), a, atol=1e-10 * ref_sv[0])


def _face_power_reference(proj, ys, u_strong, face_du, snr, threshold, diffuse):
    """fmcw_split._face_power written out with LAPACK's SVD at every centre."""
    best, best_centre = 0.0, u_strong
    offsets = np.linspace(-0.5, 0.5, fmcw_split.FACE_POINTS)
    for i in range(fmcw_split.FACE_CENTRES):
        centre = u_strong + face_du * (0.5 * i / (fmcw_split.FACE_CENTRES - 1) - 0.25)
        cols = proj @ np.exp(2j * np.pi * np.outer(ELEM, centre + face_du * offsets))
        left, sv, _ = np.linalg.svd(cols, full_matrices=False)
        energy = np.sum(sv ** 2)
        explained = 0.0
        for c in range(min(sv.size, fmcw_split.FACE_RANK)):
            if c > 0 and not sv[c] ** 2 / energy * snr > threshold:
                break
            share = fmcw_split.FACE_SPREAD_TAIL * diffuse * sv[c] ** 2 / energy
            for y in ys:
                p = abs(np.vdot(left[:, c], y)) ** 2
                explained += p if c == 0 else min(p, share * np.vdot(y, y).real)
        if explained > best:
            best, best_centre = explained, centre
    return best, best_centre


def test_face_power_equals_the_lapack_search_with_and_without_projection():
    """The one decomposition steered to each centre (no projection) and the Jacobi SVD give
    what the per-centre LAPACK search gives: the same best centre and power."""
    rng = np.random.default_rng(1)
    for trial in range(40):
        proj = np.eye(8, dtype=complex)
        if trial % 2:
            b = np.exp(2j * np.pi * ELEM * rng.uniform(-0.4, 0.4))[:, None]
            proj = proj - b @ b.conj().T / 8.0
        u_strong = rng.uniform(-0.2, 0.2)
        face_du = rng.uniform(0.01, 0.08)
        scat = u_strong + face_du * rng.uniform(-0.5, 0.5, 6)
        ys = np.array([np.exp(2j * np.pi * np.outer(ELEM, scat))
                       @ (rng.normal(size=6) + 1j * rng.normal(size=6)) * 30.0
                       + rng.normal(size=8) + 1j * rng.normal(size=8) for _ in range(2)])
        ys = ys @ proj.T
        snr = float(np.sum(abs(ys[0]) ** 2))
        got = fmcw_split._face_power(ELEM, proj, ys, 2, u_strong, face_du, snr, 20.0, 0.5)
        want = _face_power_reference(proj, ys, u_strong, face_du, snr, 20.0, 0.5)
        np.testing.assert_allclose(got[0], want[0], rtol=1e-9)
        assert got[1] == pytest.approx(want[1], abs=1e-15)
