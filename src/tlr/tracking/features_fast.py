"""Compiled (numba) versions of the feature and filter steps in ``features`` and ``icft``.

Profiling an ICFT update named the colour conversions, the patch sampling, the LBP codes, the
histograms and then the ~40 small numpy operations of one filter step as its cost (about 0.6 ms
a target a frame). Here one call converts the region the particles cover once, samples every
particle's patch from it and fills the histograms (``channel_histograms``), and one call does a
whole filter step (``icft_step``). They compute what the numpy reference computes, with the same
float32 sampling arithmetic; ``tests/tracking/test_features.py`` and ``test_icft.py`` check them
against it. Selected with ``ICFTConfig(fast=True)``.
"""

from __future__ import annotations

import numba
import numpy as np

from tlr.tracking.features import UNIFORM_LUT, ChannelFeatures, FeatureConfig, compute_features

_LUT = UNIFORM_LUT.astype(np.int64)
_SHIFT = 12   # OpenCV's 8-bit BGR -> HSV: fixed point with these division tables
_SDIV = np.array([0] + [int(np.rint((255 << _SHIFT) / i)) for i in range(1, 256)], np.int64)
_HDIV = np.array([0] + [int(np.rint((180 << _SHIFT) / (6.0 * i))) for i in range(1, 256)], np.int64)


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
def _region(boxes, H, W):
    """``features._roi``'s region (x1, y1, x2, y2) for float32 boxes."""
    bx1, by1, bx2, by2 = boxes[0, 0], boxes[0, 1], boxes[0, 2], boxes[0, 3]
    for i in range(1, boxes.shape[0]):
        bx1 = min(bx1, boxes[i, 0]); by1 = min(by1, boxes[i, 1])
        bx2 = max(bx2, boxes[i, 2]); by2 = max(by2, boxes[i, 3])
    x1 = max(0, np.int64(np.floor(bx1)) - 2); y1 = max(0, np.int64(np.floor(by1)) - 2)
    x2 = min(W, np.int64(np.ceil(bx2)) + 2); y2 = min(H, np.int64(np.ceil(by2)) + 2)
    if x2 <= x1 or y2 <= y1:
        x1 = min(max(0, x1), W - 1); y1 = min(max(0, y1), H - 1)
        x2 = x1 + 1; y2 = y1 + 1
    return x1, y1, x2, y2


