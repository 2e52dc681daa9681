"""The three threads of the paper's mechanism (method.md section 1) and their wiring.

* **reading** reads the source; in *live* mode it offers only the newest frame (older ones are
  dropped, as in a car), paced at ``source_fps``; in *every-frame* mode it feeds bounded queues.
* **detection** runs the CNN: live, on the newest frame once the tracker has processed
  ``live_detect_every`` frames since the detector's last one (1: a loop on the newest frame, as in
  the paper), or (``live_detect_when_idle``) sooner when the tracker has caught up with the source
  and waits for a frame; every-frame, on every ``detect_every``-th frame (sooner on a slow
  source: ``detect_hz``), running ahead of the tracker. Results are stamped with their frame.
* **tracking** owns the ``Recognizer``: propagates every target on each frame it takes, applies
  each detection (reconciled with the targets' state on the detection's frame), and emits the
  lights of the frame.

The caller's thread collects results in frame order. Every blocking call has a timeout; a stop
event ends all threads; the first exception in any thread stops the pipeline and is re-raised
to the caller; Ctrl-C stops it within a second.
"""

from __future__ import annotations

import bisect
import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from tlr.config import validate_tree
from tlr.errors import TlrError
from tlr.io.sources import FrameSource
from tlr.pipeline.config import DetectionSchedule, PipelineConfig
from tlr.pipeline.recognizer import Recognizer, detector_only_output
from tlr.pipeline.scene_cut import SceneCutDetector
from tlr.tracking.icft import warm_up
from tlr.types import Detections

log = logging.getLogger(__name__)
END = object()
POLL_S = 0.05


@dataclass
class FrameResult:
    index: int
    t: float
    lights: Detections
    frame: np.ndarray | None = None


@dataclass
class ThreadTime:
    busy_s: float = 0.0
    count: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def add(self, seconds: float) -> None:   # live mode: any thread may decode a frame
        with self._lock:
            self.busy_s += seconds
            self.count += 1

    def per_item_ms(self) -> float:
        return 1000 * self.busy_s / max(1, self.count)


@dataclass
class RunSummary:
    mode: str
    frames_read: int = 0
    frames_processed: int = 0
    detections: int = 0
    wall_s: float = 0.0
    truncated: bool = False
    scene_cuts: int = 0
    jump_frames: list[int] = field(default_factory=list)   # frames a jump started a new scene on
    times: dict[str, ThreadTime] = field(default_factory=lambda: {k: ThreadTime() for k in ("reading", "detection", "tracking")})

    @property
    def fps(self) -> float:
        return self.frames_processed / max(self.wall_s, 1e-9)

    def as_dict(self) -> dict:
        return {"mode": self.mode, "frames_read": self.frames_read, "frames_processed": self.frames_processed,
                "frames_dropped": self.frames_read - self.frames_processed, "detections_run": self.detections,
                "wall_s": round(self.wall_s, 3), "fps": round(self.fps, 2), "truncated": self.truncated,
                "scene_cuts": self.scene_cuts, "jump_frames": self.jump_frames,
                "thread_ms_per_item": {k: round(v.per_item_ms(), 3) for k, v in self.times.items()},
                "thread_items": {k: v.count for k, v in self.times.items()},
                "thread_busy_s": {k: round(v.busy_s, 3) for k, v in self.times.items()}}


class _Slot:
    """The newest frame, for live mode: writers overwrite, readers wait for a newer index."""

    def __init__(self):
        self.cond = threading.Condition()
        self.item = None
        self.eof = False

    def put(self, item) -> None:
        with self.cond:
            self.item = item
            self.cond.notify_all()

    def newest(self) -> int:
        """Index of the newest frame offered so far (-1 before the first)."""
        with self.cond:
            return -1 if self.item is None else self.item[0]

    def close(self) -> None:
        with self.cond:
            self.eof = True
            self.cond.notify_all()

    def newer_than(self, index: int, stop: threading.Event, timeout: float):
        """The newest item with index > ``index``; None at end of stream or on stop."""
        deadline = time.monotonic() + timeout
        with self.cond:
            while not stop.is_set():
                if self.item is not None and self.item[0] > index:
                    return self.item
                if self.eof:
                    return None
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TlrError(f"no new frame for {timeout:g} s (source stalled)")
                self.cond.wait(min(POLL_S, left))
        return None


