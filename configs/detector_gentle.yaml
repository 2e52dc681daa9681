# The generalising recipe at a gentle learning rate (issue 14; the detector shipped in 0.3.0 is the
# weight mean 0.25 / 0.75 of its starting point and its result, see MODEL_CARD.md). Like
# configs/detector_general.yaml with lr 3e-4 (not 1e-3: a restart at 1e-3 leaves the starting
# model's basin and loses in-domain precision) and 4000 steps. It fine-tunes the detector shipped before it on the same real data
# with the lights' sizes spread over what phone photos and close junctions show (4-250 network px),
# background crops at every scale, camera/weather changes that keep the lamp's hue, stretched
# frames and copy-pasted real lights. Starts from that model's ONNX (its batch norms re-inflated):
#   git show 72d78af:src/tlr/models/detector.onnx > runs/detector_v1.onnx
# Measured results: docs/detector.md ("Generalisation") and src/tlr/models/MODEL_CARD.md. 42 min here.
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
train:
  seed: 5
  epochs: 10
  steps_per_epoch: 400
  batch_size: 16
  lr: 0.0003
  warmup_steps: 100
  workers: 1
  threads: 2
  out: runs/detector_gentle
  init_from: runs/detector_v1.onnx
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_every: 5
detect:
  score_threshold: 0.35
  nms_iou: 0.45
