"""The detector's configuration schema (no torch here: the runtime reads it from model metadata)."""

from __future__ import annotations

from dataclasses import dataclass, field

from tlr.errors import TlrError

#: The paper's Table 3 variants: (keep first residual stage, filter multiplier, fusion, strides).
VARIANTS = {
    "ours": (True, 1.0, "add", (8, 16, 32)),
    "mf": (True, 2.0, "concat", (8, 16, 32)),
    "br": (False, 1.0, "concat", (4, 8, 16)),
    "mu": (True, 1.0, "concat", (4, 16, 32)),
    "mfbr": (False, 2.0, "concat", (4, 8, 16)),
}


@dataclass(frozen=True)
class ModelConfig:
    """Network shape. ``variant`` picks a Table 3 row; ``strides`` overrides its output strides
    (any subset of 4, 8, 16, 32 in increasing order) and ``fusion`` its fusion ("add" or "concat",
    for the paper's claim that Add beats Concat on the same network)."""

    variant: str = "ours"
    width: float = 1.0                 # channel multiplier on top of the variant's
    strides: tuple[int, ...] | None = None
    fusion: str | None = None
    num_classes: int = 4
    input_width: int = 512             # network input, pixels (multiple of the largest stride)
    input_height: int = 288

    def resolved(self) -> tuple[bool, float, str, tuple[int, ...]]:
        if self.variant not in VARIANTS:
            raise TlrError(f"model.variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}")
        first, mult, fusion, strides = VARIANTS[self.variant]
        strides = tuple(self.strides) if self.strides else strides
        if self.fusion is not None:
            if self.fusion not in ("add", "concat"):
                raise TlrError(f"model.fusion must be add or concat, got {self.fusion!r}")
            fusion = self.fusion
        if list(strides) != sorted(set(strides)) or not set(strides) <= {4, 8, 16, 32}:
            raise TlrError(f"model.strides must be increasing values from 4, 8, 16, 32, got {strides}")
        if self.input_width % max(strides) or self.input_height % max(strides):
            raise TlrError(f"model input {self.input_width}x{self.input_height} must be a multiple of stride {max(strides)}")
        return first, mult * self.width, fusion, strides


