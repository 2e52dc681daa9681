
import cv2
import numpy as np
import pytest

from tlr.errors import TlrError
from tlr.io.sources import FolderSource, open_source


def test_missing_empty_and_corrupt_inputs(tmp_path):
    with pytest.raises(TlrError, match="not found"):
        open_source(str(tmp_path / "nope.mp4"))
    (tmp_path / "empty.mp4").write_bytes(b"")
    with pytest.raises(TlrError, match="empty file"):
        open_source(str(tmp_path / "empty.mp4"))
    (tmp_path / "junk.mp4").write_bytes(np.random.default_rng(0).bytes(5000))
    with pytest.raises(TlrError, match="cannot open|no decodable"):
        open_source(str(tmp_path / "junk.mp4"))
    (tmp_path / "noimg").mkdir()
    with pytest.raises(TlrError, match="no images"):
        open_source(str(tmp_path / "noimg"))


def test_camera_that_cannot_open():
    with pytest.raises(TlrError, match="cannot open camera"):
        open_source("97")


def test_folder_unreadable_image_and_size_change(tmp_path):
    d = tmp_path / "f"
    d.mkdir()
    cv2.imwrite(str(d / "000.png"), np.zeros((20, 30, 3), np.uint8))
    cv2.imwrite(str(d / "001.png"), np.zeros((20, 30), np.uint8))   # grey: converted
    (d / "002.png").write_bytes(b"not a png")
    frames = []
    with pytest.raises(TlrError, match="002.png"):
        for i, t, f in FolderSource(d):
            frames.append(f)
    assert len(frames) == 2 and frames[1].shape == (20, 30, 3)
    (d / "002.png").unlink()
    cv2.imwrite(str(d / "002.png"), np.zeros((40, 30, 3), np.uint8))
    with pytest.raises(TlrError, match="differs from the first"):
        list(FolderSource(d))


def test_truncated_video_is_flagged(synth_clip, tmp_path):
    folder, _ = synth_clip
    data = (folder / "video.mp4").read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) * 2 // 3])
    try:
        src = open_source(str(cut))
    except TlrError:
        pytest.skip("this OpenCV build cannot open an mp4 cut short at all")
    n = sum(1 for _ in src)
    assert n < 45
    assert src.truncated or src.frame_count is None or n >= src.frame_count - 1


def test_lazy_folder_frames_decode_only_when_asked(tmp_path):
    """Live mode offers a folder's frames undecoded: a frame nobody takes is never read, and an
    unreadable or resized one fails (with its name) where it is taken."""
    d = tmp_path / "f"
    d.mkdir()
    cv2.imwrite(str(d / "000.png"), np.full((20, 30, 3), 7, np.uint8))
    (d / "001.png").write_bytes(b"not a png")
    cv2.imwrite(str(d / "002.png"), np.zeros((40, 30, 3), np.uint8))
    cv2.imwrite(str(d / "003.png"), np.zeros((20, 30), np.uint8))
    items = list(FolderSource(d).lazy())            # listing decodes nothing: no error yet
    assert [i for i, _, _ in items] == [0, 1, 2, 3] and not any(f.decoded for _, _, f in items)
    seen = []
    assert items[0][2].get(seen.append)[0, 0, 0] == 7 and len(seen) == 1
    items[0][2].get(seen.append)
    assert len(seen) == 1                           # decoded once
    assert items[3][2].get().shape == (20, 30, 3)   # grey: converted
    with pytest.raises(TlrError, match="001.png"):
        items[1][2].get()
    with pytest.raises(TlrError, match="differs from the first"):
        items[2][2].get()


def test_a_slice_of_a_video_is_frame_accurate(tmp_path):
    """A shard of a video starts exactly at its first frame (sought, then checked), as does a
    slice of a folder, without decoding the frames before it."""
    import numpy as np

    from tlr.io.sources import SliceSource, open_source
    from tlr.synth.generator import SynthConfig, write_synth

    write_synth(SynthConfig(width=320, height=180, frames=40, seed=3), tmp_path / "c", video=True)
    video = str(next((tmp_path / "c").glob("*.mp4")))
    every = [f for _, _, f in open_source(video)]
    part = list(SliceSource(open_source(video), 17, 29))
    assert [i for i, _, _ in part] == list(range(12))
    assert all(np.array_equal(f, every[17 + i]) for i, _, f in part)
    folder = list(SliceSource(open_source(str(tmp_path / "c" / "frames")), 5, 9))
    assert len(folder) == 4 and [round(t, 4) for _, t, _ in folder] == [round(k / 30, 4) for k in range(5, 9)]
