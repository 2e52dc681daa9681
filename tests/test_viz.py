import numpy as np

from tlr.viz import draw_boxes, label_positions


def test_labels_of_nearby_lights_do_not_overlap():
    """Distant lights sit close together; their labels are moved apart instead of drawn over
    each other, and each stays inside the frame."""
    boxes = np.array([[600, 300, 606, 312], [612, 301, 618, 313], [624, 299, 630, 311], [50, 400, 70, 440]], np.float32)
    texts = ["#10 red 0.48", "#12 red 0.45", "#13 yellow 0.51", "#2 green 0.90"]
    pos = label_positions(boxes, texts, 0.72, (720, 1280, 3))
    rects = [r for _, r in pos]
    for a in range(len(rects)):
        assert 0 <= rects[a][0] and rects[a][2] <= 1280 and 0 <= rects[a][1] and rects[a][3] <= 720
        for b in range(a + 1, len(rects)):
            ra, rb = rects[a], rects[b]
            assert not (ra[0] < rb[2] and rb[0] < ra[2] and ra[1] < rb[3] and rb[1] < ra[3]), (ra, rb)
    out = draw_boxes(np.zeros((720, 1280, 3), np.uint8), boxes, [1, 1, 2, 3], labels=texts)
    assert out.shape == (720, 1280, 3) and out.any()


def test_labels_grow_with_the_frame_and_sit_on_a_dark_plate():
    """A 4K frame's labels are about three times a 720p frame's (readable when the video is
    shown scaled down), drawn on a darkened plate whatever the scene behind them."""
    heights = []
    for w, h in ((1280, 720), (3840, 2160)):
        frame = np.full((h, w, 3), 230, np.uint8)                        # a bright sky
        box = np.array([[100, 300, 130, 370]], np.float32) * (w / 1280)
        out = draw_boxes(frame, box, [0], labels=["#1 red 0.9"])
        above = out[: int(box[0, 1]), :, :].max(2)                        # the label sits above the box
        dark_rows = np.nonzero((above < 100).sum(1) > 20)[0]
        assert len(dark_rows), "no dark plate behind the label"
        heights.append(dark_rows.max() - dark_rows.min() + 1)
    assert heights[1] >= 2.5 * heights[0], heights
