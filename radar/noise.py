"""Receiver noise: complex white Gaussian noise, cheap and reproducible from a Generator.

``complex_noise(rng, shape, power)`` returns complex64 samples whose real and
imaginary parts are independent N(0, power / 2), so E|n|^2 = power. One
64-bit seed is drawn from the passed ``numpy.random.Generator`` per call, and
a compiled generator expands it: a SplitMix64 counter stream (Steele, Lea and
Flood 2014) feeding Marsaglia and Tsang's ziggurat (2000) with 128 layers.
The layer index and the sample's 32 value bits come from different bits of
each 64-bit word, which avoids the correlation Doornik (2005) found in the
original's shared 32-bit word. The same Generator state gives the same noise,
bit for bit; the caller's Generator advances by one draw. ``fill_frames`` fills
a batch of frames, each from its own generator's seed (``draw_seed``), in one
compiled call.

Why not ``Generator.standard_normal``: its float32 ziggurat is the same
method, but a radar frame needs tens of thousands of samples per call and the
compiled loop writes them straight into the complex64 buffer.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from radar.validation import require_generator, require_range

_LAYERS = 128
_M1 = 2.0**31
_R = 3.442619855899  # the ziggurat's base-strip edge for 128 layers
_V = 9.91256303526217e-3  # the area of each layer


def _tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Marsaglia and Tsang's (kn, wn, fn) tables for the normal ziggurat, 128 layers."""
    kn = np.zeros(_LAYERS, np.int64)
    wn = np.zeros(_LAYERS)
    fn = np.zeros(_LAYERS)
    dn = tn = _R
    q = _V / math.exp(-0.5 * dn * dn)
    kn[0] = int((dn / q) * _M1)
    kn[1] = 0
    wn[0] = q / _M1
    wn[_LAYERS - 1] = dn / _M1
    fn[0] = 1.0
    fn[_LAYERS - 1] = math.exp(-0.5 * dn * dn)
    for i in range(_LAYERS - 2, 0, -1):
        dn = math.sqrt(-2.0 * math.log(_V / dn + math.exp(-0.5 * dn * dn)))
        kn[i + 1] = int((dn / tn) * _M1)
        tn = dn
        fn[i] = math.exp(-0.5 * dn * dn)
        wn[i] = dn / _M1
    return kn, wn, fn


_KN, _WN, _FN = _tables()


@njit(cache=True)
def _splitmix(state: np.uint64) -> tuple:
    """(next state, 64 random bits) of the SplitMix64 sequence."""
    state = state + np.uint64(0x9E3779B97F4A7C15)
    z = state
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return state, z ^ (z >> np.uint64(31))


