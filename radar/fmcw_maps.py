"""FMCW-DBF beam x beat power maps from the beam former's output: power and floor (compiled).

``FmcwDbfRadar._maps`` windows and transforms the samples (scipy.fft, complex64)
and forms the beams with one matrix product per frame (BLAS; a compiled loop over
the 8 x 41 weights is slower than the BLAS kernel). ``beam_power(beams, n_bins,
floor_level, ln2)`` then turns the beam outputs into the power maps (batch, 2
intervals, bins, beams), float32, beams last, in units of the cell noise power,
and references each beam to its floor in the same pass:

- the power of each complex cell, |.|^2;
- per beam, the count of cells above ``floor_level`` (the raised-floor test of
  ``FmcwDbfRadar._maps``): a beam where more than half the cells exceed it has
  its median above ``floor_level`` and is divided by its measured floor
  (median / ln 2). A count is far cheaper than a median, and the median is
  taken only then.

In numpy these were four passes over the map (square, add, compare and count,
gather and divide); here it is one. Each frame's map depends only on its own
beams, so a frame gives the same map alone or in any batch.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def beam_power(beams: np.ndarray, n_intervals: int, floor_level: np.float32,
               ln2: np.float32) -> np.ndarray:
    """Power maps (B, n_intervals, bins, beams) float32 of ``beams`` (B, n_intervals x bins,
    beams) complex64, each beam whose cells exceed ``floor_level`` in more than half
    the bins re-referenced to its own floor (median / ``ln2``, numpy's median: the
    middle cell, or the mean of the middle two)."""
    nb, rows, n_beams = beams.shape
    n_bins = rows // n_intervals
    out = np.empty((nb, n_intervals, n_bins, n_beams), np.float32)
    above = np.empty(n_beams, np.int32)
    col = np.empty(n_bins, np.float32)
    h = n_bins // 2
    for b in range(nb):
        for iv in range(n_intervals):
            above[:] = 0
            for mi in range(n_bins):
                src = beams[b, iv * n_bins + mi]
                dst = out[b, iv, mi]
                for j in range(n_beams):
                    v = src[j]
                    p = v.real * v.real + v.imag * v.imag
                    dst[j] = p
                    above[j] += np.int32(p > floor_level)
            for j in range(n_beams):
                if above[j] * 2 <= n_bins:
                    continue
                # The median is above floor_level: re-reference the beam to its floor.
                for mi in range(n_bins):
                    col[mi] = out[b, iv, mi, j]
                part = np.partition(col, h)
                if n_bins % 2:
                    med = part[h]
                else:
                    lower = part[0]
                    for i in range(1, h):
                        lower = max(lower, part[i])
                    med = (lower + part[h]) * np.float32(0.5)
                floor = med / ln2
                for mi in range(n_bins):
                    out[b, iv, mi, j] = out[b, iv, mi, j] / floor
    return out
