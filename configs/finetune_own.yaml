# Fine-tune the shipped detector on your own labels: edit data.labels, then
#   tlr train --config configs/finetune_own.yaml
#   tlr export runs/finetune_own/last.pt --out my_detector.onnx
#   tlr run my_drive.mp4 --out runs/my_drive --model my_detector.onnx
# Labels: any format tlr reads (tlr data stats FILE checks them); rows whose split is "val" are held
# out for the validation printed during training. Time here (2-core CPU): about 7-11 min for 1200 steps
# (800 steps of this recipe took 5-8 min: benchmarks/results/detector_recipe_ablation.md).
model:                       # must match the shipped model (the ONNX's config): do not change
  variant: ours
  width: 0.5
  input_width: 1024
  input_height: 576
data:
  labels:
    - my_labels.csv
  split: train
  crop_width: 256
  crop_height: 256
  light_heights: [6, 240]    # the generalising recipe (docs/detector.md): sizes, camera and weather changes
  background_scale: [0.3, 1.6]
  aspect_jitter: 0.3
  white_balance: 0.15
  gamma: 0.4
  saturation: 0.35
  haze: 0.15
  vignette: 0.15
  jpeg: 0.3
  paste_lights: 0.3
train:
  epochs: 3
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.0005
  warmup_steps: 50
  threads: 2
  out: runs/finetune_own
  init_from: shipped
  val_labels:
    - my_labels.csv
  val_split: val
  val_every: 3
detect:
  score_threshold: 0.35
