"""Exploration noise: one independent sequence per action dimension, values in [-1, 1].

Kinds (`make_noise(kind, ...)`):

- `pink_uniform` (the paper's default): a coloured Gaussian sequence x_t (below) mapped
  through the standard normal CDF, a_t = 2 * Phi(x_t) - 1. Phi is monotone, so the
  temporal structure (ranks, correlation) is kept while every marginal becomes exactly
  uniform on [-1, 1].
- `pink_gaussian`: the same x_t scaled and clipped, a_t = clip(x_t / 3, -1, 1): the action
  bounds sit at three standard deviations (0.27 % of samples clipped), so as in the paper
  the robot rarely commands speeds near its limits.
- `white_uniform`: i.i.d. uniform on [-1, 1].
- `white_gaussian`: i.i.d. clip(N(0, 1) / 3, -1, 1), the same scaling as pink_gaussian.
- `ou`: Ornstein-Uhlenbeck, x_{t+1} = (1 - theta) x_t + sigma * eps_t started from its
  stationary law N(0, sigma^2 / (1 - (1 - theta)^2)), clipped to [-1, 1].

Coloured Gaussian noise (power spectrum S(f) ~ 1 / f^beta, beta = 1 is pink): random
complex Gaussian coefficients on the rfft frequency grid are scaled by f^(-beta/2) (the
lowest frequency 1/n stands in for f = 0, as in Timmer & Koenig 1995 and the
`colorednoise` package), transformed back with the inverse FFT, and divided by the
exact standard deviation implied by those scales, so each x_t is N(0, 1).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter
from scipy.special import ndtr

NOISE_KINDS = ("pink_uniform", "pink_gaussian", "white_uniform", "white_gaussian", "ou")
GAUSSIAN_SIGMAS_TO_BOUND = 3.0  # Gaussian kinds: the action bound is this many standard deviations


def colored_gaussian(n_steps: int, dims: int, rng: np.random.Generator, beta: float = 1.0) -> np.ndarray:
    """float64 [n_steps, dims]: independent power-law (1/f^beta) sequences, each x_t ~ N(0, 1)."""
    freqs = np.fft.rfftfreq(n_steps)
    freqs[0] = 1.0 / n_steps  # low-frequency cutoff: the DC term gets the weight of f = 1/n
    scale = freqs ** (-beta / 2.0)
    re = rng.standard_normal((len(freqs), dims))
    im = rng.standard_normal((len(freqs), dims))
    im[0] = 0.0  # DC and (for even n) Nyquist coefficients are real
    real_only = np.zeros(len(freqs), dtype=bool)
    real_only[0] = True
    if n_steps % 2 == 0:
        im[-1] = 0.0
        real_only[-1] = True
    spectrum = scale[:, None] * (re + 1j * im)
    x = np.fft.irfft(spectrum, n=n_steps, axis=0)
    # irfft: x_t = (1/n) [X_0 + 2 sum_k Re(X_k e^{i w_k t}) + X_{n/2}(-1)^t]; each complex term
    # contributes variance 4 s_k^2, each real-only one s_k^2, whatever t is.
    weights = np.where(real_only, 1.0, 4.0)
    sigma = np.sqrt(np.sum(weights * scale ** 2)) / n_steps
    return x / sigma


def _ou(n_steps: int, dims: int, rng: np.random.Generator, theta: float, sigma: float) -> np.ndarray:
    keep = 1.0 - theta
    stationary_std = sigma / np.sqrt(1.0 - keep ** 2)
    x_prev = rng.standard_normal(dims) * stationary_std
    eps = rng.standard_normal((n_steps, dims))
    # x_t = keep * x_{t-1} + sigma * eps_t as a first-order IIR filter over time (no Python loop)
    x, _ = lfilter([sigma], [1.0, -keep], eps, axis=0, zi=(keep * x_prev)[None, :])
    return x


def make_noise(kind: str, n_steps: int, dims: int, rng: np.random.Generator, *, beta: float = 1.0,
               ou_theta: float = 0.15, ou_sigma: float = 0.3) -> np.ndarray:
    """float32 [n_steps, dims] in [-1, 1]: one independent sequence per column."""
    if n_steps < 1 or dims < 1:
        raise ValueError(f"make_noise: need n_steps >= 1 and dims >= 1, got {n_steps} and {dims}")
    if kind == "pink_uniform":
        a = 2.0 * ndtr(colored_gaussian(n_steps, dims, rng, beta)) - 1.0
    elif kind == "pink_gaussian":
        a = colored_gaussian(n_steps, dims, rng, beta) / GAUSSIAN_SIGMAS_TO_BOUND
    elif kind == "white_uniform":
        a = rng.uniform(-1.0, 1.0, size=(n_steps, dims))
    elif kind == "white_gaussian":
        a = rng.standard_normal((n_steps, dims)) / GAUSSIAN_SIGMAS_TO_BOUND
    elif kind == "ou":
        a = _ou(n_steps, dims, rng, ou_theta, ou_sigma)
    else:
        raise ValueError(f"collect.noise: unknown noise kind {kind!r}, expected one of {', '.join(NOISE_KINDS)}")
    return np.clip(a, -1.0, 1.0).astype(np.float32)
