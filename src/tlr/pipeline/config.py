"""The pipeline's configuration: one YAML file maps onto these dataclasses (``tlr run --config``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tlr.config import require
from tlr.errors import TlrError
from tlr.pipeline.camera_motion import CameraMotionConfig
from tlr.pipeline.scene_cut import SceneCutConfig
from tlr.recognition.buffer import BufferConfig
from tlr.recognition.colour import ColourConfig
from tlr.recognition.mser import MserConfig
from tlr.recognition.state import StateConfig
from tlr.tracking.icft import ICFTConfig

BACKENDS = ("auto", "openvino", "openvino-fp32", "onnxruntime")
#: every field with its default and a comment, shipped in the package (``tlr config`` writes a copy)
DEFAULT_CONFIG_FILE = Path(__file__).resolve().parent.parent / "configs" / "pipeline.yaml"


@dataclass(frozen=True)
class DetectorRunConfig:
    model: str | None = None          # ONNX file; None = the shipped model
    backend: str = "auto"
    threads: int = 1                  # inference threads (the tracker keeps the other core)
    score_threshold: float | None = None   # None = the model's operating point
    pyramid: tuple[float, ...] | None = None   # further whole-frame scales for large lights; None = the model's
    verifier: str = "auto"            # a second look at each detection (tlr.classifier.verifier): auto (the shipped
                                      # verifier with the shipped detector) | none | an ONNX file; with one,
                                      # score_threshold applies to the fused score
    one_box: float = 1.5              # the runtime's thinning of boxes inside boxes (DetectorRuntime's one_box, 0.5
                                      # for single images); off here (above 1): the buffer resolves a second box
                                      # with the targets (buffer.second_box). Measured at 0.5 (its first version) on the synthetic drives
                                      # against off: state accuracy seeds 22 / 23 0.989 -> 0.985, seed 24 P / R
                                      # 0.927 / 0.584 -> 0.920 / 0.577 (docs/pipeline.md)

    def validate(self) -> None:
        require(self, backend=BACKENDS, threads=">=1", score_threshold="0..1", one_box=">0")
        if self.pyramid is not None and any(not 0.1 <= p < 1 for p in self.pyramid):
            raise TlrError(f"pyramid: scales must be in [0.1, 1); found {list(self.pyramid)}")


@dataclass(frozen=True)
class ClassifierRunConfig:
    """The state classifier on each seen light's crop, every frame (``tlr.classifier``; its
    probabilities join the colour cues at ``colour.classifier_weight``)."""

    enabled: bool = True
    model: str | None = None          # ONNX file; None = the shipped classifier
    backend: str = "auto"             # auto (OpenVINO if installed) | openvino | openvino-fp32 | onnxruntime
    every: int = 1                    # each light's crop is read on every n-th frame (staggered by id); between,
                                      # its last reading stands

    def validate(self) -> None:
        require(self, backend=BACKENDS, every=">=1")


@dataclass(frozen=True)
class RoiConfig:
    """Refinement between full-frame detections (ours; production stacks detect in regions of
    interest): every frame, the detector runs on a small window around each tracked light, and
    a box it finds there re-centres the target. Lifetime stays with the inter-frame buffer
    (unless ``keeps_alive``)."""

    enabled: bool = True
    size: int = 96                    # window side in network pixels (a multiple of 32)
    small_size: int = 0               # a light whose context fits in this many network pixels (at the same
                                      # sharpness) gets a window this small instead (0: every window is `size`)
    context: float = 3.0              # window side >= this many times the light's long side
    zoom: float = 1.25                # windows up to this many times finer than the full-frame detection (never
                                      # finer than the frame's own pixels where the full frame is shrunk; 1280x720:
                                      # native pixels; within the training scale jitter; measured in docs/pipeline.md)
    max_targets: int = 16             # per frame, the most confident targets get a window
    max_shift: float = 1.0            # a window's nearest box re-centres the target if their centres are at
                                      # most this many box heights apart (as the buffer matches; measured
                                      # against an IoU >= 0.3 gate: benchmarks/results/live_replay.md)
    score_threshold: float | None = None   # None = the model's operating point (with verify: the verifier's)
    verify: bool = True               # the windows' boxes get the verifier's second look, fused as in a full-frame
                                      # detection, and score_threshold applies to the fused score (off: the
                                      # detector's own score at its own threshold; measured in docs/detector.md)
    update_classes: bool = True       # a window's class probabilities replace the target's ...
    class_min_prob: float = 0.9       # ... only when its most likely class has this probability (measured:
                                      # the classifier is unsure on a flashing lamp's dark phase; at 0.8
                                      # those views got through and flashing was lost)
    confirm_candidates: str = "live"  # a candidate (one detection so far) that a window finds again on a later
                                      # frame enters tracking then, not at the next full-frame detection:
                                      # "live" (measured: helps there, costs precision in every-frame), "always", "never"
    update_template: bool = False     # a window's box also renews the target's appearance template (measured: the
                                      # same accuracy, 1 ms a frame slower on a dense drive; detections still renew it)
    keeps_alive: bool = False         # a window that finds a target counts for the buffer as a detection that
                                      # confirmed it (measured: recall up, precision down, F1 the same)
    max_windows_behind: int = 16      # live mode, on a frame when a newer one is already waiting: at most this many
                                      # windows, on the targets corrected longest ago first (0: none, the
                                      # previous behaviour; measured in docs/pipeline.md)
    dark_inside: float = 0.25         # a target whose state reads OFF or UNKNOWN (at least dark_hold.when_dark_min_px
                                      # tall) is re-centred by a window's box only if the box's centre lies inside the
                                      # target's box grown by this share of its size: a window around a dark head finds
                                      # the lit head beside it, not the dark one (flashing seed 31, frame 64); < 0: no
                                      # such rule

    def validate(self) -> None:
        require(self, size=">=32", small_size=">=0", context=">=1", zoom=">=1", max_targets=">=0", max_shift=">0",
                score_threshold="0..1", class_min_prob="0..1", confirm_candidates=("live", "always", "never"),
                max_windows_behind=">=0")
        for name in ("size", "small_size"):
            if getattr(self, name) % 32:
                raise TlrError(f"{name}: must be a multiple of 32; found {getattr(self, name)}")


@dataclass(frozen=True)
class LostConfig:
    """Lost, not forgotten (ours; ByteTrack and DeepSORT keep identities across gaps alike): a
    target the buffer ends is remembered for a while; a new target that starts where a lost one
    was heading, of its size and texture, resumes it: its id, state history and flashing evidence,
    with the gap counted as dark (a lamp that went dark is what loses a traffic light's track)."""

    enabled: bool = True
    max_age_s: float = 2.0            # a lost target is forgotten this long after it ended
    max_targets: int = 64             # at most this many remembered (the oldest forgotten first)
    match_distance: float = 3.0       # centre within this many box heights of where it was or was heading ...
    max_size_ratio: float = 2.0       # ... heights within this factor (measured on the flashing drives, blind in dark
                                      # phases: 1 / 1.5 gave 4.3 and 9.0 ids a light on seeds 31 / 33, 3 / 2 gave 1.7
                                      # and 4.0: lights approached at 4-7 m/s move and grow through a dark phase)
    min_similarity: float = 0.6       # texture (LBP histograms, Bhattacharyya, 0..1) at least this alike ...
    texture_min_px: float = 12.0      # ... for lights at least this tall (a smaller one's LBP is noise: a 6 px
                                      # light resumed at 0.58 in the flashing test; place and size decide)
    resume_distance: float = 0.5      # ... a one-detection resume only within this many heights of it (tighter than
                                      # match_distance: a false detection near a lost light must not take its place;
                                      # measured: at 1.0 synthetic seed 21's every-frame precision and state accuracy
                                      # fell by 0.025, at 0.5 they stay within 0.01 on every sequence)
    still_there: float = 0.8          # a lost light whose grey look still matches where it was (this correlation or
                                      # better) is not the new light a height or more away: a neighbour lit first
                                      # (flashing seed 31); above 1: off
    resume_hits: int = 1              # detections in a row that resume a lost target where it was or was heading
                                      # (1: at once, as ByteTrack re-activates a lost track; it was a confirmed light),
                                      # when it is the only lost target there and no live one is near (side by side,
                                      # one detection does not say which head it is); otherwise, and for new lights,
                                      # buffer.confirm_hits. One whose texture then fails the match starts afresh,
                                      # provisional (the next miss ends it)

    def validate(self) -> None:
        require(self, max_age_s=">=0", max_targets=">=0", match_distance=">0", max_size_ratio=">=1",
                min_similarity="0..1", texture_min_px=">=0", resume_hits=">=1", resume_distance=">0",
                still_there=">=-1")


@dataclass(frozen=True)
class DarkHoldConfig:
    """A target outlives its lamps (ours): a confirmed light that was lit and that the buffer would
    end is *held* where it was (moved on at its last motion) while the head is still there: its
    lamps read dark (no lit colour), it stands out from its surround (contrast) and its texture
    (LBP histograms, Bhattacharyya) still matches its template. Each frame it is found again by
    the grey look of the head and its surround as the hold began (normalised cross-correlation
    within half a height), which also follows a moving camera. A held light is an observation,
    OFF, not a miss: its state filter sees the dark
    frames, so flashing is one track. A detection or a window that finds it again ends the hold;
    so do ``max_s``, the head leaving the frame or its look no longer matching (the target then
    ends, into the lost memory)."""

    enabled: bool = True
    max_s: float = 2.0                # held at most this long (the issue asks >= 1.5 s)
    min_age_s: float = 1.0            # only a target followed this long (a false detection's track on a lamp-like
                                      # blob that fades was held 1.3 s on synthetic seed 21 once the camera's motion
                                      # carried its look; a real lamp is lit for longer before its first dark phase) ...
    min_hits: int = 6                 # ... and that this many detections or windows found (a false
                                      # detection's short track is not held)
    min_darkening: float = 40.0       # its box's brightest pixels (95th percentile, 0..255) at least this much darker
                                      # than the brightest a detection found them: a lamp went dark there (measured on
                                      # the synthetic drives: false detections' tracks darken by <= 32, dim synthetic
                                      # lamps going dark by >= 42, brighter ones by >= 90)
    min_contrast: float = 8.0         # grey std of the box and a quarter around it: a housing, not a plain surface
    min_correlation: float = 0.6      # each frame, the head is found again where its grey look (box and a quarter
                                      # around it, as the hold began) correlates at least this (matchTemplate)
    min_similarity: float = 0.55      # texture (LBP, Bhattacharyya) at least this alike to the template (its lamp lit:
                                      # a real head gone dark measured 0.58-0.68 against it, benchmarks/real_flashing.py;
                                      # 0.7 held none of them) ...
    texture_min_px: float = 12.0      # ... for lights at least this tall (smaller: darkness and place decide)
    when_dark: bool = True            # a light reported flashing is held as soon as its tracked box reads dark (no lit
                                      # lamp, and its brightest pixels darker by min_darkening), not only once the
                                      # buffer would end it: the detector often still finds a dark head, so the buffer
                                      # never ends it, and the tracker, which follows colour, and the windows around it
                                      # walk it onto a lit neighbour (flashing seed 31, frames 64-160). While held so,
                                      # a box that shows no lit lamp confirms it without moving it, and a box farther
                                      # than pinned_shift from where it is held does not correct it. Such a hold that
                                      # loses the head's look hands the target back to the tracker instead of ending it
                                      # (a 12 px synthetic lamp reads dark on a lit frame now and then). Only for
                                      # flashing lights: on ordinary drives 31 of 33 such holds were on lit lights whose
                                      # small lamps read dark on a frame (synthetic seed 22)
    when_dark_min_px: float = 10.0    # ... for heads at least this tall (on smaller ones a box carried a pixel off
                                      # reads dark while the lamp is lit: blind flashing seed 31's 6 px heads were held
                                      # lit); roi.dark_inside uses the same limit
    pinned_shift: float = 0.5         # ... the distance, in its heights, beyond which a box is another head (a lit
                                      # neighbour), not this one relit
    relit_shift: float = 0.25         # a held head whose lamp lit again stays where it is held when its dark look is
                                      # found farther than this many heights off (the dark look fits a dark neighbour
                                      # better than the relit head: flashing seed 31, frames 168-171, a hold slid onto
                                      # the dark head beside it and its own detections then started a new id)

    def validate(self) -> None:
        require(self, max_s=">=0", min_age_s=">=0", min_hits=">=1", min_darkening="0..255", min_contrast=">=0", min_correlation="-1..1", min_similarity="0..1",
                texture_min_px=">=0", when_dark_min_px=">=0", pinned_shift=">0",
                relit_shift=">=0")


@dataclass(frozen=True)
class PipelineConfig:
    detector: DetectorRunConfig = field(default_factory=DetectorRunConfig)
    classifier: ClassifierRunConfig = field(default_factory=ClassifierRunConfig)
    tracking: ICFTConfig = field(default_factory=lambda: ICFTConfig(n_particles=45))   # (60 before: docs/pipeline.md)
    buffer: BufferConfig = field(default_factory=BufferConfig)
    mser: MserConfig = field(default_factory=MserConfig)
    roi: RoiConfig = field(default_factory=RoiConfig)
    scene_cut: SceneCutConfig = field(default_factory=SceneCutConfig)   # a cut ends every target
    lost: LostConfig = field(default_factory=LostConfig)
    dark_hold: DarkHoldConfig = field(default_factory=DarkHoldConfig)
    camera_motion: CameraMotionConfig = field(default_factory=CameraMotionConfig)   # carries lost and held targets
    colour: ColourConfig = field(default_factory=ColourConfig)
    state: StateConfig = field(default_factory=StateConfig)
    detect_every: int = 3             # every-frame mode: detect on every n-th frame, track all ...
    detect_hz: float = 10.0           # ... or sooner, once this long (1 / detect_hz s of the source's time) has passed
                                      # since the last detection: a 10 fps source (KITTI, many bags) is detected on every
                                      # frame, as a 30 fps one on every 3rd (0: detect_every alone)
    live_detect_every: int = 8        # live mode: detect the newest frame after every n frames tracked
                                      # (1 = a detector that never waits, the paper's loop)
    live_detect_when_idle: bool = False  # live mode: the detector also takes the newest frame whenever the tracker has
                                      # finished it and waits for the source (a source slower than the pipeline).
                                      # Measured: synthetic recall up, real precision down (docs/pipeline.md), so off
    live_lazy_decode: bool = False    # live mode from a folder: decode only the frames a thread takes (dropped
                                      # ones never). Measured: the decoding moves onto the tracking thread, the
                                      # critical path: fewer frames and lower live F1 (docs/pipeline.md), so off by default
    duplicate_iou: float = 0.5        # two targets overlapping this much are one light: the less confident
                                      # ends (0: never merged)
    min_track_confidence: float = 0.5 # a target whose filter confidence drops below is "not seen" this frame
    queue_size: int = 8               # bounded queues between threads
    timeout_s: float = 10.0           # the source giving no frame for this long fails the run (a stalled camera or
                                      # stream); threads that are only slow (a loaded machine) never do
    seed: int = 0

    def validate(self) -> None:
        require(self, detect_every=">=1", detect_hz=">=0", live_detect_every=">=1", duplicate_iou="0..1", min_track_confidence="0..1",
                queue_size=">=1", timeout_s=">0")


class DetectionSchedule:
    """Every-frame mode's detection frames: every ``detect_every``-th frame since the last
    detection, or the first frame ``1 / detect_hz`` seconds or more after it (a slow source), or
    a frame the caller forces (a jump). ``due(i, t)`` also books the detection when it says yes."""

    def __init__(self, config: "PipelineConfig", every: int | None = None):
        self.every = config.detect_every if every is None else every
        self.period = 1.0 / config.detect_hz if config.detect_hz > 0 else None
        self._last: tuple[int, float] | None = None

    def due(self, index: int, t: float, force: bool = False) -> bool:
        last = self._last
        yes = (force or last is None or index - last[0] >= self.every
               or (self.period is not None and t - last[1] >= self.period - 1e-6))
        if yes:
            self._last = (index, t)
        return yes
