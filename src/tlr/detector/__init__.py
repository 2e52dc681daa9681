"""The detector: the paper's residual CNN with multi-scale fusion by Add (section 2).

Entry points: ``runtime.DetectorRuntime(model)(frame) -> Detections`` at run time (never imports
torch; with ``postprocess``'s numpy decode and NMS); ``train.train`` (``tlr train``), ``export``
(``tlr export``), ``from_onnx`` (an export back into trainable weights) and ``average``
(``tlr average``) need torch; ``config`` is the experiment schema; ``data`` the training crops.
"""
