"""The tracking thread's logic on hand-made frames: a late detection (computed on an older frame)
must start its target from the pixels it was found on, then catch up with the light."""

import numpy as np
import pytest

from tlr.config import load_config
from tlr.errors import TlrError
from tlr.pipeline.config import DarkHoldConfig, LostConfig, PipelineConfig, RoiConfig
from tlr.pipeline.recognizer import Recognizer
from tlr.types import Detections, LightState


def frame_with_light(x: int) -> np.ndarray:
    """A grey street with one dark housing whose top lamp is lit red, at column ``x``."""
    f = np.full((240, 320, 3), 110, np.uint8)
    f[100:130, x:x + 12] = (25, 25, 25)
    f[102:111, x + 2:x + 10] = (40, 40, 250)
    return f


def det(x: int, probs=(0.9, 0.05, 0.03, 0.02)) -> Detections:
    box = np.array([[x - 1, 99, x + 13, 131]], np.float32)
    return Detections(box, score=np.array([0.9]), data={"class_probs": np.array([probs], np.float32)})


def dets_for(xs, probs=(0.9, 0.05, 0.03, 0.02)) -> Detections:
    """``det`` for several heads at once, at columns ``xs``."""
    boxes = np.array([[x - 1, 99, x + 13, 131] for x in xs], np.float32).reshape(-1, 4)
    return Detections(boxes, score=np.full(len(xs), 0.9), data={"class_probs": np.tile(
        np.array([probs], np.float32), (len(xs), 1))})


def two_heads(xa: int, xb: int) -> np.ndarray:
    """Two heads like ``frame_with_light``'s, at columns ``xa`` and ``xb``."""
    f = np.full((240, 320, 3), 110, np.uint8)
    for x in (xa, xb):
        f[100:130, x:x + 12] = (25, 25, 25)
        f[102:111, x + 2:x + 10] = (40, 40, 250)
    return f


EMPTY = Detections(np.zeros((0, 4), np.float32), data={"class_probs": np.zeros((0, 4), np.float32)})


def test_late_detection_catches_up_with_the_light():
    """Over ten seeds (the particle filter is random): never left where the detection was, and
    within 4 px of the light in the median."""
    xs = [100 + 4 * i for i in range(12)]    # 4 px a frame to the right
    frames = [frame_with_light(x) for x in xs]
    worst = []
    for seed in range(10):
        rec = Recognizer(PipelineConfig(seed=seed))
        for i in range(7):
            rec.track(i, frames[i])
            if i == 1:  # the first sighting: a candidate
                rec.apply_detection(0, det(xs[0]), 1, frames[1], frames[0])
        # the confirming detection, computed on frame 3, arrives when the tracker is at frame 6
        rec.apply_detection(3, det(xs[3]), 6, frames[6], frames[3])
        errors = []
        for i in range(6, 12):
            if i > 6:
                rec.track(i, frames[i])
            out = rec.output(i, i / 30, frames[i])
            assert len(out) == 1
            errors.append(abs((out.xyxy[0, 0] + out.xyxy[0, 2]) / 2 - (xs[i] + 6)))
        assert out.state[0] == LightState.RED
        worst.append(max(errors))
    # left behind at the detection's place would be 12 px (3 frames of motion) or more
    assert max(worst) < 10 and np.median(worst) < 4, np.round(worst, 1)


class FakeWindows:
    """Stands in for DetectorRuntime.detect_rois: finds the light wherever it is in ``frame``."""

    def __init__(self, where, probs=(0.9, 0.05, 0.03, 0.02)):
        self.where, self.calls, self.probs = where, [], probs

    def __call__(self, frame, boxes, **kw):
        self.calls.append(len(boxes))
        self.kwargs = kw
        x = self.where()
        return [det(x, self.probs) for _ in boxes]


def test_windows_refine_targets_between_detections():
    xs = [100 + 5 * i for i in range(8)]
    frames = [frame_with_light(x) for x in xs]
    now = [0]
    windows = FakeWindows(lambda: xs[now[0]])
    rec = Recognizer(PipelineConfig(seed=0), roi_detector=windows)
    for i in range(8):
        now[0] = i
        rec.track(i, frames[i])
        if i in (0, 1):  # two detections: the light enters tracking on frame 1
            rec.apply_detection(i, det(xs[i]), i, frames[i])
        rec.refine(i, frames[i])
        out = rec.output(i, i / 30, frames[i])
        if i >= 1:
            assert len(out) == 1
            assert abs((out.xyxy[0, 0] + out.xyxy[0, 2]) / 2 - (xs[i] + 6)) < 1.0
    # no window on frames 0 (nothing tracked) and 1 (just detected); one target on each later frame
    assert windows.calls == [1] * 6
    assert windows.kwargs["verify"] is True   # roi.verify (default): the verifier's look in the windows too


