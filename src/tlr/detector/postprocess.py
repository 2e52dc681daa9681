"""Numpy decode and NMS of the detector's raw outputs, shared by evaluation and the runtime.

Per cell at stride s, grid position (gx, gy): raw ``[obj, dx, dy, lw, lh, cls...]`` decodes to
``cx = (gx + 0.5 + dx) * s``, ``cy = (gy + 0.5 + dy) * s``, ``w = exp(lw) * s``, ``h = exp(lh) * s``
in network-input pixels, then to original-frame pixels through the letterbox transform.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tlr.boxes import nms
from tlr.types import Detections

MAX_LOG_SIZE = 6.0  # exp(6) * stride: cap on decoded box size
PRE_NMS_TOP_K = 1000  # candidates kept (by score) before NMS


@dataclass(frozen=True)
class Letterbox:
    """Resize by ``scale`` (aspect kept), then pad right/bottom to the network input size."""

    scale: float
    width: int        # original frame size
    height: int

    @classmethod
    def fit(cls, width: int, height: int, input_width: int, input_height: int) -> "Letterbox":
        return cls(min(input_width / width, input_height / height), width, height)

    def apply(self, frame: np.ndarray, input_width: int, input_height: int) -> np.ndarray:
        """BGR uint8 frame -> (input_height, input_width, 3) uint8 canvas, padded with grey 114.

        Bilinear, as the training crops are warped (and 3x faster than area averaging here)."""
        nw, nh = max(1, round(self.width * self.scale)), max(1, round(self.height * self.scale))
        resized = cv2.resize(frame, (nw, nh), interpolation=cv2.INTER_LINEAR) if (nw, nh) != (self.width, self.height) else frame
        if (nw, nh) == (input_width, input_height):
            return resized
        canvas = np.full((input_height, input_width, 3), 114, np.uint8)
        canvas[: min(nh, input_height), : min(nw, input_width)] = resized[:input_height, :input_width]
        return canvas

    def boxes_to_frame(self, boxes: np.ndarray) -> np.ndarray:
        return _to_frame(boxes, self.scale, 0.0, 0.0, self.width, self.height)


@dataclass(frozen=True)
class Window:
    """A square window of the frame, top-left (x0, y0), resized by ``scale`` to the network
    input; parts outside the frame are grey 114, like the letterbox padding."""

    x0: float
    y0: float
    scale: float
    width: int        # original frame size
    height: int

    def apply(self, frame: np.ndarray, size: int) -> np.ndarray:
        m = np.array([[self.scale, 0, -self.scale * self.x0], [0, self.scale, -self.scale * self.y0]], np.float64)
        return cv2.warpAffine(frame, m, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                              borderValue=(114, 114, 114))

    def boxes_to_frame(self, boxes: np.ndarray) -> np.ndarray:
        return _to_frame(boxes, self.scale, self.x0, self.y0, self.width, self.height)


def _to_frame(boxes: np.ndarray, scale: float, x0: float, y0: float, width: int, height: int) -> np.ndarray:
    """Network-input boxes -> frame pixels: undo the scale, add the window's origin, clip."""
    out = boxes / scale
    out[:, [0, 2]] = (out[:, [0, 2]] + x0).clip(0, width)
    out[:, [1, 3]] = (out[:, [1, 3]] + y0).clip(0, height)
    return out


def to_input_tensor(canvas_bgr: np.ndarray) -> np.ndarray:
    """(H, W, 3) BGR uint8 -> (1, 3, H, W) float32 RGB in [0, 1] (OpenCV's blobFromImage)."""
    return cv2.dnn.blobFromImage(canvas_bgr, 1.0 / 255.0, swapRB=True)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def decode(outputs: list[np.ndarray], strides: tuple[int, ...], score_threshold: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw per-stride outputs ``(H/s, W/s, 5 + C)`` (batch dimension removed) -> candidate
    ``boxes (N, 4)`` in input pixels, ``scores (N,)`` = sigmoid(objectness), ``class_probs (N, C)``."""
    all_boxes, all_scores, all_probs = [], [], []
    for out, s in zip(outputs, strides):
        out = np.asarray(out, np.float32)
        obj = _sigmoid(out[..., 0])
        gy, gx = np.nonzero(obj > score_threshold)
        if gy.size == 0:
            continue
        p = out[gy, gx]
        cx = (gx + 0.5 + p[:, 1]) * s
        cy = (gy + 0.5 + p[:, 2]) * s
        w = np.exp(np.minimum(p[:, 3], MAX_LOG_SIZE)) * s
        h = np.exp(np.minimum(p[:, 4], MAX_LOG_SIZE)) * s
        all_boxes.append(np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1))
        all_scores.append(obj[gy, gx])
        logits = p[:, 5:]
        e = np.exp(logits - logits.max(1, keepdims=True))
        all_probs.append(e / e.sum(1, keepdims=True))
    if not all_boxes:
        c = outputs[0].shape[-1] - 5
        return np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros((0, c), np.float32)
    return (np.concatenate(all_boxes).astype(np.float32), np.concatenate(all_scores).astype(np.float32),
            np.concatenate(all_probs).astype(np.float32))


def candidates(outputs: list[np.ndarray], strides: tuple[int, ...], letterbox: Letterbox | Window, *,
               score_threshold: float, min_height: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decoded candidates before NMS, in frame pixels: (boxes, scores, class_probs), the best
    ``PRE_NMS_TOP_K`` by score. ``min_height`` (network pixels of this input): smaller boxes are
    dropped (a coarse pyramid level leaves small lights to the finer one)."""
    boxes, scores, probs = decode(outputs, strides, score_threshold)
    if min_height > 0 and len(boxes):
        tall = boxes[:, 3] - boxes[:, 1] >= min_height
        boxes, scores, probs = boxes[tall], scores[tall], probs[tall]
    if len(boxes) > PRE_NMS_TOP_K:
        top = np.argpartition(-scores, PRE_NMS_TOP_K)[:PRE_NMS_TOP_K]
        boxes, scores, probs = boxes[top], scores[top], probs[top]
    return letterbox.boxes_to_frame(boxes), scores, probs


def select(boxes: np.ndarray, scores: np.ndarray, probs: np.ndarray, *, nms_iou: float, max_detections: int,
           num_classes: int) -> Detections:
    """Class-agnostic NMS (one light, one box) of frame-pixel candidates -> ``Detections`` with
    ``state`` = most likely class and ``data["class_probs"]``."""
    if len(boxes) == 0:
        return Detections(np.zeros((0, 4), np.float32), data={"class_probs": np.zeros((0, num_classes), np.float32)})
    keep = nms(boxes, scores, nms_iou)[:max_detections]
    boxes = boxes[keep]
    valid = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
    keep = keep[valid]
    return Detections(boxes[valid], score=scores[keep], state=probs[keep].argmax(1).astype(np.int8),
                      data={"class_probs": probs[keep]})


def postprocess(outputs: list[np.ndarray], strides: tuple[int, ...], letterbox: Letterbox | Window, *,
                score_threshold: float, nms_iou: float, max_detections: int) -> Detections:
    """Decode, class-agnostic NMS (one light, one box), map to frame pixels -> ``Detections``
    with ``state`` = most likely class and ``data["class_probs"]``."""
    boxes, scores, probs = candidates(outputs, strides, letterbox, score_threshold=score_threshold)
    return select(boxes, scores, probs, nms_iou=nms_iou, max_detections=max_detections,
                  num_classes=outputs[0].shape[-1] - 5)
