"""``tlr synth``: deterministic synthetic sequences and stills with exact ground truth.

A *sequence* is a camera driving through intersections (approach, pan, vibration, lights
entering and leaving, signal cycles, flashing, occlusion); *stills* are independent random
scenes for training. Both apply the camera's degradations: exposure changes, motion blur,
sensor noise and JPEG artefacts.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from tlr.datasets.sample import Sample, SampleBuilder
from tlr.errors import TlrError
from tlr.io.files import list_images, read_image
from tlr.synth.background import ImageBackgrounds, procedural
from tlr.synth.heads import HeadStyle
from tlr.synth.world import Controller, Distractor, Light, World, render
from tlr.types import LightState


@dataclass(frozen=True)
class SynthConfig:
    """Generator parameters (pixels, metres, seconds)."""

    width: int = 1280
    height: int = 720
    frames: int = 300
    fps: float = 30.0
    seed: int = 0
    mode: str = "sequence"              # "sequence" or "stills"
    fov_deg: float = 60.0
    min_box_px: float = 4.0             # shorter housings are don't-care
    speed_mps: tuple[float, float] = (6.0, 14.0)
    lights_per_group: tuple[int, int] = (1, 5)
    flashing_prob: float = 0.15         # chance an intersection is flashing yellow (or red)
    occlusion_prob: float = 0.15
    dead_prob: float = 0.03
    distractors: int = 6
    vibration_deg: float = 0.25
    pan_deg: float = 3.0
    motion_blur_prob: float = 0.15
    noise_sigma: tuple[float, float] = (1.0, 6.0)
    jpeg_quality: tuple[int, int] = (45, 95)
    exposure: tuple[float, float] = (0.7, 1.3)

    def validate(self) -> None:
        if not (32 <= self.width <= 8192 and 32 <= self.height <= 8192):
            raise TlrError(f"frame size must be between 32 and 8192 px per side, got {self.width}x{self.height}")
        if self.frames < 1:
            raise TlrError(f"frames must be at least 1, got {self.frames}")
        if not 0 < self.fps <= 1000:
            raise TlrError(f"fps must be in (0, 1000], got {self.fps}")
        if self.mode not in ("sequence", "stills"):
            raise TlrError(f"mode must be 'sequence' or 'stills', got {self.mode!r}")
        if not 5 <= self.fov_deg <= 150:
            raise TlrError(f"fov_deg must be in [5, 150], got {self.fov_deg}")
        lo, hi = self.lights_per_group
        if not 0 <= lo <= hi <= 50:
            raise TlrError(f"lights_per_group must satisfy 0 <= min <= max <= 50, got {self.lights_per_group}")
        for name in ("flashing_prob", "occlusion_prob", "dead_prob", "motion_blur_prob"):
            if not 0 <= getattr(self, name) <= 1:
                raise TlrError(f"{name} must be a probability in [0, 1], got {getattr(self, name)}")
        if self.min_box_px < 1:
            raise TlrError(f"min_box_px must be >= 1, got {self.min_box_px}")


class CropPaster:
    """Pastes the user's real light crops (a folder with red/ yellow/ green/ [off/] subfolders)
    in place of drawn heads."""

    def __init__(self, folder: str | Path):
        folder = Path(folder)
        self.crops: dict[LightState, list[Path]] = {}
        for state in (LightState.RED, LightState.YELLOW, LightState.GREEN, LightState.OFF):
            sub = folder / state.label
            if sub.is_dir():
                self.crops[state] = list_images(sub)
        if not any(self.crops.values()):
            raise TlrError(f"crop folder {folder} should hold red/, yellow/ and green/ subfolders of images")
        self._cache: dict[Path, np.ndarray] = {}

    def paste(self, frame: np.ndarray, light: Light, state: LightState, u: float, v: float, long_px: float):
        st = LightState.RED if state is LightState.RED_YELLOW else state
        paths = self.crops.get(st) or self.crops.get(LightState.RED) or next(iter(self.crops.values()))
        path = paths[light.crop_key % len(paths)]
        if path not in self._cache:
            self._cache[path] = read_image(path).astype(np.float32)
        crop = self._cache[path]
        ch, cw = crop.shape[:2]
        h = max(1, round(long_px))
        w = max(1, round(long_px * cw / ch))
        patch = cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA if h < ch else cv2.INTER_LINEAR)
        x1, y1 = int(round(u - w / 2)), int(round(v - h / 2))
        H, W = frame.shape[:2]
        fx1, fy1, fx2, fy2 = max(0, x1), max(0, y1), min(W, x1 + w), min(H, y1 + h)
        if fx2 <= fx1 or fy2 <= fy1:
            return None
        frame[fy1:fy2, fx1:fx2] = patch[fy1 - y1:fy2 - y1, fx1 - x1:fx2 - x1]
        return (float(x1), float(y1), float(x1 + w), float(y1 + h))


def random_style(rng: np.random.Generator) -> HeadStyle:
    """A head's look drawn from the mix the synthetic drives use (lamps, housing colour, plate, visors, glow)."""
    lamps = int(rng.choice([2, 3, 4], p=[0.08, 0.84, 0.08]))
    housing = [(30, 30, 30), (25, 25, 25), (20, 60, 40), (20, 150, 190), (55, 55, 55)][int(rng.choice(5, p=[0.45, 0.2, 0.12, 0.1, 0.13]))]
    return HeadStyle(lamps=lamps, vertical=bool(rng.random() < 0.85), housing_bgr=housing,
                     plate=bool(rng.random() < 0.35), visors=bool(rng.random() < 0.6),
                     glow=float(rng.uniform(0.5, 1.4)), lamp_gain=float(rng.uniform(0.8, 1.1)))


