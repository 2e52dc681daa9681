"""Drive recordings in (ROS 1 bag, ROS 2 bag sqlite3/MCAP, plain MCAP), Foxglove/Autoware out."""

import json
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import OracleDetector
from tlr.errors import TlrError
from tlr.io.files import read_image
from tlr.io.recording import inspect_recording, write_recording
from tlr.io.sources import open_source
from tlr.pipeline.config import PipelineConfig
from tlr.pipeline.run import run_pipeline

T0 = 1_700_000_000_000_000_000


def smooth_frames(n, h=48, w=64):
    """Frames a JPEG keeps close: a colour ramp, a different shade per frame."""
    y, x = np.mgrid[0:h, 0:w]
    return [np.dstack([(x * 3 + 10 * i) % 256, (y * 4) % 256, np.full_like(x, 20 * i % 256)]).astype(np.uint8)
            for i in range(n)]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3", "ros1"])
@pytest.mark.parametrize("kind,encoding", [("compressed", "bgr8"), ("raw", "bgr8"), ("raw", "rgb8"), ("raw", "mono8"),
                                           ("raw", "bayer_rggb8")])
def test_every_storage_and_encoding_reads_back(tmp_path, storage, kind, encoding):
    frames = smooth_frames(4)
    stamps = [T0 + k * 50_000_000 for k in range(4)]
    path = write_recording(tmp_path / ("rec.bag" if storage == "ros1" else "rec"), frames, stamps, kind=kind,
                           encoding=encoding, storage=storage)
    src = open_source(str(path))
    got = list(src)
    src.close()
    assert [i for i, _, _ in got] == [0, 1, 2, 3]
    assert [round(t, 6) for _, t, _ in got] == [0.0, 0.05, 0.1, 0.15]
    assert src.fps == pytest.approx(20.0)
    for (_, _, frame), want in zip(got, frames):
        assert frame.shape == want.shape and frame.dtype == np.uint8
        if encoding == "mono8":
            want = cv2.cvtColor(cv2.cvtColor(want, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
        tol = {"compressed": 6, "bayer_rggb8": 12}.get(kind if kind == "compressed" else encoding, 0.5)
        assert np.abs(frame.astype(int) - want.astype(int)).mean() <= tol


def test_plain_mcap_file_and_db3_file_are_sources(tmp_path):
    write_recording(tmp_path / "m", smooth_frames(2), [T0, T0 + 10**8])
    write_recording(tmp_path / "s", smooth_frames(2), [T0, T0 + 10**8], storage="sqlite3")
    for path in (next((tmp_path / "m").glob("*.mcap")), next((tmp_path / "s").glob("*.db3"))):
        src = open_source(str(path))
        assert src.frame_count == 2 and src.stamp_ns(1) == T0 + 10**8
        src.close()


def test_frames_follow_their_stamps_not_the_log_order(tmp_path):
    """Messages logged out of order (and one with a zero header stamp, which falls back to its log
    time) come out in stamp order; t counts from the first stamp."""
    frames = smooth_frames(6)
    logs = [T0 + 10 * k for k in range(6)]
    stamps = [T0 + k * 10**8 for k in (0, 3, 1, 2, 5, 4)]   # 100 ms apart, logged shuffled
    write_recording(tmp_path / "r", frames, stamps, log_times_ns=logs)
    src = open_source(str(tmp_path / "r"))
    got = list(src)
    src.close()
    assert [round(t, 3) for _, t, _ in got] == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5] and src.reordered == 5
    for (_, _, frame), k in zip(got, [0, 2, 3, 1, 5, 4]):   # the frames by stamp
        assert np.abs(frame.astype(int) - frames[k].astype(int)).mean() < 6

    # a zero header stamp: the log time stands in
    write_recording(tmp_path / "z", smooth_frames(2), [0, 0], log_times_ns=[T0, T0 + 2 * 10**8])
    src = open_source(str(tmp_path / "z"))
    assert [round(t, 3) for _, t, _ in src] == [0.0, 0.2] and src.stamp_ns(0) == T0
    src.close()


def _two_topic_bag(path: Path, garbage_at: int | None = None) -> Path:
    """Two compressed image topics and a string topic; ``garbage_at``: only the front topic, with
    that message's JPEG bytes replaced by garbage."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    with Writer(path, version=8) as w:
        topics = (("/front/image_raw/compressed", 3),) if garbage_at is not None else \
            (("/front/image_raw/compressed", 3), ("/rear/image_raw/compressed", 2))
        for topic, n in topics:
            c = w.add_connection(topic, "sensor_msgs/msg/CompressedImage", typestore=ts)
            for k in range(n):
                ok, jpg = cv2.imencode(".jpg", smooth_frames(1)[0])
                if k == garbage_at:
                    jpg = np.frombuffer(b"not a jpeg at all" * 5, np.uint8)
                msg = T["sensor_msgs/msg/CompressedImage"](
                    header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=100 + k, nanosec=0),
                                                    frame_id="cam"), format="jpeg", data=jpg.reshape(-1))
                w.write(c, (100 + k) * 10**9, ts.serialize_cdr(msg, "sensor_msgs/msg/CompressedImage"))
        if garbage_at is None:
            c = w.add_connection("/gps", "std_msgs/msg/String", typestore=ts)
            w.write(c, 100 * 10**9, ts.serialize_cdr(T["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"))
    return path


def test_topic_choice_and_its_errors(tmp_path):
    bag = _two_topic_bag(tmp_path / "two")
    with pytest.raises(TlrError) as e:
        open_source(str(bag))
    msg = str(e.value)
    assert "2 image topics" in msg and "/front/image_raw/compressed (CompressedImage, 3 messages)" in msg \
        and "/rear/image_raw/compressed (CompressedImage, 2 messages)" in msg and "\n" not in msg
    src = open_source(str(bag), topic="/rear/image_raw/compressed")
    assert src.frame_count == 2
    src.close()
    with pytest.raises(TlrError, match="no topic /nope"):
        open_source(str(bag), topic="/nope")
    with pytest.raises(TlrError, match="/gps is std_msgs/msg/String, not an image topic"):
        open_source(str(bag), topic="/gps")
    with pytest.raises(TlrError, match="--topic is for drive recordings"):
        open_source(str(tmp_path), topic="/x")

    info = inspect_recording(bag)
    assert info["messages"] == 6 and info["duration_s"] == pytest.approx(2.0)
    by = {t["topic"]: t for t in info["topics"]}
    assert by["/front/image_raw/compressed"]["count"] == 3 and by["/front/image_raw/compressed"]["image_size"] == [64, 48]
    assert by["/gps"]["type"] == "std_msgs/msg/String" and "image_size" not in by["/gps"]


def tlr(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "tlr.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_bad_recordings_fail_in_one_line(tmp_path):
    (tmp_path / "junk.bag").write_bytes(b"#ROSBAG V2.0\n" + b"\x00garbage" * 20)
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + b"nonsense" * 20)
    (tmp_path / "empty.mcap").write_bytes(b"")
    good = write_recording(tmp_path / "good", smooth_frames(3), [T0, T0 + 10**8, T0 + 2 * 10**8])
    cut = tmp_path / "cut.mcap"                 # cut inside its only chunk: nothing before the cut decodes
    data = next(good.glob("*.mcap")).read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    _two_topic_bag(tmp_path / "badjpeg", garbage_at=1)
    write_recording(tmp_path / "sizes", [np.zeros((48, 64, 3), np.uint8), np.zeros((40, 64, 3), np.uint8)],
                    [T0, T0 + 10**8], kind="raw")
    _odd_encoding_bag(tmp_path / "yuv10")
    for name in ("junk.bag", "junk.mcap", "empty.mcap", "cut.mcap", "badjpeg", "sizes", "yuv10"):
        r = tlr("run", str(tmp_path / name), "--out", str(tmp_path / f"out_{name}"))
        assert r.returncode != 0
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and name in lines[0] and "Traceback" not in r.stderr, r.stderr
        assert not (tmp_path / f"out_{name}").exists()
    r = tlr("inspect", str(tmp_path / "junk.bag"))
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1
    r = tlr("run", str(tmp_path / "yuv10"), "--out", str(tmp_path / "o"))
    assert "yuv10" in r.stderr and "weird10" in r.stderr       # the encoding is named
    r = tlr("run", str(tmp_path / "sizes"), "--out", str(tmp_path / "o"))
    assert "differs from the first" in r.stderr


def _odd_encoding_bag(path: Path) -> Path:
    """One sensor_msgs/Image in an encoding no converter knows."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    with Writer(path, version=8) as w:
        c = w.add_connection("/cam", "sensor_msgs/msg/Image", typestore=ts)
        msg = T["sensor_msgs/msg/Image"](header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=100, nanosec=0), frame_id="cam"), height=4, width=4, encoding="weird10", is_bigendian=0, step=8,
            data=np.zeros(32, np.uint8))
        w.write(c, 100 * 10**9, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))
    return path


