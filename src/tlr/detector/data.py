"""Training samples for the detector: crops at the network's input scale, biased towards
lights, with augmentations that keep small lights visible (scale jitter, light-centred crops,
brightness/contrast, blur, noise, horizontal flip; never a hue shift, which changes the label)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch

from tlr.augment import camera_colour
from tlr.boxes import iou_matrix
from tlr.datasets.sample import Sample
from tlr.detector.config import DataConfig, ModelConfig
from tlr.io.files import read_image
from tlr.types import LightState


def base_scale(width: int, height: int, model: ModelConfig) -> float:
    """The scale a frame of this size gets at run time (letterbox into the network input)."""
    return min(model.input_width / width, model.input_height / height)


class CropDataset(torch.utils.data.Dataset):
    """Each item: a random crop of a random sample. ``len`` is nominal (steps x batch);
    the randomness comes from a per-item generator seeded by (seed, epoch, index)."""

    def __init__(self, samples: list[Sample], data: DataConfig, model: ModelConfig, length: int, seed: int):
        if not samples:
            raise ValueError("no training samples")
        self.samples, self.data, self.model = list(samples), data, model
        self.length, self.seed, self.epoch = length, seed, 0
        self._cache: dict[int, np.ndarray] = {}
        self.negatives: dict[str, np.ndarray] = {}   # sample image -> its mined boxes (K, 4), label pixels
        if data.mined and (data.hard_negative_crops or data.mined_dontcare):
            import dataclasses
            from pathlib import Path

            from tlr.detector.negatives import read_mined
            mined = read_mined(data.mined)
            for k, smp in enumerate(self.samples):
                neg = mined.get(str(Path(smp.image).resolve()))
                if neg is None or not len(neg):
                    continue
                if data.mined_dontcare:   # unlabelled lights among them: ignored by the loss, not background
                    self.samples[k] = dataclasses.replace(smp, dontcare=np.concatenate([smp.dontcare, neg]).astype(np.float32))
                else:
                    self.negatives[str(smp.image)] = neg

        self.crop_lights: list[tuple[LightState, str]] = []   # data.paste_crops' real crops, for paste_crop_lights
        if data.paste_crop_lights:
            from tlr.errors import TlrError
            from tlr.synth.generator import CropPaster
            if not data.paste_crops:
                raise TlrError("data.paste_crop_lights needs data.paste_crops (a folder of red/, yellow/, green/ light crops)")
            for state, paths in CropPaster(data.paste_crops).crops.items():
                self.crop_lights += [(state, str(p)) for p in paths]
        self._crop_cache: dict[str, np.ndarray] = {}

    def __len__(self) -> int:
        return self.length

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def _image(self, i: int) -> np.ndarray:
        img = self._cache.get(i)
        if img is None:
            img = read_image(self.samples[i].image)
            if len(self._cache) < 4000:
                self._cache[i] = img
        return img

    def __getitem__(self, index: int):
        rng = np.random.default_rng([self.seed, self.epoch, index])
        i = int(rng.integers(len(self.samples)))
        return self.make_crop(self.samples[i], self._image(i), rng)

    def make_crop(self, s: Sample, img: np.ndarray, rng: np.random.Generator):
        """One training item: (image (3, h, w) float RGB in [0, 1], target (n, 5) [class, xyxy])."""
        crop, boxes, cls = self._geometry(s, img, rng)
        if self.data.paste_lights and rng.random() < self.data.paste_lights:
            boxes, cls = self._paste(crop, boxes, cls, rng)
        if self.data.paste_crop_lights and rng.random() < self.data.paste_crop_lights:
            boxes, cls = self._paste_crop_lights(crop, boxes, cls, rng)
        if (self.data.paste_synth and rng.random() < self.data.paste_synth
                and not (self.data.paste_synth_empty and len(cls))):
            boxes, cls = paste_rendered(crop, boxes, cls, rng, self.data)
        if self.data.paste_distractors and rng.random() < self.data.paste_distractors:
            paste_distractors(crop, boxes, rng)
        if self.data.paste_foliage and rng.random() < self.data.paste_foliage:
            paste_foliage(crop, boxes, rng)
        f, boxes = self._photometric(crop, boxes, rng)
        rgb = np.clip(f, 0, 255)[..., ::-1] * (1 / 255.0)
        image = torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32))
        target = torch.from_numpy(np.concatenate([cls[:, None].astype(np.float32), boxes], 1).reshape(-1, 5))
        return image, target

    def _geometry(self, s: Sample, img: np.ndarray, rng: np.random.Generator):
        """A crop window at a random scale (and x/y stretch), its boxes and classes (-1: don't care)."""
        d = self.data
        cw, ch = d.crop_width, d.crop_height
        base = base_scale(s.width, s.height, self.model) * img.shape[1] / s.width  # labels and image agree on size
        log_uniform = lambda lo, hi: math.exp(rng.uniform(math.log(lo), math.log(hi)))
        centred = len(s.boxes) and rng.random() < d.light_centred_crops
        if centred:
            b = s.boxes[int(rng.integers(len(s.boxes)))]
        negative = self.negatives.get(str(s.image)) if not centred and self.negatives else None
        if negative is not None and rng.random() < d.hard_negative_crops:
            # centred on what fooled the detector, at about the scale it did (the run-time one, jittered)
            b, centred = negative[int(rng.integers(len(negative)))], True
            scale = base * log_uniform(*d.scale_jitter)
        elif centred and d.light_heights:
            # the light's height in network pixels, log-uniform over the sizes met at run time;
            # never magnified past max_upscale network pixels per image pixel (it would only blur)
            h = max(float(b[3] - b[1]), 1.0) * img.shape[1] / s.width
            scale = min(log_uniform(*d.light_heights) / h, max(d.max_upscale, base))
        elif not centred and d.background_scale:
            scale = base * log_uniform(*d.background_scale)
        else:
            scale = base * log_uniform(*d.scale_jitter)
        r = log_uniform(1 / (1 + d.aspect_jitter), 1 + d.aspect_jitter) if d.aspect_jitter else 1.0
        sx, sy = scale * math.sqrt(r), scale / math.sqrt(r)
        if centred:
            ox, oy = 0.4 * cw, 0.4 * ch
            if d.light_heights:   # a light larger than the offset allows stays whole
                ox = max(0.0, ox - (b[2] - b[0]) * sx / 2)
                oy = max(0.0, oy - (b[3] - b[1]) * sy / 2)
            cx = (b[0] + b[2]) / 2 * sx + rng.uniform(-ox, ox)
            cy = (b[1] + b[3]) / 2 * sy + rng.uniform(-oy, oy)
        else:
            cx = rng.uniform(0, img.shape[1] * sx)
            cy = rng.uniform(0, img.shape[0] * sy)
        x0, y0 = cx - cw / 2, cy - ch / 2
        if d.background_scale:   # keep the window on the image where it fits (no crops of mostly padding)
            W, H = img.shape[1] * sx, img.shape[0] * sy
            x0 = min(max(x0, 0.0), W - cw) if W > cw else (W - cw) / 2
            y0 = min(max(y0, 0.0), H - ch) if H > ch else (H - ch) / 2
        # affine: original -> crop
        M = np.array([[sx, 0, -x0], [0, sy, -y0]], np.float32)
        interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        crop = cv2.warpAffine(img, M, (cw, ch), flags=interp, borderMode=cv2.BORDER_CONSTANT, borderValue=(114, 114, 114))
        boxes = np.concatenate([s.boxes, s.dontcare]) * np.array([sx, sy, sx, sy], np.float32) \
            - np.array([x0, y0, x0, y0], np.float32)
        cls = np.array([LightState(int(t)).detector_class() for t in s.states] + [-1] * len(s.dontcare), np.int64)
        area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        clipped = boxes.copy()
        clipped[:, [0, 2]] = clipped[:, [0, 2]].clip(0, cw)
        clipped[:, [1, 3]] = clipped[:, [1, 3]].clip(0, ch)
        carea = (clipped[:, 2] - clipped[:, 0]).clip(0) * (clipped[:, 3] - clipped[:, 1]).clip(0)
        inside = carea > 0
        cls = np.where(carea >= 0.5 * np.maximum(area, 1e-6), cls, -1)   # mostly cut off: don't-care
        return crop, clipped[inside].astype(np.float32), cls[inside]

    def _paste(self, crop: np.ndarray, boxes: np.ndarray, cls: np.ndarray, rng: np.random.Generator):
        """Copy-paste: 1-3 real labelled lights (their box and a margin of their own background)
        from random training images, at another scale and place, feathered in; skipped where
        they would overlap a box already there."""
        d = self.data
        ch, cw = crop.shape[:2]
        boxes, cls = list(boxes), list(cls)
        for _ in range(int(rng.integers(1, 4))):
            j = int(rng.integers(len(self.samples)))
            src = self.samples[j]
            if not len(src.boxes):
                continue
            k = int(rng.integers(len(src.boxes)))
            x1, y1, x2, y2 = src.boxes[k]
            if y2 - y1 < 10:        # too small to be scaled up sharply
                continue
            img = self._image(j)
            f = img.shape[1] / src.width
            mx, my = 0.25 * (x2 - x1), 0.15 * (y2 - y1)
            X1, Y1 = int(max(0, (x1 - mx) * f)), int(max(0, (y1 - my) * f))
            X2, Y2 = int(min(img.shape[1], (x2 + mx) * f)), int(min(img.shape[0], (y2 + my) * f))
            if X2 - X1 < 4 or Y2 - Y1 < 4:
                continue
            h_net = math.exp(rng.uniform(*np.log(d.paste_heights)))
            sc = min(h_net / ((y2 - y1) * f), d.max_upscale * 2)
            pw, ph = max(2, int(round((X2 - X1) * sc))), max(2, int(round((Y2 - Y1) * sc)))
            if pw >= cw or ph >= ch:
                continue
            px, py = int(rng.integers(0, cw - pw)), int(rng.integers(0, ch - ph))
            nb = np.array([px + (x1 * f - X1) * sc, py + (y1 * f - Y1) * sc,
                           px + (x2 * f - X1) * sc, py + (y2 * f - Y1) * sc], np.float32)
            region = np.array([px, py, px + pw, py + ph], np.float32)
            if boxes and (iou_matrix(region[None], np.array(boxes)) > 0).any():
                continue
            patch = cv2.resize(img[Y1:Y2, X1:X2], (pw, ph), interpolation=cv2.INTER_AREA if sc < 1 else cv2.INTER_LINEAR)
            alpha = np.zeros((ph, pw), np.float32)
            e = max(1, min(pw, ph) // 8)
            alpha[e:-e or None, e:-e or None] = 1
            alpha = cv2.GaussianBlur(alpha, (0, 0), e / 2 + 0.3)[..., None]
            # the pasted patch keeps a margin of its own background, feathered, so no hard outline
            # marks where a light was pasted (a shortcut the network must not learn)
            dst = crop[py:py + ph, px:px + pw].astype(np.float32)
            crop[py:py + ph, px:px + pw] = (alpha * patch + (1 - alpha) * dst).astype(np.uint8)
            boxes.append(nb)
            cls.append(LightState(int(src.states[k])).detector_class())
        return np.array(boxes, np.float32).reshape(-1, 4), np.array(cls, np.int64)

    def _paste_crop_lights(self, crop: np.ndarray, boxes: np.ndarray, cls: np.ndarray, rng: np.random.Generator):
        """Paste 1-2 of the real light crops (``data.paste_crops``: each image is one head, cut
        close around its housing, with a margin of sky or street) at a height in
        ``data.paste_crop_heights``, never more than twice their own size. The margin is faded out
        (whatever is close to the colour of the crop's own edge becomes transparent, softly), so that
        no pale rectangle marks a pasted head, and the box is what stays: the housing. Skipped where
        it would overlap a box already there. With ``data.paste_crop_horizontal`` a head is turned on
        its side (a horizontal head, its long side drawn from the same heights): the crops are all
        vertical, and horizontal heads hang over the roads of Japan, Korea, Brazil and much of the US."""
        d = self.data
        ch, cw = crop.shape[:2]
        boxes, cls = list(boxes), list(cls)
        for _ in range(int(rng.integers(1, 3))):
            state, path = self.crop_lights[int(rng.integers(len(self.crop_lights)))]
            src = self._crop_cache.get(path)
            if src is None:
                src = self._crop_cache[path] = read_image(path)
            turn = d.paste_crop_horizontal and rng.random() < d.paste_crop_horizontal
            if turn:
                src = np.ascontiguousarray(np.rot90(src))   # on its side: the top lamp (red) on the left
            sh, sw = src.shape[:2]
            size = math.exp(rng.uniform(*np.log(d.paste_crop_heights)))   # the long side
            h = min(size, 2.0 * sw, 0.9 * cw) * sh / sw if turn else min(size, 2.0 * sh, 0.9 * ch)
            ph, pw = max(2, int(round(h))), max(2, int(round(h * sw / sh)))
            if pw >= cw or ph >= ch:
                continue
            px, py = int(rng.integers(0, cw - pw)), int(rng.integers(0, ch - ph))
            region = np.array([px, py, px + pw, py + ph], np.float32)
            if boxes and (iou_matrix(region[None], np.array(boxes)) > 0).any():
                continue
            patch = cv2.resize(src, (pw, ph), interpolation=cv2.INTER_AREA if ph < sh else cv2.INTER_LINEAR)
            alpha = _housing_alpha(patch.astype(np.float32))
            if (alpha > 0.5).sum() < 0.2 * pw * ph:
                continue
            x1, y1, x2, y2 = _housing_box(alpha)
            dst = crop[py:py + ph, px:px + pw].astype(np.float32)
            crop[py:py + ph, px:px + pw] = (alpha[..., None] * patch + (1 - alpha[..., None]) * dst).astype(np.uint8)
            boxes.append(np.array([px + x1, py + y1, px + x2, py + y2], np.float32))
            cls.append(state.detector_class())
        return np.array(boxes, np.float32).reshape(-1, 4), np.array(cls, np.int64)

    def _photometric(self, crop: np.ndarray, boxes: np.ndarray, rng: np.random.Generator):
        """Camera and weather changes that keep the lamp's hue: colour temperature, gamma,
        saturation, haze, vignetting, brightness/contrast, blur, noise, JPEG; then the flip."""
        d = self.data
        ch, cw = crop.shape[:2]
        f = crop.astype(np.float32)
        f = camera_colour(f, rng, white_balance=d.white_balance, gamma=d.gamma, saturation=d.saturation)
        if d.haze and rng.random() < d.haze:
            a = rng.uniform(0.1, 0.35)
            f = f * (1 - a) + a * rng.uniform(170, 240)
        if d.vignette and rng.random() < d.vignette:
            yy, xx = np.mgrid[0:ch, 0:cw].astype(np.float32)
            r2 = ((xx - rng.uniform(0, cw)) / cw) ** 2 + ((yy - rng.uniform(0, ch)) / ch) ** 2
            f *= (1 - rng.uniform(0.2, 0.5) * np.clip(r2, 0, 1))[..., None]
        alpha = 1 + rng.uniform(-d.contrast, d.contrast)
        beta = rng.uniform(-d.brightness, d.brightness) * 255
        f = (f - 128) * alpha + 128 + beta
        if rng.random() < d.blur:
            f = cv2.GaussianBlur(f, (0, 0), rng.uniform(0.4, 1.0))
        if d.noise > 0:
            f += rng.standard_normal((ch, cw, 1), dtype=np.float32) * rng.uniform(0, d.noise)
        if d.jpeg and rng.random() < d.jpeg:
            ok, buf = cv2.imencode(".jpg", np.clip(f, 0, 255).astype(np.uint8),
                                   [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(25, 91))])
            f = cv2.imdecode(buf, cv2.IMREAD_COLOR).astype(np.float32)
        if rng.random() < d.flip:
            f = f[:, ::-1]
            boxes = boxes.copy()
            boxes[:, [0, 2]] = cw - boxes[:, [2, 0]]
        return f, boxes


def _housing_alpha(patch: np.ndarray) -> np.ndarray:
    """Opacity of a light crop's pixels: 0 where they are close to the colour of the crop's own edge
    (the sky or street around the housing), 1 where they differ from it by 45 or more (of 255, the
    length of the BGR difference) and inside the housing (a lamp as pale as the sky is not a hole),
    smoothed by a pixel."""
    ring = np.concatenate([patch[:2].reshape(-1, 3), patch[-2:].reshape(-1, 3),
                           patch[:, :2].reshape(-1, 3), patch[:, -2:].reshape(-1, 3)])
    dist = np.linalg.norm(patch - np.median(ring, 0), axis=2)
    alpha = np.clip((dist - 15) / 30, 0, 1).astype(np.float32)
    outside = np.pad((alpha < 0.5).astype(np.uint8), 1, constant_values=1)
    cv2.floodFill(outside, None, (0, 0), 2)          # the margin: what the crop's edge reaches
    alpha[outside[1:-1, 1:-1] == 1] = 1.0            # enclosed by the housing: part of it
    return cv2.GaussianBlur(alpha, (0, 0), 1.0)


def _housing_box(alpha: np.ndarray) -> tuple[int, int, int, int]:
    """The housing's box in a light crop's opacity: the columns whose opaque share is at least half
    the largest column's, then, across those columns only, the rows at least 30 % opaque. A pole or
    mast arm that reaches the crop's edge stays opaque (it is part of the picture) but is thin
    across, so it does not stretch the box the way the extent of every opaque pixel would."""
    solid = alpha > 0.5
    cols = solid.mean(0)
    xs = np.nonzero(cols >= 0.5 * cols.max())[0]
    rows = solid[:, xs[0]:xs[-1] + 1].mean(1)          # across the housing's columns only
    ys = np.nonzero(rows >= 0.3)[0]
    return int(xs[0]), int(ys[0]), int(xs[-1]) + 1, int(ys[-1]) + 1


#: states of the rendered lit heads and how often each is drawn (``paste_synth_off`` adds dark heads)
_RENDERED_STATES = (LightState.RED, LightState.GREEN, LightState.YELLOW, LightState.RED_YELLOW)
_RENDERED_P = (0.38, 0.38, 0.16, 0.08)


def paste_rendered(crop: np.ndarray, boxes: np.ndarray, cls: np.ndarray, rng: np.random.Generator,
                   d: DataConfig) -> tuple[np.ndarray, np.ndarray]:
    """Paste 1-2 procedurally rendered heads (``tlr.synth.heads``) into ``crop`` (uint8 BGR, in
    place): any style, state or size in ``d.paste_synth_heights`` (large heads are what the real
    training images lack: their lights are small, and magnifying them only blurs), dark heads at
    ``d.paste_synth_off``, on a pole or mast arm or free, shaded towards the crop's own light and
    blurred like it, so that neither a crisp edge nor a pure-black housing marks a pasted head.
    Returns the boxes and classes with the new heads (their housing and plate) added; a head
    that would overlap a box already there is skipped."""
    from tlr.synth.generator import random_style
    from tlr.synth.heads import composite, render_head

    ch, cw = crop.shape[:2]
    boxes, cls = list(boxes), list(cls)
    f = None
    for _ in range(int(rng.integers(1, 3))):
        style = random_style(rng)
        if rng.random() < d.paste_synth_off:
            state = LightState.OFF
        else:
            state = style.shown(_RENDERED_STATES[int(rng.choice(len(_RENDERED_STATES), p=_RENDERED_P))])
        long_side = math.exp(rng.uniform(*np.log(d.paste_synth_heights)))
        long_side = min(long_side, 0.95 * (ch if style.vertical else cw))
        layers = render_head(style, state, long_side)
        bx1, by1, bx2, by2 = layers.box
        bw, bh = bx2 - bx1, by2 - by1
        if bw >= cw or bh >= ch or bw < 2 or bh < 2:
            continue
        x, y = rng.uniform(0, cw - bw), rng.uniform(0, ch - bh)    # the box, wholly inside the crop
        region = np.array([x, y, x + bw, y + bh], np.float32)
        if boxes and (iou_matrix(region[None], np.array(boxes)) > 0).any():
            continue
        if f is None:
            f = crop.astype(np.float32)
        ambient = f.reshape(-1, 3).mean(0)
        k = rng.uniform(0.0, 0.3)   # the housing takes some of the scene's light (sky, haze)
        layers.colour = layers.colour * (1 - k) + k * ambient[None, None, :] * layers.alpha[..., None]
        sigma = rng.uniform(0.0, 0.6 + 0.01 * long_side)
        if sigma > 0.3:
            layers.colour, layers.alpha, layers.glow = (cv2.GaussianBlur(a, (0, 0), sigma)
                                                        for a in (layers.colour, layers.alpha, layers.glow))
        if rng.random() < 0.6:   # a post below (vertical heads) or a mast arm beside (horizontal ones)
            grey = float(rng.uniform(40, 150))
            t = max(1, int(round((bw if style.vertical else bh) * rng.uniform(0.12, 0.3))))
            if style.vertical:
                cx = int(round(x + bw / 2))
                cv2.rectangle(f, (cx - t // 2, int(y + bh)), (cx + (t - 1) // 2, ch), (grey, grey, grey), -1)
            else:
                cy = int(round(y + bh / 2))
                cv2.rectangle(f, (0, cy - t // 2), (int(x), cy + (t - 1) // 2), (grey, grey, grey), -1)
        composite(f, layers, x - bx1, y - by1)
        boxes.append(region)
        cls.append(state.detector_class())
    if f is not None:
        crop[:] = np.clip(f, 0, 255).astype(np.uint8)
    return np.array(boxes, np.float32).reshape(-1, 4), np.array(cls, np.int64)


#: sign panel colours (BGR): direction and street-name green, motorway blue, white, red, yellow, brown
_SIGN_BGR = ((60, 140, 20), (150, 80, 10), (235, 235, 235), (30, 30, 200), (20, 200, 230), (30, 60, 110))


def paste_distractors(crop: np.ndarray, boxes: np.ndarray, rng: np.random.Generator) -> None:
    """Draw 1-3 things that are not traffic lights into ``crop`` (uint8 BGR, in place), none over a
    box in ``boxes`` (the crop's lights and don't-cares): what fools a detector on street scenes
    (hard negatives; no box is added). A sign panel (sign colours, a white border or text strokes
    sometimes; half of them flush beside a labelled light when there is one: a detector that
    boxes a green sign with the head beside it reads the head green), a car's back with two red
    tail lights, a street lamp's glow on its post, overhead wires (thin dark sagging lines) or a
    bare branch (a dark forking line)."""
    ch, cw = crop.shape[:2]
    f = crop.astype(np.float32)
    taken = [b for b in np.asarray(boxes, np.float32).reshape(-1, 4)]

    def free(x1, y1, x2, y2) -> bool:
        return not taken or not (iou_matrix(np.array([[x1, y1, x2, y2]], np.float32), np.array(taken)) > 0).any()

    for _ in range(int(rng.integers(1, 4))):
        kind = str(rng.choice(["sign", "tail", "lamp", "wire", "branch"], p=[0.35, 0.2, 0.15, 0.15, 0.15]))
        if kind == "sign":
            w = float(np.exp(rng.uniform(np.log(6), np.log(120))))
            h = w * float(rng.uniform(0.3, 1.5))
            if taken and rng.random() < 0.5:   # flush beside a light, as street-name signs hang
                bx1, by1, bx2, by2 = taken[int(rng.integers(len(taken)))]
                bh = by2 - by1
                h = bh * float(rng.uniform(0.4, 1.2))
                w = h * float(rng.uniform(0.8, 3.0))
                gap = float(rng.uniform(0, 0.15)) * bh
                x = bx1 - gap - w if rng.random() < 0.5 else bx2 + gap
                y = float(rng.uniform(by1 - 0.2 * bh, max(by1 - 0.2 * bh, by2 - h)))
            else:
                x, y = float(rng.uniform(-0.2 * w, cw - 0.8 * w)), float(rng.uniform(-0.2 * h, ch - 0.8 * h))
            if not free(x, y, x + w, y + h):
                continue
            colour = np.array(_SIGN_BGR[int(rng.integers(len(_SIGN_BGR)))], np.float32) * float(rng.uniform(0.6, 1.2))
            p1, p2 = (int(x), int(y)), (int(x + w), int(y + h))
            if rng.random() < 0.5:
                cv2.rectangle(f, p1, p2, (225, 225, 225), -1)
                bd = max(1, int(min(w, h) * 0.08))
                cv2.rectangle(f, (p1[0] + bd, p1[1] + bd), (p2[0] - bd, p2[1] - bd), tuple(float(c) for c in colour), -1)
            else:
                cv2.rectangle(f, p1, p2, tuple(float(c) for c in colour), -1)
            if h > 10 and rng.random() < 0.6:
                for k in range(int(rng.integers(1, 3))):
                    yy = int(y + h * (0.35 + 0.3 * k))
                    cv2.line(f, (int(x + 0.15 * w), yy), (int(x + 0.75 * w), yy), (230, 230, 230), max(1, int(h * 0.06)))
        elif kind in ("tail", "lamp"):
            r = float(np.exp(rng.uniform(np.log(1.5), np.log(14))))
            u, v = float(rng.uniform(0, cw)), float(rng.uniform(0, ch))
            if kind == "tail":
                w, h = 9 * r, 5 * r
                if not free(u - w / 2, v - h / 2, u + w / 2, v + h / 2):
                    continue
                grey = float(rng.uniform(20, 90))
                cv2.rectangle(f, (int(u - w / 2), int(v - h / 2)), (int(u + w / 2), int(v + h / 2)), (grey, grey, grey + 5), -1)
                spots = [(u - 0.38 * w, v - 0.1 * h, (40, 40, 235)), (u + 0.38 * w, v - 0.1 * h, (40, 40, 235))]
            else:
                if not free(u - 3 * r, v - 3 * r, u + 3 * r, ch):
                    continue
                grey = float(rng.uniform(50, 120))
                cv2.line(f, (int(u), int(v)), (int(u), ch), (grey, grey, grey), max(1, int(r * 0.5)))
                tone = (60, 170, 245) if rng.random() < 0.6 else (225, 235, 245)   # sodium amber or white LED
                spots = [(u, v, tone)]
            for su, sv, bgr in spots:
                yy, xx = np.mgrid[0:ch, 0:cw].astype(np.float32)
                d2 = (xx - su) ** 2 + (yy - sv) ** 2
                blob = np.exp(-d2 / (2 * (0.6 * r) ** 2))[..., None] * np.array([230, 235, 255], np.float32) * 0.5 \
                    + np.exp(-d2 / (2 * (1.6 * r) ** 2))[..., None] * np.array(bgr, np.float32) * 0.6
                f += blob
        else:   # wires and branches: thin dark lines
            grey = float(rng.uniform(15, 70))
            thick = int(rng.integers(1, 3))
            if kind == "wire":
                for _ in range(int(rng.integers(1, 4))):
                    y0, sag = float(rng.uniform(0, ch)), float(rng.uniform(0, 0.2 * ch))
                    xs = np.linspace(0, cw, 24)
                    ys = y0 + sag * (1 - ((xs - cw / 2) / (cw / 2)) ** 2) + float(rng.uniform(-0.1, 0.1)) * xs
                    pts = np.stack([xs, ys], 1).astype(np.int32)
                    cv2.polylines(f, [pts], False, (grey, grey, grey), thick)
            else:
                stack = [(float(rng.uniform(0, cw)), float(ch if rng.random() < 0.5 else rng.uniform(0, ch)),
                          float(rng.uniform(-2.6, -0.5)), 4 + 2 * thick)]
                segments = 0
                while stack and segments < 40:
                    x, y, ang, t = stack.pop()
                    n = float(rng.uniform(8, 40))
                    x2, y2 = x + n * np.cos(ang), y + n * np.sin(ang)
                    cv2.line(f, (int(x), int(y)), (int(x2), int(y2)), (grey, grey, grey), max(1, int(t / 2)))
                    segments += 1
                    if t > 1.5:
                        stack.append((x2, y2, ang + float(rng.uniform(-0.5, 0.5)), t * 0.8))
                        if rng.random() < 0.4:
                            stack.append((x2, y2, ang + float(rng.choice([-1, 1]) * rng.uniform(0.4, 1.0)), t * 0.6))
    _keep_boxes(f, crop, taken)   # a wire across a head, a glow over it: not what is taught here
    crop[:] = np.clip(f, 0, 255).astype(np.uint8)


def _keep_boxes(f: np.ndarray, crop: np.ndarray, boxes) -> None:
    """Put the pixels of ``crop`` inside each box back into the drawn-on ``f``: the lights stay as they were."""
    for b in boxes:
        x1, y1, x2, y2 = (int(np.floor(b[0])), int(np.floor(b[1])), int(np.ceil(b[2])), int(np.ceil(b[3])))
        x1, y1 = max(x1, 0), max(y1, 0)
        f[y1:y2, x1:x2] = crop[y1:y2, x1:x2]


_SKY_BGR = ((235, 235, 235), (215, 215, 210), (240, 215, 185), (200, 205, 215), (150, 185, 240))  # white, grey, blue, dusk


def paste_foliage(crop: np.ndarray, boxes: np.ndarray, rng: np.random.Generator) -> None:
    """Draw a tree's canopy into ``crop`` (uint8 BGR, in place) with the sky showing through small
    gaps in it, none over a box in ``boxes`` (hard negatives; no box is added). A pale spot a few
    pixels wide ringed by dark green is what a lit green lamp in its housing looks like to a detector
    at 6-16 px; on the synthetic drives such a gap between two tree blobs was tracked as a green light
    for 120 frames (docs/detector.md, session 27), and real cameras see the sky through leaves on
    every tree-lined street. The canopy: overlapping leaf-green or dark blobs; the gaps: 1-6 ellipses
    1-8 px across in a sky tone (white, grey, blue, dusk), some with sunlit leaves' yellow-green specks."""
    ch, cw = crop.shape[:2]
    f = crop.astype(np.float32)
    taken = np.asarray(boxes, np.float32).reshape(-1, 4)
    size = float(np.exp(rng.uniform(np.log(16), np.log(max(17.0, 0.9 * min(cw, ch))))))
    cx, cy = float(rng.uniform(0, cw)), float(rng.uniform(0, ch))
    base = np.array([rng.uniform(25, 75), rng.uniform(60, 140), rng.uniform(30, 90)], np.float32)
    mask = np.zeros((ch, cw), np.uint8)
    for _ in range(int(rng.integers(4, 12))):
        ox, oy = rng.normal(0, size * 0.35, 2)
        c = (int(cx + ox), int(cy + oy))
        r = max(2, int(size * rng.uniform(0.2, 0.45)))
        cv2.circle(f, c, r, tuple(float(v) for v in base * rng.uniform(0.6, 1.25)), -1, cv2.LINE_AA)
        cv2.circle(mask, c, r, 255, -1)
    leaves = cv2.GaussianBlur(rng.normal(0, 1, (ch, cw)).astype(np.float32), (0, 0), float(rng.uniform(1.0, 3.0)))
    f = np.where(mask[..., None] > 0, f * (1 + 0.6 * leaves[..., None]), f)    # leaf texture, not flat paint
    inside = np.argwhere(cv2.erode(mask, np.ones((5, 5), np.uint8)) > 0)
    for _ in range(int(rng.integers(1, 7)) if len(inside) else 0):
        y, x = inside[int(rng.integers(len(inside)))]
        a, b = float(rng.uniform(0.5, 4.0)), float(rng.uniform(0.5, 4.0))
        tone = _SKY_BGR[int(rng.integers(len(_SKY_BGR)))] if rng.random() < 0.8 else (90, 220, 200)  # or sunlit leaves
        cv2.ellipse(f, (int(x), int(y)), (max(1, int(round(a))), max(1, int(round(b)))), float(rng.uniform(0, 180)),
                    0, 360, tuple(float(v) * float(rng.uniform(0.85, 1.05)) for v in tone), -1, cv2.LINE_AA)
    _keep_boxes(f, crop, taken)
    crop[:] = np.clip(f, 0, 255).astype(np.uint8)


def collate(batch):
    images = torch.stack([b[0] for b in batch])
    return images, [b[1] for b in batch]
