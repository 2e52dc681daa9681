"""Strips of annotated crops from real labelled images (the paper's Figs. 6-12): true positives,
misses, false positives and state errors of the detector at its operating point.

Each crop is centred on one case with its surroundings (four box heights, at least 64 px), the
labelled boxes drawn thin white, the detector's boxes in their state's colour, and a caption
under it. Cases are taken in image order, one of each kind an image, at most ``per_kind`` each."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from tlr.types import STATE_BGR, LightState

KINDS = (("tp", "true positives"), ("fn", "misses"), ("fp", "false positives"), ("state", "state errors"))
TILE_H = 150


@dataclass
class Case:
    kind: str
    image: str
    box: np.ndarray        # the case's box, xyxy image px
    caption: str
    tile: np.ndarray


def _tile(image: np.ndarray, gt: np.ndarray, pred: np.ndarray, pred_states, box: np.ndarray, caption: str) -> np.ndarray:
    H, W = image.shape[:2]
    h = max(8.0, float(box[3] - box[1]))
    side = max(64.0, 4 * h)
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    x1, y1 = int(max(0, cx - side * 0.75)), int(max(0, cy - side / 2))
    x2, y2 = int(min(W, cx + side * 0.75)), int(min(H, cy + side / 2))
    crop = image[y1:y2, x1:x2].copy()
    k = TILE_H / max(1, crop.shape[0])
    crop = cv2.resize(crop, (max(1, int(round(crop.shape[1] * k))), TILE_H),
                      interpolation=cv2.INTER_AREA if k < 1 else cv2.INTER_LINEAR)
    off = np.array([x1, y1, x1, y1], np.float32)
    for b in gt:
        bx = ((b - off) * k).round().astype(int)
        cv2.rectangle(crop, (bx[0] - 3, bx[1] - 3), (bx[2] + 3, bx[3] + 3), (255, 255, 255), 1)
    for b, st in zip(pred, pred_states):
        bx = ((b - off) * k).round().astype(int)
        cv2.rectangle(crop, (bx[0], bx[1]), (bx[2], bx[3]), (0, 0, 0), 3)
        cv2.rectangle(crop, (bx[0], bx[1]), (bx[2], bx[3]), STATE_BGR[LightState(int(st))], 1)
    bar = np.full((18, crop.shape[1], 3), 245, np.uint8)
    cv2.putText(bar, caption, (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (20, 20, 20), 1, cv2.LINE_AA)
    return np.vstack([crop, bar])


def collect_cases(det, samples, *, per_kind: int = 6, max_images: int = 120) -> dict[str, list[Case]]:
    """Run ``det`` (a DetectorRuntime) over up to ``max_images`` of ``samples`` spread over the set
    and keep up to ``per_kind`` cases of each kind."""
    from tlr.eval.detection import match_image
    from tlr.io.files import read_image

    cases: dict[str, list[Case]] = {k: [] for k, _ in KINDS}
    step = max(1, len(samples) // max_images)
    for s in samples[::step][:max_images]:
        if all(len(v) >= per_kind for v in cases.values()):
            break
        image = read_image(s.image)
        d = det(image)
        m = match_image(d.xyxy, d.score, s.boxes, s.dontcare)
        gt_cls = [LightState(int(st)).detector_class() for st in s.states]

        taken: set[str] = set()

        def add(kind, box, caption):   # one case of each kind an image, so the strip spans the set
            if len(cases[kind]) < per_kind and kind not in taken:
                taken.add(kind)
                cases[kind].append(Case(kind, str(s.image), box, caption,
                                        _tile(image, s.boxes, d.xyxy, d.state, box, caption)))
        for i, j in zip(m.tp_pred, m.tp_gt):
            p, t = int(d.state[i]), gt_cls[j]
            name = LightState(p).label
            if t >= 0 and p != t:
                add("state", d.xyxy[i], f"{name}, labelled {LightState(t).label} ({d.score[i]:.2f})")
            else:
                add("tp", d.xyxy[i], f"{name} {d.score[i]:.2f}, {int(s.boxes[j, 3] - s.boxes[j, 1])} px")
        for i in m.fp:
            add("fp", d.xyxy[i], f"{LightState(int(d.state[i])).label} {d.score[i]:.2f}, no light")
        for j in m.fn_gt:
            add("fn", s.boxes[j], f"missed, {int(s.boxes[j, 3] - s.boxes[j, 1])} px tall")
    return cases


def strip_image(cases: dict[str, list[Case]], title: str, width: int = 1060) -> np.ndarray:
    """One picture: a labelled row per kind, the tiles side by side (wrapped to ``width``)."""
    rows = []
    for kind, name in KINDS:
        tiles = [c.tile for c in cases.get(kind, [])]
        head = np.full((20, width, 3), 255, np.uint8)
        cv2.putText(head, f"{name} ({len(tiles)})", (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        rows.append(head)
        line, used = [], 0
        for t in tiles or [np.full((TILE_H + 18, 120, 3), 235, np.uint8)]:
            t = t[:, :width]
            if used + t.shape[1] + 4 > width and line:
                rows.append(_pack(line, width)); line, used = [], 0
            line.append(t); used += t.shape[1] + 4
        rows.append(_pack(line, width))
    top = np.full((26, width, 3), 255, np.uint8)
    cv2.putText(top, title, (4, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([top, *rows])


def _pack(tiles: list[np.ndarray], width: int) -> np.ndarray:
    h = max(t.shape[0] for t in tiles)
    row = np.full((h + 4, width, 3), 255, np.uint8)
    x = 0
    for t in tiles:
        row[:t.shape[0], x:x + t.shape[1]] = t
        x += t.shape[1] + 4
    return row


def frame_sets(paths: list[str]) -> list[tuple[str, list]]:
    """``LABELS[:SPLIT]`` -> (name, samples); without a split, a file with a val split gives it."""
    from tlr.datasets import filter_split, read_dataset

    sets = []
    for spec in paths:
        path, _, split = spec.partition(":") if ":" in Path(spec).name else (spec, "", "")
        samples = read_dataset(path)
        if not split and any(getattr(s, "split", None) == "val" for s in samples):
            split = "val"
        if split:
            samples = filter_split(samples, split)
        sets.append((f"{Path(path).parent.name} {split or 'all'}", samples))
    return sets
