"""The light verifier: the fused score, the runtime's use of it, which verifier ``auto`` picks,
refusals of wrong files, and ``tlr train-verifier`` end to end on a few synthetic stills."""

import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from tlr.classifier.config import Fusion, Zoom
from tlr.classifier.runtime import DEFAULT_CLASSIFIER
from tlr.classifier.verifier import (
    DEFAULT_VERIFIER,
    LightVerifier,
    candidate_threshold,
    fuse,
)
from tlr.detector.runtime import DEFAULT_MODEL, DetectorRuntime
from tlr.errors import TlrError
from tlr.synth.heads import HeadStyle, composite, render_head
from tlr.types import Detections, LightState

shipped = pytest.mark.skipif(not DEFAULT_VERIFIER.exists(), reason="no shipped verifier")


def _street(n: int = 3) -> np.ndarray:
    """A grey street with ``n`` clear heads of different sizes, for the shipped detector to find."""
    frame = np.full((360, 640, 3), (170, 160, 150), np.float32)
    for k in range(n):
        composite(frame, render_head(HeadStyle(), (LightState.RED, LightState.GREEN, LightState.YELLOW)[k % 3],
                                     30 + 12 * k), 120 + 180 * k, 150)
    return np.clip(frame, 0, 255).astype(np.uint8)


def test_the_fused_score_is_the_geometric_mean_and_the_candidates_can_reach_it():
    assert fuse(np.array([0.36, 0.81]), np.array([1.0, 0.25])) == pytest.approx([0.6, 0.45])
    assert candidate_threshold(0.6) == pytest.approx(0.36)     # a score of 1 from the verifier lifts 0.36 to 0.6
    assert candidate_threshold(0.1) == 0.05                    # never below the floor


def test_the_fused_score_weighs_big_boxes_towards_the_verifier():
    f = Fusion(weight=0.5, weight_big=1 / 3, from_px=32, to_px=128)
    assert f.weights(np.array([10.0, 32, 64, 128, 400])) == pytest.approx([0.5, 0.5, 5 / 12, 1 / 3, 1 / 3])
    # the same detector score 0.3 with a sure verifier: a small box stays under 0.6, a big one passes
    assert fuse([0.3, 0.3], [1.0, 1.0], np.array([20.0, 200.0]), f) == pytest.approx([0.3 ** 0.5, 0.3 ** (1 / 3)], abs=1e-6)
    assert candidate_threshold(0.6, f) == pytest.approx(0.6 ** 3)          # the lowest any box may need
    assert candidate_threshold(0.6, f, np.array([20.0, 200.0])) == pytest.approx([0.36, 0.216])
    assert fuse([0.36], [1.0], np.array([500.0])) == pytest.approx([0.6])   # the default: the geometric mean
    with pytest.raises(TlrError, match="fusion"):
        Fusion(weight_big=1.0)


class _Sure:
    """A verifier sure of every box, with a fusion that trusts it more on big boxes."""
    operating_point = 0.6
    fusion = Fusion(weight=0.5, weight_big=1 / 3, from_px=32, to_px=128)
    zoom = Zoom()

    def __init__(self):
        self.calls = []

    def __call__(self, frame, boxes):
        self.calls.append(len(boxes))
        return np.ones(len(boxes), np.float32)


def test_the_runtime_weighs_by_the_size_the_detector_saw(monkeypatch):
    """Two boxes scored 0.3 by the detector: the 150 px one of a 640x360 frame (240 px at the
    detector's 1024x576 input) is kept; the 15 px one (24 px there) is not, and is not even
    verified. In a frame four times as large the same 150 px box is 60 px at the input: dropped."""
    det = DetectorRuntime(threads=1, verifier="none")
    det.verifier = _Sure()
    boxes = np.float32([[100, 100, 105, 115], [300, 50, 350, 200]])
    monkeypatch.setattr(det, "detect_only", lambda frame, thr: Detections(boxes, np.float32([0.3, 0.3]))[
        np.nonzero(np.float32([0.3, 0.3]) >= thr)[0]])
    out = det(np.zeros((360, 640, 3), np.uint8), score_threshold=0.6)
    assert det.verifier.calls == [1] and len(out) == 1 and out.xyxy[0, 0] == 300
    assert out.score[0] == pytest.approx(0.3 ** (1 / 3), abs=1e-6) and out.data["detector_score"][0] == pytest.approx(0.3)
    assert len(det(np.zeros((1440, 2560, 3), np.uint8), score_threshold=0.6)) == 0


