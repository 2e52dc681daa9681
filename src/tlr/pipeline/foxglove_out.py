"""Results a robotics user can open: the same topics written to ``lights.mcap`` and/or served live
over the Foxglove WebSocket protocol on localhost, through the Foxglove SDK (one ``Context``,
one set of channels, an MCAP sink and/or a server sink).

Topics, every message stamped with its frame's stamp (a recording's own, else ``t`` from 0):

* ``/tlr/image``: ``foxglove.CompressedImage`` (JPEG) of every processed frame;
* ``/tlr/annotations``: ``foxglove.ImageAnnotations``: a box per light in its state's colour and
  the label ``#id state confidence [flashing]``;
* ``/tlr/traffic_lights``: ``autoware_perception_msgs/msg/TrafficLightGroupArray`` (ROS 2 CDR,
  definition embedded): one group per light, ``traffic_light_group_id`` = track id, status
  ``FLASHING`` for a flashing light;
* ``/tlr/rois``: ``tier4_perception_msgs/msg/TrafficLightRoiArray``: each light's box,
  ``traffic_light_id`` = the same track id.

``Ros2BagOutput`` writes the ROS topics alone as a ROS 2 bag (MCAP storage, ``metadata.yaml``,
written by ``rosbags``), with the frames as ``sensor_msgs/msg/CompressedImage``: what ``ros2 bag
play`` takes, since ROS 2 has no type for the Foxglove protobuf schemas of ``lights.mcap``.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tlr.errors import TlrError
from tlr.io import ros_msgs
from tlr.types import STATE_BGR, LightState

TOPICS = ("/tlr/image", "/tlr/annotations", "/tlr/traffic_lights", "/tlr/rois")
FRAME_ID = "camera"


def _colour(state: LightState, alpha: float = 1.0):
    from foxglove.messages import Color

    b, g, r = STATE_BGR[state]
    return Color(r=r / 255, g=g / 255, b=b / 255, a=alpha)


def _time(stamp_ns: int):
    from foxglove.messages import Timestamp

    return Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)


def annotations(stamp_ns: int, lights: list[dict], frame_shape) -> object:
    """``foxglove.ImageAnnotations`` for one frame's light records (``lights.jsonl``)."""
    from foxglove.messages import Color, ImageAnnotations, Point2, PointsAnnotation, PointsAnnotationType, TextAnnotation

    font = max(12.0, min(frame_shape[:2]) / 40)   # 720p: 18 px
    points, texts = [], []
    ts = _time(stamp_ns)
    for lt in lights:
        st = LightState[lt["state"].upper()]
        x1, y1, x2, y2 = lt["box"]
        points.append(PointsAnnotation(timestamp=ts, type=PointsAnnotationType.LineLoop,
                                       points=[Point2(x=x1, y=y1), Point2(x=x2, y=y1), Point2(x=x2, y=y2), Point2(x=x1, y=y2)],
                                       outline_color=_colour(st), thickness=2.0))
        label = f"#{lt['id']} {lt['state']} {lt['confidence']:.2f}" + (" flashing" if lt["flashing"] else "")
        texts.append(TextAnnotation(timestamp=ts, position=Point2(x=x1, y=max(font, y1 - 4)), text=label, font_size=font,
                                    text_color=_colour(st), background_color=Color(r=0, g=0, b=0, a=0.6)))
    return ImageAnnotations(timestamp=ts, points=points, texts=texts)


