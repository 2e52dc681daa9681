# configs/verifier.yaml against session 24's candidate detector, the soup of seeds 6 and 7 of the real-crops
# recipe (tlr average of both runs' last.pt with their init.pt, weights 0.25 / 0.375 / 0.375; runs/soup67.onnx):
#   tlr train-verifier --config configs/verifier_real_crops67.yaml --export runs/verifier_soup67.onnx
# Only negatives.detector and train.out differ from configs/verifier.yaml. Results: docs/detector.md.
width: 16
operating_point: 0.6     # on the fused score (fusion, below); chosen on the never-seen sweep
blur_min_px: 32          # at run time the crops of boxes this long or longer are low-passed ...
blur_sigma: 1.0          # ... (sigma in crop pixels): the training lights are softer than a big crisp head
fusion:                  # the fused score detector^w x verifier^(1-w), by the box's longer side at the detector's input:
  weight: 0.5            # w up to from_px (the geometric mean) ...
  weight_big: 0.4        # ... falling log-linearly to this at to_px and over: the detector's real training lights thin
  from_px: 32            # out over 32 px (29 % of DTLD's) and end at 122, where its score says least; gently, as the
  to_px: 256             # verifier has seen few big false positives (1/3 at 128 px let some in: docs/detector.md)
zoom:                    # a second look at big candidates: the detector again on a window around each, where the
  min_px: 64             # head is seen at about size / context = 43 px, in its training lights' range; candidates
  min_score: 0.1         # at least this long at the detector's input and this sure, the max_windows best a frame
  context: 3.0
  size: 128
  max_windows: 8
data:
  labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
    - ../shared/data/udacity_site/labels.csv
  split: train
  crop_folders:
    - ../shared/data/crops_isdc/train
  synth_stills: 1000
  synth_seed: 1000
  context: 2.0          # crop side = 2x the box (a prototype: never-seen F1 0.609 at 1.5, 0.643 at 2.0; docs/detector.md)
  jitter: 0.04          # box centre shift (std, x the longer side: 0.12 of a 3:1 head's width) and ...
  scale_jitter: 0.1     # ... size change: the lights stay boxes at IoU >= 0.6, the background is under 0.4
negatives:
  detector: runs/soup67.onnx   # session 24 candidate: the soup of seeds 6 and 7 of configs/detector_real_crops_seed6.yaml (docs/detector.md)
  score_threshold: 0.15
  max_iou: 0.4          # a box on a labelled light with IoU under this is background (a part, two heads, the pole)
  share: 0.5
  balance: source       # each source's false positives weigh the same (no one camera defines background)
  exhaustive:           # sources that box every light (with the synthetic stills): certain background
    - ../shared/data/udacity_site/labels.csv
  clean_threshold: 0.99 # DTLD's and Apollo's background boxes that a first round (against the certain
                        # background only) calls lights at >= 0.99 are dropped: lights the labels left out
train:
  epochs: 5
  steps_per_epoch: 300
  batch_size: 256
  lr: 0.003
  out: runs/verifier_soup67
  val_labels:
    - ../shared/data/dtld/labels.csv
    - ../shared/data/apollo/labels.csv
  val_split: val
