"""Detection in windows around tracked lights (``DetectorRuntime.detect_rois``) with the shipped
model: a drawn head is found from a window as from the whole frame, in frame pixels."""

import numpy as np
import pytest

from tlr.boxes import iou_matrix
from tlr.detector.postprocess import Window
from tlr.detector.runtime import DEFAULT_MODEL, DetectorRuntime
from tlr.errors import TlrError
from tlr.synth.heads import HeadStyle, composite, render_head
from tlr.types import LightState

pytestmark = pytest.mark.skipif(not DEFAULT_MODEL.exists(), reason="no shipped model")


def scene(height_px: float):
    rng = np.random.default_rng(0)
    frame = (rng.normal(110, 12, (720, 1280, 3))).clip(0, 255).astype(np.float32)
    boxes = []
    for x, state in ((300, LightState.RED), (900, LightState.GREEN)):
        layers = render_head(HeadStyle(), state, height_px)
        boxes.append(composite(frame, layers, x, 200))
    return frame.clip(0, 255).astype(np.uint8), np.asarray(boxes, np.float32)


def record_window_scales(monkeypatch) -> list[float]:
    """The scale (network pixels per frame pixel) of every window the runtime makes, in order."""
    import tlr.detector.runtime as runtime

    scales = []

    def window(*args):
        scales.append(args[2])
        return Window(*args)

    monkeypatch.setattr(runtime, "Window", window)
    return scales


def test_window_maps_back_to_frame_pixels():
    frame = np.zeros((100, 200, 3), np.uint8)
    frame[40:50, 175:185] = 255
    win = Window(x0=170.0, y0=20.0, scale=2.0, width=200, height=100)
    crop = win.apply(frame, 96)
    ys, xs = np.nonzero(crop[..., 0] > 128)
    back = win.boxes_to_frame(np.array([[xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]], np.float32))
    assert np.allclose(back, [[175, 40, 185, 50]], atol=1.0)
    assert crop[0, 0, 0] == 0 and crop[0, 95, 0] == 114   # right of the frame: letterbox grey


@pytest.mark.parametrize("backend", ["openvino", "onnxruntime"])
def test_windows_find_the_lights_the_frame_detection_finds(backend):
    det = DetectorRuntime(backend=backend, threads=1)
    assert det.roi_capable
    frame, truth = scene(28)
    full = det(frame)
    assert len(full) >= 2 and (iou_matrix(truth, full.xyxy).max(1) >= 0.5).all()
    rough = truth + np.array([4, -3, 4, -3], np.float32)       # where a tracker might put them
    found = det.detect_rois(frame, rough)
    assert len(found) == 2
    for t, d, state in zip(truth, found, (0, 2)):
        assert len(d) >= 1
        k = int(np.argmax(iou_matrix(t[None], d.xyxy)[0]))
        assert iou_matrix(t[None], d.xyxy[k][None])[0, 0] >= 0.6
        assert int(d.state[k]) == state
    assert det.detect_rois(frame, np.zeros((0, 4))) == []
    with pytest.raises(TlrError, match="multiple of 32"):
        det.detect_rois(frame, rough, size=100)


def test_zoomed_windows_look_at_a_shrunk_frame_in_its_own_pixels(monkeypatch):
    """The full frame is shrunk to the network's input (1280x720 -> 1024x576); a window with
    zoom 1.25 looks at the frame's own pixels (never finer), and still finds a small head."""
    scales = record_window_scales(monkeypatch)
    det = DetectorRuntime(threads=1)
    frame, truth = scene(14)
    for zoom, scale in ((1.0, 0.8), (1.25, 1.0), (2.0, 1.0)):
        scales.clear()
        found = det.detect_rois(frame, truth + np.array([2, -1, 2, -1], np.float32), zoom=zoom)
        assert np.allclose(scales, scale)
        if zoom == 1.25:
            assert all(len(d) and iou_matrix(t[None], d.xyxy).max() >= 0.5 for t, d in zip(truth, found))
    with pytest.raises(TlrError, match="zoom"):
        det.detect_rois(frame, truth, zoom=0.5)


def test_small_windows_for_small_lights_keep_the_sharpness(monkeypatch):
    """``small_size``: a light whose context fits in 64 network pixels gets a 64-pixel window at
    the same scale (frame pixels per network pixel) as its 96-pixel window would have, and is
    still found; a light too large for it keeps the 96-pixel window."""
    import tlr.detector.runtime as runtime

    made = []   # (scale, network size) of every window

    class Recording(Window):
        def apply(self, frame, size):
            made.append((self.scale, size))
            return super().apply(frame, size)

    monkeypatch.setattr(runtime, "Window", Recording)
    det = DetectorRuntime(threads=1)
    small, small_truth = scene(14)                 # context 3 x 14 = 42 px <= 64
    found = det.detect_rois(small, small_truth + np.array([2, -1, 2, -1], np.float32), zoom=1.25, small_size=64)
    assert made == [(1.0, 64), (1.0, 64)]          # native pixels, as at 96
    assert all(len(d) and iou_matrix(t[None], d.xyxy).max() >= 0.5 for t, d in zip(small_truth, found))
    made.clear()
    large, large_truth = scene(28)                 # 3 x 28 = 84 px > 64: the usual 96-pixel window
    found = det.detect_rois(large, large_truth, zoom=1.25, small_size=64)
    assert [n for _, n in made] == [96, 96] and all(len(d) for d in found)
    with pytest.raises(TlrError, match="multiple of 32"):
        det.detect_rois(large, large_truth, small_size=50)


