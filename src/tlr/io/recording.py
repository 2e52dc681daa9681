"""Drive recordings as frame sources: ROS 1 ``.bag``, ROS 2 bag folders (sqlite3 or MCAP storage)
and plain ``.mcap`` files, read with ``rosbags`` (pure Python, no ROS install); images converted
with ``rosbags-image`` (``sensor_msgs/Image`` of every common encoding, ``bayer_*`` included, and
``sensor_msgs/CompressedImage`` JPEG/PNG).

* **Topic**: the one given, else the only image topic; with several the error lists them, with
  their types and message counts.
* **Time**: each frame's stamp is its header stamp, else (a zero stamp) the message's log time.
  Frames are yielded in stamp order: a first pass reads every stamp (the messages' bytes are not
  kept) and measures how far the log order strays from it, and the second pass reorders within
  that bound, so memory holds at most that many frames. ``t`` is seconds from the first stamp;
  ``stamp_ns(i)`` gives frame ``i``'s absolute stamp (ns since the epoch), which every output
  carries.
* **Bad input** (not a recording, corrupt, no such topic, not an image topic, an image encoding
  that rosbags-image does not convert, a message that does not decode, mixed frame sizes): a
  ``TlrError`` with one line, before anything runs where it can be known then. A plain ``.mcap``
  whose end is missing is read up to the cut (``TruncatedMcap``; ``truncated`` is set, as for a
  video that ends early); a truncated ROS 1 bag, whose index is at its end, is an error.
"""

from __future__ import annotations

import heapq
import logging
from collections import Counter
from pathlib import Path
from typing import Iterator

import numpy as np

from tlr.errors import TlrError
from tlr.io.sources import FrameSource, LazyFrame, _as_bgr

log = logging.getLogger(__name__)
RECORDING_SUFFIXES = (".bag", ".mcap", ".db3")
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")


def is_recording(path: Path) -> bool:
    """A ``.bag``/``.mcap``/``.db3`` file, or a ROS 2 bag folder (one with ``metadata.yaml``)."""
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix.lower() in RECORDING_SUFFIXES


class _Connection:
    def __init__(self, topic: str, msgtype: str, channel_id: int):
        self.topic, self.msgtype, self.id, self.msgcount = topic, msgtype, channel_id, 0


class TruncatedMcap:
    """A plain ``.mcap`` file whose end is missing (a recorder that crashed or a copy cut short):
    rosbags needs the summary at the end, so its messages are streamed with the ``mcap``
    library's non-seeking reader up to where the file stops, and deserialised with the ROS 2
    type store. The parts of ``AnyReader`` that ``RecordingSource`` uses."""

    truncated = True

    def __init__(self, path: Path):
        from rosbags.typesys import Stores, get_typestore

        self.path = path
        self.typestore = get_typestore(Stores.ROS2_HUMBLE)
        self._conns: dict[int, _Connection] = {}
        self.message_count, self.start_time, self.end_time = 0, None, None
        for channel, message in self._stream():
            c = self._conns[channel.id]
            c.msgcount += 1
            self.message_count += 1
            self.start_time = message.log_time if self.start_time is None else min(self.start_time, message.log_time)
            self.end_time = message.log_time if self.end_time is None else max(self.end_time, message.log_time)
        if not self.message_count:
            raise TlrError(f"{path}: not a readable ROS bag or MCAP file (no message before the file ends)")

    def _stream(self):
        from mcap.reader import NonSeekingReader

        with open(self.path, "rb") as f:
            try:
                for schema, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                    if channel.id not in self._conns:
                        if channel.message_encoding != "cdr" or schema is None:
                            continue
                        self._conns[channel.id] = _Connection(channel.topic, schema.name, channel.id)
                    yield channel, message
            except Exception:   # the file ends inside a record: what came before is kept
                return

    @property
    def connections(self) -> list[_Connection]:
        return list(self._conns.values())

    def messages(self, connections=None):
        ids = None if connections is None else {c.id for c in connections}
        for channel, message in self._stream():
            if ids is None or channel.id in ids:
                yield self._conns[channel.id], message.log_time, message.data

    def deserialize(self, raw: bytes, msgtype: str):
        return self.typestore.deserialize_cdr(raw, msgtype)

    def close(self) -> None:
        pass


