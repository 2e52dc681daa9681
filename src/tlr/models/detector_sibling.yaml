# A sibling of stage 3 for the averaged model (model soup): starts from stage 2 (runs/detector_ft/last.pt) like stage 3,
# with stage 2's augmentation (scale jitter 0.6-1.6) and new synthetic stills (seed 3); `tlr average` then
# averages its EMA weights with stage 3's.
# Measured results are in src/tlr/models/MODEL_CARD.md.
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
  seed: 3
  epochs: 14
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.001
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/detector_ft4
  init_from: runs/detector_ft/last.pt
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 7
detect:
  score_threshold: 0.35
  nms_iou: 0.45
