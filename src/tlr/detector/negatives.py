"""Mined detections: a detector's confident detections on labelled training images that match
no label, written to a JSON file that training reads (``data.mined``). They are of two kinds:
things that fooled it (wires, branches, street lamps, tail lights, signs, car edges) and real
lights the labels left out (looked at on DTLD's training split: most of them). Training uses
them either as hard negatives (``data.hard_negative_crops``: background crops centred on them,
so what fooled the network is seen as background at the scale where it did: right for the
first kind, wrong for the second) or as don't-care boxes (``data.mined_dontcare``: the loss
neither rewards nor punishes a detection there: right for the second kind, and costs only the
first kind's negative signal).

    tlr mine --labels a.csv b.csv --split train --out runs/mined.json

A detection counts as unmatched when it overlaps no labelled or don't-care box (IoU under
``max_iou``) and its centre lies outside every labelled box grown by half its size on each side
(a box on part of a real light, or beside it, is not counted)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tlr.boxes import iou_matrix
from tlr.datasets.sample import Sample
from tlr.errors import TlrError

FORMAT = "tlr-mined/1"


def false_positives(boxes: np.ndarray, truth: np.ndarray, max_iou: float = 0.1) -> np.ndarray:
    """Which of ``boxes`` (N, 4) match nothing in ``truth`` (M, 4, labelled and
    don't-care boxes together): a boolean mask (N,)."""
    boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
    truth = np.asarray(truth, np.float32).reshape(-1, 4)
    if not len(boxes) or not len(truth):
        return np.ones(len(boxes), bool)
    far = (iou_matrix(boxes, truth) < max_iou).all(1)
    cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
    w, h = truth[:, 2] - truth[:, 0], truth[:, 3] - truth[:, 1]
    gx1, gx2 = truth[:, 0] - w / 2, truth[:, 2] + w / 2
    gy1, gy2 = truth[:, 1] - h / 2, truth[:, 3] + h / 2
    inside = ((cx[:, None] >= gx1) & (cx[:, None] <= gx2) & (cy[:, None] >= gy1) & (cy[:, None] <= gy2)).any(1)
    return far & ~inside


def mine(detect, samples: list[Sample], min_score: float = 0.3, max_iou: float = 0.1, progress=None) -> dict:
    """Run ``detect(image) -> Detections`` on each sample's image; keep its unmatched detections
    at ``min_score`` or more. Returns the file's content: per image (its resolved path), the boxes
    and scores."""
    from tlr.io.files import read_image

    images = {}
    for k, s in enumerate(samples):
        img = read_image(s.image)
        d = detect(img)
        keep = d.score >= min_score
        xyxy, score = d.xyxy[keep], d.score[keep]
        if img.shape[1] != s.width:   # labels in their own size: the negatives too
            xyxy = xyxy * (s.width / img.shape[1])
        fp = false_positives(xyxy, np.concatenate([s.boxes, s.dontcare]), max_iou)
        if fp.any():
            images[str(Path(s.image).resolve())] = [[round(float(v), 1) for v in b] + [round(float(sc), 3)]
                                                    for b, sc in zip(xyxy[fp], score[fp])]
        if progress is not None:
            progress(k + 1, len(samples))
    return {"format": FORMAT, "min_score": min_score, "max_iou": max_iou, "images_scanned": len(samples),
            "unmatched": int(sum(len(v) for v in images.values())), "images": images}


def read_mined(path: str | Path) -> dict[str, np.ndarray]:
    """Per image (resolved path): its mined boxes (K, 4), in the labels' pixels."""
    p = Path(path)
    try:
        content = json.loads(p.read_text())
    except FileNotFoundError:
        raise TlrError(f"mined detections file not found: {p}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise TlrError(f"mined detections file {p} is not readable JSON: {e}") from None
    if not isinstance(content, dict) or content.get("format") != FORMAT or not isinstance(content.get("images"), dict):
        raise TlrError(f"{p} is not a mined detections file (written by `tlr mine`, format {FORMAT})")
    out = {}
    for image, rows in content["images"].items():
        a = np.asarray(rows, np.float32)
        if a.ndim != 2 or a.shape[1] != 5:
            raise TlrError(f"{p}: the boxes of {image} are not rows of x1, y1, x2, y2, score")
        out[image] = a[:, :4]
    return out
