"""Camera motion between processed frames, for what nothing tracks: lost targets and held heads.

A light's place in the image moves mostly with the camera: the car pitches on a bump, yaws on
a curve, the whole picture shifts by tens of pixels in a second. A target that no detection sees
for that second (a dark phase, an occluder) is therefore looked for where the *camera's* motion
has carried it, not where it was, and not where its own last motion points (a second of that
overshoots). This is BoT-SORT's camera motion compensation, fitted to this pipeline: corners on
a small grey copy of the frame (``cv2.goodFeaturesToTrack``), followed into the next frame by
pyramidal Lucas-Kanade (``cv2.calcOpticalFlowPyrLK``), and the shift most of them agree on
(``cv2.estimateTranslation2D``, RANSAC).

Only a shift: a turn or a pitch of the camera moves every distant point alike (a shift, for the
small angles of a frame), while driving forward makes near things flow out fast and far ones
barely, by depth: no single scale fits both, and a similarity fitted to the near road and walls
(most of the corners) scales a distant light's place by the near scene's growth (on the
synthetic flashing drives the two were close: docs/pipeline.md). The shift the far scene agrees on is the
camera's turn; what a light does beyond it (it drifts out from the centre as the car nears it) is
its own motion, measured before it was lost (``Recognizer``).

    motion = CameraMotion(CameraMotionConfig())
    m = motion(frame)            # 2x3: previous processed frame -> this one (identity on the first)
    box = apply(m, box)

It is computed only while something needs it (``active``: targets or lost targets exist), so a
drive with nothing in view pays only for the small grey copy (0.8 ms at 1280x720, 2.2 ms with
the flow, measured here).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tlr.config import require

IDENTITY = np.array([[1, 0, 0], [0, 1, 0]], np.float32)


@dataclass(frozen=True)
class CameraMotionConfig:
    enabled: bool = True
    width: int = 320                 # the frame is followed at this width (1280x720: a quarter)
    max_corners: int = 150           # corners followed a frame
    min_inliers: int = 12            # fewer corners than this agreeing on the shift (within a pixel at ``width``):
                                     # no motion known (identity)

    def validate(self) -> None:
        require(self, width=">=32", max_corners=">=4", min_inliers=">=3")


def apply(m: np.ndarray, box: np.ndarray) -> np.ndarray:
    """``box`` (x1, y1, x2, y2) carried by the 2x3 transform ``m`` (a shift here): its centre
    moved, its size scaled by ``m``'s scale."""
    b = np.asarray(box, np.float32)
    c = np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2, 1.0], np.float32)
    nc = m @ c
    s = float(np.hypot(m[0, 0], m[1, 0]))
    hw, hh = s * (b[2] - b[0]) / 2, s * (b[3] - b[1]) / 2
    return np.array([nc[0] - hw, nc[1] - hh, nc[0] + hw, nc[1] + hh], np.float32)


class CameraMotion:
    """``motion(frame, active=True) -> 2x3`` transform from the previous frame it was given to
    this one, in full-frame pixels. ``active=False`` only keeps the frame for the next call
    (identity returned)."""

    def __init__(self, config: CameraMotionConfig = CameraMotionConfig()):
        self.cfg = config
        self._prev: np.ndarray | None = None
        self._scale = 1.0

    def reset(self) -> None:
        self._prev = None

    def _grey(self, frame: np.ndarray) -> np.ndarray:
        h, w = frame.shape[:2]
        self._scale = min(1.0, self.cfg.width / w)
        size = (max(1, round(w * self._scale)), max(1, round(h * self._scale)))
        grey = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)   # grey first: 0.9 ms, not 1.3
        return cv2.resize(grey, size, interpolation=cv2.INTER_AREA) if self._scale < 1 else grey

    def __call__(self, frame: np.ndarray, active: bool = True) -> np.ndarray:
        if not self.cfg.enabled:
            return IDENTITY.copy()
        grey = self._grey(frame)
        prev, self._prev = self._prev, grey
        if not active or prev is None or prev.shape != grey.shape:
            return IDENTITY.copy()
        return self._fit(prev, grey)

    def _fit(self, prev: np.ndarray, grey: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        pts = cv2.goodFeaturesToTrack(prev, maxCorners=cfg.max_corners, qualityLevel=0.01, minDistance=8, blockSize=5)
        if pts is None or len(pts) < cfg.min_inliers:
            return IDENTITY.copy()
        nxt, ok, _ = cv2.calcOpticalFlowPyrLK(prev, grey, pts, None, winSize=(15, 15), maxLevel=3)
        ok = ok.ravel().astype(bool)
        if int(ok.sum()) < cfg.min_inliers:
            return IDENTITY.copy()
        a, b = pts[ok].reshape(-1, 2), nxt[ok].reshape(-1, 2)
        if hasattr(cv2, "estimateTranslation2D"):   # OpenCV >= 4.13
            shift, inliers = cv2.estimateTranslation2D(a, b, method=cv2.RANSAC, ransacReprojThreshold=1.0)
            agree = 0 if inliers is None else int(np.asarray(inliers).sum())
        else:   # the median flow, and the points within a pixel of it
            shift = np.median(b - a, axis=0)
            agree = int((np.abs(b - a - shift).max(axis=1) <= 1.0).sum())
        if agree < cfg.min_inliers:
            return IDENTITY.copy()
        m = IDENTITY.copy()
        m[:, 2] = np.asarray(shift, np.float32).ravel()[:2] / self._scale   # in full-frame pixels
        return m
