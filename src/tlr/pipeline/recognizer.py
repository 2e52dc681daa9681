"""The per-frame logic, owned by the tracking thread: propagate targets, reconcile stamped
detections through the inter-frame buffer, correct and add targets, tell colour and state.

    rec = Recognizer(config)
    rec.track(i, frame)                       # 1. every target into frame i
    rec.apply_detection(k, dets, i, frame)    # 2. detections computed on frame k <= i
    rec.refine(i, frame)                      # 3. windows around the targets not just detected
    lights = rec.output(i, t, frame)          # 4. Detections with ids, states, confidences

A frame that cannot be tracked from the previous processed one (a cut in the video, a camera
that restarted, frames a second apart, a gap in the time stamps: a *jump*,
``tlr.pipeline.scene_cut``) starts a new scene: every target and candidate ends, detections
computed before it are ignored, and the first detection on or after it starts a target for each
of its boxes at once, *unconfirmed* (``data["confirmed"]`` False) until a later detection or window
finds it again: on sparse frames the recogniser reports what its detector sees, never less.

A lit target whose lamps go dark (a flashing cycle's dark phase, a head between colours) is
often not detected; where the buffer would end it, or (a flashing light, 10 px and more) as soon
as its box reads dark, it is *held* while the head is still there (``dark_hold``): pinned where it
was by its grey look, moving on at its last motion, reported with the state its dark lamps show
(OFF, or flashing), for at most ``dark_hold.max_s``; a box beside it (a lit neighbour) does not
move it. A target that does end is *lost, not forgotten* (``lost``): a new target matching it resumes its id and history. Held and
lost targets, which nothing sees, are carried each frame where the camera's turn takes the scene
(``camera_motion``); a lost one also heads on at its own motion beyond the camera's.

Two targets on one light (a window re-centred one onto its neighbour's light, or a late
detection started a second one) are merged before the output: of two targets overlapping at
IoU >= ``duplicate_iou``, the less confident one ends.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from tlr.boxes import centre_distance, iou_matrix, xyxy_to_cxcywh
from tlr.config import validate_tree
from tlr.errors import TlrError
from tlr.pipeline import camera_motion
from tlr.pipeline.config import PipelineConfig
from tlr.pipeline.scene_cut import SceneCutDetector
from tlr.recognition.buffer import InterFrameBuffer
from tlr.recognition.colour import light_colour
from tlr.recognition.mser import mser_correct
from tlr.recognition.state import LightStateFilter
from tlr.tracking.tracker import MultiTracker
from tlr.types import Detections, LightState

HISTORY_FRAMES = 120


@dataclass
class Target:
    """What the recogniser keeps of one tracked light besides its particle filter (the tracker's):
    its temporal state, the detector's and the classifier's last class probabilities, the frame
    its track started and the frame a detection or window last corrected it."""

    filter: LightStateFilter
    first_frame: int
    corrected: int
    first_t: float = 0.0           # when its track started (a resumed target: the lost one's), seconds
    det_probs: np.ndarray | None = None
    clf_probs: np.ndarray | None = None
    clf_red_yellow: float | None = None   # the classifier's share of red+amber in its red (5-class model)
    confirmed: bool = True         # False: started from one detection after a jump, not found again yet
    from_jump: bool = False        # started so: until confirmed, its state is that frame's reading
    held: "Hold | None" = None     # its lamps went dark: held where it was (dark_hold)
    lit_t: float | None = None     # when it was last reported lit (red, yellow, green, red+yellow)
    hits: int = 1                  # detections (and windows) that found it: its start, then each correction
    brightness: float | None = None   # the brightest its lamps looked (``_brightness``) where detections found it
    look: np.ndarray | None = None     # its grey look (``_look``) where a detection or window last found it


@dataclass
class Hold:
    """A dark target held since ``t`` seconds, now at ``box``; ``look``: the grey dark head with a
    quarter of its size around it when the hold began (what each frame is matched against)."""

    t: float
    box: np.ndarray
    look: np.ndarray
    dark: float = 0.0   # the brightest pixel around it (``_margin_box``) when the hold began
    early: bool = False  # begun as its lamps went dark (``dark_hold.when_dark``), not when the buffer would end it


@dataclass
class LostTarget:
    """A target the buffer ended at ``t`` seconds: its last box, carried by the camera's motion to
    the current frame, its own motion beyond the camera's (pixels a frame) since frame ``index``,
    its texture (LBP histograms) and its state filter."""

    box: np.ndarray
    velocity: np.ndarray
    index: int
    t: float
    texture: np.ndarray | None
    filter: LightStateFilter
    first_frame: int
    hits: int = 1
    first_t: float = 0.0
    look: np.ndarray | None = None


class Recognizer:
    """``roi_detector(frame, boxes, size=, context=, score_threshold=, zoom=[, small_size=, verify=]) -> list[Detections]``
    (``DetectorRuntime.detect_rois``) enables ``refine``; without it ``refine`` does nothing.
    ``classifier(frame, boxes) -> (N, 4)`` probabilities (``StateClassifier``), when given, reads
    every seen light's crop on every ``classifier.every``-th output frame (one batch a frame)."""

    def __init__(self, config: PipelineConfig, roi_detector=None, live: bool = False, classifier=None):
        self.cfg = config
        self.roi_detector = roi_detector if config.roi.enabled else None
        self.classifier = classifier
        validate_tree(config)   # a config built in code is checked as a loaded one is
        mode = config.roi.confirm_candidates
        self._window_confirms = mode == "always" or (mode == "live" and live)
        self._fresh: set[int] = set()   # targets a detection of this very frame corrected or started
        self.tracker = MultiTracker(config=config.tracking, seed=config.seed)
        self.buffer = InterFrameBuffer(config.buffer)
        self.targets: dict[int, Target] = {}   # per target: its state filter, readings, age, last correction
        self.history: OrderedDict[int, dict[int, np.ndarray]] = OrderedDict()   # frame -> {id: box}
        self.current: Detections = Detections.empty()
        self.frame_index = -1
        self._scene_cut = SceneCutDetector(config.scene_cut)
        self._camera = camera_motion.CameraMotion(config.camera_motion)
        self.motions: OrderedDict[int, np.ndarray] = OrderedDict()   # frame -> camera motion from the frame before
        self.scene_start = 0                    # first frame of the current scene
        self.scene_cuts = 0
        self.jump_frames: list[int] = []        # frames a jump started a new scene on (cuts included)
        self._after_jump = False                # the next detection starts its boxes unconfirmed
        self.lost: OrderedDict[int, LostTarget] = OrderedDict()   # ended by the buffer, may resume
        self.resumed = 0                        # targets resumed from the lost memory so far
        self._t = 0.0                           # the current frame's time, seconds
        self._held_colour = dataclasses.replace(config.colour, hue_weight=1.0, detector_weight=0.0)

    def track(self, index: int, frame: np.ndarray, t: float | None = None,
              continuity: tuple[bool, bool] | None = None) -> None:
        """Step 1: propagate every target into frame ``index`` at ``t`` seconds (after a jump: end
        them all). ``continuity``: (cut, jump) against the previous frame when the caller measured
        it (the reading thread does, to schedule a detection on a jump); else measured here."""
        self._t = index / 30.0 if t is None else float(t)
        cut, jump = self._scene_cut(frame, t) if continuity is None else continuity
        self._forget_lost(everything=jump)
        if jump:   # never on the first frame
            self.scene_start = index
            self.scene_cuts += int(cut)
            self.jump_frames.append(index)
            self._after_jump = True
            for tid in list(self.tracker.ids):
                self._drop(tid)
            self.buffer.reset()
            self.history.clear()
            self.motions.clear()
            self._camera.reset()
        m = self._camera(frame, active=bool(self.targets) or bool(self.lost))
        self.motions[index] = m
        while len(self.motions) > HISTORY_FRAMES:
            self.motions.popitem(last=False)
        for lost in self.lost.values():   # carried where the camera's motion takes them
            lost.box = camera_motion.apply(m, lost.box)
        for target in self.targets.values():
            if target.held is not None:
                target.held.box = camera_motion.apply(m, target.held.box)
        self.current = self.tracker.update(frame)
        self.frame_index = index
        self._fresh = set()
        if self.cfg.dark_hold.when_dark:
            for tid, box in zip(self.current.track_id, self.current.xyxy):
                target = self.targets[int(tid)]
                if target.held is not None or not target.filter.flashing or target.brightness is None \
                        or not self._tall_enough(box):
                    continue
                # dark where the tracker has it now too, and darker than its lamps were (a lit
                # light the car approaches leaves the box a detection last put it in, and is
                # followed by the tracker; the colour cue alone reads some lit lamps dark)
                at = self._clip(box, frame)
                if target.brightness - _brightness(frame, at) >= self.cfg.dark_hold.min_darkening \
                        and self._reads_dark(frame, at) and self._hold(int(tid), index, frame):
                    target.held.early = True
        if self._pin_held(index, frame):
            self.current = self.tracker.boxes()
        self._remember(index)

    def _remember(self, index: int) -> None:
        self.history[index] = {int(t): b.copy() for t, b in zip(self.current.track_id, self.current.xyxy)}
        while len(self.history) > HISTORY_FRAMES:
            self.history.popitem(last=False)

    def _carry(self, box: np.ndarray, since: int, until: int | None = None) -> np.ndarray:
        """``box`` as it was on frame ``since``, carried by the camera's motion to frame ``until``
        (the current frame)."""
        until = self.frame_index if until is None else until
        for k, m in self.motions.items():
            if since < k <= until:
                box = camera_motion.apply(m, box)
        return np.asarray(box, np.float32)

    def apply_detection(self, det_index: int, dets: Detections, index: int, frame: np.ndarray,
                        det_frame: np.ndarray | None = None) -> None:
        """Step 2: a detection computed on frame ``det_index`` reaches frame ``index``. Targets are
        compared where they were on ``det_index``; corrections are moved by each target's motion
        since then. ``det_frame`` (the pixels of frame ``det_index``, when it is older than
        ``frame``) is where appearance is read from: a new target's template and a correction's
        features come from the frame its box was found on. A new target starts moving at the
        velocity between the candidate box it confirmed and its box, extrapolated to ``index``."""
        if det_index > index:
            raise TlrError(f"detection of frame {det_index} applied at earlier frame {index}")
        if det_index < self.scene_start:   # computed on the scene before a cut
            return
        if self._after_jump:   # nothing to confirm against: every box of this detection is reported
            self._start_unconfirmed(det_index, dets, index, frame, det_frame)
            return
        # the targets where they were on the detection's frame (or the last processed frame
        # before it, when live mode dropped that frame)
        earlier = [k for k in self.history if k <= det_index]
        then = self.history[earlier[-1]] if earlier else self.history.get(index, {})
        alive = set(self.tracker.ids)  # an earlier detection of this round may have ended some
        then = {t: b for t, b in then.items() if t in alive}
        now = self.history.get(index, {})
        late = det_frame is not None and det_index < index and det_frame.shape == frame.shape
        seen = det_frame if late else frame
        vouch = None
        if self.cfg.lost.enabled and self.lost:   # a lost light seen again resumes after lost.resume_hits
            vouch = lambda box, hits: hits >= self.cfg.lost.resume_hits and self._resumes_alone(box, then, index)  # noqa: E731
        decision = self.buffer.step(dets.xyxy, dets.score, then, det_index, vouch=vouch,
                                    allow=self._pinned_allow(then, dets.xyxy))
        vouched = set(decision.vouched)
        probs = dets.data.get("class_probs")
        for tid, di in decision.corrections:
            if det_index == index:
                self._fresh.add(tid)
            if self._still_dark(tid, seen, self._clip(dets.xyxy[di], seen)):   # found dark where it is held: confirmed, not moved
                self.targets[tid].hits += 1
                self.targets[tid].held.t = self._t
                continue
            self.targets[tid].corrected, self.targets[tid].confirmed = det_index, True
            self.targets[tid].held = None
            self.targets[tid].hits += 1
            self._note_found(tid, seen, dets.xyxy[di])
            box = dets.xyxy[di].copy()
            if tid in now and tid in then:
                shift = xyxy_to_cxcywh(now[tid][None])[0, :2] - xyxy_to_cxcywh(then[tid][None])[0, :2]
                box += np.array([shift[0], shift[1], shift[0], shift[1]], np.float32)
            at, found = self._clip(box, frame), self._clip(dets.xyxy[di], seen)
            if _usable(at) and _usable(found):  # a box moved (or clipped) out of the frame corrects nothing
                if late:
                    self.tracker.correct(tid, seen, found, at=at)
                else:
                    self.tracker.correct(tid, frame, at)
            if probs is not None:
                self.targets[tid].det_probs = probs[di]
        for tid in decision.gone:
            if not self._hold(tid, index, frame):
                self._drop(tid, lost=True)
        for di, (prev_box, prev_frame) in zip(decision.new, decision.new_from):
            box = dets.xyxy[di]
            if self.cfg.mser.enabled:
                box = mser_correct(seen, box, self.cfg.mser)
            box = self._clip(box, seen)
            if self._too_small(box):
                continue
            v = np.zeros(2, np.float32)
            if 0 <= prev_frame < det_index:
                v = (xyxy_to_cxcywh(box[None])[0, :2] - xyxy_to_cxcywh(prev_box[None])[0, :2]) / (det_index - prev_frame)
            at = self._clip(box + np.tile(v * (index - det_index), 2), frame)
            if not _usable(at):
                continue
            resumed = self.resumed
            tid = self._start(seen, box, at, v, None if probs is None else probs[di], index)
            if di in vouched and self.resumed == resumed:   # vouched for, but its texture is another's
                self.targets[tid].confirmed = False
                self.buffer.provisional(tid)
            if det_index == index:
                self._fresh.add(tid)
        self.current = self.tracker.boxes()
        self._remember(index)

    def refine(self, index: int, frame: np.ndarray, budget: int | None = None) -> None:
        """Step 3: the detector on a window around each target that no detection of this frame
        touched (at most ``roi.max_targets``, or ``budget`` windows when given: those corrected
        longest ago first, then the most confident); the nearest box within ``roi.max_shift`` of
        the target's heights re-centres it (and, with ``roi.update_classes``, renews its class
        probabilities)."""
        if self.roi_detector is None:
            return
        rc = self.cfg.roi
        limit = rc.max_targets if budget is None else min(budget, rc.max_targets)
        if limit <= 0:
            return
        cur = self.tracker.boxes()
        if budget is None:
            order = np.argsort(-cur.score, kind="stable")
        else:   # the stalest first, then the most confident
            last = np.array([self.targets[int(t)].corrected for t in cur.track_id], np.int64)
            order = np.lexsort((-cur.score, last))
        todo = [k for k in order if int(cur.track_id[k]) not in self._fresh][:limit]
        cands, cand_frames = self.buffer.candidates() if self._window_confirms else (np.zeros((0, 4), np.float32), [])
        later = [c for c in range(len(cands)) if cand_frames[c] < index][:limit]
        if not todo and not later:
            return
        boxes = np.concatenate([cur.xyxy[todo].reshape(-1, 4), cands[later].reshape(-1, 4)]).astype(np.float32)
        extra = {"small_size": rc.small_size} if rc.small_size else {}
        if rc.verify:
            extra["verify"] = True
        found = self.roi_detector(frame, boxes, size=rc.size, context=rc.context, score_threshold=rc.score_threshold,
                                  zoom=rc.zoom, **extra)
        before = {int(cur.track_id[k]): self.targets[int(cur.track_id[k])] for k in todo}
        self._confirm_candidates(index, frame, cands, cand_frames, later, found[len(todo):])
        for k, d in zip(todo, found[: len(todo)]):
            # a candidate confirmed just now may have taken over a held target (and its id)
            if len(d) == 0 or self.targets.get(int(cur.track_id[k])) is not before[int(cur.track_id[k])]:
                continue
            # the nearest box within max_shift heights: an overlap test would reject a tiny
            # light's box that the tracker let drift by a pixel or two
            dist = centre_distance(cur.xyxy[k][None], d.xyxy)[0]
            h = np.maximum(np.maximum(d.xyxy[:, 3] - d.xyxy[:, 1], cur.xyxy[k][3] - cur.xyxy[k][1]), 2.0)
            j = int(np.argmin(dist / h))
            if dist[j] > rc.max_shift * h[j]:
                continue
            tid = int(cur.track_id[k])
            if not self._near_hold(tid, d.xyxy[j]) or not self._window_may_move(tid, cur.xyxy[k], d.xyxy[j]):
                continue
            box = self._clip(d.xyxy[j], frame)
            if not _usable(box):
                continue
            if self._still_dark(tid, frame, box):   # its grey look pins it better than a box on a dark head
                if rc.keeps_alive:
                    self.buffer.seen(tid)
                continue
            self.tracker.correct(tid, frame, box, update_template=rc.update_template)
            self.targets[tid].corrected, self.targets[tid].confirmed = index, True
            self.targets[tid].held = None
            self.targets[tid].hits += 1
            self._note_found(tid, frame, box)
            if rc.keeps_alive:
                self.buffer.seen(tid)
            probs = d.data.get("class_probs")
            if rc.update_classes and probs is not None and float(probs[j].max()) >= rc.class_min_prob:
                self.targets[tid].det_probs = probs[j]
        self.current = self.tracker.boxes()
        self._remember(index)

    def _confirm_candidates(self, index: int, frame: np.ndarray, cands: np.ndarray, cand_frames, which: list[int],
                            found: list[Detections]) -> None:
        """A candidate that a window finds again on a later frame enters tracking now, with the
        window's box, instead of waiting for the next full-frame detection."""
        confirmed = []
        for c, d in zip(which, found):
            if len(d) == 0:
                continue
            dist = centre_distance(cands[c][None], d.xyxy)[0]
            h = max(float(cands[c][3] - cands[c][1]), 2.0)
            near = np.nonzero(dist <= self.cfg.buffer.match_distance * h)[0]
            if len(near) == 0:
                continue
            j = int(near[np.argmax(d.score[near])])
            box = self._clip(d.xyxy[j], frame)
            if self._too_small(box) or not _usable(box):
                continue
            v = (xyxy_to_cxcywh(box[None])[0, :2] - xyxy_to_cxcywh(cands[c][None])[0, :2]) / (index - cand_frames[c])
            probs = d.data.get("class_probs")
            self._start(frame, box, box, v, None if probs is None else probs[j], index)
            confirmed.append(c)
        self.buffer.promote(confirmed)

    def _start_unconfirmed(self, det_index: int, dets: Detections, index: int, frame: np.ndarray,
                           det_frame: np.ndarray | None) -> None:
        """The first detection after a jump: a target for each box (large enough), unconfirmed;
        the buffer ends one that the next detection round misses."""
        self._after_jump = False
        seen = det_frame if det_frame is not None and det_frame.shape == frame.shape else frame
        probs = dets.data.get("class_probs")
        keep = np.nonzero(np.asarray(dets.score) >= self.cfg.buffer.min_score)[0]
        for di in keep:
            box = self._clip(dets.xyxy[di], seen)
            if self._too_small(box) or not _usable(box):
                continue
            tid = self._start(seen, box, box, np.zeros(2, np.float32), None if probs is None else probs[di], index)
            self.targets[tid].confirmed = False
            self.targets[tid].from_jump = True
            self.buffer.provisional(tid)
            if det_index == index:
                self._fresh.add(tid)
        self.current = self.tracker.boxes()
        self._remember(index)

    def _too_small(self, box: np.ndarray) -> bool:
        """Too small (or empty) to start a target on."""
        w, h = box[2] - box[0], box[3] - box[1]
        return bool(max(w, h) < self.cfg.tracking.min_box_px or w <= 0 or h <= 0)

    def _release_held_near(self, box: np.ndarray, frame: np.ndarray) -> None:
        """A new target starts near a held one (the lamp lit again where the held box lagged
        behind it): the held one ends into the lost memory, so that the new one resumes it; not
        while it is still seen dark where it is held and the new box is away from there."""
        lc = self.cfg.lost
        c = xyxy_to_cxcywh(np.asarray(box, np.float32)[None])[0]
        for tid in [t for t, tg in self.targets.items() if tg.held is not None]:
            if not self._near_hold(tid, box) and self._still_dark(tid, frame, self._clip(self.targets[tid].held.box, frame)):
                continue   # still seen dark where it is held: the new light is its neighbour
            p = xyxy_to_cxcywh(self.targets[tid].held.box[None])[0]
            h = max(float(c[3]), float(p[3]), 2.0)
            ratio = max(c[3], 1e-3) / max(p[3], 1e-3)
            if float(np.linalg.norm(c[:2] - p[:2])) <= lc.match_distance * h and \
                    1 / lc.max_size_ratio <= ratio <= lc.max_size_ratio:
                self._drop(tid, lost=True)
                self.buffer.forget(tid)

    def _start(self, seen: np.ndarray, box: np.ndarray, at: np.ndarray, v: np.ndarray, probs, index: int) -> int:
        self._release_held_near(at, seen)
        tid = self.tracker.add(seen, box, at=at, velocity=(float(v[0]), float(v[1])))
        old = self._match_lost(tid, at, index, seen)
        if old is not None:   # a lost target seen again: its id, history and flashing evidence
            lost = self.lost.pop(old)
            self.tracker.remove(tid)
            tid = self.tracker.add(seen, box, track_id=old, at=at, velocity=(float(v[0]), float(v[1])))
            lost.filter.note_dark(lost.t, self._t - 1e-3)
            self.targets[tid] = Target(filter=lost.filter, first_frame=lost.first_frame, corrected=index,
                                       hits=lost.hits + 1, first_t=lost.first_t)
            self.resumed += 1
        else:
            self.targets[tid] = Target(filter=LightStateFilter(self.cfg.state), first_frame=index, corrected=index,
                                       first_t=self._t)
        if probs is not None:
            self.targets[tid].det_probs = probs
        self._note_found(tid, seen, box)
        return tid

    # -- a target outlives its lamps -------------------------------------------------------
    def _last_corrected(self, tid: int) -> tuple[np.ndarray, np.ndarray, int] | None:
        """Where a detection last put ``tid`` (between detections, a tracker on a light that went
        dark drifts), carried by the camera's motion to the current frame; its own motion then,
        beyond the camera's (pixels a frame, over up to 5 frames: a light the car approaches
        drifts out from the centre); and that frame."""
        last = self.targets[tid].corrected
        frames = [k for k in self.history if tid in self.history[k] and k <= last] or \
            [k for k in self.history if tid in self.history[k]]
        if not frames:
            return None
        v = np.zeros(2, np.float32)
        if len(frames) >= 2:
            a, b = frames[max(0, len(frames) - 6)], frames[-1]
            if b > a:
                moved = self._carry(self.history[a][tid], a, b)
                v = (xyxy_to_cxcywh(self.history[b][tid][None])[0, :2] - xyxy_to_cxcywh(moved[None])[0, :2]) / (b - a)
        at = frames[-1]
        return self._carry(self.history[at][tid], at), v.astype(np.float32), at

    def _dark_head_at(self, tid: int, box: np.ndarray, frame: np.ndarray) -> np.ndarray | None:
        """The grey look (``_look``) of a dark head at ``box``: in the frame, its lamps dark, a
        housing against its surround (contrast), its texture like the target's template (lights
        tall enough); else None."""
        dc = self.cfg.dark_hold
        H, W = frame.shape[:2]
        m = max(LOOK_MARGIN_PX, 0.25 * float(box[3] - box[1]))   # its surround in the frame: a light leaving it is not held
        if box[0] < m or box[1] < m or box[2] > W - m or box[3] > H - m or not _usable(box):
            return None
        if int(np.argmax(light_colour(frame, box, None, self.cfg.colour))) != 3:   # a lit lamp: not a dark head
            return None
        look = _look(frame, box)
        if look is None or float(look.std()) < dc.min_contrast:   # a plain surface where the head was
            return None
        if box[3] - box[1] >= dc.texture_min_px:
            sim = self.tracker.texture_similarity(tid, frame, box)
            if sim is not None and sim < dc.min_similarity:
                return None
        return look

    def _note_found(self, tid: int, frame: np.ndarray, box: np.ndarray) -> None:
        """A detection or window found ``tid`` at ``box``: its grey look there (for the lost memory)
        and the brightest its lamps have looked (only the dark hold reads it)."""
        if self.cfg.lost.enabled and self.cfg.lost.still_there <= 1:
            self.targets[tid].look = _look(frame, box)
        if not self.cfg.dark_hold.enabled:
            return
        b = _brightness(frame, box)
        target = self.targets[tid]
        target.brightness = b if target.brightness is None else max(target.brightness, b)

    def _hold(self, tid: int, index: int, frame: np.ndarray) -> bool:
        """The buffer would end ``tid``: hold it instead if it is a light lit until lately that is
        dark where a detection last put it (or already held, within ``dark_hold.max_s``). True
        when held."""
        dc = self.cfg.dark_hold
        target = self.targets.get(tid)
        if not dc.enabled or dc.max_s <= 0 or target is None or not target.confirmed or target.hits < dc.min_hits \
                or (target.held is None and self._t - target.first_t < dc.min_age_s):
            return False
        if target.held is None:   # lit until lately (its state may read unknown as it darkens)
            lit = target.lit_t is not None and self._t - target.lit_t <= dc.max_s
            last = self._last_corrected(tid) if lit else None
            if last is None:
                return False
            box = last[0]
            if target.brightness is None or target.brightness - _brightness(frame, box) < dc.min_darkening:
                return False   # no lamp went dark there (a false detection's track, a light still lit)
            look = self._dark_head_at(tid, box, frame)
            if look is None:
                return False
            target.held = Hold(t=self._t, box=box, look=look, dark=_peak(frame, box))
            self.tracker.correct(tid, frame, box, update_template=False)
            return True
        return self._t - target.held.t <= dc.max_s

    def _near_hold(self, tid: int, box: np.ndarray) -> bool:
        """False if ``tid`` is held since its lamps went dark (``dark_hold.when_dark``) and ``box``
        lies farther from where it is held than ``dark_hold.pinned_shift`` of its height: another
        head, not this one relit."""
        target = self.targets.get(tid)
        if target is None or target.held is None or not target.held.early:
            return True
        held = target.held.box
        h = max(float(held[3] - held[1]), 2.0)
        return float(centre_distance(held[None], np.asarray(box, np.float32)[None])[0, 0]) <= self.cfg.dark_hold.pinned_shift * h

    def _window_may_move(self, tid: int, box: np.ndarray, found: np.ndarray) -> bool:
        """A target that reads dark (OFF or UNKNOWN), at least ``dark_hold.when_dark_min_px`` tall, is
        re-centred by a window's box ``found`` only if its centre lies inside ``box`` grown by
        ``roi.dark_inside``."""
        g = self.cfg.roi.dark_inside
        if g < 0 or not self._tall_enough(box) \
                or self.targets[tid].filter.state not in (LightState.OFF, LightState.UNKNOWN):
            return True   # (a tiny light's window box lands a pixel or two off its drifted box)
        cx, cy = (found[0] + found[2]) / 2, (found[1] + found[3]) / 2
        w, h = box[2] - box[0], box[3] - box[1]
        return bool(box[0] - g * w <= cx <= box[2] + g * w and box[1] - g * h <= cy <= box[3] + g * h)

    def _tall_enough(self, box: np.ndarray) -> bool:
        """A head tall enough (``dark_hold.when_dark_min_px``) for ``dark_hold.when_dark`` and
        ``roi.dark_inside``."""
        return float(box[3] - box[1]) >= self.cfg.dark_hold.when_dark_min_px

    def _still_dark(self, tid: int, frame: np.ndarray, box: np.ndarray) -> bool:
        """``tid`` is held since its lamps went dark (``dark_hold.when_dark``) and ``box`` on
        ``frame`` shows no lit lamp: a box there confirms it but does not move it (the detector
        boxes a dark head beside a lit one loosely, and a window's box walks it onto the
        neighbour). A box that shows a lit lamp ends the hold as before."""
        target = self.targets.get(tid)
        if not (target is not None and target.held is not None and target.held.early):
            return False
        return self._reads_dark(frame, box)

    def _reads_dark(self, frame: np.ndarray, box: np.ndarray) -> bool:
        """``box`` on ``frame`` shows no lit lamp (the colour cue reads it dark)."""
        return _usable(box) and int(np.argmax(light_colour(frame, box, None, self.cfg.colour))) == 3

    def _pinned_allow(self, tracks: dict[int, np.ndarray], boxes: np.ndarray) -> np.ndarray | None:
        """For the buffer: (targets, detections) pairs that may match, False where a target held
        since its lamps went dark would be corrected by a box away from its hold (``_near_hold``);
        None when no such target is there."""
        ids = list(tracks)
        held = [self.targets[t].held for t in ids if t in self.targets]
        if not len(boxes) or not any(h is not None and h.early for h in held):
            return None
        return np.array([[self._near_hold(t, b) for b in boxes] for t in ids], bool).reshape(len(ids), len(boxes))

    def _pin_held(self, index: int, frame: np.ndarray) -> bool:
        """Each frame: a held target is found again by matching its grey look near where it was
        (the particle filter, which follows colour too, drifts off a dark head), or ends, into the
        lost memory, once its time is up or nothing there matches its look. True if any was held."""
        dc = self.cfg.dark_hold
        held = [tid for tid, tg in self.targets.items() if tg.held is not None]
        for tid in held:
            hold = self.targets[tid].held
            box = None if self._t - hold.t > dc.max_s else _match_look(frame, hold.box, hold.look, dc.min_correlation)
            far = box is not None and float(centre_distance(box[None], hold.box[None])[0, 0]) > dc.relit_shift * max(
                float(hold.box[3] - hold.box[1]), 1.0)
            if (box is None or far) and self._t - hold.t <= dc.max_s and _usable(self._clip(hold.box, frame)):
                if _peak(frame, hold.box) - hold.dark >= dc.min_darkening:
                    # its lamp lit again (the dark look no longer matches, or matches only farther off, on a
                    # dark neighbour): it stays for the detector
                    box = hold.box
            if box is None and hold.early and self._t - hold.t <= dc.max_s:
                self.targets[tid].held = None   # not the dark head it looked like: the tracker follows it again
            elif box is None:
                self._drop(tid, lost=True)
                self.buffer.forget(tid)
            else:
                hold.box = box
                self.tracker.correct(tid, frame, box, update_template=False)
        return bool(held)

    # -- lost, not forgotten ---------------------------------------------------------------
    def _remember_lost(self, tid: int) -> None:
        """Keep an ending target: where it was and was heading, its texture, its state filter."""
        lc = self.cfg.lost
        if not lc.enabled or lc.max_targets == 0 or tid not in self.targets:
            return
        last = self._last_corrected(tid)
        if last is None:
            return
        box, v, at = last   # carried to this frame (from here on, each frame by ``track``)
        self.lost[tid] = LostTarget(box=box, velocity=v, index=at,
                                    t=self._t, texture=self.tracker.template(tid).lbp,
                                    filter=self.targets[tid].filter, first_frame=self.targets[tid].first_frame,
                                    first_t=self.targets[tid].first_t,
                                    hits=self.targets[tid].hits, look=self.targets[tid].look)
        while len(self.lost) > lc.max_targets:
            self.lost.popitem(last=False)

    def _forget_lost(self, everything: bool = False) -> None:
        if everything:
            self.lost.clear()
            return
        for tid in [t for t, lost in self.lost.items() if self._t - lost.t > self.cfg.lost.max_age_s]:
            del self.lost[tid]

    def _match_lost(self, tid: int, box: np.ndarray, index: int, frame: np.ndarray) -> int | None:
        """The lost target the new target ``tid`` at ``box`` is, if any: the nearest to where it was
        heading, within ``lost.match_distance`` heights, of a similar height and texture, and not
        still to be seen where it was (``_still_there``, on ``frame``)."""
        lc = self.cfg.lost
        if not lc.enabled or not self.lost:
            return None
        texture = self.tracker.template(tid).lbp
        for old, d, h in self._lost_near(box, index):   # the nearest first
            lost = self.lost[old]
            if self._still_there(lost, box, frame):
                continue
            if texture is not None and lost.texture is not None and h >= lc.texture_min_px:
                sim = float(np.sqrt(texture * lost.texture).sum() / np.sqrt(texture.sum() * lost.texture.sum() + 1e-12))
                if sim < lc.min_similarity:
                    continue
            return old
        return None

    def _still_there(self, lost: LostTarget, box: np.ndarray, frame: np.ndarray) -> bool:
        """Whether the lost light's own head (at least ``2 * LOOK_MARGIN_PX`` tall) is still to be seen
        where it was, away from ``box``: its grey look matches there at ``lost.still_there`` or better
        (``_match_look``) more than a height from the new box. Then the new box is another light (a
        neighbour lit before it was found), not this one come back."""
        lc = self.cfg.lost
        # a head under twice the look's least margin is less than half of its look: the surround
        # would decide the match (a 5 px light's look is 14 px of whatever is behind it)
        if lc.still_there > 1 or lost.look is None or float(lost.box[3] - lost.box[1]) < 2 * LOOK_MARGIN_PX:
            return False
        found = _match_look(frame, lost.box, lost.look, lc.still_there)
        if found is None:
            return False
        c = xyxy_to_cxcywh(np.asarray(box, np.float32)[None])[0]
        p = xyxy_to_cxcywh(found[None])[0]
        return float(np.linalg.norm(c[:2] - p[:2])) > max(float(c[3]), float(p[3]), 2.0)

    def _resumes_alone(self, box: np.ndarray, live: dict[int, np.ndarray], index: int) -> bool:
        """Whether a candidate at ``box`` may resume a lost target before ``buffer.confirm_hits``:
        exactly one lost target could be it, within ``lost.resume_distance`` heights of where it was
        or was heading, and no live target (``live``: id -> box) lies within ``lost.match_distance``
        heights (heads side by side: one detection does not say which)."""
        near = self._lost_near(box, index)
        if len(near) != 1 or near[0][1] > self.cfg.lost.resume_distance:
            return False
        c = xyxy_to_cxcywh(np.asarray(box, np.float32)[None])[0]
        for other in live.values():
            p = xyxy_to_cxcywh(np.asarray(other, np.float32)[None])[0]
            if float(np.linalg.norm(c[:2] - p[:2])) <= self.cfg.lost.match_distance * max(float(c[3]), float(p[3]), 2.0):
                return False
        return True

    def _lost_near(self, box: np.ndarray, index: int) -> list[tuple[int, float, float]]:
        """The lost targets ``box`` could be by place and size, the nearest first: (id, distance
        in heights, the smaller height)."""
        lc = self.cfg.lost
        c = xyxy_to_cxcywh(np.asarray(box, np.float32)[None])[0]
        near = []
        for old, lost in self.lost.items():
            p = xyxy_to_cxcywh(lost.box[None])[0]
            h = max(float(c[3]), float(p[3]), 2.0)
            ratio = max(c[3], 1e-3) / max(p[3], 1e-3)
            if not 1 / lc.max_size_ratio <= ratio <= lc.max_size_ratio:
                continue
            # where it was heading, or where it was (a second of extrapolation can overshoot); with
            # the camera's motion, both carried by it, the heading its own motion alone
            ahead = p[:2] + lost.velocity * (index - lost.index)
            d = min(float(np.linalg.norm(c[:2] - ahead)), float(np.linalg.norm(c[:2] - p[:2]))) / h
            if d <= lc.match_distance:
                near.append((old, d, float(min(c[3], p[3]))))
        return sorted(near, key=lambda x: x[1])

    @staticmethod
    def _clip(box: np.ndarray, frame: np.ndarray) -> np.ndarray:
        H, W = frame.shape[:2]
        b = np.asarray(box, np.float32).copy()
        b[[0, 2]] = b[[0, 2]].clip(0, W)
        b[[1, 3]] = b[[1, 3]].clip(0, H)
        return b

    def _merge_duplicates(self) -> None:
        th = self.cfg.duplicate_iou
        cur = self.tracker.boxes()
        if len(cur) < 2 or not 0 < th <= 1:
            return
        ious = iou_matrix(cur.xyxy, cur.xyxy)
        ended: set[int] = set()
        for a in np.argsort(-cur.score, kind="stable"):   # the most confident first: it stays
            if int(cur.track_id[a]) in ended:
                continue
            for b in np.nonzero(ious[a] >= th)[0]:
                if b != a and int(cur.track_id[b]) not in ended:
                    ended.add(int(cur.track_id[b]))
        for tid in ended:
            self._drop(tid)

    def _drop(self, tid: int, lost: bool = False) -> None:
        """End a target; ``lost``: the buffer ended it (remembered, may resume)."""
        if lost:
            self._remember_lost(tid)
        self.tracker.remove(tid)
        self.targets.pop(tid, None)

    def output(self, index: int, t: float, frame: np.ndarray) -> Detections:
        """Step 4: colour and temporal state of every target on frame ``index`` (duplicates
        merged first)."""
        self._merge_duplicates()
        cur = self.tracker.boxes()
        if len(cur) == 0:
            return Detections(np.zeros((0, 4), np.float32), data={"age": np.zeros(0, np.int64),
                                                                  "confirmed": np.zeros(0, bool)})
        states, flashing, conf, ages = [], [], [], []
        seen = cur.score >= self.cfg.min_track_confidence
        if self.classifier is not None:
            every = self.cfg.classifier.every
            due = seen & np.array([(int(tid) + index) % every == 0 or self.targets[int(tid)].clf_probs is None
                                   for tid in cur.track_id], bool)
            if due.any():
                probs, ry = read_classifier(self.classifier, frame, cur.xyxy[due])
                for k, (tid, p) in enumerate(zip(cur.track_id[due], probs)):
                    self.targets[int(tid)].clf_probs = p
                    self.targets[int(tid)].clf_red_yellow = None if ry is None else float(ry[k])
        for k, (tid, box, tconf) in enumerate(zip(cur.track_id, cur.xyxy, cur.score)):
            tid = int(tid)
            target = self.targets[tid]
            if target.held is not None:
                # dark in place: an observation of what its lamps show now, read with the hue cue at
                # full weight (the hold found no lit pixel there), not an earlier detection's class
                probs = light_colour(frame, box, None, self._held_colour, target.clf_probs)
            elif self.buffer.misses(tid):
                # the last detection round missed it: its lamps as they look now (a lamp gone dark
                # would keep an earlier detection's red)
                probs = (light_colour(frame, box, None, self.cfg.colour, target.clf_probs)
                         if seen[k] else None)
            else:
                probs = (light_colour(frame, box, target.det_probs, self.cfg.colour, target.clf_probs)
                         if seen[k] else None)
            # a light reported from a jumped frame's detection alone (no track to confirm a GREEN
            # over frames: a folder of photos) shows what that frame reads, marked unconfirmed
            one_frame = target.from_jump and not target.confirmed
            st, fl, c = target.filter.update(t, probs, float(tconf),
                                             target.clf_red_yellow if probs is not None else None,
                                             green_confirm_frames=1 if one_frame else None)
            if st in (LightState.RED, LightState.YELLOW, LightState.GREEN, LightState.RED_YELLOW):
                target.lit_t = t
            states.append(int(st)); flashing.append(fl); conf.append(c)
            ages.append(index - target.first_frame)
        confirmed = np.array([self.targets[int(t)].confirmed for t in cur.track_id], bool)
        return Detections(cur.xyxy, score=np.asarray(conf, np.float32), state=np.asarray(states, np.int8),
                          track_id=cur.track_id, flashing=np.asarray(flashing, bool),
                          data={"age": np.asarray(ages, np.int64), "confirmed": confirmed})


LOOK_MARGIN_PX = 4.0   # at least this much surround in a head's look (a 6 px light's quarter is a pixel)


def _brightness(frame: np.ndarray, box: np.ndarray) -> float:
    """The brightness of the brightest pixels of ``box`` (95th percentile of max(B, G, R)): a lit
    lamp's level; 0 for an empty box."""
    H, W = frame.shape[:2]
    x1, y1 = int(max(0, np.floor(box[0]))), int(max(0, np.floor(box[1])))
    x2, y2 = int(min(W, np.ceil(box[2]))), int(min(H, np.ceil(box[3])))
    if x2 <= x1 or y2 <= y1:
        return 0.0
    return float(np.percentile(frame[y1:y2, x1:x2].max(axis=2), 95))


def _peak(frame: np.ndarray, box: np.ndarray) -> float:
    """The brightest pixel (max of B, G, R) of ``box`` and its surround (``_margin_box``)."""
    x1, y1, x2, y2 = _margin_box(box, frame.shape)
    return float(frame[y1:y2, x1:x2].max()) if x2 > x1 and y2 > y1 else 0.0


def _margin_box(box: np.ndarray, frame_shape) -> tuple[int, int, int, int]:
    """``box`` with a quarter of its height around it (at least ``LOOK_MARGIN_PX``), in whole
    pixels, clipped to the frame."""
    H, W = frame_shape[:2]
    w = h = max(float(box[3] - box[1]), 4 * LOOK_MARGIN_PX)
    return (int(max(0, np.floor(box[0] - w / 4))), int(max(0, np.floor(box[1] - h / 4))),
            int(min(W, np.ceil(box[2] + w / 4))), int(min(H, np.ceil(box[3] + h / 4))))


def _look(frame: np.ndarray, box: np.ndarray) -> np.ndarray | None:
    """The grey box with its surround (``_margin_box``: the housing against what is behind it),
    float32; None where that leaves under 3x3 pixels."""
    import cv2

    x1, y1, x2, y2 = _margin_box(box, frame.shape)
    if x2 - x1 < 3 or y2 - y1 < 3:
        return None
    return cv2.cvtColor(frame[y1:y2, x1:x2], cv2.COLOR_BGR2GRAY).astype(np.float32)


def _match_look(frame: np.ndarray, box: np.ndarray, look: np.ndarray, min_correlation: float) -> np.ndarray | None:
    """``box`` moved to where ``look`` matches best (normalised cross-correlation, OpenCV's
    ``matchTemplate``) within half a box height of where it is; None below ``min_correlation`` or
    where the head's surround reaches the frame's edge (a light leaving the frame)."""
    import cv2

    H, W = frame.shape[:2]
    m = max(float(box[3] - box[1]), 4 * LOOK_MARGIN_PX) / 4   # the look's corner as ``_margin_box`` puts it, and
    x1, y1 = int(np.floor(box[0] - m)), int(np.floor(box[1] - m))   # its size (a box moved by a fraction of a pixel
    x2, y2 = x1 + look.shape[1], y1 + look.shape[0]                 # can round to a surround a pixel wider)
    if x1 < 0 or y1 < 0 or x2 > W or y2 > H:   # its surround is leaving the frame: so is the head
        return None
    r = int(max(3, np.ceil(0.5 * (box[3] - box[1]))))
    sx1, sy1, sx2, sy2 = max(0, x1 - r), max(0, y1 - r), min(W, x2 + r), min(H, y2 + r)
    grey = cv2.cvtColor(frame[sy1:sy2, sx1:sx2], cv2.COLOR_BGR2GRAY).astype(np.float32)
    scores = cv2.matchTemplate(grey, look, cv2.TM_CCOEFF_NORMED)
    _, best, _, (bx, by) = cv2.minMaxLoc(scores)
    if not best >= min_correlation:   # NaN on a flat region counts as no match
        return None
    dx, dy = sx1 + bx - x1, sy1 + by - y1
    return (np.asarray(box, np.float32) + np.array([dx, dy, dx, dy], np.float32)).clip(0, [W, H, W, H])


def _usable(box: np.ndarray) -> bool:
    """At least a pixel wide and tall."""
    return bool(box[2] - box[0] >= 1 and box[3] - box[1] >= 1)


def read_classifier(classifier, frame: np.ndarray, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(N, 4) probabilities and the red+amber share of each red (None: the classifier has no such
    class, or is a plain ``(frame, boxes) -> (N, 4)`` callable)."""
    if hasattr(classifier, "read"):
        return classifier.read(frame, boxes)
    return classifier(frame, boxes), None


def detector_only_output(dets: Detections, frame: np.ndarray, config: PipelineConfig, classifier=None) -> Detections:
    """The baseline: detections of this frame with colour from the same cues, no tracking."""
    states = []
    probs = dets.data.get("class_probs")
    clf, ry = read_classifier(classifier, frame, dets.xyxy) if classifier is not None and len(dets) else (None, None)
    for i, box in enumerate(dets.xyxy):
        p = light_colour(frame, box, None if probs is None else probs[i], config.colour,
                         None if clf is None else clf[i])
        st = (LightState.RED, LightState.YELLOW, LightState.GREEN, LightState.OFF)[int(np.argmax(p))]
        if st is LightState.RED and ry is not None and ry[i] >= config.state.red_yellow_share:
            st = LightState.RED_YELLOW
        states.append(int(st))
    return Detections(dets.xyxy, score=dets.score, state=np.asarray(states, np.int8),
                      data={"age": np.zeros(len(dets), np.int64), "confirmed": np.zeros(len(dets), bool)})
