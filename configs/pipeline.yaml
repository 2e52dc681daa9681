# Every field of tlr.pipeline.config.PipelineConfig with its default; pass with `tlr run --config`.
detector:
  model: null              # ONNX file; null = the shipped model
  backend: auto            # auto | openvino | openvino-fp32 | onnxruntime
  threads: 1               # inference threads (the tracker keeps the other core)
  score_threshold: null    # null = the model's operating point
tracking:
  n_particles: 60
  channels: [hsv, lbp]
buffer:
  match_distance: 1.0      # box heights
  confirm_hits: 2          # the paper: a new light enters tracking when the next detection confirms it
  max_misses: 2            # detections in a row without the light before it leaves
mser:
  enabled: false           # measured in benchmarks/results/mser_correction.md
state:
  hold_s: 1.0
  green_hold_s: 0.3
  yellow_after_red: hold_red
detect_every: 3            # every-frame mode
min_track_confidence: 0.5
