# Fine-tuning of the shipped detector: starts from the weights of `tlr train --config configs/detector.yaml`
# (runs/detector/last.pt) with a fresh, shorter cosine schedule at half the learning rate, on synthetic
# stills whose boxes take in the back plate as the real labels do (see MODEL_CARD.md).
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
  seed: 1
  epochs: 14
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.001
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/detector_ft
  init_from: runs/detector/last.pt
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 7
detect:
  score_threshold: 0.35
  nms_iou: 0.45