class FoxgloveOutput:
    """``FoxgloveOutput(mcap=PATH or None, port=PORT or None)``; ``write`` each frame; ``close``.
    ``port=0`` lets the system choose one (``.port`` says which)."""

    def __init__(self, mcap: str | Path | None = None, port: int | None = None, jpeg_quality: int = 85):
        import foxglove
        from foxglove.channels import CompressedImageChannel, ImageAnnotationsChannel

        self.ctx = foxglove.Context()
        self.quality = int(jpeg_quality)
        self.image = CompressedImageChannel(TOPICS[0], context=self.ctx)
        self.annotations = ImageAnnotationsChannel(TOPICS[1], context=self.ctx)
        self.lights = foxglove.Channel(TOPICS[2], message_encoding="cdr", context=self.ctx, schema=foxglove.Schema(
            name=ros_msgs.TRAFFIC_LIGHTS, encoding="ros2msg", data=ros_msgs.msgdef(ros_msgs.TRAFFIC_LIGHTS).encode()))
        self.rois = foxglove.Channel(TOPICS[3], message_encoding="cdr", context=self.ctx, schema=foxglove.Schema(
            name=ros_msgs.ROIS, encoding="ros2msg", data=ros_msgs.msgdef(ros_msgs.ROIS).encode()))
        self.writer = self.server = None
        try:
            if mcap is not None:
                self.writer = foxglove.open_mcap(str(mcap), allow_overwrite=True, context=self.ctx)
            if port is not None:
                self.server = foxglove.start_server(name="tlr", host="127.0.0.1", port=int(port), context=self.ctx)
        except Exception as e:   # a port in use, an unwritable file
            self.close()
            what = f"cannot serve the Foxglove live view on 127.0.0.1:{port}" if mcap is None or self.writer else f"cannot write {mcap}"
            raise TlrError(f"{what} ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None

    @property
    def port(self) -> int | None:
        return None if self.server is None else int(self.server.port)

    def write(self, stamp_ns: int, lights: list[dict], frame: np.ndarray | None) -> None:
        from foxglove.messages import CompressedImage

        stamp_ns = int(stamp_ns)
        if frame is not None:
            ok, jpg = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
            if ok:
                self.image.log(CompressedImage(timestamp=_time(stamp_ns), frame_id=FRAME_ID, data=jpg.tobytes(),
                                               format="jpeg"), log_time=stamp_ns)
            shape = frame.shape
        else:
            shape = (720, 1280)
        self.annotations.log(annotations(stamp_ns, lights, shape), log_time=stamp_ns)
        self.lights.log(ros_msgs.traffic_lights_cdr(stamp_ns, lights), log_time=stamp_ns)
        self.rois.log(ros_msgs.rois_cdr(stamp_ns, FRAME_ID, lights, shape[1], shape[0]), log_time=stamp_ns)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.server is not None:
            self.server.stop()
            self.server = None


class Ros2BagOutput:
    """A ROS 2 bag at ``folder``: ``/tlr/image`` (``sensor_msgs/msg/CompressedImage``, JPEG),
    ``/tlr/traffic_lights`` and ``/tlr/rois`` as above; ``write`` each frame; ``close``."""

    def __init__(self, folder: str | Path, jpeg_quality: int = 85):
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.ts = ros_msgs.typestore()
        self.quality = int(jpeg_quality)
        self.writer = Writer(Path(folder), version=8, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.image = self.writer.add_connection(TOPICS[0], "sensor_msgs/msg/CompressedImage", typestore=self.ts)
        self.lights = self.writer.add_connection(TOPICS[2], ros_msgs.TRAFFIC_LIGHTS, typestore=self.ts)
        self.rois = self.writer.add_connection(TOPICS[3], ros_msgs.ROIS, typestore=self.ts)

    def write(self, stamp_ns: int, lights: list[dict], frame: np.ndarray | None) -> None:
        T = self.ts.types
        stamp_ns = int(stamp_ns)
        shape = frame.shape if frame is not None else (720, 1280)
        if frame is not None:
            ok, jpg = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
            header = T["std_msgs/msg/Header"](stamp=ros_msgs.stamp(stamp_ns), frame_id=FRAME_ID)
            msg = T["sensor_msgs/msg/CompressedImage"](header=header,
                                                       format="jpeg", data=jpg.reshape(-1))
            self.writer.write(self.image, stamp_ns, self.ts.serialize_cdr(msg, "sensor_msgs/msg/CompressedImage"))
        self.writer.write(self.lights, stamp_ns, ros_msgs.traffic_lights_cdr(stamp_ns, lights))
        self.writer.write(self.rois, stamp_ns, ros_msgs.rois_cdr(stamp_ns, FRAME_ID, lights, shape[1], shape[0]))

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
