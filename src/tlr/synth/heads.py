"""Procedural traffic-light heads: housing, lamps, visors, back plate, glow.

A head is rendered large (so a 4 px light is a downsampled 40 px one, as a camera would
integrate it), then resized to its target size. ``render_head`` returns premultiplied
layers that ``composite`` blends into a frame.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from tlr.types import LightState

# Lamp colours in BGR: (saturated ring, near-white core). Real lit lamps saturate the sensor
# at the centre and keep their colour only towards the rim and in the glow.
LAMP_BGR = {
    "red": ((20, 30, 240), (170, 185, 255)),
    "yellow": ((0, 150, 255), (160, 225, 255)),
    "green": ((150, 235, 40), (225, 255, 190)),
}
# Which lamps are lit per state, by lamp colour.
LIT = {
    LightState.RED: {"red"},
    LightState.YELLOW: {"yellow"},
    LightState.GREEN: {"green"},
    LightState.RED_YELLOW: {"red", "yellow"},
    LightState.OFF: set(),
}


@dataclass(frozen=True)
class HeadStyle:
    """How a head looks. ``lamps`` is 2, 3 or 4; lamp order is red, (yellow), green, (green arrow)."""

    lamps: int = 3
    vertical: bool = True
    housing_bgr: tuple[int, int, int] = (30, 30, 30)
    plate: bool = False
    plate_border_bgr: tuple[int, int, int] = (230, 230, 230)
    visors: bool = True
    glow: float = 1.0          # strength of the halo around lit lamps
    lamp_gain: float = 1.0     # brightness of lit lamps (exposure)

    def lamp_colours(self) -> list[str]:
        return {2: ["red", "green"], 3: ["red", "yellow", "green"], 4: ["red", "yellow", "green", "green"]}[self.lamps]

    def shown(self, state: LightState) -> LightState:
        """The state this head displays when its controller is in ``state``: a two-lamp head has
        no amber lamp, so it shows red through the amber interval (and flashes red for flashing
        amber) instead of going dark under an amber label."""
        if self.lamps == 2 and state in (LightState.YELLOW, LightState.RED_YELLOW):
            return LightState.RED
        return state

    def aspect(self) -> float:
        """Housing width / height."""
        a = 1.0 / (self.lamps * 0.95 + 0.25)
        return a if self.vertical else 1.0 / a


@dataclass
class HeadLayers:
    """Premultiplied colour (h, w, 3) float32, alpha (h, w) float32, additive glow (h, w, 3) float32,
    and the head's box (x1, y1, x2, y2) inside the patch: the housing plus its back plate where it
    has one, the outer extent that annotators of real datasets (DTLD, Bosch, LISA) draw."""

    colour: np.ndarray
    alpha: np.ndarray
    glow: np.ndarray
    box: tuple[float, float, float, float]


@functools.lru_cache(maxsize=512)
def _render_base(style: HeadStyle, lit: frozenset[str], unit: int) -> HeadLayers:
    """Render a vertical head with lamp diameter ~``unit`` px, at a comfortable resolution."""
    n = style.lamps
    w = int(unit * 1.25)
    h = int(unit * (n * 0.95 + 0.25) * 1.0)
    pad_plate = int(unit * 0.35) if style.plate else 0
    margin = int(unit * 1.2) + pad_plate   # room for the glow
    H, W = h + 2 * margin, w + 2 * margin
    colour = np.zeros((H, W, 3), np.float32)
    alpha = np.zeros((H, W), np.float32)
    glow = np.zeros((H, W, 3), np.float32)
    x0, y0 = margin, margin
    r_corner = max(2, unit // 6)

    def rounded(img, x1, y1, x2, y2, value, r):
        cv2.rectangle(img, (x1 + r, y1), (x2 - r, y2), value, -1, cv2.LINE_AA)
        cv2.rectangle(img, (x1, y1 + r), (x2, y2 - r), value, -1, cv2.LINE_AA)
        for cx, cy in ((x1 + r, y1 + r), (x2 - r, y1 + r), (x1 + r, y2 - r), (x2 - r, y2 - r)):
            cv2.circle(img, (cx, cy), r, value, -1, cv2.LINE_AA)

    if style.plate:
        p = pad_plate
        rounded(colour, x0 - p, y0 - p, x0 + w + p, y0 + h + p, style.plate_border_bgr, r_corner)
        rounded(alpha, x0 - p, y0 - p, x0 + w + p, y0 + h + p, 1.0, r_corner)
        q = max(1, p // 4)
        rounded(colour, x0 - p + q, y0 - p + q, x0 + w + p - q, y0 + h + p - q, (15, 15, 15), r_corner)
    rounded(colour, x0, y0, x0 + w, y0 + h, style.housing_bgr, r_corner)
    rounded(alpha, x0, y0, x0 + w, y0 + h, 1.0, r_corner)
    # a faint highlight on the housing's left edge, as sunlight gives it
    hb = np.array(style.housing_bgr, np.float32) * 1.5 + 10
    cv2.line(colour, (x0 + 1, y0 + r_corner), (x0 + 1, y0 + h - r_corner), tuple(float(v) for v in hb), max(1, unit // 20))

    radius = int(unit * 0.40)
    pitch = unit * 0.95
    for i, name in enumerate(style.lamp_colours()):
        cx = x0 + w // 2
        cy = int(y0 + unit * 0.125 + pitch * (i + 0.5))
        ring, core = LAMP_BGR[name]
        if name in lit:
            gain = style.lamp_gain
            cv2.circle(colour, (cx, cy), radius, tuple(min(255.0, c * gain) for c in ring), -1, cv2.LINE_AA)
            cv2.circle(colour, (cx, cy), int(radius * 0.62), tuple(min(255.0, c * gain) for c in core), -1, cv2.LINE_AA)
            g = np.zeros((H, W), np.float32)
            cv2.circle(g, (cx, cy), radius, 1.0, -1, cv2.LINE_AA)
            sigma = max(1.0, radius * 0.9)
            g = cv2.GaussianBlur(g, (0, 0), sigma)
            glow += g[..., None] * (np.array(ring, np.float32) * 0.55 * style.glow * gain)[None, None, :]
        else:
            dark = tuple(float(c) * 0.18 + 18 for c in ring)
            cv2.circle(colour, (cx, cy), radius, dark, -1, cv2.LINE_AA)
            # specular glint on the dark lens
            cv2.circle(colour, (cx - radius // 3, cy - radius // 3), max(1, radius // 5), (70, 70, 70), -1, cv2.LINE_AA)
        if style.visors:
            cv2.ellipse(colour, (cx, cy - radius // 4), (radius + max(1, unit // 12), radius), 0, 180, 360,
                        (10, 10, 10), max(1, unit // 10), cv2.LINE_AA)
    p = pad_plate
    return HeadLayers(colour, alpha, glow, (float(x0 - p), float(y0 - p), float(x0 + w + p), float(y0 + h + p)))


def render_head(style: HeadStyle, state: LightState, height_px: float) -> HeadLayers:
    """Render a head whose box's long side is ``height_px``, resized from a
    large rendering with area interpolation. Premultiplies colour by alpha."""
    lit = frozenset(LIT.get(state, set()) & set(style.lamp_colours()))
    unit = 24 if height_px < 80 else 56
    base = _render_base(style, lit, unit)
    colour, alpha, glow, (x1, y1, x2, y2) = base.colour, base.alpha, base.glow, base.box
    if not style.vertical:
        colour, alpha, glow = (np.ascontiguousarray(np.rot90(a, -1)) for a in (colour, alpha, glow))
        H = base.alpha.shape[0]
        x1, y1, x2, y2 = H - y2, x1, H - y1, x2
    box_long = (y2 - y1) if style.vertical else (x2 - x1)
    s = max(height_px, 1.0) / box_long
    H0, W0 = alpha.shape
    Hn, Wn = max(1, round(H0 * s)), max(1, round(W0 * s))
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
    colour = cv2.resize(colour * alpha[..., None], (Wn, Hn), interpolation=interp)
    alpha = cv2.resize(alpha, (Wn, Hn), interpolation=interp)
    glow = cv2.resize(glow, (Wn, Hn), interpolation=interp)
    sx, sy = Wn / W0, Hn / H0
    return HeadLayers(colour, alpha, glow, (x1 * sx, y1 * sy, x2 * sx, y2 * sy))


def composite(frame: np.ndarray, layers: HeadLayers, x: float, y: float) -> tuple[float, float, float, float] | None:
    """Blend a head into ``frame`` (float32 BGR, modified in place) with the patch's top-left at
    (x, y). Returns the head's box in frame pixels (unclipped), or None when nothing is visible."""
    H, W = frame.shape[:2]
    ph, pw = layers.alpha.shape
    xi, yi = int(round(x)), int(round(y))
    fx1, fy1, fx2, fy2 = max(0, xi), max(0, yi), min(W, xi + pw), min(H, yi + ph)
    if fx2 <= fx1 or fy2 <= fy1:
        return None
    px1, py1 = fx1 - xi, fy1 - yi
    px2, py2 = px1 + (fx2 - fx1), py1 + (fy2 - fy1)
    a = layers.alpha[py1:py2, px1:px2, None]
    roi = frame[fy1:fy2, fx1:fx2]
    roi *= 1.0 - a
    roi += layers.colour[py1:py2, px1:px2] + layers.glow[py1:py2, px1:px2]
    hx1, hy1, hx2, hy2 = layers.box
    return (xi + hx1, yi + hy1, xi + hx2, yi + hy2)