def test_big_candidates_get_a_second_look_in_a_window(monkeypatch):
    """A 150 px candidate (240 px at the detector's input) scored 0.15, too low to pass, is looked
    at again in a window where the detector boxes it at 0.9: that box is kept, and another box of
    the window that does not overlap the candidate is not. A 15 px candidate gets no window; the
    windows use their own compiled requests (not the tracking thread's)."""
    det = DetectorRuntime(threads=1, verifier="none")
    det.verifier = _Sure()
    det.verifier.zoom = Zoom(min_px=64, min_score=0.1, context=3.0, size=128, max_windows=8)
    boxes = np.float32([[100, 100, 105, 115], [300, 50, 350, 200]])
    monkeypatch.setattr(det, "detect_only", lambda frame, thr: Detections(boxes, np.float32([0.15, 0.15]))[
        np.nonzero(np.float32([0.15, 0.15]) >= thr)[0]])
    calls = []

    def windows(frame, b, size, context, thr, zoom, small, requests):
        calls.append((b.copy(), size, context, requests is det._zoom_req))
        # the head boxed well, and something else the window shows beside it: only the first refines
        return [Detections(np.float32([[302, 48, 352, 204], [200, 60, 230, 150]]), np.float32([0.9, 0.95]))]
    monkeypatch.setattr(det, "_windows", windows)
    out = det(np.zeros((360, 640, 3), np.uint8), score_threshold=0.6)
    assert len(calls) == 1 and np.array_equal(calls[0][0], boxes[1:]) and calls[0][1:] == (128, 3.0, True)
    assert len(out) == 1 and out.xyxy[0, 0] == 302 and out.score[0] > 0.9
    det.verifier.zoom = Zoom()                                  # off: no window, and nothing reaches 0.6
    assert len(det(np.zeros((360, 640, 3), np.uint8), score_threshold=0.6)) == 0 and len(calls) == 1


class _Reject:
    """A verifier that rejects the box at ``bad`` (x centre) and is sure of every other."""
    operating_point = 0.6
    fusion = Fusion()
    zoom = Zoom()

    def __init__(self, bad_x: float):
        self.bad_x, self.calls = bad_x, []

    def __call__(self, frame, boxes):
        self.calls.append(len(boxes))
        cx = (boxes[:, 0] + boxes[:, 2]) / 2
        return np.where(np.abs(cx - self.bad_x) < 20, 0.01, 1.0).astype(np.float32)


def test_the_runtime_keeps_what_both_accept_with_the_fused_score():
    frame = _street()
    alone = DetectorRuntime(threads=1, verifier="none")
    base = alone(frame, score_threshold=0.36)
    assert len(base) == 3, base.xyxy
    middle = float(np.sort((base.xyxy[:, 0] + base.xyxy[:, 2]) / 2)[1])
    det = DetectorRuntime(threads=1, verifier="none")
    det.verifier = _Reject(bad_x=middle)
    out = det(frame, score_threshold=0.6)
    assert det.verifier.calls == [3]                           # every candidate at 0.6 ** 2 was looked at once
    cx = (out.xyxy[:, 0] + out.xyxy[:, 2]) / 2
    assert len(out) == 2 and not np.any(np.abs(cx - middle) < 20)
    assert out.score == pytest.approx(np.sqrt(out.data["detector_score"] * out.data["light_prob"]))
    assert np.all(np.diff(out.score) <= 0) and np.all(out.score >= 0.6)


