"""A second-stage state classifier on crops of single lights (production stacks recognise a
light's state on its crop after detecting it; the paper reads hue). ``crops`` and ``runtime`` need
no torch; ``model`` and ``train`` do.

Entry points: ``runtime.StateClassifier(model)(frame, boxes) -> (N, 4)`` probabilities;
``train.train`` (``tlr train-classifier``); ``evaluate`` (``tlr eval classifier``).
"""