def _controller(rng: np.random.Generator, flashing_prob: float) -> Controller:
    flashing = None
    if rng.random() < flashing_prob:
        flashing = LightState.YELLOW if rng.random() < 0.8 else LightState.RED
    return Controller(green_s=float(rng.uniform(3, 8)), yellow_s=float(rng.uniform(1.5, 3)),
                      red_s=float(rng.uniform(3, 8)), red_yellow_s=float(rng.choice([0.0, 1.0])),
                      offset_s=float(rng.uniform(0, 20)), flashing=flashing,
                      flash_period_s=float(rng.uniform(0.6, 1.6)))


def _intersection(rng: np.random.Generator, cfg: SynthConfig, z: float, next_id: int, zr_for=None) -> list[Light]:
    ctrl = _controller(rng, cfg.flashing_prob)
    cross = Controller(ctrl.green_s, ctrl.yellow_s, ctrl.red_s, ctrl.red_yellow_s, ctrl.offset_s + ctrl.green_s + ctrl.yellow_s,
                       ctrl.flashing, ctrl.flash_period_s)
    lights = []
    n = int(rng.integers(cfg.lights_per_group[0], cfg.lights_per_group[1] + 1))
    for k in range(n):
        pole = str(rng.choice(["post", "mast", "none"], p=[0.5, 0.3, 0.2]))
        x = float(rng.uniform(-9, 9))
        y = float(rng.uniform(2.6, 3.8) if pole == "post" else rng.uniform(4.5, 6.5))
        lz = (zr_for() if zr_for else z + float(rng.uniform(-3, 6)))
        occ = None
        if rng.random() < cfg.occlusion_prob:
            occ = (float(rng.choice([-1, 1])), float(rng.uniform(0.15, 0.7)))
        lights.append(Light(track_id=next_id + k, x=x, y=y, z=lz, size_m=float(rng.uniform(0.85, 1.15)),
                            style=random_style(rng), controller=cross if rng.random() < 0.15 else ctrl,
                            pole=pole, dead=bool(rng.random() < cfg.dead_prob), occluder=occ,
                            crop_key=int(rng.integers(1 << 30))))
    return lights


def _distractors(rng: np.random.Generator, n: int, z_lo: float, z_hi: float) -> list[Distractor]:
    out = []
    for _ in range(n):
        kind = str(rng.choice(["tail", "lamp", "sign"], p=[0.45, 0.35, 0.2]))
        z = float(rng.uniform(z_lo, z_hi))
        if kind == "tail":
            out.append(Distractor(kind, float(rng.uniform(-5, 5)), 0.9, float(rng.uniform(10, 60)), moving=True))
        elif kind == "lamp":
            out.append(Distractor(kind, float(rng.choice([-1, 1]) * rng.uniform(5, 10)), float(rng.uniform(6, 9)), z))
        else:
            out.append(Distractor(kind, float(rng.choice([-1, 1]) * rng.uniform(4, 9)), float(rng.uniform(3.5, 6)), z))
    return out


