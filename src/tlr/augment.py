"""Photometric changes shared by the trainings: what another camera does to a picture's colour
without changing a lamp's hue (the state is the hue)."""

from __future__ import annotations

import math

import numpy as np


def camera_colour(f: np.ndarray, rng: np.random.Generator, *, white_balance: float = 0.0,
                  gamma: float = 0.0, saturation: float = 0.0) -> np.ndarray:
    """A float32 BGR image as another camera would render it: colour temperature (R and B move
    against each other by up to ``white_balance`` in log gain), a gamma curve within
    ``1 / (1 + gamma)`` .. ``1 + gamma`` and saturation scaled by ``1 +- saturation``. An option at
    0 draws nothing from ``rng``."""
    if white_balance:
        t = rng.uniform(-white_balance, white_balance)
        f = f * np.array([math.exp(-t), 1.0, math.exp(t)], np.float32)
    if gamma:
        g = math.exp(rng.uniform(-math.log(1 + gamma), math.log(1 + gamma)))
        f = 255.0 * (np.clip(f, 0, 255) / 255.0) ** g
    if saturation:
        grey = f.mean(2, keepdims=True)
        f = grey + (f - grey) * rng.uniform(1 - saturation, 1 + saturation)
    return f.astype(np.float32, copy=False)
