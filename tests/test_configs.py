"""Every experiment config in configs/ loads and validates with its schema (the README points
users at configs/finetune_own.yaml; a typo there would fail only at the user's first training)."""

from pathlib import Path

import pytest

from tlr.classifier.config import ClassifierExperiment, VerifierExperiment
from tlr.config import load_config
from tlr.detector.config import DetectorExperiment

CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_config_loads(path):
    schema = (ClassifierExperiment if path.name.startswith("classifier") else
              VerifierExperiment if path.name.startswith("verifier") else DetectorExperiment)
    exp = load_config(path, schema)
    if schema is DetectorExperiment:
        exp.model.resolved()


def test_the_fine_tuning_template_starts_from_the_shipped_model():
    exp = load_config(Path(__file__).resolve().parents[1] / "configs" / "finetune_own.yaml", DetectorExperiment)
    assert exp.train.init_from == "shipped" and exp.data.labels == ("my_labels.csv",)
