"""The light verifier: a second look at each detection, on a crop of it at one fixed size.

The detector scores a box from features at the scale the box has in the frame, and its training
images hold few lights over about 120 px, so on a new camera large, plain heads come out at
0.3-0.5 while specks on the sky and framed pictures on walls come out at 0.5-0.7 (looked at on
``indonesia``). The verifier sees every candidate resized to the same 32x32 crop (with the
context around it), where a 200 px head and a 20 px head look alike: the scale gap is gone by
construction, as in a two-stage detector's per-box head. It is the state classifier's network
with two classes (background, light), trained on the labelled lights of the training sets
against that detector's own false positives on them (``tlr train-verifier``).

The two opinions are fused as a weighted geometric mean ``d**w x p**(1 - w)`` (``d`` the
detector's score, ``p`` the light probability): a box must satisfy both, and either can be
confident enough to carry a doubtful other. For boxes of the size the detector's training lights
have, ``w`` is 1/2 (the plain geometric mean); a model may ask (``tlr_fusion``) for the detector's
weight to fall, log-linearly in the box's longer side *at the detector's input scale*, to a lower
weight for boxes beyond its training lights' sizes, where its score says least and the verifier
still sees the box at its one size. With the fused threshold ``t``, a candidate needs a detector
score of at least ``t**(1/w)``, so the detector runs at the lowest of those thresholds and
nothing the fusion could keep is lost.

A model may ask for the crops of big boxes to be low-passed (``tlr_blur``: longer side in frame
pixels, Gaussian sigma in crop pixels): its training lights are softer than a big, crisp head's
crop (docs/detector.md, "Lights the labels left out").

``LightVerifier(model)(frame, boxes) -> (N,)`` probabilities of a light; no torch.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tlr.classifier.config import Fusion, Zoom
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
        #: the detector's weight in the fused score by box size (older models: the geometric mean)
        self.fusion = Fusion(*self.meta["tlr_fusion"]) if "tlr_fusion" in self.meta else Fusion()
        #: the second look at big candidates (older models: none)
        self.zoom = Zoom(**self.meta["tlr_zoom"]) if "tlr_zoom" in self.meta else Zoom()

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


def fuse(detector_score: np.ndarray, light_prob: np.ndarray, size: np.ndarray | None = None,
         fusion: Fusion | None = None) -> np.ndarray:
    """The fused score ``d**w x p**(1 - w)`` of boxes of longer side ``size`` (network pixels; the
    default ``Fusion``, or no size: the geometric mean ``sqrt(d x p)``)."""
    d = np.asarray(detector_score, np.float64)
    p = np.asarray(light_prob, np.float64)
    w = (fusion or Fusion()).weights(size)
    return (d ** w * p ** (1 - w)).astype(np.float32)


def candidate_threshold(fused_threshold: float, fusion: Fusion | None = None, size: np.ndarray | None = None):
    """The detector score a box needs for its fused score to reach ``fused_threshold`` (boxes of
    ``size``, network pixels; no size: the lowest over every size)."""
    f = fusion or Fusion()
    if size is None:
        return max(MIN_CANDIDATE_SCORE, fused_threshold ** (1.0 / f.lowest_weight()))
    return np.maximum(MIN_CANDIDATE_SCORE, fused_threshold ** (1.0 / np.asarray(f.weights(size), np.float64)))
