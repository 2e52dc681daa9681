model:
  variant: ours
  width: 1.0
  input_width: 1024
  input_height: 576
data:
  labels:
  - ../shared/data/dtld/labels.csv
  - ../shared/data/apollo/labels.csv
  split: train
  crop_width: 224
  crop_height: 224
  scale_jitter:
  - 0.6
  - 1.6
  light_heights:
  - 6
  - 240
  max_upscale: 2.5
  background_scale:
  - 0.3
  - 1.6
  aspect_jitter: 0.3
  white_balance: 0.15
  gamma: 0.4
  saturation: 0.35
  haze: 0.15
  vignette: 0.15
  jpeg: 0.3
  paste_lights: 0.3
  paste_heights:
  - 8
  - 160
train:
  seed: 0
  epochs: 2
  steps_per_epoch: 300
  batch_size: 16
  lr: 0.002
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/table3/ours_w1.0
detect:
  score_threshold: 0.35
  nms_iou: 0.45