@shipped
def test_auto_is_the_shipped_verifier_with_the_shipped_detector_only(tmp_path):
    det = DetectorRuntime(threads=1)
    assert isinstance(det.verifier, LightVerifier) and det.score_threshold == det.verifier.operating_point
    if det.verifier.zoom.min_px > 0 and det.backend.startswith("openvino"):   # compiled up front, not mid-run
        assert det.verifier.zoom.size in det._zoom_req
    copy = tmp_path / "mine.onnx"
    shutil.copy(DEFAULT_MODEL, copy)
    other = DetectorRuntime(copy, threads=1)                   # another model: its own operating point, no verifier
    assert other.verifier is None and other.score_threshold == other.meta["tlr_config"]["detect"]["score_threshold"]
    assert DetectorRuntime(threads=1, verifier="none").verifier is None
    assert isinstance(DetectorRuntime(copy, threads=1, verifier=DEFAULT_VERIFIER).verifier, LightVerifier)


@shipped
def test_the_shipped_verifier_accepts_clear_heads_and_rejects_a_blank_wall():
    frame = _street()
    boxes = DetectorRuntime(threads=1, verifier="none")(frame).xyxy
    v = LightVerifier()
    assert len(boxes) == 3 and np.all(v(frame, boxes) > 0.5)
    wall = np.full((200, 200, 3), 128, np.uint8)
    assert float(v(wall, np.array([[90, 70, 110, 130]], np.float32))[0]) < 0.5


@shipped
def test_only_big_boxes_crops_are_low_passed(monkeypatch):
    v = LightVerifier()
    v.blur_min_px, v.blur_sigma = 32.0, 1.0
    frame = _street()
    boxes = np.float32([[100, 130, 112, 160], [300, 100, 330, 190]])   # 30 px and 90 px long
    seen = []
    monkeypatch.setattr(v, "full_of_crops", lambda crops: seen.append(crops.copy()) or np.full((len(crops), 2), 0.5))
    v(frame, boxes)
    plain = v.crops(frame, boxes)
    assert np.array_equal(seen[0][0], plain[0])
    assert np.array_equal(seen[0][1], cv2.GaussianBlur(plain[1], (0, 0), 1.0)) and not np.array_equal(seen[0][1], plain[1])


def test_wrong_verifier_files_are_refused_in_one_line(tmp_path):
    with pytest.raises(TlrError, match="light verifier model not found"):
        DetectorRuntime(threads=1, verifier=tmp_path / "none.onnx")
    if DEFAULT_CLASSIFIER.exists():
        with pytest.raises(TlrError, match="not a tlr light verifier"):
            DetectorRuntime(threads=1, verifier=DEFAULT_CLASSIFIER)
    img = tmp_path / "street.png"
    cv2.imwrite(str(img), _street())
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "detect", str(img), "--out", str(tmp_path / "o"),
                        "--verifier", str(DEFAULT_MODEL)], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and r.stderr.strip().count("\n") == 0 and "not a tlr light verifier" in r.stderr
    assert not (tmp_path / "o").exists()
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "run", str(tmp_path), "--out", str(tmp_path / "r"),
                        "--set", f"detector.verifier={tmp_path / 'none.onnx'}"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and r.stderr.strip().count("\n") == 0 and "light verifier model not found" in r.stderr
    assert not (tmp_path / "r").exists()


CONFIG = """
width: 8
operating_point: 0.55
data: {{synth_stills: 6, synth_seed: 7}}
train: {{epochs: 1, steps_per_epoch: 3, batch_size: 16, out: {out}}}
"""


