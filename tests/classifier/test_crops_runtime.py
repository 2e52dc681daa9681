"""The classifier's crops, the torch-free runtime and its refusals, and the shipped model reading
clearly drawn heads."""

import numpy as np
import pytest

from tlr.classifier.crops import PAD_VALUE, crop_square, crops_batch
from tlr.classifier.runtime import DEFAULT_CLASSIFIER, StateClassifier
from tlr.errors import TlrError
from tlr.synth.heads import HeadStyle, composite, render_head
from tlr.types import LightState


def test_crop_is_centred_square_with_context_and_grey_outside():
    frame = np.zeros((100, 200, 3), np.uint8)
    frame[40:60, 95:105] = 255                     # a 10x20 white box
    c = crop_square(frame, (95, 40, 105, 60), 30, 1.5)   # square of 30 frame px -> 30x30, 1:1
    assert c.shape == (30, 30, 3)
    white = np.nonzero(c[..., 0] == 255)
    assert white[0].min() == 5 and white[0].max() == 24 and white[1].min() == 10 and white[1].max() == 19
    edge = crop_square(frame, (-5, -5, 5, 5), 16, 2.0)    # centred on the corner: 3/4 outside
    assert (edge[:8, :8] == PAD_VALUE).all() and (edge[8:, 8:] == 0).all()


def test_small_boxes_are_enlarged_and_large_ones_averaged():
    frame = np.random.default_rng(0).integers(0, 255, (720, 1280, 3), dtype=np.uint8)
    boxes = np.array([[100, 100, 104, 110], [300, 200, 400, 500], [-50, -50, 10, 10]], np.float32)
    out = crops_batch(frame, boxes, 32, 1.5)
    assert out.shape == (3, 32, 32, 3) and out.dtype == np.uint8
    # a 300 px head averaged down to 32 px: the noise averages out towards the mean
    assert out[1].std() < frame.std() / 3


def _scene(state: LightState, height: float, vertical: bool = True):
    frame = np.full((120, 160, 3), (150, 140, 120), np.float32)
    box = composite(frame, render_head(HeadStyle(vertical=vertical), state, height), 80, 60)
    return np.clip(frame, 0, 255).astype(np.uint8), np.asarray(box, np.float32)


@pytest.mark.skipif(not DEFAULT_CLASSIFIER.exists(), reason="no shipped classifier")
@pytest.mark.parametrize("vertical", [True, False])
def test_shipped_classifier_reads_clear_heads(vertical):
    clf = StateClassifier()
    for state, cls in ((LightState.RED, 0), (LightState.YELLOW, 1), (LightState.GREEN, 2), (LightState.OFF, 3)):
        for height in (12, 24, 48):
            frame, box = _scene(state, height, vertical)
            p = clf(frame, box[None])
            assert p.shape == (1, 4) and abs(float(p.sum()) - 1) < 1e-4
            assert int(p.argmax()) == cls, (state, height, vertical, p)


def test_a_fifth_class_red_yellow_counts_as_red_and_its_share_apart():
    full = np.array([[0.1, 0.1, 0.1, 0.1, 0.6], [0.7, 0.1, 0.1, 0.1, 0.0]], np.float32)
    probs, share = StateClassifier._split(full)
    assert np.allclose(probs, [[0.7, 0.1, 0.1, 0.1], [0.7, 0.1, 0.1, 0.1]]) and np.allclose(share, [0.6 / 0.7, 0.0])
    assert StateClassifier._split(full[:, :4])[1] is None


@pytest.mark.skipif(not DEFAULT_CLASSIFIER.exists(), reason="no shipped classifier")
@pytest.mark.parametrize("vertical", [True, False])
def test_shipped_classifier_tells_red_and_amber_from_red(vertical):
    clf = StateClassifier()
    assert clf.red_yellow and clf.class_names == ["red", "yellow", "green", "off", "red_yellow"]
    for height in (16, 24, 48):
        frame, box = _scene(LightState.RED_YELLOW, height, vertical)
        probs, share = clf.read(frame, box[None])
        assert int(probs.argmax()) == 0 and share[0] > 0.5, (height, vertical, clf.full(frame, box[None]))
        frame, box = _scene(LightState.RED, height, vertical)
        assert clf.read(frame, box[None])[1][0] < 0.5, (height, vertical)


