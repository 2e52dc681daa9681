"""A second-stage state classifier on crops of single lights (production stacks recognise a
light's state on its crop after detecting it; the paper reads hue). ``crops`` and ``runtime`` need
no torch; ``model`` and ``train`` do."""
