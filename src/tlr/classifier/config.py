"""The state classifier's experiment schema (no torch: the runtime reads it from model metadata)."""

from __future__ import annotations

from dataclasses import dataclass, field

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
    data: ClassifierData = field(default_factory=ClassifierData)
    negatives: VerifierNegatives = field(default_factory=VerifierNegatives)
    train: ClassifierTrainConfig = field(default_factory=ClassifierTrainConfig)
