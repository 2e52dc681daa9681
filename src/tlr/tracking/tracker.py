"""Many targets, one ICFT filter each, with stable track ids.

    tracker = MultiTracker(config=ICFTConfig(), seed=0)
    tid = tracker.add(frame, box)              # start a target
    dets = tracker.update(frame)               # Detections with track_id, score = confidence
    tracker.correct(tid, frame, detected_box)  # re-centre on a detection
    tracker.remove(tid)                        # end it

Ids come from the instance, never from a global counter; an ended id is never reused. Each
target's random generator is spawned from the tracker's seed sequence, so results do not
depend on the order targets were added in relation to others' updates.
"""

from __future__ import annotations

import numpy as np

from tlr.errors import TlrError
from tlr.tracking.icft import ICFT, ICFTConfig
from tlr.types import Detections


class MultiTracker:
    def __init__(self, *, config: ICFTConfig = ICFTConfig(), seed: int = 0, filter_cls=ICFT):
        config.validate()
        self.config = config
        self._seeds = np.random.SeedSequence(seed)
        self._filters: dict[int, ICFT] = {}
        self._age: dict[int, int] = {}
        self._next_id = 0
        self._filter_cls = filter_cls

    def __len__(self) -> int:
        return len(self._filters)

    @property
    def ids(self) -> list[int]:
        return list(self._filters)

    def add(self, frame: np.ndarray, box: np.ndarray, track_id: int | None = None, **start) -> int:
        """Start tracking ``box`` (xyxy) in ``frame``; returns its id: a new one, or ``track_id``
        (an id this tracker gave before and no longer follows: a lost target resumed). ``start``
        (``at``, ``velocity``) goes to the filter: where its particles start and how they move."""
        if track_id is not None and (track_id in self._filters or not 0 <= track_id < self._next_id):
            raise TlrError(f"track id {track_id} cannot be resumed (active, or never given)")
        rng = np.random.default_rng(self._seeds.spawn(1)[0])
        f = self._filter_cls(frame, box, config=self.config, rng=rng, **start)
        tid = self._next_id if track_id is None else track_id
        self._next_id = max(self._next_id, tid + 1)
        self._filters[tid] = f
        self._age[tid] = 0
        return tid

    def update(self, frame: np.ndarray) -> Detections:
        """Propagate every target into ``frame``. Returns one box per target (score = confidence)."""
        if not self._filters:
            return Detections.empty()
        boxes, conf, ids = [], [], []
        for tid, f in self._filters.items():
            box, c = f.update(frame)
            self._age[tid] += 1
            boxes.append(box); conf.append(c); ids.append(tid)
        return Detections(np.asarray(boxes, np.float32), score=np.asarray(conf, np.float32),
                          track_id=np.asarray(ids, np.int64),
                          data={"age": np.asarray([self._age[t] for t in ids], np.int64),
                                "lost": np.asarray([self._filters[t].lost for t in ids], bool)})

    def correct(self, track_id: int, frame: np.ndarray, box: np.ndarray, at: np.ndarray | None = None, *,
                update_template: bool = True) -> None:
        """Re-centre ``track_id`` on ``box`` detected in ``frame`` (particles at ``at`` if given;
        the template blended towards the box's appearance unless ``update_template`` is False)."""
        if track_id not in self._filters:
            raise TlrError(f"no target with track id {track_id}")
        self._filters[track_id].correct(frame, box, at, update_template=update_template)

    def template(self, track_id: int):
        """The target's appearance template (``ChannelFeatures`` of one window)."""
        return self._filters[track_id].template

    def texture_similarity(self, track_id: int, frame: np.ndarray, box: np.ndarray) -> float | None:
        """How alike (0..1) the target's texture template and ``box`` in ``frame`` are (None: the
        filter has no texture channel)."""
        return self._filters[track_id].texture_similarity(frame, box)

    def remove(self, track_id: int) -> None:
        self._filters.pop(track_id, None)
        self._age.pop(track_id, None)

    def boxes(self) -> Detections:
        """The current estimates without propagating."""
        if not self._filters:
            return Detections.empty()
        ids = list(self._filters)
        return Detections(np.asarray([self._filters[t].box for t in ids], np.float32),
                          score=np.asarray([self._filters[t].confidence for t in ids], np.float32),
                          track_id=np.asarray(ids, np.int64))
