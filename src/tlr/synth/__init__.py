"""Synthetic traffic-light scenes and sequences with exact ground truth (``tlr synth``)."""
