"""The Python API: ``tlr.Recognizer``, the recogniser behind ``tlr run``, for one's own code.

    import tlr

    rec = tlr.Recognizer()                      # shipped models, default config
    for result in rec.run("drive.mp4"):         # any source `tlr run` takes
        for light in result.lights:
            print(result.index, light.id, light.state.label, light.flashing, light.confidence)

    rec = tlr.Recognizer()
    result = rec.step(frame_bgr, t)             # one frame at a time, from the caller's own loop

``run`` is the threaded pipeline (reading, detection and tracking threads); ``step`` runs the same
every-frame schedule in the caller's thread, so on the same frames it gives the same lights.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from tlr.errors import TlrError
from tlr.types import Detections, LightState


@dataclass(frozen=True)
class Light:
    """One tracked light on one frame. ``box``: xyxy float pixels of the frame; ``age``: frames
    since its track started; ``confidence`` in [0, 1]; ``confirmed``: False for a light reported
    from a single detection after a jump (frames too far apart to track), until found again."""

    id: int
    box: tuple[float, float, float, float]
    state: LightState
    flashing: bool
    confidence: float
    age: int
    confirmed: bool = True


@dataclass(frozen=True)
class Result:
    """The lights of frame ``index`` (0-based) at time ``t`` (seconds); ``detections`` holds the
    same as parallel arrays (``Detections``); ``frame`` is the BGR frame when ``run`` kept it;
    ``stamp_ns``: a recording's frame stamp (ns since the epoch), else None."""

    index: int
    t: float
    detections: Detections
    frame: np.ndarray | None = None
    stamp_ns: int | None = None

    @property
    def lights(self) -> list[Light]:
        d = self.detections
        age = d.data.get("age", np.zeros(len(d), np.int64))
        confirmed = d.data.get("confirmed", np.ones(len(d), bool))
        return [Light(int(d.track_id[k]), tuple(float(v) for v in d.xyxy[k]), LightState(int(d.state[k])),
                      bool(d.flashing[k]), float(d.score[k]), int(age[k]), bool(confirmed[k])) for k in range(len(d))]


def _config(config):
    from tlr.config import from_dict, load_config
    from tlr.pipeline.config import PipelineConfig

    if config is None:
        return PipelineConfig()
    if isinstance(config, PipelineConfig):
        return config
    if isinstance(config, dict):
        return from_dict(PipelineConfig, config, "config")
    if isinstance(config, (str, Path)):
        return load_config(config, PipelineConfig)
    raise TlrError(f"config must be a PipelineConfig, a dict or a YAML path, got {type(config).__name__}")


class Recognizer:
    """The recogniser: detector, tracker, inter-frame buffer, colour and state logic.

    Args:
        config: a ``PipelineConfig``, a dict of its fields, or a YAML file (``tlr run --config``);
            None: the defaults.
        model: a detector ONNX file (``tlr export``); None: the one in ``config`` (default: shipped).
        detector: any ``detector(frame) -> Detections`` to use instead of an ONNX model.
    """

    def __init__(self, config=None, *, model: str | Path | None = None, detector=None):
        import dataclasses

        from tlr.pipeline.run import make_detector

        cfg = _config(config)
        if model is not None:
            cfg = dataclasses.replace(cfg, detector=dataclasses.replace(cfg.detector, model=str(model)))
        self.config = cfg
        self.detector = detector if detector is not None else make_detector(cfg)
        self._classifier = None
        self._state = None
        self.reset()

    def reset(self) -> None:
        """Forget every light (a new drive); ``step`` counts frames from 0 again."""
        from tlr.pipeline.config import DetectionSchedule
        from tlr.pipeline.recognizer import Recognizer as Tracks

        if self._classifier is None and self.config.classifier.enabled:
            from tlr.classifier.runtime import StateClassifier
            self._classifier = StateClassifier.from_config(self.config.classifier)
        roi = self.detector.detect_rois if getattr(self.detector, "roi_capable", False) else None
        self._state = Tracks(self.config, roi_detector=roi, live=False, classifier=self._classifier)
        self._schedule = DetectionSchedule(self.config)
        self._index = 0

    def step(self, frame: np.ndarray, t: float | None = None) -> Result:
        """Process the next frame (BGR uint8 (H, W, 3)) at time ``t`` seconds (None: its index
        over 30 fps) and return its lights. The detector runs on every ``detect_every``-th
        frame (or sooner, ``1 / detect_hz`` s after its last run), the tracker on all, as in
        ``run``'s every-frame mode."""
        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            got = f"{frame.dtype} {frame.shape}" if isinstance(frame, np.ndarray) else type(frame).__name__
            raise TlrError(f"frames must be BGR uint8 arrays of shape (H, W, 3), got {got}")
        i = self._index
        t = i / 30.0 if t is None else float(t)
        rec = self._state
        jumps = len(rec.jump_frames)
        rec.track(i, frame, t)
        if self._schedule.due(i, t, force=len(rec.jump_frames) > jumps):
            rec.apply_detection(i, self.detector(frame), i, frame)
        rec.refine(i, frame)
        self._index += 1
        return Result(i, t, rec.output(i, t, frame))

    def run(self, source, *, live: bool = False, keep_frames: bool = False,
            source_fps: float | None = None, topic: str | None = None) -> Iterator[Result]:
        """Yield the ``Result`` of every processed frame of ``source`` (a video file, a folder of
        frames, a drive recording: ROS 1 ``.bag``, ROS 2 bag folder or ``.mcap``, with ``topic``
        its image topic where it has several; a camera index, a stream URL, or a
        ``FrameSource``), in frame order. ``live``: the newest frame only, paced at the source's
        rate (a recording's own stamps; frames are dropped, as in a car). Leaving the loop early
        stops the pipeline's threads."""
        from tlr.io.sources import FrameSource, open_source
        from tlr.pipeline.runner import Pipeline

        src = source if isinstance(source, FrameSource) else open_source(str(source), topic=topic)
        stamp_of = src.stamp_ns if getattr(src, "timestamped", False) else (lambda i: None)
        pipe = Pipeline(self.config, self.detector, live=live, keep_frames=keep_frames, source_fps=source_fps,
                        classifier=self._classifier)
        done = object()
        results: queue.Queue = queue.Queue(maxsize=self.config.queue_size * 4)
        failure: list[BaseException] = []

        def put(item) -> None:
            while not pipe.stop.is_set():
                try:
                    results.put(item, timeout=0.05)
                    return
                except queue.Full:
                    continue

        def work() -> None:
            try:
                pipe.run(src, lambda r: put(Result(r.index, r.t, r.lights, r.frame, stamp_of(r.index))))
            except BaseException as e:   # re-raised in the caller's thread
                failure.append(e)
            finally:
                try:
                    results.put(done, timeout=1.0)
                except queue.Full:
                    pass

        worker = threading.Thread(target=work, name="tlr-run", daemon=True)
        worker.start()
        try:
            while True:
                try:
                    item = results.get(timeout=0.05)
                except queue.Empty:
                    if not worker.is_alive() and results.empty():
                        break
                    continue
                if item is done:
                    break
                yield item
        finally:
            pipe.stop.set()
            worker.join(timeout=5.0)
        if failure:
            raise failure[0]
