# Session 21, measured and not adopted (docs/findings.md): configs/detector_real_crops.yaml's recipe
# (real heads at large sizes, boxed as housings) as a short gentle fine-tune of the shipped 0.4.0
# detector instead of a full run from v1: 1200 steps at lr 1e-4, no weight mean.
#   tlr train --config configs/detector_real_crops_ft.yaml
#   tlr export runs/detector_rc_ft/last.pt --out runs/rcft.onnx --pyramid 0.375 --score-threshold 0.5
#   python benchmarks/cross_domain.py --model runs/rcft.onnx --verifier src/tlr/models/verifier.onnx --name cand_rcft_v5z_avx2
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
  seed: 5
  epochs: 3
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.0001
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/detector_rc_ft
  init_from: src/tlr/models/detector.onnx
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 5
detect:
  score_threshold: 0.35
  nms_iou: 0.45
