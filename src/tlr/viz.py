"""Drawing boxes, states and ids on frames."""

from __future__ import annotations

import cv2
import numpy as np

from tlr.types import STATE_BGR, LightState


def draw_boxes(frame: np.ndarray, boxes: np.ndarray, states, *, labels: list[str] | None = None,
               dontcare: np.ndarray | None = None, thickness: int | None = None, scale: float | None = None) -> np.ndarray:
    """Return a copy of ``frame`` with each box outlined in its state's colour and labelled;
    don't-care boxes are drawn dashed-grey. Boxes are xyxy pixels. Labels of nearby boxes are
    moved apart so that none is drawn over another."""
    out = frame.copy()
    scale = scale or max(0.4, min(out.shape[:2]) / 1200)   # text size follows the frame (720p: 0.6, 4K: 1.8)
    thickness = thickness or max(2, int(round(scale * 1.5)))
    boxes = np.asarray(boxes).reshape(-1, 4)
    states = [LightState(int(st)) for st in states][: len(boxes)]
    texts = [labels[i] if labels else st.label for i, st in enumerate(states)]
    for box, st in zip(boxes, states):
        x1, y1, x2, y2 = (int(round(v)) for v in box)
        pad = 2
        cv2.rectangle(out, (x1 - pad, y1 - pad), (x2 + pad, y2 + pad), (0, 0, 0), thickness + 2)
        cv2.rectangle(out, (x1 - pad, y1 - pad), (x2 + pad, y2 + pad), STATE_BGR[st], thickness)
    weight = max(1, int(round(scale * 2)))
    for (org, rect), text, st in zip(label_positions(boxes, texts, scale, out.shape), texts, states):
        # on a dark plate, in a light tint of the state's colour: readable over sky and housings alike
        x1, y1, x2, y2 = rect
        plate = out[max(0, y1 - 1):y2 + 1, max(0, x1 - 2):x2 + 2]
        plate[:] = (plate * 0.25).astype(np.uint8)
        tint = tuple(int(c + (255 - c) * 0.45) for c in STATE_BGR[st])
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, tint, weight, cv2.LINE_AA)
    if dontcare is not None:
        for box in np.asarray(dontcare).reshape(-1, 4):
            x1, y1, x2, y2 = (int(round(v)) for v in box)
            cv2.rectangle(out, (x1 - 1, y1 - 1), (x2 + 1, y2 + 1), (200, 200, 200), 1)
    return out


def label_positions(boxes: np.ndarray, texts: list[str], scale: float, shape) -> list[tuple[tuple[int, int], tuple[int, int, int, int]]]:
    """Where each box's label goes: (text origin, its rectangle x1, y1, x2, y2). Above the box if
    that is free, else below it, else stacked further up; larger boxes (nearer lights) choose
    first."""
    H, W = shape[:2]
    placed: list[tuple[int, int, int, int]] = []
    result: list = [None] * len(texts)
    order = sorted(range(len(texts)), key=lambda i: -(boxes[i][3] - boxes[i][1]))
    for i in order:
        (tw, th), base = cv2.getTextSize(texts[i], cv2.FONT_HERSHEY_SIMPLEX, scale, 3)
        x1, y1, x2, y2 = (int(round(v)) for v in boxes[i])
        x = min(max(0, x1), max(0, W - tw))
        h = th + base
        tops = [y1 - 6 - h, y2 + 6] + [y1 - 6 - (k + 2) * h - 2 * (k + 1) for k in range(4)]
        cands = [(x, t, x + tw, t + h) for t in (min(max(0, t), max(0, H - h)) for t in tops)]
        rect = next((c for c in cands if not any(_overlap(c, r) for r in placed)), cands[0])
        placed.append(rect)
        result[i] = ((rect[0], rect[1] + th), rect)
    return result


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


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


def crop_mosaic(tiles: list[tuple[np.ndarray, str, LightState]], cols: int = 12, size: int = 96) -> np.ndarray:
    """A grid of small crops (each enlarged to ``size`` px, nearest neighbour) with a caption
    under each in the colour of its state: for looking at what a classifier got wrong."""
    cell_h = size + 16
    rows = max(1, -(-len(tiles) // cols))
    out = np.full((rows * cell_h, cols * size, 3), 32, np.uint8)
    for k, (crop, caption, state) in enumerate(tiles):
        r, c = divmod(k, cols)
        y, x = r * cell_h, c * size
        out[y:y + size, x:x + size] = cv2.resize(crop, (size, size), interpolation=cv2.INTER_NEAREST)
        cv2.putText(out, caption, (x + 3, y + size + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, STATE_BGR[state], 1, cv2.LINE_AA)
    return out
