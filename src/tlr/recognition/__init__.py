"""Recognition: the inter-frame buffer, MSER box correction, colour cues, temporal state logic.

Entry points: ``buffer.InterFrameBuffer`` (which detections correct, start or end targets),
``colour.light_colour`` (probabilities from hue, the detector and the classifier), ``state.
LightStateFilter`` (one light's smoothed state and flashing), ``mser.mser_correct``.
"""
