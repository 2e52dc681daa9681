# The paper's detector ablation (Tables 3 and 4) at one equal budget: the base config every row of
# benchmarks/detector_ablation.py trains from scratch; a row changes only model.variant,
# model.fusion, model.width or train.seed. Trained on DTLD + Apollo train only, so that
# udacity_site and indonesia are cross-domain (sources left out of training); real images only (no
# synthetic stills), the generalising recipe's augmentations. 600 steps of 16 crops 224x224: the
# shipped network takes about 6 min of it here; the 2x-filter variants (MF, MFBR) about 4x as long.
#   python benchmarks/detector_ablation.py
# Results: benchmarks/results/detector_ablation.md (each row's config and metrics beside it).
model:
  variant: ours
  width: 0.5
  input_width: 1024
  input_height: 576
data:
  labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  split: train
  crop_width: 224
  crop_height: 224
  scale_jitter: [0.6, 1.6]
  light_heights: [6, 240]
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
train:
  seed: 0
  epochs: 2
  steps_per_epoch: 300
  batch_size: 16
  lr: 0.002
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/table3/ours
detect:
  score_threshold: 0.35
  nms_iou: 0.45
