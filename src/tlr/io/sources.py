"""Frame sources: a video file, a folder of frames (sorted by name), a camera index, a stream URL;
drive recordings (bags, MCAP) in ``tlr.io.recording``.

``open_source(spec)`` picks the kind; iterating a source yields ``(index, timestamp_s, frame)``
with BGR uint8 frames. Defined behaviour on bad input:

* a missing path, a folder without images, a video or camera that cannot be opened, or a video
  with no decodable frame: ``TlrError`` before anything is processed;
* an unreadable image in a folder, or a frame whose size differs from the first: ``TlrError``
  when it is reached (the run fails and writes no outputs); ``lazy()`` iteration (live mode)
  reaches a frame only when a thread takes it;
* grey-scale frames are converted to BGR;
* a video that ends before the frame count its container declares is reported through
  ``source.truncated`` (what was decoded is processed).
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np

from tlr.errors import TlrError
from tlr.io.files import IMAGE_SUFFIXES, list_images, read_image

log = logging.getLogger(__name__)
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".m4v", ".webm", ".mpg", ".mpeg", ".ts")


def _as_bgr(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 2:
        return cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    if frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2BGR)
    return frame


class LazyFrame:
    """A frame decoded on first use, once, from whichever thread asks first. Live mode's reader
    offers these, so a frame that is dropped before any thread looks at it is never decoded."""

    def __init__(self, load: Callable[[], np.ndarray] | None = None, frame: np.ndarray | None = None):
        self._load, self._frame = load, frame
        self._lock = threading.Lock()

    @property
    def decoded(self) -> bool:
        return self._frame is not None

    def get(self, on_decode: Callable[[float], None] | None = None) -> np.ndarray:
        """The frame; ``on_decode(seconds)`` is called if this call decoded it."""
        with self._lock:
            if self._frame is None:
                t0 = time.perf_counter()
                self._frame, self._load = self._load(), None
                if on_decode is not None:
                    on_decode(time.perf_counter() - t0)
            return self._frame


class FrameSource:
    fps: float = 30.0
    frame_count: int | None = None
    truncated: bool = False
    name: str = ""

    def __iter__(self) -> Iterator[tuple[int, float, np.ndarray]]:
        raise NotImplementedError

    def lazy(self) -> Iterator[tuple[int, float, LazyFrame]]:
        """Like iterating, with each frame wrapped in a ``LazyFrame``. Sources that must decode in
        order (video, camera, stream) decode here as before; a folder decodes on ``get()``."""
        for i, t, frame in self:
            yield i, t, LazyFrame(frame=frame)

    def close(self) -> None:
        pass


class FolderSource(FrameSource):
    def __init__(self, folder: Path, fps: float = 30.0):
        self.paths = list_images(folder)
        if not self.paths:
            raise TlrError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in folder {folder}")
        self.fps, self.frame_count, self.name = fps, len(self.paths), str(folder)
        self.size = None
        self._size_lock = threading.Lock()

    def __iter__(self):
        for i, p in enumerate(self.paths):
            yield i, i / self.fps, self._decode(p)

    def lazy(self):
        """Frames decoded on ``get()``: an unreadable image, or one whose size differs from the
        first decoded frame's, raises there (and, if it is dropped unread, never)."""
        for i, p in enumerate(self.paths):
            yield i, i / self.fps, LazyFrame(load=lambda p=p: self._decode(p))

    def _decode(self, p: Path) -> np.ndarray:
        frame = _as_bgr(read_image(p))
        with self._size_lock:
            if self.size is None:
                self.size = frame.shape[:2]
            elif frame.shape[:2] != self.size:
                raise TlrError(f"{p}: frame size {frame.shape[1]}x{frame.shape[0]} differs from the first frame's "
                               f"{self.size[1]}x{self.size[0]}")
        return frame


