"""OpenCV's CSRT, KCF and MOSSE behind the same interface as ICFT, for comparison.

They live in opencv-contrib (the ``[bench]`` extra); MOSSE is in ``cv2.legacy``."""

from __future__ import annotations

import cv2
import numpy as np

from tlr.errors import TlrError

NAMES = ("csrt", "kcf", "mosse")


def _factory(name: str):
    makers = {"csrt": ("TrackerCSRT_create", "TrackerCSRT"), "kcf": ("TrackerKCF_create", "TrackerKCF"),
              "mosse": ("TrackerMOSSE_create", None)}
    fn, cls = makers[name]
    for module in (cv2, getattr(cv2, "legacy", None)):
        if module is None:
            continue
        if hasattr(module, fn):
            return getattr(module, fn)
        if cls and hasattr(module, cls) and hasattr(getattr(module, cls), "create"):
            return getattr(module, cls).create
    raise TlrError(f"OpenCV tracker {name.upper()} needs opencv-contrib: pip install 'tlr[bench]'")


class OpenCVTracker:
    """``OpenCVTracker(name, frame, box_xyxy)``; ``update(frame) -> (box xyxy, confidence)``.
    On a failed update the last box is kept and confidence is 0."""

    def __init__(self, name: str, frame: np.ndarray, box: np.ndarray):
        if name not in NAMES:
            raise TlrError(f"tracker must be one of icft, {', '.join(NAMES)}; got {name!r}")
        self.tracker = _factory(name)()
        x1, y1, x2, y2 = (float(v) for v in box)
        self.box = np.array([x1, y1, x2, y2], np.float32)
        rect = (int(round(x1)), int(round(y1)), max(1, int(round(x2 - x1))), max(1, int(round(y2 - y1))))
        self.tracker.init(frame, rect)

    def update(self, frame: np.ndarray) -> tuple[np.ndarray, float]:
        ok, (x, y, w, h) = self.tracker.update(frame)
        if ok:
            self.box = np.array([x, y, x + w, y + h], np.float32)
        return self.box, 1.0 if ok else 0.0