def test_roi_verify_off_leaves_the_windows_to_the_detectors_own_score():
    windows = FakeWindows(lambda: 100)
    rec = Recognizer(load_config(None, PipelineConfig, ["seed=0", "roi.verify=false"]), roi_detector=windows)
    frame = frame_with_light(100)
    for i in range(3):
        rec.track(i, frame)
        if i < 2:
            rec.apply_detection(i, det(100), i, frame)
        rec.refine(i, frame)
    assert windows.calls and "verify" not in windows.kwargs


def test_a_window_budget_goes_to_the_targets_corrected_longest_ago():
    """Behind in live mode, the tracker runs only ``budget`` windows: on the targets that no
    detection or window corrected for longest, so every target gets its turn."""
    xs = (60, 140, 220)
    frame = np.full((240, 320, 3), 110, np.uint8)
    for x in xs:
        frame[100:130, x:x + 12] = (25, 25, 25)
        frame[102:111, x + 2:x + 10] = (40, 40, 250)
    three = Detections(np.array([[x - 1, 99, x + 13, 131] for x in xs], np.float32), score=np.array([0.9, 0.8, 0.7]),
                       data={"class_probs": np.array([[0.9, 0.05, 0.03, 0.02]] * 3, np.float32)})
    seen = []

    def windows(frame, boxes, **kw):
        seen.append(sorted(int(round((b[0] + b[2]) / 2)) for b in boxes))
        return [Detections(b[None], score=np.array([0.9])) for b in boxes]

    rec = Recognizer(PipelineConfig(seed=0), roi_detector=windows)
    for i in range(2):   # all three confirmed on frame 1
        rec.track(i, frame)
        rec.apply_detection(i, three, i, frame)
    for i in range(2, 5):
        rec.track(i, frame)
        rec.refine(i, frame, budget=1)
    # one window a frame, and in three frames each target had its turn
    assert np.allclose(sorted(c for (c,) in seen), [x + 6 for x in xs], atol=2)
    rec.track(5, frame)
    rec.refine(5, frame, budget=0)
    assert len(seen) == 3   # no budget, no windows


def test_only_a_confident_window_class_renews_the_targets_class():
    """Windows renew a target's class probabilities only when their class is clear (the
    classifier is unsure on a flashing lamp's dark phase, and such views must not replace it)."""
    frames = [frame_with_light(100) for _ in range(4)]
    for probs, renewed in (((0.02, 0.95, 0.02, 0.01), True), ((0.3, 0.6, 0.05, 0.05), False)):
        rec = Recognizer(PipelineConfig(seed=0), roi_detector=FakeWindows(lambda: 100, probs))
        for i in range(4):
            rec.track(i, frames[i])
            if i in (0, 1):
                rec.apply_detection(i, det(100), i, frames[i])
            rec.refine(i, frames[i])
        (tid,) = rec.tracker.ids
        assert np.allclose(rec.targets[tid].det_probs, probs if renewed else (0.9, 0.05, 0.03, 0.02))


def test_a_window_on_a_later_frame_confirms_a_candidate_in_live_mode():
    """Live mode: a light seen by one detection enters tracking as soon as a window finds it
    again on a later frame; every-frame mode (by default) waits for the next detection."""
    xs = [100 + 3 * i for i in range(4)]
    frames = [frame_with_light(x) for x in xs]
    now = [0]
    for live, tracked_on_frame_1 in ((True, True), (False, False)):
        rec = Recognizer(PipelineConfig(seed=0), roi_detector=FakeWindows(lambda: xs[now[0]]), live=live)
        for i in range(2):
            now[0] = i
            rec.track(i, frames[i])
            if i == 0:
                rec.apply_detection(0, det(xs[0]), 0, frames[0])
            rec.refine(i, frames[i])   # frame 0: the candidate's own frame confirms nothing
            out = rec.output(i, i / 30, frames[i])
            if i == 0:
                assert len(out) == 0
        assert (len(out) == 1) == tracked_on_frame_1
        if tracked_on_frame_1:   # the target starts on the window's box, on the light now
            assert abs((out.xyxy[0, 0] + out.xyxy[0, 2]) / 2 - (xs[1] + 6)) < 1.0


def test_two_targets_on_one_light_are_merged():
    """Two boxes on one light enter tracking as two targets (the buffer matches one to one); the
    output keeps one of them, unless merging is switched off."""
    frames = [frame_with_light(100) for _ in range(3)]
    twice = Detections(np.array([[99, 99, 113, 131], [100, 100, 113, 130]], np.float32), score=np.array([0.9, 0.8]),
                       data={"class_probs": np.array([[0.9, 0.05, 0.03, 0.02]] * 2, np.float32)})
    for iou, expected in ((0.5, 1), (0.0, 2)):
        rec = Recognizer(PipelineConfig(seed=0, duplicate_iou=iou, roi=RoiConfig(enabled=False)))
        for i in range(3):
            rec.track(i, frames[i])
            if i < 2:
                rec.apply_detection(i, twice, i, frames[i])
            out = rec.output(i, i / 30, frames[i])
        assert len(out) == expected and len(rec.tracker) == expected


