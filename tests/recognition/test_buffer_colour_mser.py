import cv2
import numpy as np

from tlr.boxes import iou_matrix
from tlr.recognition.buffer import BufferConfig, InterFrameBuffer
from tlr.recognition.colour import light_colour
from tlr.recognition.mser import MserConfig, mser_correct
from tlr.synth.heads import HeadStyle, composite, render_head
from tlr.types import LightState

BOX = np.array([[100, 50, 110, 75]], np.float32)


def test_candidate_enters_only_when_the_next_detection_confirms_it():
    b = InterFrameBuffer(BufferConfig(confirm_hits=2))
    d1 = b.step(BOX, np.array([0.9]), {})
    assert d1.new == [] and d1.corrections == []
    d2 = b.step(BOX + 1, np.array([0.9]), {})
    assert d2.new == [0]


def test_new_target_comes_with_the_box_and_frame_it_confirmed():
    b = InterFrameBuffer(BufferConfig(confirm_hits=2))
    b.step(BOX, np.array([0.9]), {}, frame_index=3)
    d = b.step(BOX + 2, np.array([0.9]), {}, frame_index=6)
    (prev, frame), = d.new_from
    assert frame == 3 and np.allclose(prev, BOX[0])


def test_single_detection_false_positive_is_dropped():
    b = InterFrameBuffer()
    b.step(BOX, np.array([0.9]), {})
    b.step(np.zeros((0, 4)), np.zeros(0), {})
    assert b.step(BOX, np.array([0.9]), {}).new == []  # the candidate was forgotten


def test_targets_are_corrected_and_leave_after_misses():
    b = InterFrameBuffer(BufferConfig(max_misses=2))
    tracks = {7: BOX[0] + 2}
    d = b.step(BOX, np.array([0.9]), tracks)
    assert d.corrections == [(7, 0)] and d.new == []
    assert b.step(np.zeros((0, 4)), np.zeros(0), tracks).gone == []
    assert b.step(np.zeros((0, 4)), np.zeros(0), tracks).gone == [7]


def test_a_second_box_on_a_light_is_no_new_light_and_the_better_scored_box_stands_for_it():
    # two boxes on one small head that the NMS let through (IoU 0.43, 0.6 of either inside the
    # other), in two detection rounds in a row: the higher-scored one corrects the target (here
    # the one farther from it), the other must not become a new light; a head beside it (no
    # overlap) still does
    track = np.array([636, 336, 644, 351], np.float32)
    near = np.array([636, 335, 644, 350], np.float32)
    better = np.array([634, 338, 642, 353], np.float32)
    beside = near + np.array([10, 0, 10, 0], np.float32)
    b = InterFrameBuffer(BufferConfig(confirm_hits=2))
    news = []
    for _ in range(2):
        d = b.step(np.stack([near, better, beside]), np.array([0.7, 0.9, 0.8]), {0: track})
        assert d.corrections == [(0, 1)]
        news += d.new
    assert news == [2]


def _scene(state):
    frame = np.full((120, 120, 3), 120.0, np.float32)
    layers = render_head(HeadStyle(), state, 60)
    box = composite(frame, layers, 30, 20)
    return np.clip(frame, 0, 255).astype(np.uint8), np.array(box, np.float32)


def test_colour_from_hue_and_position():
    for state, k in ((LightState.RED, 0), (LightState.YELLOW, 1), (LightState.GREEN, 2), (LightState.OFF, 3)):
        frame, box = _scene(state)
        p = light_colour(frame, box, None)
        assert int(np.argmax(p)) == k, (state, p)


def test_detector_cue_breaks_a_tie():
    """On a head where hue sees no lit lamp, red, yellow and green tie on hue; the detector's
    probabilities decide between them (with its weight at 0 both calls would give the same)."""
    frame, box = _scene(LightState.OFF)
    yellow = light_colour(frame, box, np.array([0.05, 0.85, 0.05, 0.05]))
    green = light_colour(frame, box, np.array([0.05, 0.05, 0.85, 0.05]))
    assert int(np.argmax(yellow)) == 1 and int(np.argmax(green)) == 2
    off = light_colour(frame, box, np.array([0.05, 0.05, 0.05, 0.85]))
    assert int(np.argmax(off)) == 3
    from tlr.recognition.colour import ColourConfig
    blind = ColourConfig(detector_weight=0.0)
    assert int(np.argmax(light_colour(frame, box, np.array([0.05, 0.85, 0.05, 0.05]), blind))) == 3


def test_mser_tightens_a_loose_box_on_a_dark_housing():
    frame = np.full((200, 200, 3), 200, np.uint8)
    frame[60:120, 90:112] = 25   # the housing
    truth = np.array([90, 60, 112, 120], np.float32)
    loose = np.array([84, 52, 118, 126], np.float32)
    fixed = mser_correct(frame, loose, MserConfig(enabled=True))
    assert iou_matrix(fixed[None], truth[None])[0, 0] > iou_matrix(loose[None], truth[None])[0, 0]
    tiny = np.array([10, 10, 13, 14], np.float32)
    assert np.array_equal(mser_correct(frame, tiny, MserConfig(enabled=True)), tiny)


def test_detector_outweighs_an_orange_looking_red_lamp():
    """A red lamp that the camera renders orange (udacity_site's) has a yellow hue; the detector,
    which saw the whole head, says red, and is the cue that measured right (colour_cues.md)."""
    frame = np.full((120, 120, 3), 120, np.uint8)
    frame[30:90, 50:70] = 25
    cv2.circle(frame, (60, 40), 7, (0, 150, 255), -1)   # BGR orange: hue ~ 17, a "yellow" vote
    box = np.array([50, 30, 70, 90], np.float32)
    hue_only = light_colour(frame, box, None)
    assert int(np.argmax(hue_only)) == 1
    p = light_colour(frame, box, np.array([0.8, 0.15, 0.03, 0.02]))
    assert int(np.argmax(p)) == 0, p


def test_a_window_sighting_keeps_a_target_that_detections_miss():
    """A target that a window found since the previous detection round is not counted missed by
    it; without sightings it leaves after max_misses rounds as before."""
    b = InterFrameBuffer(BufferConfig(max_misses=2))
    tracks = {7: BOX[0]}
    nothing = (np.zeros((0, 4)), np.zeros(0), tracks)
    b.step(BOX, np.array([0.9]), tracks)
    for _ in range(3):
        b.seen(7)
        assert b.step(*nothing).gone == []
    assert b.step(*nothing).gone == []       # the first round without a sighting: one miss
    assert b.step(*nothing).gone == [7]
