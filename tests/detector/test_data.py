"""Training crops: rendered heads (data.paste_synth), distractors, mined detections."""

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


def test_rendered_heads_go_only_into_crops_without_a_real_light_when_asked(tmp_path):
    img = np.full((200, 300, 3), 150, np.uint8)
    cv2.imwrite(str(tmp_path / "bg.png"), img)
    lit = Sample(tmp_path / "bg.png", 300, 200, boxes=np.array([[140, 80, 150, 110]], np.float32),
                 states=np.array([int(LightState.RED)], np.int8))
    kw = dict(crop_width=128, crop_height=128, paste_synth=1.0, flip=0.0, light_centred_crops=1.0)
    model = ModelConfig(input_width=320, input_height=192)
    anywhere = CropDataset([lit], DataConfig(**kw), model, length=8, seed=0)
    empty_only = CropDataset([lit], DataConfig(**kw, paste_synth_empty=True), model, length=8, seed=0)
    assert min(len(anywhere[i][1]) for i in range(8)) >= 2          # the real light and a rendered one
    assert max(len(empty_only[i][1]) for i in range(8)) == 1        # the real light alone
    bare = CropDataset([Sample(tmp_path / "bg.png", 300, 200)], DataConfig(**kw, paste_synth_empty=True), model,
                       length=8, seed=0)
    assert min(len(bare[i][1]) for i in range(8)) >= 1              # an empty crop still gets heads


def test_hard_negative_crops_are_centred_on_the_mined_false_positives(tmp_path):
    import json

    from tlr.detector.negatives import FORMAT

    img = np.full((400, 600, 3), 150, np.uint8)
    img[300:330, 500:510] = 20            # the thing that fooled the detector
    cv2.imwrite(str(tmp_path / "a.png"), img)
    s = Sample(tmp_path / "a.png", 600, 400)
    neg = tmp_path / "neg.json"
    neg.write_text(json.dumps({"format": FORMAT, "images": {str((tmp_path / "a.png").resolve()): [[500, 300, 510, 330, 0.6]]}}))
    kw = dict(crop_width=128, crop_height=128, flip=0.0, scale_jitter=(1.0, 1.0), brightness=0.0, contrast=0.0,
              blur=0.0, noise=0.0, mined=str(neg))
    model = ModelConfig(input_width=600, input_height=400)   # run-time scale 1
    on = CropDataset([s], DataConfig(**kw, hard_negative_crops=1.0), model, length=16, seed=0)
    off = CropDataset([s], DataConfig(**kw, hard_negative_crops=0.0), model, length=16, seed=0)
    dark = lambda ds: [float((ds[i][0] < 0.2).float().mean()) > 0 for i in range(16)]
    assert all(dark(on)) and sum(dark(off)) < 8
    assert all(len(on[i][1]) == 0 for i in range(16))     # a negative is background: no box