def test_late_correction_moved_out_of_the_frame_is_skipped():
    """A detection near the border, moved by the target's motion since its frame, can leave the
    frame entirely: it must correct nothing (and raise nothing)."""
    frames = [frame_with_light(2) for _ in range(6)]
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    for i in range(2):
        rec.track(i, frames[i])
        rec.apply_detection(i, det(2), i, frames[i])
    assert len(rec.tracker) == 1
    for i in range(2, 6):
        rec.track(i, frames[i])
    (tid,) = rec.tracker.ids
    rec.history[3][tid] = det(2).xyxy[0]                                  # where the detection saw it
    rec.history[5][tid] = det(2).xyxy[0] - np.array([60, 0, 60, 0], np.float32)  # "moved" 60 px left since
    rec.apply_detection(3, det(2), 5, frames[5], frames[3])
    assert rec.tracker.ids == [tid]


def test_a_scene_cut_ends_every_target_and_ignores_detections_from_before_it():
    """A video that jumps to another place: the target of the old scene must not be carried onto
    the new one, and a late detection computed before the cut must not bring it back."""
    rng = np.random.default_rng(0)
    street = frame_with_light(100)
    street[150:] = rng.integers(20, 240, (9, 32, 1), dtype=np.uint8).repeat(10, 0).repeat(10, 1)   # a road
    elsewhere = np.ascontiguousarray(street[::-1, ::-1])                    # another place, no light where it was
    for enabled, expected in ((True, 0), (False, 1)):
        from tlr.pipeline.scene_cut import SceneCutConfig
        rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), scene_cut=SceneCutConfig(enabled=enabled)))
        for i in range(2):
            rec.track(i, street)
            rec.apply_detection(i, det(100), i, street)
        assert len(rec.output(1, 1 / 30, street)) == 1
        rec.track(2, elsewhere)
        rec.apply_detection(1, det(100), 2, elsewhere, street)   # late, from the old scene
        assert len(rec.output(2, 2 / 30, elsewhere)) == expected
        assert rec.scene_cuts == (1 if enabled else 0)


def test_an_ended_target_leaves_nothing_behind():
    """The per-target state (state filter, detector and classifier readings, age, last
    correction) forgets a target that ends: over a long run nothing may grow with the ids seen
    (the lost-target memory has its own bound: test_the_lost_memory_is_bounded)."""
    classifier = lambda frame, boxes: np.tile(np.array([[0.9, 0.05, 0.03, 0.02]], np.float32), (len(boxes), 1))
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)), classifier=classifier)
    f, empty = frame_with_light(100), Detections(np.zeros((0, 4), np.float32), data={"class_probs": np.zeros((0, 4))})
    for i in range(3):
        rec.track(i, f)
        rec.apply_detection(i, det(100), i, f)
        rec.output(i, i / 30, f)
    assert len(rec.targets) == 1 and rec.targets[rec.tracker.ids[0]].clf_probs is not None
    for i in range(3, 9):   # the detector stops seeing it: max_misses later it ends
        rec.track(i, f)
        rec.apply_detection(i, empty, i, f)
        rec.output(i, i / 30, f)
    assert len(rec.tracker) == 0 and len(rec.targets) == 0


def test_scene_cut_detector_ignores_exposure_changes_and_small_moving_lights():
    from tlr.pipeline.scene_cut import SceneCutDetector
    rng = np.random.default_rng(1)
    day = rng.integers(0, 255, (18, 32), dtype=np.uint8).repeat(20, 0).repeat(20, 1)
    day = np.dstack([day] * 3)
    cut = SceneCutDetector()
    assert cut(day) == (False, False)                        # the first frame starts nothing
    assert cut((day * 0.4).astype(np.uint8)) == (False, False)   # a tunnel: darker, same place
    assert cut(np.ascontiguousarray(day[::-1])) == (True, True)  # another place
    night = np.zeros((360, 640, 3), np.uint8)
    cut = SceneCutDetector()
    for x in range(0, 300, 30):                              # one headlight crossing the dark
        night[:] = 0
        night[200:220, x:x + 20] = 255
        assert cut(night) == (False, False)
    assert cut(night[..., 0]) == (False, False)              # grey-scale frames work too


