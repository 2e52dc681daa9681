"""The inter-frame buffer (method.md section 4, paper Fig. 4).

After each detection, every detected box is compared by centre distance with every tracked
target. A box near a target corrects it. A box near no target is a *candidate*: it is not
tracked yet; if the next detection finds it again, it enters tracking, otherwise it is
dropped (a single-detection false positive). A target that ``max_misses`` consecutive
detections fail to confirm leaves tracking; a target that a window around it found since the
previous detection (``seen``) is not counted as missed by that detection. Two detections that
share most of the smaller box (``second_box``) where one corrects a target are one light's: the
higher-scored corrects it and neither becomes a candidate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tlr.config import require
from tlr.boxes import centre_distance, overlap_of_smaller


@dataclass(frozen=True)
class BufferConfig:
    match_distance: float = 1.0     # centre distance, in box heights (the larger box), to count as the same light
    confirm_hits: int = 2           # detections in a row before a candidate is tracked (the paper: 2)
    max_misses: int = 2             # detections in a row without the target before it leaves
                                    # (2 measured better than 3 on udacity_site and synthetic drives)
    min_score: float = 0.0          # detections below this score are ignored by the buffer
    second_box: float = 0.5         # a detection that shares this much of the smaller of the two boxes with one that
                                    # corrects a target is the same light's (two boxes the NMS let through on a
                                    # small head, a lit lamp's box in its housing's): the higher-scored of them
                                    # corrects it, and none starts a new light; above 1: off

    def validate(self) -> None:
        require(self, match_distance=">0", confirm_hits=">=1", max_misses=">=1", min_score="0..1", second_box=">0")


@dataclass
class BufferDecision:
    """What one detection round decided. Indices refer to the detections passed in."""

    corrections: list[tuple[int, int]] = field(default_factory=list)   # (track id, detection index)
    new: list[int] = field(default_factory=list)                      # detections that enter tracking now
    new_from: list[tuple[np.ndarray, int]] = field(default_factory=list)  # per new: (previous box, its frame)
    gone: list[int] = field(default_factory=list)                     # track ids that leave tracking
    vouched: list[int] = field(default_factory=list)                  # of ``new``: entered before confirm_hits,
                                                                      # on the caller's word (``vouch``)


def _match(a: np.ndarray, b: np.ndarray, max_dist_h: float, allow: np.ndarray | None = None) -> list[tuple[int, int]]:
    """Greedy nearest-centre matching of boxes a (N, 4) to b (M, 4) within max_dist_h box heights;
    ``allow`` (N, M) bool, when given, rules out the pairs it marks False."""
    if len(a) == 0 or len(b) == 0:
        return []
    d = centre_distance(a, b)
    if allow is not None:
        d = np.where(allow, d, np.inf)
    ha = (a[:, 3] - a[:, 1])[:, None]
    hb = (b[:, 3] - b[:, 1])[None, :]
    limit = max_dist_h * np.maximum(np.maximum(ha, hb), 2.0)
    pairs = []
    used_a, used_b = set(), set()
    for flat in np.argsort(d, axis=None):
        i, j = np.unravel_index(flat, d.shape)
        if d[i, j] > limit[i, j]:
            break
        if i in used_a or j in used_b:
            continue
        used_a.add(i); used_b.add(j)
        pairs.append((int(i), int(j)))
    return pairs


def _sharing(boxes: np.ndarray, i: int, share: float) -> list[int]:
    """The other boxes that share at least ``share`` of the smaller of the two with box ``i``
    (``tlr.boxes.overlap_of_smaller``)."""
    inside = overlap_of_smaller(boxes, boxes[i:i + 1])[:, 0]
    return [int(j) for j in np.nonzero(inside >= share)[0] if j != i]


class InterFrameBuffer:
    """Owns the candidates and every target's miss count; the tracker owns the targets."""

    def __init__(self, config: BufferConfig = BufferConfig()):
        self.cfg = config
        self._candidates = np.zeros((0, 4), np.float32)
        self._hits = np.zeros(0, np.int64)
        self._frames = np.zeros(0, np.int64)
        self._misses: dict[int, int] = {}
        self._seen: set[int] = set()   # targets a window found since the last detection round

    def seen(self, track_id: int) -> None:
        """A window around ``track_id`` found it: the next detection round does not count it missed."""
        self._seen.add(track_id)
        self._misses[track_id] = 0

    def provisional(self, track_id: int) -> None:
        """A target started from one detection, without confirmation (after a jump): the next
        detection round that misses it ends it, as it would have dropped a candidate."""
        self._misses[track_id] = self.cfg.max_misses - 1

    def step(self, detections: np.ndarray, scores: np.ndarray, tracks: dict[int, np.ndarray],
             frame_index: int = 0, vouch=None, allow: np.ndarray | None = None) -> BufferDecision:
        """One detection round: ``detections`` (N, 4) computed on frame ``frame_index``,
        ``tracks`` the targets' boxes on that same frame (id -> (4,)). A new target comes with
        the candidate box that it confirmed and that box's frame (its motion so far).
        ``vouch(box, hits) -> bool``, when given, lets a candidate with fewer than
        ``confirm_hits`` hits enter now (a lost target seen again where it was heading).
        ``allow`` (targets in ``tracks``' order, detections) bool: pairs that may match (a held
        dark head is not corrected by its lit neighbour's box); all when None."""
        c = self.cfg
        scores = np.asarray(scores, np.float32).reshape(-1)
        keep = np.nonzero(scores >= c.min_score)[0]
        dets = np.asarray(detections, np.float32).reshape(-1, 4)[keep]
        out = BufferDecision()
        ids = list(tracks)
        track_boxes = np.asarray([tracks[t] for t in ids], np.float32).reshape(-1, 4)
        # 1. detections near a target correct it
        confirmed = set()
        allowed = None if allow is None else np.asarray(allow, bool).reshape(len(ids), -1)[:, keep]
        pairs = _match(track_boxes, dets, c.match_distance, allowed)
        matched_dets = {di for _, di in pairs}
        for ti, di in pairs:
            if c.second_box <= 1:
                # the detections that share most of a box with it are the same light's: the
                # higher-scored corrects the target, none of the others starts a new one
                same = [dj for dj in _sharing(dets, di, c.second_box) if dj not in matched_dets
                        and (allowed is None or allowed[ti, dj])]
                matched_dets.update(same)
                di = max([di] + same, key=lambda d: (float(scores[keep[d]]), d == di))
            out.corrections.append((ids[ti], int(keep[di])))
            confirmed.add(ids[ti])
            self._misses[ids[ti]] = 0
        # 2. targets no detection confirmed: count a miss, leave after max_misses
        for t in ids:
            if t not in confirmed and t not in self._seen:
                self._misses[t] = self._misses.get(t, 0) + 1
                if self._misses[t] >= c.max_misses:
                    out.gone.append(t)
                    self._misses.pop(t)
        for t in list(self._misses):
            if t not in tracks:
                self._misses.pop(t)
        self._seen.clear()
        # 3. the rest are candidates: confirmed by the previous round's candidates, or new ones
        rest = [di for di in range(len(dets)) if di not in matched_dets]
        rest_boxes = dets[rest]
        hits = np.ones(len(rest), np.int64)
        prev = {}
        for ci, ri in _match(self._candidates, rest_boxes, c.match_distance):
            hits[ri] = self._hits[ci] + 1
            prev[ri] = (self._candidates[ci].copy(), int(self._frames[ci]))
        enter = hits >= c.confirm_hits
        early = set()
        if vouch is not None:
            for i in np.nonzero(~enter)[0]:
                if vouch(rest_boxes[i], int(hits[i])):
                    enter[i] = True
                    early.add(int(i))
        for i in np.nonzero(enter)[0]:
            if int(i) in early:
                out.vouched.append(int(keep[rest[i]]))
            out.new.append(int(keep[rest[i]]))
            out.new_from.append(prev.get(int(i), (rest_boxes[i].copy(), frame_index)))
        self._candidates = rest_boxes[~enter]
        self._hits = hits[~enter]
        self._frames = np.full(len(self._candidates), frame_index, np.int64)
        return out

    def candidates(self) -> tuple[np.ndarray, list[int]]:
        """The candidates waiting for confirmation: boxes (K, 4) and the frame each was found on."""
        return self._candidates.copy(), [int(f) for f in self._frames]

    def promote(self, indices: list[int]) -> None:
        """Candidates confirmed outside a detection round (by a window on a later frame): they
        leave the candidate list, since they are targets now."""
        keep = np.setdiff1d(np.arange(len(self._candidates)), np.asarray(indices, np.int64))
        self._candidates, self._hits, self._frames = self._candidates[keep], self._hits[keep], self._frames[keep]

    def reset(self) -> None:
        """Forget every candidate and miss count (the scene changed: nothing carries over)."""
        self._candidates = np.zeros((0, 4), np.float32)
        self._hits = np.zeros(0, np.int64)
        self._frames = np.zeros(0, np.int64)
        self._misses.clear()
        self._seen.clear()

    def misses(self, track_id: int) -> int:
        """Detection rounds in a row that have not found ``track_id`` (0: the last one did)."""
        return self._misses.get(track_id, 0)

    def forget(self, track_id: int) -> None:
        self._misses.pop(track_id, None)
        self._seen.discard(track_id)
