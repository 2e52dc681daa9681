"""``tlr export``: checkpoint -> ONNX with metadata, checked against PyTorch; optional INT8.

Metadata (``metadata_props`` of the ONNX model, JSON values): ``tlr_input_size`` [w, h],
``tlr_strides``, ``tlr_class_names``, ``tlr_config`` (the resolved experiment),
``tlr_code_version``, ``tlr_format`` = ``tlr-detector-1``.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import torch

from tlr import __version__
from tlr.detector.config import DetectorExperiment
from tlr.detector.model import Detector
from tlr.errors import TlrError
from tlr.io.files import atomic_path
from tlr.io.models import load_weights, read_checkpoint

log = logging.getLogger(__name__)
FORMAT = "tlr-detector-1"


def load_checkpoint(path: str | Path) -> tuple[Detector, DetectorExperiment, dict]:
    ck, exp = read_checkpoint(path, DetectorExperiment, "a tlr")
    return load_weights(Detector(exp.model), ck["model"], path), exp, ck


def export_onnx(checkpoint: str | Path, out: str | Path, *, check: bool = True, opset: int = 17,
                input_size: tuple[int, int] | None = None, score_threshold: float | None = None,
                pyramid: tuple[float, ...] | None = None) -> dict:
    """Export the EMA weights to ONNX, write metadata, and check that ONNX Runtime reproduces
    PyTorch's outputs on a random and a real-looking input. ``input_size`` (w, h) overrides the
    trained input size (the network is fully convolutional). Batch, height and width are dynamic
    axes (any multiple of 32): the runtime fixes the frame input to the metadata's size and also
    runs small windows around tracked lights (``DetectorRuntime.detect_rois``)."""
    import dataclasses

    import onnx

    model, exp, ck = load_checkpoint(checkpoint)
    if input_size is not None:
        w, h = input_size
        exp = dataclasses.replace(exp, model=dataclasses.replace(exp.model, input_width=w, input_height=h))
        exp.model.resolved()
    if score_threshold is not None:  # the operating point stored in the model's metadata
        exp = dataclasses.replace(exp, detect=dataclasses.replace(exp.detect, score_threshold=score_threshold))
    if pyramid is not None:          # the run-time pyramid stored in the model's metadata
        exp = dataclasses.replace(exp, detect=dataclasses.replace(exp.detect, pyramid=tuple(pyramid)))
    m = exp.model
    x = torch.rand(1, 3, m.input_height, m.input_width)
    names = [f"stride{s}" for s in model.strides]
    out = Path(out)
    with atomic_path(out) as tmp:
        torch.onnx.export(model, (x,), str(tmp), input_names=["image"], output_names=names, opset_version=opset,
                          dynamo=False, dynamic_axes={"image": {0: "batch", 2: "height", 3: "width"},
                                                      **{n: {0: "batch", 1: f"{n}_h", 2: f"{n}_w"} for n in names}})
        proto = onnx.load(str(tmp))
        from tlr.config import to_dict
        meta = {"tlr_format": FORMAT, "tlr_input_size": [m.input_width, m.input_height],
                "tlr_strides": list(model.strides), "tlr_class_names": ck.get("class_names"),
                "tlr_config": to_dict(exp), "tlr_code_version": __version__,
                "tlr_train_step": ck.get("step"), "tlr_metrics": ck.get("metrics")}
        if ck.get("averaged_from"):
            meta["tlr_averaged_from"] = ck["averaged_from"]
        for k, v in meta.items():
            p = proto.metadata_props.add()
            p.key, p.value = k, json.dumps(v)
        onnx.save(proto, str(tmp))
        report = {"max_abs_diff": None}
        if check:
            report = check_parity(model, tmp, (m.input_width, m.input_height))
            if report["max_abs_diff"] > 1e-3 * max(1.0, report["max_abs_output"]):
                raise TlrError(f"ONNX and PyTorch outputs differ by {report['max_abs_diff']:.2e}; export refused")
    return report


def check_parity(model: Detector, onnx_path: Path, input_size: tuple[int, int]) -> dict:
    """Largest difference between PyTorch and ONNX Runtime outputs at the input size and on a
    batch of two 96x96 windows (the dynamic axes)."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    w, h = input_size
    rng = np.random.default_rng(0)
    worst, scale = 0.0, 0.0
    for x in (rng.random((1, 3, h, w), dtype=np.float32), np.full((1, 3, h, w), 0.45, np.float32),
              rng.random((2, 3, 96, 96), dtype=np.float32)):
        with torch.no_grad():
            ref = [o.numpy() for o in model(torch.from_numpy(x))]
        got = sess.run(None, {"image": x})
        for r, g in zip(ref, got):
            worst = max(worst, float(np.abs(r - g).max()))
            scale = max(scale, float(np.abs(r).max()))
    return {"max_abs_diff": worst, "max_abs_output": scale}


