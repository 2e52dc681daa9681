"""tlr: traffic-light recognition from a forward camera, in real time on a CPU.

The whole loop, as a library::

    import cv2
    from tlr.types import Detections, LightState
    from tlr.datasets import read_dataset

    samples = read_dataset("labels.csv")          # any supported format
    frame = cv2.imread(str(samples[0].image))     # BGR uint8 (H, W, 3)

Importing this package imports nothing heavy: no torch, no inference runtime.
"""

__version__ = "0.1.0"
