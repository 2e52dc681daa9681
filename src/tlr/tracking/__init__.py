"""ICFT: particle-filter tracking weighted by integrated channel features (method.md section 3).

``features`` computes the channels (hue/saturation histograms, cell-wise LBP and HOG
histograms) of many windows at once; ``particle_filter`` holds the pure filter steps
(transition, weights, estimate, resampling); ``icft`` is one target's filter; ``tracker``
follows many targets with stable ids; ``features_fast`` holds the compiled (numba) step, tested
against the numpy reference. Entry point: ``tracker.MultiTracker`` (or ``icft.ICFT`` for one).
"""