def quantize_int8(onnx_path: str | Path, out: str | Path, calibration_images: list[Path], limit: int = 64) -> None:
    """Static INT8 quantisation (QDQ, per-channel weights) with ONNX Runtime, calibrated on
    letterboxed training images."""
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    from tlr.detector.postprocess import Letterbox, to_input_tensor
    from tlr.io.files import read_image

    onnx_path, out = Path(onnx_path), Path(out)
    meta = read_metadata(onnx_path)
    w, h = meta["tlr_input_size"]
    images = calibration_images[:: max(1, len(calibration_images) // limit)][:limit]
    if not images:
        raise TlrError("INT8 calibration needs at least one image")

    class Reader(CalibrationDataReader):
        def __init__(self):
            self.it = iter(images)

        def get_next(self):
            p = next(self.it, None)
            if p is None:
                return None
            img = read_image(p)
            lb = Letterbox.fit(img.shape[1], img.shape[0], w, h)
            return {"image": to_input_tensor(lb.apply(img, w, h))}

    import tempfile

    with tempfile.TemporaryDirectory() as td, atomic_path(out) as tmp:
        pre = Path(td) / "pre.onnx"
        quant_pre_process(str(onnx_path), str(pre), skip_symbolic_shape=True)
        quantize_static(str(pre), str(tmp), Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8)
        import onnx
        proto = onnx.load(str(tmp))
        del proto.metadata_props[:]
        for k, v in meta.items():
            p = proto.metadata_props.add()
            p.key, p.value = k, json.dumps(v)
        onnx.save(proto, str(tmp))


def read_metadata(path: Path) -> dict:
    import onnx

    proto = onnx.load(str(path), load_external_data=False)
    return {p.key: json.loads(p.value) for p in proto.metadata_props}


def set_run_time_options(model: str | Path, out: str | Path, *, score_threshold: float | None = None,
                         pyramid: tuple[float, ...] | None = None) -> dict:
    """Copy an exported model with its run-time options (``detect.score_threshold``,
    ``detect.pyramid``) rewritten in its metadata; the network and its weights are untouched
    (byte for byte), so what was measured of it still holds. Returns the new ``detect`` section."""
    import onnx

    from tlr.io.models import read_tlr_onnx

    read_tlr_onnx(Path(model), FORMAT, "a tlr detector", "tlr export")   # one-line refusal of a foreign file
    proto = onnx.load(str(model))
    props = {p.key: p for p in proto.metadata_props}
    cfg = json.loads(props["tlr_config"].value)
    detect = cfg.setdefault("detect", {})
    if score_threshold is not None:
        if not 0 <= score_threshold <= 1:
            raise TlrError(f"score threshold must be in [0, 1], got {score_threshold}")
        detect["score_threshold"] = float(score_threshold)
    if pyramid is not None:
        if any(not 0.1 <= p < 1 for p in pyramid):
            raise TlrError(f"pyramid scales must be in [0.1, 1), got {list(pyramid)}")
        detect["pyramid"] = [float(p) for p in pyramid]
    props["tlr_config"].value = json.dumps(cfg)
    with atomic_path(Path(out)) as tmp:
        onnx.save(proto, str(tmp))
    return detect

