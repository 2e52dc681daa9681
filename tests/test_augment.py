import numpy as np

from tlr.augment import camera_colour


def test_camera_colour_off_is_the_identity_and_draws_nothing():
    f = np.random.default_rng(0).uniform(0, 255, (8, 8, 3)).astype(np.float32)
    rng = np.random.default_rng(1)
    assert np.array_equal(camera_colour(f.copy(), rng), f)
    assert rng.random() == np.random.default_rng(1).random()   # the stream is where it was


def test_camera_colour_keeps_grey_grey_and_moves_red_against_blue():
    grey = np.full((4, 4, 3), 100, np.float32)
    out = camera_colour(grey.copy(), np.random.default_rng(2), gamma=0.4, saturation=0.35)
    assert np.allclose(out[..., 0], out[..., 1]) and np.allclose(out[..., 1], out[..., 2])
    for seed in range(5):
        wb = camera_colour(grey.copy(), np.random.default_rng(seed), white_balance=0.15)
        b, g, r = wb[0, 0]
        assert g == 100 and np.isclose(b * r, 100 * 100, rtol=1e-4) and b != r   # warmer or cooler, same green
