# configs/detector_real_crops_foliage.yaml (the real-crops recipe at seed 6 with the foliage negatives) plus one
# change (session 30): the pasted real heads drawn from 8-200 network px instead of 24-200 (data.paste_crop_heights,
# log-uniform: a third of them now under 24 px). Why: every real-crops candidate boxes the synthetic drives' far
# 10-16 px heads less often than the shipped detector (benchmarks/synth_boxes.py: 0.777-0.786 against 0.811-0.817)
# and loses their flashing heads (drive 33: 9-14 px), and a far head on any camera is a small real head, which the
# recipe only shows as the training frames' own labels. Same start, steps, seed and schedule (docs/detector.md).
#   git show 72d78af:src/tlr/models/detector.onnx > runs/detector_v1.onnx
#   tlr train --config configs/detector_real_crops_small.yaml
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
  paste_synth: 0.3             # rendered heads, 12-240 network px, every state, 15 % dark
  paste_distractors: 0.3       # rendered hard negatives
  paste_crop_lights: 0.3       # real heads, at most twice their own size
  paste_crop_heights: [8, 200]  # real heads at 8-200 network px (session 30; the foliage run: 24-200)
  paste_foliage: 0.3           # a canopy with sky gaps (session 27)
train:
  seed: 6
  epochs: 10
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.0003
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/detector_real_crops_small
  init_from: runs/detector_v1.onnx
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 5
detect:
  score_threshold: 0.35
  nms_iou: 0.45
