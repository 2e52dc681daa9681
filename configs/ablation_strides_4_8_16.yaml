# Output-stride ablation at a short, equal budget (1200 steps): the shipped network with
# strides [4, 8, 16]. Results: benchmarks/results/strides.md.
model:
  variant: ours
  width: 0.5
  strides: [4, 8, 16]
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
train:
  seed: 0
  epochs: 3
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.002
  warmup_steps: 300
  workers: 1
  threads: 2
  out: runs/strides_4_8_16
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 3
detect:
  score_threshold: 0.45
