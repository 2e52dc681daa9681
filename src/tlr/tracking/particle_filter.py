"""The particle filter's pure steps (method.md section 3), each a function over arrays.

State per particle: ``s = (x, y, h, w, a)``: box centre (px), base height and width (px), and
a scale factor ``a``; the box is ``(x, y, w * a, h * a)``. Particles are an ``(N, 5)`` array.
Weights are kept as log-weights ``(N,)``.
"""

from __future__ import annotations

import numpy as np

X, Y, H, W, A = range(5)


def initial_particles(box_cxcywh: np.ndarray, n: int, sigma: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Gaussian initialisation around the initial box: s0 ~ N((cx, cy, h, w, 1), diag(sigma^2)).
    ``sigma`` is (5,) in state units."""
    cx, cy, w, h = (float(v) for v in box_cxcywh)
    mean = np.array([cx, cy, h, w, 1.0])
    p = mean + rng.standard_normal((n, 5)) * sigma
    p[0] = mean  # particle 0 sits exactly on the initial box
    p[:, A] = np.maximum(p[:, A], 0.2)
    return p


def transition(s1: np.ndarray, s2: np.ndarray, a1: float, a2: float, b: float, sigma: np.ndarray,
               rng: np.random.Generator, min_scale: float = 0.2) -> np.ndarray:
    """Second-order auto-regressive model: s_t = A1 s_{t-1} + A2 s_{t-2} + B N(0, Sigma).

    With A1 = 2, A2 = -1 this is constant velocity: s_t = s_{t-1} + (s_{t-1} - s_{t-2}) + noise."""
    s = a1 * s1 + a2 * s2 + b * rng.standard_normal(s1.shape) * sigma
    s[:, A] = np.maximum(s[:, A], min_scale)
    s[:, H] = np.maximum(s[:, H], 1.0)
    s[:, W] = np.maximum(s[:, W], 1.0)
    return s


def particle_boxes(s: np.ndarray) -> np.ndarray:
    """(N, 5) states -> (N, 4) xyxy boxes."""
    half_w, half_h = s[:, W] * s[:, A] / 2, s[:, H] * s[:, A] / 2
    return np.stack([s[:, X] - half_w, s[:, Y] - half_h, s[:, X] + half_w, s[:, Y] + half_h], 1).astype(np.float32)


def log_likelihood_from_rho(rho: np.ndarray, sigma: float) -> np.ndarray:
    """log of exp(-(1 - rho) / (2 sigma^2)): the usual likelihood from a Bhattacharyya coefficient."""
    return -(1.0 - np.clip(rho, 0.0, 1.0)) / (2.0 * sigma * sigma)


def log_distance_weight(s: np.ndarray, centre: np.ndarray, sigma_px: float) -> np.ndarray:
    """log R = -r^2 / (2 sigma_r^2), r = distance of the particle's centre to the previous estimate."""
    r2 = (s[:, X] - centre[0]) ** 2 + (s[:, Y] - centre[1]) ** 2
    return -r2 / (2.0 * sigma_px * sigma_px)


def log_scale_weight(s: np.ndarray, prev_scale: float, sigma: float) -> np.ndarray:
    """log of exp(-(log(a / a_prev))^2 / (2 sigma^2)): penalises sudden scale jumps (colour
    histograms alone cannot tell a window from a smaller window inside the same light)."""
    d = np.log(np.maximum(s[:, A], 1e-6) / max(prev_scale, 1e-6))
    return -(d * d) / (2.0 * sigma * sigma)


def normalise_log_weights(logw: np.ndarray) -> tuple[np.ndarray, bool]:
    """Normalised weights (sum 1) from log-weights by log-sum-exp. Returns (weights, ok); where
    every log-weight is -inf or NaN (total collapse), weights are uniform and ok is False."""
    logw = np.where(np.isnan(logw), -np.inf, logw)
    m = logw.max() if logw.size else -np.inf
    if not np.isfinite(m):
        return np.full(logw.shape, 1.0 / max(1, logw.size)), False
    w = np.exp(logw - m)
    return w / w.sum(), True


def weighted_mean(s: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The estimate: s_hat = sum_n w_n s_n."""
    return w @ s


def sorted_resample(w: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Re-sampling by sorted weights (paper 2.3.4): sort particles by weight, build the cumulative
    distribution, draw N samples from it (systematic: one random offset, N even strata).
    Returns the chosen particle indices (N,)."""
    n = len(w)
    order = np.argsort(-w, kind="stable")
    cdf = np.cumsum(w[order])
    cdf[-1] = 1.0  # a cumulative sum that ends below 1 (rounding) must still cover every draw
    u = (rng.random() + np.arange(n)) / n
    return order[np.searchsorted(cdf, u, side="right").clip(0, n - 1)]

