"""Evaluation: matching, detection / tracking / pipeline metrics, plots and reports."""
