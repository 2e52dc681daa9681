"""A tiny end-to-end run: train a few steps on synthetic stills, export with the parity check,
detect and evaluate through the torch-free runtime, and DDP with two CPU processes."""

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("torch")
pytest.importorskip("onnx")

CONFIG = """
model: {{variant: ours, width: 0.25, input_width: 256, input_height: 160}}
data: {{synth_stills: 6, synth_width: 320, synth_height: 200, crop_width: 96, crop_height: 96}}
train: {{epochs: 1, steps_per_epoch: {steps}, batch_size: 4, workers: 0, out: {out}, warmup_steps: 2,
        val_labels: [{val}], val_split: null, val_every: 1}}
"""


def tlr(*args, env=None):
    r = subprocess.run([sys.executable, "-m", "tlr.cli", *args], capture_output=True, text=True, env=env, timeout=600)
    return r


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e")
    r = tlr("synth", "--out", str(root / "val"), "--frames", "3", "--size", "320x200", "--mode", "stills", "--seed", "5")
    assert r.returncode == 0, r.stderr
    cfg = root / "tiny.yaml"
    cfg.write_text(CONFIG.format(steps=4, out=root / "run", val=root / "val" / "labels.csv"))
    r = tlr("train", "--config", str(cfg))
    assert r.returncode == 0, r.stderr
    return root


def test_checkpoint_and_log(trained):
    import torch
    ck = torch.load(trained / "run" / "last.pt", weights_only=False)
    assert ck["step"] == 4 and ck["config"]["model"]["width"] == 0.25 and ck["class_names"] == ["red", "yellow", "green", "off"]
    lines = [json.loads(l) for l in (trained / "run" / "log.jsonl").read_text().splitlines()]
    assert any("val" in l for l in lines) and lines[-1]["done"]


def test_resume_continues_from_the_checkpoint(trained, tmp_path):
    cfg = tmp_path / "more.yaml"
    cfg.write_text(CONFIG.format(steps=6, out=trained / "run", val=trained / "val" / "labels.csv"))
    r = tlr("train", "--config", str(cfg), "--resume")
    assert r.returncode == 0, r.stderr
    import torch
    assert torch.load(trained / "run" / "last.pt", weights_only=False)["step"] == 6


def test_export_parity_detect_and_eval(trained, tmp_path):
    onnx_path = tmp_path / "m.onnx"
    r = tlr("export", str(trained / "run" / "last.pt"), "--out", str(onnx_path))
    assert r.returncode == 0, r.stderr
    assert "max abs diff" in r.stdout
    diff = float(r.stdout.split("max abs diff")[1].split(")")[0])
    assert diff < 1e-3
    r = tlr("detect", str(trained / "val" / "frames"), "--out", str(tmp_path / "det"), "--model", str(onnx_path),
            "--backend", "onnxruntime", "--score", "0.0001")
    assert r.returncode == 0, r.stderr
    assert len(list((tmp_path / "det").glob("*.jpg"))) == 3
    out = tmp_path / "eval.json"
    r = tlr("eval", "detection", "--labels", str(trained / "val" / "labels.csv"), "--model", str(onnx_path),
            "--json", str(out))
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    for key in ("tp", "fp", "fn", "precision", "recall", "f1", "ap50", "fps", "state_accuracy"):
        assert key in data


def test_wrong_model_files(trained, tmp_path):
    (tmp_path / "bad.onnx").write_bytes(b"garbage")
    for model in (tmp_path / "missing.onnx", tmp_path / "bad.onnx"):
        r = tlr("detect", str(trained / "val" / "frames"), "--out", str(tmp_path / "o"), "--model", str(model))
        assert r.returncode == 2 and r.stderr.startswith("tlr: error:") and r.stderr.count("\n") == 1
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    r = tlr("export", str(tmp_path / "bad.pt"), "--out", str(tmp_path / "x.onnx"))
    assert r.returncode == 2 and "checkpoint" in r.stderr and r.stderr.count("\n") == 1
    r = tlr("export", str(tmp_path / "bad.onnx"), "--out", str(tmp_path / "x.onnx"))   # an export to re-set: refused
    assert r.returncode == 2 and "not a loadable ONNX" in r.stderr and r.stderr.count("\n") == 1