def test_jumps_are_frames_too_far_apart_or_too_different_to_track():
    from tlr.pipeline.scene_cut import SceneCutDetector
    rng = np.random.default_rng(2)
    base = rng.integers(0, 255, (18, 32), dtype=np.uint8).repeat(20, 0).repeat(20, 1).astype(np.float32)
    frame = lambda a: np.dstack([a.clip(0, 255).astype(np.uint8)] * 3)
    det = SceneCutDetector()
    det(frame(base), 0.0)
    assert det(frame(base + rng.normal(0, 3, base.shape)), 1 / 30) == (False, False)   # the next video frame
    assert det(frame(base), 2.0) == (False, True)                                    # the same view 2 s later
    moved = np.roll(base, 60, axis=1) * 0.4 + base * 0.6                              # much of the view moved
    assert det(frame(moved), 2.0 + 1 / 30) == (False, True)


def test_a_window_recentres_a_tiny_target_that_drifted_but_not_onto_a_neighbour():
    """A 4x8 px light: a window box 3 px beside the target overlaps it at IoU 0.14 only, yet it is
    the same light (centres 3 px = 0.4 heights apart) and must re-centre the target; a light
    two heights away is another light and must not."""
    f = np.full((240, 320, 3), 110, np.uint8)
    f[100:108, 150:154] = (25, 25, 25)
    f[100:103, 150:154] = (40, 40, 250)
    tiny = Detections(np.array([[150, 100, 154, 108]], np.float32), score=np.array([0.9]),
                      data={"class_probs": np.array([[0.9, 0.05, 0.03, 0.02]], np.float32)})
    for dx, moved in ((3, True), (16, False)):
        window = Detections(np.array([[150 + dx, 100, 154 + dx, 108]], np.float32), score=np.array([0.9]),
                            data={"class_probs": np.array([[0.9, 0.05, 0.03, 0.02]], np.float32)})
        rec = Recognizer(PipelineConfig(seed=0), roi_detector=lambda frame, boxes, **kw: [window for _ in boxes])
        for i in range(2):
            rec.track(i, f)
            rec.apply_detection(i, tiny, i, f)
        rec.track(2, f)
        before = rec.tracker.boxes().xyxy[0].copy()
        rec.refine(2, f)
        after = rec.tracker.boxes().xyxy[0]
        assert np.allclose(after, window.xyxy[0], atol=0.5) == moved, (dx, before, after)
        if not moved:
            assert np.allclose(after, before)


@pytest.mark.parametrize("roi, message", [(RoiConfig(zoom=0.5), "roi.zoom"), (RoiConfig(max_windows_behind=-1), "max_windows_behind")])
def test_invalid_window_options_are_refused_up_front(roi, message):
    with pytest.raises(TlrError, match=message):
        Recognizer(PipelineConfig(roi=roi))


def test_the_state_classifier_reads_every_seen_light_on_every_frame():
    """The detector's classes say red (weakly); a classifier that reads each frame's crop as green
    outvotes them (hue, which would read this red lamp, is left out), and it gets one batch of
    every seen target per output frame."""
    from tlr.recognition.colour import ColourConfig

    calls = []

    def classifier(frame, boxes):
        calls.append(len(boxes))
        return np.tile(np.array([[0.005, 0.005, 0.985, 0.005]], np.float32), (len(boxes), 1))

    f = frame_with_light(100)
    weak = (0.4, 0.2, 0.3, 0.1)
    states = {}
    for clf in (None, classifier):
        rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), colour=ColourConfig(hue_weight=0.0)),
                         classifier=clf)
        for i in range(6):
            rec.track(i, f)
            rec.apply_detection(i, det(100, weak), i, f)
            out = rec.output(i, i / 30, f)
        states[clf is None] = LightState(int(out.state[0]))
    assert states[True] == LightState.RED and states[False] == LightState.GREEN
    assert calls and set(calls) == {1}


class _RedAmberClassifier:
    """A five-class classifier's reading: red, with the amber lamp's share ``share``."""

    def __init__(self, share):
        self.share = share

    def read(self, frame, boxes):
        n = len(boxes)
        return np.tile(np.array([[0.97, 0.01, 0.01, 0.01]], np.float32), (n, 1)), np.full(n, self.share, np.float32)

    def __call__(self, frame, boxes):
        return self.read(frame, boxes)[0]


@pytest.mark.parametrize("share, expected", [(0.9, LightState.RED_YELLOW), (0.05, LightState.RED)])
def test_red_and_amber_together_is_reported_red_yellow(share, expected):
    """Tracked and in the detector-only baseline alike: a red whose classifier sees the amber lamp
    lit beside it is RED_YELLOW, a red alone stays RED."""
    from tlr.pipeline.recognizer import detector_only_output

    f = frame_with_light(100)
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)), classifier=_RedAmberClassifier(share))
    for i in range(6):
        rec.track(i, f)
        rec.apply_detection(i, det(100, (0.9, 0.05, 0.03, 0.02)), i, f)
        out = rec.output(i, i / 30, f)
    assert LightState(int(out.state[0])) is expected
    base = detector_only_output(det(100, (0.9, 0.05, 0.03, 0.02)), f, PipelineConfig(), _RedAmberClassifier(share))
    assert LightState(int(base.state[0])) is expected


