"""Annotated-video writing: H.264 in MP4 through PyAV (what web browsers and every player
open), else OpenCV's MPEG-4 part 2 (``mp4v``: most desktop players, not browsers). The codec
used is reported (``VideoWriter.codec``), so the run's summary can say which."""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np

from tlr.errors import TlrError

log = logging.getLogger(__name__)


class VideoWriter:
    """``VideoWriter(path, fps, (width, height))``; ``write(frame_bgr)``; ``close()``.
    ``codec`` is ``"h264"`` or ``"mp4v"``. ``prefer`` ("h264" or "mp4v") picks the first tried."""

    def __init__(self, path: str | Path, fps: float, size: tuple[int, int], *, prefer: str = "h264"):
        self.path, self.size = Path(path), size
        fps = fps if fps and fps > 0 else 30.0
        self._av = self._cv = None
        if prefer == "h264":
            self._open_av(fps)
        if self._av is None:
            self._cv = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
            if not self._cv.isOpened():
                raise TlrError(f"cannot open a video writer for {self.path}")
            self.codec = "mp4v"

    def _open_av(self, fps: float) -> None:
        try:
            import av
        except ImportError:
            log.info("PyAV not installed: the annotated video is mp4v (pip install av for H.264)")
            return
        from fractions import Fraction

        try:
            container = av.open(str(self.path), "w")
            stream = container.add_stream("libx264" if "libx264" in av.codecs_available else "h264",
                                          rate=Fraction(fps).limit_denominator(1001))
        except Exception as e:   # no H.264 encoder in this PyAV build
            log.info("H.264 unavailable (%s): the annotated video is mp4v", e)
            return
        w, h = self.size
        stream.width, stream.height = w - w % 2, h - h % 2   # yuv420p needs even sides
        stream.pix_fmt = "yuv420p"
        stream.options = {"crf": "23", "preset": "veryfast"}
        self._av, self._stream, self.codec = container, stream, "h264"

    def write(self, frame: np.ndarray) -> None:
        if self._av is not None:
            import av

            f = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame[: self._stream.height, : self._stream.width]),
                                           format="bgr24")
            for packet in self._stream.encode(f):
                self._av.mux(packet)
        else:
            self._cv.write(frame)

    def close(self) -> None:
        if self._av is not None:
            for packet in self._stream.encode():
                self._av.mux(packet)
            self._av.close()
            self._av = None
        if self._cv is not None:
            self._cv.release()
            self._cv = None