@dataclass(frozen=True)
class DataConfig:
    """Training data: label files (any readable format) with the split to take, plus synthetic
    stills generated before training."""

    labels: tuple[str, ...] = ()
    split: str | None = "train"
    synth_stills: int = 0              # synthetic stills with drawn heads
    synth_width: int = 1280            # size of the generated stills
    synth_height: int = 720
    synth_paste: int = 0               # stills with real crops pasted on real backgrounds
    paste_crops: str | None = None
    paste_backgrounds: str | None = None
    crop_width: int = 320              # training crop, pixels of the network's input scale
    crop_height: int = 320
    scale_jitter: tuple[float, float] = (0.6, 1.6)
    light_centred_crops: float = 0.7   # fraction of crops centred near a labelled light
    flip: float = 0.5
    brightness: float = 0.25
    contrast: float = 0.25
    blur: float = 0.2                  # probability of a small Gaussian blur
    noise: float = 4.0                 # std of additive Gaussian noise (0-255 scale), max
    # -- generalisation (all off by default, so earlier configs train as they did; see docs/detector.md)
    light_heights: tuple[float, float] | None = None   # light-centred crops: the light's height in
                                       # network pixels log-uniform in this range (else scale_jitter)
    max_upscale: float = 2.5           # ... but never more than this many network pixels per image pixel
    background_scale: tuple[float, float] | None = None  # other crops: scale relative to the run-time
                                       # one, log-uniform (else scale_jitter): skies, wires, trees at every scale
    aspect_jitter: float = 0.0         # x/y stretch log-uniform within 1/(1+a)..(1+a) (stretched, wide-angle images)
    white_balance: float = 0.0         # colour temperature: B and R gains exp(+-t), t uniform within this
    gamma: float = 0.0                 # gamma log-uniform within 1/(1+g)..(1+g)
    saturation: float = 0.0            # saturation scaled within 1-s..1+s (mixing with grey: the hue stays)
    haze: float = 0.0                  # probability of a veil of bright air (up to 35 %)
    vignette: float = 0.0              # probability of darkened corners
    jpeg: float = 0.0                  # probability of JPEG re-compression at quality 25-90
    paste_lights: float = 0.0          # probability of pasting 1-3 real labelled lights from other images
    paste_heights: tuple[float, float] = (8.0, 160.0)  # their height in network pixels, log-uniform
    paste_synth: float = 0.0           # probability of pasting 1-2 rendered heads (tlr.synth.heads; any state,
                                       # dark ones too, on a pole or not, shaded and blurred like the crop)
    paste_synth_heights: tuple[float, float] = (12.0, 240.0)  # their box's long side, network pixels, log-uniform
    paste_synth_off: float = 0.15      # share of them drawn dark (every lamp off)
    mined: str | None = None           # `tlr mine` file: a detector's confident detections on these training images
                                       # that match no label: wires, signs, car edges that fooled it, and (measured:
                                       # most of them on DTLD) real lights the labels left out. Used as ...
    hard_negative_crops: float = 0.0   # ... hard negatives: this share of the crops not centred on a light is
                                       # centred on one of them instead (at the run-time scale, jittered) ...
    mined_dontcare: bool = False       # ... or as don't-care boxes (neither a light nor background in the loss), so
                                       # that an unlabelled light does not teach the network to miss lights like it
    paste_distractors: float = 0.0     # probability of drawing 1-3 things that are not lights into a crop (hard
                                       # negatives, no box): sign panels (some flush beside a labelled light), car
                                       # tail-light pairs, street lamps on posts, overhead wires, bare branches
    paste_foliage: float = 0.0         # probability of drawing a tree's canopy with the sky showing through small
                                       # gaps (hard negatives, no box): a pale spot ringed by dark green looks
                                       # like a lit green lamp at 6-16 px
    paste_crop_lights: float = 0.0     # probability of pasting 1-2 of the real light crops in data.paste_crops (a
                                       # red/ yellow/ green/ folder: heads photographed close, 30-140 px, mostly
                                       # against the sky) into a crop, at up to twice their own size: real heads
                                       # larger than the labelled images' (whose lights are small at the input)
    paste_crop_heights: tuple[float, float] = (24.0, 200.0)  # their height in network pixels, log-uniform
    paste_crop_horizontal: float = 0.0  # probability that a pasted real head is turned on its side (the crops are
                                       # all vertical); its long side is then drawn from paste_crop_heights
    paste_synth_empty: bool = False    # paste them only into crops that show no real light (so that no real
                                       # light's crop is changed: the real sources keep all their own samples)


@dataclass(frozen=True)
class LossConfig:
    radius: float = 1.0                # positives: cells whose centre lies within radius*stride of the box centre
    obj_weight: float = 1.0
    box_weight: float = 2.0
    cls_weight: float = 1.0
    focal_gamma: float = 2.0
    focal_alpha: float = 0.25


@dataclass(frozen=True)
class TrainConfig:
    seed: int = 0
    epochs: int = 20
    steps_per_epoch: int = 300
    batch_size: int = 16
    lr: float = 2e-3
    weight_decay: float = 5e-4
    warmup_steps: int = 200
    ema_decay: float = 0.999
    bf16: bool = True
    channels_last: bool = True
    workers: int = 1
    threads: int = 0                   # torch intra-op threads, 0 = library default
    out: str = "runs/detector"
    init_from: str = ""                # weights that start this run (fine-tuning, fresh optimiser and schedule): a
                                       # checkpoint (its EMA weights), an exported .onnx, or "shipped" (this package's model)
    val_labels: tuple[str, ...] = ()
    val_split: str | None = "val"
    val_every: int = 1                 # epochs
    val_limit: int = 0                 # images per val run (0 = all)


@dataclass(frozen=True)
class DetectConfig:
    """Post-processing at run time and in evaluation."""

    score_threshold: float = 0.35      # the operating point
    nms_iou: float = 0.45
    max_detections: int = 100
    min_score_for_ap: float = 0.01     # keep low-score boxes for AP
    pyramid: tuple[float, ...] = ()    # run time: further whole-frame scales for lights too large for the
                                       # full-frame pass (DetectorRuntime; measured in docs/detector.md)
    pyramid_min_height: float = 64.0   # ... whose boxes count from this many network pixels tall


@dataclass(frozen=True)
class DetectorExperiment:
    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    detect: DetectConfig = field(default_factory=DetectConfig)