@numba.njit(cache=True, nogil=True)
def histograms_kernel(frame, boxes, pw, ph, hue_bins, sat_bins, cells_x, cells_y, lut, sdiv, hdiv,
                      want_hsv, want_lbp):
    """Hue (N, hue_bins), saturation (N, sat_bins) and cell-wise uniform-LBP (N, cells * 59)
    histograms of float32 boxes (N, 4) in a BGR uint8 frame; a channel not wanted has 0 columns."""
    n = boxes.shape[0]
    x1r, y1r, x2r, y2r = _region(boxes, frame.shape[0], frame.shape[1])
    H, W = y2r - y1r, x2r - x1r
    hue = np.zeros((n, hue_bins if want_hsv else 0))
    sat = np.zeros((n, sat_bins if want_hsv else 0))
    lbp = np.zeros((n, cells_x * cells_y * 59 if want_lbp else 0))
    # the region's hue and saturation bins and grey levels, once
    hbin = np.empty((H, W), np.int64)
    sbin = np.empty((H, W), np.int64)
    grey = np.empty((H, W), np.float32)
    for y in range(H):
        for x in range(W):
            b = np.int64(frame[y1r + y, x1r + x, 0])
            g = np.int64(frame[y1r + y, x1r + x, 1])
            r = np.int64(frame[y1r + y, x1r + x, 2])
            if want_lbp:
                grey[y, x] = np.float32((b * 3735 + g * 19235 + r * 9798 + 16384) >> 15)
            if want_hsv:
                vmax = max(b, max(g, r))
                d = vmax - min(b, min(g, r))
                if vmax == r:
                    h = g - b
                elif vmax == g:
                    h = b - r + 2 * d
                else:
                    h = r - g + 4 * d
                h = (h * hdiv[d] + (1 << (_SHIFT - 1))) >> _SHIFT
                if h < 0:
                    h += 180
                hbin[y, x] = (h * hue_bins) // 180
                sbin[y, x] = (((d * sdiv[vmax] + (1 << (_SHIFT - 1))) >> _SHIFT) * sat_bins) // 256
    half = np.float32(0.5)
    one = np.float32(1.0)
    u = np.empty(pw, np.float32)
    v = np.empty(ph, np.float32)
    for j in range(pw):
        u[j] = (np.float32(j) + half) / np.float32(pw)
    for j in range(ph):
        v[j] = (np.float32(j) + half) / np.float32(ph)
    ih, iw = ph - 2, pw - 2
    cell_row = np.empty(ih, np.int64)
    cell_col = np.empty(iw, np.int64)
    for y in range(ih):
        cell_row[y] = min(y * cells_y // ih, cells_y - 1) * cells_x
    for x in range(iw):
        cell_col[x] = min(x * cells_x // iw, cells_x - 1)
    near_x = np.empty(pw, np.int64); near_y = np.empty(ph, np.int64)
    xa = np.empty(pw, np.int64); xb = np.empty(pw, np.int64); fx = np.empty(pw, np.float32)
    ya = np.empty(ph, np.int64); yb = np.empty(ph, np.int64); fy = np.empty(ph, np.float32)
    patch = np.empty((ph, pw), np.float32)
    ox, oy = np.float32(x1r), np.float32(y1r)
    for i in range(n):
        bx1 = np.float32(boxes[i, 0]) - ox; by1 = np.float32(boxes[i, 1]) - oy
        bx2 = np.float32(boxes[i, 2]) - ox; by2 = np.float32(boxes[i, 3]) - oy
        for j in range(pw):   # sampling is separable: one column index (and weight) per patch column
            m = (bx1 + (bx2 - bx1) * u[j]) - half
            near_x[j] = min(max(np.int64(np.rint(m)), 0), W - 1)
            f = np.floor(m)
            fx[j] = m - f
            xa[j] = min(max(np.int64(f), 0), W - 1); xb[j] = min(max(np.int64(f) + 1, 0), W - 1)
        for j in range(ph):
            m = (by1 + (by2 - by1) * v[j]) - half
            near_y[j] = min(max(np.int64(np.rint(m)), 0), H - 1)
            f = np.floor(m)
            fy[j] = m - f
            ya[j] = min(max(np.int64(f), 0), H - 1); yb[j] = min(max(np.int64(f) + 1, 0), H - 1)
        if want_hsv:
            for y in range(ph):
                for x in range(pw):
                    hue[i, hbin[near_y[y], near_x[x]]] += 1.0
                    sat[i, sbin[near_y[y], near_x[x]]] += 1.0
        if want_lbp:
            for y in range(ph):
                ay = fy[y]
                for x in range(pw):
                    ax = fx[x]
                    top = grey[ya[y], xa[x]] * (one - ax) + grey[ya[y], xb[x]] * ax
                    bottom = grey[yb[y], xa[x]] * (one - ax) + grey[yb[y], xb[x]] * ax
                    patch[y, x] = np.rint(top * (one - ay) + bottom * ay)
            for y in range(ih):
                for x in range(iw):
                    c = patch[y + 1, x + 1]
                    code = 0   # bit k: neighbour k (clockwise from top-left) >= centre
                    if patch[y, x] >= c:
                        code |= 1
                    if patch[y, x + 1] >= c:
                        code |= 2
                    if patch[y, x + 2] >= c:
                        code |= 4
                    if patch[y + 1, x + 2] >= c:
                        code |= 8
                    if patch[y + 2, x + 2] >= c:
                        code |= 16
                    if patch[y + 2, x + 1] >= c:
                        code |= 32
                    if patch[y + 2, x] >= c:
                        code |= 64
                    if patch[y + 1, x] >= c:
                        code |= 128
                    lbp[i, (cell_row[y] + cell_col[x]) * 59 + lut[code]] += 1.0
    if want_hsv:
        _normalise_rows(hue)
        _normalise_rows(sat)
    if want_lbp:
        _normalise_rows(lbp)
    return hue, sat, lbp


def channel_histograms(frame: np.ndarray, boxes: np.ndarray, pw: int, ph: int, cfg: FeatureConfig,
                       hsv: bool, lbp: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Same contract and results as ``features.compute_features`` for the hsv and lbp channels."""
    return histograms_kernel(frame, np.ascontiguousarray(boxes, np.float32), pw, ph, cfg.hue_bins, cfg.sat_bins,
                             cfg.cells_x, cfg.cells_y, _LUT, _SDIV, _HDIV, hsv, lbp)


# -- one whole filter step --------------------------------------------------------------------
_X, _Y, _H, _W, _A = range(5)


@numba.njit(cache=True, nogil=True)
def _rho(p, q_sqrt, i):
    s = 0.0
    for j in range(p.shape[1]):
        s += np.sqrt(p[i, j]) * q_sqrt[j]
    return s


@numba.njit(cache=True, nogil=True)
def icft_step_kernel(frame, s1, s2, estimate, z_motion, u_resample, z_resample, q_hue, q_sat, q_lbp, params,
                     pw, ph, hue_bins, sat_bins, cells_x, cells_y, lut, sdiv, hdiv, want_hsv, want_lbp):
    """``ICFT.update``'s arithmetic with its random draws given: returns the new (s1, s2,
    estimate, confidence, ok). ``q_*`` are the template's histograms' square roots; ``params``:
    a1 a2 b motion_pos motion_scale resample_pos resample_scale sigma_colour sigma_texture
    sigma_distance sigma_scale."""
    a1, a2, b = params[0], params[1], params[2]
    n = s1.shape[0]
    size = estimate[_H] * estimate[_A]
    sig = np.zeros(5)
    sig[_X] = params[3] * size; sig[_Y] = params[3] * size; sig[_A] = params[4]
    # 1. propagate (AR(2)) and the particles' boxes
    s = np.empty_like(s1)
    boxes = np.empty((n, 4), np.float32)
    for i in range(n):
        for k in range(5):
            s[i, k] = a1 * s1[i, k] + a2 * s2[i, k] + b * z_motion[i, k] * sig[k]
        s[i, _A] = max(s[i, _A], 0.2)
        s[i, _H] = max(s[i, _H], 1.0)
        s[i, _W] = max(s[i, _W], 1.0)
        hw, hh = s[i, _W] * s[i, _A] / 2, s[i, _H] * s[i, _A] / 2
        boxes[i, 0] = s[i, _X] - hw; boxes[i, 1] = s[i, _Y] - hh
        boxes[i, 2] = s[i, _X] + hw; boxes[i, 3] = s[i, _Y] + hh
    hue, sat, lbp = histograms_kernel(frame, boxes, pw, ph, hue_bins, sat_bins, cells_x, cells_y, lut, sdiv, hdiv,
                                      want_hsv, want_lbp)
    # 2. weigh, in log space
    Hf, Wf = frame.shape[0], frame.shape[1]
    sc, st = params[7], params[8]
    sd = params[9] * size
    ss = params[10]
    logw = np.empty(n)
    rho = np.empty(n)
    prev_a = max(estimate[_A], 1e-6)
    for i in range(n):
        lw, rsum, nch = 0.0, 0.0, 0
        if want_hsv:
            r = 0.5 * (_rho(hue, q_hue, i) + _rho(sat, q_sat, i))
            lw += -(1.0 - min(max(r, 0.0), 1.0)) / (2.0 * sc * sc)
            rsum += r; nch += 1
        if want_lbp:
            r = _rho(lbp, q_lbp, i)
            lw += -(1.0 - min(max(r, 0.0), 1.0)) / (2.0 * st * st)
            rsum += r; nch += 1
        rho[i] = rsum / nch
        dx, dy = s[i, _X] - estimate[_X], s[i, _Y] - estimate[_Y]
        lw += -(dx * dx + dy * dy) / (2.0 * sd * sd)
        if ss > 0:
            d = np.log(max(s[i, _A], 1e-6) / prev_a)
            lw += -(d * d) / (2.0 * ss * ss)
        if s[i, _X] < 0 or s[i, _X] >= Wf or s[i, _Y] < 0 or s[i, _Y] >= Hf or np.isnan(lw):
            lw = -np.inf
        logw[i] = lw
    m = logw.max()
    w = np.empty(n)
    ok = np.isfinite(m)
    if ok:
        total = 0.0
        for i in range(n):
            w[i] = np.exp(logw[i] - m)
            total += w[i]
        for i in range(n):
            w[i] /= total
    else:
        w[:] = 1.0 / n
    # 3. estimate
    est = np.zeros(5)
    conf = 0.0
    for i in range(n):
        for k in range(5):
            est[k] += w[i] * s[i, k]
        conf += w[i] * rho[i]
    if not ok:
        conf = 0.0
    # 4. sorted resampling (systematic on the sorted weights) and diversity noise
    order = np.argsort(-w, kind="mergesort")
    cdf = np.cumsum(w[order])
    cdf[-1] = 1.0
    new_s1 = np.empty_like(s1)
    new_s2 = np.empty_like(s1)
    noise = np.zeros(5)
    noise[_X] = params[5] * size; noise[_Y] = params[5] * size; noise[_A] = params[6]
    for i in range(n):
        j = order[min(np.searchsorted(cdf, (u_resample + i) / n, side="right"), n - 1)]
        for k in range(5):
            new_s2[i, k] = s1[j, k]
            new_s1[i, k] = s[j, k] + z_resample[i, k] * noise[k]
        new_s1[i, _A] = max(new_s1[i, _A], 0.2)
    return new_s1, new_s2, est, conf, ok


def icft_step(frame: np.ndarray, s1: np.ndarray, s2: np.ndarray, estimate: np.ndarray, z_motion: np.ndarray, u: float,
              z_resample: np.ndarray, q_sqrt: tuple[np.ndarray, np.ndarray, np.ndarray], params: np.ndarray,
              patch: tuple[int, int], cfg: FeatureConfig, hsv: bool, lbp: bool):
    """``icft_step_kernel`` with the feature configuration's tables: (s1, s2, estimate, confidence, ok)."""
    return icft_step_kernel(frame, s1, s2, estimate, z_motion, u, z_resample, *q_sqrt, params, patch[0], patch[1],
                            cfg.hue_bins, cfg.sat_bins, cfg.cells_x, cfg.cells_y, _LUT, _SDIV, _HDIV, hsv, lbp)


def compute_features_fast(frame: np.ndarray, boxes: np.ndarray, channels: tuple[str, ...], cfg: FeatureConfig,
                          patch: tuple[int, int]) -> ChannelFeatures:
    """``features.compute_features`` with the hue/saturation and LBP histograms from the compiled
    kernel (same results); HOG, where asked for, from the numpy reference."""
    pw, ph = patch
    out = ChannelFeatures()
    if "hsv" in channels or "lbp" in channels:
        hue, sat, lbp = channel_histograms(frame, boxes, pw, ph, cfg, "hsv" in channels, "lbp" in channels)
        if "hsv" in channels:
            out.hue, out.sat = hue, sat
        if "lbp" in channels:
            out.lbp = lbp
    if "hog" in channels:
        out.hog = compute_features(frame, boxes, ("hog",), cfg, patch).hog
    return out

