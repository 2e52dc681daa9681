"""Every-frame mode's detection frames: every detect_every-th frame, or sooner on a slow source."""

import pytest

from tlr.errors import TlrError
from tlr.pipeline.config import DetectionSchedule, PipelineConfig


def frames_detected(fps: float, n: int = 30, **kw) -> list[int]:
    s = DetectionSchedule(PipelineConfig(**kw))
    return [i for i in range(n) if s.due(i, i / fps)]


def test_a_30_fps_source_is_detected_on_every_third_frame_a_10_fps_one_on_every_frame():
    assert frames_detected(30.0, 12) == [0, 3, 6, 9]
    assert frames_detected(29.97, 12) == [0, 3, 6, 9]
    assert frames_detected(10.0, 5) == [0, 1, 2, 3, 4]
    assert frames_detected(15.0, 7) == [0, 2, 4, 6]
    assert frames_detected(10.0, 7, detect_hz=0.0) == [0, 3, 6]   # detect_every alone
    assert frames_detected(60.0, 13, detect_every=6) == [0, 6, 12]


def test_a_forced_detection_restarts_the_count():
    s = DetectionSchedule(PipelineConfig())
    assert [s.due(i, i / 30, force=(i == 4)) for i in range(9)] == [True, False, False, True, True, False, False,
                                                                     True, False]
    with pytest.raises(TlrError, match="detect_hz"):
        PipelineConfig(detect_hz=-1).validate()