class Pipeline:
    """``Pipeline(config, detector, live=False).run(source, on_result) -> RunSummary``.

    ``detector(frame) -> Detections`` (boxes in frame pixels, ``data["class_probs"]``) is called
    from the detection thread only. ``detector_only=True`` is the baseline: detect every frame,
    no tracking."""

    def __init__(self, config: PipelineConfig, detector: Callable[[np.ndarray], Detections], *, live: bool = False,
                 detector_only: bool = False, keep_frames: bool = False, source_fps: float | None = None,
                 classifier=None):
        validate_tree(config)   # a config built in code is checked as a loaded one is
        self.cfg, self.detector, self.live = config, detector, live
        self.detector_only, self.keep_frames, self.source_fps = detector_only, keep_frames, source_fps
        if classifier is None:
            from tlr.classifier.runtime import StateClassifier
            classifier = StateClassifier.from_config(config.classifier)
        self.classifier = classifier if config.classifier.enabled else None
        self.stop = threading.Event()
        self.errors: list[BaseException] = []
        self.source_wait: float | None = None   # when the reader began waiting for the source's next frame

    # -- helpers ---------------------------------------------------------------------------
    def _put(self, q: queue.Queue, item) -> bool:
        """Blocking put that gives up when the pipeline stops."""
        while not self.stop.is_set():
            try:
                q.put(item, timeout=POLL_S)
                return True
            except queue.Full:
                continue
        return False

    def _get(self, q: queue.Queue, what: str):
        """The next item of ``q``; END when the pipeline stops. Fails only when the source stalls
        (the reader has waited ``timeout_s`` for its next frame): a thread that is merely slow,
        on a loaded machine or with a slow detector, never fails the run."""
        while not self.stop.is_set():
            try:
                return q.get(timeout=POLL_S)
            except queue.Empty:
                since = self.source_wait
                if since is not None and time.monotonic() - since > self.cfg.timeout_s:
                    raise TlrError(f"{what}: no new frame for {self.cfg.timeout_s:g} s (source stalled)")
        return END

    def _timed_frames(self, source: FrameSource, summary: RunSummary, lazy: bool = False):
        """The source's frames until it ends or the pipeline stops, timing each read. ``lazy``:
        ``LazyFrame``s (their decoding is timed where it happens, as reading)."""
        it = source.lazy() if lazy else iter(source)
        while not self.stop.is_set():
            t0 = time.perf_counter()
            self.source_wait = time.monotonic()
            item = next(it, None)
            self.source_wait = None
            if item is None:
                return
            if not lazy or item[2].decoded:   # decoded already (a video): reading's time
                summary.times["reading"].add(time.perf_counter() - t0)
            summary.frames_read += 1
            yield item

    def _guard(self, fn, name: str):
        def run():
            try:
                fn()
            except BaseException as e:  # re-raised in the caller's thread
                log.debug("%s thread failed: %r", name, e)
                self.errors.append(e)
                self.stop.set()
        return threading.Thread(target=run, name=f"tlr-{name}", daemon=True)

    # -- the run -----------------------------------------------------------------------------
    def run(self, source: FrameSource, on_result: Callable[[FrameResult], None]) -> RunSummary:
        cfg = self.cfg
        summary = RunSummary(mode="detector-only" if self.detector_only else ("live" if self.live else "every-frame"))
        out_q: queue.Queue = queue.Queue(maxsize=cfg.queue_size * 4)
        roi = getattr(self.detector, "detect_rois", None) if getattr(self.detector, "roi_capable", False) else None
        if cfg.roi.enabled and roi is None and not self.detector_only:
            log.info("detector cannot run windows around tracks (roi refinement off)")
        rec = Recognizer(cfg, roi_detector=roi, live=self.live, classifier=self.classifier)
        if not self.detector_only:
            warm_up(cfg.tracking)   # compiled kernels ready before any thread's timeout runs
        mode = (_LiveRun if self.live else _EveryFrameRun)(self, source, summary, rec, out_q)
        threads = [self._guard(mode.reading, "reading"), self._guard(mode.detection, "detection"),
                   self._guard(mode.tracking, "tracking")]

        start = time.perf_counter()
        for th in threads:
            th.start()
        try:
            while True:
                try:
                    res = out_q.get(timeout=POLL_S)
                except queue.Empty:
                    if self.errors:
                        break
                    if not any(th.is_alive() for th in threads) and out_q.empty():
                        break
                    continue
                if res is END:
                    break
                on_result(res)
                summary.frames_processed += 1
        except BaseException:
            self.stop.set()
            raise
        finally:
            self.stop.set()
            for th in threads:
                th.join(timeout=2.0)
            source.close()
            summary.wall_s = time.perf_counter() - start
        if self.errors:
            raise self.errors[0]
        summary.truncated = bool(getattr(source, "truncated", False))
        summary.scene_cuts = rec.scene_cuts
        summary.jump_frames = list(rec.jump_frames)
        return summary


