"""Exploration noise: spectra, marginals, temporal correlation, seeding."""

import numpy as np
import pytest
from scipy import stats

from minav_core.noise import NOISE_KINDS, make_noise


def psd_slope(x: np.ndarray) -> float:
    """Log-log slope of the mean periodogram of the columns of x, over the inner frequency band."""
    x = x - x.mean(axis=0)
    power = (np.abs(np.fft.rfft(x, axis=0)) ** 2).mean(axis=1)
    f = np.fft.rfftfreq(len(x))
    band = (f > 2.0 / len(x)) & (f < 0.25)
    return float(np.polyfit(np.log(f[band]), np.log(power[band]), 1)[0])


def lag1(x: np.ndarray) -> float:
    x = x - x.mean(axis=0)
    return float((x[1:] * x[:-1]).sum() / (x * x).sum())


def iid_draws(kind: str, seed: int = 0, n: int = 3000) -> np.ndarray:
    """One value from each of n independent sequences: i.i.d. draws of the marginal."""
    return make_noise(kind, 128, n, np.random.default_rng(seed))[64].astype(np.float64)


@pytest.mark.parametrize("kind", NOISE_KINDS)
def test_shape_range_dtype_and_seeding(kind):
    a = make_noise(kind, 300, 3, np.random.default_rng(7))
    assert a.shape == (300, 3) and a.dtype == np.float32
    assert a.min() >= -1.0 and a.max() <= 1.0
    np.testing.assert_array_equal(a, make_noise(kind, 300, 3, np.random.default_rng(7)))
    assert not np.array_equal(a, make_noise(kind, 300, 3, np.random.default_rng(8)))

    # the dimensions are independent sequences: no correlation between columns on average
    many = make_noise(kind, 256, 300, np.random.default_rng(9))
    corr = np.corrcoef(many.T)
    assert abs(corr[~np.eye(300, dtype=bool)].mean()) < 0.01


@pytest.mark.parametrize("kind, slope", [("pink_gaussian", -1.0), ("pink_uniform", -1.0),
                                         ("white_gaussian", 0.0), ("white_uniform", 0.0)])
def test_power_spectrum_slope(kind, slope):
    x = make_noise(kind, 2048, 64, np.random.default_rng(1))
    assert psd_slope(x) == pytest.approx(slope, abs=0.15)


def test_beta_shapes_the_spectrum():
    x = make_noise("pink_gaussian", 2048, 64, np.random.default_rng(2), beta=2.0)
    assert psd_slope(x) == pytest.approx(-2.0, abs=0.2)


@pytest.mark.parametrize("kind", ["pink_uniform", "white_uniform"])
def test_uniform_marginals(kind):
    draws = iid_draws(kind)
    assert stats.kstest(draws, stats.uniform(loc=-1, scale=2).cdf).pvalue > 0.01
    # and the test has power: the Gaussian kinds are far from uniform
    gauss = iid_draws(kind.replace("uniform", "gaussian"))
    assert stats.kstest(gauss, stats.uniform(loc=-1, scale=2).cdf).pvalue < 1e-6


@pytest.mark.parametrize("kind", ["pink_gaussian", "white_gaussian"])
def test_gaussian_marginals(kind):
    draws = iid_draws(kind) * 3.0  # the Gaussian kinds put the bound at 3 sigma (0.27 % clipped)
    assert stats.kstest(draws, "norm").pvalue > 0.01
    assert stats.kstest(iid_draws(kind.replace("gaussian", "uniform")) * 3.0, "norm").pvalue < 1e-6


def test_cdf_transform_keeps_temporal_correlation():
    pu = make_noise("pink_uniform", 1000, 32, np.random.default_rng(3))
    pg = make_noise("pink_gaussian", 1000, 32, np.random.default_rng(3))
    wu = make_noise("white_uniform", 1000, 32, np.random.default_rng(3))
    assert lag1(pu) == pytest.approx(lag1(pg), abs=0.05)
    assert lag1(pu) > lag1(wu) + 0.4
    assert abs(lag1(wu)) < 0.05
    # same seed, same underlying pink sequence: the transform is monotone, so ranks agree
    rho = np.mean([stats.spearmanr(pu[:, i], pg[:, i]).statistic for i in range(pu.shape[1])])
    assert rho > 0.999


def test_ou_is_correlated_and_reverts():
    x = make_noise("ou", 2000, 400, np.random.default_rng(4), ou_theta=0.15, ou_sigma=0.1)
    assert lag1(x) == pytest.approx(0.85, abs=0.02)  # AR(1) coefficient 1 - theta
    assert abs(x.mean()) < 0.02
    # started from the stationary law: the spread across sequences is the same at every step
    stationary = 0.1 / np.sqrt(1 - 0.85 ** 2)
    assert x[0].std() == pytest.approx(stationary, rel=0.15)
    assert x[-1].std() == pytest.approx(stationary, rel=0.15)


def test_unknown_kind_names_the_key():
    with pytest.raises(ValueError, match="collect.noise"):
        make_noise("brown", 10, 3, np.random.default_rng(0))
