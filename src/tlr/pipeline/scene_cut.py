"""Scene cuts: a processed frame that shows another place than the previous one.

A cut in the video, a camera that restarted, a stream that resumed after a gap: targets of the
old scene would otherwise be tracked on whatever now sits where they were, until enough
detections miss them. A cut is a frame whose 32x18 grey thumbnail both correlates weakly with the
previous processed frame's (so it is not a change of exposure, which keeps the correlation) and
differs from it by many grey levels on average (so it is not a dark night scene whose few bright
spots moved, which changes little).

A *jump* is the wider case: frames too far apart or too different to track from one to the
next (frames a second apart, a source of a few frames per second, a gap in the time stamps). A
cut is a jump. On a jump every target ends, and the frame's own confident detections are
reported as lights not yet confirmed (``Recognizer``), so the recogniser is never blinder than its
detector.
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
    jump_correlation: float = 0.85 # a jump (too different to track): thumbnails correlating less than this ...
    jump_change: float = 8.0       # ... and differing by more than this (measured, docs/pipeline.md: udacity_site
                                   # 1 of 609 consecutive frames, its cut; the 1-2 s apart Tuebingen frames 55 of 60)
    max_gap_s: float = 0.5         # ... or more than this many seconds after the previous frame (0: no limit)

    def validate(self) -> None:
        require(self, max_correlation="-1..1", min_change=">=0", jump_correlation="-1..1", jump_change=">=0",
                max_gap_s=">=0")


def thumbnail(frame: np.ndarray) -> np.ndarray:
    """The frame's 32x18 grey thumbnail, flattened: every n-th pixel down to about 4x the
    thumbnail's size first (0.1 ms for 1280x720, against 1 ms for an area resize of it all)."""
    step = max(1, min(frame.shape[1] // (4 * THUMB[0]), frame.shape[0] // (4 * THUMB[1])))
    small = np.ascontiguousarray(frame[::step, ::step])
    grey = small if small.ndim == 2 else cv2.cvtColor(small, cv2.COLOR_BGR2GRAY)
    return cv2.resize(grey, THUMB, interpolation=cv2.INTER_AREA).astype(np.float32).ravel()


class SceneCutDetector:
    """``detector(frame, t) -> (cut, jump)`` against the previous frame it was given (never on
    the first)."""

    def __init__(self, config: SceneCutConfig = SceneCutConfig()):
        self.cfg = config
        self._prev: np.ndarray | None = None
        self._prev_t: float | None = None

    def __call__(self, frame: np.ndarray, t: float | None = None) -> tuple[bool, bool]:
        if not self.cfg.enabled:
            return False, False
        thumb = thumbnail(frame)
        prev, self._prev = self._prev, thumb
        prev_t, self._prev_t = self._prev_t, t
        if prev is None:
            return False, False
        change = float(np.abs(thumb - prev).mean())
        a, b = prev - prev.mean(), thumb - thumb.mean()
        norm = float(np.linalg.norm(a) * np.linalg.norm(b))
        corr = float(a @ b) / norm if norm > 0 else 0.0
        cut = corr < self.cfg.max_correlation and change > self.cfg.min_change
        gap = (self.cfg.max_gap_s > 0 and t is not None and prev_t is not None and t - prev_t > self.cfg.max_gap_s)
        jump = cut or gap or (corr < self.cfg.jump_correlation and change > self.cfg.jump_change)
        return cut, jump
