# The gentle generalising recipe (configs/detector_gentle.yaml, shipped in 0.3.0 as a weight mean
# with its start) plus one change: the shipped detector's confident detections that match no label
# in the training images are don't-care boxes (data.mined, data.mined_dontcare). DTLD boxes only
# unoccluded 3-lamp vehicle heads (its README), and most of those detections are real lights it left
# out (looked at: docs/detector.md); as background they teach the network to miss lights like them,
# which a user's camera shows. Same start, steps, seed and schedule as the gentle run. First:
#   git show 72d78af:src/tlr/models/detector.onnx > runs/detector_v1.onnx
#   tlr mine --labels ../shared/data/dtld/labels.csv ../shared/data/apollo/labels.csv \
#       ../shared/data/udacity_site/labels.csv --split train --out runs/mined.json    # the 0.3.0 model
# Measured: docs/detector.md ("Unlabelled lights as don't-care").
model:
  variant: ours
  width: 0.5
  input_width: 1024
  input_height: 576
data:
  labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
    - ../shared/data/udacity_site/labels.csv
  split: train
  synth_stills: 500
  synth_paste: 300
  paste_crops: ../shared/data/crops_isdc/train
  paste_backgrounds: ../shared/data/tuebingen/frames
  crop_width: 256
  crop_height: 256
  scale_jitter: [0.6, 1.6]
  light_heights: [6, 240]      # network px, log-uniform
  max_upscale: 2.5
  background_scale: [0.3, 1.6]
  aspect_jitter: 0.3
  white_balance: 0.15
  gamma: 0.4
  saturation: 0.35
  haze: 0.15
  vignette: 0.15
  jpeg: 0.3
  paste_lights: 0.3
  paste_heights: [8, 160]
  mined: runs/mined.json       # tlr mine (above)
  mined_dontcare: true
train:
  seed: 5
  epochs: 10
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.0003
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/detector_dontcare
  init_from: runs/detector_v1.onnx
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 5
detect:
  score_threshold: 0.35
  nms_iou: 0.45
