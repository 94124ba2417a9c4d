"""Compiled level peaks and peak grouping of the FMCW-DBF beam x beat maps (radar.fmcw).

Three kernels (numba, nopython, cached) over the batch's power maps
(batch, 2 intervals, bins, beams), float32 in units of the cell noise power:

- ``level_peaks``: local maxima in beat per beam above the threshold, minus
  those the Hann window's range sidelobes of a stronger peak of the same
  beam explain (stage 4 of radar.fmcw);
- ``peak_runs``: groups of peaks in adjacent beams at one bin (a run of
  consecutive cells of the beam-last map), broken at beam-profile valleys
  deeper than the valley depth (stage 5, grouping tolerance 0);
- ``group_stats``: per group the beam profile at its bin, the beat spectrum
  around it, the edges where the level has fallen a given drop (twice: the
  group's edges and the split window's), the typical angle interpolated
  between beams, and the sidelobe guard against stronger groups.

Comparisons are made in the precision numpy made them in: float32 levels
against the float32 threshold, float32 logarithms of levels.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _range_sidelobes(idx: np.ndarray, level: np.ndarray, nbin: int, nbeam: int,
                     threshold: float, range_env: np.ndarray, margin: float) -> np.ndarray:
    """Which peaks are range sidelobes of a stronger peak of the same (frame,
    interval, beam): ``level_peaks``'s rule, over the peaks sorted by that key."""
    n = idx.size
    key = np.empty(n, np.int64)
    for p in range(n):
        c = idx[p]
        key[p] = (c // (nbin * nbeam)) * nbeam + c % nbeam
    order = np.argsort(key, kind="mergesort")
    drop = np.zeros(n, np.bool_)
    lo = 0
    while lo < n:
        hi = lo
        while hi < n and key[order[hi]] == key[order[lo]]:
            hi += 1
        for sb in range(lo, hi):
            b = order[sb]
            vb = np.float64(level[b])
            if not vb * range_env[2] * margin > threshold:
                continue
            mb = (idx[b] // nbeam) % nbin
            for sa in range(lo, hi):
                a = order[sa]
                va = np.float64(level[a])
                d = abs((idx[a] // nbeam) % nbin - mb)
                if d >= 2 and vb > va:
                    env = range_env[min(d, range_env.size - 1)]
                    if va <= vb * env * margin:
                        drop[a] = True
        lo = hi
    return drop


@njit(cache=True)
def level_peaks(power: np.ndarray, threshold: float, range_env: np.ndarray, margin: float):
    """Level peaks of the maps in flat order: flat index into ``power``, frame, interval,
    beam, bin and level.

    A cell is a peak when it exceeds the threshold, is above its lower-bin and
    at least its upper-bin neighbour (bins 0 and the last are never peaks).
    A peak ``d`` >= 2 bins from a stronger peak of the same (frame, interval,
    beam) whose level times the window's envelope ``range_env[d]`` (and the
    ``margin``) reaches it is a range sidelobe and is dropped; only peaks
    whose sidelobes can reach the threshold are sources.
    """
    nb, ni, nbin, nbeam = power.shape
    flat = power.reshape(-1)
    thr32 = np.float32(threshold)
    # Two passes (mark, then fill), so that the scan's loop has no reallocation; the
    # marks combine the three tests without branches (the loop vectorises).
    is_peak = np.zeros(flat.size, np.bool_)
    for fi in range(nb * ni):
        base = fi * nbin * nbeam
        for c in range(base + nbeam, base + (nbin - 1) * nbeam):
            v = flat[c]
            is_peak[c] = (v > thr32) & (v > flat[c - nbeam]) & (v >= flat[c + nbeam])
    n = 0
    for c in range(flat.size):
        n += is_peak[c]
    idx = np.empty(n, np.int64)
    p = 0
    for c in range(flat.size):
        if is_peak[c]:
            idx[p] = c
            p += 1
    level = np.empty(n, np.float32)
    for p in range(n):
        level[p] = flat[idx[p]]
    drop = _range_sidelobes(idx, level, nbin, nbeam, threshold, range_env, margin)
    n_keep = n - np.count_nonzero(drop)
    out_idx = np.empty(n_keep, np.int64)
    out_level = np.empty(n_keep, np.float32)
    frame = np.empty(n_keep, np.int64)
    interval = np.empty(n_keep, np.int64)
    beam = np.empty(n_keep, np.int64)
    beat_bin = np.empty(n_keep, np.int64)
    p = 0
    for a in range(n):
        if drop[a]:
            continue
        c = idx[a]
        out_idx[p] = c
        out_level[p] = level[a]
        beam[p] = c % nbeam
        beat_bin[p] = (c // nbeam) % nbin
        frame[p] = c // (nbeam * nbin * ni)
        interval[p] = (c // (nbeam * nbin)) % ni
        p += 1
    return out_idx, frame, interval, beam, beat_bin, out_level


@njit(cache=True)
def _valleys(start: np.ndarray, lv: np.ndarray, valley_db: float) -> np.ndarray:
    """Which peaks are valleys (``peak_runs``): lower than the left and no higher than
    the right neighbour, more than ``valley_db`` below the run's maxima on both sides
    (``lv``: log10 levels; ``start``: the first peak of each run of adjacent beams)."""
    npk = lv.size
    # Valleys, from the runs before the valley test (running maxima inside each run).
    left_max = np.empty(npk)
    right_max = np.empty(npk)
    for p in range(npk):
        left_max[p] = lv[p] if start[p] else max(left_max[p - 1], lv[p])
    for p in range(npk - 1, -1, -1):
        last = p == npk - 1 or start[p + 1]
        right_max[p] = lv[p] if last else max(right_max[p + 1], lv[p])
    valley = np.zeros(npk, np.bool_)
    if npk >= 3:
        for p in range(1, npk - 1):
            if start[p] or start[p + 1]:
                continue
            if lv[p] < lv[p - 1] and lv[p] <= lv[p + 1]:
                depth = min(left_max[p - 1], right_max[p + 1]) - lv[p]
                valley[p] = depth > valley_db / 10.0
    return valley


@njit(cache=True)
def peak_runs(flat: np.ndarray, beam: np.ndarray, level: np.ndarray, nbin: int, nbeam: int,
              valley_db: float):
    """Groups of peaks (in flat order) for grouping tolerance 0.

    A run of adjacent beams at one bin is a run of consecutive flat indices;
    it breaks at a valley: a peak lower than its left and no higher than its
    right neighbour whose run's highest peaks on both sides are more than
    ``valley_db`` above it. Returns per peak its group label, and per group
    its highest peak (the first of equals), first and last beam; groups are
    numbered by their first peak in (frame, interval, beam, bin) order.
    """
    npk = flat.size
    start = np.ones(npk, np.bool_)
    for p in range(1, npk):
        start[p] = (flat[p] - flat[p - 1] != 1) or beam[p] == 0
    lv = np.empty(npk, np.float32)
    for p in range(npk):
        lv[p] = np.log10(max(level[p], np.float32(1e-30)))
    valley = _valleys(start, lv, valley_db)
    run = np.empty(npk, np.int64)
    r = -1
    for p in range(npk):
        if start[p] or valley[p]:
            r += 1
        run[p] = r
    ng = r + 1
    first = np.empty(ng, np.int64)
    last = np.empty(ng, np.int64)
    top = np.empty(ng, np.int64)
    for p in range(npk):
        q = run[p]
        if p == 0 or run[p - 1] != q:
            first[q] = p
            top[q] = p
        elif level[p] > level[top[q]]:
            top[q] = p
        last[q] = p
    key = np.empty(ng, np.int64)
    for q in range(ng):
        f = first[q]
        fi = flat[f] // (nbin * nbeam)
        m = (flat[f] // nbeam) % nbin
        key[q] = (fi * nbeam + beam[f]) * nbin + m
    perm = np.argsort(key)
    rank = np.empty(ng, np.int64)
    for q in range(ng):
        rank[perm[q]] = q
    label = np.empty(npk, np.int64)
    for p in range(npk):
        label[p] = rank[run[p]]
    top_out = np.empty(ng, np.int64)
    jmin = np.empty(ng, np.int64)
    jmax = np.empty(ng, np.int64)
    for q in range(ng):
        top_out[q] = top[perm[q]]
        jmin[q] = beam[first[perm[q]]]
        jmax[q] = beam[last[perm[q]]]
    return label, top_out, jmin, jmax


@njit(cache=True)
def _edge(profile, gj, jmin, jmax, floor, ang, side):
    """The angle where the row's level crosses ``floor`` on one side (-1 left, +1 right)
    of the typical beam gj, interpolated in log level (the edge beam if none)."""
    nbeam = profile.size
    out = -1 if side < 0 else nbeam
    j = gj + side
    while 0 <= j < nbeam:
        if profile[j] < floor or j < jmin - 1 or j > jmax + 1:
            out = j
            break
        j += side
    inner = min(max(out - side, 0), nbeam - 1)
    o = min(max(out, 0), nbeam - 1)
    frac = 0.0
    if 0 <= out < nbeam:
        a_out = np.log(max(profile[o], np.float32(1e-30)))
        a_in = np.log(max(profile[inner], np.float32(1e-30)))
        frac = (a_in - np.log(floor)) / max(a_in - a_out, 1e-12)
        frac = min(max(frac, 0.0), 1.0)
    return ang[inner] + frac * (ang[o] - ang[inner])


@njit(cache=True)
def group_stats(power: np.ndarray, gf: np.ndarray, gi: np.ndarray, gj: np.ndarray,
                gm: np.ndarray, jmin: np.ndarray, jmax: np.ndarray, ang: np.ndarray,
                beam_u: np.ndarray, drops_db: np.ndarray, step_deg: float,
                env_du: np.ndarray, env_resp: np.ndarray, bin_tol: int, margin: float):
    """Per group (frame gf, interval gi, typical beam gj, bin gm, beams jmin..jmax):
    its beam profile (G, beams) and beat spectrum (G, 3) at the typical cell,
    left and right edges (G, 2) for each drop of ``drops_db``, the interpolated
    typical angle (deg) and whether a stronger group of its frame, interval and
    bin (+- ``bin_tol``) explains it through the sidelobe envelope (``margin``).
    """
    ng = gf.size
    nbin, nbeam = power.shape[2], power.shape[3]
    profile = np.empty((ng, nbeam), np.float32)
    lp_bins = np.empty((ng, 3), np.float32)
    nd = drops_db.size
    left = np.empty((nd, ng))
    right = np.empty((nd, ng))
    angle0 = np.empty(ng)
    for g in range(ng):
        row = power[gf[g], gi[g], gm[g]]
        profile[g] = row
        for d in range(3):
            m = min(max(gm[g] + d - 1, 0), nbin - 1)
            lp_bins[g, d] = power[gf[g], gi[g], m, gj[g]]
        peak = row[gj[g]]
        for d in range(nd):
            floor = peak * 10.0 ** (-drops_db[d] / 10.0)
            left[d, g] = _edge(row, gj[g], jmin[g], jmax[g], floor, ang, -1)
            right[d, g] = _edge(row, gj[g], jmin[g], jmax[g], floor, ang, 1)
        # Typical angle: the vertex of the parabola through the log levels (float32).
        j = gj[g]
        dj = np.float32(0.0)
        if 0 < j < nbeam - 1:
            a = np.log(max(row[j - 1], np.float32(1e-30)))
            b = np.log(max(row[j], np.float32(1e-30)))
            c = np.log(max(row[j + 1], np.float32(1e-30)))
            den = a - np.float32(2.0) * b + c
            if den < 0.0:
                dj = min(max(np.float32(0.5) * (a - c) / den, np.float32(-0.5)), np.float32(0.5))
        angle0[g] = ang[j] + dj * step_deg
    sidelobe = np.zeros(ng, np.bool_)
    lo = 0
    while lo < ng:  # groups are in (frame, interval) order
        hi = lo
        while hi < ng and gf[hi] == gf[lo] and gi[hi] == gi[lo]:
            hi += 1
        for a in range(lo, hi):
            la = np.float64(power[gf[a], gi[a], gm[a], gj[a]])
            for b in range(lo, hi):
                lb = np.float64(power[gf[b], gi[b], gm[b], gj[b]])
                if a == b or not lb > la or abs(gm[b] - gm[a]) > bin_tol:
                    continue
                du = beam_u[gj[a]] - np.sin(np.radians(angle0[b]))
                if la <= lb * np.interp(abs(du), env_du, env_resp) * margin:
                    sidelobe[a] = True
                    break
        lo = hi
    return profile, lp_bins, left, right, angle0, sidelobe