def test_classifier_every_second_frame_halves_its_calls_and_keeps_its_reading():
    from tlr.pipeline.config import ClassifierRunConfig

    seen_on = []

    def classifier(frame, boxes):
        seen_on.append(len(boxes))
        return np.tile(np.array([[0.005, 0.005, 0.985, 0.005]], np.float32), (len(boxes), 1))

    from tlr.recognition.colour import ColourConfig

    f = frame_with_light(100)
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), classifier=ClassifierRunConfig(every=2),
                                    colour=ColourConfig(hue_weight=0.0)), classifier=classifier)
    outs = []
    for i in range(11):
        rec.track(i, f)
        rec.apply_detection(i, det(100, (0.4, 0.2, 0.3, 0.1)), i, f)
        outs.append(rec.output(i, i / 30, f))
    # the target exists from frame 1: read then (its first frame) and on every 2nd frame after
    assert 4 <= len(seen_on) <= 6, seen_on
    assert LightState(int(outs[-1].state[0])) == LightState.GREEN
    with pytest.raises(TlrError, match="classifier.every"):
        Recognizer(PipelineConfig(classifier=ClassifierRunConfig(every=0)))


def _run(rec: Recognizer, frames, dets_at, every: int = 3):
    """Every-frame schedule by hand: detections (``dets_at(i)``) on every ``every``-th frame."""
    outs = []
    for i, f in enumerate(frames):
        rec.track(i, f, i / 30)
        if i % every == 0:
            rec.apply_detection(i, dets_at(i), i, f)
        outs.append(rec.output(i, i / 30, f))
    return outs


def test_a_light_hidden_for_a_second_returns_with_its_old_id():
    frames = [frame_with_light(150)] * 120
    empty = Detections(np.zeros((0, 4), np.float32), data={"class_probs": np.zeros((0, 4), np.float32)})
    hidden = range(30, 60)                               # 1 s without a detection: the buffer ends it
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    outs = _run(rec, frames, lambda i: empty if i in hidden else det(150))
    before = {int(t) for o in outs[10:25] for t in o.track_id}
    gone = [len(o) for o in outs[45:60]]
    after = {int(t) for o in outs[70:] for t in o.track_id}
    assert len(before) == 1 and 0 in gone and after == before and rec.resumed == 1
    # without the lost memory the light comes back as another id
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), lost=LostConfig(enabled=False)))
    outs = _run(rec, frames, lambda i: empty if i in hidden else det(150))
    assert {int(t) for o in outs[70:] for t in o.track_id} != before


def test_a_lost_light_resumes_on_its_first_detection_and_a_new_one_waits_for_two():
    """A lost light seen again where it was resumes its id on that very detection
    (``lost.resume_hits`` 1); a light elsewhere still needs ``buffer.confirm_hits`` detections."""
    frames = [frame_with_light(150)] * 90
    hidden = range(30, 60)
    for resume, first_seen in ((1, 60), (2, 63)):
        rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), lost=LostConfig(resume_hits=resume)))
        outs = _run(rec, frames, lambda i: EMPTY if i in hidden else det(150))
        before = {int(t) for o in outs[10:25] for t in o.track_id}
        back = next(i for i in range(45, 90) if len(outs[i]))
        assert back == first_seen and {int(t) for t in outs[back].track_id} == before, (resume, back)
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    outs = _run(rec, [frame_with_light(60)] * 30 + [frame_with_light(240)] * 30,
                lambda i: det(60) if i < 30 else det(240))
    assert next(i for i in range(30, 60) if any(o > 150 for o in outs[i].xyxy[:, 0])) == 33


def test_a_light_elsewhere_does_not_take_a_lost_lights_id():
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    frames = [frame_with_light(60)] * 30 + [frame_with_light(240)] * 40
    outs = _run(rec, frames, lambda i: det(60) if i < 30 else det(240))
    first = {int(t) for o in outs[10:25] for t in o.track_id}
    later = {int(t) for o in outs[50:] for t in o.track_id}
    assert first and later and not first & later and rec.resumed == 0