class _LiveRun:
    """Live mode's three threads: the reader offers only the newest frame (paced at the source's
    rate); the detector takes the newest frame once the tracker has processed
    ``live_detect_every`` frames since its last one (so the two share the cores instead of racing
    for them), or at once after a jump; the tracker applies each detection, reconciled with the
    targets' state on the detection's frame, as it arrives."""

    def __init__(self, pipe: Pipeline, source: FrameSource, summary: RunSummary, rec: Recognizer, out_q: queue.Queue):
        self.pipe, self.source, self.summary, self.rec, self.out_q = pipe, source, summary, rec, out_q
        cfg = self.cfg = pipe.cfg
        self.pace = source.fps if pipe.source_fps is None else pipe.source_fps
        self.by_stamps = getattr(source, "timestamped", False) and pipe.source_fps is None
        self.slot = _Slot()
        self.det_results: queue.Queue = queue.Queue()
        self.gap = cfg.live_detect_every
        self.turn = threading.Condition()
        self.tracked = self.gap        # frames tracked since the detector last took one
        self.tracker_at = -1           # the last frame the tracker finished
        self.tracking_done = threading.Event()
        self.wanted = None             # a frame the tracker waits to have detected (after a jump)
        # with live_lazy_decode and a pace, the reader offers frames without decoding them (a
        # folder's are decoded by the thread that takes them, so dropped frames cost nothing);
        # unpaced, it decodes as fast as it can, which is the pace then
        self.lazy = self.pace > 0 and cfg.live_lazy_decode

    def _tracker_idle(self) -> bool:
        """The tracker has finished the newest frame offered: it waits for the source, and the
        cores are free for a detection (a source slower than the pipeline)."""
        return self.cfg.live_detect_when_idle and self.tracker_at >= self.slot.newest()

    def _frame_of(self, item):
        return item[2].get(self.summary.times["reading"].add) if self.lazy else item[2]

    def reading(self) -> None:
        start = time.monotonic()
        stop = self.pipe.stop
        try:
            for item in self.pipe._timed_frames(self.source, self.summary, lazy=self.lazy):
                self.slot.put(item)
                if self.pace > 0:  # offer frames at the source's rate, as a camera would
                    # a recording by its own stamps (unless a rate is forced), others by index
                    due = item[1] + 1 / self.pace if self.by_stamps else (item[0] + 1) / self.pace
                    wait = start + due - time.monotonic()
                    if wait > 0:
                        stop.wait(wait)
        finally:
            self.slot.close()

    def detection(self) -> None:
        last, eof = -1, False
        stop = self.pipe.stop
        while not stop.is_set():
            with self.turn:  # the detector yields the cores until the tracker has moved on
                while not (self.wanted is not None or stop.is_set() or self.tracking_done.is_set()) and (
                        eof or (self.tracked < self.gap and not self._tracker_idle())):
                    self.turn.wait(POLL_S)
                self.tracked = 0
                item, self.wanted = self.wanted, None
            if self.tracking_done.is_set() or stop.is_set():
                return
            if item is None:
                item = self.slot.newer_than(last, stop, self.cfg.timeout_s)
                if item is None:   # the source has ended: only frames the tracker asks for are left
                    eof = True
                    continue
                item = (item[0], self._frame_of(item))
            i, frame = item
            t0 = time.perf_counter()
            dets = self.pipe.detector(frame)
            self.summary.times["detection"].add(time.perf_counter() - t0)
            self.summary.detections += 1
            self.det_results.put((i, dets, frame))
            last = max(last, i)

    def _detect_now(self, i: int, frame: np.ndarray, pending: list) -> None:
        """After a jump the tracker has nothing to carry into the new scene: the frame it is on goes
        to the detector (after the one in progress, if any, and, when the detector has already run
        on a newer frame and waits for the next, after that one) and the tracker waits for it, so the
        frame is reported with its own detections instead of none (a recogniser never blinder than
        its detector). The source's frames meanwhile are dropped, as live mode does."""
        with self.turn:
            self.wanted = (i, frame)
            self.tracked = self.gap
            self.turn.notify_all()
        while not self.pipe.stop.is_set():
            try:
                got = self.det_results.get(timeout=POLL_S)
            except queue.Empty:
                continue
            bisect.insort(pending, got, key=lambda r: r[0])
            if got[0] == i:
                return

    def tracking(self) -> None:
        last = -1
        pending: list = []
        rec, cfg, stop = self.rec, self.cfg, self.pipe.stop
        try:
            while not stop.is_set():
                item = self.slot.newer_than(last, stop, cfg.timeout_s)
                if item is None:
                    return
                i, t, frame = item[0], item[1], self._frame_of(item)
                t0 = time.perf_counter()
                jumps = len(rec.jump_frames)
                rec.track(i, frame, t)
                if len(rec.jump_frames) > jumps:   # a new scene: the detector takes this frame now
                    waited = time.perf_counter()
                    self._detect_now(i, frame, pending)
                    t0 += time.perf_counter() - waited   # the detector's time, not the tracker's
                while True:  # every detection finished so far, in frame order
                    try:
                        bisect.insort(pending, self.det_results.get_nowait(), key=lambda r: r[0])
                    except queue.Empty:
                        break
                while pending and pending[0][0] <= i:  # one on a frame still ahead waits for it
                    k, dets, det_frame = pending.pop(0)
                    rec.apply_detection(k, dets, i, frame, det_frame)
                # all windows when the tracker keeps up; up to max_windows_behind, stalest first, when not
                rec.refine(i, frame, budget=cfg.roi.max_windows_behind if self.slot.newest() > i else None)
                lights = rec.output(i, t, frame)
                self.summary.times["tracking"].add(time.perf_counter() - t0)
                with self.turn:
                    self.tracked += 1
                    self.tracker_at = i
                    self.turn.notify_all()
                if not self.pipe._put(self.out_q, FrameResult(i, t, lights, frame if self.pipe.keep_frames else None)):
                    return
                last = i
        finally:
            self.tracking_done.set()
            self.pipe._put(self.out_q, END)


