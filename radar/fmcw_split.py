"""Compiled split decision of the FMCW-DBF radar's suspect groups (radar.fmcw, stage 7).

``split_groups`` fits one or two echoes to each suspect group's Hann-weighted
snapshot, group by group (numba, nopython, cached): the angular search window
from the group's wide edges, widened by the groups it must explain with it;
the other groups at about its beat outside the window projected out; the
patent's power subtraction of the standard distribution (the second typical
angle); the coherent two-echo least-squares fit on the window's grid
(radar.two_echo); and the tests that accept two echoes, one, or none.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from radar.small_svd import thin_svd
from radar.two_echo import amplitudes, fit_kernel, projected_steer, steer

#: Least share of a single echo's steering-vector power the far groups' projection may
#: leave it: an angle whose steering vector the projection mostly removes lies in a far
#: group's main lobe (that group's echo, which it reports itself), and its amplitude
#: there, a small projected column's least-squares weight, is no measure of its level
#: (a parked car's face, nulled at its centre, gave a 60 dB echo at boresight).
MIN_KEPT_STEERING = 0.25
#: The face model of a split (``_face_power``): points across the face, the most
#: directions of their span it keeps, and the centres it tries across the middle half
#: of the face (the strong echo, the face's glinting centroid, lies near its centre).
FACE_POINTS = 5
FACE_RANK = 3
FACE_CENTRES = 5
#: A glinting face puts into each of its span's directions beyond the first at most this
#: many times its mean share there (the diffuse part's power, exponential in a cycle:
#: exceeded in 1 % of cycles); more is a second target's, which the face cannot claim.
FACE_SPREAD_TAIL = 4.6
#: Two echoes within this power ratio (3 dB) of each other skip the face test: a face's
#: second fitted point carries its spread, on average at least 3 dB below the centre
#: that holds its steady half, so a balanced pair is two targets (points 1 m apart at
#: 15 m, inside one face's width there, stay two).
FACE_MIN_RATIO = 2.0
#: A point beside a glinting face (``_face_and_point``: the best point outside the face)
#: lies at least this many face widths from the face's centre (the face model's misfit,
#: a real face's scatterers at several depths against five points, peaks just beyond
#: its edges, and a glinting face's centroid wanders: an in-lane car beside a next-lane
#: car is 1.75 widths from it), and explains at least this share of the power the face
#: explains (the misfit's is under 0.5 %; an in-lane car faded 15 dB, 3 %).
FACE_POINT_MIN_OFFSET = 1.4
FACE_POINT_MIN_FRACTION = 0.005


# The one kernel over the 15-branch gate: its stages share a dozen per-group arrays,
# and splitting it is left to the two-echo search rework (README, Speed).
@njit(cache=True)
def split_groups(  # noqa: C901
    gg, frame, interval, bins, jmin, jmax, beam, wide_left, wide_right, width,
    profile, u_all, y, elem, beam_angles, std_rows, half_bw, fov_deg, grid_deg,
    bin_tol, threshold, min_sep_deg, max_width_deg, s2, glrt_thresholds, gain,
    max_level_ratio, max_cancellation, level, y_all, max_snap, std_du, std_resp,
    env_du, env_resp, sidelobe_margin, beat_hz, range_per_hz, face_width_m, face_diffuse,
):
    """One or two echoes for each suspect group ``gg`` (Q,) from its snapshot ``y`` (Q, K).

    The group columns (frame .. profile) are the GroupTable's, ``u_all`` each
    group's refined single-echo sin(angle) (NaN if dropped). Other groups of
    the frame and interval within ``bin_tol`` bins are near (inside the window,
    or a lobe of the same run a valley cut off: the window is widened to hold
    them) or far (projected out, unless that would leave fewer than three
    dimensions, where every pair or every single echo would explain the same
    power). Returns (n_src (Q,), u (Q, 2), snr (Q, 2), sub_deg (Q,)).

    Joint fit: the two echoes of a group are at the same angles in both
    intervals of a frame, so the pair is fitted jointly to the group's own
    snapshot and those of the other interval's groups (``y_all`` (G, K), the
    Hann-weighted snapshot of every group, ``level`` their map peaks) whose
    refined angle lies in its window and whose level is within
    ``max_level_ratio`` of its own (at most ``max_snap`` - 1, nearest in
    level first), each with its own amplitudes: the noise of the two
    intervals is independent, so the angles come from twice the signal, and
    the up and down halves of a symmetric face split alike. The split test
    is the joint GLRT (``glrt_thresholds[M]`` for M snapshots; [0] is one
    complex amplitude's), and the group's own at the pair's angles; the
    level tests use the group's own amplitudes: both above the threshold,
    within ``max_level_ratio`` of each other, or farther apart than that where
    the stronger one's beam pattern (``std_du`` / ``std_resp``, nulls filled
    by the sidelobe envelope ``env_du`` / ``env_resp``) times
    ``sidelobe_margin`` could not explain the weaker (a motorcycle 8 deg from
    a car, 13 dB weaker).

    Face test: a car's rear face wider than about a beam (1.8 m at 25 m spans
    4 deg) glints: its scatterers' random phases spread its snapshot over two or
    three directions of the span of its steering vectors, and a point pair (the
    centroid and a second point about a beam off, some 10 dB down in both
    intervals, the glint being common to them) fits that as well as it fits two
    targets. So a pair must explain significantly more (one complex amplitude's
    threshold) than one face of ``face_width_m`` at the group's range (from its
    beat and its other-interval partner's, ``beat_hz`` per map bin times
    ``range_per_hz``) around the stronger echo does (``_face_power``): a model of
    one angle less, which a second target outside the face leaves a residual. The
    face's spread is bounded by its level: its glinting share ``face_diffuse`` of
    the power puts only so much beyond its first direction, so two steady points
    a face width apart (more there) stay two, and so do two echoes within
    FACE_MIN_RATIO of each other.
    """
    nq = gg.size
    ng = frame.size
    k = elem.size
    nbeam = profile.shape[1]
    lo = np.empty(nq)
    hi = np.empty(nq)
    sub_deg = np.empty(nq)
    proj = np.zeros((nq, k, k), np.complex128)
    plain = np.ones(nq, np.bool_)
    # No other live group at about the group's beat within max_level_ratio of its level.
    alone = np.ones(nq, np.bool_)
    yp = np.empty((nq, k), np.complex128)
    ys = np.zeros((nq, max_snap, k), np.complex128)
    n_snap = np.ones(nq, np.int64)
    partner = np.full(nq, -1, np.int64)
    far_u = np.empty(ng)
    cand = np.empty(ng, np.int64)
    cand_score = np.empty(ng)
    key = frame * 2 + interval  # groups are in (frame, interval) order
    for q in range(nq):
        g = gg[q]
        lo0 = wide_left[g] - half_bw
        hi0 = wide_right[g] + half_bw
        lo_q, hi_q = lo0, hi0
        nf = 0
        for o in range(np.searchsorted(key, key[g]), np.searchsorted(key, key[g], "right")):
            if o == g:
                continue
            if not np.isfinite(u_all[o]) or abs(bins[o] - bins[g]) > bin_tol:
                continue
            if level[o] * max_level_ratio > level[g]:
                alone[q] = False
            ang_o = np.degrees(np.arcsin(min(max(u_all[o], -1.0), 1.0)))
            touch = abs(bins[o] - bins[g]) <= 1 and (jmin[o] == jmax[g] + 1
                                                     or jmax[o] + 1 == jmin[g])
            if (lo0 <= ang_o <= hi0) or touch:
                lo_q = min(lo_q, wide_left[o] - half_bw)
                hi_q = max(hi_q, wide_right[o] + half_bw)
            else:
                far_u[nf] = u_all[o]
                nf += 1
        lo[q] = max(lo_q, -fov_deg)
        hi[q] = min(hi_q, fov_deg)
        # Patent step S21: subtract the standard distribution at the typical angle.
        jt = beam[g]
        best = -np.inf
        jr = 0
        pt = profile[g, jt] if jmin[g] <= jt <= jmax[g] else np.float32(0.0)
        for j in range(nbeam):
            pj = profile[g, j] if jmin[g] <= j <= jmax[g] else np.float32(0.0)
            rem = pj - pt * std_rows[jt, j]
            if rem > best:
                best, jr = rem, j
        sub_deg[q] = beam_angles[jr] if best > threshold else np.nan
        for r in range(k):
            proj[q, r, r] = 1.0
        if nf:
            b = np.empty((k, nf), np.complex128)
            for c in range(nf):
                steer(elem, far_u[c], b[:, c])
            left, sv, _ = np.linalg.svd(b, full_matrices=False)
            rtol = max(k, nf) * np.finfo(np.float64).eps
            kept = sv > rtol * sv.max()
            if k - np.count_nonzero(kept) >= 3:
                for c in range(sv.size):
                    if kept[c]:
                        plain[q] = False
                        for r in range(k):
                            for m in range(k):
                                proj[q, r, m] -= left[r, c] * left[m, c].conjugate()
        for r in range(k):
            acc = 0j
            for m in range(k):
                acc += proj[q, r, m] * y[q, m]
            yp[q, r] = acc
            ys[q, 0, r] = acc
        # The other interval's groups that may be this group's echoes seen there.
        other = key[g] + 1 - 2 * interval[g]
        nc = 0
        for o in range(np.searchsorted(key, other), np.searchsorted(key, other, "right")):
            if not np.isfinite(u_all[o]):
                continue
            ang_o = np.degrees(np.arcsin(min(max(u_all[o], -1.0), 1.0)))
            ratio = max(level[o], level[g]) / max(min(level[o], level[g]), 1e-30)
            ang_g = np.degrees(np.arcsin(min(max(u_all[g], -1.0), 1.0)))
            if abs(ang_o - ang_g) <= half_bw and ratio <= max_level_ratio:
                cand[nc] = o
                cand_score[nc] = ratio
                nc += 1
        if nc > 0:
            order = np.argsort(cand_score[:nc], kind="mergesort")
            partner[q] = cand[order[0]]
            for c in range(min(nc, max_snap - 1)):
                o = cand[order[c]]
                for r in range(k):
                    acc = 0j
                    for m in range(k):
                        acc += proj[q, r, m] * y_all[o, m]
                    ys[q, n_snap[q], r] = acc
                n_snap[q] += 1
    # The angle grid of each window, as np.arange(lo, hi + 1e-9, step) gives it.
    n_grid = np.empty(nq, np.int64)
    for q in range(nq):
        n_grid[q] = max(int(np.ceil((hi[q] + 1e-9 - lo[q]) / grid_deg)), 0)
    width_u = max(n_grid.max() if nq else 0, 2)
    grid_u = np.empty((nq, width_u))
    for q in range(nq):
        delta = (lo[q] + grid_deg) - lo[q]
        for i in range(width_u):
            if i >= n_grid[q]:
                d = lo[q]
            elif i == 1:
                d = lo[q] + grid_deg
            else:
                d = lo[q] + i * delta
            grid_u[q, i] = np.sin(np.radians(d))
    single_power = np.empty(nq)
    single_u = np.empty(nq)
    has_pair = np.empty(nq, np.bool_)
    pair_power = np.empty(nq)
    pair_u = np.empty((nq, 2))
    own_pair = np.empty(nq)
    joint_single = np.empty(nq)
    fit_kernel(elem, proj, plain, ys, n_snap, grid_u, n_grid, np.radians(0.5 * min_sep_deg),
               single_power, single_u, has_pair, pair_power, pair_u, own_pair, joint_single)
    n_src = np.zeros(nq, np.int64)
    src_u = np.empty((nq, 2))
    src_snr = np.empty((nq, 2))
    for q in range(nq):
        g = gg[q]
        c1, c2 = amplitudes(elem, proj[q], yp[q], pair_u[q, 0], pair_u[q, 1], True)
        # A nearly singular pair (two angles a hair apart) can give huge amplitudes:
        # they fail the cancellation test.
        if not (np.isfinite(c1.real) and np.isfinite(c1.imag) and abs(c1) < 1e100):
            c1 = complex(np.inf, 0.0)
        if not (np.isfinite(c2.real) and np.isfinite(c2.imag) and abs(c2) < 1e100):
            c2 = complex(np.inf, 0.0)
        p1 = c1.real * c1.real + c1.imag * c1.imag
        p2 = c2.real * c2.real + c2.imag * c2.imag
        snr_a, snr_b = p1 * gain, p2 * gain
        # Jointly significant, and in the group's own snapshot at the pair's angles (one
        # complex amplitude more than a single echo: the first threshold of the table
        # is for a free second angle and amplitude, the one before it for an amplitude).
        significant = ((pair_power[q] - joint_single[q]) / s2 > glrt_thresholds[n_snap[q]]
                       and (own_pair[q] - single_power[q]) / s2 > glrt_thresholds[
                           0 if n_snap[q] > 1 else 1])
        total = 0.0
        for r in range(k):
            total += yp[q, r].real * yp[q, r].real + yp[q, r].imag * yp[q, r].imag
        # Two large echoes that mostly cancel are a fitting artefact (of an extended
        # target, say), not two targets; so is a best pair closer than the minimum
        # (the search went down to half of it), and a second echo far weaker than the
        # first (what an extended, glinting face leaves after a point fit).
        cancel = k * (p1 + p2) / max(total, 1e-30)
        apart = abs(np.degrees(np.arcsin(pair_u[q, 1]) - np.arcsin(pair_u[q, 0])))
        # Two echoes farther apart than the main lobe may differ by more: up to what the
        # stronger one's beam pattern there (main lobe or sidelobe envelope) could not
        # explain, with the margin.
        ratio_limit = _level_limit(pair_u[q, 1] - pair_u[q, 0], max_level_ratio, std_du,
                                   std_resp, env_du, env_resp, sidelobe_margin)
        balanced = min(snr_a, snr_b) * ratio_limit >= max(snr_a, snr_b)
        two = (has_pair[q] and (significant or width[g] > max_width_deg)
               and snr_a > threshold and snr_b > threshold and cancel <= max_cancellation
               and apart >= min_sep_deg and balanced)
        face_u = 2  # the pair's echo that a face model stands for (2: none)
        face_centre = face_du = 0.0
        if two and partner[q] >= 0 and max(snr_a, snr_b) > FACE_MIN_RATIO * min(snr_a, snr_b):
            # Range from the up and down beats (their mean is the range beat).
            rng_m = abs(0.5 * (beat_hz[bins[g]] + beat_hz[bins[partner[q]]])) * range_per_hz
            face_du = face_width_m / max(rng_m, 1.0)
            face_u = 0 if snr_a >= snr_b else 1
            face, face_centre = _face_power(elem, proj[q], ys[q], n_snap[q], pair_u[q, face_u],
                                            face_du, total / s2, glrt_thresholds[0],
                                            face_diffuse)
            two = (pair_power[q] - face) / s2 > glrt_thresholds[0]
        if not two and alone[q] and partner[q] >= 0 and n_grid[q] >= 2:
            # The point pair failed as two points (it fitted the glint of one face, or a
            # face explained it): a glinting face and a point beside it may still be two.
            # Only for a group alone at its beat (no other within max_level_ratio of its
            # level): another group's face leaves the glint that the projection of its
            # single echo cannot remove (a parked car's, 14 dB down at the lane centre),
            # which would pose as the point.
            rng_m = abs(0.5 * (beat_hz[bins[g]] + beat_hz[bins[partner[q]]])) * range_per_hz
            face_du = face_width_m / max(rng_m, 1.0)
            # The point among the group's own peaks, off its edge beams where a valley
            # cut it from another group: the window beyond holds the lobes of other
            # groups, whose faces' glint the projection of their single echoes leaves.
            j_lo = jmin[g] + 1 if jmin[g] > 0 else 0
            j_hi = jmax[g] - 1 if jmax[g] < nbeam - 1 else nbeam - 1
            two, u_a, u_b, snr_a, snr_b = _face_and_point(
                elem, proj[q], ys[q], n_snap[q], yp[q], single_u[q], face_du, total / s2,
                glrt_thresholds, grid_u[q, :n_grid[q]], np.sin(np.radians(beam_angles[j_lo])),
                np.sin(np.radians(beam_angles[j_hi])), face_diffuse, s2, gain, threshold,
                max_level_ratio, std_du, std_resp, env_du, env_resp, sidelobe_margin)
            if two:
                pair_u[q, 0], pair_u[q, 1] = u_a, u_b
                face_u = 2
        c0, _ = amplitudes(elem, proj[q], yp[q], single_u[q], 0.0, False)
        snr1 = (c0.real * c0.real + c0.imag * c0.imag) * gain
        # A single echo must keep a fair share of its steering vector after the far
        # groups' projection (MIN_KEPT_STEERING): one in a far group's main lobe is
        # that group's echo, and its amplitude there meaningless.
        if not plain[q] and _kept(elem, proj[q], single_u[q]) < MIN_KEPT_STEERING:
            snr1 = 0.0
        weak_u = pair_u[q, 1 - face_u] if face_u < 2 else 0.0
        if two and face_u < 2 and n_grid[q] >= 2:
            # The weaker echo beside a face: its angle from the face's complement (the
            # face test above has shown it significant there).
            weak_u, _ = _beside_face(
                elem, proj[q], ys[q], n_snap[q], face_centre, face_du, total / s2,
                glrt_thresholds[0], grid_u[q, :n_grid[q]], weak_u,
                np.sin(np.radians(half_bw)))
        if two:
            n_src[q] = 2
            src_u[q, 0], src_u[q, 1] = pair_u[q, 0], pair_u[q, 1]
            src_snr[q, 0], src_snr[q, 1] = snr_a, snr_b
            if face_u < 2:
                src_u[q, 1 - face_u] = weak_u
        else:
            # No echo of its own when the single fit is at the noise (a sidelobe or a leak).
            n_src[q] = 1 if snr1 > threshold else 0
            src_u[q, 0] = src_u[q, 1] = single_u[q]
            src_snr[q, 0] = src_snr[q, 1] = snr1
        if n_grid[q] < 2:
            n_src[q] = 0  # the window is too narrow for a grid
    return n_src, src_u, src_snr, sub_deg


@njit(cache=True)
def _face_power(elem, proj, ys, n_snap, u_strong, face_du, snr, threshold, diffuse):
    """The most power one face explains in the first ``n_snap`` snapshots ``ys`` (M, K),
    each with its own amplitudes: the span of the (projected) steering vectors of
    FACE_POINTS points evenly across ``face_du`` (sin(angle)) about a centre, its
    directions kept (at most FACE_RANK) where a face of the group's ``snr`` (noise
    units) would put more than ``threshold`` (their share of the face's power, the
    squared singular values'), best over FACE_CENTRES centres across the middle
    half of the face about the stronger echo ``u_strong``. Beyond the first, a
    direction explains at most FACE_SPREAD_TAIL times the mean share of each
    snapshot's power that the face's glinting part (``diffuse`` of its power)
    puts there: its share of the squared singular values."""
    k = elem.size
    raw = np.empty(k, np.complex128)
    cols = np.empty((k, FACE_POINTS), np.complex128)
    col = np.empty(k, np.complex128)
    best = 0.0
    best_centre = u_strong
    # Without a projection, a face about ``centre`` is the face about 0 steered there
    # (diag(a(centre)) times its columns, a unitary map): one decomposition serves all
    # centres, each with the snapshots steered back by conj(a(centre)).
    plain = _is_identity(proj)
    if plain:
        _face_columns(elem, proj, 0.0, face_du, raw, col, cols)
        left, sv = thin_svd(cols)
    yc = np.empty((n_snap, k), np.complex128)
    for i in range(FACE_CENTRES):
        centre = u_strong + face_du * (0.5 * i / (FACE_CENTRES - 1) - 0.25)
        if plain:
            steer(elem, centre, raw)
            for t in range(n_snap):
                for r in range(k):
                    yc[t, r] = raw[r].conjugate() * ys[t, r]
        else:
            _face_columns(elem, proj, centre, face_du, raw, col, cols)
            left, sv = thin_svd(cols)
            for t in range(n_snap):
                for r in range(k):
                    yc[t, r] = ys[t, r]
        energy = 0.0
        for c in range(sv.size):
            energy += sv[c] * sv[c]
        explained = 0.0
        for c in range(min(sv.size, FACE_RANK)):
            if c > 0 and not sv[c] * sv[c] / max(energy, 1e-300) * snr > threshold:
                break
            share = FACE_SPREAD_TAIL * diffuse * sv[c] * sv[c] / max(energy, 1e-300)
            for t in range(n_snap):
                acc = 0j
                tot = 0.0
                for r in range(k):
                    acc += left[r, c].conjugate() * yc[t, r]
                    tot += yc[t, r].real * yc[t, r].real + yc[t, r].imag * yc[t, r].imag
                p = acc.real * acc.real + acc.imag * acc.imag
                explained += p if c == 0 else min(p, share * tot)
        if explained > best:
            best, best_centre = explained, centre
    return best, best_centre


@njit(cache=True)
def _is_identity(proj) -> bool:
    """Whether the projection ``proj`` (K, K) is exactly the identity."""
    for r in range(proj.shape[0]):
        for m in range(proj.shape[1]):
            if proj[r, m] != (1.0 if r == m else 0.0):
                return False
    return True


@njit(cache=True)
def _face_columns(elem, proj, centre, face_du, raw, col, cols):
    """The (projected) steering vectors of FACE_POINTS points evenly across a face of
    ``face_du`` (sin(angle)) about ``centre``, into the columns of ``cols`` (K, P)."""
    for c in range(FACE_POINTS):
        projected_steer(elem, centre + face_du * (c / (FACE_POINTS - 1) - 0.5), proj, raw, col)
        for r in range(elem.size):
            cols[r, c] = col[r]


@njit(cache=True)
def _face_complement(elem, proj, centre, face_du, snr, threshold):
    """``proj`` less the face's kept directions (``_face_power``'s rule: the first, and
    up to FACE_RANK whose share of a face of ``snr`` exceeds ``threshold``) about
    ``centre``: the projection onto what that face cannot explain."""
    k = elem.size
    raw = np.empty(k, np.complex128)
    col = np.empty(k, np.complex128)
    cols = np.empty((k, FACE_POINTS), np.complex128)
    _face_columns(elem, proj, centre, face_du, raw, col, cols)
    left, sv, _ = np.linalg.svd(cols, full_matrices=False)
    energy = 0.0
    for c in range(sv.size):
        energy += sv[c] * sv[c]
    comp = proj.copy()
    for c in range(min(sv.size, FACE_RANK)):
        if c > 0 and not sv[c] * sv[c] / max(energy, 1e-300) * snr > threshold:
            break
        for r in range(k):
            for m in range(k):
                comp[r, m] -= left[r, c] * left[m, c].conjugate()
    return comp


@njit(cache=True)
def _projected_snapshots(comp, ys, n_snap):
    """The first ``n_snap`` snapshots ``ys`` (M, K) through the projection ``comp``."""
    k = comp.shape[0]
    yc = np.empty((n_snap, k), np.complex128)
    for t in range(n_snap):
        for r in range(k):
            acc = 0j
            for m in range(k):
                acc += comp[r, m] * ys[t, m]
            yc[t, r] = acc
    return yc


@njit(cache=True)
def _point_power(elem, comp, yc, n_snap, u, raw, col):
    """The power a point echo at sin(angle) ``u`` explains in the projected snapshots
    ``yc`` (``_projected_snapshots``), summed over them; -1 where ``comp`` removes most
    of its steering vector (MIN_KEPT_STEERING). ``raw``, ``col``: scratch (K,)."""
    k = elem.size
    projected_steer(elem, u, comp, raw, col)
    norm = 0.0
    for r in range(k):
        norm += col[r].real * col[r].real + col[r].imag * col[r].imag
    if norm < MIN_KEPT_STEERING * k:
        return -1.0
    p = 0.0
    for t in range(n_snap):
        acc = 0j
        for r in range(k):
            acc += col[r].conjugate() * yc[t, r]
        p += (acc.real * acc.real + acc.imag * acc.imag) / norm
    return p


@njit(cache=True)
def _beside_face(elem, proj, ys, n_snap, centre, face_du, snr, threshold, grid, u_weak,
                 reach):
    """The angle (sin) of a point echo beside a face: the best single echo within
    ``reach`` (sin) of the point pair's ``u_weak``, over the window's ``grid`` and then
    in steps of a tenth of it about the best, in the first
    ``n_snap`` snapshots ``ys`` less the face's span (its directions that a face of
    the group's ``snr`` fills above ``threshold``, at most FACE_RANK, about ``centre``:
    ``_face_power``'s best), and the power it explains there summed over the snapshots;
    ``u_weak`` (the point pair's) and 0 if no angle keeps a fair share
    (MIN_KEPT_STEERING) of its steering vector.

    The point pair's weaker echo beside a car's face is biased: the face glints (its
    snapshot spreads over two or three directions of its span), and the pair's second
    point takes up part of that spread, so the weaker echo is fitted between the car
    and the motorcycle (half a metre to a metre off at 60 m). Fitting the point with
    the face's whole span as the other source (least squares: the point on the
    snapshots with that span projected out) takes the spread out of its estimate. The
    search stays near the pair's estimate (``reach``, half a beam: that bias is under
    a beam): far from it, at 40 dB, the face model's own misfit would be found.
    """
    k = elem.size
    raw = np.empty(k, np.complex128)
    col = np.empty(k, np.complex128)
    comp = _face_complement(elem, proj, centre, face_du, snr, threshold)
    yc = _projected_snapshots(comp, ys, n_snap)
    best = 0.0
    best_u = u_weak
    step = (grid[-1] - grid[0]) / max(grid.size - 1, 1)
    for stage in range(2):
        lo = 0 if stage == 0 else -10
        hi = grid.size if stage == 0 else 11
        base = best_u
        for i in range(lo, hi):
            u = grid[i] if stage == 0 else base + 0.1 * step * i
            if abs(u - u_weak) > reach:
                continue
            p = _point_power(elem, comp, yc, n_snap, u, raw, col)
            if p > best:
                best, best_u = p, u
    return best_u, best


@njit(cache=True)
def _best_point(elem, comp, ys, n_snap, grid, u_lo, u_hi, ex_lo, ex_hi):
    """The single point echo (sin(angle) in [``u_lo``, ``u_hi``], outside
    (``ex_lo``, ``ex_hi``)) that explains the most power of the first ``n_snap``
    snapshots ``ys`` after the projection ``comp``: the window's ``grid``, then steps
    of a tenth of it about the best; angles whose steering vector ``comp`` mostly
    removes (MIN_KEPT_STEERING) are skipped. Returns (u, power); power 0: none."""
    k = elem.size
    raw = np.empty(k, np.complex128)
    col = np.empty(k, np.complex128)
    yc = _projected_snapshots(comp, ys, n_snap)
    best = 0.0
    best_u = np.nan
    step = (grid[-1] - grid[0]) / max(grid.size - 1, 1)
    for stage in range(2):
        if stage == 1 and not np.isfinite(best_u):
            break
        lo = 0 if stage == 0 else -10
        hi = grid.size if stage == 0 else 11
        base = best_u
        for i in range(lo, hi):
            u = grid[i] if stage == 0 else base + 0.1 * step * i
            if u < u_lo or u > u_hi or ex_lo < u < ex_hi:
                continue
            p = _point_power(elem, comp, yc, n_snap, u, raw, col)
            if p > best:
                best, best_u = p, u
    return best_u, best


@njit(cache=True)
def _face_and_point(elem, proj, ys, n_snap, yp, u_strong, face_du, snr, glrt_thresholds,
                    grid, u_lo, u_hi, diffuse, s2, gain, threshold, max_level_ratio, std_du,
                    std_resp, env_du, env_resp, sidelobe_margin):
    """A glinting face and a point echo beside it, where a point pair failed.

    A car's face at high SNR glints over two or three directions of its span, so the
    best point pair of its group may be two points inside that face (nearly
    coincident, in antiphase) or a pair that the face alone explains better, while a
    weaker second target beside the face (an in-lane car faded beside a next-lane
    car, a motorcycle) is missed. Here the face is the stronger part (``_face_power``
    about ``u_strong``, the single echo) and the point the best single echo outside
    the face's width ``face_du`` (sin) on the window's ``grid`` within [``u_lo``,
    ``u_hi``] (the group's own beams), in the snapshots less the face's span
    (``_face_complement``). It is a second target when it lies at least
    FACE_POINT_MIN_OFFSET face widths from the face's centre, when its power there,
    summed over the ``n_snap`` snapshots, is significant (a free angle and
    ``n_snap`` amplitudes: ``glrt_thresholds[n_snap]``, in units of ``s2``) and at
    least FACE_POINT_MIN_FRACTION of the face's, when both echoes' SNRs (the
    two-point amplitudes in the group's own snapshot ``yp``) exceed the detection
    ``threshold``, and when their ratio is within what ``_level_limit`` allows. The
    face's echo is then the best point inside the face with the point's
    direction projected out. Returns (two, u_face, u_point, snr_face, snr_point)."""
    k = elem.size
    face, centre = _face_power(elem, proj, ys, n_snap, u_strong, face_du, snr,
                               glrt_thresholds[0], diffuse)
    comp = _face_complement(elem, proj, centre, face_du, snr, glrt_thresholds[0])
    half = 0.5 * face_du
    clear = FACE_POINT_MIN_OFFSET * face_du
    u_pt, p_pt = _best_point(elem, comp, ys, n_snap, grid, u_lo, u_hi, centre - half,
                             centre + half)
    if not (np.isfinite(u_pt) and abs(u_pt - centre) >= clear
            and p_pt / s2 > glrt_thresholds[n_snap] and p_pt > FACE_POINT_MIN_FRACTION * face):
        return False, u_strong, u_strong, 0.0, 0.0
    # The face's own echo: the best point across the face, the point's direction nulled.
    raw = np.empty(k, np.complex128)
    col = np.empty(k, np.complex128)
    projected_steer(elem, u_pt, proj, raw, col)
    norm = 0.0
    for r in range(k):
        norm += col[r].real * col[r].real + col[r].imag * col[r].imag
    less = proj.copy()
    for r in range(k):
        for m in range(k):
            less[r, m] -= col[r] * col[m].conjugate() / max(norm, 1e-300)
    u_face, _ = _best_point(elem, less, ys, n_snap, grid, centre - half, centre + half,
                            np.inf, -np.inf)
    if not np.isfinite(u_face):
        return False, u_strong, u_strong, 0.0, 0.0
    c1, c2 = amplitudes(elem, proj, yp, u_face, u_pt, True)
    snr_face = (c1.real * c1.real + c1.imag * c1.imag) * gain
    snr_pt = (c2.real * c2.real + c2.imag * c2.imag) * gain
    limit = _level_limit(u_pt - u_face, max_level_ratio, std_du, std_resp, env_du, env_resp,
                         sidelobe_margin)
    ok = (snr_face > threshold and snr_pt > threshold
          and min(snr_face, snr_pt) * limit >= max(snr_face, snr_pt))
    return ok, u_face, u_pt, snr_face, snr_pt


@njit(cache=True)
def _kept(elem, proj, u):
    """|P a(u)|^2 / |a(u)|^2: the share of the steering vector at sin(angle) ``u`` that
    the projection ``proj`` keeps."""
    k = elem.size
    raw = np.empty(k, np.complex128)
    out = np.empty(k, np.complex128)
    projected_steer(elem, u, proj, raw, out)
    acc = 0.0
    for r in range(k):
        acc += out[r].real * out[r].real + out[r].imag * out[r].imag
    return acc / k


@njit(cache=True)
def _level_limit(du, max_level_ratio, std_du, std_resp, env_du, env_resp, sidelobe_margin):
    """The largest power ratio two echoes ``du`` (sin(angle)) apart may have: within
    ``max_level_ratio``, or what the stronger one's beam pattern there (main lobe
    or sidelobe envelope) times ``sidelobe_margin`` could not explain."""
    resp = max(np.interp(du, std_du, std_resp), np.interp(abs(du), env_du, env_resp))
    return max(max_level_ratio, 1.0 / max(resp * sidelobe_margin, 1e-30))
