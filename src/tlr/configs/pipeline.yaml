# Every field of tlr.pipeline.config.PipelineConfig with its default; pass with `tlr run --config`.
detector:
  model: null              # ONNX file; null = the shipped model
  backend: auto            # auto | openvino | openvino-fp32 | onnxruntime
  threads: 1               # inference threads (the tracker keeps the other core)
  score_threshold: null    # null = the model's operating point
  pyramid: null            # further whole-frame scales for large lights, e.g. [0.375]; null = the model's
  one_box: 1.5             # the runtime's thinning of boxes inside boxes: off here (above 1), the buffer's second_box
                           # resolves them with the targets
classifier:                # the state classifier on every seen light's crop, every frame (tlr.classifier)
  enabled: true
  model: null              # ONNX file; null = the shipped classifier
  backend: auto            # auto | openvino | openvino-fp32 | onnxruntime
tracking:
  n_particles: 45          # (60 before: docs/pipeline.md)
  channels: [hsv, lbp]
buffer:
  match_distance: 1.0      # box heights
  confirm_hits: 2          # the paper: a new light enters tracking when the next detection confirms it
  max_misses: 2            # detections in a row without the light before it leaves
  min_score: 0.0           # detections below this score are ignored by the buffer
  second_box: 0.5          # a detection sharing this much of the smaller box with one that corrects a target is the
                           # same light's: the higher-scored corrects it, none starts a new light (above 1: off)
mser:
  enabled: false           # measured in benchmarks/results/mser_correction.md
roi:                       # the detector on a window around each tracked light, every frame
  enabled: true
  size: 96                 # window side in network pixels (multiple of 32)
  small_size: 0            # 64: lights whose context fits get a 64-pixel window, as sharp (measured: docs/pipeline.md)
  context: 3.0             # window side >= this many times the light's long side
  zoom: 1.25               # windows up to 1.25x finer than the full frame, never finer than native pixels
  max_targets: 16
  max_shift: 1.0           # a window's nearest box re-centres the target within this many box heights
  score_threshold: null    # null = the model's operating point (with verify: the verifier's, on the fused score)
  verify: true             # the windows' boxes get the verifier's second look too, one operating point (docs/detector.md)
  update_classes: true     # a window's classes replace the target's ...
  class_min_prob: 0.9      # ... when its best class is this sure (0.8: flashing lost)
  confirm_candidates: live # a window on a later frame confirms a candidate (live mode only: measured)
  update_template: false   # a window's box does not renew the appearance template (detections do)
  keeps_alive: false       # a window finding a target does not count as a confirming detection
  max_windows_behind: 16   # live mode, when a newer frame is already waiting: this many windows, stalest targets first
  dark_inside: 0.25        # a dark target (OFF/UNKNOWN, >= dark_hold.when_dark_min_px) moves only to a window box centred inside it (grown by this); < 0: off
scene_cut:                 # a frame showing another place (video cut, camera restart) ends every target
  enabled: true
  max_correlation: 0.7     # 32x18 grey thumbnails correlating less than this with the previous frame's ...
  min_change: 20.0         # ... and differing by more grey levels than this on average
  jump_correlation: 0.85   # a jump (too different to track; a cut is one too): correlating less than this ...
  jump_change: 8.0         # ... and differing by more than this; on a jump the frame's detections are reported
  max_gap_s: 0.5           # ... or more than this many seconds after the previous frame (0: no limit)
lost:                      # a target the buffer ends is remembered; a new one that matches it resumes its id
  enabled: true
  max_age_s: 2.0           # forgotten this long after it ended
  max_targets: 64          # at most this many remembered
  match_distance: 3.0      # centre within this many box heights of where it was or was heading ...
  max_size_ratio: 2.0      # ... heights within this factor ...
  min_similarity: 0.6      # ... and texture (LBP, Bhattacharyya) at least this alike ...
  texture_min_px: 12.0     # ... for lights this tall or taller (smaller: place and size decide)
  still_there: 0.8         # ... and not one whose grey look still matches where it was (a neighbour lit first; above 1: off)
dark_hold:                 # a lit light the buffer would end is held (OFF) while its head is still there
  enabled: true
  max_s: 2.0               # at most this long
  min_age_s: 1.0           # only a light followed this long ...
  min_hits: 6              # ... and this many detections or windows found (not a false detection's short track)
  min_darkening: 40.0      # its box's brightest pixels this much darker (0..255) than the brightest found: a lamp went dark
  min_contrast: 8.0        # grey std of the box and its surround: a housing, not a plain surface
  min_correlation: 0.6     # that grey look, each frame, correlates at least this with the hold's first
  min_similarity: 0.55     # its texture (LBP, Bhattacharyya) at least this alike to the template (lamp lit) ...
  texture_min_px: 12.0     # ... for lights this tall or taller (smaller: darkness and place decide)
  when_dark: true          # a light reported flashing is held as soon as its box reads dark, and pinned while dark ...
  when_dark_min_px: 10.0   # ... if at least this tall ...
  pinned_shift: 0.5        # ... a box farther than this many of its heights from the hold is another head
  relit_shift: 0.25        # a relit held head stays put when its dark look is found farther than this many heights off
camera_motion:             # lost targets and held heads are carried where the camera's turn takes them
  enabled: true
  width: 320               # the frame is followed at this width
  max_corners: 150         # corners followed a frame (Lucas-Kanade)
  min_inliers: 12          # fewer corners than this agreeing on the shift: no motion known
colour:
  hue_weight: 0.25         # cue exponents, measured in benchmarks/results/colour_cues.md
  position_weight: 0.0
  detector_weight: 1.0
  classifier_weight: 1.0
state:
  hold_s: 1.0
  green_hold_s: 0.3
  yellow_after_red: hold_red
  green_after_yellow: hold  # YELLOW (steady or flashing) -> GREEN needs 3x the evidence (yellow is followed by red)
  leave_green_prob: 0.6     # GREEN is left on one clear frame (entering GREEN keeps the hysteresis)
  min_confidence: 0.35      # the state's smoothed probability below this: UNKNOWN ...
  green_min_confidence: 0.6 # ... and below this for GREEN (a wrong GREEN is the worst error)
  green_confirm_frames: 3   # a light newly reported GREEN only after 3 observed frames in a row read green
  flash_min_lit_share: 0.25 # flashing: lit phases last at least this share of the lit and dark time
  flash_min_phase_s: 0.1    # shorter lit or dark runs are misread frames, merged away before counting phases
  flash_unseen_dark: phase  # a gap the light was not seen in is dark only if as long as a dark phase can be (0.2 s)
detect_every: 3            # every-frame mode: detect every 3rd frame ...
detect_hz: 10.0            # ... or sooner, 1/10 s after the last detection (a 10 fps source: every frame; 0: off)
live_detect_every: 8       # live mode: detect the newest frame after every 8 frames tracked
live_detect_when_idle: false # ... or also whenever the tracker has caught up and waits (docs/pipeline.md: measured)
live_lazy_decode: false     # live mode from a folder: decode only the frames a thread takes (docs/pipeline.md: measured)
duplicate_iou: 0.5         # two targets overlapping this much: the less confident ends
min_track_confidence: 0.5