def test_verified_windows_fuse_the_verifiers_look_by_the_box_size_in_the_window(monkeypatch):
    """``verify``: a window's boxes carry the detector's and the verifier's scores, fused by the
    box's size at the window's input (not the frame's), at the fused operating point; the
    tracking thread verifies with its own copy of the verifier."""
    from tlr.classifier.verifier import fuse

    scales = record_window_scales(monkeypatch)
    det = DetectorRuntime(threads=1)
    assert det.verifier is not None
    frame, truth = scene(60)   # 60 px: a 180 px window, the head 32 px at its input, 48 at the frame's
    rough = truth + np.array([4, -3, 4, -3], np.float32)
    found = det.detect_rois(frame, rough, zoom=1.25, verify=True)
    assert det._roi_verifier is not None and det._roi_verifier is not det.verifier
    assert len(found) == 2 and len(scales) == 2 and not np.allclose(scales, 0.8)   # windows finer than the frame
    for t, d, scale in zip(truth, found, scales):
        assert len(d) and iou_matrix(t[None], d.xyxy).max() >= 0.6
        side = np.maximum(d.xyxy[:, 2] - d.xyxy[:, 0], d.xyxy[:, 3] - d.xyxy[:, 1]) * scale
        expect = fuse(d.data["detector_score"], d.data["light_prob"], side, det.verifier.fusion)
        assert np.allclose(d.score, expect, atol=1e-5)
        assert (d.score >= det.score_threshold).all() and not np.allclose(d.score, d.data["detector_score"])
    plain = DetectorRuntime(threads=1, verifier="none")   # no verifier: verify changes nothing
    a = plain.detect_rois(frame, rough, verify=True)
    b = plain.detect_rois(frame, rough)
    assert [np.allclose(x.score, y.score) for x, y in zip(a, b)] == [True, True]


@pytest.mark.parametrize("backend", ["openvino", "onnxruntime"])
def test_pyramid_adds_only_large_lights_from_its_coarse_level(backend):
    """A coarse level whose size floor nothing reaches changes nothing; a head too large for the
    full-frame pass (600 px tall in a 1280x720 frame: 480 network px) is found by the coarse level,
    with a box that fits."""
    plain = DetectorRuntime(backend=backend, threads=1, pyramid=())
    frame, truth = scene(28)
    never = DetectorRuntime(backend=backend, threads=1, pyramid=(0.375,), pyramid_min_height=1e9)(frame)
    base = plain(frame)
    np.testing.assert_allclose(never.xyxy, base.xyxy, atol=1e-3)
    np.testing.assert_allclose(never.score, base.score, atol=1e-6)

    rng = np.random.default_rng(1)
    big = rng.normal(150, 10, (720, 1280, 3)).clip(0, 255).astype(np.float32)
    box = np.asarray(composite(big, render_head(HeadStyle(), LightState.GREEN, 600.0), 640, 60), np.float32)
    big = big.clip(0, 255).astype(np.uint8)
    pyr = DetectorRuntime(backend=backend, threads=1, pyramid=(0.375,))
    assert pyr.pyramid == (0.375,)
    found = pyr(big, score_threshold=0.2)
    assert len(found) and iou_matrix(box[None], found.xyxy).max() >= 0.5, (box, found.xyxy, found.score)
    with pytest.raises(TlrError, match="pyramid"):
        DetectorRuntime(backend=backend, pyramid=(1.5,))


def test_an_exported_model_takes_a_new_operating_point_and_pyramid_with_the_same_weights(tmp_path):
    onnx = pytest.importorskip("onnx")
    pytest.importorskip("torch")
    import subprocess
    import sys

    out = tmp_path / "m.onnx"
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "export", str(DEFAULT_MODEL), "--out", str(out),
                        "--pyramid", "0.4", "--score-threshold", "0.6"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    det = DetectorRuntime(out, threads=1)
    assert det.pyramid == (0.4,) and det.score_threshold == 0.6
    a, b = onnx.load(str(DEFAULT_MODEL)), onnx.load(str(out))
    assert [i.raw_data for i in a.graph.initializer] == [i.raw_data for i in b.graph.initializer]
    (tmp_path / "junk.onnx").write_bytes(b"junk")
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "export", str(tmp_path / "junk.onnx"), "--out",
                        str(tmp_path / "x.onnx"), "--pyramid", "0.4"], capture_output=True, text=True)
    assert r.returncode == 2 and "not a loadable ONNX" in r.stderr and not (tmp_path / "x.onnx").exists()


def test_one_box_a_light_from_the_runtime(monkeypatch):
    """Two boxes the NMS let through on one head (a lamp's inside the whole head's): the runtime
    returns one, with the higher score and the whole head's extent where that box reaches the
    operating point (and the lamp's where it does not); with ``one_box`` above 1 both."""
    from tlr.types import Detections

    head, lamp, other = [100, 100, 130, 190], [103, 103, 127, 130], [300, 100, 330, 190]
    for kw, head_score, n, box in (({}, 0.7, 2, head), ({}, 0.3, 2, lamp), ({"one_box": 1.5}, 0.7, 3, None)):
        det = DetectorRuntime(threads=1, score_threshold=0.5, **kw)
        found = Detections(np.array([head, lamp, other], np.float32),
                           score=np.array([head_score, 0.9, 0.8], np.float32))
        monkeypatch.setattr(det, "_detect", lambda frame, thr, found=found: found[np.arange(3)])
        out = det(np.zeros((240, 320, 3), np.uint8))
        assert len(out) == n
        if box is not None:
            assert out.xyxy[np.argmax(out.score)].tolist() == box and np.isclose(out.score.max(), 0.9)
    with pytest.raises(TlrError, match="one_box"):
        DetectorRuntime(threads=1, one_box=0)