class VideoSource(FrameSource):
    """A video file, a camera index or a stream URL, through OpenCV."""

    def __init__(self, spec: str | int, is_file: bool):
        self.name = str(spec)
        self.cap = cv2.VideoCapture(spec)
        if not self.cap.isOpened():
            what = "video file" if is_file else ("camera" if isinstance(spec, int) else "stream")
            raise TlrError(f"cannot open {what} {spec}" + (" (not a video OpenCV can decode?)" if is_file else ""))
        fps = self.cap.get(cv2.CAP_PROP_FPS)
        self.fps = fps if fps and 1 <= fps <= 1000 else 30.0
        n = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT)) if is_file else 0
        self.frame_count = n if n > 0 else None
        ok, first = self.cap.read()
        if not ok or first is None:
            self.cap.release()
            raise TlrError(f"{spec}: no decodable frame (empty or corrupt {'video' if is_file else 'stream'})")
        self._first = _as_bgr(first)
        self.is_file = is_file

    def __iter__(self):
        frame, i = self._first, 0
        size = frame.shape[:2]
        while frame is not None:
            if frame.shape[:2] != size:
                raise TlrError(f"{self.name}: frame {i} is {frame.shape[1]}x{frame.shape[0]}, "
                               f"the stream started at {size[1]}x{size[0]}")
            yield i, i / self.fps, frame
            ok, nxt = self.cap.read()
            frame = _as_bgr(nxt) if ok and nxt is not None else None
            i += 1
        if self.frame_count and i < self.frame_count - 1:
            self.truncated = True
            log.warning("%s ended after %d of %d frames (truncated or corrupt)", self.name, i, self.frame_count)

    def close(self) -> None:
        self.cap.release()


class SliceSource(FrameSource):
    """Frames ``start`` to ``stop - 1`` of ``source`` (a shard of a long recording), yielded with
    indices from 0 and the source's own times. A video file is sought to ``start`` (and the
    position checked); other sources skip the frames before it without decoding them."""

    def __init__(self, source: FrameSource, start: int, stop: int):
        if not 0 <= start < stop:
            raise TlrError(f"frame range {start}-{stop} is empty")
        self.source, self.start, self.stop = source, int(start), int(stop)
        self.fps, self.name = source.fps, f"{source.name}[{start}:{stop}]"
        self.frame_count = stop - start if source.frame_count is None else max(0, min(stop, source.frame_count) - start)
        for attr in ("timestamped", "topic", "msgtype"):
            if hasattr(source, attr):
                setattr(self, attr, getattr(source, attr))

    @property
    def truncated(self) -> bool:
        return bool(getattr(self.source, "truncated", False))

    def stamp_ns(self, index: int) -> int:
        return self.source.stamp_ns(self.start + index)

    @property
    def t0_ns(self) -> int:
        return self.source.stamp_ns(self.start)

    @property
    def reordered(self) -> int:
        return getattr(self.source, "reordered", 0)

    def _items(self, lazy: bool):
        src = self.source
        if isinstance(src, VideoSource) and src.is_file and self.start > 0:
            src.cap.set(cv2.CAP_PROP_POS_FRAMES, self.start)
            if int(src.cap.get(cv2.CAP_PROP_POS_FRAMES)) != self.start:
                raise TlrError(f"{src.name}: cannot seek to frame {self.start}")
            for k in range(self.stop - self.start):
                ok, frame = src.cap.read()
                if not ok or frame is None:
                    return
                yield k, (self.start + k) / src.fps, LazyFrame(frame=_as_bgr(frame)) if lazy else _as_bgr(frame)
            return
        for i, t, frame in src.lazy():
            if i >= self.stop:
                return
            if i >= self.start:
                yield i - self.start, t, frame if lazy else frame.get()

    def __iter__(self):
        return self._items(lazy=False)

    def lazy(self):
        return self._items(lazy=True)

    def close(self) -> None:
        self.source.close()


def open_source(spec: str, fps: float = 30.0, topic: str | None = None) -> FrameSource:
    """A camera index (``"0"``), a URL (``rtsp://...``, ``http://...``), a drive recording (ROS 1
    ``.bag``, ROS 2 bag folder, ``.mcap``; ``topic`` picks its image topic), a folder of frames or
    a video file."""
    from tlr.io.recording import RecordingSource, is_recording

    path = Path(spec)
    if path.exists() and is_recording(path):
        return RecordingSource(path, topic)
    if topic is not None:
        raise TlrError(f"--topic is for drive recordings (.bag, .mcap, ROS 2 bag folders); {spec} is not one")
    if spec.isdigit():
        return VideoSource(int(spec), is_file=False)
    if "://" in spec:
        return VideoSource(spec, is_file=False)
    if not path.exists():
        raise TlrError(f"input not found: {path}")
    if path.is_dir():
        return FolderSource(path, fps)
    if path.stat().st_size == 0:
        raise TlrError(f"{path}: empty file")
    return VideoSource(str(path), is_file=True)
