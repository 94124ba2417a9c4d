"""Compiled echo-level guards and pairing aids of the FMCW-DBF radar (radar.fmcw, stage 8).

Kernels (numba, nopython, cached) over the batch's EchoTable columns, each
visiting the echoes of one (frame, interval) or one frame together:

- ``echo_sidelobes``: echoes that stronger echoes' beam patterns explain;
- ``unique_echoes``: repeats of a stronger echo (same beat and angle) dropped;
- ``stationary_consistent``: up/down candidate pairs that fit the frame's
  stationary world (one ego speed shared by all stationary objects), and
  that speed per frame;
- ``lone_stationary_halves``: echoes of that world whose partner lies below
  the detection threshold in the other interval's map (confirmed there).

and the assignment itself (``assign_pairs``: one least-cost assignment per
frame over its up and down echoes, each free to stay unpaired, solved by a
compiled Hungarian method, ``min_cost_assignment``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Cost of a gated-out (up, down) cell in the assignment matrix: never chosen.
INFEASIBLE = 1e9


@njit(cache=True)
def stationary_rivals(ci: np.ndarray, cj: np.ndarray, cost: np.ndarray, stat: np.ndarray,
                      n_up: int, n_dn: int) -> np.ndarray:
    """Candidates that are not ``stat`` (stationary-consistent) but share their up echo
    ``ci`` or down echo ``cj`` with a consistent candidate of no higher ``cost``."""
    nc = ci.size
    best_u = np.full(n_up, np.inf)
    best_d = np.full(n_dn, np.inf)
    for m in range(nc):
        if stat[m]:
            best_u[ci[m]] = min(best_u[ci[m]], cost[m])
            best_d[cj[m]] = min(best_d[cj[m]], cost[m])
    out = np.zeros(nc, np.bool_)
    for m in range(nc):
        out[m] = not stat[m] and (best_u[ci[m]] <= cost[m] or best_d[cj[m]] <= cost[m])
    return out


@njit(cache=True)
def min_cost_assignment(cost: np.ndarray) -> np.ndarray:
    """Column of each row in the least-cost assignment of an (n, m) matrix, n <= m.

    The Hungarian method with potentials (shortest augmenting paths, O(n^2 m)),
    as scipy.optimize.linear_sum_assignment; the matrices here are a frame's
    few echoes, where a compiled loop beats scipy's call overhead.
    """
    n, m = cost.shape
    u = np.zeros(n + 1)
    v = np.zeros(m + 1)
    p = np.zeros(m + 1, np.int64)  # p[j]: row (1-based) assigned to column j, 0: none
    way = np.zeros(m + 1, np.int64)
    for i in range(1, n + 1):
        p[0] = i
        j0 = 0
        minv = np.full(m + 1, np.inf)
        used = np.zeros(m + 1, np.bool_)
        while True:
            used[j0] = True
            i0 = p[j0]
            delta = np.inf
            j1 = 0
            for j in range(1, m + 1):
                if not used[j]:
                    cur = cost[i0 - 1, j - 1] - u[i0] - v[j]
                    if cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(m + 1):
                if used[j]:
                    u[p[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if p[j0] == 0:
                break
        while j0 != 0:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
    col = np.full(n, -1, np.int64)
    for j in range(1, m + 1):
        if p[j] != 0:
            col[p[j] - 1] = j - 1
    return col


@njit(cache=True)
def _solve_frame(ci: np.ndarray, cj: np.ndarray, cost: np.ndarray, sel: np.ndarray,
                 no_pair_cost: float, row_of: np.ndarray, col_of: np.ndarray) -> np.ndarray:
    """The candidates (of ``sel``) that one frame's least-cost assignment makes.

    Rows are the candidates' up echoes, columns their down echoes (each in
    position order); ``row_of``, ``col_of`` are scratch (-1 on entry and exit).
    """
    ups = np.unique(ci[sel])
    dns = np.unique(cj[sel])
    n_u, n_d = ups.size, dns.size
    for r in range(n_u):
        row_of[ups[r]] = r
    for c in range(n_d):
        col_of[dns[c]] = c
    size = n_u + n_d
    mat = np.full((size, size), INFEASIBLE)
    which = np.full((n_u, n_d), -1, np.int64)
    for m in sel:
        mat[row_of[ci[m]], col_of[cj[m]]] = cost[m]
        which[row_of[ci[m]], col_of[cj[m]]] = m
    for r in range(n_u):
        mat[r, n_d + r] = no_pair_cost
    for c in range(n_d):
        mat[n_u + c, c] = no_pair_cost
    mat[n_u:, n_d:] = 0.0
    col = min_cost_assignment(mat)
    out = np.empty(n_u, np.int64)
    k = 0
    for r in range(n_u):
        if col[r] < n_d and which[r, col[r]] >= 0:
            out[k] = which[r, col[r]]
            k += 1
    row_of[ups] = -1
    col_of[dns] = -1
    return out[:k]


@njit(cache=True)
def assign_pairs(ci: np.ndarray, cj: np.ndarray, cost: np.ndarray, frame_of_up: np.ndarray,
                 su: np.ndarray, sd: np.ndarray, cu: np.ndarray, cd: np.ndarray,
                 no_pair_cost: float) -> np.ndarray:
    """The candidates (indices into ``ci``, ``cj``, ``cost``) of each frame's least-cost pairing.

    Candidate m pairs up echo ``ci[m]`` with down echo ``cj[m]`` (positions in
    the frame-sorted up and down lists, candidates in up order; frame f's up
    echoes are su[f]:su[f] + cu[f], its down echoes sd[f]:sd[f] + cd[f]) at
    ``cost[m]``. Each echo may also stay unpaired at ``no_pair_cost``, so the
    assignment is not forced to pair as many echoes as it can: two mediocre
    pairs (a mispair of two objects' halves) lose to one good pair and two
    leftovers when they cost more, and a pair is made only when its cost is
    below twice ``no_pair_cost``. A candidate whose up and down echoes have
    no other candidate needs no solver; the others of a frame go to
    ``min_cost_assignment`` on the (up + down) x (down + up) matrix of their
    echoes: the candidates' costs, the up and down echoes' no-pair costs on
    two diagonal blocks and zeros (leftover against leftover) in the last.
    Returns the lone candidates taken (in candidate order), then each frame's
    solved ones (frames in order, by up echo).
    """
    nc = ci.size
    nu_c = np.zeros(su[-1] + cu[-1] if su.size else 0, np.int64)
    nd_c = np.zeros(sd[-1] + cd[-1] if sd.size else 0, np.int64)
    for m in range(nc):
        nu_c[ci[m]] += 1
        nd_c[cj[m]] += 1
    lone = (nu_c[ci] == 1) & (nd_c[cj] == 1)
    parts = [np.nonzero(lone & (cost < 2.0 * no_pair_cost))[0]]
    row_of = np.full(nu_c.size, -1, np.int64)
    col_of = np.full(nd_c.size, -1, np.int64)
    lo = 0
    while lo < nc:  # candidates are in up order, so each frame's are contiguous
        hi = lo
        while hi < nc and frame_of_up[ci[hi]] == frame_of_up[ci[lo]]:
            hi += 1
        sel = lo + np.nonzero(~lone[lo:hi])[0]
        if sel.size:
            parts.append(_solve_frame(ci, cj, cost, sel, no_pair_cost, row_of, col_of))
        lo = hi
    total = 0
    for q in parts:
        total += q.size
    out = np.empty(total, np.int64)
    k = 0
    for q in parts:
        out[k:k + q.size] = q
        k += q.size
    return out


@njit(cache=True)
def _has_twin(order: np.ndarray, lo: int, hi: int, group: np.ndarray, split: np.ndarray,
              u: np.ndarray, g: int, ua: float, tol: float) -> bool:
    """Does group ``g``'s split hold an echo (among order[lo:hi]) within ``tol`` of ``ua``?"""
    for sc in range(lo, hi):
        c = order[sc]
        if group[c] == g and split[c] and abs(u[c] - ua) <= tol:
            return True
    return False


@njit(cache=True)
def echo_sidelobes(key: np.ndarray, group: np.ndarray, group_bin: np.ndarray, u: np.ndarray,
                   snr: np.ndarray, min_ratio: float, bin_tol: int, std_du: np.ndarray,
                   std_resp: np.ndarray, env_du: np.ndarray, env_resp: np.ndarray,
                   margin: float, split: np.ndarray, twin_du: float) -> np.ndarray:
    """Echoes whose SNR is within ``margin`` of the in-phase sum of the beam responses
    of the stronger echoes (by ``min_ratio``) of other groups of their (frame,
    interval) ``key`` at about their bin (+- ``bin_tol``): (sum_b sqrt(snr_b
    resp(u_a - u_b)))^2, resp the standard distribution with its nulls filled by
    the sidelobe envelope. Sums run over b in index order. A group whose own split
    holds an echo within ``twin_du`` (in sin(angle)) of a split echo a has resolved
    a as a source of its own: its echoes do not explain a (two groups of one run
    that a valley cut apart each find both echoes of a split pair; ``split`` flags
    the echoes of splits)."""
    n = key.size
    out = np.zeros(n, np.bool_)
    order = np.argsort(key, kind="mergesort")
    lo = 0
    while lo < n:
        hi = lo
        while hi < n and key[order[hi]] == key[order[lo]]:
            hi += 1
        for sa in range(lo, hi):
            a = order[sa]
            field = 0.0
            for sb in range(lo, hi):
                b = order[sb]
                if (group[a] == group[b] or not snr[b] > snr[a] * min_ratio
                        or abs(group_bin[group[b]] - group_bin[group[a]]) > bin_tol):
                    continue
                if split[a] and _has_twin(order, lo, hi, group, split, u, group[b], u[a],
                                          twin_du):
                    continue
                du = u[a] - u[b]
                resp = max(np.interp(du, std_du, std_resp), np.interp(abs(du), env_du, env_resp))
                field += np.sqrt(snr[b] * resp)
            out[a] = field > 0.0 and snr[a] <= field * field * margin
        lo = hi
    return out


@njit(cache=True)
def unique_echoes(key: np.ndarray, beat: np.ndarray, ang: np.ndarray, snr: np.ndarray,
                  tol_hz: float, tol_deg: float) -> np.ndarray:
    """Which echoes survive dropping repeats of a stronger one: same (frame, interval)
    ``key``, beats within ``tol_hz`` and angles within ``tol_deg``. Echoes with a
    repeat are visited strongest first (ties by index); one is dropped when a kept
    echo repeats it."""
    n = key.size
    alive = np.ones(n, np.bool_)
    # Sorted by (key, beat), ties by index, as np.lexsort((beat, key)).
    o1 = np.argsort(beat, kind="mergesort")
    o = o1[np.argsort(key[o1], kind="mergesort")]
    ea = np.empty(max(4 * n, 1), np.int64)
    eb = np.empty(max(4 * n, 1), np.int64)
    ne = 0
    for i in range(n):
        a = o[i]
        for j in range(i + 1, n):
            b = o[j]
            if key[b] != key[a] or beat[b] - beat[a] > tol_hz:
                break
            if abs(ang[a] - ang[b]) <= tol_deg:
                if ne == ea.size:
                    ea2 = np.empty(2 * ne, np.int64)
                    eb2 = np.empty(2 * ne, np.int64)
                    ea2[:ne] = ea[:ne]
                    eb2[:ne] = eb[:ne]
                    ea, eb = ea2, eb2
                ea[ne] = a
                eb[ne] = b
                ne += 1
    if ne == 0:
        return alive
    has = np.zeros(n, np.bool_)
    for t in range(ne):
        has[ea[t]] = True
        has[eb[t]] = True
    nodes = np.nonzero(has)[0]
    visit = nodes[np.argsort(-snr[nodes], kind="mergesort")]
    kept = np.zeros(n, np.bool_)
    for q in visit:
        repeated = False
        for t in range(ne):
            if (ea[t] == q and kept[eb[t]]) or (eb[t] == q and kept[ea[t]]):
                repeated = True
                break
        if repeated:
            alive[q] = False
        else:
            kept[q] = True
    return alive


@njit(cache=True)
def stationary_consistent(frame: np.ndarray, speed: np.ndarray, nb: int, bin_mps: float,
                          max_mps: float, min_votes: int, tol_mps: np.ndarray) -> np.ndarray:
    """Candidates whose s = -rate / cos(azimuth) (``speed``) lies within their own
    ``tol_mps`` (per candidate: its rate noise) of their frame's stationary speed:
    the mean s of the candidates near the peak of the frame's histogram of s
    (``bin_mps`` bins, summed over three), if that peak has at least
    ``min_votes``. Returns the flags and each frame's stationary speed (NaN
    where the peak has fewer votes)."""
    nc = frame.size
    out = np.zeros(nc, np.bool_)
    s_frame = np.full(nb, np.nan)
    if nc < min_votes:
        return out, s_frame
    nbin = int(max_mps / bin_mps) + 2
    votes = np.zeros((nb, nbin))
    sb = np.empty(nc, np.int64)
    for c in range(nc):
        sb[c] = np.int64(np.floor(speed[c] / bin_mps))
        if 0 <= sb[c] < nbin:
            votes[frame[c], sb[c]] += 1.0
    strong = np.zeros(nb, np.bool_)
    centre = np.zeros(nb)
    for f in range(nb):
        best = -1.0
        peak = 0
        for i in range(nbin):
            sm = votes[f, i]
            if i + 1 < nbin:
                sm += votes[f, i + 1]
            if i > 0:
                sm += votes[f, i - 1]
            if sm > best:
                best, peak = sm, i
        strong[f] = best >= min_votes
        centre[f] = (peak + 0.5) * bin_mps
    total = np.zeros(nb)
    count = np.zeros(nb, np.int64)
    for c in range(nc):
        f = frame[c]
        if 0 <= sb[c] < nbin and strong[f] and abs(speed[c] - centre[f]) <= 1.5 * bin_mps:
            total[f] += speed[c]
            count[f] += 1
    for f in range(nb):
        if strong[f] and count[f] > 0:
            s_frame[f] = total[f] / count[f]
    for c in range(nc):
        f = frame[c]
        if 0 <= sb[c] < nbin and strong[f]:
            out[c] = abs(speed[c] - total[f] / max(count[f], 1)) <= tol_mps[c]
    return out, s_frame


@njit(cache=True)
def lone_stationary_halves(power: np.ndarray, frame: np.ndarray, interval: np.ndarray,
                           beat_bin: np.ndarray, partner_bin: np.ndarray, beam: np.ndarray,
                           u: np.ndarray, snr: np.ndarray, tol_bins: float, tol_u: float,
                           threshold: float, max_snr: float, max_ratio: float) -> np.ndarray:
    """Echoes whose stationary partner is in the other interval's map but not among its echoes.

    ``partner_bin`` is the fractional map bin where echo e's partner would lie
    were e a stationary object (NaN: no stationary world in its frame). It is
    confirmed when the larger of the two bracketing cells on the echo's beam
    exceeds ``threshold`` (a lower one than detection's: the beat and angle
    are predicted, not searched) and no echo of the other interval lies
    within ``tol_bins`` and ``tol_u`` of it (that echo would explain the
    power, and pairs with e on its own merits). Only an echo weak enough
    (``snr`` at most ``max_snr``) that its partner may have fallen below the
    detection threshold qualifies, and the confirmed level must be within
    ``max_ratio`` of its own (one object's two halves carry about the same
    power). Echoes are in frame order.
    """
    n = frame.size
    nbin = power.shape[2]
    out = np.zeros(n, np.bool_)
    lo_f = 0
    while lo_f < n:
        hi_f = lo_f
        while hi_f < n and frame[hi_f] == frame[lo_f]:
            hi_f += 1
        for e in range(lo_f, hi_f):
            b = partner_bin[e]
            if not np.isfinite(b) or snr[e] > max_snr:
                continue
            lo = int(np.floor(b))
            if lo < 0 or lo + 1 >= nbin:
                continue
            other = 1 - interval[e]
            p = max(power[frame[e], other, lo, beam[e]], power[frame[e], other, lo + 1, beam[e]])
            if not (p > threshold and p * max_ratio >= snr[e]):
                continue
            explained = False
            for o in range(lo_f, hi_f):
                if (interval[o] == other and abs(beat_bin[o] - b) <= tol_bins
                        and abs(u[o] - u[e]) <= tol_u):
                    explained = True
                    break
            out[e] = not explained
        lo_f = hi_f
    return out


@njit(cache=True)
def pair_candidates(up: np.ndarray, dn: np.ndarray, frame: np.ndarray, nb: int,
                    beat: np.ndarray, ang_deg: np.ndarray, snr: np.ndarray,
                    level_db: np.ndarray, width_deg: np.ndarray, c_mps: float,
                    range_denom: float, min_range_m: float, max_range_m: float,
                    by_angle: bool, tol_deg: float, sigmas: float, angle_noise2: float,
                    max_level_db: float, level_scale_db: float, width_scale_deg: float,
                    speed_denom: float):
    """The up x down candidate pairs of each frame that pass the pairing gates, with costs.

    ``up``, ``dn`` index the echoes of each interval, sorted by ``frame``.
    Candidates run over the up echoes in order and, for each, over the down
    echoes of its frame in order. A candidate's range c (fb_up + fb_down) / 2 /
    ``range_denom`` must lie in [``min_range_m``, ``max_range_m``]; by angle
    (``by_angle``) its angles must agree within max(``tol_deg``, ``sigmas`` x
    the angle difference's standard deviation, ``angle_noise2`` / max(snr, 1)
    per echo) and its levels within ``max_level_db``, and its cost is the sum
    of the squares of the angle mismatch in tolerances, the level mismatch per
    ``level_scale_db`` and the width mismatch per ``width_scale_deg`` (zero
    otherwise): squared, as a Gaussian log-likelihood, so that of two crossed
    pairings of two up and two down echoes the one that pairs the closer
    angles wins (absolute mismatches tie whenever both up angles lie on one
    side of both down angles). Returns the up and down positions (in ``up``, ``dn``),
    the echo indices, the cost and the stationary speed s = -rate / cos(azimuth)
    of each candidate (rate = -c fd / ``speed_denom``, fd = (fb_down - fb_up) / 2,
    azimuth the mean of the two angles; FmcwDbfRadar._stationary_consistent).
    """
    cd = np.zeros(nb, np.int64)
    for q in range(dn.size):
        cd[frame[dn[q]]] += 1
    sd = np.zeros(nb, np.int64)
    for f in range(1, nb):
        sd[f] = sd[f - 1] + cd[f - 1]
    total = 0
    for p in range(up.size):
        total += cd[frame[up[p]]]
    ci = np.empty(total, np.int64)
    cj = np.empty(total, np.int64)
    cost = np.zeros(total)
    speed = np.empty(total)
    m = 0
    for p in range(up.size):
        a = up[p]
        f = frame[a]
        for q in range(sd[f], sd[f] + cd[f]):
            b = dn[q]
            rr = c_mps * ((beat[a] + beat[b]) / 2.0) / range_denom
            if rr < min_range_m or rr > max_range_m:
                continue
            if by_angle:
                dang = abs(ang_deg[a] - ang_deg[b])
                tol = max(tol_deg, sigmas * np.sqrt(angle_noise2 / max(snr[a], 1.0)
                                                    + angle_noise2 / max(snr[b], 1.0)))
                dlevel = abs(level_db[a] - level_db[b])
                if not (dang <= tol and dlevel <= max_level_db):
                    continue
                cost[m] = ((dang / tol) ** 2 + (dlevel / level_scale_db) ** 2
                           + (abs(width_deg[a] - width_deg[b]) / width_scale_deg) ** 2)
            rate = -(c_mps * ((beat[b] - beat[a]) / 2.0) / speed_denom)
            speed[m] = -rate / np.cos(np.radians(0.5 * (ang_deg[a] + ang_deg[b])))
            ci[m] = p
            cj[m] = q
            m += 1
    return ci[:m], cj[:m], up[ci[:m]], dn[cj[:m]], cost[:m], speed[:m]


@njit(cache=True)
def measure_pairs(pa: np.ndarray, pb: np.ndarray, frame: np.ndarray, nb: int,
                  beat: np.ndarray, u: np.ndarray, snr: np.ndarray, c_mps: float,
                  range_denom: float, speed_denom: float):
    """Range, range rate, azimuth and SNR of the chosen (up ``pa``, down ``pb``) pairs.

    Pairs are put in frame order (stable); fr = (fb_up + fb_down) / 2 gives the
    range c fr / ``range_denom``, fd = (fb_down - fb_up) / 2 the rate -c fd /
    ``speed_denom``; the azimuth is the SNR-weighted mean of the two echoes'
    sin(angle), the SNR (dB) their mean. Returns the ordered pa, pb, the
    measurements and ``cuts`` (nb + 1,): frame f's pairs are cuts[f]:cuts[f + 1].
    """
    o = np.argsort(frame[pa], kind="mergesort")
    pa = pa[o]
    pb = pb[o]
    npair = pa.size
    rng_m = np.empty(npair)
    rate = np.empty(npair)
    az = np.empty(npair)
    snr_db = np.empty(npair)
    beat_up = np.empty(npair)
    beat_down = np.empty(npair)
    cuts = np.zeros(nb + 1, np.int64)
    for p in range(npair):
        a, b = pa[p], pb[p]
        fr = (beat[a] + beat[b]) / 2.0
        fdop = (beat[b] - beat[a]) / 2.0
        wu, wd = snr[a], snr[b]
        az[p] = np.arcsin(min(max((u[a] * wu + u[b] * wd) / (wu + wd), -1.0), 1.0))
        rng_m[p] = c_mps * fr / range_denom
        rate[p] = -(c_mps * fdop / speed_denom)
        snr_db[p] = 10.0 * np.log10((wu + wd) / 2.0)
        beat_up[p], beat_down[p] = beat[a], beat[b]
        cuts[frame[a] + 1] += 1
    for f in range(nb):
        cuts[f + 1] += cuts[f]
    return pa, pb, rng_m, rate, az, snr_db, beat_up, beat_down, cuts


@njit(cache=True)
def pairing_echoes(frame: np.ndarray, interval: np.ndarray, nu: np.ndarray, u: np.ndarray,
                   snr: np.ndarray, sample_rate_hz: float, nb: int, tol_hz: float,
                   tol_deg: float):
    """The echoes that pairing works on: beat (Hz), angle (deg) and level (dB) of every
    echo, and the up and down echoes (each sorted by frame, stable) that survive
    ``unique_echoes`` with ``tol_hz`` / ``tol_deg``. Returns beat, ang, level_db,
    up, dn, the per-frame counts cu, cd and the start of each frame's run su, sd."""
    ne = frame.size
    beat = np.empty(ne)
    ang = np.empty(ne)
    level_db = np.empty(ne)
    for i in range(ne):
        beat[i] = nu[i] * sample_rate_hz
        ang[i] = np.degrees(np.arcsin(min(max(u[i], -1.0), 1.0)))
        level_db[i] = 10.0 * np.log10(max(snr[i], 1e-30))
    alive = unique_echoes(frame * 2 + interval, beat, ang, snr, tol_hz, tol_deg)
    cu = np.zeros(nb, np.int64)
    cd = np.zeros(nb, np.int64)
    for i in range(ne):
        if alive[i]:
            if interval[i] == 0:
                cu[frame[i]] += 1
            else:
                cd[frame[i]] += 1
    su = np.zeros(nb, np.int64)
    sd = np.zeros(nb, np.int64)
    for f in range(1, nb):
        su[f] = su[f - 1] + cu[f - 1]
        sd[f] = sd[f - 1] + cd[f - 1]
    up = np.empty(su[nb - 1] + cu[nb - 1] if nb else 0, np.int64)
    dn = np.empty(sd[nb - 1] + cd[nb - 1] if nb else 0, np.int64)
    fill_u = su.copy()
    fill_d = sd.copy()
    for i in range(ne):  # echo order within a frame: a stable sort by frame
        if alive[i]:
            f = frame[i]
            if interval[i] == 0:
                up[fill_u[f]] = i
                fill_u[f] += 1
            else:
                dn[fill_d[f]] = i
                fill_d[f] += 1
    return beat, ang, level_db, up, dn, cu, cd, su, sd