def build_world(cfg: SynthConfig, rng: np.random.Generator) -> World:
    """A world for a sequence: intersections spaced along the road ahead of the camera."""
    f = cfg.width / 2 / math.tan(math.radians(cfg.fov_deg) / 2)
    speed = float(rng.uniform(*cfg.speed_mps))
    world = World(width=cfg.width, height=cfg.height, focal=f, camera_height=1.4, speed=speed,
                  pan_amp=math.radians(cfg.pan_deg) * float(rng.uniform(0.3, 1.0)),
                  pan_freq=float(rng.uniform(0.03, 0.15)), vibration=math.radians(cfg.vibration_deg),
                  seed=int(rng.integers(1000)))
    travel = speed * cfg.frames / cfg.fps
    z, next_id = float(rng.uniform(40, 120)), 0
    while z < travel + 200:
        group = _intersection(rng, cfg, z, next_id)
        world.lights += group
        next_id += len(group)
        z += float(rng.uniform(70, 150))
    world.distractors = _distractors(rng, cfg.distractors + int(travel / 40), 10, travel + 150)
    return world


def build_still(cfg: SynthConfig, rng: np.random.Generator) -> World:
    """A world for one still: lights at distances that give box heights log-uniform in 4..150 px."""
    f = cfg.width / 2 / math.tan(math.radians(cfg.fov_deg) / 2)
    world = World(width=cfg.width, height=cfg.height, focal=f, camera_height=1.4, speed=0.0,
                  pan_amp=0.0, vibration=math.radians(cfg.vibration_deg), seed=int(rng.integers(1000)))

    def zr() -> float:
        h = math.exp(rng.uniform(math.log(cfg.min_box_px), math.log(150.0)))
        return f * 1.0 / h

    world.lights = _intersection(rng, cfg, 0.0, 0, zr_for=zr)
    if rng.random() < 0.5:
        world.lights += _intersection(rng, cfg, 0.0, len(world.lights), zr_for=zr)
    for light in world.lights:  # keep the light in view at its distance
        half_w = cfg.width / 2 / f * light.z * 0.9
        light.x = float(np.clip(light.x, -half_w, half_w))
        top = (cfg.height / 2) / f * light.z * 0.9 + world.camera_height
        light.y = float(min(light.y, top))
    world.distractors = _distractors(rng, cfg.distractors, 10, 120)
    return world


def degrade(frame: np.ndarray, rng: np.random.Generator, cfg: SynthConfig, gain: float) -> np.ndarray:
    """Camera effects on a float32 frame -> uint8: exposure gain, motion blur, noise, JPEG."""
    frame = frame * gain
    if rng.random() < cfg.motion_blur_prob:
        k = int(rng.integers(3, 9))
        kernel = np.zeros((k, k), np.float32)
        angle = rng.uniform(0, np.pi)
        c = (k - 1) / 2
        for i in range(k):
            d = i - c
            kernel[int(round(c + d * np.sin(angle))), int(round(c + d * np.cos(angle)))] = 1
        frame = cv2.filter2D(frame, -1, kernel / kernel.sum())
    sigma = rng.uniform(*cfg.noise_sigma)
    noise = rng.standard_normal((frame.shape[0], frame.shape[1], 1), dtype=np.float32)
    frame = frame + noise * sigma
    out = np.clip(frame, 0, 255).astype(np.uint8)
    q = int(rng.integers(cfg.jpeg_quality[0], cfg.jpeg_quality[1] + 1))
    ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, q])
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)


