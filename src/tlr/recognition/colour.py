"""Colour of a light from the hue of its lit lamp (paper 3.4), combined with the detector's
class probabilities and the lit lamp's position in the housing.

Lit pixels are the brightest, reasonably saturated pixels of the box. Their hues vote for red
(H < 12 or H > 160 in OpenCV's 0..179), yellow (12..35) and green (40..100, which includes the
blue-green of LED lamps). Where the housing is vertical (taller than wide) the lit pixels' mean
height says top (red), middle (yellow) or bottom (green); horizontal heads read left to right.
The three cues are multiplied as independent probabilities (each smoothed so none can veto),
each raised to its weight. The weights are measured (``benchmarks/colour_cues.py``): frame by
frame the detector's classifier is right on 0.995 of matched DTLD val lights and 0.944 of
synthetic ones, the hue cue alone on 0.057 and 0.595 (DTLD's lit lamps look pale, too little
saturated for it), and every product that gives hue or position a full weight is worse than the
detector alone. So the detector decides, hue at a quarter weight breaks its near-ties, and the
position cue is off by default (it misreads 2- and 4-lamp heads); without detector
probabilities (another detector) hue decides alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tlr.config import require

# probability order everywhere: red, yellow, green, off (the detector's classes)
RED, YELLOW, GREEN, OFF = range(4)


@dataclass(frozen=True)
class ColourConfig:
    min_value: int = 150           # V of a lit pixel (0..255)
    min_saturation: int = 60       # S of a lit pixel
    top_fraction: float = 0.25     # lit pixels = this brightest fraction among candidates
    min_lit_fraction: float = 0.02 # below this share of lit pixels in the box, the light looks off
    hue_weight: float = 0.25       # exponents of the three cues in the product
    position_weight: float = 0.0   # (measured: benchmarks/results/colour_cues.md)
    detector_weight: float = 1.0
    classifier_weight: float = 1.0 # the state classifier on the light's crop (tlr.classifier), when one runs
    floor: float = 0.05            # every cue's probability is mixed with this much uniform

    def validate(self) -> None:
        require(self, min_value="0..255", min_saturation="0..255", top_fraction="0..1", min_lit_fraction="0..1",
                hue_weight=">=0", position_weight=">=0", detector_weight=">=0", classifier_weight=">=0", floor="0..1")


def hue_cue(crop_bgr: np.ndarray, cfg: ColourConfig = ColourConfig()) -> tuple[np.ndarray, np.ndarray | None]:
    """Probabilities (red, yellow, green, off) from hue, and the lit pixels' mean (x, y) as a
    fraction of the crop (None when nothing is lit)."""
    if crop_bgr.size == 0:
        return np.array([0.25, 0.25, 0.25, 0.25]), None
    hsv = cv2.cvtColor(crop_bgr, cv2.COLOR_BGR2HSV)
    h, s, v = hsv[..., 0].astype(np.int32), hsv[..., 1], hsv[..., 2]
    cand = (v >= cfg.min_value) & (s >= cfg.min_saturation)
    n = int(cand.sum())
    if n < max(1, cfg.min_lit_fraction * cand.size):
        return np.array([0.1, 0.1, 0.1, 0.7]), None
    vals = v[cand]
    cut = np.quantile(vals, 1 - cfg.top_fraction) if n > 8 else vals.min()
    lit = cand & (v >= cut)
    hues = h[lit]
    votes = np.array([np.sum((hues < 12) | (hues > 160)), np.sum((hues >= 12) & (hues <= 35)),
                      np.sum((hues >= 40) & (hues <= 100)), 0], np.float64)
    if votes.sum() == 0:
        return np.array([0.25, 0.25, 0.25, 0.25]), None
    ys, xs = np.nonzero(lit)
    pos = np.array([xs.mean() / max(1, lit.shape[1] - 1), ys.mean() / max(1, lit.shape[0] - 1)])
    return votes / votes.sum(), pos


def position_cue(pos: np.ndarray | None, width: float, height: float) -> np.ndarray:
    """Probabilities from where the lit lamp sits: thirds of the housing's long axis."""
    if pos is None:
        return np.array([0.25, 0.25, 0.25, 0.25])
    t = pos[1] if height >= width else pos[0]
    centres = np.array([1 / 6, 1 / 2, 5 / 6])
    p = np.exp(-((t - centres) ** 2) / (2 * 0.15 ** 2))
    p = p / p.sum()
    return np.array([p[0], p[1], p[2], 0.0])


def combine(cues: list[tuple[np.ndarray, float]], floor: float) -> np.ndarray:
    """Product of cue probabilities raised to their weights, each mixed with ``floor`` uniform."""
    logp = np.zeros(4)
    for p, w in cues:
        q = (1 - floor) * np.asarray(p, np.float64) + floor / 4
        logp += w * np.log(q)
    p = np.exp(logp - logp.max())
    return p / p.sum()


def light_colour(frame: np.ndarray, box: np.ndarray, detector_probs: np.ndarray | None,
                 cfg: ColourConfig = ColourConfig(), classifier_probs: np.ndarray | None = None) -> np.ndarray:
    """Per-frame probabilities (red, yellow, green, off) of one light in ``frame``;
    ``classifier_probs``: the state classifier's on this frame's crop of ``box``, if it ran."""
    H, W = frame.shape[:2]
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    x1, y1, x2, y2 = max(0, x1), max(0, y1), min(W, x2), min(H, y2)
    crop = frame[y1:y2, x1:x2] if x2 > x1 and y2 > y1 else frame[:0, :0]
    hue, pos = hue_cue(crop, cfg)
    cues = [(hue, cfg.hue_weight), (position_cue(pos, x2 - x1, y2 - y1), cfg.position_weight)]
    if detector_probs is not None:
        cues.append((detector_probs, cfg.detector_weight))
    if classifier_probs is not None:
        cues.append((classifier_probs, cfg.classifier_weight))
    return combine(cues, cfg.floor)
