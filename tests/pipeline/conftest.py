import hashlib

import numpy as np
import pytest

from tlr.datasets import read_dataset
from tlr.io.files import read_image
from tlr.synth.generator import SynthConfig, write_synth
from tlr.types import Detections, LightState


def _key(frame: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(frame[::7, ::7]).tobytes()).hexdigest()


class OracleDetector:
    """Returns the ground truth of the frame it is given (found by the frame's content), with
    one-hot class probabilities: a perfect detector, so pipeline tests need no model."""

    backend = "oracle"

    def __init__(self, samples, fail_at: int | None = None):
        self.table = {}
        for s in samples:
            img = read_image(s.image)
            probs = np.zeros((len(s.boxes), 4), np.float32)
            for i, st in enumerate(s.states):
                probs[i, LightState(int(st)).detector_class()] = 1.0
            self.table[_key(img)] = Detections(s.boxes.copy(), score=np.full(len(s.boxes), 0.9),
                                               state=probs.argmax(1) if len(s.boxes) else np.zeros(0),
                                               data={"class_probs": probs})
        self.calls = 0
        self.fail_at = fail_at

    def __call__(self, frame):
        self.calls += 1
        if self.fail_at is not None and self.calls >= self.fail_at:
            raise RuntimeError("detector exploded")
        return self.table.get(_key(frame), Detections(np.zeros((0, 4)), data={"class_probs": np.zeros((0, 4))}))


@pytest.fixture(scope="session")
def synth_clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("clip")
    write_synth(SynthConfig(width=640, height=360, frames=45, seed=4, vibration_deg=0.1), out, video=True)
    return out, read_dataset(out / "labels.csv")


@pytest.fixture(scope="session")
def flashing_clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("flash")
    write_synth(SynthConfig(width=640, height=360, frames=150, seed=8, flashing_prob=1.0, vibration_deg=0.05,
                            speed_mps=(3.0, 4.0), occlusion_prob=0.0), out)
    return out, read_dataset(out / "labels.csv")


@pytest.fixture(scope="session")
def flashing_clip_720(tmp_path_factory):
    """The flashing drive at a dash-cam's 1280x720: its lights are 4-5 px wide, enough for a dark
    lamp to be told from a lit one (at 640x360 they are 2 px)."""
    out = tmp_path_factory.mktemp("flash720")
    write_synth(SynthConfig(width=1280, height=720, frames=150, seed=8, flashing_prob=1.0, vibration_deg=0.05,
                            speed_mps=(3.0, 4.0), occlusion_prob=0.0), out)
    return out, read_dataset(out / "labels.csv")
