"""The classifier's input: a square crop around a light's box, at a fixed size.

The square is centred on the box, its side ``context`` times the box's longer side (so vertical
and horizontal heads both fit, with a little of the background around them). Larger heads are
area-averaged down; smaller ones are enlarged bilinearly, so a 6 px head arrives as a blurred
32x32 view of itself. Outside the frame the crop is grey (114), as the detector's letterbox.
"""

from __future__ import annotations

import cv2
import numpy as np

PAD_VALUE = 114


def square_around(box, context: float, min_side: int) -> tuple[int, int, int]:
    """(x0, y0, n): the whole-pixel square of side ``context`` times ``box``'s longer side (at least
    ``min_side``) centred on it, snapped to the frame's pixel grid (half a pixel at most)."""
    x1, y1, x2, y2 = (float(v) for v in box)
    n = max(min_side, int(round(context * max(x2 - x1, y2 - y1))))
    return int(round((x1 + x2) / 2 - n / 2)), int(round((y1 + y2) / 2 - n / 2)), n


def crop_square(frame: np.ndarray, box, size: int, context: float) -> np.ndarray:
    """``size`` x ``size`` BGR uint8 crop around ``box`` (xyxy, frame pixels), on the square of
    ``square_around`` (training jitters boxes by more than its snapping)."""
    x0, y0, n = square_around(box, context, 2)
    H, W = frame.shape[:2]
    sx0, sy0, sx1, sy1 = max(0, x0), max(0, y0), min(W, x0 + n), min(H, y0 + n)
    if sx0 == x0 and sy0 == y0 and sx1 == x0 + n and sy1 == y0 + n:
        patch = frame[y0:y0 + n, x0:x0 + n]
    else:
        patch = np.full((n, n, 3), PAD_VALUE, np.uint8)
        if sx1 > sx0 and sy1 > sy0:
            patch[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = frame[sy0:sy1, sx0:sx1]
    return cv2.resize(patch, (size, size), interpolation=cv2.INTER_AREA if n > size else cv2.INTER_LINEAR)


def network_input(crops_bgr: np.ndarray) -> np.ndarray:
    """(N, S, S, 3) BGR 0..255 -> (N, 3, S, S) float32 RGB 0..1: what the network takes, in
    training and at run time alike."""
    return np.ascontiguousarray(np.asarray(crops_bgr)[..., ::-1].transpose(0, 3, 1, 2), dtype=np.float32) * (1 / 255.0)


def crops_batch(frame: np.ndarray, boxes: np.ndarray, size: int, context: float) -> np.ndarray:
    """(N, size, size, 3) uint8 crops of every box."""
    out = np.empty((len(boxes), size, size, 3), np.uint8)
    for i, b in enumerate(boxes):
        out[i] = crop_square(frame, b, size, context)
    return out
