"""Compiled (numba) versions of the histogram kernels in ``features``.

Profiling an ICFT update named the LBP codes and the histograms as its hot path (the patch sampling stays one ``cv2.remap`` call). These kernels
compute exactly what the numpy reference computes; ``tests/tracking/test_features.py`` checks
them against it. Selected with ``ICFTConfig(fast=True)``.
"""

from __future__ import annotations

import numba
import numpy as np

from tlr.tracking.features import UNIFORM_LUT, FeatureConfig

_LUT = UNIFORM_LUT.astype(np.int64)


@numba.njit(cache=True, nogil=True)
def _normalise_rows(h):
    n, m = h.shape
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += h[i, j]
        if s > 0:
            for j in range(m):
                h[i, j] /= s
        else:
            for j in range(m):
                h[i, j] = 1.0 / m


@numba.njit(cache=True, nogil=True)
def hsv_hist_kernel(hsv, hue_bins, sat_bins):
    n, ph, pw, _ = hsv.shape
    hue = np.zeros((n, hue_bins))
    sat = np.zeros((n, sat_bins))
    for i in range(n):
        for y in range(ph):
            for x in range(pw):
                hue[i, (np.int64(hsv[i, y, x, 0]) * hue_bins) // 180] += 1.0
                sat[i, (np.int64(hsv[i, y, x, 1]) * sat_bins) // 256] += 1.0
    _normalise_rows(hue)
    _normalise_rows(sat)
    return hue, sat


@numba.njit(cache=True, nogil=True)
def lbp_hist_kernel(grey, cells_x, cells_y, lut):
    n, ph, pw = grey.shape
    ih, iw = ph - 2, pw - 2
    out = np.zeros((n, cells_x * cells_y * 59))
    dys = (-1, -1, -1, 0, 1, 1, 1, 0)
    dxs = (-1, 0, 1, 1, 1, 0, -1, -1)
    for i in range(n):
        for y in range(ih):
            cy = min(y * cells_y // ih, cells_y - 1)
            for x in range(iw):
                cx = min(x * cells_x // iw, cells_x - 1)
                c = grey[i, y + 1, x + 1]
                code = 0
                for k in range(8):
                    if grey[i, y + 1 + dys[k], x + 1 + dxs[k]] >= c:
                        code |= 1 << k
                out[i, (cy * cells_x + cx) * 59 + lut[code]] += 1.0
    _normalise_rows(out)
    return out


def hsv_histograms_fast(hsv_patches: np.ndarray, cfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray]:
    """Same contract and results as ``features.hsv_histograms``."""
    return hsv_hist_kernel(hsv_patches, cfg.hue_bins, cfg.sat_bins)


def lbp_histograms_fast(grey_patches: np.ndarray, cfg: FeatureConfig) -> np.ndarray:
    """Same contract and results as ``features.lbp_histograms``."""
    return lbp_hist_kernel(grey_patches, cfg.cells_x, cfg.cells_y, _LUT)
