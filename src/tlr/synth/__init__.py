"""Synthetic traffic-light scenes and sequences with exact ground truth (``tlr synth``).

Entry points: ``generator.write_synth(SynthConfig(...), out)`` (frames, labels, video);
``generator.generate`` (frames in memory); ``heads.render_head`` (one drawn head).
"""
