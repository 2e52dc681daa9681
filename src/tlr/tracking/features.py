"""Integrated channel features of many windows at once.

Each particle's window is resampled to one fixed patch (``patch_w x patch_h`` px): the nearest
pixel for colour, bilinear grey levels for texture, so every histogram below is a vectorised
operation over particles:

* HSV: hue histogram (``hue_bins``) and saturation histogram (``sat_bins``) of the patch;
* LBP: the 8-neighbour local binary pattern code of every inner pixel, mapped to the 59
  "uniform" classes, histogrammed per cell (``cells_x x cells_y``), cells concatenated;
* HOG: unsigned gradient orientation (``hog_bins``) histograms weighted by magnitude, per cell.

All histograms are normalised to sum 1 (a uniform histogram where a window has no mass).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

CHANNELS = ("hsv", "lbp", "hog")


def parse_channels(text: str) -> tuple[str, ...]:
    """``"hsv+lbp"`` -> ("hsv", "lbp"); raises ValueError on unknown names."""
    names = {c.strip().lower() for c in text.split("+") if c.strip()}
    bad = names - set(CHANNELS)
    if not names or bad:
        raise ValueError(f"channels must be a '+'-joined subset of {', '.join(CHANNELS)}, got {text!r}")
    return tuple(c for c in CHANNELS if c in names)


def _uniform_lbp_lut() -> np.ndarray:
    """Code (0..255) -> class: 58 uniform patterns (<= 2 bit transitions) get 0..57, the rest 58."""
    lut = np.full(256, 58, np.int64)
    k = 0
    for code in range(256):
        bits = [(code >> i) & 1 for i in range(8)]
        transitions = sum(bits[i] != bits[(i + 1) % 8] for i in range(8))
        if transitions <= 2:
            lut[code] = k
            k += 1
    return lut


UNIFORM_LUT = _uniform_lbp_lut()
LBP_CLASSES = 59


@dataclass(frozen=True)
class FeatureConfig:
    patch_w: int = 12          # feature window size in pixels (a light's box is resampled to it)
    patch_h: int = 24
    hue_bins: int = 16
    sat_bins: int = 8
    cells_x: int = 1
    cells_y: int = 3           # one cell per lamp of a 3-lamp head
    hog_bins: int = 9


def patch_shape(cfg: FeatureConfig, box_w: float, box_h: float) -> tuple[int, int]:
    """Patch (w, h) for a target: the configured size, transposed for a horizontal light."""
    return (cfg.patch_h, cfg.patch_w) if box_w > box_h else (cfg.patch_w, cfg.patch_h)


def _maps(boxes: np.ndarray, pw: int, ph: int) -> tuple[np.ndarray, np.ndarray]:
    """Sample coordinates of every box's patch: x (N, pw) and y (N, ph), float32, pixel centres
    at integers. The compiled kernels compute exactly these (same float32 operations)."""
    u = (np.arange(pw, dtype=np.float32) + np.float32(0.5)) / np.float32(pw)
    v = (np.arange(ph, dtype=np.float32) + np.float32(0.5)) / np.float32(ph)
    b = boxes.astype(np.float32)
    mx = (b[:, 0:1] + (b[:, 2:3] - b[:, 0:1]) * u[None, :]) - np.float32(0.5)
    my = (b[:, 1:2] + (b[:, 3:4] - b[:, 1:2]) * v[None, :]) - np.float32(0.5)
    return mx, my


def sample_nearest(image: np.ndarray, boxes: np.ndarray, pw: int, ph: int) -> np.ndarray:
    """Resample every box (N, 4 xyxy) to a (ph, pw) patch by the nearest pixel (rounded half to
    even) -> (N, ph, pw[, C]). Windows reaching past the border read the border pixels."""
    mx, my = _maps(boxes, pw, ph)
    H, W = image.shape[:2]
    xi = np.clip(np.rint(mx).astype(np.int64), 0, W - 1)
    yi = np.clip(np.rint(my).astype(np.int64), 0, H - 1)
    return image[yi[:, :, None], xi[:, None, :]]


def sample_bilinear(grey: np.ndarray, boxes: np.ndarray, pw: int, ph: int) -> np.ndarray:
    """Resample every box of a float32 (H, W) image to a (ph, pw) patch by bilinear interpolation
    in float32, rounded to whole grey levels -> (N, ph, pw) float32. Border pixels replicate."""
    mx, my = _maps(boxes, pw, ph)
    H, W = grey.shape
    x0, y0 = np.floor(mx), np.floor(my)
    ax, ay = (mx - x0)[:, None, :], (my - y0)[:, :, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    xa, xb = np.clip(x0, 0, W - 1)[:, None, :], np.clip(x0 + 1, 0, W - 1)[:, None, :]
    ya, yb = np.clip(y0, 0, H - 1)[:, :, None], np.clip(y0 + 1, 0, H - 1)[:, :, None]
    one = np.float32(1.0)
    top = grey[ya, xa] * (one - ax) + grey[ya, xb] * ax
    bottom = grey[yb, xa] * (one - ax) + grey[yb, xb] * ax
    return np.rint(top * (one - ay) + bottom * ay)


def grey_levels(bgr: np.ndarray) -> np.ndarray:
    """BGR uint8 -> grey float32 (whole levels): ITU-R 601 weights in 15-bit fixed point, which is
    OpenCV 5's ``COLOR_BGR2GRAY`` bit for bit (written out so that the features do not change
    with the OpenCV version)."""
    b, g, r = (bgr[..., i].astype(np.int64) for i in range(3))
    return ((b * 3735 + g * 19235 + r * 9798 + 16384) >> 15).astype(np.float32)


def _normalise(h: np.ndarray) -> np.ndarray:
    s = h.sum(axis=1, keepdims=True)
    return np.where(s > 0, h / np.maximum(s, 1e-12), 1.0 / h.shape[1])


def _hist(values: np.ndarray, bins: int, weights: np.ndarray | None = None) -> np.ndarray:
    """values (N, P) ints in [0, bins) -> (N, bins) counts (weighted), one bincount for all rows."""
    n = values.shape[0]
    flat = (values + bins * np.arange(n)[:, None]).ravel()
    h = np.bincount(flat, weights=None if weights is None else weights.ravel(), minlength=n * bins)
    return h.reshape(n, bins).astype(np.float64)


def hsv_histograms(hsv_patches: np.ndarray, cfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray]:
    """(N, ph, pw, 3) OpenCV HSV uint8 (H in 0..179) -> hue (N, hue_bins), saturation (N, sat_bins)."""
    n = hsv_patches.shape[0]
    h = (hsv_patches[..., 0].reshape(n, -1).astype(np.int64) * cfg.hue_bins) // 180
    s = (hsv_patches[..., 1].reshape(n, -1).astype(np.int64) * cfg.sat_bins) // 256
    return _normalise(_hist(h, cfg.hue_bins)), _normalise(_hist(s, cfg.sat_bins))


def _cell_index(ph: int, pw: int, cfg: FeatureConfig) -> np.ndarray:
    cy = np.minimum(np.arange(ph) * cfg.cells_y // ph, cfg.cells_y - 1)
    cx = np.minimum(np.arange(pw) * cfg.cells_x // pw, cfg.cells_x - 1)
    return (cy[:, None] * cfg.cells_x + cx[None, :]).ravel()


def lbp_codes(grey: np.ndarray) -> np.ndarray:
    """(N, ph, pw) grey -> (N, ph-2, pw-2) 8-bit LBP codes: bit k set where neighbour k >= centre."""
    c = grey[:, 1:-1, 1:-1]
    code = np.zeros(c.shape, np.int64)
    offsets = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))
    H, W = grey.shape[1:]
    for k, (dy, dx) in enumerate(offsets):
        nb = grey[:, 1 + dy:H - 1 + dy, 1 + dx:W - 1 + dx]
        code |= (nb >= c).astype(np.int64) << k
    return code


def lbp_histograms(grey_patches: np.ndarray, cfg: FeatureConfig) -> np.ndarray:
    """(N, ph, pw) grey -> (N, cells * 59) cell-wise uniform-LBP histograms, concatenated."""
    n, ph, pw = grey_patches.shape
    cls = UNIFORM_LUT[lbp_codes(grey_patches)].reshape(n, -1)
    cells = _cell_index(ph - 2, pw - 2, cfg)
    ncell = cfg.cells_x * cfg.cells_y
    return _normalise(_hist(cls + LBP_CLASSES * cells[None, :], LBP_CLASSES * ncell))


def hog_histograms(grey_patches: np.ndarray, cfg: FeatureConfig) -> np.ndarray:
    """(N, ph, pw) grey -> (N, cells * hog_bins): magnitude-weighted unsigned orientation histograms."""
    g = grey_patches.astype(np.float32)
    n, ph, pw = g.shape
    gx = g[:, 1:-1, 2:] - g[:, 1:-1, :-2]
    gy = g[:, 2:, 1:-1] - g[:, :-2, 1:-1]
    mag = np.sqrt(gx * gx + gy * gy).reshape(n, -1)
    ang = np.arctan2(gy, gx) % np.pi
    b = np.minimum((ang * (cfg.hog_bins / np.pi)).astype(np.int64), cfg.hog_bins - 1).reshape(n, -1)
    cells = _cell_index(ph - 2, pw - 2, cfg)
    return _normalise(_hist(b + cfg.hog_bins * cells[None, :], cfg.hog_bins * cfg.cells_x * cfg.cells_y, mag))


def bhattacharyya(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """rho[p, q] = sum_u sqrt(p_u q_u) for each row of p (N, m) against q (m,) -> (N,)."""
    return np.sqrt(p) @ np.sqrt(q)


@dataclass
class ChannelFeatures:
    """The histograms of N windows; absent channels are None."""

    hue: np.ndarray | None = None
    sat: np.ndarray | None = None
    lbp: np.ndarray | None = None
    hog: np.ndarray | None = None

    def take(self, i: int) -> "ChannelFeatures":
        return ChannelFeatures(*(None if a is None else a[i].copy() for a in (self.hue, self.sat, self.lbp, self.hog)))


def _roi(frame: np.ndarray, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The frame region the boxes cover (2 px margin), and the boxes in its coordinates. Windows
    wholly outside the frame read its nearest border pixel."""
    H, W = frame.shape[:2]
    x1 = int(max(0, np.floor(boxes[:, 0].min()) - 2)); y1 = int(max(0, np.floor(boxes[:, 1].min()) - 2))
    x2 = int(min(W, np.ceil(boxes[:, 2].max()) + 2)); y2 = int(min(H, np.ceil(boxes[:, 3].max()) + 2))
    if x2 <= x1 or y2 <= y1:
        x1, y1 = min(max(0, x1), W - 1), min(max(0, y1), H - 1)
        x2, y2 = x1 + 1, y1 + 1
    return frame[y1:y2, x1:x2], boxes - np.array([x1, y1, x1, y1], np.float32)


def compute_features(frame: np.ndarray, boxes: np.ndarray, channels: tuple[str, ...], cfg: FeatureConfig,
                     patch: tuple[int, int]) -> ChannelFeatures:
    """Features of every box (N, 4 xyxy) in a BGR uint8 frame. Colour conversion is done on the
    region the boxes cover only. The numpy reference; ``features_fast.compute_features_fast`` is
    the compiled version (same results), tested against this."""
    pw, ph = patch
    out = ChannelFeatures()
    roi, local = _roi(frame, boxes)
    if "hsv" in channels:
        hsv = cv2.cvtColor(roi, cv2.COLOR_BGR2HSV)   # OpenCV's 8-bit HSV (H in 0..179)
        out.hue, out.sat = hsv_histograms(sample_nearest(hsv, local, pw, ph), cfg)
    if "lbp" in channels or "hog" in channels:
        grey = sample_bilinear(grey_levels(roi), local, pw, ph)
        if "lbp" in channels:
            out.lbp = lbp_histograms(grey, cfg)
        if "hog" in channels:
            out.hog = hog_histograms(grey, cfg)  # numpy: a numba version measured slower
    return out
