"""``StateClassifier(model)(frame, boxes) -> (N, 4)`` class probabilities (red, yellow, green,
off) of each box's crop, on one thread, no torch: OpenVINO where it is installed (bf16 where the
CPU has it, a dynamic batch: 0.08 ms for one crop, 0.45 ms for 16 here), else ONNX Runtime
(fp32: 1.5 ms for 16)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tlr.classifier.crops import crops_batch
from tlr.errors import TlrError

DEFAULT_CLASSIFIER = Path(__file__).resolve().parent.parent / "models" / "classifier.onnx"
FORMAT = "tlr-classifier-1"


class StateClassifier:
    """``backend``: ``auto`` (OpenVINO if importable, else ONNX Runtime), ``openvino``,
    ``openvino-fp32`` or ``onnxruntime``."""

    def __init__(self, model: str | Path | None = None, *, backend: str = "auto", threads: int = 1):
        import onnxruntime as ort

        path = Path(model) if model else DEFAULT_CLASSIFIER
        if not path.is_file():
            raise TlrError(f"classifier model not found: {path}")
        if backend not in ("auto", "openvino", "openvino-fp32", "onnxruntime"):
            raise TlrError(f"classifier backend must be auto, openvino, openvino-fp32 or onnxruntime, got {backend!r}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        try:
            sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as e:
            raise TlrError(f"{path}: not a loadable ONNX model ({str(e).splitlines()[0][:120]})") from None
        raw = sess.get_modelmeta().custom_metadata_map
        if raw.get("tlr_format") is None or json.loads(raw["tlr_format"]) != FORMAT:
            raise TlrError(f"{path}: not a tlr state classifier (export it with 'tlr train-classifier --export')")
        self.path = path
        self.size = int(json.loads(raw["tlr_input_size"]))
        self.context = float(json.loads(raw["tlr_context"]))
        self.class_names = json.loads(raw["tlr_class_names"])
        self._run = lambda x: sess.run(None, {"crops": x})[0]
        self.backend = "onnxruntime"
        if backend != "onnxruntime":
            try:
                import openvino as ov
            except ImportError:
                if backend != "auto":
                    raise TlrError("the openvino backend needs the openvino package") from None
            else:
                core = ov.Core()
                config = {"INFERENCE_NUM_THREADS": threads}
                if backend == "openvino-fp32":
                    config["INFERENCE_PRECISION_HINT"] = "f32"
                compiled = core.compile_model(core.read_model(str(path)), "CPU", config)
                request = compiled.create_infer_request()
                self._run = lambda x: request.infer({0: x})[0]
                self.backend = backend if backend != "auto" else "openvino"

    @classmethod
    def from_config(cls, run) -> "StateClassifier | None":
        """The classifier a pipeline config (``PipelineConfig.classifier``) asks for, or None."""
        return cls(run.model, backend=run.backend) if run.enabled else None

    def crops(self, frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        return crops_batch(frame, np.asarray(boxes, np.float32).reshape(-1, 4), self.size, self.context)

    def probs_of_crops(self, crops_bgr: np.ndarray) -> np.ndarray:
        if len(crops_bgr) == 0:
            return np.zeros((0, 4), np.float32)
        x = np.ascontiguousarray(crops_bgr[..., ::-1].transpose(0, 3, 1, 2), dtype=np.float32) * (1 / 255.0)
        logits = np.asarray(self._run(x), np.float32)
        e = np.exp(logits - logits.max(1, keepdims=True))
        return (e / e.sum(1, keepdims=True)).astype(np.float32)

    def __call__(self, frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        return self.probs_of_crops(self.crops(frame, boxes))
