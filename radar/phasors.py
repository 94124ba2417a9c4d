"""Complex phasors exp(j 2 pi cycles) in single precision, cheaply.

numpy's complex exponential is a scalar loop in double precision; float32
cosine and sine are vectorised and several times faster. Phases are formed in
cycles in float64 and, when they can be large (a tone over many samples),
reduced to +-1/2 cycle first, so that the float32 result is accurate to about
1e-6 whatever the phase.
"""

from __future__ import annotations

import math

import numpy as np

_TWO_PI = 2.0 * math.pi


def cis(cycles: np.ndarray, reduce: bool = True) -> np.ndarray:
    """exp(j 2 pi cycles) as complex64; ``reduce=False`` for phases of a few cycles at most."""
    if reduce:
        cycles = cycles - np.rint(cycles)
    phase = (cycles * _TWO_PI).astype(np.float32)
    out = np.empty(phase.shape, np.complex64)
    np.cos(phase, out=out.real)
    np.sin(phase, out=out.imag)
    return out
