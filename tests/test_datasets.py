import json

import numpy as np
import pytest

from helpers import shared_data
from tlr.datasets import detect_format, read_dataset, write_dataset
from tlr.errors import TlrError
from tlr.types import LightState


def test_project_csv(fixtures):
    s = read_dataset(fixtures / "labels.csv")
    assert [x.image.name for x in s] == ["fx_scene.png", "fx_empty.png", "fx_ry.png"]
    assert s[0].boxes.tolist() == [[10, 5, 16, 20], [30, 5, 36, 20.5]]
    assert s[0].states.tolist() == [LightState.RED, LightState.GREEN]
    assert s[0].dontcare.tolist() == [[50, 2, 54, 9]]
    assert len(s[1].boxes) == 0 and s[1].split == "val"
    assert s[2].states.tolist() == [LightState.RED_YELLOW] and s[2].orig_labels == ["red_yellow"]


@pytest.mark.parametrize("name, message", [
    ("labels_bad_number.csv", r"labels_bad_number.csv:2: field 'ymin' should be a number"),
    ("labels_bad_header.csv", "missing orig_label"),
    ("labels_bad_colour.csv", r":2: unknown light state 'purple'"),
    ("bdd_bad.json", "trafficLightColor should be one of"),
    ("bosch_bad.yaml", "entry 0, box 0: label 'Blue'"),
    ("lisa_bad.csv", r"lisa_bad.csv:2: box .* xmax < xmin"),
    ("voc_bad.xml", "object 0: missing <ymax>"),
    ("coco_bad.json", r"annotations\[0\]: image_id 9 is not in 'images'"),
])
def test_malformed_files_name_file_and_record(fixtures, name, message):
    with pytest.raises(TlrError, match=message):
        read_dataset(fixtures / name)


def test_bdd100k(fixtures):
    s = read_dataset(fixtures / "bdd.json")
    assert detect_format(fixtures / "bdd.json") == "bdd100k"
    assert (s[0].width, s[0].height) == (1280, 720)
    assert s[0].states.tolist() == [LightState.GREEN] and len(s[0].dontcare) == 1  # "none" colour
    assert s[1].states.tolist() == [LightState.RED, LightState.YELLOW]
    assert s[0].attrs["weather"] == "clear"


def test_bosch(fixtures):
    s = read_dataset(fixtures / "bosch.yaml")
    assert len(s) == 3 and s[0].image.name == "207342.png"
    assert s[0].states.tolist() == [LightState.GREEN, LightState.RED]
    assert s[0].orig_labels == ["Green", "RedLeft"] and len(s[0].dontcare) == 1  # occluded
    assert s[0].boxes[0].tolist() == pytest.approx([573.8, 256.5, 582.3, 276.1])
    assert len(s[1].boxes) == 0 and s[2].states.tolist() == [LightState.OFF]


def test_lisa(fixtures):
    s = read_dataset(fixtures / "lisa" / "frameAnnotationsBOX.csv")
    assert detect_format(fixtures / "lisa" / "frameAnnotationsBOX.csv") == "lisa"
    assert [x.image.name for x in s] == ["daySequence1--00000.jpg", "daySequence1--00001.jpg"]
    assert s[0].states.tolist() == [LightState.GREEN, LightState.RED]
    assert s[1].states.tolist() == [LightState.YELLOW] and (s[1].width, s[1].height) == (1280, 960)


def test_voc_s2tld(fixtures):
    s = read_dataset(fixtures / "voc")
    assert len(s) == 2
    assert s[0].states.tolist() == [LightState.RED, LightState.OFF] and len(s[0].dontcare) == 1  # wait_on
    assert s[1].boxes.tolist() == [[583, 294, 597, 328]]


def test_yolo(fixtures):
    s = read_dataset(fixtures / "yolo")
    a = next(x for x in s if x.image.name == "fx_a.png")
    assert (a.width, a.height) == (64, 48)
    assert a.boxes[0].tolist() == pytest.approx([10, 5, 16, 20], abs=0.01)
    assert a.states.tolist() == [LightState.RED, LightState.GREEN] and len(a.dontcare) == 1
    b = next(x for x in s if x.image.name == "fx_b.png")
    assert (b.width, b.height) == (32, 48) and b.states.tolist() == [LightState.YELLOW]


def test_coco_reader(fixtures):
    s = read_dataset(fixtures / "coco.json")
    assert s[0].boxes.tolist() == [[10, 5, 16, 20], [30, 5, 36, 20]]
    assert len(s[0].dontcare) == 1 and len(s[1].boxes) == 0


@pytest.mark.parametrize("fmt, name", [("coco", "out.json"), ("yolo", "yolo_out"), ("csv", "out.csv")])
def test_roundtrip_through_every_writer(fixtures, tmp_path, fmt, name):
    import shutil
    for f in ("fx_scene.png",):
        shutil.copy(fixtures / f, tmp_path / f)
    for f in ("fx_empty.png", "fx_ry.png"):
        shutil.copy(fixtures / "fx_scene.png", tmp_path / f)
    (tmp_path / "labels.csv").write_text((fixtures / "labels.csv").read_text())
    original = read_dataset(tmp_path / "labels.csv")
    write_dataset(original, tmp_path / name, fmt)
    back = read_dataset(tmp_path / name)
    assert [x.image.resolve() for x in back] == [x.image.resolve() for x in original]
    for a, b in zip(original, back):
        assert np.allclose(a.boxes, b.boxes, atol=0.01) and a.states.tolist() == b.states.tolist()
        assert np.allclose(a.dontcare, b.dontcare, atol=0.01)


def test_unknown_format_is_an_error(tmp_path):
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(TlrError, match="unknown label format"):
        read_dataset(tmp_path / "x.txt")
    with pytest.raises(TlrError, match="not found"):
        read_dataset(tmp_path / "missing.csv")


def test_shared_dtld_counts_and_coco_roundtrip(tmp_path):
    path = shared_data("dtld") / "labels.csv"
    s = read_dataset(path)
    assert len(s) == 1276 and sum(len(x.boxes) for x in s) == 2494
    write_dataset(s, tmp_path / "dtld.json", "coco")
    doc = json.loads((tmp_path / "dtld.json").read_text())
    assert len(doc["annotations"]) == 2494
    back = read_dataset(tmp_path / "dtld.json")
    # the COCO file lives elsewhere, so its file names are absolute; boxes must be identical
    assert all(np.allclose(a.boxes, b.boxes) for a, b in zip(s, back))
    assert [len(x.boxes) for x in back] == [len(x.boxes) for x in s]
