"""Box maths, the one place that owns it. Boxes are ``xyxy`` float arrays of shape (N, 4)."""

from __future__ import annotations

import numpy as np


def xywh_to_xyxy(b: np.ndarray) -> np.ndarray:
    """(x, y, w, h) top-left + size -> (x1, y1, x2, y2)."""
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4)
    return np.concatenate([b[:, :2], b[:, :2] + b[:, 2:]], axis=1)


def xyxy_to_xywh(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4)
    return np.concatenate([b[:, :2], b[:, 2:] - b[:, :2]], axis=1)


def cxcywh_to_xyxy(b: np.ndarray) -> np.ndarray:
    """(cx, cy, w, h) centre + size -> (x1, y1, x2, y2)."""
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4)
    half = b[:, 2:] / 2
    return np.concatenate([b[:, :2] - half, b[:, :2] + half], axis=1)


def xyxy_to_cxcywh(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4)
    return np.concatenate([(b[:, :2] + b[:, 2:]) / 2, b[:, 2:] - b[:, :2]], axis=1)


def clip(b: np.ndarray, width: int, height: int) -> np.ndarray:
    """Clip boxes to the image [0, width] x [0, height]."""
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4).copy()
    b[:, [0, 2]] = b[:, [0, 2]].clip(0, width)
    b[:, [1, 3]] = b[:, [1, 3]].clip(0, height)
    return b


def area(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4)
    return (b[:, 2] - b[:, 0]).clip(0) * (b[:, 3] - b[:, 1]).clip(0)


def _intersection(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection areas of every box in ``a`` (N, 4) with every box in ``b`` (M, 4) -> (N, M)."""
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    return (rb - lt).clip(0).prod(axis=2)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of every box in ``a`` (N, 4) with every box in ``b`` (M, 4) -> (N, M) float32."""
    a = np.asarray(a, dtype=np.float32).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4)
    inter = _intersection(a, b)
    union = area(a)[:, None] + area(b)[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0).astype(np.float32)


def ioa_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over the area of ``a``: the fraction of each box in ``a`` covered by each in ``b``."""
    a = np.asarray(a, dtype=np.float32).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float32).reshape(-1, 4)
    inter = _intersection(a, b)
    return (inter / np.maximum(area(a)[:, None], 1e-12)).astype(np.float32)


def overlap_of_smaller(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M): the intersection of each box of ``a`` with each of ``b`` over the smaller of the
    two areas. The IoU of a lamp's box inside its housing's, or of two boxes on a head of a few
    pixels, stays under an NMS threshold; this is near 1 for the first and over 0.5 for most of
    the second."""
    return np.maximum(ioa_matrix(a, b), ioa_matrix(b, a).T)


def suppress_inside(boxes: np.ndarray, scores: np.ndarray, share: float) -> dict[int, list[int]]:
    """Greedy suppression by ``overlap_of_smaller``: each kept index (highest score first) with the
    indices it suppressed; a box is dropped when a higher-scored kept one shares at least
    ``share`` of the smaller of the two (the first such, in score order, takes it)."""
    boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
    order = np.argsort(-np.asarray(scores, np.float32).reshape(-1), kind="stable")
    overlap = overlap_of_smaller(boxes[order], boxes[order])
    kept: dict[int, list[int]] = {}
    for i in range(len(order)):
        by = next((j for j in kept if overlap[i, j] >= share), None)
        if by is None:
            kept[i] = []
        else:
            kept[by].append(int(order[i]))
    return {int(order[j]): dropped for j, dropped in kept.items()}


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Greedy non-maximum suppression (OpenCV's ``dnn.NMSBoxes``). Returns kept indices, highest
    score first."""
    import cv2

    boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
    scores = np.asarray(scores, np.float32).reshape(-1)
    if len(boxes) == 0:
        return np.zeros(0, np.int64)
    xywh = np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], 1)
    # NMSBoxes keeps scores above a threshold >= 0; shift by 1 so every box counts (order unchanged)
    keep = cv2.dnn.NMSBoxes(xywh.tolist(), (scores.astype(np.float64) + 1.0).tolist(), 0.0, float(iou_threshold))
    keep = np.asarray(keep, np.int64).reshape(-1)
    return keep[np.argsort(-scores[keep], kind="stable")]


def centre_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance between box centres, (N, M)."""
    ca = xyxy_to_cxcywh(a)[:, :2]
    cb = xyxy_to_cxcywh(b)[:, :2]
    return np.linalg.norm(ca[:, None, :] - cb[None, :, :], axis=2)
