"""The detector. ``model``, ``loss``, ``train``, ``export`` need torch; ``postprocess`` and
``runtime`` never import it."""
