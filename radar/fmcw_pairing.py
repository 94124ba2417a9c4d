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
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def echo_sidelobes(key: np.ndarray, group: np.ndarray, group_bin: np.ndarray, u: np.ndarray,
                   snr: np.ndarray, min_ratio: float, bin_tol: int, std_du: np.ndarray,
                   std_resp: np.ndarray, env_du: np.ndarray, env_resp: np.ndarray,
                   margin: float) -> np.ndarray:
    """Echoes whose SNR is within ``margin`` of the in-phase sum of the beam responses
    of the stronger echoes (by ``min_ratio``) of other groups of their (frame,
    interval) ``key`` at about their bin (+- ``bin_tol``): (sum_b sqrt(snr_b
    resp(u_a - u_b)))^2, resp the standard distribution with its nulls filled by
    the sidelobe envelope. Sums run over b in index order."""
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
                          max_mps: float, min_votes: int, tol_mps: float) -> np.ndarray:
    """Candidates whose s = -rate / cos(azimuth) (``speed``) lies within ``tol_mps`` of
    their frame's stationary speed: the mean s of the candidates near the peak of
    the frame's histogram of s (``bin_mps`` bins, summed over three), if that
    peak has at least ``min_votes``. Returns the flags and each frame's
    stationary speed (NaN where the peak has fewer votes)."""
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
            out[c] = abs(speed[c] - total[f] / max(count[f], 1)) <= tol_mps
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
