"""The one sample type every dataset reader returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tlr.types import LightState


@dataclass
class Sample:
    """One labelled image.

    Attributes:
        image: path of the image file (absolute or relative to the working directory).
        width, height: image size in pixels.
        boxes: ``(N, 4) float32`` xyxy pixels of the lights that count.
        states: ``(N,) int8`` ``LightState`` per box (never UNKNOWN: those are don't-care).
        dontcare: ``(M, 4) float32`` boxes that neither count nor penalise.
        orig_labels: the source's own label per box (``len == N``).
        track_ids: ``(N,) int64``, -1 where unknown (sequences carry ids).
        flashing: ``(N,) bool``.
        attrs: source attributes (``split``, ``source``, ``frame``, weather...).
    """

    image: Path
    width: int
    height: int
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    states: np.ndarray = field(default_factory=lambda: np.zeros((0,), np.int8))
    dontcare: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    orig_labels: list[str] = field(default_factory=list)
    track_ids: np.ndarray | None = None
    flashing: np.ndarray | None = None
    attrs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.image = Path(self.image)
        self.boxes = np.asarray(self.boxes, np.float32).reshape(-1, 4)
        self.states = np.asarray(self.states, np.int8).reshape(-1)
        self.dontcare = np.asarray(self.dontcare, np.float32).reshape(-1, 4)
        n = len(self.boxes)
        if len(self.states) != n:
            raise ValueError(f"{self.image}: {n} boxes but {len(self.states)} states")
        if not self.orig_labels:
            self.orig_labels = [LightState(int(s)).label for s in self.states]
        if len(self.orig_labels) != n:
            raise ValueError(f"{self.image}: {n} boxes but {len(self.orig_labels)} original labels")
        self.track_ids = (
            np.full(n, -1, np.int64) if self.track_ids is None else np.asarray(self.track_ids, np.int64).reshape(-1)
        )
        self.flashing = np.zeros(n, bool) if self.flashing is None else np.asarray(self.flashing, bool).reshape(-1)
        if len(self.track_ids) != n or len(self.flashing) != n:
            raise ValueError(f"{self.image}: track_ids/flashing do not match the {n} boxes")

    @property
    def split(self) -> str | None:
        return self.attrs.get("split")


class SampleBuilder:
    """Accumulates boxes for one image while a reader walks its records."""

    def __init__(self, image: Path, width: int, height: int, attrs: dict[str, Any] | None = None):
        self.image, self.width, self.height = image, width, height
        self.attrs = dict(attrs or {})
        self.boxes: list[list[float]] = []
        self.states: list[int] = []
        self.labels: list[str] = []
        self.track_ids: list[int] = []
        self.flashing: list[bool] = []
        self.dontcare: list[list[float]] = []

    def add(self, box, state: LightState, orig_label: str, track_id: int = -1, flashing: bool = False) -> None:
        """Add a box; UNKNOWN goes to the don't-care list."""
        if state is LightState.UNKNOWN:
            self.dontcare.append(list(box))
            return
        self.boxes.append(list(box))
        self.states.append(int(state))
        self.labels.append(orig_label)
        self.track_ids.append(track_id)
        self.flashing.append(flashing)

    def build(self) -> Sample:
        return Sample(
            image=self.image, width=self.width, height=self.height,
            boxes=np.asarray(self.boxes, np.float32).reshape(-1, 4),
            states=np.asarray(self.states, np.int8),
            dontcare=np.asarray(self.dontcare, np.float32).reshape(-1, 4),
            orig_labels=list(self.labels),
            track_ids=np.asarray(self.track_ids, np.int64),
            flashing=np.asarray(self.flashing, bool),
            attrs=self.attrs,
        )
