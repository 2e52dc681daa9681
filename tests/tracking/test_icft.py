import numpy as np
import pytest

from tlr.boxes import iou_matrix
from tlr.errors import TlrError
from tlr.synth.generator import SynthConfig, generate
from tlr.tracking.icft import ICFT, ICFTConfig
from tlr.tracking.tracker import MultiTracker


def moving_light(frames=30, step=(2.0, 0.5)):
    """A 12x30 light with a red lamp sliding over textured background."""
    rng = np.random.default_rng(0)
    bg = cv2_blur(rng.integers(60, 200, (240, 320, 3), dtype=np.uint8))
    out, boxes = [], []
    for t in range(frames):
        img = bg.copy()
        x, y = 100 + step[0] * t, 80 + step[1] * t
        xi, yi = int(round(x)), int(round(y))
        img[yi:yi + 30, xi:xi + 12] = (25, 25, 25)
        img[yi + 2:yi + 10, xi + 2:xi + 10] = (30, 30, 235)
        out.append(img)
        boxes.append([xi, yi, xi + 12, yi + 30])
    return out, np.asarray(boxes, np.float32)


def cv2_blur(img):
    import cv2
    return cv2.GaussianBlur(img, (0, 0), 2)


@pytest.mark.parametrize("fast", [True, False])
def test_follows_a_moving_light(fast):
    frames, boxes = moving_light()
    f = ICFT(frames[0], boxes[0], config=ICFTConfig(fast=fast), rng=np.random.default_rng(0))
    ious = [iou_matrix(f.update(fr)[0][None], b[None])[0, 0] for fr, b in zip(frames[1:], boxes[1:])]
    assert np.mean(ious) > 0.6 and ious[-1] > 0.5


@pytest.mark.parametrize("channels", [("hsv", "lbp"), ("hsv",), ("lbp",)])
def test_compiled_step_is_the_numpy_step(channels):
    """Same draws, same arithmetic: the compiled filter follows the numpy reference (to the last
    bits of a sum's rounding), through a correction and up to the frame's edge."""
    frames, boxes = moving_light(12, step=(-9.0, 0.5))   # leaves the frame on the left
    cfgs = [ICFTConfig(channels=channels, fast=fast, n_particles=45) for fast in (True, False)]
    a, b = (ICFT(frames[0], boxes[0], config=c, rng=np.random.default_rng(4)) for c in cfgs)
    for t, fr in enumerate(frames[1:], 1):
        (ba, ca), (bb, cb) = a.update(fr), b.update(fr)
        assert np.allclose(ba, bb, rtol=0, atol=1e-4) and ca == pytest.approx(cb, abs=1e-9) and a.lost == b.lost
        assert np.allclose(a.s1, b.s1, rtol=1e-9, atol=1e-9) and np.allclose(a.s2, b.s2, rtol=1e-9, atol=1e-9)
        if t == 4:
            for f in (a, b):
                f.correct(fr, boxes[t] + 1)


def test_deterministic_for_a_seed():
    frames, boxes = moving_light(10)
    a = ICFT(frames[0], boxes[0], rng=np.random.default_rng(5))
    b = ICFT(frames[0], boxes[0], rng=np.random.default_rng(5))
    for fr in frames[1:]:
        assert np.array_equal(a.update(fr)[0], b.update(fr)[0])


@pytest.mark.parametrize("box, message", [([10, 10, 10, 30], "empty"), ([400, 10, 420, 30], "outside"),
                                          ([10, 10, 11, 12], "too small"), ([0, 0, np.nan, 3], "finite")])
def test_bad_initial_boxes(box, message):
    frames, _ = moving_light(2)
    with pytest.raises(TlrError, match=message):
        ICFT(frames[0], np.array(box, float), rng=np.random.default_rng(0))


def test_box_at_the_border_and_tiny_box_do_not_crash():
    frames, _ = moving_light(5)
    f = ICFT(frames[0], np.array([-5, -8, 6, 10.0]), rng=np.random.default_rng(0))  # half outside
    g = ICFT(frames[0], np.array([100, 80, 102, 84.0]), rng=np.random.default_rng(0))  # 4 px tall
    for fr in frames[1:]:
        for t in (f, g):
            box, conf = t.update(fr)
            assert np.all(np.isfinite(box)) and 0 <= conf <= 1


def test_grey_frames_and_size_change():
    frames, boxes = moving_light(3)
    grey = [fr[..., 1].copy() for fr in frames]
    f = ICFT(grey[0], boxes[0], config=ICFTConfig(channels=("lbp",)), rng=np.random.default_rng(0))
    f.update(grey[1])
    with pytest.raises(TlrError, match="frame size changed"):
        f.update(grey[2][:100])
    with pytest.raises(TlrError, match="BGR uint8"):
        f.update(frames[2].astype(np.float32))


def test_correct_recentres_and_keeps_particles_in_step():
    frames, boxes = moving_light(5)
    f = ICFT(frames[0], boxes[0], rng=np.random.default_rng(0))
    f.update(frames[1])
    f.correct(frames[2], boxes[2])
    assert np.allclose(f.box, boxes[2], atol=0.5)
    assert f.s1.shape == f.s2.shape == (f.cfg.n_particles, 5)


def test_correct_can_leave_the_template_alone():
    """A correction blends the template towards the new box's appearance unless told not to
    (windows re-centre a target every frame; renewing the template there costs and gains nothing)."""
    frames, boxes = moving_light(3)
    green = frames[2].copy()
    x1, y1, x2, y2 = (int(v) for v in boxes[2])
    green[y1:y2, x1:x2] = (40, 220, 40)
    for update, changed in ((False, False), (True, True)):
        f = ICFT(frames[0], boxes[0], rng=np.random.default_rng(0))
        before = f.template.hue.copy()
        f.correct(green, boxes[2], update_template=update)
        assert np.allclose(f.box, boxes[2], atol=0.5)
        assert (not np.allclose(f.template.hue, before)) == changed


def test_multitracker_ids_are_stable_and_never_reused():
    frames, boxes = moving_light(6)
    mt = MultiTracker(seed=0)
    a = mt.add(frames[0], boxes[0])
    b = mt.add(frames[0], boxes[0] + np.array([150, 50, 150, 50]))
    d = mt.update(frames[1])
    assert d.track_id.tolist() == [a, b] and len(d) == 2
    mt.remove(a)
    c = mt.add(frames[1], boxes[1])
    assert c not in (a, b)
    assert mt.update(frames[2]).track_id.tolist() == [b, c]
    with pytest.raises(TlrError):
        mt.correct(a, frames[2], boxes[2])


def test_tracks_a_synthetic_light():
    gen = list(generate(SynthConfig(width=640, height=360, frames=20, seed=3, vibration_deg=0.05)))
    hs = [b[3] - b[1] for b in gen[0][2]]
    j = int(np.argmax(hs))
    tid = gen[0][4][j]
    f = ICFT(gen[0][1], np.array(gen[0][2][j]), rng=np.random.default_rng(0))
    ious = []
    for g in gen[1:]:
        box, _ = f.update(g[1])
        if tid in g[4]:
            ious.append(iou_matrix(box[None], np.array(g[2][g[4].index(tid)])[None])[0, 0])
    assert np.mean(ious) > 0.4
