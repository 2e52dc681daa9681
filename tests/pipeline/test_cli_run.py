"""`tlr run` / `tlr demo` / `tlr eval pipeline` through the CLI with the shipped model."""

import json
import subprocess
import sys

import pytest

from helpers import shared_data
from tlr.detector.runtime import DEFAULT_MODEL

pytestmark = pytest.mark.skipif(not DEFAULT_MODEL.exists(), reason="no shipped model")


def tlr(*args):
    return subprocess.run([sys.executable, "-m", "tlr.cli", *args], capture_output=True, text=True, timeout=600)


def test_demo_end_to_end(tmp_path):
    r = tlr("demo", "--out", str(tmp_path / "demo"), "--frames", "40")
    assert r.returncode == 0, r.stderr
    lines = (tmp_path / "demo" / "lights.jsonl").read_text().splitlines()
    assert len(lines) == 40
    rec = json.loads(lines[-1])
    assert set(rec) == {"frame", "timestamp", "lights"}
    for light in rec["lights"]:
        assert {"id", "box", "state", "flashing", "confidence", "age", "elements"} <= set(light)
    assert (tmp_path / "demo" / "annotated.mp4").stat().st_size > 0
    summary = json.loads((tmp_path / "demo" / "summary.json").read_text())
    assert summary["frames_processed"] == 40


def test_outputs_match_their_json_schemas(tmp_path):
    """lights.jsonl and summary.json of a real run validate against the shipped, versioned schemas,
    and the annotated video is H.264 where PyAV is installed."""
    jsonschema = pytest.importorskip("jsonschema")
    from pathlib import Path

    import tlr.pipeline.run as run_module

    schemas = Path(run_module.__file__).resolve().parents[1] / "schemas"
    r = tlr("demo", "--out", str(tmp_path / "demo"), "--frames", "60", "--seed", "2")
    assert r.returncode == 0, r.stderr
    lights = json.loads((schemas / "lights-1.schema.json").read_text())
    records = [json.loads(line) for line in (tmp_path / "demo" / "lights.jsonl").read_text().splitlines()]
    assert sum(len(rec["lights"]) for rec in records) > 0     # the schema is exercised on real lights
    for rec in records:
        jsonschema.validate(rec, lights)
    summary = json.loads((tmp_path / "demo" / "summary.json").read_text())
    jsonschema.validate(summary, json.loads((schemas / "summary-1.schema.json").read_text()))
    try:
        import av
    except ImportError:
        assert summary["video_codec"] == "mp4v"
    else:
        assert summary["video_codec"] == "h264"
        with av.open(str(tmp_path / "demo" / "annotated.mp4")) as c:
            assert c.streams.video[0].codec_context.name == "h264"
            assert sum(1 for _ in c.decode(video=0)) == 60


def test_run_bad_inputs_fail_cleanly(tmp_path):
    (tmp_path / "junk.mp4").write_bytes(b"\x00" * 4096)
    (tmp_path / "empty").mkdir()
    for inp in (tmp_path / "missing.mp4", tmp_path / "junk.mp4", tmp_path / "empty"):
        out = tmp_path / ("out_" + inp.name)
        r = tlr("run", str(inp), "--out", str(out))
        assert r.returncode == 2, r.stderr
        assert r.stderr.startswith("tlr: error:") and r.stderr.count("\n") == 1, r.stderr
        assert not out.exists() or not any(out.iterdir())


def test_eval_pipeline_on_udacity(tmp_path):
    labels = shared_data("udacity_site") / "labels.csv"
    out = tmp_path / "p.json"
    r = tlr("eval", "pipeline", "--labels", str(labels), "--json", str(out))
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    for key in ("frames", "fps", "precision", "recall", "f1", "state_accuracy"):
        assert key in data
    assert data["frames"] == 610
    assert (tmp_path / "p_threads.png").exists()


def test_run_with_a_wrong_or_no_classifier(tmp_path):
    """A missing or foreign classifier model fails before anything is written; ``--classifier
    none`` runs without one and says so in the summary."""
    clip = tmp_path / "clip"
    assert tlr("synth", "--out", str(clip), "--frames", "6", "--size", "640x360").returncode == 0
    (tmp_path / "bad.onnx").write_bytes(b"junk")
    for model, message in ((tmp_path / "none.onnx", "not found"), (tmp_path / "bad.onnx", "not a loadable ONNX"),
                           (DEFAULT_MODEL, "not a tlr state classifier")):
        out = tmp_path / f"out_{model.stem}"
        r = tlr("run", str(clip / "frames"), "--out", str(out), "--classifier", str(model))
        assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, r.stderr
        assert not out.exists()
    r = tlr("run", str(clip / "frames"), "--out", str(tmp_path / "plain"), "--classifier", "none", "--no-video")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "plain" / "summary.json").read_text())["classifier_backend"] is None
    r = tlr("run", str(clip / "frames"), "--out", str(tmp_path / "with"), "--no-video")
    assert json.loads((tmp_path / "with" / "summary.json").read_text())["classifier_backend"] in ("openvino", "onnxruntime")
