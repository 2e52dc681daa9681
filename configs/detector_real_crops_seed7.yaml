# configs/detector_real_crops.yaml (session 21's recipe: real heads at large sizes, boxed as housings)
# at a third seed, 7 (session 23): with seed 6 (configs/detector_real_crops_seed6.yaml) it makes the
# mean of two equal runs from one start (a "soup"), measured against either run alone.
#   git show 72d78af:src/tlr/models/detector.onnx > runs/detector_v1.onnx
#   tlr train --config configs/detector_real_crops_seed7.yaml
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
  paste_crop_lights: 0.3       # real heads at 24-200 network px, at most twice their own size
  paste_crop_heights: [24, 200]
train:
  seed: 7
  epochs: 10
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.0003
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/detector_real_crops_seed7
  init_from: runs/detector_v1.onnx
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 5
detect:
  score_threshold: 0.35
  nms_iou: 0.45
