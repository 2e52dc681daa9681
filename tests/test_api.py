"""The Python API: ``tlr.Recognizer``'s ``run`` and ``step`` agree; the README's example runs."""

import re
from pathlib import Path

import numpy as np
import pytest

import tlr
from tlr.io.files import read_image
from tlr.synth.generator import SynthConfig, write_synth

from pipeline.conftest import OracleDetector

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("api_clip")
    write_synth(SynthConfig(width=640, height=360, frames=30, seed=4, vibration_deg=0.1), out, video=True)
    return out, tlr.read_dataset(out / "labels.csv")


def test_exports_are_the_documented_few():
    assert set(tlr.__all__) == {"__version__", "Recognizer", "Result", "Light", "Detections", "LightState",
                                "DetectorRuntime", "read_dataset", "TlrError"}
    with pytest.raises(AttributeError):
        tlr.Pipeline


def test_step_equals_run_every_frame(clip):
    folder, samples = clip
    det = OracleDetector(samples)
    cfg = {"classifier": {"enabled": False}}
    ran = list(tlr.Recognizer(cfg, detector=det).run(folder / "frames"))
    rec = tlr.Recognizer(cfg, detector=det)
    stepped = [rec.step(read_image(s.image), r.t) for s, r in zip(samples, ran)]
    assert len(ran) == len(samples) == len(stepped)
    assert sum(len(r.lights) for r in ran) > 20          # the drive has lights and they are found
    for a, b in zip(ran, stepped):
        assert a.index == b.index
        assert [(l.id, l.state, l.flashing, l.age) for l in a.lights] == [(l.id, l.state, l.flashing, l.age) for l in b.lights]
        np.testing.assert_allclose(a.detections.xyxy, b.detections.xyxy, atol=1e-4)
        np.testing.assert_allclose(a.detections.score, b.detections.score, atol=1e-6)


def test_step_rejects_wrong_frames(clip):
    _, samples = clip
    rec = tlr.Recognizer({"classifier": {"enabled": False}}, detector=OracleDetector(samples))
    with pytest.raises(tlr.TlrError, match="BGR uint8"):
        rec.step(np.zeros((10, 10), np.float32))


def test_run_stops_when_the_loop_is_left(clip):
    folder, samples = clip
    rec = tlr.Recognizer({"classifier": {"enabled": False}}, detector=OracleDetector(samples))
    for r in rec.run(folder / "frames"):
        if r.index == 3:
            break
    assert r.index == 3


def test_readme_example_runs(clip, monkeypatch):
    """The README's Python example, with its video replaced by the synthetic clip's frames."""
    pytest.importorskip("openvino")
    folder, _ = clip
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert "tlr.Recognizer()" in code
    assert code.count('"drive.mp4"') == 2
    code = code.replace('"drive.mp4"', repr(str(folder / "video.mp4")))
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["result"].index == 29          # the step loop went through the whole clip
