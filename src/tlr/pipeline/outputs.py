"""Outputs of a run: JSON Lines (one object per processed frame), a MOT-challenge track file, an
annotated video and a summary. Every file is written under a temporary name and renamed into
place only when the run succeeds (``Outputs.commit``); a failed run leaves none of them.

JSON Lines schema, one object per processed frame::

    {"frame": 12, "timestamp": 0.4,
     "lights": [{"id": 3, "box": [x1, y1, x2, y2], "state": "red", "flashing": false,
                 "confidence": 0.91, "age": 40, "confirmed": true,
                 "elements": [{"color": 1, "shape": 1, "status": 2, "confidence": 0.91}]}]}

``elements`` are the light's lamps as ROS 2 ``autoware_perception_msgs/msg/TrafficLightElement``
(``color`` UNKNOWN 0, RED 1, AMBER 2, GREEN 3; ``shape`` CIRCLE 1; ``status`` UNKNOWN 0,
SOLID_OFF 1, SOLID_ON 2, FLASHING 3; ``confidence``): red+yellow gives two elements, an off light
one SOLID_OFF element, an unknown light one UNKNOWN element.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np

from tlr.errors import TlrError
from tlr.io.video_writer import VideoWriter
from tlr.types import Detections, LightState
from tlr.viz import draw_boxes

ROS_COLOUR = {LightState.RED: 1, LightState.YELLOW: 2, LightState.GREEN: 3}
CIRCLE, SOLID_OFF, SOLID_ON, FLASHING = 1, 1, 2, 3


def ros_elements(state: LightState, flashing: bool, confidence: float) -> list[dict]:
    status = FLASHING if flashing else SOLID_ON
    if state is LightState.RED_YELLOW:
        return [{"color": 1, "shape": CIRCLE, "status": status, "confidence": confidence},
                {"color": 2, "shape": CIRCLE, "status": status, "confidence": confidence}]
    if state in ROS_COLOUR:
        return [{"color": ROS_COLOUR[state], "shape": CIRCLE, "status": status, "confidence": confidence}]
    if state is LightState.OFF:
        return [{"color": 0, "shape": CIRCLE, "status": SOLID_OFF, "confidence": confidence}]
    return [{"color": 0, "shape": 0, "status": 0, "confidence": confidence}]


def frame_record(index: int, t: float, lights: Detections, stamp_ns: int | None = None) -> dict:
    out = []
    ages = lights.data.get("age", np.zeros(len(lights), np.int64))
    confirmed = lights.data.get("confirmed", np.ones(len(lights), bool))
    for box, st, fl, conf, tid, age, ok in zip(lights.xyxy, lights.state, lights.flashing, lights.score,
                                               lights.track_id, ages, confirmed):
        state = LightState(int(st))
        c = round(float(conf), 4)
        out.append({"id": int(tid), "box": [round(float(v), 1) for v in box], "state": state.label,
                    "flashing": bool(fl), "confidence": c, "age": int(age), "confirmed": bool(ok),
                    "elements": ros_elements(state, bool(fl), c)})
    rec = {"frame": index, "timestamp": round(t, 4), "lights": out}
    if stamp_ns is not None:   # a recording's frame: its own stamp, ns since the epoch
        rec["stamp_ns"] = int(stamp_ns)
    return rec


def mot_lines(record: dict) -> list[str]:
    """A ``lights.jsonl`` record's lights as MOT-challenge lines: frame (1-based), id, left, top,
    width, height, confidence, -1, -1, -1."""
    out = []
    for lt in record["lights"]:
        x1, y1, x2, y2 = lt["box"]
        out.append(f"{record['frame'] + 1},{lt['id']},{x1:.1f},{y1:.1f},{x2 - x1:.1f},{y2 - y1:.1f},{lt['confidence']:.3f},-1,-1,-1\n")
    return out


def annotate(frame: np.ndarray, lights: Detections, fps: float | None = None) -> np.ndarray:
    labels = [f"#{int(tid)} {LightState(int(st)).label}{' flashing' if fl else ''} {float(conf):.2f}"
              for st, fl, conf, tid in zip(lights.state, lights.flashing, lights.score, lights.track_id)]
    img = draw_boxes(frame, lights.xyxy, lights.state, labels=labels)
    if fps is not None:   # sized like the labels: 720p 0.8, 4K 2.4
        s = max(0.6, min(img.shape[:2]) / 900)
        org = (int(10 * s), int(34 * s))
        cv2.putText(img, f"{fps:.1f} FPS", org, cv2.FONT_HERSHEY_SIMPLEX, s, (0, 0, 0), int(5 * s), cv2.LINE_AA)
        cv2.putText(img, f"{fps:.1f} FPS", org, cv2.FONT_HERSHEY_SIMPLEX, s, (255, 255, 255), max(1, int(2 * s)), cv2.LINE_AA)
    return img


class Outputs:
    """Writers for one run into ``folder``: ``lights.jsonl``, ``tracks.mot.txt``, ``annotated.mp4``
    (optional), ``lights.mcap`` and the ROS 2 bag ``ros2/`` (optional, ``tlr.pipeline.foxglove_out``)
    and ``summary.json``; ``foxglove_port`` serves the MCAP's topics live as well."""

    def __init__(self, folder: str | Path, *, video: bool, fps: float, mcap: bool = False,
                 foxglove_port: int | None = None, ros2_bag: bool = False):
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise TlrError(f"output {self.folder} exists and is not a folder")
        self._created = not self.folder.exists()   # a failed run removes a folder it made
        self.folder.mkdir(parents=True, exist_ok=True)
        self.tmpdir = Path(tempfile.mkdtemp(prefix=".tlr-run-", dir=self.folder))
        self.jsonl = open(self.tmpdir / "lights.jsonl", "w", encoding="utf-8")
        self.mot = open(self.tmpdir / "tracks.mot.txt", "w", encoding="utf-8")
        self.video_fps, self.want_video = fps, video
        self.writer = None
        self.video_codec: str | None = None   # h264 or mp4v, once the first frame is written
        self.frames = 0
        self._t_start = None
        self.foxglove = self.ros2 = None
        try:
            if mcap or foxglove_port is not None:
                from tlr.pipeline.foxglove_out import FoxgloveOutput
                self.foxglove = FoxgloveOutput(self.tmpdir / "lights.mcap" if mcap else None, foxglove_port)
            if ros2_bag:
                from tlr.pipeline.foxglove_out import Ros2BagOutput
                self.ros2 = Ros2BagOutput(self.tmpdir / "ros2")
        except BaseException:
            self.discard()
            raise

    def write(self, index: int, t: float, lights: Detections, frame: np.ndarray | None, fps_now: float | None,
              stamp_ns: int | None = None) -> None:
        record = frame_record(index, t, lights, stamp_ns)
        self.jsonl.write(json.dumps(record) + "\n")
        stamp = int(round(t * 1e9)) if stamp_ns is None else stamp_ns
        for sink in (self.foxglove, self.ros2):
            if sink is not None:
                sink.write(stamp, record["lights"], frame)
        self.mot.write("".join(mot_lines(record)))
        if self.want_video and frame is not None:
            if self.writer is None:
                h, w = frame.shape[:2]
                self.writer = VideoWriter(self.tmpdir / "annotated.mp4", self.video_fps, (w, h))
                self.video_codec = self.writer.codec
            self.writer.write(annotate(frame, lights, fps_now))
        self.frames += 1

    def _close(self) -> None:
        for f in (self.jsonl, self.mot):
            if not f.closed:
                f.close()
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.foxglove is not None:
            self.foxglove.close()
            self.foxglove = None
        if self.ros2 is not None:
            self.ros2.close()
            self.ros2 = None

    def commit(self, summary: dict) -> list[Path]:
        """Close, write the summary, move every file into the folder."""
        self._close()
        (self.tmpdir / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
        moved = []
        for name in ("lights.jsonl", "tracks.mot.txt", "annotated.mp4", "lights.mcap", "ros2", "summary.json"):
            src = self.tmpdir / name
            if src.exists():
                if src.is_dir() and (self.folder / name).is_dir():   # a bag folder from an earlier run
                    shutil.rmtree(self.folder / name)
                os.replace(src, self.folder / name)
                moved.append(self.folder / name)
        self.discard()
        return moved

    def discard(self) -> None:
        self._close()
        if self.tmpdir.exists():
            shutil.rmtree(self.tmpdir)
        if self._created and self.folder.is_dir() and not any(self.folder.iterdir()):
            self.folder.rmdir()
