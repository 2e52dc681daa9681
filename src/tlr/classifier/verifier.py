"""The light verifier: a second look at each detection, on a crop of it at one fixed size.

The detector scores a box from features at the scale the box has in the frame, and its training
images hold few lights over about 120 px, so on a new camera large, plain heads come out at
0.3-0.5 while specks on the sky and framed pictures on walls come out at 0.5-0.7 (looked at on
``indonesia``). The verifier sees every candidate resized to the same 32x32 crop (with the
context around it), where a 200 px head and a 20 px head look alike: the scale gap is gone by
construction, as in a two-stage detector's per-box head. It is the state classifier's network
with two classes (background, light), trained on the labelled lights of the training sets
against that detector's own false positives on them (``tlr train-verifier``).

The two opinions are fused as the geometric mean ``sqrt(detector score x light probability)``:
a box must satisfy both, and either can be confident enough to carry a doubtful other. With the
fused threshold ``t``, a candidate needs a detector score of at least ``t**2``, so the detector
runs at that threshold and nothing the fusion could keep is lost.

A model may ask for the crops of big boxes to be low-passed (``tlr_blur``: longer side in frame
pixels, Gaussian sigma in crop pixels): its training lights are softer than a big, crisp head's
crop (docs/detector.md, "Lights the labels left out").

``LightVerifier(model)(frame, boxes) -> (N,)`` probabilities of a light; no torch.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tlr.classifier.runtime import CropModel
from tlr.errors import TlrError

DEFAULT_VERIFIER = Path(__file__).resolve().parent.parent / "models" / "verifier.onnx"
VERIFIER_FORMAT = "tlr-verifier-1"
#: the lowest detector score sent to the verifier (a fused threshold under 0.22 would need less;
#: nobody operates there, and evaluation's sweeps and AP start from it)
MIN_CANDIDATE_SCORE = 0.05


class LightVerifier(CropModel):
    FORMAT = VERIFIER_FORMAT
    WHAT = "a tlr light verifier"
    EXPORT_COMMAND = "tlr train-verifier --export"
    DEFAULT = DEFAULT_VERIFIER

    def __init__(self, model: str | Path | None = None, *, backend: str = "auto", threads: int = 1):
        super().__init__(model, backend=backend, threads=threads)
        if self.class_names != ["background", "light"]:
            raise TlrError(f"{self.path}: verifier classes {self.class_names}, expected ['background', 'light']")
        #: the fused score's threshold the model was shipped with
        self.operating_point = float(self.meta["tlr_operating_point"])
        #: (longer side in frame pixels, sigma in crop pixels): big boxes' crops are low-passed
        self.blur_min_px, self.blur_sigma = (float(v) for v in self.meta.get("tlr_blur", (0.0, 0.0)))

    def __call__(self, frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
        crops = low_pass(self.crops(frame, boxes), boxes, self.blur_min_px, self.blur_sigma)
        return self.full_of_crops(crops)[:, 1]


def low_pass(crops: np.ndarray, boxes: np.ndarray, min_px: float, sigma: float) -> np.ndarray:
    """``crops`` (N, S, S, 3), with those of ``boxes`` (N, 4, frame pixels) whose longer side is
    ``min_px`` or more blurred in place (Gaussian, ``sigma`` crop pixels; 0: none)."""
    if sigma > 0 and len(crops):
        for i in np.nonzero(np.maximum(boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]) >= min_px)[0]:
            crops[i] = cv2.GaussianBlur(crops[i], (0, 0), sigma)
    return crops


def fuse(detector_score: np.ndarray, light_prob: np.ndarray) -> np.ndarray:
    """The fused score: the geometric mean of the detector's score and the verifier's probability."""
    return np.sqrt(np.asarray(detector_score, np.float32) * np.asarray(light_prob, np.float32))


def candidate_threshold(fused_threshold: float) -> float:
    """The detector score a box needs for its fused score to reach ``fused_threshold``."""
    return max(MIN_CANDIDATE_SCORE, fused_threshold ** 2)
