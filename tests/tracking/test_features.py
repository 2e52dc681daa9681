import numpy as np
import pytest

import cv2

from tlr.tracking.features_fast import compute_features_fast
from tlr.tracking.features import (FeatureConfig, UNIFORM_LUT, bhattacharyya, compute_features, grey_levels,
                                   lbp_codes, parse_channels, sample_bilinear, sample_nearest)


def scene(seed=0):
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    img[40:70, 60:72] = (30, 30, 30)
    img[44:52, 62:70] = (40, 40, 240)
    return img


def test_uniform_lbp_has_58_uniform_classes():
    assert len(set(UNIFORM_LUT.tolist())) == 59 and UNIFORM_LUT[0] == 0 and UNIFORM_LUT[0b01010101] == 58


def test_lbp_code_of_a_bright_centre_is_zero():
    g = np.full((1, 3, 3), 10, np.uint8)
    g[0, 1, 1] = 200
    assert lbp_codes(g)[0, 0, 0] == 0
    g[0, 1, 1] = 0
    assert lbp_codes(g)[0, 0, 0] == 255


@pytest.mark.parametrize("channels", [("hsv",), ("lbp",), ("hog",), ("hsv", "lbp", "hog")])
def test_fast_kernels_match_reference(channels):
    img = scene()
    rng = np.random.default_rng(2)
    boxes = (np.array([60, 40, 72, 70.0]) + rng.normal(0, 4, (50, 4))).astype(np.float32)
    boxes[:, 2:] = np.maximum(boxes[:, 2:], boxes[:, :2] + 2)
    boxes[0] = [-20, -20, -5, -5]  # wholly outside the frame
    a = compute_features(img, boxes, channels, FeatureConfig(), (12, 24))
    b = compute_features_fast(img, boxes, channels, FeatureConfig(), (12, 24))
    for name in ("hue", "sat", "lbp", "hog"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None)
        if x is not None:
            assert np.array_equal(x, y) and np.allclose(x.sum(1), 1)


def test_fast_kernels_match_reference_on_upsampled_tiny_lights():
    """Patches much larger than the light (bilinear rounding ties everywhere), boxes crossing
    every border, both orientations."""
    rng = np.random.default_rng(7)
    img = cv2.resize(rng.integers(0, 255, (12, 16, 3), dtype=np.uint8), (160, 120), interpolation=cv2.INTER_NEAREST)
    for patch in ((12, 24), (24, 12)):
        c = rng.uniform(-10, 170, (60, 2))
        wh = rng.uniform(1, 30, (60, 2))
        boxes = np.concatenate([c, c + wh], 1).astype(np.float32)
        a = compute_features(img, boxes, ("hsv", "lbp"), FeatureConfig(), patch)
        b = compute_features_fast(img, boxes, ("hsv", "lbp"), FeatureConfig(), patch)
        assert np.array_equal(a.hue, b.hue) and np.array_equal(a.sat, b.sat) and np.array_equal(a.lbp, b.lbp)


def test_sampling_agrees_with_opencv():
    """The written-out grey levels and samplers are OpenCV's (OpenCV 5 bit for bit; to a grey
    level, so that an OpenCV whose fixed-point arithmetic rounds otherwise still passes)."""
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (40, 50, 3), dtype=np.uint8)
    assert np.abs(grey_levels(img) - cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)).max() <= 1
    boxes = np.array([[3.3, 4.1, 15.7, 30.2], [-4, -3, 8, 9], [40, 30, 55, 47]], np.float32)
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    u = (np.arange(12, dtype=np.float32) + 0.5) / 12
    v = (np.arange(24, dtype=np.float32) + 0.5) / 24
    for box, lin, near in zip(boxes, sample_bilinear(grey.astype(np.float32), boxes, 12, 24),
                              sample_nearest(img, boxes, 12, 24)):
        mx = np.tile(box[0] + (box[2] - box[0]) * u - 0.5, (24, 1)).astype(np.float32)
        my = np.tile((box[1] + (box[3] - box[1]) * v - 0.5)[:, None], (1, 12)).astype(np.float32)
        ref = cv2.remap(grey, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        assert np.abs(lin - ref).max() <= 1
        ref = cv2.remap(img, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        assert np.mean(near == ref) > 0.99   # only exact .5 coordinates may round the other way


def test_bhattacharyya_prefers_the_target():
    img = scene()
    feats = compute_features(img, np.array([[60, 40, 72, 70], [100, 40, 112, 70]], np.float32), ("hsv",), FeatureConfig(), (12, 24))
    rho = bhattacharyya(feats.hue, feats.hue[0])
    assert rho[0] == pytest.approx(1.0) and rho[1] < 0.9


def test_parse_channels():
    assert parse_channels("lbp+hsv") == ("hsv", "lbp")
    with pytest.raises(ValueError):
        parse_channels("hsv+sift")
