"""BDD100K detection JSON (Scalabel frames).

A list of frames ``{"name", "attributes", "labels": [{"id", "category", "attributes":
{"trafficLightColor", "occluded", "truncated"}, "box2d": {"x1", "y1", "x2", "y2"}}]}``, or an
object with ``"frames"``. Only ``category == "traffic light"`` is read. ``trafficLightColor`` is
``red``/``yellow``/``green``/``none`` (``bdd100k_labels_images_*.json``) or ``R``/``Y``/``G``/``NA``
(``det_20``); ``none``/``NA`` lights (state not visible) are don't-care. BDD100K images are all
1280x720 and the JSON carries no size, so that size is assumed; images are resolved relative to
``images_root`` (default: the JSON's folder).
"""

from __future__ import annotations

from pathlib import Path

from tlr.datasets._common import checked_box, number
from tlr.datasets.coco import load_json
from tlr.datasets.sample import Sample, SampleBuilder
from tlr.errors import TlrError
from tlr.types import LightState

WIDTH, HEIGHT = 1280, 720
COLOURS = {"red": LightState.RED, "r": LightState.RED, "yellow": LightState.YELLOW, "y": LightState.YELLOW,
           "green": LightState.GREEN, "g": LightState.GREEN, "none": LightState.UNKNOWN, "na": LightState.UNKNOWN}


def looks_like(doc) -> bool:
    frames = doc.get("frames") if isinstance(doc, dict) else doc
    return isinstance(frames, list) and (not frames or (isinstance(frames[0], dict) and "name" in frames[0]))


def read(path: Path, images_root: Path | None = None) -> list[Sample]:
    path = Path(path)
    doc = load_json(path)
    if not looks_like(doc):
        raise TlrError(f"{path}: a BDD100K file should be a list of frames with 'name' and 'labels'")
    frames = doc["frames"] if isinstance(doc, dict) else doc
    root = Path(images_root) if images_root else path.parent
    samples = []
    for i, fr in enumerate(frames):
        where = f"{path}: frame {i}"
        if not isinstance(fr, dict) or "name" not in fr:
            raise TlrError(f"{where} should be an object with 'name'")
        attrs = {k: v for k, v in (fr.get("attributes") or {}).items() if isinstance(v, (str, int, float))}
        b = SampleBuilder(root / fr["name"], WIDTH, HEIGHT, attrs)
        for j, lab in enumerate(fr.get("labels") or fr.get("objects") or []):
            lw = f"{where} ({fr['name']}), label {j}"
            if not isinstance(lab, dict) or "category" not in lab:
                raise TlrError(f"{lw} should be an object with 'category'")
            if lab["category"] != "traffic light":
                continue
            box2d = lab.get("box2d")
            if not isinstance(box2d, dict) or not {"x1", "y1", "x2", "y2"} <= set(box2d):
                raise TlrError(f"{lw}: a traffic light needs box2d with x1, y1, x2, y2")
            box = checked_box(*(number(box2d[k], lw, k) for k in ("x1", "y1", "x2", "y2")), lw)
            colour = str((lab.get("attributes") or {}).get("trafficLightColor", "none"))
            if colour.lower() not in COLOURS:
                raise TlrError(f"{lw}: trafficLightColor should be one of red/yellow/green/none or R/Y/G/NA, found {colour!r}")
            tid = lab.get("id")
            b.add(box, COLOURS[colour.lower()], colour, int(tid) if str(tid).isdigit() else -1)
        samples.append(b.build())
    return samples
