"""MSER box correction (method.md section 5, paper Fig. 5): in a grey crop around a newly
entered target, OpenCV's MSER finds the dark housing against its background, and the box is
corrected to that region when it agrees with the detection."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tlr.config import require
from tlr.boxes import iou_matrix


@dataclass(frozen=True)
class MserConfig:
    enabled: bool = False           # off by default: benchmarks/mser_correction.py measured it (see docs/pipeline.md)
    margin: float = 0.5             # crop = box grown by this fraction of its size on each side
    min_iou: float = 0.4            # accept a region only if it overlaps the detection this much
    delta: int = 5                  # MSER stability step
    min_box_px: float = 8.0         # smaller boxes are left as detected

    def validate(self) -> None:
        require(self, margin=">=0", min_iou="0..1", delta=">=1", min_box_px=">=0")


def mser_correct(frame: np.ndarray, box: np.ndarray, cfg: MserConfig = MserConfig()) -> np.ndarray:
    """Return the corrected xyxy box (or ``box`` unchanged when no region agrees)."""
    box = np.asarray(box, np.float32)
    x1, y1, x2, y2 = box
    w, h = x2 - x1, y2 - y1
    if max(w, h) < cfg.min_box_px:
        return box
    H, W = frame.shape[:2]
    cx1, cy1 = int(max(0, x1 - cfg.margin * w)), int(max(0, y1 - cfg.margin * h))
    cx2, cy2 = int(min(W, x2 + cfg.margin * w)), int(min(H, y2 + cfg.margin * h))
    if cx2 - cx1 < 4 or cy2 - cy1 < 4:
        return box
    crop = frame[cy1:cy2, cx1:cx2]
    grey = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY) if crop.ndim == 3 else crop
    area = (cx2 - cx1) * (cy2 - cy1)
    mser = cv2.MSER_create(delta=cfg.delta, min_area=max(4, int(0.1 * w * h)), max_area=max(8, int(0.9 * area)))
    _, rects = mser.detectRegions(grey)
    if len(rects) == 0:
        return box
    cand = np.asarray(rects, np.float32)
    cand[:, 2:] += cand[:, :2]
    cand += np.array([cx1, cy1, cx1, cy1], np.float32)
    ious = iou_matrix(box[None], cand)[0]
    best = int(ious.argmax())
    return cand[best] if ious[best] >= cfg.min_iou else box