def test_runtime_never_imports_torch(trained, tmp_path):
    onnx_path = tmp_path / "m.onnx"
    assert tlr("export", str(trained / "run" / "last.pt"), "--out", str(onnx_path)).returncode == 0
    code = f"""
import sys, numpy as np
from tlr.detector.runtime import DetectorRuntime
from tlr.pipeline.run import run_pipeline
d = DetectorRuntime({str(onnx_path)!r}, backend="onnxruntime")
d(np.zeros((200, 320, 3), np.uint8))
d2 = DetectorRuntime({str(onnx_path)!r}, backend="openvino")
d2(np.zeros((100, 100, 3), np.uint8))
assert "torch" not in sys.modules, "torch was imported"
print("ok", d2.backend)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("ok"), r.stderr


def test_ddp_two_cpu_processes(trained, tmp_path):
    cfg = tmp_path / "ddp.yaml"
    cfg.write_text(CONFIG.format(steps=3, out=tmp_path / "ddp", val=trained / "val" / "labels.csv").replace(
        "synth_stills: 6", "synth_stills: 4"))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29531",
                        "-m", "tlr.cli", "train", "--config", str(cfg)], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    import torch
    assert torch.load(tmp_path / "ddp" / "last.pt", weights_only=False)["step"] == 3


def test_fine_tuning_starts_from_a_checkpoints_weights(trained, tmp_path):
    import torch
    src = trained / "run" / "last.pt"
    cfg = tmp_path / "ft.yaml"
    text = CONFIG.format(steps=2, out=tmp_path / "ft", val=trained / "val" / "labels.csv")
    # lr 0: the weights must stay exactly the source's EMA weights (only BN statistics move)
    cfg.write_text(text.replace("warmup_steps: 2,", f"warmup_steps: 2, lr: 0.0, init_from: {src},"))
    r = tlr("train", "--config", str(cfg))
    assert r.returncode == 0, r.stderr
    before = torch.load(src, weights_only=False)["model"]
    ck = torch.load(tmp_path / "ft" / "last.pt", weights_only=False)
    assert ck["step"] == 2
    conv = [k for k in before if before[k].ndim == 4]
    assert conv and all(torch.equal(before[k], ck["model"][k]) for k in conv)
    # a checkpoint of another width does not fit: one line, exit 2
    cfg.write_text(text.replace("width: 0.25", "width: 0.5").replace("warmup_steps: 2,", f"warmup_steps: 2, init_from: {src},"))
    r = tlr("train", "--config", str(cfg))
    assert r.returncode == 2 and "does not fit" in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_average_is_the_mean_of_the_weights_and_exports(trained, tmp_path):
    import torch
    from tlr.config import from_dict
    from tlr.detector.config import DetectorExperiment
    from tlr.detector.model import Detector
    ck = torch.load(trained / "run" / "last.pt", weights_only=False)
    other = dict(ck, model={k: v + 1.0 if v.is_floating_point() else v for k, v in ck["model"].items()})
    torch.save(other, tmp_path / "b.pt")
    r = tlr("average", str(trained / "run" / "last.pt"), str(tmp_path / "b.pt"), "--out", str(tmp_path / "soup.pt"))
    assert r.returncode == 0, r.stderr
    soup = torch.load(tmp_path / "soup.pt", weights_only=False)
    conv = [k for k in ck["model"] if ck["model"][k].ndim == 4]
    assert conv and all(torch.allclose(soup["model"][k], ck["model"][k] + 0.5) for k in conv)
    assert [a["step"] for a in soup["averaged_from"]] == [ck["step"], ck["step"]]
    r = tlr("export", str(tmp_path / "soup.pt"), "--out", str(tmp_path / "soup.onnx"))
    assert r.returncode == 0, r.stderr
    import onnx
    meta = {p.key: p.value for p in onnx.load(str(tmp_path / "soup.onnx")).metadata_props}
    assert json.loads(meta["tlr_averaged_from"])[1]["path"] == str(tmp_path / "b.pt")
    # another architecture: refused with one line, nothing written
    cfg = json.loads(json.dumps(ck["config"]))
    cfg["model"]["width"] = 0.5
    wide = Detector(from_dict(DetectorExperiment, cfg).model)
    torch.save(dict(ck, config=cfg, model=wide.state_dict()), tmp_path / "wide.pt")
    r = tlr("average", str(trained / "run" / "last.pt"), str(tmp_path / "wide.pt"), "--out", str(tmp_path / "x.pt"))
    assert r.returncode == 2 and "differs" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "x.pt").exists()
    # weights that do not fit their own config: one line too
    torch.save(dict(ck, config=cfg), tmp_path / "mixed.pt")
    r = tlr("export", str(tmp_path / "mixed.pt"), "--out", str(tmp_path / "m.onnx"))
    assert r.returncode == 2 and "do not fit" in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_average_of_exported_models_is_the_mean_of_their_folded_weights(trained, tmp_path):
    """``tlr average a.onnx b.onnx --out soup.onnx``: a soup of runs whose checkpoints are gone."""
    import numpy as np
    import onnx
    import torch
    from onnx import numpy_helper
    r = tlr("export", str(trained / "run" / "last.pt"), "--out", str(tmp_path / "a.onnx"))
    assert r.returncode == 0, r.stderr
    a = onnx.load(str(tmp_path / "a.onnx"))
    b = onnx.load(str(tmp_path / "a.onnx"))
    for t in b.graph.initializer:
        x = numpy_helper.to_array(t)
        if x.dtype.kind == "f":
            t.CopyFrom(numpy_helper.from_array((x * 3).astype(x.dtype), t.name))
    onnx.save(b, str(tmp_path / "b.onnx"))
    r = tlr("average", str(tmp_path / "a.onnx"), str(tmp_path / "b.onnx"), "--out", str(tmp_path / "soup.onnx"))
    assert r.returncode == 0, r.stderr
    soup = onnx.load(str(tmp_path / "soup.onnx"))
    before = {t.name: numpy_helper.to_array(t) for t in a.graph.initializer}
    floats = [t for t in soup.graph.initializer if numpy_helper.to_array(t).dtype.kind == "f"]
    assert floats and all(np.allclose(numpy_helper.to_array(t), 2 * before[t.name], rtol=1e-5) for t in floats)
    meta = {p.key: p.value for p in soup.metadata_props}
    assert [x["path"] for x in json.loads(meta["tlr_averaged_from"])] == [str(tmp_path / "a.onnx"), str(tmp_path / "b.onnx")]
    assert "tlr_metrics" not in meta and json.loads(meta["tlr_config"]) == json.loads(
        {p.key: p.value for p in a.metadata_props}["tlr_config"])
    r = tlr("detect", str(trained / "val" / "frames"), "--out", str(tmp_path / "det"), "--model",
            str(tmp_path / "soup.onnx"), "--backend", "onnxruntime")
    assert r.returncode == 0, r.stderr
    # another architecture, or a checkpoint beside a model: refused with one line, nothing written
    from tlr.config import from_dict
    from tlr.detector.config import DetectorExperiment
    from tlr.detector.model import Detector
    ck = torch.load(trained / "run" / "last.pt", weights_only=False)
    cfg = json.loads(json.dumps(ck["config"]))
    cfg["model"]["width"] = 0.5
    torch.save(dict(ck, config=cfg, model=Detector(from_dict(DetectorExperiment, cfg).model).state_dict()), tmp_path / "wide.pt")
    assert tlr("export", str(tmp_path / "wide.pt"), "--out", str(tmp_path / "wide.onnx")).returncode == 0
    for other in (tmp_path / "wide.onnx", trained / "run" / "last.pt"):
        r = tlr("average", str(tmp_path / "a.onnx"), str(other), "--out", str(tmp_path / "x.onnx"))
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert not (tmp_path / "x.onnx").exists()
