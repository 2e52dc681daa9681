"""Evaluation: matching, detection / tracking / pipeline metrics, plots.

Entry points: ``detection.evaluate_detector`` (``tlr eval detection``), ``tracking.evaluate_tracking``
(``tlr eval tracking``, the paper's Table 5 protocol), ``pipeline.evaluate_pipeline`` (``tlr eval
pipeline``, Table 6, with the paper's t-test).
"""
