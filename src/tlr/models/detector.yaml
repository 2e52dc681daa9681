# The shipped detector: the paper's network ("ours": residual backbone, fusion by Add, strides
# 8/16/32) at half width, run on 1024x576 letterboxed frames.
# Measured results of this file are in src/tlr/models/MODEL_CARD.md (written by `tlr train`'s
# final evaluation and `tlr eval detection`).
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
  synth_stills: 500          # drawn heads on procedural streets
  synth_paste: 300           # real crops (crops_isdc) pasted on real street frames (tuebingen)
  paste_crops: ../shared/data/crops_isdc/train
  paste_backgrounds: ../shared/data/tuebingen/frames
  crop_width: 256
  crop_height: 256
  scale_jitter: [0.6, 1.6]
train:
  seed: 0
  epochs: 22
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.002
  warmup_steps: 300
  workers: 1
  threads: 2
  out: runs/detector
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 4
detect:
  score_threshold: 0.35
  nms_iou: 0.45