def generate(cfg: SynthConfig, backgrounds: str | Path | None = None, crops: str | Path | None = None
             ) -> Iterator[tuple[int, np.ndarray, list[list[float]], list[LightState], list[int], list[bool], list[list[float]],
                                 list[LightState | None]]]:
    """Yield ``(index, frame uint8 BGR, boxes, states, track_ids, flashing, dontcare,
    flash_colours)`` per frame. ``states`` are what each head shows (a flashing lamp's dark phase
    is OFF; a two-lamp head shows red for amber); ``flash_colours`` the lit colour of each flashing
    light (None for the others)."""
    cfg.validate()
    rng = np.random.default_rng(cfg.seed)
    bgs = ImageBackgrounds(backgrounds) if backgrounds else None
    paster = CropPaster(crops) if crops else None

    def new_background() -> np.ndarray:
        bw, bh = int(cfg.width * 1.15), int(cfg.height * 1.15)
        img = bgs.sample(bw, bh, rng) if bgs else procedural(bw, bh, rng)
        return img.astype(np.float32)

    if cfg.mode == "sequence":
        world, bg = build_world(cfg, rng), new_background()
        gain, gain_target = 1.0, 1.0
        for i in range(cfg.frames):
            t = i / cfg.fps
            if rng.random() < 0.01:  # driving into shade or sun
                gain_target = float(rng.uniform(*cfg.exposure))
            gain += (gain_target - gain) * 0.05
            frame, gt = render(world, t, bg, min_box_px=cfg.min_box_px, crops=paster)
            yield (i, degrade(frame, rng, cfg, gain), gt.boxes, gt.states, gt.track_ids, gt.flashing, gt.dontcare,
                   gt.flash_colours)
    else:
        for i in range(cfg.frames):
            world, bg = build_still(cfg, rng), new_background()
            frame, gt = render(world, float(rng.uniform(0, 60)), bg, min_box_px=cfg.min_box_px, crops=paster)
            gain = float(rng.uniform(*cfg.exposure))
            ids = [i * 1000 + t for t in gt.track_ids]
            yield (i, degrade(frame, rng, cfg, gain), gt.boxes, gt.states, ids, gt.flashing, gt.dontcare, gt.flash_colours)


def write_synth(cfg: SynthConfig, out: str | Path, *, video: bool = False, backgrounds=None, crops=None,
                progress=None) -> list[Sample]:
    """Generate into ``out``: ``frames/NNNNNN.jpg``, ``labels.csv`` and, with ``video``, ``video.mp4``.

    Everything is written into a hidden temporary folder first and moved into place at the end,
    so an interrupted run leaves no partial output.
    """
    from tlr.datasets import tlr_csv

    cfg.validate()
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise TlrError(f"output {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".synth-tmp-{cfg.seed}"
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "frames").mkdir(parents=True)
    writer = None
    samples: list[Sample] = []
    try:
        if video:
            writer = cv2.VideoWriter(str(tmp / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), cfg.fps, (cfg.width, cfg.height))
            if not writer.isOpened():
                raise TlrError("cannot open an mp4 writer (OpenCV built without an mp4v encoder?)")
        for i, frame, boxes, states, ids, flashing, dontcare, flash_colours in generate(cfg, backgrounds, crops):
            name = f"{i:06d}.jpg"
            cv2.imwrite(str(tmp / "frames" / name), frame, [cv2.IMWRITE_JPEG_QUALITY, 92])
            if writer is not None:
                writer.write(frame)
            b = SampleBuilder(out / "frames" / name, cfg.width, cfg.height, {"split": "synth"})
            for box, st, tid, fl, fc in zip(boxes, states, ids, flashing, flash_colours):
                orig = f"flashing_{fc.label}" if fl else st.label   # the lit colour, in the dark phase too
                b.add(box, st, orig, tid, fl)
            for box in dontcare:
                b.add(box, LightState.UNKNOWN, "unknown")
            samples.append(b.build())
            if progress:
                progress(i + 1, cfg.frames)
        if writer is not None:
            writer.release()
            writer = None
        # move into place: frames folder, video, then the labels (last, so labels imply frames)
        if (out / "frames").exists():
            shutil.rmtree(out / "frames")
        (tmp / "frames").rename(out / "frames")
        if video:
            (tmp / "video.mp4").replace(out / "video.mp4")
        tlr_csv.write(samples, out / "labels.csv")
    finally:
        if writer is not None:
            writer.release()
        shutil.rmtree(tmp, ignore_errors=True)
    return samples
