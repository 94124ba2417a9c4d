"""radar.noise.complex_noise: distribution, power, determinism by seed, validation."""

import numpy as np
import pytest
from scipy import stats

from radar.noise import complex_noise


def test_real_and_imaginary_parts_are_independent_normals_of_half_the_power():
    n = complex_noise(np.random.default_rng(1), (400_000,), power=3.0)
    assert n.dtype == np.complex64 and n.shape == (400_000,)
    re, im = n.real.astype(float), n.imag.astype(float)
    assert np.mean(np.abs(n.astype(complex)) ** 2) == pytest.approx(3.0, rel=0.01)
    for part in (re, im):
        z = part / np.sqrt(1.5)
        assert stats.kstest(z, "norm").pvalue > 1e-3
        assert abs(stats.kurtosis(z)) < 0.03 and abs(stats.skew(z)) < 0.02
        # the ziggurat's base strip and tail: beyond 3.44 sigma, and far out
        for k in (2.0, 3.44, 4.5):
            expected = 2.0 * stats.norm.sf(k) * z.size
            assert abs(np.sum(np.abs(z) > k) - expected) < 5.0 * np.sqrt(expected) + 2.0
    assert abs(np.corrcoef(re, im)[0, 1]) < 0.01
    # white: neighbouring samples uncorrelated
    assert abs(np.corrcoef(re[:-1], re[1:])[0, 1]) < 0.01


def test_same_seed_same_noise_bit_for_bit_and_the_generator_advances():
    a = complex_noise(np.random.default_rng(5), (3, 8, 16))
    b = complex_noise(np.random.default_rng(5), (3, 8, 16))
    assert np.array_equal(a.view(np.uint32), b.view(np.uint32))
    rng = np.random.default_rng(5)
    first, second = complex_noise(rng, 64), complex_noise(rng, 64)
    assert not np.array_equal(first, second)
    assert complex_noise(rng, (2, 0)).shape == (2, 0)
    assert np.all(complex_noise(rng, 10, power=0.0) == 0)


@pytest.mark.parametrize(
    "args, match",
    [((np.random.default_rng(0), 4, -1.0), "power"),
     ((np.random.default_rng(0), (2, -1)), "shape"),
     ((0, 4), "Generator")],
)
def test_bad_input_is_a_clear_error(args, match):
    with pytest.raises(ValueError, match=match):
        complex_noise(*args)


@pytest.mark.parametrize("bit_generator", [np.random.PCG64, np.random.SFC64, np.random.Philox,
                                           np.random.MT19937])
def test_a_batch_of_frames_is_each_frames_own_noise_bit_for_bit(bit_generator):
    # fill_frames with draw_seed per generator is complex_noise of each generator alone,
    # and leaves each generator where complex_noise leaves it.
    from radar.noise import draw_seed, fill_frames

    gens = [np.random.Generator(bit_generator(s)) for s in range(5)]
    twins = [np.random.Generator(bit_generator(s)) for s in range(5)]
    out = np.empty((5, 2, 8, 16), np.complex64)
    fill_frames(np.array([draw_seed(g) for g in gens], np.uint64), out, 3.0)
    for f, twin in enumerate(twins):
        alone = complex_noise(twin, (2, 8, 16), 3.0)
        assert np.array_equal(out[f].view(np.uint32), alone.view(np.uint32))
        assert gens[f].random() == twin.random()
    with pytest.raises(ValueError, match="one seed per frame"):
        fill_frames(np.zeros(4, np.uint64), out, 1.0)