def test_a_wrong_mined_file_is_one_clear_error(tmp_path):
    import pytest

    from tlr.detector.negatives import read_mined
    from tlr.errors import TlrError

    with pytest.raises(TlrError, match="not found"):
        read_mined(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text('{"images": {}}')
    with pytest.raises(TlrError, match="not a mined detections file"):
        read_mined(tmp_path / "x.json")


def test_false_positives_spare_boxes_on_or_beside_a_labelled_light():
    from tlr.detector.negatives import false_positives

    truth = np.array([[100, 100, 110, 130]], np.float32)
    boxes = np.array([[100, 100, 110, 130],      # the light
                      [101, 102, 109, 112],      # its lit lamp only
                      [111, 96, 117, 104],       # just beside its corner (no overlap)
                      [300, 50, 310, 80]],       # elsewhere: a false positive
                     np.float32)
    assert false_positives(boxes, truth).tolist() == [False, False, False, True]
    assert false_positives(boxes, np.zeros((0, 4))).all()


def test_mining_keeps_only_the_detections_off_every_labelled_light(tmp_path):
    from tlr.detector.negatives import mine
    from tlr.types import Detections

    cv2.imwrite(str(tmp_path / "a.png"), np.full((100, 200, 3), 90, np.uint8))
    s = Sample(tmp_path / "a.png", 200, 100, boxes=np.array([[20, 20, 30, 50]], np.float32),
               states=np.array([int(LightState.GREEN)], np.int8))
    found = Detections(np.array([[20, 21, 30, 49], [150, 10, 158, 30], [100, 60, 104, 70]], np.float32),
                       score=np.array([0.9, 0.7, 0.2], np.float32))
    out = mine(lambda img: found, [s], min_score=0.3)
    rows = out["images"][str((tmp_path / "a.png").resolve())]
    assert out["unmatched"] == 1 and rows[0][:4] == [150, 10, 158, 30]     # the light and the weak one are not kept


def test_mined_boxes_become_dont_care_when_asked(tmp_path):
    import json

    from tlr.detector.negatives import FORMAT

    cv2.imwrite(str(tmp_path / "a.png"), np.full((200, 300, 3), 150, np.uint8))
    s = Sample(tmp_path / "a.png", 300, 200, boxes=np.array([[100, 80, 110, 110]], np.float32),
               states=np.array([int(LightState.RED)], np.int8))
    mined = tmp_path / "m.json"
    mined.write_text(json.dumps({"format": FORMAT, "images": {str((tmp_path / "a.png").resolve()): [[130, 80, 140, 110, 0.6]]}}))
    kw = dict(crop_width=128, crop_height=128, flip=0.0, scale_jitter=(1.0, 1.0), light_centred_crops=1.0, mined=str(mined))
    model = ModelConfig(input_width=300, input_height=200)
    on = CropDataset([s], DataConfig(**kw, mined_dontcare=True), model, length=8, seed=0)
    off = CropDataset([s], DataConfig(**kw), model, length=8, seed=0)
    classes = lambda ds: [sorted(ds[i][1][:, 0].tolist()) for i in range(8)]
    assert sum(c == [-1.0, 0.0] for c in classes(on)) >= 5   # the light, and (in the crop) the mined box as don't-care
    assert all(c == [0.0] for c in classes(off))


def _drawn_on_a_bare_background(tmp_path, **option):
    """8 training crops of a plain grey image with ``option`` on: each crop's box count, and how far it
    differs from the same window with the option off (the largest pixel change)."""
    cv2.imwrite(str(tmp_path / "bg.png"), np.full((200, 300, 3), 150, np.uint8))
    quiet = dict(crop_width=128, crop_height=128, flip=0.0, brightness=0.0, contrast=0.0, blur=0.0, noise=0.0)
    model = ModelConfig(input_width=320, input_height=192)
    ds = CropDataset([Sample(tmp_path / "bg.png", 300, 200)], DataConfig(**quiet, **option), model, length=8, seed=0)
    plain = CropDataset([Sample(tmp_path / "bg.png", 300, 200)], DataConfig(**quiet), model, length=8, seed=0)
    return [len(ds[i][1]) for i in range(8)], [float((ds[i][0] - plain[i][0]).abs().max()) for i in range(8)]


def test_distractors_are_drawn_around_the_lights_and_add_no_box(tmp_path):
    from tlr.detector.data import paste_distractors

    rng = np.random.default_rng(4)
    box = np.array([[100, 100, 112, 136]], np.float32)
    changed = 0
    for _ in range(30):
        crop = np.full((256, 256, 3), 160, np.uint8)
        crop[100:136, 100:112] = 30
        before = crop.copy()
        paste_distractors(crop, box, rng)
        assert (crop[100:136, 100:112] == before[100:136, 100:112]).all()     # the light untouched
        changed += int((crop != before).any())
    assert changed >= 25
    boxes, drawn = _drawn_on_a_bare_background(tmp_path, paste_distractors=1.0)
    assert all(n == 0 for n in boxes)    # background: no box
    assert sum(v > 0.1 for v in drawn) >= 6, drawn


def _crop_folder_dataset(tmp_path, **data):
    """Real-crop pasting on a plain grey background, from a folder of one red and one green 80x30 px
    head (its housing 54x24 px, a pole up to the crop's top edge, pale sky around)."""
    for colour, bgr in (("red", (40, 40, 220)), ("green", (120, 200, 40))):
        (tmp_path / "crops" / colour).mkdir(parents=True)
        head = np.full((80, 30, 3), 235, np.uint8)                 # pale sky around the housing
        head[23:77, 3:27] = 30
        head[0:23, 13:17] = 30                                     # its pole, up to the crop's edge
        cv2.circle(head, (15, 36 if colour == "red" else 64), 8, bgr, -1)
        cv2.imwrite(str(tmp_path / "crops" / colour / "a.png"), head)
    cv2.imwrite(str(tmp_path / "bg.png"), np.full((200, 300, 3), 150, np.uint8))
    s = Sample(tmp_path / "bg.png", 300, 200)
    model = ModelConfig(input_width=320, input_height=192)
    cfg = DataConfig(crop_width=256, crop_height=256, paste_crop_lights=1.0, paste_crops=str(tmp_path / "crops"),
                     paste_crop_heights=(100.0, 200.0), flip=0.0, brightness=0.0, contrast=0.0, blur=0.0, noise=0.0,
                     **data)
    return CropDataset([s], cfg, model, length=12, seed=0)


def _pasted_heads(ds):
    """Each box in the dataset's 12 crops (every crop has one) with its crop in BGR, 0-255."""
    for i in range(12):
        image, target = ds[i]
        assert len(target) >= 1
        bgr = (image.numpy()[::-1].transpose(1, 2, 0) * 255)
        for c, x1, y1, x2, y2 in target.numpy():
            yield int(c), x1, y1, x2, y2, bgr


def test_real_light_crops_are_pasted_as_their_housing_with_their_colour_at_most_twice_their_size(tmp_path):
    seen = set()
    for c, x1, y1, x2, y2, bgr in _pasted_heads(_crop_folder_dataset(tmp_path)):
        assert 0 <= x1 < x2 <= 256 and 0 <= y1 < y2 <= 256
        assert 66 <= y2 - y1 <= 110                        # the housing (54 of 80 px) at 100-160 px: at most twice
        assert abs((x2 - x1) / (y2 - y1) - 24 / 54) < 0.06  # the housing's shape, not the crop's nor the pole's
        inner = bgr[int(y1) + 3:int(y2) - 3, int(x1) + 3:int(x2) - 3]
        assert inner.mean() < 100                           # the dark housing is there
        margin = bgr[max(0, int(y1) - 5):int(y1) - 2, int(x1):int(x2)]
        assert len(margin) == 0 or margin.mean() < 160      # the pale margin (235) faded into the scene (114-150)
        seen.add(int(c))
    assert seen == {LightState.RED.detector_class(), LightState.GREEN.detector_class()}


def test_real_light_crops_turned_on_their_side_are_horizontal_housings_with_the_red_lamp_left(tmp_path):
    seen = set()
    for c, x1, y1, x2, y2, bgr in _pasted_heads(_crop_folder_dataset(tmp_path, paste_crop_horizontal=1.0)):
        assert 66 <= x2 - x1 <= 110                        # the housing's long side, now across, at most twice
        assert abs((y2 - y1) / (x2 - x1) - 24 / 54) < 0.06  # lying down: as tall as the upright one was wide
        head = bgr[int(y1):int(y2), int(x1):int(x2)]
        lamp = np.unravel_index(np.argmax(head.max(axis=2) - head.min(axis=2)), head.shape[:2])[1]
        red = int(c) == LightState.RED.detector_class()
        assert (lamp < (x2 - x1) / 2) == red               # the top lamp (red) turned to the left
        seen.add(int(c))
    assert seen == {LightState.RED.detector_class(), LightState.GREEN.detector_class()}


def test_pasting_real_light_crops_without_a_crop_folder_is_one_clear_error(tmp_path):
    import pytest

    from tlr.errors import TlrError
    cv2.imwrite(str(tmp_path / "bg.png"), np.full((200, 300, 3), 190, np.uint8))
    with pytest.raises(TlrError, match="paste_crops"):
        CropDataset([Sample(tmp_path / "bg.png", 300, 200)], DataConfig(paste_crop_lights=0.5),
                    ModelConfig(input_width=320, input_height=192), length=1, seed=0)


def test_foliage_draws_sky_gaps_in_a_canopy_around_the_lights_and_adds_no_box(tmp_path):
    from tlr.detector.data import paste_foliage

    rng = np.random.default_rng(3)
    box = np.array([[100, 100, 112, 136]], np.float32)
    gaps = drawn_canopies = 0
    for _ in range(30):
        crop = np.full((256, 256, 3), 110, np.uint8)
        crop[100:136, 100:112] = 30
        before = crop.copy()
        paste_foliage(crop, box, rng)
        assert (crop[100:136, 100:112] == before[100:136, 100:112]).all()     # the light untouched
        g = crop[..., 1].astype(int)
        canopy = (g > crop[..., 0] + 15) & (g > crop[..., 2] + 15)           # green over blue and red
        pale = crop.min(axis=2) > 170                                         # a sky tone
        near = cv2.dilate(canopy.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
        gaps += int((pale & near).any())
        drawn_canopies += int(canopy.sum() > 50)
    assert drawn_canopies >= 20, drawn_canopies   # a few lie mostly outside the crop
    assert gaps >= 15, gaps          # most canopies show the sky through them
    boxes, drawn = _drawn_on_a_bare_background(tmp_path, paste_foliage=1.0)
    assert all(n == 0 for n in boxes)    # background: no box
    assert sum(v > 0.1 for v in drawn) >= 6, drawn
