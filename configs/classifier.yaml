# The shipped state classifier (src/tlr/models/classifier.onnx): a small CNN on 32x32 crops of
# single lights, the second opinion beside the detector's own classes.
#   tlr train-classifier --config configs/classifier.yaml --export src/tlr/models/classifier.onnx
# Measured results: src/tlr/models/classifier.md (written by that command).
width: 16
red_yellow: true       # a fifth class: red and amber lit together (DTLD labels 200 such train boxes)
data:
  labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
    - ../shared/data/udacity_site/labels.csv
  split: train
  crop_folders:
    - ../shared/data/crops_isdc/train
  synth_stills: 3000
  synth_seed: 1000
train:
  epochs: 10
  steps_per_epoch: 300
  batch_size: 256
  out: runs/classifier
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
  val_synth_stills: 300
