"""Drawing boxes, states and ids on frames."""

from __future__ import annotations

import cv2
import numpy as np

from tlr.types import STATE_BGR, LightState


def draw_boxes(frame: np.ndarray, boxes: np.ndarray, states, *, labels: list[str] | None = None,
               dontcare: np.ndarray | None = None, thickness: int = 2) -> np.ndarray:
    """Return a copy of ``frame`` with each box outlined in its state's colour and labelled;
    don't-care boxes are drawn dashed-grey. Boxes are xyxy pixels."""
    out = frame.copy()
    scale = max(0.35, min(out.shape[:2]) / 1000)
    for i, (box, st) in enumerate(zip(np.asarray(boxes).reshape(-1, 4), states)):
        st = LightState(int(st))
        colour = STATE_BGR[st]
        x1, y1, x2, y2 = (int(round(v)) for v in box)
        pad = 2
        cv2.rectangle(out, (x1 - pad, y1 - pad), (x2 + pad, y2 + pad), (0, 0, 0), thickness + 2)
        cv2.rectangle(out, (x1 - pad, y1 - pad), (x2 + pad, y2 + pad), colour, thickness)
        text = labels[i] if labels else st.label
        org = (x1, max(12, y1 - 6))
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
    if dontcare is not None:
        for box in np.asarray(dontcare).reshape(-1, 4):
            x1, y1, x2, y2 = (int(round(v)) for v in box)
            cv2.rectangle(out, (x1 - 1, y1 - 1), (x2 + 1, y2 + 1), (200, 200, 200), 1)
    return out


def zoom_crops(frame: np.ndarray, boxes: np.ndarray, size: int = 96, n: int = 8) -> np.ndarray | None:
    """A strip of the first ``n`` boxes enlarged to ``size`` px tall (nearest neighbour), for
    looking at small lights."""
    tiles = []
    for box in np.asarray(boxes).reshape(-1, 4)[:n]:
        x1, y1, x2, y2 = box
        h, w = y2 - y1, x2 - x1
        m = max(h, w) * 0.5 + 2
        cx1, cy1 = int(max(0, x1 - m)), int(max(0, y1 - m))
        cx2, cy2 = int(min(frame.shape[1], x2 + m)), int(min(frame.shape[0], y2 + m))
        if cx2 - cx1 < 2 or cy2 - cy1 < 2:
            continue
        crop = frame[cy1:cy2, cx1:cx2]
        s = size / crop.shape[0]
        tiles.append(cv2.resize(crop, (max(1, int(crop.shape[1] * s)), size), interpolation=cv2.INTER_NEAREST))
    return np.concatenate(tiles, axis=1) if tiles else None
