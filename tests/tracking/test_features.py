import numpy as np
import pytest

from tlr.tracking.features import (FeatureConfig, UNIFORM_LUT, bhattacharyya, compute_features, lbp_codes,
                                   parse_channels)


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
    b = compute_features(img, boxes, channels, FeatureConfig(), (12, 24), fast=True)
    for name in ("hue", "sat", "lbp", "hog"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None)
        if x is not None:
            assert np.allclose(x, y) and np.allclose(x.sum(1), 1)


def test_bhattacharyya_prefers_the_target():
    img = scene()
    feats = compute_features(img, np.array([[60, 40, 72, 70], [100, 40, 112, 70]], np.float32), ("hsv",), FeatureConfig(), (12, 24))
    rho = bhattacharyya(feats.hue, feats.hue[0])
    assert rho[0] == pytest.approx(1.0) and rho[1] < 0.9


def test_parse_channels():
    assert parse_channels("lbp+hsv") == ("hsv", "lbp")
    with pytest.raises(ValueError):
        parse_channels("hsv+sift")
