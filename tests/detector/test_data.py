"""Training crops: rendered heads pasted in (data.paste_synth)."""

import cv2
import numpy as np

from tlr.datasets.sample import Sample
from tlr.detector.config import DataConfig, ModelConfig
from tlr.detector.data import CropDataset, paste_rendered
from tlr.types import LightState


def _empty():
    return np.zeros((0, 4), np.float32), np.zeros(0, np.int64)


def test_rendered_heads_are_boxed_inside_the_crop_at_the_asked_size():
    d = DataConfig(paste_synth=1.0, paste_synth_heights=(90.0, 110.0), paste_synth_off=0.0)
    rng = np.random.default_rng(0)
    n = 0
    for _ in range(20):
        crop = np.full((256, 256, 3), 170, np.uint8)
        boxes, cls = paste_rendered(crop, *_empty(), rng, d)
        assert len(boxes) == len(cls) >= 1
        n += len(boxes)
        for (x1, y1, x2, y2), c in zip(boxes, cls):
            assert 0 <= x1 < x2 <= 256 and 0 <= y1 < y2 <= 256
            assert 85 <= max(x2 - x1, y2 - y1) <= 115          # the long side, as asked
            assert c in (0, 1, 2)                               # lit: red, yellow, green
            inside = crop[int(y1) + 3:int(y2) - 3, int(x1) + 3:int(x2) - 3].astype(int)
            assert np.abs(inside - 170).mean() > 40              # a dark housing drawn there
    assert n > 20                                                # sometimes two


def test_dark_rendered_heads_are_labelled_off():
    d = DataConfig(paste_synth=1.0, paste_synth_off=1.0)
    rng = np.random.default_rng(1)
    for _ in range(10):
        crop = np.full((128, 128, 3), 200, np.uint8)
        _, cls = paste_rendered(crop, *_empty(), rng, d)
        assert (cls == LightState.OFF.detector_class()).all()


def test_no_head_is_pasted_over_a_labelled_light():
    d = DataConfig(paste_synth=1.0)
    crop = np.full((128, 128, 3), 120, np.uint8)
    before = crop.copy()
    boxes, cls = paste_rendered(crop, np.array([[0, 0, 128, 128]], np.float32), np.array([2]), np.random.default_rng(2), d)
    assert len(boxes) == 1 and (crop == before).all()


def test_training_items_carry_the_pasted_heads(tmp_path):
    img = np.full((200, 300, 3), 150, np.uint8)
    cv2.imwrite(str(tmp_path / "bg.png"), img)
    s = Sample(tmp_path / "bg.png", 300, 200)
    data = DataConfig(crop_width=128, crop_height=128, paste_synth=1.0, flip=0.0)
    ds = CropDataset([s], data, ModelConfig(input_width=320, input_height=192), length=8, seed=0)
    counts = [len(ds[i][1]) for i in range(8)]
    assert min(counts) >= 1
    without = CropDataset([s], DataConfig(crop_width=128, crop_height=128), ModelConfig(input_width=320, input_height=192),
                          length=8, seed=0)
    assert all(len(without[i][1]) == 0 for i in range(8))
