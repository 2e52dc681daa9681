"""``run_pipeline``: a source in, outputs and a summary out; what ``tlr run`` and ``tlr demo`` call."""

from __future__ import annotations

import logging
import time
from collections import Counter
from pathlib import Path
from typing import Callable

from tlr.io.sources import open_source
from tlr.pipeline.config import PipelineConfig
from tlr.pipeline.outputs import Outputs
from tlr.pipeline.runner import FrameResult, Pipeline
from tlr.types import LightState

log = logging.getLogger(__name__)
SUMMARY_SCHEMA = "tlr-summary-1"   # src/tlr/schemas/summary-1.schema.json; lights.jsonl: lights-1.schema.json


def make_detector(cfg: PipelineConfig):
    from tlr.detector.runtime import DetectorRuntime

    d = cfg.detector
    return DetectorRuntime(d.model, backend=d.backend, threads=d.threads, score_threshold=d.score_threshold,
                           pyramid=d.pyramid, verifier=d.verifier, one_box=d.one_box)


def run_pipeline(input_spec: str, out: str | Path, config: PipelineConfig = PipelineConfig(), *, live: bool = False,
                 video: bool = True, detector=None, source_fps: float | None = None,
                 progress: Callable[[int, int | None], None] | None = None, topic: str | None = None,
                 mcap: bool | None = None, foxglove_port: int | None = None, ros2_bag: bool = False,
                 serving: Callable[[int], None] | None = None, frames: tuple[int, int] | None = None,
                 classifier=None) -> dict:
    """Run on ``input_spec`` (video file, folder, camera index, URL, drive recording; ``topic``
    picks a recording's image topic) and write the outputs to ``out``. ``mcap``: also write
    ``lights.mcap`` (None: when the input is a recording); ``ros2_bag``: the ROS topics as a ROS 2
    bag in ``out/ros2``; ``foxglove_port``: serve the same
    topics live on 127.0.0.1 (0: any free port), ``serving(port)`` is told which. Returns the
    summary (also written as ``summary.json``). ``frames``: only that range of the source's frames
    (a shard; the outputs count from its first)."""
    source = open_source(input_spec, topic=topic)
    if frames is not None:   # a shard: frames[0] .. frames[1] - 1, indexed from 0 in the outputs
        from tlr.io.sources import SliceSource

        try:
            source = SliceSource(source, *frames)
        except BaseException:
            source.close()
            raise
    recording = bool(getattr(source, "timestamped", False))
    mcap = recording if mcap is None else mcap
    try:
        det = detector or make_detector(config)
        pipe = Pipeline(config, det, live=live, keep_frames=video or mcap or ros2_bag or foxglove_port is not None,
                        source_fps=source_fps, classifier=classifier)   # checks the config
        outputs = Outputs(out, video=video, fps=source.fps, mcap=mcap, foxglove_port=foxglove_port, ros2_bag=ros2_bag)
    except BaseException:
        source.close()
        raise
    if serving is not None and outputs.foxglove is not None and outputs.foxglove.port is not None:
        serving(outputs.foxglove.port)
    stamp_of = source.stamp_ns if recording else (lambda i: None)
    states: Counter = Counter()
    ids: set[int] = set()
    flashing_ids: set[int] = set()
    t0 = time.perf_counter()

    def on_result(r: FrameResult) -> None:
        elapsed = time.perf_counter() - t0
        fps_now = (outputs.frames + 1) / elapsed if elapsed > 0 else None
        outputs.write(r.index, r.t, r.lights, r.frame, fps_now, stamp_of(r.index))
        for tid, st, fl in zip(r.lights.track_id, r.lights.state, r.lights.flashing):
            ids.add(int(tid))
            states[LightState(int(st)).label] += 1
            if fl:
                flashing_ids.add(int(tid))
        if progress:
            progress(outputs.frames, source.frame_count)

    try:
        summary = pipe.run(source, on_result)
    except BaseException:
        outputs.discard()
        raise
    result = {"schema": SUMMARY_SCHEMA, "input": input_spec, **summary.as_dict(), "source_fps": source.fps,
              "detector_backend": getattr(det, "backend", None),
              "classifier_backend": getattr(pipe.classifier, "backend", None), "tracks": len(ids),
              "flashing_tracks": len(flashing_ids), "light_frames_by_state": dict(states),
              "video_codec": outputs.video_codec,
              "recording": {"topic": source.topic, "type": source.msgtype, "start_stamp_ns": source.t0_ns,
                            "end_stamp_ns": source.stamp_ns(source.frame_count - 1),
                            "reordered_frames": source.reordered} if recording else None}
    result["files"] = [str(p) for p in outputs.commit(result)]
    return result
