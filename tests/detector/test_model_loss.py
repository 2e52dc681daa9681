import numpy as np
import pytest

torch = pytest.importorskip("torch")

from tlr.config import from_dict
from tlr.detector.config import DetectorExperiment, LossConfig, ModelConfig
from tlr.detector.loss import build_targets, detector_loss
from tlr.detector.model import Detector, count_parameters
from tlr.detector.postprocess import Letterbox, decode, postprocess
from tlr.errors import TlrError


@pytest.mark.parametrize("variant, strides", [("ours", (8, 16, 32)), ("mf", (8, 16, 32)), ("br", (4, 8, 16)),
                                              ("mu", (4, 16, 32)), ("mfbr", (4, 8, 16))])
def test_variants_shapes(variant, strides):
    m = Detector(ModelConfig(variant=variant, width=0.25, input_width=128, input_height=64))
    outs = m(torch.zeros(1, 3, 64, 128))
    assert m.strides == strides
    assert [tuple(o.shape) for o in outs] == [(1, 64 // s, 128 // s, 9) for s in strides]


def test_paper_width_parameter_count():
    # method.md: 9.42 M parameters for w = 1.0 (backbone + backend); ours adds prediction heads
    n = count_parameters(Detector(ModelConfig()))
    assert 9.0e6 < n < 11.5e6


def test_mf_doubles_filters():
    a = count_parameters(Detector(ModelConfig(variant="ours")))
    b = count_parameters(Detector(ModelConfig(variant="mf")))
    assert 3.5 < b / a < 4.5


def test_fusion_override_concatenates_on_the_same_network():
    add = Detector(ModelConfig(variant="ours", width=0.25))
    cat = Detector(ModelConfig(variant="ours", fusion="concat", width=0.25))
    assert all(f.mode == "add" for f in add.fuse.values()) and all(f.mode == "concat" for f in cat.fuse.values())
    assert cat.strides == add.strides and count_parameters(cat) > count_parameters(add)
    with pytest.raises(TlrError, match="model.fusion must be add or concat"):
        Detector(ModelConfig(fusion="sum"))


def test_bf16_only_where_the_cpu_has_it(monkeypatch):
    from tlr.detector import train as tr

    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: False)
    assert not tr.bf16_is_fast(torch.device("cpu"))
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: True)
    assert tr.bf16_is_fast(torch.device("cpu"))
    assert tr.bf16_is_fast(torch.device("cuda"))


def test_config_errors_name_the_nearest_key():
    with pytest.raises(TlrError, match="did you mean 'width'"):
        from_dict(DetectorExperiment, {"model": {"widht": 0.5}})
    with pytest.raises(TlrError, match="expected a number"):
        from_dict(DetectorExperiment, {"model": {"width": "wide"}})
    with pytest.raises(TlrError, match="multiple of stride 32"):
        ModelConfig(input_width=500).resolved()


def test_tiny_light_gets_positive_cells_and_dontcare_is_ignored():
    targets = [torch.tensor([[0, 40.0, 20, 43, 26], [-1, 80, 8, 90, 30]])]   # a 3x6 px red light, a don't-care box
    shapes = [(8, 16), (4, 8), (2, 4)]
    obj, ignore, pos = build_targets(targets, shapes, (8, 16, 32), radius=1.0)
    assert 1 <= len(pos[0]["b"]) <= 4 and all(c == 0 for c in pos[0]["cls"])
    assert ignore[0][0, 0:4, 9:12].any()              # cells under the don't-care box
    assert not (ignore[0] & (obj[0] > 0)).any()


def test_loss_decreases_when_fitting_one_image():
    torch.manual_seed(0)
    m = Detector(ModelConfig(width=0.25, input_width=128, input_height=64))
    x = torch.rand(2, 3, 64, 128)
    targets = [torch.tensor([[2, 30.0, 10, 38, 30]]), torch.tensor([[0, 70.0, 20, 76, 34]])]
    opt = torch.optim.Adam(m.parameters(), 3e-3)
    losses = []
    for _ in range(25):
        loss, _ = detector_loss(m(x), targets, m.strides, LossConfig())
        opt.zero_grad(); loss.backward(); opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0]


def test_decode_recovers_a_box():
    s = 8
    out = np.full((4, 6, 9), -10.0, np.float32)
    out[2, 3, :5] = [10.0, 0.25, -0.5, np.log(12 / s), np.log(20 / s)]
    out[2, 3, 5:] = [0, 0, 5, 0]
    boxes, scores, probs = decode([out], (s,), 0.5)
    cx, cy = (3 + 0.5 + 0.25) * s, (2 + 0.5 - 0.5) * s
    assert boxes[0].tolist() == pytest.approx([cx - 6, cy - 10, cx + 6, cy + 10])
    assert probs.argmax(1).tolist() == [2]
    dets = postprocess([out], (s,), Letterbox(0.5, 100, 100), score_threshold=0.5, nms_iou=0.5, max_detections=10)
    assert dets.xyxy[0].tolist() == pytest.approx([(cx - 6) * 2, (cy - 10) * 2, (cx + 6) * 2, (cy + 10) * 2])
    assert dets.state.tolist() == [2]
