"""``StateClassifier(model)(frame, boxes) -> (N, 4)`` class probabilities (red, yellow, green,
off) of each box's crop (a model with the fifth class red_yellow counts it as red there;
``read`` gives its share apart, ``full`` every class), on one thread, no torch: OpenVINO where it is installed (bf16 where the
CPU has it, a dynamic batch), else ONNX Runtime (fp32). Timings: docs/classifier.md."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tlr.classifier.crops import crops_batch, network_input
from tlr.errors import TlrError
from tlr.io.models import read_tlr_onnx

DEFAULT_CLASSIFIER = Path(__file__).resolve().parent.parent / "models" / "classifier.onnx"
FORMAT = "tlr-classifier-1"


class CropModel:
    """A small network on square crops of boxes, opened without torch: OpenVINO where it is
    installed (bf16 where the CPU has it, a dynamic batch), else ONNX Runtime. ``backend``:
    ``auto`` (OpenVINO if importable, else ONNX Runtime), ``openvino``, ``openvino-fp32`` or
    ``onnxruntime``. Subclasses name their file format and default model."""

    FORMAT = ""
    WHAT = ""
    EXPORT_COMMAND = ""
    DEFAULT: Path

    def __init__(self, model: str | Path | None = None, *, backend: str = "auto", threads: int = 1):
        path = Path(model) if model else self.DEFAULT
        if not path.is_file():
            raise TlrError(f"{self.WHAT.removeprefix('a tlr ')} model not found: {path}")
        if backend not in ("auto", "openvino", "openvino-fp32", "onnxruntime"):
            raise TlrError(f"{self.WHAT.removeprefix('a tlr ')} backend must be auto, openvino, openvino-fp32 or "
                           f"onnxruntime, got {backend!r}")
        meta, sess = read_tlr_onnx(path, self.FORMAT, self.WHAT, self.EXPORT_COMMAND, threads)
        self.path, self.meta = path, meta
        self.size = int(meta["tlr_input_size"])
        self.context = float(meta["tlr_context"])
        self.class_names = list(meta["tlr_class_names"])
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

    def crops(self, frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        """(N, S, S, 3) BGR uint8 crops of ``boxes`` (xyxy) in ``frame`` (BGR, or grey: converted)."""
        if frame.ndim == 2 or frame.shape[2] == 1:
            frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        return crops_batch(frame, np.asarray(boxes, np.float32).reshape(-1, 4), self.size, self.context)

    def full_of_crops(self, crops_bgr: np.ndarray) -> np.ndarray:
        """(N, classes) probabilities, every class of the model."""
        if len(crops_bgr) == 0:
            return np.zeros((0, len(self.class_names)), np.float32)
        logits = np.asarray(self._run(network_input(crops_bgr)), np.float32)
        e = np.exp(logits - logits.max(1, keepdims=True))
        return (e / e.sum(1, keepdims=True)).astype(np.float32)


class StateClassifier(CropModel):
    FORMAT = FORMAT
    WHAT = "a tlr state classifier"
    EXPORT_COMMAND = "tlr train-classifier --export"
    DEFAULT = DEFAULT_CLASSIFIER

    def __init__(self, model: str | Path | None = None, *, backend: str = "auto", threads: int = 1):
        super().__init__(model, backend=backend, threads=threads)
        #: whether the model tells red+amber (class 4) from red alone
        self.red_yellow = self.class_names[4:5] == ["red_yellow"]

    @classmethod
    def from_config(cls, run) -> "StateClassifier | None":
        """The classifier a pipeline config (``PipelineConfig.classifier``) asks for, or None."""
        return cls(run.model, backend=run.backend) if run.enabled else None

    @staticmethod
    def _split(full: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        if full.shape[1] == 4:
            return full, None
        probs = full[:, :4].copy()
        probs[:, 0] += full[:, 4]            # red+amber is a red (stop) in the four classes
        return probs, full[:, 4] / np.maximum(probs[:, 0], 1e-6)

    def probs_of_crops(self, crops_bgr: np.ndarray) -> np.ndarray:
        return self._split(self.full_of_crops(crops_bgr))[0]

    def full(self, frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        return self.full_of_crops(self.crops(frame, boxes))

    def read(self, frame: np.ndarray, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(N, 4) probabilities as ``__call__``, and (N,) the share of red+amber in each red
        (None for a model without that class)."""
        return self._split(self.full(frame, boxes))

    def __call__(self, frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        return self.probs_of_crops(self.crops(frame, boxes))
