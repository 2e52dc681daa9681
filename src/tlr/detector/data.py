"""Training samples for the detector: crops at the network's input scale, biased towards
lights, with augmentations that keep small lights visible (scale jitter, light-centred crops,
brightness/contrast, blur, noise, horizontal flip; never a hue shift, which changes the label)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch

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
        self.samples, self.data, self.model = samples, data, model
        self.length, self.seed, self.epoch = length, seed, 0
        self._cache: dict[int, np.ndarray] = {}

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
        d = self.data
        cw, ch = d.crop_width, d.crop_height
        lo, hi = d.scale_jitter
        scale = base_scale(s.width, s.height, self.model) * math.exp(rng.uniform(math.log(lo), math.log(hi)))
        scale *= img.shape[1] / s.width  # labels and image agree on size; guard against mismatched files
        # crop window in scaled coordinates
        if len(s.boxes) and rng.random() < d.light_centred_crops:
            b = s.boxes[int(rng.integers(len(s.boxes)))] * scale
            cx = (b[0] + b[2]) / 2 + rng.uniform(-0.4, 0.4) * cw
            cy = (b[1] + b[3]) / 2 + rng.uniform(-0.4, 0.4) * ch
        else:
            cx = rng.uniform(0, s.width * scale)
            cy = rng.uniform(0, s.height * scale)
        x0, y0 = cx - cw / 2, cy - ch / 2
        # affine: original -> crop
        M = np.array([[scale, 0, -x0], [0, scale, -y0]], np.float32)
        interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        crop = cv2.warpAffine(img, M, (cw, ch), flags=interp, borderMode=cv2.BORDER_CONSTANT, borderValue=(114, 114, 114))
        boxes = np.concatenate([s.boxes, s.dontcare]) * scale - np.array([x0, y0, x0, y0], np.float32)
        cls = np.array([LightState(int(t)).detector_class() for t in s.states] + [-1] * len(s.dontcare), np.int64)
        area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        clipped = boxes.copy()
        clipped[:, [0, 2]] = clipped[:, [0, 2]].clip(0, cw)
        clipped[:, [1, 3]] = clipped[:, [1, 3]].clip(0, ch)
        carea = (clipped[:, 2] - clipped[:, 0]).clip(0) * (clipped[:, 3] - clipped[:, 1]).clip(0)
        inside = carea > 0
        cls = np.where(carea >= 0.5 * np.maximum(area, 1e-6), cls, -1)   # mostly cut off: don't-care
        boxes, cls = clipped[inside], cls[inside]
        # photometric: brightness/contrast, blur, noise
        f = crop.astype(np.float32)
        alpha = 1 + rng.uniform(-d.contrast, d.contrast)
        beta = rng.uniform(-d.brightness, d.brightness) * 255
        f = (f - 128) * alpha + 128 + beta
        if rng.random() < d.blur:
            f = cv2.GaussianBlur(f, (0, 0), rng.uniform(0.4, 1.0))
        if d.noise > 0:
            f += rng.standard_normal((ch, cw, 1), dtype=np.float32) * rng.uniform(0, d.noise)
        if rng.random() < d.flip:
            f = f[:, ::-1]
            boxes = boxes.copy()
            boxes[:, [0, 2]] = cw - boxes[:, [2, 0]]
        rgb = np.clip(f, 0, 255)[..., ::-1] * (1 / 255.0)
        image = torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32))
        target = torch.from_numpy(np.concatenate([cls[:, None].astype(np.float32), boxes], 1).reshape(-1, 5))
        return image, target


def collate(batch):
    images = torch.stack([b[0] for b in batch])
    return images, [b[1] for b in batch]
