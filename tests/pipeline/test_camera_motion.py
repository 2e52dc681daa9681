"""Camera motion between frames: what carries a lost or held target while nothing sees it."""

import numpy as np
import pytest

from tlr.errors import TlrError
from tlr.pipeline.camera_motion import CameraMotion, CameraMotionConfig, apply
from tlr.pipeline.config import PipelineConfig
from tlr.pipeline.recognizer import Recognizer


def street(shift: int = 0, light: bool = True, size=(240, 320)) -> np.ndarray:
    """A textured scene (blocks 16 px across: corners to follow, a picture that stays alike
    under a small pan) with a red-lit housing, the whole picture moved ``shift`` pixels to the
    left (the camera yawed right)."""
    rng = np.random.default_rng(0)
    H, W = size
    canvas = (rng.random((H // 16 + 1, (W + 400) // 16 + 1, 3)) * 120 + 60).astype(np.uint8)
    canvas = np.kron(canvas, np.ones((16, 16, 1), np.uint8))
    if light:
        canvas[100:130, 300:312] = (25, 25, 25)
        canvas[102:111, 302:310] = (40, 40, 250)
    return np.ascontiguousarray(canvas[:H, shift:shift + W])


def test_a_shift_of_the_whole_picture_is_measured():
    motion = CameraMotion()
    assert np.allclose(motion(street(0)), np.eye(2, 3))   # the first frame: nothing to compare with
    m = motion(street(7))
    assert abs(m[0, 2] + 7) < 0.5 and abs(m[1, 2]) < 0.5 and abs(m[0, 0] - 1) < 0.01
    box = apply(m, np.array([300, 100, 312, 130], np.float32))
    assert np.allclose(box, [293, 100, 305, 130], atol=0.6)


def test_a_full_size_frame_is_measured_at_its_reduced_width():
    motion = CameraMotion(CameraMotionConfig(width=320))
    motion(street(0, size=(480, 640)))
    m = motion(street(12, size=(480, 640)))   # followed at half size, reported in full-frame pixels
    assert abs(m[0, 2] + 12) < 1.0 and abs(m[1, 2]) < 1.0


def test_no_corners_or_no_motion_known_gives_the_identity():
    motion = CameraMotion()
    plain = np.full((240, 320, 3), 110, np.uint8)
    motion(plain)
    assert np.allclose(motion(plain), np.eye(2, 3))
    off = CameraMotion(CameraMotionConfig(enabled=False))
    off(street(0))
    assert np.allclose(off(street(9)), np.eye(2, 3))
    with pytest.raises(TlrError, match="camera_motion.width"):
        Recognizer(PipelineConfig(camera_motion=CameraMotionConfig(width=8)))


def _pan_and_hide(cfg: PipelineConfig):
    """A light seen for 1 s; then hidden for 1 s while the camera pans (the picture moves 4 px a
    frame, 120 px in all: almost four heights); then seen again, where the pan left it."""
    from tlr.types import Detections
    rec = Recognizer(cfg)
    ids = []
    for i in range(100):
        shift = 0 if i < 30 else min(120, 4 * (i - 29))
        hidden = 30 <= i < 60
        frame = street(shift, light=not hidden)
        rec.track(i, frame, i / 30)
        if i % 3 == 0:
            x = 300 - shift
            boxes = np.zeros((0, 4), np.float32) if hidden else np.array([[x - 1, 99, x + 13, 131]], np.float32)
            rec.apply_detection(i, Detections(boxes, score=np.full(len(boxes), 0.9),
                                              data={"class_probs": np.tile([[0.9, 0.05, 0.03, 0.02]], (len(boxes), 1))
                                                    .astype(np.float32)}), i, frame)
        ids.append({int(t) for t in rec.output(i, i / 30, frame).track_id})
    return rec, ids


def test_a_light_hidden_while_the_camera_pans_returns_with_its_old_id():
    from tlr.pipeline.config import DarkHoldConfig, RoiConfig
    cfg = PipelineConfig(seed=0, roi=RoiConfig(enabled=False), dark_hold=DarkHoldConfig(enabled=False))
    rec, ids = _pan_and_hide(cfg)
    before, after = set().union(*ids[10:25]), set().union(*ids[75:])
    assert len(before) == 1 and after == before and rec.resumed == 1
    # where it was when lost is four heights from where the pan took it: another id without the motion
    rec, ids = _pan_and_hide(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), dark_hold=DarkHoldConfig(enabled=False),
                                            camera_motion=CameraMotionConfig(enabled=False)))
    assert set().union(*ids[75:]) and set().union(*ids[75:]) != before and rec.resumed == 0
