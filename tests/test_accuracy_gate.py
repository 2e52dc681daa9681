"""Accuracy gate (as norfair's CI): small fixed evaluations whose metrics must stay within a
stated tolerance of the committed ``tests/accuracy_gate.json``. A change that makes recognition
worse fails here; a change that makes it better updates the file on purpose:

    TLR_UPDATE_GATE=1 python -m pytest -q tests/test_accuracy_gate.py

1. the whole pipeline with a perfect (oracle) detector on a seeded synthetic clip: what the
   tracker, buffer and state logic add or lose;
2. the shipped detector on seeded synthetic stills: what the model finds.
"""

import json
import os
from pathlib import Path

import pytest

from tlr.datasets import read_dataset
from tlr.detector.runtime import DEFAULT_MODEL, DetectorRuntime
from tlr.eval.detection import evaluate_detector
from tlr.eval.pipeline import evaluate_pipeline
from tlr.pipeline.config import PipelineConfig
from tlr.synth.generator import SynthConfig, write_synth

from pipeline.conftest import OracleDetector

GATE = Path(__file__).with_name("accuracy_gate.json")
TOLERANCE = 0.03     # absolute, on precision, recall, F1 and state accuracy
UPDATE = os.environ.get("TLR_UPDATE_GATE") == "1"


def check(name: str, measured: dict) -> None:
    committed = json.loads(GATE.read_text()) if GATE.exists() else {}
    if UPDATE:
        committed[name] = {k: round(v, 4) for k, v in measured.items()}
        GATE.write_text(json.dumps(committed, indent=2, sort_keys=True) + "\n")
        return
    assert name in committed, f"no committed metrics for {name}: run with TLR_UPDATE_GATE=1"
    for key, want in committed[name].items():
        assert measured[key] >= want - TOLERANCE, f"{name} {key} fell: {measured[key]:.3f} < {want:.3f} - {TOLERANCE}"


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("gate_clip")
    write_synth(SynthConfig(width=640, height=360, frames=60, seed=11, vibration_deg=0.1, flashing_prob=0.3), out)
    return out, read_dataset(out / "labels.csv")


def test_gate_pipeline_with_an_oracle_detector(clip):
    folder, samples = clip
    cfg = PipelineConfig()
    r = evaluate_pipeline(samples, folder / "frames", cfg, OracleDetector(samples))
    check("oracle_pipeline", {k: r[k] for k in ("precision", "recall", "f1", "state_accuracy")})


@pytest.mark.skipif(not DEFAULT_MODEL.exists(), reason="no shipped model")
def test_gate_shipped_detector_on_synthetic_stills(tmp_path_factory):
    out = tmp_path_factory.mktemp("gate_stills")
    write_synth(SynthConfig(width=1280, height=720, frames=24, seed=12, mode="stills"), out)
    det = DetectorRuntime(threads=1)
    r = evaluate_detector(lambda im: det(im, score_threshold=0.05), read_dataset(out / "labels.csv"),
                          score_threshold=det.score_threshold)
    check("shipped_detector_stills", {k: r[k] for k in ("precision", "recall", "f1")})
