import numpy as np
import pytest

from tlr import boxes
from tlr.types import Detections, LightState


def test_detections_validation_and_indexing():
    d = Detections(np.array([[0, 0, 10, 20], [5, 5, 6, 9]]), score=[0.9, 0.2], state=[0, 2],
                   data={"class_scores": np.eye(2, 4)})
    assert d.xyxy.dtype == np.float32 and d.track_id.tolist() == [-1, -1]
    strong = d[d.score > 0.5]
    assert len(strong) == 1 and strong.state.tolist() == [0] and strong.data["class_scores"].shape == (1, 4)
    assert len(Detections.empty()) == 0 and Detections.empty().xyxy.shape == (0, 4)
    with pytest.raises(ValueError, match="shape"):
        Detections(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="score"):
        Detections(np.zeros((2, 4)), score=[1.0])
    with pytest.raises(ValueError, match="NaN"):
        Detections(np.array([[0, 0, np.nan, 1]]))
    both = Detections.concatenate([d, Detections.empty(), strong])
    assert len(both) == 3


def test_light_state_parse():
    assert LightState.parse("Red") is LightState.RED
    assert LightState.parse("red+yellow") is LightState.RED_YELLOW
    assert LightState.RED_YELLOW.detector_class() == 0 and LightState.UNKNOWN.detector_class() == -1
    with pytest.raises(ValueError, match="expected one of"):
        LightState.parse("purple")


def test_iou_and_nms():
    a = np.array([[0, 0, 10, 10], [20, 20, 30, 30]], np.float32)
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10]], np.float32)
    m = boxes.iou_matrix(a, b)
    assert m.shape == (2, 2)
    assert m[0, 0] == pytest.approx(1.0) and m[0, 1] == pytest.approx(50 / 150) and m[1].max() == 0
    keep = boxes.nms(np.array([[0, 0, 10, 10], [1, 0, 11, 10], [50, 50, 60, 60]]), np.array([0.5, 0.9, 0.3]), 0.5)
    assert keep.tolist() == [1, 2]
    assert boxes.nms(np.zeros((0, 4)), np.zeros(0), 0.5).size == 0


def test_conversions_roundtrip_and_clip():
    b = np.array([[1, 2, 5, 10]], np.float32)
    assert np.allclose(boxes.cxcywh_to_xyxy(boxes.xyxy_to_cxcywh(b)), b)
    assert np.allclose(boxes.xywh_to_xyxy(boxes.xyxy_to_xywh(b)), b)
    assert boxes.clip(np.array([[-5, -1, 700, 50]]), 640, 40).tolist() == [[0, 0, 640, 40]]


def test_suppress_inside_drops_a_box_inside_another_but_not_a_neighbour():
    # a lit lamp's box inside its housing's (IoU 0.3, under any NMS threshold) is one light; two
    # heads side by side, or one above a taller one, are two
    housing = [100, 100, 130, 190]
    lamp = [103, 103, 127, 130]
    beside = [134, 100, 164, 190]
    below = [100, 192, 130, 282]
    b = np.array([housing, lamp, beside, below], np.float32)
    assert boxes.iou_matrix(b[:1], b[1:2])[0, 0] < 0.45
    groups = boxes.suppress_inside(b, np.array([0.7, 0.9, 0.8, 0.6]), 0.5)
    assert groups == {1: [0], 2: [], 3: []}       # the higher-scored of the pair stays, with what it took
    assert list(groups) == [1, 2, 3]              # highest score first
    assert list(boxes.suppress_inside(b, np.array([0.7, 0.9, 0.8, 0.6]), 1.5)) == [1, 2, 0, 3]