def test_train_verifier_export_and_use(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("onnx")
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(CONFIG.format(out=tmp_path / "run"))
    model = tmp_path / "v.onnx"
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "train-verifier", "--config", str(cfg), "--export", str(model)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run" / "verifier.pt").exists() and "tlr train-verifier --config" in model.with_suffix(".md").read_text()
    v = LightVerifier(model)
    assert v.class_names == ["background", "light"] and v.operating_point == 0.55
    assert v.meta["tlr_detector"]["file"] == DEFAULT_MODEL.name and v.meta["tlr_train_boxes"]["background"] > 0
    det = DetectorRuntime(threads=1, verifier=model)
    assert det.score_threshold == 0.55
    out = det(_street())
    assert np.all(out.score >= 0.55) and out.score == pytest.approx(np.sqrt(out.data["detector_score"] * out.data["light_prob"]))
    # the trained checkpoint exported again with other run-time settings; other training settings are refused
    again = tmp_path / "again.yaml"
    again.write_text(CONFIG.format(out=tmp_path / "run").replace("operating_point: 0.55",
                                                                  "operating_point: 0.5\nfusion: {weight_big: 0.4}"))
    cmd = [sys.executable, "-m", "tlr.cli", "train-verifier", "--config", str(again),
           "--checkpoint", str(tmp_path / "run" / "verifier.pt"), "--export", str(tmp_path / "v2.onnx")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    v2 = LightVerifier(tmp_path / "v2.onnx")
    assert v2.operating_point == 0.5 and v2.fusion == Fusion(weight_big=0.4) and v.fusion == Fusion()
    assert "--checkpoint" in (tmp_path / "v2.md").read_text()
    assert np.array_equal(v2(_street(), out.xyxy), v(_street(), out.xyxy))   # the same weights
    again.write_text(again.read_text().replace("width: 8", "width: 12"))
    r = subprocess.run(cmd[:-1] + [str(tmp_path / "v3.onnx")], capture_output=True, text=True, timeout=600)
    assert r.returncode != 0 and r.stderr.strip().count("\n") == 0 and "width" in r.stderr
    assert not (tmp_path / "v3.onnx").exists()


def _patches(kind: list[str], rng):
    """40x40 patches with a 10x24 box in the middle: ``head`` a dark housing with a lit red lamp,
    ``wall`` grey texture."""
    from tlr.classifier.train import Patches

    images = []
    for k in kind:
        img = rng.integers(90, 170, (40, 40, 3)).astype(np.uint8)
        if k == "head":
            img[8:32, 15:25] = 30
            cv2.circle(img, (20, 13), 3, (40, 40, 250), -1)
        images.append(img)
    n = len(kind)
    return Patches(images, np.tile(np.float32([15, 8, 25, 32]), (n, 1)), np.zeros(n, np.int64),
                   np.full(n, 24.0, np.float32), np.ones(n, bool))


def test_two_rounds_drop_the_lights_the_labels_left_out(tmp_path, monkeypatch):
    """Background from a partly labelled source holds real heads: the first round, trained against
    the certain background only, calls them lights and they are dropped; its walls stay."""
    pytest.importorskip("torch")
    import torch

    from tlr.classifier import verifier_train
    from tlr.classifier.config import (
        ClassifierTrainConfig,
        VerifierExperiment,
        VerifierNegatives,
    )
    from tlr.classifier.train import concat

    rng = np.random.default_rng(0)
    pos = _patches(["head"] * 60, rng)
    neg = concat([_patches(["wall"] * 60, rng), _patches(["head"] * 40 + ["wall"] * 20, rng)])
    neg.labels[60:] = 1
    sure = np.arange(len(neg)) < 60
    monkeypatch.setattr(verifier_train, "prepare", lambda exp, out: (pos, neg, sure))
    exp = VerifierExperiment(width=8, negatives=VerifierNegatives(clean_threshold=0.9),
                             train=ClassifierTrainConfig(epochs=1, steps_per_epoch=60, batch_size=32, out=str(tmp_path)))
    ck = torch.load(verifier_train.train(exp), weights_only=False)
    dropped = ck["train_boxes"]["background_dropped"]
    # trained against all the background, the first round would put the heads at about 0.75
    assert 35 <= dropped <= 42 and ck["train_boxes"]["background"] == 120 - dropped
    assert (tmp_path / "round1.jsonl").exists()
    one = VerifierExperiment(width=8, train=ClassifierTrainConfig(epochs=1, steps_per_epoch=5, batch_size=32,
                                                                  out=str(tmp_path / "one")))
    assert torch.load(verifier_train.train(one), weights_only=False)["train_boxes"]["background_dropped"] == 0


def test_the_background_is_shrunk_only_when_asked():
    pytest.importorskip("torch")
    from tlr.classifier.config import VerifierExperiment, VerifierNegatives
    from tlr.classifier.verifier_train import training_views

    lights, background = training_views(VerifierExperiment())
    assert lights.data.shrink_prob > 0 and background.data.shrink_prob == 0
    lights, background = training_views(VerifierExperiment(negatives=VerifierNegatives(shrink=True)))
    assert background.data.shrink_prob == lights.data.shrink_prob > 0