def test_a_truncated_mcap_is_read_up_to_the_cut(tmp_path):
    """A recorder that died mid-file: the chunks before the cut are processed, the summary says
    truncated, the run succeeds (as for a truncated video) and warns how many frames decoded."""
    frames = smooth_frames(20, 240, 320)
    good = write_recording(tmp_path / "good", frames, [T0 + k * 10**8 for k in range(20)], kind="raw")
    data = next(good.glob("*.mcap")).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    r = tlr("run", str(cut), "--out", str(tmp_path / "out"), "--no-video")
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["truncated"] and 3 <= summary["frames_read"] < 20, summary["frames_read"]
    assert f"outputs cover the {summary['frames_read']} frames that decoded" in r.stdout
    assert json.loads(tlr("inspect", str(cut), "--json").stdout)["truncated"] is True


@pytest.fixture(scope="module")
def synth_recording(tmp_path_factory):
    """The synthetic clip as an MCAP recording (raw bgr8) at an uneven ~15 fps, stamped in 2023."""
    from tlr.datasets import read_dataset
    from tlr.synth.generator import SynthConfig, write_synth

    out = tmp_path_factory.mktemp("rec")
    write_synth(SynthConfig(width=640, height=360, frames=30, seed=4, vibration_deg=0.1), out / "clip")
    samples = read_dataset(out / "clip" / "labels.csv")
    frames = [read_image(s.image) for s in samples]
    gaps = [66_000_000 + (k % 3) * 2_000_000 for k in range(len(frames))]
    stamps = list(T0 + np.cumsum([0] + gaps[:-1]))
    path = write_recording(out / "drive", frames, stamps, topic="/camera/image_raw", kind="raw")   # exact: the oracle
    return path, samples, stamps