def test_the_lost_memory_is_bounded():
    """Many short-lived lights over a long run: the memory never holds more than max_targets, and
    nothing older than max_age_s."""
    rng = np.random.default_rng(3)
    cfg = PipelineConfig(seed=0, roi=RoiConfig(enabled=False), lost=LostConfig(max_targets=8, max_age_s=1.0))
    rec = Recognizer(cfg)
    xs = rng.integers(20, 290, 60)
    frames = [frame_with_light(int(x)) for x in xs for _ in range(9)]   # each light 9 frames, then the next
    sizes = []

    def dets_at(i):
        sizes.append(len(rec.lost))
        return det(int(xs[i // 9]))

    outs = _run(rec, frames, dets_at, every=3)
    assert len(outs) == len(frames) and max(sizes) <= 8 and len(rec.lost) <= 8
    assert all(rec._t - lost.t <= 1.0 for lost in rec.lost.values())


def test_two_heads_side_by_side_keep_their_ids_through_a_shared_dark_phase():
    """Two heads 2.5 heights apart go dark together for 0.7 s (no detections) and light again:
    each resumes its own id (the nearest lost target), not the other's."""
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    frames = [two_heads(120, 195)] * 90
    outs = _run(rec, frames, lambda i: EMPTY if 30 <= i < 51 else dets_for([120, 195]))
    def ids_by_side(o):
        return {("left" if b[0] < 160 else "right"): int(t) for b, t in zip(o.xyxy, o.track_id)}
    before, after = ids_by_side(outs[20]), ids_by_side(outs[80])
    assert set(before) == {"left", "right"} and before == after and rec.resumed == 2


def test_a_detection_off_the_lost_lights_place_waits_for_two_to_resume_it():
    """Found again 0.8 heights from where it was lost (``lost.resume_distance`` 0.5): not at once,
    but on the second detection, and then with its old id."""
    frames = [frame_with_light(150)] * 30 + [frame_with_light(176)] * 60
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    outs = _run(rec, frames, lambda i: EMPTY if 30 <= i < 60 else det(150 if i < 30 else 176))
    before = {int(t) for o in outs[10:25] for t in o.track_id}
    back = next(i for i in range(45, 90) if len(outs[i]))
    assert back == 63 and {int(t) for t in outs[back].track_id} == before


def test_beside_a_live_head_a_lost_one_waits_for_two_detections_to_resume():
    """The right head of two is hidden for 1 s while the left one stays seen: one detection beside
    a live head does not say which head it is, so the right one resumes its own id only after
    ``buffer.confirm_hits`` detections; the left one keeps its id throughout."""
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    frames = [two_heads(120, 195)] * 90
    outs = _run(rec, frames, lambda i: dets_for([120]) if 30 <= i < 60 else dets_for([120, 195]))
    right = lambda o: [int(t) for b, t in zip(o.xyxy, o.track_id) if b[0] > 160]
    left = {int(t) for o in outs[5:] for b, t in zip(o.xyxy, o.track_id) if b[0] < 160}
    back = next(i for i in range(45, 90) if right(outs[i]))
    assert back == 63 and right(outs[80]) == right(outs[20]) and len(left) == 1


def dark_head(x: int) -> np.ndarray:
    """The head of ``frame_with_light`` with its lamp dark."""
    f = np.full((240, 320, 3), 110, np.uint8)
    f[100:130, x:x + 12] = (25, 25, 25)
    f[102:111, x + 2:x + 10] = (45, 45, 50)
    return f


def test_a_head_whose_lamps_go_dark_stays_a_target_reported_off():
    """Lit red for 1 s, dark for 1.6 s (no detection finds the dark head), red again: one id all
    along, present in every dark frame and reported OFF there once the state filter has switched;
    without the dark hold the light is absent from the gap."""
    frames = [frame_with_light(150)] * 30 + [dark_head(150)] * 48 + [frame_with_light(150)] * 30
    dets_at = lambda i: det(150) if i < 30 or i >= 78 else EMPTY   # noqa: E731
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    outs = _run(rec, frames, dets_at)
    ids = {int(t) for o in outs[5:] for t in o.track_id}
    assert len(ids) == 1, ids
    assert all(len(o) == 1 for o in outs[5:])                       # never missing, never doubled
    dark = [o.states[0] for o in outs[30:78]]
    assert dark[-30:] == [LightState.OFF] * 30, dark                # the dark head is an observation: OFF
    assert outs[-1].states == [LightState.RED]
    assert abs(float(outs[60].xyxy[0][0]) - 149) <= 2               # held where the head is

    off = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), dark_hold=DarkHoldConfig(enabled=False)))
    outs = _run(off, frames, dets_at)
    assert any(len(o) == 0 for o in outs[30:78])