def _open_reader(path: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not path.exists():
        raise TlrError(f"input not found: {path}")
    if path.is_file() and path.stat().st_size == 0:
        raise TlrError(f"{path}: empty file")
    # a ROS 2 .db3 file is opened through its bag folder
    target = path.parent if path.suffix.lower() == ".db3" and (path.parent / "metadata.yaml").is_file() else path
    try:
        reader = AnyReader([target], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as e:   # rosbags raises its own error types for every kind of bad file
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        if path.is_file() and path.suffix.lower() == ".mcap":
            try:
                reader = TruncatedMcap(path)
            except TlrError:
                pass
            else:
                log.warning("%s: the file ends early (%s); reading the %d messages before the cut", path, msg,
                            reader.message_count)
                return reader
        raise TlrError(f"{path}: not a readable ROS bag or MCAP file ({msg})") from None
    return reader


def _stamp_ns(msg, log_time: int) -> int:
    header = getattr(msg, "header", None)
    if header is not None:
        ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
        if ns > 0:
            return ns
    return int(log_time)


def _decode(msg, where: str) -> np.ndarray:
    from rosbags.image import message_to_cvimage

    try:
        img = message_to_cvimage(msg, "bgr8")
    except Exception as e:
        why = str(e).splitlines()[0] if str(e) else ""
        if not why and hasattr(msg, "format"):
            why = f"not valid {msg.format or 'compressed'} data"
        raise TlrError(f"{where}: image does not decode ({why or type(e).__name__})") from None
    if img is None or img.size == 0:
        raise TlrError(f"{where}: image does not decode (empty)")
    img = np.ascontiguousarray(img)
    if img.dtype != np.uint8:   # 16-bit encodings: keep the top 8 bits
        img = (img >> 8).astype(np.uint8) if img.dtype == np.uint16 else np.clip(img, 0, 255).astype(np.uint8)
    return _as_bgr(img)


def image_topics(reader) -> list[tuple[str, str, int]]:
    counts: Counter = Counter()
    types: dict[str, str] = {}
    for c in reader.connections:
        if c.msgtype in IMAGE_TYPES:
            counts[c.topic] += c.msgcount
            types[c.topic] = c.msgtype
    return [(t, types[t], counts[t]) for t in sorted(counts)]


def _describe(topics) -> str:
    return "; ".join(f"{t} ({ty.rsplit('/', 1)[-1]}, {n} messages)" for t, ty, n in topics)


def inspect_recording(path: str | Path) -> dict:
    """Topics (name, type, count), start, end, duration, and each image topic's frame size
    (from its first message) and rate: what ``tlr inspect`` prints."""
    path = Path(path)
    reader = _open_reader(path)
    try:
        topics: dict[str, dict] = {}
        for c in reader.connections:
            t = topics.setdefault(c.topic, {"topic": c.topic, "type": c.msgtype, "count": 0})
            t["count"] += c.msgcount
        for topic, _, n in image_topics(reader):
            conns = [c for c in reader.connections if c.topic == topic]
            for conn, _, raw in reader.messages(connections=conns):
                img = _decode(reader.deserialize(raw, conn.msgtype), f"{path} {topic}")
                topics[topic]["image_size"] = [int(img.shape[1]), int(img.shape[0])]
                break
        start, end = int(reader.start_time or 0), int(reader.end_time or 0)
        duration = max(0, end - start) / 1e9 if reader.message_count else 0.0
        for t in topics.values():
            if "image_size" in t and duration > 0 and t["count"] > 1:
                t["rate_hz"] = round((t["count"] - 1) / duration, 2)
        return {"input": str(path), "truncated": bool(getattr(reader, "truncated", False)),
                "messages": int(reader.message_count), "start_ns": start if reader.message_count else None,
                "end_ns": end if reader.message_count else None, "duration_s": round(duration, 3),
                "topics": sorted(topics.values(), key=lambda t: t["topic"])}
    finally:
        reader.close()


class RecordingSource(FrameSource):
    """The frames of one image topic of a recording, in stamp order (see the module docstring)."""

    timestamped = True

    def __init__(self, path: str | Path, topic: str | None = None):
        self.path = Path(path)
        self.name = str(self.path)
        self.reader = _open_reader(self.path)
        self.truncated = bool(getattr(self.reader, "truncated", False))
        try:
            self._choose_topic(topic)
            self._first_pass()
        except BaseException:
            self.reader.close()
            raise

    def _choose_topic(self, topic: str | None) -> None:
        images = image_topics(self.reader)
        if topic is None:
            if len(images) != 1:
                if not images:
                    all_topics = sorted({f"{c.topic} ({c.msgtype})" for c in self.reader.connections})
                    raise TlrError(f"{self.path}: no image topic (sensor_msgs/Image or CompressedImage); "
                                   f"topics: {', '.join(all_topics) or 'none'}")
                raise TlrError(f"{self.path}: {len(images)} image topics, choose one with --topic: {_describe(images)}")
            topic = images[0][0]
        conns = [c for c in self.reader.connections if c.topic == topic]
        if not conns:
            raise TlrError(f"{self.path}: no topic {topic}; image topics: {_describe(images) or 'none'}")
        if conns[0].msgtype not in IMAGE_TYPES:
            raise TlrError(f"{self.path}: {topic} is {conns[0].msgtype}, not an image topic; "
                           f"image topics: {_describe(images) or 'none'}")
        self.topic, self.msgtype, self.conns = topic, conns[0].msgtype, conns

    def _first_pass(self) -> None:
        stamps = []
        try:
            for conn, log_time, raw in self.reader.messages(connections=self.conns):
                stamps.append(_stamp_ns(self.reader.deserialize(raw, conn.msgtype), log_time))
        except TlrError:
            raise
        except Exception as e:
            raise TlrError(f"{self.path}: {self.topic}: corrupt recording ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
        if not stamps:
            raise TlrError(f"{self.path}: {self.topic} has no messages")
        order = sorted(range(len(stamps)), key=lambda k: (stamps[k], k))   # stable: equal stamps keep log order
        rank = {k: r for r, k in enumerate(order)}
        self._window = max(0, max(k - rank[k] for k in range(len(stamps))))   # how far a frame arrives late
        self.reordered = sum(1 for k in range(len(stamps)) if rank[k] != k)     # frames not in log order
        self._stamps = [stamps[k] for k in order]
        self.t0_ns = self._stamps[0]
        self.frame_count = len(stamps)
        span = (self._stamps[-1] - self._stamps[0]) / 1e9
        self.fps = (len(stamps) - 1) / span if span > 0 and len(stamps) > 1 else 30.0
        if self._window:
            log.info("%s: %s: log order differs from stamp order by up to %d messages; reordered",
                     self.path, self.topic, self._window)

    def stamp_ns(self, index: int) -> int:
        return self._stamps[index]

    def _raw_in_stamp_order(self) -> Iterator[tuple[int, object]]:
        """(stamp, message), ordered by stamp, holding at most ``window + 1`` messages."""
        heap: list = []
        try:
            for k, (conn, log_time, raw) in enumerate(self.reader.messages(connections=self.conns)):
                msg = self.reader.deserialize(raw, conn.msgtype)
                heapq.heappush(heap, (_stamp_ns(msg, log_time), k, msg))
                if len(heap) > self._window:
                    s, _, m = heapq.heappop(heap)
                    yield s, m
        except TlrError:
            raise
        except Exception as e:
            raise TlrError(f"{self.path}: {self.topic}: corrupt recording ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
        while heap:
            s, _, m = heapq.heappop(heap)
            yield s, m

    def _frames(self, lazy: bool):
        size = None
        for i, (stamp, msg) in enumerate(self._raw_in_stamp_order()):
            where = f"{self.path} {self.topic} message {i}"

            def load(msg=msg, where=where):
                nonlocal size
                frame = _decode(msg, where)
                if size is None:
                    size = frame.shape[:2]
                elif frame.shape[:2] != size:
                    raise TlrError(f"{where}: frame size {frame.shape[1]}x{frame.shape[0]} differs from the first "
                                   f"frame's {size[1]}x{size[0]}")
                return frame

            t = (stamp - self.t0_ns) / 1e9
            yield i, t, (LazyFrame(load=load) if lazy else load())

    def __iter__(self):
        return self._frames(lazy=False)

    def lazy(self):
        """Messages are read in order; each image is decoded only when a thread takes it."""
        return self._frames(lazy=True)

    def close(self) -> None:
        if self.reader is not None:
            self.reader.close()
            self.reader = None


def write_recording(path: str | Path, frames, stamps_ns, *, topic: str = "/camera/image_raw",
                    kind: str = "compressed", encoding: str = "bgr8", storage: str = "mcap",
                    log_times_ns=None) -> Path:
    """Write BGR ``frames`` with their stamps as a drive recording, with ``rosbags``' writers:
    ``storage`` ``"mcap"`` or ``"sqlite3"`` (a ROS 2 bag folder at ``path``) or ``"ros1"`` (a
    ``.bag`` file); ``kind`` ``"compressed"`` (JPEG ``sensor_msgs/CompressedImage``) or ``"raw"``
    (``sensor_msgs/Image`` in ``encoding``: bgr8, rgb8, mono8 or bayer_rggb8). Each message's log
    time is its stamp unless ``log_times_ns`` says otherwise (messages are written in that
    order). For tests, and to turn frames into a recording."""
    import cv2
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    ts = get_typestore(Stores.ROS1_NOETIC if storage == "ros1" else Stores.ROS2_HUMBLE)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    msgtype = IMAGE_TYPES[1] if kind == "compressed" else IMAGE_TYPES[0]
    stamps_ns = [int(v) for v in stamps_ns]
    logs = stamps_ns if log_times_ns is None else [int(v) for v in log_times_ns]
    items = sorted(zip(logs, range(len(stamps_ns))), key=lambda x: x[0])
    frames = list(frames)

    def message(frame, stamp):
        header = Header(stamp=Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000), frame_id="camera",
                        **({"seq": 0} if storage == "ros1" else {}))
        if kind == "compressed":
            ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 90])
            return T[msgtype](header=header, format="jpeg", data=buf.reshape(-1))
        if encoding == "rgb8":
            img = frame[:, :, ::-1]
        elif encoding == "mono8":
            img = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        elif encoding == "bayer_rggb8":   # R G / G B mosaic of the frame
            img = np.empty(frame.shape[:2], np.uint8)
            img[0::2, 0::2], img[0::2, 1::2] = frame[0::2, 0::2, 2], frame[0::2, 1::2, 1]
            img[1::2, 0::2], img[1::2, 1::2] = frame[1::2, 0::2, 1], frame[1::2, 1::2, 0]
        else:
            img = frame
        img = np.ascontiguousarray(img)
        channels = 1 if img.ndim == 2 else 3
        return T[msgtype](header=header, height=img.shape[0], width=img.shape[1], encoding=encoding, is_bigendian=0,
                          step=img.shape[1] * channels, data=img.reshape(-1))

    if storage == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        with Writer1(path) as w:
            conn = w.add_connection(topic, msgtype, typestore=ts)
            for log_time, k in items:
                w.write(conn, log_time, ts.serialize_ros1(message(frames[k], stamps_ns[k]), msgtype))
        return path
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=8, storage_plugin=plugin) as w:
        conn = w.add_connection(topic, msgtype, typestore=ts)
        for log_time, k in items:
            w.write(conn, log_time, ts.serialize_cdr(message(frames[k], stamps_ns[k]), msgtype))
    return path
