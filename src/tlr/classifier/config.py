"""The state classifier's experiment schema (no torch: the runtime reads it from model metadata)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tlr.errors import TlrError


@dataclass(frozen=True)
class ClassifierData:
    """Lights to learn from: label files (any readable format, their ``split``), folders of
    single-light crops (``red/ yellow/ green/ [off/]``), and synthetic stills generated once."""

    labels: tuple[str, ...] = ()
    split: str | None = "train"
    crop_folders: tuple[str, ...] = ()
    synth_stills: int = 0
    synth_seed: int = 1000             # far from the seeds the benchmarks' drives use (21-33)
    size: int = 32                     # network input, pixels (square)
    context: float = 1.5               # crop side = this many times the box's longer side
    min_height: float = 3.0            # shorter labelled boxes are skipped
    real_share: float = 0.5            # share of each batch drawn from real lights (the rest synthetic)
    shrink_prob: float = 0.35          # a light is shown as it would look smaller (further away) ...
    shrink_min_px: float = 5.0         # ... down to this longer side, never below
    jitter: float = 0.12               # box centre shift, std as a fraction of the longer side
    scale_jitter: float = 0.2          # box size change, std of its log
    brightness: float = 0.15
    contrast: float = 0.25
    noise: float = 4.0                 # std of added grey noise, levels, at most
    blur: float = 0.2                  # probability of a slight Gaussian blur
    flip: float = 0.5                  # left-right flip (horizontal heads come in both orders)
    white_balance: float = 0.0         # another camera's colour (tlr.augment.camera_colour): off for the
    gamma: float = 0.0                 # state classifier, whose label is the hue; the verifier's two
    saturation: float = 0.0            # classes are not

    def validate(self) -> None:
        if self.size < 8 or self.size % 8:
            raise TlrError(f"data.size must be a multiple of 8 and >= 8, got {self.size}")
        if self.context < 1:
            raise TlrError(f"data.context must be >= 1, got {self.context}")
        if not 0 <= self.real_share <= 1:
            raise TlrError(f"data.real_share must be in [0, 1], got {self.real_share}")


@dataclass(frozen=True)
class ClassifierTrainConfig:
    seed: int = 0
    epochs: int = 12
    steps_per_epoch: int = 300
    batch_size: int = 256
    lr: float = 0.003
    weight_decay: float = 0.0001
    threads: int = 2
    out: str = "runs/classifier"
    val_labels: tuple[str, ...] = ()
    val_split: str | None = "val"
    val_synth_stills: int = 0          # also scored on this many synthetic stills (seed: data.synth_seed + 1)


@dataclass(frozen=True)
class ClassifierExperiment:
    width: int = 16                    # channels of the first convolution
    red_yellow: bool = False           # a fifth class, red and amber lit together (the German/UK/Austrian
                                       # "get ready"); else it is learnt as red
    data: ClassifierData = field(default_factory=ClassifierData)
    train: ClassifierTrainConfig = field(default_factory=ClassifierTrainConfig)


@dataclass(frozen=True)
class VerifierNegatives:
    """Where the verifier's background crops come from: a detector's detections on the training
    images that overlap no labelled light by ``max_iou`` or more and no don't-care box: what that
    detector is fooled by, at the scales where it is, and its badly placed boxes on real lights."""

    detector: str | None = None        # ONNX file; None = the shipped detector
    score_threshold: float = 0.15      # mine detections at this score or more (the candidates the verifier will see)
    max_iou: float = 0.4               # a detection overlapping every labelled light by less is background: beside
                                       # it, on part of it, or a box too large (two heads, the pole): the labels'
                                       # box definition, as Fast R-CNN's background boxes (IoU under 0.5)
    share: float = 0.5                 # share of each batch drawn from them
    balance: str = "source"            # "source": each label file's and the synthetic stills' false positives
                                       # weigh the same (no one camera defines background); "pooled": real
                                       # and synthetic halves, uniform within each
    shrink: bool = False               # show the background smaller too, as the lights are (data.shrink_prob):
                                       # sharpness then is a cue for neither class (not better over two seeds: docs/findings.md)
    exhaustive: tuple[str, ...] = ()   # label files (of data.labels) that box every light: their false positives
                                       # are background for certain (the synthetic stills always are)
    clean_threshold: float | None = None  # two rounds: a first verifier trained against the exhaustive sources'
                                       # background only scores the other sources' background, and the boxes it
                                       # calls a light at this probability or more are dropped (lights the labels
                                       # left out: DTLD boxes only unoccluded 3-lamp vehicle heads); None: one round

    def validate(self) -> None:
        if self.clean_threshold is not None and not 0 < self.clean_threshold < 1:
            raise TlrError(f"negatives.clean_threshold must be in (0, 1), got {self.clean_threshold}")
        if self.balance not in ("source", "pooled"):
            raise TlrError(f"negatives.balance must be source or pooled, got {self.balance!r}")
        if not 0 < self.score_threshold < 1:
            raise TlrError(f"negatives.score_threshold must be in (0, 1), got {self.score_threshold}")
        if not 0 < self.max_iou <= 0.5:
            raise TlrError(f"negatives.max_iou must be in (0, 0.5], got {self.max_iou}")
        if not 0 < self.share < 1:
            raise TlrError(f"negatives.share must be in (0, 1), got {self.share}")


@dataclass(frozen=True)
class Fusion:
    """How the light verifier's probability ``p`` and the detector's score ``d`` are fused: the
    detector's weight ``w`` in ``d**w x p**(1 - w)`` is ``weight`` for boxes whose longer side at
    the detector's input scale is at most ``from_px``, ``weight_big`` from ``to_px`` on, log-linear
    between (``weight_big == weight``: one weight for every size; 0.5: the geometric mean). A
    run-time setting written into the model (``tlr_fusion``), not a training one."""

    weight: float = 0.5
    weight_big: float = 0.5
    from_px: float = 32.0
    to_px: float = 128.0

    def __post_init__(self):
        if not (0 < self.weight < 1 and 0 < self.weight_big < 1):
            raise TlrError(f"fusion weights must be in (0, 1), got {self.weight} and {self.weight_big}")
        if not 0 < self.from_px < self.to_px:
            raise TlrError(f"fusion sizes must satisfy 0 < from_px < to_px, got {self.from_px} and {self.to_px}")

    def weights(self, size: np.ndarray | None) -> np.ndarray | float:
        """``w`` for boxes of longer side ``size`` (network pixels); None: ``weight``."""
        if size is None or self.weight_big == self.weight:
            return self.weight
        x = np.clip(np.log(np.maximum(np.asarray(size, np.float64), 1e-6) / self.from_px)
                    / np.log(self.to_px / self.from_px), 0.0, 1.0)
        return self.weight + (self.weight_big - self.weight) * x

    def lowest_weight(self) -> float:
        return min(self.weight, self.weight_big)

    def describe(self) -> str:
        """The fused score, in words."""
        if self.weight_big == self.weight:
            return "sqrt(detector score x light probability)" if self.weight == 0.5 else \
                f"detector score^{self.weight:g} x light probability^{1 - self.weight:g}"
        return (f"detector score^w x light probability^(1 - w), w = {self.weight:g} for boxes up to {self.from_px:g} px "
                f"long at the detector's input scale, falling log-linearly to {self.weight_big:.3g} at {self.to_px:g} px "
                "and over")


@dataclass(frozen=True)
class Zoom:
    """A second look at big candidates (ours; an image pyramid per box, as SNIP sees each object at
    the scales it was trained on): the detector runs again on a window around each candidate whose
    longer side at its input is at least ``min_px`` (and whose score is at least ``min_score``; the
    ``max_windows`` best a frame), ``context`` times that side, resized to ``size`` network pixels,
    so the head is seen at about ``size / context`` pixels, where the detector's training lights
    are; its boxes there are verified and fused like the others. ``min_px`` 0: off. A run-time
    setting written into the model (``tlr_zoom``)."""

    min_px: float = 0.0
    min_score: float = 0.1
    context: float = 3.0
    size: int = 128
    max_windows: int = 8

    def __post_init__(self):
        if self.min_px < 0 or not 0 < self.min_score < 1 or self.context < 1 or self.max_windows < 1:
            raise TlrError(f"zoom: min_px >= 0, 0 < min_score < 1, context >= 1 and max_windows >= 1 are needed, got "
                           f"{self.min_px}, {self.min_score}, {self.context} and {self.max_windows}")
        if self.size <= 0 or self.size % 32:
            raise TlrError(f"zoom.size must be a positive multiple of 32, got {self.size}")

    @property
    def enabled(self) -> bool:
        return self.min_px > 0

    def describe(self) -> str:
        """The second look, in words."""
        if not self.enabled:
            return "no second look at big candidates"
        return (f"candidates at least {self.min_px:g} px long at the detector's input and scored {self.min_score:g} or "
                f"more (the {self.max_windows} best a frame) are detected again in a window {self.context:g} times "
                f"their size, resized to {self.size} px, and the window's boxes that overlap them are verified too")


@dataclass(frozen=True)
class VerifierExperiment:
    """The light verifier (``tlr train-verifier``): the classifier's network with two classes,
    background and light, on the same crops, trained on labelled lights against a detector's own
    false positives. ``operating_point`` is the threshold on the fused score
    ``sqrt(detector score x verifier probability)`` written into the model (chosen on the
    never-seen set's sweep: docs/detector.md)."""

    width: int = 16
    operating_point: float = 0.6
    blur_min_px: float = 0.0           # at run time, the crop of a box whose longer side is at least this many
    blur_sigma: float = 0.0            # frame pixels is low-passed with a Gaussian of this sigma (crop pixels;
                                       # 0: never): the training lights are softer than a big, crisp head's crop
                                       # (docs/detector.md)
    fusion: Fusion = field(default_factory=Fusion)   # the detector's weight in the fused score, by box size
    zoom: Zoom = field(default_factory=Zoom)         # a second look at big candidates in windows (off by default)
    data: ClassifierData = field(default_factory=ClassifierData)
    negatives: VerifierNegatives = field(default_factory=VerifierNegatives)
    train: ClassifierTrainConfig = field(default_factory=ClassifierTrainConfig)