def test_a_relit_held_head_stays_put_when_its_dark_look_fits_elsewhere(monkeypatch):
    """Held dark, the head lights again before a detection finds it. Its dark look then matches
    worse where it is, and on flashing seed 31 it matched best on a dark head beside it: the hold
    slid there, and the head's own detections, too far from the hold to correct it, started a new
    id. Here the look is made to match best 0.6 heights to the right of the head on the relit
    frames (a dark neighbour there): the hold must stay on the head (``dark_hold.relit_shift``) and
    the light keep one id."""
    import tlr.pipeline.recognizer as recognizer

    match = recognizer._match_look

    def beside(frame, box, look, min_correlation):
        if frame[105, 155, 2] > 200:   # the lamp is lit: the look fits best on the neighbour
            h = float(box[3] - box[1])
            return np.array([149 + 0.6 * h, box[1], 149 + 0.6 * h + box[2] - box[0], box[3]], np.float32)
        return match(frame, box, look, min_correlation)

    monkeypatch.setattr(recognizer, "_match_look", beside)
    frames = [frame_with_light(150)] * 30 + [dark_head(150)] * 30 + [frame_with_light(150)] * 30
    dets_at = lambda i: EMPTY if 30 <= i < 69 else det(150)   # noqa: E731  (found again 9 frames after relit)
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    outs = _run(rec, frames, dets_at)
    assert all(len(o) == 1 for o in outs[5:])
    assert max(abs(float(o.xyxy[0][0]) - 149) for o in outs[60:69]) <= 2, [o.xyxy[0][0] for o in outs[58:72]]
    assert len({int(t) for o in outs[5:] for t in o.track_id}) == 1


def test_a_dark_hold_is_bounded_and_needs_the_head():
    """Dark for 4 s: held at most dark_hold.max_s (2 s) after the buffer would have ended it, then
    gone; and a lit head replaced by a plain surface is not held at all."""
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    frames = [frame_with_light(150)] * 30 + [dark_head(150)] * 120
    outs = _run(rec, frames, lambda i: det(150) if i < 30 else EMPTY)
    present = [k for k in range(30, 150) if len(outs[k])]
    assert present and max(present) <= 30 + 9 + 61 and len(outs[-1]) == 0   # misses (<= 9 frames) + 2 s
    assert max(present) >= 30 + 60                                          # ... and held >= 1.5 s + misses

    plain = np.full((240, 320, 3), 110, np.uint8)
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False)))
    outs = _run(rec, [frame_with_light(150)] * 30 + [plain] * 40, lambda i: det(150) if i < 30 else EMPTY)
    assert all(len(o) == 0 for o in outs[45:])



def test_a_light_followed_under_min_age_is_not_held():
    """Lit for 0.6 s (a false detection's track on a blob that fades is short-lived), then dark:
    not held (dark_hold.min_age_s, 1 s); lit for 1 s as in the test above: held."""
    frames = [frame_with_light(150)] * 18 + [dark_head(150)] * 40
    rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), dark_hold=DarkHoldConfig(min_hits=3)))
    outs = _run(rec, frames, lambda i: det(150) if i < 18 else EMPTY)
    assert all(len(o) == 0 for o in outs[35:])
    young = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False),
                                      dark_hold=DarkHoldConfig(min_hits=3, min_age_s=0.5)))
    outs = _run(young, frames, lambda i: det(150) if i < 18 else EMPTY)
    assert all(len(o) == 1 for o in outs[35:])


def test_a_neighbour_lit_first_does_not_take_a_lost_light_that_is_still_there():
    """A light's track ends while its head stays in view (no detection finds it: a dark phase); a
    head lit 1.25 heights beside it is another light (``lost.still_there``), not the lost one moved:
    it gets an id of its own. With the lost light's head gone from the picture, the same detections
    resume the lost id; with the rule off, the neighbour takes it."""
    def ids_on_the_second(later, still_there=0.8):
        rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(enabled=False), lost=LostConfig(still_there=still_there),
                                        dark_hold=DarkHoldConfig(enabled=False)))
        frames = [frame_with_light(100)] * 45 + [later] * 30
        outs = _run(rec, frames, lambda i: det(100) if i < 20 else (EMPTY if i < 45 else det(140)))
        first = {int(t) for o in outs[5:15] for t in o.track_id}
        assert len(first) == 1 and len(rec.lost) <= 1
        return first, {int(t) for o in outs[50:] for t in o.track_id}

    first, then = ids_on_the_second(two_heads(100, 140))      # the lost light's head is still there
    assert then and not first & then
    first, then = ids_on_the_second(frame_with_light(140))    # it is not: the new head is the lost light
    assert then == first
    first, then = ids_on_the_second(two_heads(100, 140), still_there=2.0)   # the rule off
    assert then == first


