"""COCO detection JSON (``images``, ``annotations`` with ``bbox = [x, y, w, h]``, ``categories``).

Category names map to light states (``red``, ``yellow``, ``green``, ``off``, ``red_yellow``;
anything else and ``iscrowd`` boxes are don't-care). ``file_name`` is relative to the JSON's folder.
"""

from __future__ import annotations

import json
from pathlib import Path

from tlr.datasets._common import checked_box, number, require_file
from tlr.datasets.sample import Sample, SampleBuilder
from tlr.errors import TlrError
from tlr.io.files import write_text
from tlr.types import LightState

CATEGORIES = ["red", "yellow", "green", "off", "red_yellow"]


def load_json(path: Path):
    path = require_file(Path(path), "label file")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise TlrError(f"{path}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None


def looks_like(doc) -> bool:
    return isinstance(doc, dict) and "images" in doc and "annotations" in doc


def read(path: Path) -> list[Sample]:
    path = Path(path)
    doc = load_json(path)
    if not looks_like(doc):
        raise TlrError(f"{path}: a COCO file should be an object with 'images' and 'annotations'")
    cats = {}
    for i, c in enumerate(doc.get("categories", [])):
        if not isinstance(c, dict) or "id" not in c or "name" not in c:
            raise TlrError(f"{path}: categories[{i}] should have 'id' and 'name'")
        cats[c["id"]] = str(c["name"])
    builders = {}
    for i, im in enumerate(doc["images"]):
        where = f"{path}: images[{i}]"
        if not isinstance(im, dict) or not {"id", "file_name", "width", "height"} <= set(im):
            raise TlrError(f"{where} should have id, file_name, width, height")
        attrs = {k: im[k] for k in ("split",) if k in im}
        builders[im["id"]] = SampleBuilder(
            path.parent / im["file_name"], int(number(im["width"], where, "width")),
            int(number(im["height"], where, "height")), attrs)
    for i, a in enumerate(doc["annotations"]):
        where = f"{path}: annotations[{i}]"
        if not isinstance(a, dict) or not {"image_id", "category_id", "bbox"} <= set(a):
            raise TlrError(f"{where} should have image_id, category_id, bbox")
        if a["image_id"] not in builders:
            raise TlrError(f"{where}: image_id {a['image_id']!r} is not in 'images'")
        if a["category_id"] not in cats:
            raise TlrError(f"{where}: category_id {a['category_id']!r} is not in 'categories'")
        if not isinstance(a["bbox"], list) or len(a["bbox"]) != 4:
            raise TlrError(f"{where}: bbox should be [x, y, width, height], found {a['bbox']!r}")
        x, y, w, h = (number(v, where, "bbox") for v in a["bbox"])
        box = checked_box(x, y, x + w, y + h, where)
        name = cats[a["category_id"]]
        try:
            state = LightState.parse(name)
        except ValueError:
            state = LightState.UNKNOWN
        if a.get("iscrowd"):
            state = LightState.UNKNOWN
        builders[a["image_id"]].add(box, state, name, int(a.get("track_id", -1)))
    return [b.build() for b in builders.values()]


def to_dict(samples: list[Sample], root: Path) -> dict:
    """COCO dict; don't-care boxes become ``iscrowd=1`` annotations of category ``unknown``."""
    cats = CATEGORIES + ["unknown"]
    cat_id = {n: i + 1 for i, n in enumerate(cats)}
    images, anns = [], []
    for img_id, s in enumerate(samples, start=1):
        try:
            name = Path(s.image).resolve().relative_to(root.resolve()).as_posix()
        except ValueError:
            name = Path(s.image).resolve().as_posix()
        entry = {"id": img_id, "file_name": name, "width": s.width, "height": s.height}
        if s.split:
            entry["split"] = s.split
        images.append(entry)
        items = [(b, LightState(int(st)).label, 0, int(t)) for b, st, t in zip(s.boxes, s.states, s.track_ids)]
        items += [(b, "unknown", 1, -1) for b in s.dontcare]
        for box, label, crowd, tid in items:
            x1, y1, x2, y2 = (float(v) for v in box)
            ann = {"id": len(anns) + 1, "image_id": img_id, "category_id": cat_id[label],
                   "bbox": [x1, y1, x2 - x1, y2 - y1], "area": (x2 - x1) * (y2 - y1), "iscrowd": crowd}
            if tid >= 0:
                ann["track_id"] = tid
            anns.append(ann)
    return {"images": images, "annotations": anns,
            "categories": [{"id": cat_id[n], "name": n, "supercategory": "traffic light"} for n in cats]}


def write(samples: list[Sample], path: Path) -> None:
    path = Path(path)
    write_text(path, json.dumps(to_dict(samples, path.parent), indent=1))
