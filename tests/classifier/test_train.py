"""``tlr train-classifier`` end to end on a few synthetic stills: checkpoint, ONNX export with the
parity check, the card, and the exported model loading in the runtime."""

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("onnx")

CONFIG = """
width: 8
data: {{synth_stills: 4, synth_seed: 7}}
train: {{epochs: 1, steps_per_epoch: 3, batch_size: 16, out: {out}, val_synth_stills: 2}}
"""


def test_train_export_card(tmp_path):
    from tlr.classifier.runtime import StateClassifier

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(CONFIG.format(out=tmp_path / "run"))
    model = tmp_path / "clf.onnx"
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "train-classifier", "--config", str(cfg), "--export", str(model)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run" / "classifier.pt").exists() and (tmp_path / "run" / "log.jsonl").exists()
    card = model.with_suffix(".md").read_text()
    assert "synthetic stills (seed 8)" in card and "tlr train-classifier --config" in card
    clf = StateClassifier(model)
    assert clf.size == 32 and clf.class_names == ["red", "yellow", "green", "off"]
    p = clf(np.zeros((50, 50, 3), np.uint8), np.array([[20, 10, 30, 40]], np.float32))
    assert p.shape == (1, 4) and abs(float(p.sum()) - 1) < 1e-4


def test_bad_config_is_one_line(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("data: {size: 30}\n")
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "train-classifier", "--config", str(cfg)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "multiple of 8" in r.stderr