@njit(cache=True)
def _uniform(state: np.uint64) -> tuple:
    """(next state, a uniform in (0, 1)) from the top 53 bits."""
    state, z = _splitmix(state)
    return state, ((z >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740994.0)


@njit(cache=True)
def _fill_normal(seed: np.uint64, out: np.ndarray, scale: float,
                 kn: np.ndarray, wn: np.ndarray, fn: np.ndarray) -> None:
    """Fill ``out`` (float32, flat) with N(0, scale^2) samples by the ziggurat."""
    state = seed
    for i in range(out.size):
        while True:
            state, z = _splitmix(state)
            hz = np.int64(np.int32(np.uint32(z >> np.uint64(32))))  # signed 32 value bits
            iz = np.int64(z & np.uint64(_LAYERS - 1))  # layer from independent low bits
            if abs(hz) < kn[iz]:
                x = hz * wn[iz]
                break
            x = hz * wn[iz]
            if iz == 0:  # the tail beyond R (Marsaglia's method)
                while True:
                    state, u1 = _uniform(state)
                    state, u2 = _uniform(state)
                    xt = -math.log(u1) / _R
                    if -2.0 * math.log(u2) >= xt * xt:
                        break
                x = _R + xt if hz > 0 else -_R - xt
                break
            state, u = _uniform(state)
            if fn[iz] + u * (fn[iz - 1] - fn[iz]) < math.exp(-0.5 * x * x):
                break
        out[i] = x * scale


def complex_noise(
    rng: np.random.Generator, shape: int | tuple[int, ...], power: float = 1.0
) -> np.ndarray:
    """Complex white Gaussian noise of mean power ``power`` per sample, complex64.

    Parameters
    ----------
    rng : numpy.random.Generator
        The source of randomness (advanced by one draw).
    shape : int or tuple of int
        Shape of the result.
    power : float
        E|n|^2 per sample (each of the real and imaginary parts has variance
        power / 2).

    Returns
    -------
    numpy.ndarray
        complex64 array of ``shape``.

    Examples
    --------
    >>> n = complex_noise(np.random.default_rng(0), (4, 1000), power=2.0)
    >>> n.dtype, n.shape, bool(abs(np.mean(np.abs(n) ** 2) - 2.0) < 0.2)
    (dtype('complex64'), (4, 1000), True)
    """
    require_generator(rng)
    require_range("complex_noise", "power", power, 0.0, math.inf)
    dims = (int(shape),) if isinstance(shape, int | np.integer) else tuple(int(s) for s in shape)
    if any(d < 0 for d in dims):
        raise ValueError(f"complex_noise.shape must be non-negative, got {shape!r}")
    return noise_unchecked(rng, dims, power)


def noise_unchecked(rng: np.random.Generator, shape: tuple[int, ...], power: float) -> np.ndarray:
    """``complex_noise`` without its argument checks (the same draws, bit for bit), for a
    caller that made ``shape`` (a tuple of ints) and ``power`` itself: a radar's own
    frame buffer, every cycle."""
    out = np.empty(shape, np.complex64)
    _fill_normal(draw_seed(rng), out.reshape(-1).view(np.float32), math.sqrt(0.5 * power),
                 _KN, _WN, _FN)
    return out


#: Bit generators whose raw output is one full 64-bit word (``random_raw`` is then the
#: draw ``Generator.integers(0, 2**64 - 1, dtype=np.uint64, endpoint=True)`` makes).
_RAW64 = (np.random.PCG64, np.random.PCG64DXSM, np.random.SFC64, np.random.Philox)


def draw_seed(rng: np.random.Generator) -> np.uint64:
    """The one 64-bit seed ``complex_noise`` draws from ``rng`` (advancing it by one draw).

    For the 64-bit bit generators it is the raw next word, read without the
    bounded-integer machinery of ``Generator.integers`` (the same value, 7 x cheaper);
    any other (MT19937) goes through ``integers``.
    """
    if type(rng.bit_generator) in _RAW64:
        return np.uint64(rng.bit_generator.random_raw())
    return np.uint64(rng.integers(0, 2**64 - 1, dtype=np.uint64, endpoint=True))


def fill_frames(seeds: np.ndarray, out: np.ndarray, power: float) -> None:
    """Fill each frame ``out[i]`` (complex64, frames on the first axis, C-contiguous)
    with ``complex_noise`` of mean power ``power`` from ``seeds[i]`` (``draw_seed`` of
    that frame's generator), in one compiled call: frame i is then exactly
    ``complex_noise(generator_i, out[i].shape, power)``."""
    if out.dtype != np.complex64 or not out.flags.c_contiguous or len(seeds) != out.shape[0]:
        raise ValueError("fill_frames needs a C-contiguous complex64 array with one seed "
                         "per frame")
    flat = out.reshape(out.shape[0], -1).view(np.float32)
    _fill_frames(np.asarray(seeds, np.uint64), flat, math.sqrt(0.5 * power), _KN, _WN, _FN)


@njit(cache=True)
def _fill_frames(seeds: np.ndarray, out: np.ndarray, scale: float,
                 kn: np.ndarray, wn: np.ndarray, fn: np.ndarray) -> None:
    """``_fill_normal`` of each row of ``out`` (frames, samples) float32 from its seed."""
    for f in range(out.shape[0]):
        _fill_normal(seeds[f], out[f], scale, kn, wn, fn)