def test_a_flashing_head_stays_where_it_is_when_a_lit_neighbour_is_boxed_beside_it():
    """Flashing seed 31's case: a head flashes (0.5 s lit, 0.5 s dark) in antiphase with a head 0.7
    of its height beside it; the detector finds the dark head in its dark phases too, but the
    windows around it box only the lit neighbour. Once it is reported flashing, the dark head keeps
    its id where it is in every dark phase (``dark_hold.when_dark``); with the rule off, the window
    moves its id onto the neighbour."""
    lit = lambda i: (i // 15) % 2 == 0   # noqa: E731

    def frame(i):
        f = two_heads(150, 172)
        f[102:111, (174 if lit(i) else 152):(182 if lit(i) else 160)] = (45, 45, 50)   # one of the two dark
        return f
    off, red = (0.02, 0.02, 0.02, 0.94), (0.9, 0.05, 0.03, 0.02)
    a_box, b_box = [149, 99, 163, 131], [171, 99, 185, 131]
    dets_at = lambda i: Detections(np.array([a_box] + ([] if lit(i) else [b_box]), np.float32).reshape(-1, 4),   # noqa: E731
                                   score=np.array([0.8] + ([] if lit(i) else [0.9])),
                                   data={"class_probs": np.array([red if lit(i) else off] + ([] if lit(i) else [red]), np.float32)})
    neighbour = Detections(np.array([b_box], np.float32), score=np.array([0.9]), data={"class_probs": np.array([red], np.float32)})
    now = [0]
    windows = lambda frame, boxes, **kw: [EMPTY if lit(now[0]) else neighbour for _ in boxes]   # noqa: E731

    def a_positions(when_dark):
        rec = Recognizer(PipelineConfig(seed=0, dark_hold=DarkHoldConfig(when_dark=when_dark)), roi_detector=windows)
        outs = []
        for i in range(150):
            f = frame(i)
            now[0] = i
            rec.track(i, f, i / 30)
            if i % 3 == 0:
                rec.apply_detection(i, dets_at(i), i, f)
            else:
                rec.refine(i, f)
            outs.append(rec.output(i, i / 30, f))
        (a,) = [int(t) for t in outs[10].track_id]
        flashing = [bool(fl) for o in outs[90:] for t, fl in zip(o.track_id, o.flashing) if int(t) == a]
        return a, [[float(b[0]) for b, t in zip(o.xyxy, o.track_id) if int(t) == a] for o in outs], flashing

    a, xs, flashing = a_positions(True)
    assert flashing and np.mean(flashing) >= 0.8                          # it is reported flashing
    dark_late = [k for k in range(90, 150) if not lit(k)]
    assert all(xs[k] and abs(xs[k][0] - 149) <= 3 for k in dark_late), [(k, xs[k]) for k in dark_late]
    assert xs[149] and abs(xs[149][0] - 149) <= 3
    _, xs, _ = a_positions(False)
    assert any(x and x[0] > 160 for x in (xs[k] for k in dark_late))       # rule off: its id moved onto the neighbour


def test_a_window_does_not_move_a_dark_target_onto_the_lit_head_beside_it():
    """A head followed for 0.6 s goes dark; the detector finds it dark for 0.4 s more, then no
    more (``dark_hold.when_dark`` off: the window rule alone), and the windows around it box the head lit 0.7 of its height beside
    it. The target reads dark (OFF or UNKNOWN), so that box is not its own (``roi.dark_inside``):
    the target is not moved there. With the rule off, it is."""
    def frame(i):
        if i < 18:
            return frame_with_light(150)
        f = two_heads(150, 172)
        f[102:111, 152:160] = (45, 45, 50)
        return f
    off = (0.02, 0.02, 0.02, 0.94)
    dark = Detections(np.array([[149, 99, 163, 131]], np.float32), score=np.array([0.7]),
                      data={"class_probs": np.array([off], np.float32)})
    neighbour = Detections(np.array([[171, 99, 185, 131]], np.float32), score=np.array([0.9]),
                           data={"class_probs": np.array([[0.9, 0.05, 0.03, 0.02]], np.float32)})

    def moved(dark_inside):
        rec = Recognizer(PipelineConfig(seed=0, roi=RoiConfig(dark_inside=dark_inside),
                                        dark_hold=DarkHoldConfig(when_dark=False)),   # the window rule alone
                         roi_detector=lambda f, boxes, **kw: [neighbour if rec.frame_index >= 30 else EMPTY for _ in boxes])
        xs, reads = [], []
        for i in range(45):
            f = frame(i)
            rec.track(i, f, i / 30)
            if i % 3 == 0:
                rec.apply_detection(i, det(150) if i < 18 else (dark if i < 30 else EMPTY), i, f)
            else:
                rec.refine(i, f)
            o = rec.output(i, i / 30, f)
            if i == 10:
                (a,) = [int(t) for t in o.track_id]
            if i == 29:
                reads = [s for s, t in zip(o.states, o.track_id) if int(t) == a]
            if i >= 30:
                xs += [float(b[0]) for b, t in zip(o.xyxy, o.track_id) if int(t) == a]
        assert reads and reads[0] in (LightState.OFF, LightState.UNKNOWN), reads   # it read dark by then
        return any(x > 160 for x in xs)

    assert not moved(0.25)
    assert moved(-1.0)