class _EveryFrameRun:
    """Every-frame mode's three threads: the reader feeds bounded queues (every frame to the
    tracker; the frames ``DetectionSchedule`` picks, and every frame after a jump, to the detector); the
    detector runs ahead; the tracker waits for the detection of each frame that has one."""

    def __init__(self, pipe: Pipeline, source: FrameSource, summary: RunSummary, rec: Recognizer, out_q: queue.Queue):
        self.pipe, self.source, self.summary, self.rec, self.out_q = pipe, source, summary, rec, out_q
        cfg = self.cfg = pipe.cfg
        self.schedule = DetectionSchedule(cfg, every=1 if pipe.detector_only else None)
        self.track_q: queue.Queue = queue.Queue(maxsize=cfg.queue_size)
        self.det_q: queue.Queue = queue.Queue(maxsize=cfg.queue_size)
        self.results: dict[int, Detections] = {}
        self.results_cond = threading.Condition()
        self.continuity = SceneCutDetector(cfg.scene_cut)

    def reading(self) -> None:
        put = self.pipe._put
        try:
            for i, t, frame in self.pipe._timed_frames(self.source, self.summary):
                # a frame the tracker cannot follow from the previous one gets a detection of
                # its own, so its lights are reported (Recognizer: unconfirmed)
                cut, jump = self.continuity(frame, t) if not self.pipe.detector_only else (False, False)
                due = self.schedule.due(i, t, force=jump)
                if due and not put(self.det_q, (i, t, frame)):
                    return
                if not put(self.track_q, (i, t, frame, (cut, jump), due)):
                    return
        finally:
            put(self.det_q, END)
            put(self.track_q, END)

    def detection(self) -> None:
        stop = self.pipe.stop
        while not stop.is_set():
            item = self.pipe._get(self.det_q, "detection thread")
            if item is END:
                return
            i, _, frame = item
            t0 = time.perf_counter()
            dets = self.pipe.detector(frame)
            self.summary.times["detection"].add(time.perf_counter() - t0)
            self.summary.detections += 1
            with self.results_cond:
                self.results[i] = dets
                self.results_cond.notify_all()

    def _wait_result(self, i: int) -> Detections | None:
        """Frame ``i``'s detections, once the detection thread has them (it holds the frame already:
        it was queued for detection before tracking); None when the pipeline stops, as it does
        when the detector raises."""
        with self.results_cond:
            while i not in self.results:
                if self.pipe.stop.is_set():
                    return None
                self.results_cond.wait(POLL_S)
            return self.results.pop(i)

    def tracking(self) -> None:
        pipe, rec, cfg = self.pipe, self.rec, self.cfg
        try:
            while not pipe.stop.is_set():
                item = pipe._get(self.track_q, "tracking thread")
                if item is END:
                    return
                i, t, frame, (cut, jump), due = item
                dets = self._wait_result(i) if due else None
                if dets is None and due:
                    return  # stopped
                t0 = time.perf_counter()
                if pipe.detector_only:
                    lights = detector_only_output(dets, frame, cfg, pipe.classifier)
                else:
                    rec.track(i, frame, t, continuity=(cut, jump))
                    if dets is not None:
                        rec.apply_detection(i, dets, i, frame)
                    rec.refine(i, frame)
                    lights = rec.output(i, t, frame)
                self.summary.times["tracking"].add(time.perf_counter() - t0)
                if not pipe._put(self.out_q, FrameResult(i, t, lights, frame if pipe.keep_frames else None)):
                    return
        finally:
            pipe._put(self.out_q, END)
