"""The ROS 2 messages ``tlr`` publishes, registered in a ``rosbags`` typestore so that they are
serialised as CDR and their full definitions (``ros2msg``, dependencies included) are generated
by the library, not by hand:

* ``autoware_perception_msgs/msg/TrafficLightGroupArray``: the recognised lights, one group per
  tracked light, ``traffic_light_group_id`` = the track id, each element's colour/shape/status
  (``FLASHING`` for a flashing light)/confidence as in ``lights.jsonl``. The definition is
  autoware_msgs' current one, whose ``TrafficLightGroup`` has a ``predictions`` list (written
  empty).
* ``tier4_perception_msgs/msg/TrafficLightRoiArray``: each light's box, ``traffic_light_id`` = the
  same track id; Autoware publishes the boxes of its lights this way, beside their states.
"""

from __future__ import annotations

from functools import lru_cache

TRAFFIC_LIGHTS = "autoware_perception_msgs/msg/TrafficLightGroupArray"
ROIS = "tier4_perception_msgs/msg/TrafficLightRoiArray"

# interface definitions (the .msg files' fields and constants), in field order
_MSGS = {
    "autoware_perception_msgs/msg/TrafficLightElement": """
uint8 UNKNOWN=0
uint8 RED=1
uint8 AMBER=2
uint8 GREEN=3
uint8 WHITE=4
uint8 CIRCLE=1
uint8 LEFT_ARROW=2
uint8 RIGHT_ARROW=3
uint8 UP_ARROW=4
uint8 UP_LEFT_ARROW=5
uint8 UP_RIGHT_ARROW=6
uint8 DOWN_ARROW=7
uint8 DOWN_LEFT_ARROW=8
uint8 DOWN_RIGHT_ARROW=9
uint8 CROSS=10
uint8 SOLID_OFF=1
uint8 SOLID_ON=2
uint8 FLASHING=3
uint8 color
uint8 shape
uint8 status
float32 confidence
""",
    "autoware_perception_msgs/msg/PredictedTrafficLightState": """
string INFORMATION_SOURCE_LOCAL_PERCEPTION=LOCAL_PERCEPTION
builtin_interfaces/Time predicted_stamp
autoware_perception_msgs/TrafficLightElement[] simultaneous_elements
float32 reliability
string information_source
""",
    "autoware_perception_msgs/msg/TrafficLightGroup": """
int64 traffic_light_group_id
autoware_perception_msgs/TrafficLightElement[] elements
autoware_perception_msgs/PredictedTrafficLightState[] predictions
""",
    TRAFFIC_LIGHTS: """
builtin_interfaces/Time stamp
autoware_perception_msgs/TrafficLightGroup[] traffic_light_groups
""",
    "tier4_perception_msgs/msg/TrafficLightRoi": """
uint8 CAR_TRAFFIC_LIGHT=0
uint8 PEDESTRIAN_TRAFFIC_LIGHT=1
sensor_msgs/RegionOfInterest roi
int64 traffic_light_id
uint8 traffic_light_type
""",
    ROIS: """
std_msgs/Header header
tier4_perception_msgs/TrafficLightRoi[] rois
""",
}


@lru_cache(maxsize=1)
def typestore():
    """A ROS 2 Humble typestore with the messages above registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name, text in _MSGS.items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    return ts


def msgdef(name: str) -> str:
    """The full ``ros2msg`` definition of ``name`` with its dependencies, as MCAP schemas carry it."""
    return typestore().generate_msgdef(name, ros_version=2)[0]


def stamp(stamp_ns: int):
    """A ``builtin_interfaces/msg/Time`` of ``stamp_ns`` (ns since the epoch)."""
    return typestore().types["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def traffic_lights_cdr(stamp_ns: int, lights: list[dict]) -> bytes:
    """``lights``: ``lights.jsonl``'s light records (id, elements)."""
    ts = typestore()
    T = ts.types
    Group, Element, Array = (T["autoware_perception_msgs/msg/TrafficLightGroup"],
                             T["autoware_perception_msgs/msg/TrafficLightElement"], T[TRAFFIC_LIGHTS])
    groups = [Group(traffic_light_group_id=int(lt["id"]),
                    elements=[Element(color=e["color"], shape=e["shape"], status=e["status"],
                                      confidence=float(e["confidence"])) for e in lt["elements"]],
                    predictions=[]) for lt in lights]
    msg = Array(stamp=stamp(stamp_ns), traffic_light_groups=groups)
    return bytes(ts.serialize_cdr(msg, TRAFFIC_LIGHTS))


def rois_cdr(stamp_ns: int, frame_id: str, lights: list[dict], width: int, height: int) -> bytes:
    """Each light's box, clipped to the frame, as a ``RegionOfInterest``."""
    ts = typestore()
    T = ts.types
    Header, Roi, Region, Array = (T["std_msgs/msg/Header"], T["tier4_perception_msgs/msg/TrafficLightRoi"],
                                  T["sensor_msgs/msg/RegionOfInterest"], T[ROIS])
    rois = []
    for lt in lights:
        x1, y1, x2, y2 = lt["box"]
        x1, y1 = int(max(0, min(width - 1, x1))), int(max(0, min(height - 1, y1)))
        x2, y2 = int(max(x1 + 1, min(width, round(x2)))), int(max(y1 + 1, min(height, round(y2))))
        rois.append(Roi(roi=Region(x_offset=x1, y_offset=y1, height=y2 - y1, width=x2 - x1, do_rectify=False),
                        traffic_light_id=int(lt["id"]), traffic_light_type=0))
    msg = Array(header=Header(stamp=stamp(stamp_ns), frame_id=frame_id), rois=rois)
    return bytes(ts.serialize_cdr(msg, ROIS))
