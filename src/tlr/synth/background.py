"""Backgrounds: procedural street scenes (sky, buildings, trees, road) or the user's images."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tlr.errors import TlrError
from tlr.io.files import list_images, read_image


def procedural(width: int, height: int, rng: np.random.Generator, horizon: float | None = None) -> np.ndarray:
    """A street scene (BGR uint8, (height, width, 3)): sky gradient, building facades with windows,
    tree blobs, a road with lane marks, and fine texture noise. ``horizon`` is a fraction of height."""
    hz = int(height * (horizon if horizon is not None else rng.uniform(0.45, 0.62)))
    img = np.zeros((height, width, 3), np.float32)
    # sky: clear blue, overcast grey, or hazy white, brighter towards the horizon
    kind = rng.choice(["clear", "overcast", "haze", "dusk"], p=[0.4, 0.3, 0.2, 0.1])
    top, bottom = {
        "clear": ((210, 150, 90), (245, 215, 180)),
        "overcast": ((185, 180, 175), (220, 218, 215)),
        "haze": ((215, 215, 210), (235, 238, 240)),
        "dusk": ((120, 80, 70), (120, 160, 235)),
    }[kind]
    t = np.linspace(0, 1, hz, dtype=np.float32)[:, None, None]
    img[:hz] = (1 - t) * np.array(top, np.float32) + t * np.array(bottom, np.float32)
    # buildings: facades of varied height and colour across the horizon
    x = int(rng.integers(-40, 0))
    while x < width:
        bw = int(rng.integers(width // 14, width // 4))
        bh = int(rng.uniform(0.15, 0.75) * hz)
        tone = rng.uniform(70, 200)
        col = np.clip(tone + rng.normal(0, 20, 3), 20, 235)
        if rng.random() < 0.25:
            x += bw // 2  # a gap with sky
            continue
        y1 = hz - bh
        cv2.rectangle(img, (x, y1), (x + bw, hz), tuple(float(c) for c in col), -1)
        win = col * rng.uniform(0.35, 0.7)
        wx, wy = max(4, bw // 10), max(4, bh // 12)
        for yy in range(y1 + wy, hz - wy, wy * 2):
            for xx in range(x + wx // 2, x + bw - wx, wx * 2):
                if rng.random() < 0.85:
                    cv2.rectangle(img, (xx, yy), (xx + wx, yy + wy), tuple(float(c) for c in win), -1)
        x += bw
    # trees: clusters of dark green circles along the horizon
    for _ in range(int(rng.integers(2, 9))):
        cx = int(rng.integers(0, width))
        size = int(rng.integers(height // 16, height // 5))
        base = np.array([rng.uniform(30, 70), rng.uniform(80, 140), rng.uniform(40, 90)], np.float32)
        for _ in range(14):
            ox, oy = rng.normal(0, size * 0.5, 2)
            shade = base * rng.uniform(0.6, 1.25)
            cv2.circle(img, (int(cx + ox), int(hz - size * 0.7 + oy)), int(size * rng.uniform(0.3, 0.6)),
                       tuple(float(c) for c in shade), -1, cv2.LINE_AA)
        cv2.line(img, (cx, hz), (cx, int(hz - size * 0.3)), (40, 50, 60), max(2, size // 10))
    # road and pavement below the horizon
    g = rng.uniform(80, 120)
    img[hz:] = (g, g, g * 1.02)
    road = np.array([[width * 0.5 - width * 0.02, hz], [width * 0.5 + width * 0.02, hz],
                     [width * 1.3, height], [-width * 0.3, height]], np.int32)
    cv2.fillPoly(img, [road], (g * 0.7, g * 0.7, g * 0.72))
    for k in range(6):  # dashed centre line in perspective
        a, b = 1 - (k + 0.3) / 6, 1 - (k + 0.7) / 6
        ya, yb = hz + (height - hz) * (1 - a) ** 2, hz + (height - hz) * (1 - b) ** 2
        cv2.line(img, (width // 2, int(ya)), (width // 2, int(yb)), (220, 220, 220), max(1, int(8 * (1 - b))))
    img += rng.normal(0, 4, (height, width, 1)).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    return np.clip(img, 0, 255).astype(np.uint8)


class ImageBackgrounds:
    """Random crops of the user's images (e.g. frames from ``../shared/data``), resized to fit."""

    def __init__(self, folder: str | Path):
        self.paths = list_images(folder)
        if not self.paths:
            raise TlrError(f"no images in background folder {folder}")

    def sample(self, width: int, height: int, rng: np.random.Generator) -> np.ndarray:
        img = read_image(self.paths[int(rng.integers(len(self.paths)))])
        h, w = img.shape[:2]
        s = max(width / w, height / h) * rng.uniform(1.0, 1.3)
        img = cv2.resize(img, (max(width, round(w * s)), max(height, round(h * s))), interpolation=cv2.INTER_AREA)
        y = int(rng.integers(0, img.shape[0] - height + 1))
        x = int(rng.integers(0, img.shape[1] - width + 1))
        return np.ascontiguousarray(img[y:y + height, x:x + width])
