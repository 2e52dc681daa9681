"""Scene cuts: a processed frame that shows another place than the previous one.

A cut in the video, a camera that restarted, a stream that resumed after a gap: targets of the
old scene would otherwise be tracked on whatever now sits where they were, until enough
detections miss them. A cut is a frame whose 32x18 grey thumbnail both correlates weakly with the
previous processed frame's (so it is not a change of exposure, which keeps the correlation) and
differs from it by many grey levels on average (so it is not a dark night scene whose few bright
spots moved, which changes little).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tlr.config import require

THUMB = (32, 18)


@dataclass(frozen=True)
class SceneCutConfig:
    enabled: bool = True
    max_correlation: float = 0.7   # thumbnails correlating less than this ... (measured: consecutive frames
                                   # of every drive here >= 0.84 up to four frames apart; the cut in udacity_site 0.51)
    min_change: float = 20.0       # ... and differing by more than this many grey levels on average
                                   # (measured: <= 11.4 up to four frames apart; the udacity_site cut 56.5)

    def validate(self) -> None:
        require(self, max_correlation="-1..1", min_change=">=0")


def thumbnail(frame: np.ndarray) -> np.ndarray:
    """The frame's 32x18 grey thumbnail, flattened: every n-th pixel down to about 4x the
    thumbnail's size first (0.1 ms for 1280x720, against 1 ms for an area resize of it all)."""
    step = max(1, min(frame.shape[1] // (4 * THUMB[0]), frame.shape[0] // (4 * THUMB[1])))
    small = np.ascontiguousarray(frame[::step, ::step])
    grey = small if small.ndim == 2 else cv2.cvtColor(small, cv2.COLOR_BGR2GRAY)
    return cv2.resize(grey, THUMB, interpolation=cv2.INTER_AREA).astype(np.float32).ravel()


class SceneCutDetector:
    def __init__(self, config: SceneCutConfig = SceneCutConfig()):
        self.cfg = config
        self._prev: np.ndarray | None = None

    def __call__(self, frame: np.ndarray) -> bool:
        """True when ``frame`` starts a new scene (never for the first frame)."""
        if not self.cfg.enabled:
            return False
        t = thumbnail(frame)
        prev, self._prev = self._prev, t
        if prev is None:
            return False
        change = float(np.abs(t - prev).mean())
        a, b = prev - prev.mean(), t - t.mean()
        norm = float(np.linalg.norm(a) * np.linalg.norm(b))
        corr = float(a @ b) / norm if norm > 0 else 0.0
        return corr < self.cfg.max_correlation and change > self.cfg.min_change