def _read_mcap(path: Path) -> dict:
    """Every message of ``path``, decoded with the MCAP libraries' own decoders (ROS 2 CDR from the
    embedded definitions; protobuf for the Foxglove schemas)."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoder
    from mcap_ros2.decoder import DecoderFactory as Ros2Decoder

    out: dict = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[Ros2Decoder(), ProtobufDecoder()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((schema.name, message.log_time, decoded))
    return out


def test_recording_to_mcap_for_foxglove_and_autoware(tmp_path, synth_recording):
    """A recording in: lights.mcap written by default, its four topics decoded back with the MCAP
    readers, every message at its frame's stamp, the Autoware message and the ROIs equal to
    lights.jsonl, and a frame rendered from the MCAP's own image and annotation messages shows
    each light's box in its state's colour."""
    path, samples, stamps = synth_recording
    summary = run_pipeline(str(path), tmp_path / "out", PipelineConfig(), detector=OracleDetector(samples))
    assert summary["recording"] == {"topic": "/camera/image_raw", "type": "sensor_msgs/msg/Image",
                                    "start_stamp_ns": stamps[0], "end_stamp_ns": stamps[-1], "reordered_frames": 0}
    records = [json.loads(line) for line in (tmp_path / "out" / "lights.jsonl").read_text().splitlines()]
    assert [r["stamp_ns"] for r in records] == stamps
    assert [r["timestamp"] for r in records] == [round((s - stamps[0]) / 1e9, 4) for s in stamps]
    assert sum(len(r["lights"]) for r in records) > 20

    msgs = _read_mcap(tmp_path / "out" / "lights.mcap")
    assert set(msgs) == {"/tlr/image", "/tlr/annotations", "/tlr/traffic_lights", "/tlr/rois"}
    for topic, items in msgs.items():
        assert [t for _, t, _ in items] == stamps, topic
    assert msgs["/tlr/image"][0][0] == "foxglove.CompressedImage"
    assert msgs["/tlr/traffic_lights"][0][0] == "autoware_perception_msgs/msg/TrafficLightGroupArray"
    assert msgs["/tlr/rois"][0][0] == "tier4_perception_msgs/msg/TrafficLightRoiArray"
    for rec, (_, _, tl), (_, _, rois), (_, _, ann) in zip(records, msgs["/tlr/traffic_lights"], msgs["/tlr/rois"],
                                                           msgs["/tlr/annotations"]):
        assert tl.stamp.sec * 10**9 + tl.stamp.nanosec == rec["stamp_ns"]
        assert [g.traffic_light_group_id for g in tl.traffic_light_groups] == [lt["id"] for lt in rec["lights"]]
        for g, lt in zip(tl.traffic_light_groups, rec["lights"]):
            assert [(e.color, e.shape, e.status) for e in g.elements] == \
                [(e["color"], e["shape"], e["status"]) for e in lt["elements"]]
        assert [r.traffic_light_id for r in rois.rois] == [lt["id"] for lt in rec["lights"]]
        for r, lt in zip(rois.rois, rec["lights"]):
            assert abs(r.roi.x_offset - lt["box"][0]) <= 1 and abs(r.roi.y_offset - lt["box"][1]) <= 1
        assert len(ann.points) == len(ann.texts) == len(rec["lights"])
        for p, t, lt in zip(ann.points, ann.texts, rec["lights"]):
            assert (p.points[0].x, p.points[0].y) == pytest.approx(lt["box"][:2], abs=0.01)
            assert t.text.startswith(f"#{lt['id']} {lt['state']} ")

    # render the frame with most lights from the MCAP's own messages
    k = max(range(len(records)), key=lambda j: len(records[j]["lights"]))
    img = cv2.imdecode(np.frombuffer(msgs["/tlr/image"][k][2].data, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (360, 640, 3)
    for p in msgs["/tlr/annotations"][k][2].points:
        pts = np.array([[q.x, q.y] for q in p.points], np.int32)
        colour = tuple(int(round(255 * c)) for c in (p.outline_color.b, p.outline_color.g, p.outline_color.r))
        cv2.polylines(img, [pts], True, colour, 2)
        x1, y1 = pts[0]
        assert tuple(int(v) for v in img[y1, min(x1 + 2, 639)]) == colour   # the box is drawn where the light is
    cv2.imwrite(str(tmp_path / "from_mcap.png"), img)


def test_ros2_bag_for_ros2_bag_play(tmp_path, synth_recording):
    """--ros2-bag: the ROS topics alone as a standard ROS 2 bag (metadata.yaml + MCAP storage),
    which a ROS reader (rosbags, strict about the ros2 profile) opens and decodes."""
    from rosbags.highlevel import AnyReader

    path, samples, stamps = synth_recording
    run_pipeline(str(path), tmp_path / "out", PipelineConfig(), detector=OracleDetector(samples), video=False,
                 ros2_bag=True)
    records = [json.loads(line) for line in (tmp_path / "out" / "lights.jsonl").read_text().splitlines()]
    bag = tmp_path / "out" / "ros2"
    assert (bag / "metadata.yaml").is_file()
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {"/tlr/image": "sensor_msgs/msg/CompressedImage",
                         "/tlr/traffic_lights": "autoware_perception_msgs/msg/TrafficLightGroupArray",
                         "/tlr/rois": "tier4_perception_msgs/msg/TrafficLightRoiArray"}
        conns = [c for c in reader.connections if c.topic == "/tlr/traffic_lights"]
        got = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(connections=conns)]
    assert [t for t, _ in got] == stamps
    assert [[g.traffic_light_group_id for g in m.traffic_light_groups] for _, m in got] == \
        [[lt["id"] for lt in r["lights"]] for r in records]


def test_mcap_off_and_on(tmp_path, synth_recording, synth_clip):
    path, samples, _ = synth_recording
    run_pipeline(str(path), tmp_path / "a", PipelineConfig(), detector=OracleDetector(samples), mcap=False, video=False)
    assert not (tmp_path / "a" / "lights.mcap").exists()
    clip, clip_samples = synth_clip
    run_pipeline(str(clip / "frames"), tmp_path / "b", PipelineConfig(), detector=OracleDetector(clip_samples),
                 mcap=True, video=False)
    msgs = _read_mcap(tmp_path / "b" / "lights.mcap")
    assert len(msgs["/tlr/image"]) == len(clip_samples)
    assert [t for _, t, _ in msgs["/tlr/image"]][:3] == [0, round(1e9 / 30), round(2e9 / 30)]   # t from 0


def test_live_mode_paces_a_recording_by_its_stamps(tmp_path):
    frames = smooth_frames(8, 96, 128)
    stamps = [T0 + int(s * 1e9) for s in (0, 0.05, 0.1, 0.15, 0.2, 0.7, 0.75, 0.8)]   # a half-second gap
    write_recording(tmp_path / "r", frames, stamps)
    t0 = time.perf_counter()
    summary = run_pipeline(str(tmp_path / "r"), tmp_path / "out", PipelineConfig(), live=True, video=False,
                           detector=OracleDetector([]))
    wall = time.perf_counter() - t0
    assert wall >= 0.8
    assert summary["frames_read"] == 8
    records = [json.loads(line) for line in (tmp_path / "out" / "lights.jsonl").read_text().splitlines()]
    assert all(r["stamp_ns"] in stamps for r in records)
    # the gap itself: pacing by index at the mean rate (8.75 fps) would offer a frame every 0.11 s
    import tlr

    arrived = [time.perf_counter() for _ in tlr.Recognizer(detector=OracleDetector([])).run(str(tmp_path / "r"), live=True)]
    gaps = np.diff(arrived[1:])                  # (the first result also waits for the start)
    assert len(arrived) == 8 and gaps.max() >= 0.35 and np.median(gaps) < 0.2, gaps


def test_api_takes_recordings(tmp_path, synth_recording):
    import tlr

    path, samples, stamps = synth_recording
    rec = tlr.Recognizer(detector=OracleDetector(samples))
    results = list(rec.run(str(path), topic="/camera/image_raw"))
    assert [r.stamp_ns for r in results] == stamps
    assert results[5].t == pytest.approx((stamps[5] - stamps[0]) / 1e9)
    assert sum(len(r.lights) for r in results) > 20


def _protobuf_class(channel: dict):
    """The message class of an advertised protobuf channel, from its FileDescriptorSet."""
    import base64

    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def _ws_messages(port: int, topic: str, want: int, timeout: float = 60.0) -> list:
    """Connect to the Foxglove WebSocket server, subscribe to ``topic``, return the first ``want``
    messages (binary opcode 1: subscription id, log time, payload), decoded."""
    from websockets.sync.client import connect

    deadline = time.monotonic() + timeout
    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], open_timeout=10) as ws:
        channel = cls = None
        got = []
        while time.monotonic() < deadline and len(got) < want:
            msg = ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            if isinstance(msg, str):
                m = json.loads(msg)
                if m.get("op") == "advertise" and channel is None:
                    for ch in m["channels"]:
                        if ch["topic"] == topic:
                            channel, cls = ch["id"], _protobuf_class(ch)
                            assert ch["encoding"] == "protobuf" and ch["schemaName"] == "foxglove.ImageAnnotations"
                            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channel}]}))
            elif msg[0] == 1 and int.from_bytes(msg[1:5], "little") == 7:
                got.append(cls.FromString(msg[13:]))
        return got


def test_foxglove_live_view_serves_annotations_and_stops_with_the_run(tmp_path, synth_recording):
    """A WebSocket client on 127.0.0.1 subscribes to /tlr/annotations while a live run plays a
    recording at its own pace, and receives the lights as they are recognised; the server is
    gone when the run ends."""
    pytest.importorskip("websockets")
    import queue
    import socket
    import threading

    path, samples, stamps = synth_recording
    slow = write_recording(tmp_path / "slow", [read_image(s.image) for s in samples],
                           [stamps[0] + k * 150_000_000 for k in range(len(samples))], kind="raw")   # 4.5 s
    ports: queue.Queue = queue.Queue()
    failure = []

    def run():
        try:
            run_pipeline(str(slow), tmp_path / "out", PipelineConfig(), live=True, video=False, mcap=False,
                         detector=OracleDetector(samples), foxglove_port=0, serving=ports.put)
        except BaseException as e:
            failure.append(e)

    worker = threading.Thread(target=run)
    worker.start()
    try:
        port = ports.get(timeout=60)
        messages = _ws_messages(port, "/tlr/annotations", want=15)
    finally:
        worker.join(timeout=120)
    assert not failure, failure
    assert len(messages) == 15
    texts = [t.text for m in messages for t in m.texts]
    assert len(texts) >= 5 and all(t.startswith("#") for t in texts)     # lights, labelled, arrive live
    assert len({m.timestamp.seconds * 10**9 + m.timestamp.nanos for m in messages}) == 15
    with pytest.raises(OSError):   # the server stopped with the run
        socket.create_connection(("127.0.0.1", port), timeout=1).close()


@pytest.mark.skipif(not Path(__import__("tlr.detector.runtime", fromlist=["DEFAULT_MODEL"]).DEFAULT_MODEL).exists(),
                    reason="no shipped model")
def test_cli_run_on_a_recording_with_the_live_view(tmp_path, synth_recording):
    path, _, _ = synth_recording
    r = tlr("run", str(path), "--out", str(tmp_path / "out"), "--foxglove", "0", "--no-video")
    assert r.returncode == 0, r.stderr
    assert "Foxglove live view: ws://127.0.0.1:" in r.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["lights.jsonl", "lights.mcap", "summary.json",
                                                                     "tracks.mot.txt"]
    r = tlr("inspect", str(path))
    assert r.returncode == 0 and "/camera/image_raw  sensor_msgs/msg/Image  30" in r.stdout and "640x360" in r.stdout


def test_detections_convert_to_and_from_supervision():
    sv = pytest.importorskip("supervision")
    from tlr.types import Detections, LightState

    d = Detections(np.array([[1, 2, 10, 30], [50, 5, 60, 40]], np.float32), score=[0.9, 0.6],
                   state=[LightState.RED, LightState.RED_YELLOW], track_id=[3, 8], flashing=[False, True],
                   data={"age": np.array([4, 9])})
    s = d.to_supervision()
    assert isinstance(s, sv.Detections) and len(s) == 2
    assert s.class_id.tolist() == [0, 5] and s.tracker_id.tolist() == [3, 8] and s.data["flashing"].tolist() == [False, True]
    assert s.data["state"].tolist() == ["red", "red_yellow"]
    back = Detections.from_supervision(s)
    assert np.array_equal(back.xyxy, d.xyxy) and back.state.tolist() == d.state.tolist()
    assert back.track_id.tolist() == [3, 8] and back.flashing.tolist() == [False, True] and back.data["age"].tolist() == [4, 9]
    untracked = Detections.from_supervision(sv.Detections(xyxy=np.array([[0, 0, 5, 9]], np.float32)))
    assert untracked.track_id.tolist() == [-1] and untracked.states == [LightState.UNKNOWN]
    with pytest.raises(ValueError, match="class_id 9"):
        Detections.from_supervision(sv.Detections(xyxy=np.array([[0, 0, 5, 9]], np.float32), class_id=np.array([9])))
