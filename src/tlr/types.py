"""The data model every stage shares.

Conventions, stated once (converted at the edges, never downstream):

* frames are BGR ``uint8`` arrays of shape ``(H, W, 3)``;
* boxes are ``float32`` ``xyxy`` in original-frame pixels, x to the right, y down;
* frame indices are 0-based.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np


class LightState(enum.IntEnum):
    """What a traffic light shows.

    RED, YELLOW, GREEN and OFF are the detector's classes (in that order, ids 0..3).
    RED_YELLOW (both lit, the German "get ready") counts as RED wherever only four classes
    exist. UNKNOWN means the state cannot be told (don't-care in ground truth). Flashing is
    not a state but a flag beside it (``Detections.flashing``).
    """

    RED = 0
    YELLOW = 1
    GREEN = 2
    OFF = 3
    UNKNOWN = 4
    RED_YELLOW = 5

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, text: str) -> "LightState":
        """``"red"``, ``"Red"``, ``"red_yellow"``, ``"unknown"``... -> state; raises ValueError."""
        key = text.strip().upper().replace("+", "_").replace("-", "_").replace(" ", "_")
        try:
            return cls[key]
        except KeyError:
            raise ValueError(
                f"unknown light state {text!r}; expected one of {', '.join(s.label for s in cls)}"
            ) from None

    def detector_class(self) -> int:
        """The 4-class id (red, yellow, green, off) or -1 for UNKNOWN."""
        if self is LightState.RED_YELLOW:
            return int(LightState.RED)
        if self is LightState.UNKNOWN:
            return -1
        return int(self)


#: The detector's class names, index = class id.
DETECTOR_CLASSES: tuple[str, ...] = ("red", "yellow", "green", "off")

#: BGR drawing colour per state.
STATE_BGR: dict[LightState, tuple[int, int, int]] = {
    LightState.RED: (40, 40, 230),
    LightState.YELLOW: (0, 200, 255),
    LightState.GREEN: (60, 220, 60),
    LightState.OFF: (160, 160, 160),
    LightState.UNKNOWN: (255, 255, 255),
    LightState.RED_YELLOW: (0, 120, 255),
}


def _column(value: Any, n: int, dtype: Any, fill: Any, name: str) -> np.ndarray:
    if value is None:
        return np.full((n,), fill, dtype=dtype)
    arr = np.asarray(value, dtype=dtype).reshape(-1) if np.ndim(value) else np.full((n,), value, dtype=dtype)
    if arr.shape != (n,):
        raise ValueError(f"Detections.{name} must have shape ({n},), got {arr.shape}")
    return arr


@dataclass
class Detections:
    """Traffic lights in one frame, as parallel arrays.

    Attributes:
        xyxy: ``(N, 4) float32`` boxes in original-frame pixels.
        score: ``(N,) float32`` confidence in [0, 1].
        state: ``(N,) int8`` ``LightState`` values.
        track_id: ``(N,) int64``; -1 where the box belongs to no track.
        flashing: ``(N,) bool``.
        data: per-box extras, each an array of length N (e.g. ``class_scores (N, 4)``).

    Boolean masks, integer index arrays and slices index every array at once::

        strong = dets[dets.score > 0.5]
    """

    xyxy: np.ndarray
    score: np.ndarray | None = None
    state: np.ndarray | None = None
    track_id: np.ndarray | None = None
    flashing: np.ndarray | None = None
    data: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        xyxy = np.asarray(self.xyxy, dtype=np.float32)
        if xyxy.size == 0:
            xyxy = xyxy.reshape(0, 4)
        if xyxy.ndim != 2 or xyxy.shape[1] != 4:
            raise ValueError(f"Detections.xyxy must have shape (N, 4), got {xyxy.shape}")
        if not np.all(np.isfinite(xyxy)):
            raise ValueError("Detections.xyxy contains NaN or infinite values")
        n = len(xyxy)
        self.xyxy = xyxy
        self.score = _column(self.score, n, np.float32, 1.0, "score")
        self.state = _column(self.state, n, np.int8, int(LightState.UNKNOWN), "state")
        self.track_id = _column(self.track_id, n, np.int64, -1, "track_id")
        self.flashing = _column(self.flashing, n, bool, False, "flashing")
        for key, value in list(self.data.items()):
            arr = np.asarray(value)
            if len(arr) != n:
                raise ValueError(f"Detections.data[{key!r}] has length {len(arr)}, expected {n}")
            self.data[key] = arr

    @classmethod
    def empty(cls) -> "Detections":
        return cls(np.zeros((0, 4), np.float32))

    def __len__(self) -> int:
        return len(self.xyxy)

    def __getitem__(self, index: Any) -> "Detections":
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        return Detections(
            xyxy=self.xyxy[index],
            score=self.score[index],
            state=self.state[index],
            track_id=self.track_id[index],
            flashing=self.flashing[index],
            data={k: v[index] for k, v in self.data.items()},
        )

    @classmethod
    def concatenate(cls, parts: list["Detections"]) -> "Detections":
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        keys = set(parts[0].data)
        for p in parts[1:]:
            keys &= set(p.data)
        return cls(
            xyxy=np.concatenate([p.xyxy for p in parts]),
            score=np.concatenate([p.score for p in parts]),
            state=np.concatenate([p.state for p in parts]),
            track_id=np.concatenate([p.track_id for p in parts]),
            flashing=np.concatenate([p.flashing for p in parts]),
            data={k: np.concatenate([p.data[k] for p in parts]) for k in sorted(keys)},
        )

    @property
    def states(self) -> list[LightState]:
        return [LightState(int(s)) for s in self.state]

    def to_supervision(self):
        """A ``supervision.Detections``: ``class_id`` = the ``LightState`` value, ``confidence`` =
        score, ``tracker_id`` = track id (None when no box has one), ``data`` = ``flashing``,
        ``state`` names and the extras here. Needs ``pip install supervision``."""
        import supervision as sv

        data = {"flashing": self.flashing.copy(), "state": np.array([s.label for s in self.states], dtype=object),
                **{k: v.copy() for k, v in self.data.items()}}
        tracked = bool(len(self)) and bool(np.all(self.track_id >= 0))
        return sv.Detections(xyxy=self.xyxy.copy(), confidence=self.score.copy(), class_id=self.state.astype(int),
                             tracker_id=self.track_id.copy() if tracked else None, data=data)

    @classmethod
    def from_supervision(cls, detections) -> "Detections":
        """From a ``supervision.Detections``: its ``class_id`` read as ``LightState`` values
        (None: UNKNOWN; use ``tlr.DETECTOR_CLASSES`` order for a model of your own),
        ``confidence`` (None: 1), ``tracker_id`` (None: -1), ``data["flashing"]``; other ``data``
        entries are kept."""
        n = len(detections)
        state = detections.class_id
        if state is not None:
            state = np.asarray(state, dtype=np.int64)
            bad = ~np.isin(state, [int(s) for s in LightState])
            if bad.any():
                raise ValueError(f"class_id {int(state[bad][0])} is not a LightState value (0-{max(LightState).value})")
        data = {k: np.asarray(v) for k, v in detections.data.items() if k not in ("flashing", "state")}
        return cls(xyxy=np.asarray(detections.xyxy, np.float32).reshape(n, 4), score=detections.confidence,
                   state=state, track_id=detections.tracker_id, flashing=detections.data.get("flashing"), data=data)