@pytest.mark.skipif(not DEFAULT_CLASSIFIER.exists(), reason="no shipped classifier")
def test_no_boxes_gives_no_rows_and_grey_frames_are_read():
    clf = StateClassifier()
    assert clf(np.zeros((10, 10, 3), np.uint8), np.zeros((0, 4))).shape == (0, 4)
    frame, box = _scene(LightState.RED, 24)
    grey = clf(frame[..., 1].copy(), box[None])
    assert grey.shape == (1, 4) and abs(float(grey.sum()) - 1) < 1e-4


def test_refuses_missing_foreign_and_corrupt_models(tmp_path):
    from tlr.detector.runtime import DEFAULT_MODEL

    with pytest.raises(TlrError, match="not found"):
        StateClassifier(tmp_path / "none.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(TlrError, match="not a loadable ONNX model"):
        StateClassifier(bad)
    with pytest.raises(TlrError, match="not a tlr state classifier"):
        StateClassifier(DEFAULT_MODEL)   # the detector


@pytest.mark.skipif(not DEFAULT_CLASSIFIER.exists(), reason="no shipped classifier")
def test_the_detector_refuses_the_classifier():
    from tlr.detector.runtime import DetectorRuntime

    with pytest.raises(TlrError, match="not a tlr detector"):
        DetectorRuntime(DEFAULT_CLASSIFIER)


@pytest.mark.skipif(not DEFAULT_CLASSIFIER.exists(), reason="no shipped classifier")
def test_eval_classifier_cli(tmp_path):
    import json
    import subprocess
    import sys

    from tlr.synth.generator import SynthConfig, write_synth

    write_synth(SynthConfig(width=640, height=360, frames=4, seed=6, mode="stills"), tmp_path / "s")
    run = lambda *a: subprocess.run([sys.executable, "-m", "tlr.cli", "eval", "classifier", *a],
                                    capture_output=True, text=True, timeout=300)
    r = run("--labels", str(tmp_path / "s" / "labels.csv"), "--json", str(tmp_path / "c.json"))
    assert r.returncode == 0, r.stderr
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["n"] > 0 and sum(map(sum, data["confusion"])) == data["n"] and "accuracy" in r.stdout
    assert set(data["by_size"]) == {"0-10px", "10-20px", "20-px"}
    r = run("--labels", str(tmp_path / "missing.csv"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not found" in r.stderr


@pytest.mark.skipif(not DEFAULT_CLASSIFIER.exists(), reason="no shipped classifier")
def test_eval_classifier_on_a_folder_of_crops(tmp_path):
    """Crops whose whole image is the light, in red/ green/ ...: drawn heads cut tight."""
    import json
    import subprocess
    import sys

    from tlr.io.files import write_image

    for state, name in ((LightState.RED, "red"), (LightState.GREEN, "green")):
        for k, height in enumerate((20, 40)):
            frame, box = _scene(state, height)
            x1, y1, x2, y2 = (int(round(v)) for v in box)
            write_image(tmp_path / "crops" / name / f"{k}.png", frame[y1:y2, x1:x2])
    frame, box = _scene(LightState.RED, 30)      # a red head filed under green: one misread
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    write_image(tmp_path / "crops" / "green" / "wrong.png", frame[y1:y2, x1:x2])
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "eval", "classifier", "--crops", str(tmp_path / "crops"),
                        "--json", str(tmp_path / "c.json"), "--errors", str(tmp_path / "e.png")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["n"] == 5 and abs(data["accuracy"] - 0.8) < 1e-9 and data["confusion"][2][0] == 1, data
    from tlr.io.files import read_image
    assert read_image(tmp_path / "e.png").shape == (96 + 16, 12 * 96, 3) and "1 of 1 misread" in r.stdout
