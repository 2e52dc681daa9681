"""The synthetic world: intersections of traffic lights, their signal controllers, distractors,
occluders and a camera driving towards them. ``render`` turns (world, time) into a frame and
its exact ground truth.

Units: metres and seconds in the world, pixels in the image. The camera looks down +Z from
height ``camera_height``; a world point (X, Y, Z) projects to
``u = cx + f (X / Zr) + f yaw``, ``v = cy - f (Y - camera_height) / Zr + f pitch``
with ``Zr = Z - camera_z`` (small-angle pinhole).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from tlr.synth.heads import HeadStyle, composite, render_head
from tlr.types import LightState

AMBER_BGR = (40, 150, 255)


@dataclass(frozen=True)
class Controller:
    """A signal cycle: green -> yellow -> red -> (red+yellow) -> green, in seconds; or flashing."""

    green_s: float
    yellow_s: float
    red_s: float
    red_yellow_s: float
    offset_s: float
    flashing: LightState | None = None   # YELLOW or RED: the lamp alternates lit and dark
    flash_period_s: float = 1.0

    def state(self, t: float) -> tuple[LightState, bool]:
        """(visible state at time t, whether the light is flashing)."""
        if self.flashing is not None:
            on = ((t + self.offset_s) % self.flash_period_s) < self.flash_period_s / 2
            return (self.flashing if on else LightState.OFF), True
        cycle = self.green_s + self.yellow_s + self.red_s + self.red_yellow_s
        x = (t + self.offset_s) % cycle
        for dur, st in ((self.green_s, LightState.GREEN), (self.yellow_s, LightState.YELLOW),
                        (self.red_s, LightState.RED), (self.red_yellow_s, LightState.RED_YELLOW)):
            if x < dur:
                return st, False
            x -= dur
        return LightState.GREEN, False


@dataclass
class Light:
    track_id: int
    x: float
    y: float
    z: float
    size_m: float            # housing long side
    style: HeadStyle
    controller: Controller
    pole: str                # "none", "post" (down to the ground) or "mast" (arm to the side)
    dead: bool = False       # a failed light: always OFF
    occluder: tuple[float, float] | None = None   # (side sign, covered fraction of the housing width)
    crop_key: int = 0


@dataclass
class Distractor:
    kind: str                # "tail", "lamp", "sign"
    x: float
    y: float
    z: float
    moving: bool = False     # tail lights drive ahead with the camera


@dataclass
class World:
    width: int
    height: int
    focal: float
    camera_height: float
    speed: float
    lights: list[Light] = field(default_factory=list)
    distractors: list[Distractor] = field(default_factory=list)
    pan_amp: float = 0.0     # radians
    pan_freq: float = 0.1    # Hz
    vibration: float = 0.0   # radians (std of pitch/yaw jitter)
    seed: int = 0

    def camera(self, t: float) -> tuple[float, float, float]:
        """(camera_z, yaw, pitch) at time t; jitter is a deterministic function of t."""
        yaw = self.pan_amp * math.sin(2 * math.pi * self.pan_freq * t)
        # body vibration: smooth oscillations at 1.3, 3.1 and 8.7 Hz (suspension, road, engine)
        ph = float(self.seed)
        jy = 0.6 * math.sin(2 * math.pi * 1.3 * t + ph) + 0.3 * math.sin(2 * math.pi * 3.1 * t + 2 * ph) \
            + 0.1 * math.sin(2 * math.pi * 8.7 * t + 3 * ph)
        jp = 0.6 * math.sin(2 * math.pi * 1.7 * t + 4 * ph) + 0.3 * math.sin(2 * math.pi * 3.7 * t + 5 * ph) \
            + 0.1 * math.sin(2 * math.pi * 9.3 * t + 6 * ph)
        return self.speed * t, yaw + self.vibration * jy, self.vibration * jp

    def project(self, x: float, y: float, zr: float, yaw: float, pitch: float) -> tuple[float, float]:
        f = self.focal
        return self.width / 2 + f * x / zr + f * yaw, self.height / 2 - f * (y - self.camera_height) / zr + f * pitch


@dataclass
class GroundTruth:
    boxes: list[list[float]]
    states: list[LightState]
    track_ids: list[int]
    flashing: list[bool]
    dontcare: list[list[float]]
    flash_colours: list[LightState | None] = field(default_factory=list)   # the lit colour of a flashing light


def _glow_blob(frame: np.ndarray, u: float, v: float, r: float, bgr: tuple[int, int, int], gain: float = 1.0) -> None:
    r = max(r, 0.6)
    size = int(r * 6) | 1
    x0, y0 = int(u) - size // 2, int(v) - size // 2
    H, W = frame.shape[:2]
    if x0 >= W or y0 >= H or x0 + size <= 0 or y0 + size <= 0:
        return
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    d2 = (xx - (u - x0)) ** 2 + (yy - (v - y0)) ** 2
    core = np.exp(-d2 / (2 * (r * 0.6) ** 2))
    halo = np.exp(-d2 / (2 * (r * 1.6) ** 2)) * 0.5
    blob = (core[..., None] * np.array([230, 235, 255], np.float32) * 0.6
            + halo[..., None] * np.array(bgr, np.float32)) * gain
    fx1, fy1, fx2, fy2 = max(0, x0), max(0, y0), min(W, x0 + size), min(H, y0 + size)
    frame[fy1:fy2, fx1:fx2] += blob[fy1 - y0:fy2 - y0, fx1 - x0:fx2 - x0]


def _draw_distractor(frame: np.ndarray, world: World, d: Distractor, zr: float, yaw: float, pitch: float) -> None:
    f = world.focal
    u, v = world.project(d.x, d.y, zr, yaw, pitch)
    if d.kind == "tail":        # a car's back: dark body, two red lamps
        w, h = f * 1.7 / zr, f * 1.1 / zr
        cv2.rectangle(frame, (int(u - w / 2), int(v - h * 0.6)), (int(u + w / 2), int(v + h * 0.4)), (35, 35, 40), -1)
        for sx in (-0.4, 0.4):
            _glow_blob(frame, u + sx * w, v - h * 0.1, f * 0.09 / zr, (20, 20, 230), 1.2)
    elif d.kind == "lamp":      # sodium street lamp on a tall post
        ug, vg = world.project(d.x, 0.0, zr, yaw, pitch)
        cv2.line(frame, (int(ug), int(vg)), (int(u), int(v)), (70, 70, 75), max(1, int(f * 0.15 / zr)))
        _glow_blob(frame, u, v, f * 0.25 / zr, AMBER_BGR, 1.3)
    elif d.kind == "sign":      # a green direction sign with a white border
        w, h = f * 2.4 / zr, f * 1.2 / zr
        p1, p2 = (int(u - w / 2), int(v - h / 2)), (int(u + w / 2), int(v + h / 2))
        cv2.rectangle(frame, p1, p2, (235, 235, 235), -1)
        b = max(1, int(w * 0.05))
        cv2.rectangle(frame, (p1[0] + b, p1[1] + b), (p2[0] - b, p2[1] - b), (70, 140, 20), -1)
        if h > 12:
            for k in range(2):
                yy = int(p1[1] + h * (0.35 + 0.3 * k))
                cv2.line(frame, (p1[0] + 3 * b, yy), (int(p1[0] + w * 0.7), yy), (235, 235, 235), max(1, b))


def render(world: World, t: float, background: np.ndarray, *, min_box_px: float, crops=None) -> tuple[np.ndarray, GroundTruth]:
    """Render the frame at time ``t`` as float32 BGR, with its ground truth.

    ``background`` is a float32 canvas larger than the frame; it is warped for the camera's
    approach (zoom about the vanishing point) and pan. A light whose housing is shorter than
    ``min_box_px``, less than half inside the frame or more than half occluded is a
    don't-care box.
    """
    W, H = world.width, world.height
    cam_z, yaw, pitch = world.camera(t)
    f = world.focal
    # background: a distant plane at 400 m ahead of the start, approached at world speed
    zoom = 400.0 / max(400.0 - cam_z * 0.5, 50.0)
    bh, bw = background.shape[:2]
    s = zoom * W / bw * 1.15
    M = np.array([[s, 0, W / 2 - s * bw / 2 + f * yaw], [0, s, H / 2 - s * bh / 2 + f * pitch]], np.float32)
    frame = cv2.warpAffine(background, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)

    items = [(l.z - cam_z, "light", l) for l in world.lights]
    # a moving distractor (a car ahead) keeps its distance, give or take; a fixed one is approached
    items += [(d.z + 0.3 * math.sin(t * 0.5) if d.moving else d.z - cam_z, "dist", d) for d in world.distractors]
    items.sort(key=lambda it: -it[0])
    gt = GroundTruth([], [], [], [], [])
    for zr, kind, obj in items:
        if zr < 2.0:
            continue
        if kind == "dist":
            _draw_distractor(frame, world, obj, zr, yaw, pitch)
            continue
        light: Light = obj
        state, flashing = light.controller.state(t)
        flash_colour = light.controller.flashing if flashing else None
        if light.dead:
            state, flashing, flash_colour = LightState.OFF, False, None
        elif crops is None:   # a drawn head shows what its lamps can (pasted crops are picked by state)
            state = light.style.shown(state)
            flash_colour = None if flash_colour is None else light.style.shown(flash_colour)
        long_px = f * light.size_m / zr
        if long_px < 1.0:
            continue
        u, v = world.project(light.x, light.y, zr, yaw, pitch)
        pw = max(1, int(f * 0.12 / zr))
        if light.pole == "post":
            ug, vg = world.project(light.x, 0.0, zr, yaw, pitch)
            cv2.line(frame, (int(u), int(v)), (int(ug), int(vg)), (60, 60, 62), pw)
        elif light.pole == "mast":
            side = -1 if light.x > 0 else 1
            ua, va = world.project(light.x + side * 6.0, light.y + 0.6, zr, yaw, pitch)
            cv2.line(frame, (int(u), int(v - long_px / 2)), (int(ua), int(va)), (60, 60, 62), pw)
        if crops is not None:
            box = crops.paste(frame, light, state, u, v, long_px)
        else:
            layers = render_head(light.style, state, long_px)
            hx1, hy1, hx2, hy2 = layers.box
            box = composite(frame, layers, u - (hx1 + hx2) / 2, v - (hy1 + hy2) / 2)
        if box is None:
            continue
        visible = 1.0
        if light.occluder is not None:
            side, frac = light.occluder
            x1, y1, x2, y2 = box
            cw = (x2 - x1) * frac * 1.0
            ox1, ox2 = (x1 - 2, x1 + cw) if side < 0 else (x2 - cw, x2 + 2)
            oy1, oy2 = y1 - (y2 - y1) * 0.2, y2 + (y2 - y1) * 0.3
            cv2.rectangle(frame, (int(ox1), int(oy1)), (int(ox2), int(oy2)), (50, 95, 60), -1)
            visible = 1.0 - frac
        x1, y1, x2, y2 = box
        cx1, cy1, cx2, cy2 = max(0.0, x1), max(0.0, y1), min(float(W), x2), min(float(H), y2)
        if cx2 <= cx1 or cy2 <= cy1:
            continue
        inside = (cx2 - cx1) * (cy2 - cy1) / max((x2 - x1) * (y2 - y1), 1e-6)
        clipped = [cx1, cy1, cx2, cy2]
        if (y2 - y1) < min_box_px or inside < 0.5 or visible < 0.5:
            gt.dontcare.append(clipped)
            continue
        gt.boxes.append(clipped)
        gt.states.append(state)
        gt.track_ids.append(light.track_id)
        gt.flashing.append(flashing)
        gt.flash_colours.append(flash_colour)
    return frame, gt
