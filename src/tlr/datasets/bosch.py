"""Bosch Small Traffic Lights Dataset (BSTLD) YAML.

A list of ``{"path": "./rgb/train/.../207342.png", "boxes": [{"label", "occluded", "x_min",
"y_min", "x_max", "y_max"}]}``. Labels are ``Red``, ``Yellow``, ``Green``, ``off`` and arrow
variants (``RedLeft``, ``GreenStraightRight``...): the colour prefix gives the state, the full
label is kept as the original label. Occluded boxes are don't-care. BSTLD frames are 1280x720
and the YAML carries no size, so that size is assumed; paths are relative to the YAML's folder.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from tlr.datasets._common import checked_box, number, require_file
from tlr.datasets.sample import Sample, SampleBuilder
from tlr.errors import TlrError
from tlr.types import LightState

WIDTH, HEIGHT = 1280, 720
PREFIXES = (("red", LightState.RED), ("yellow", LightState.YELLOW), ("green", LightState.GREEN), ("off", LightState.OFF))


def state_of(label: str) -> LightState | None:
    low = label.lower()
    for prefix, state in PREFIXES:
        if low.startswith(prefix):
            return state
    return None


def read(path: Path, images_root: Path | None = None) -> list[Sample]:
    path = require_file(Path(path), "label file")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" (line {mark.line + 1})" if mark else ""
        raise TlrError(f"{path}: not valid YAML{at}") from None
    if not isinstance(doc, list):
        raise TlrError(f"{path}: a Bosch file should be a list of {{path, boxes}} entries, found {type(doc).__name__}")
    root = Path(images_root) if images_root else path.parent
    samples = []
    for i, entry in enumerate(doc):
        where = f"{path}: entry {i}"
        if not isinstance(entry, dict) or "path" not in entry or "boxes" not in entry:
            raise TlrError(f"{where} should have 'path' and 'boxes'")
        b = SampleBuilder(root / entry["path"], WIDTH, HEIGHT, {})
        for j, box in enumerate(entry["boxes"] or []):
            bw = f"{where}, box {j}"
            if not isinstance(box, dict) or not {"label", "x_min", "y_min", "x_max", "y_max"} <= set(box):
                raise TlrError(f"{bw} should have label, x_min, y_min, x_max, y_max")
            xyxy = checked_box(*(number(box[k], bw, k) for k in ("x_min", "y_min", "x_max", "y_max")), bw)
            state = state_of(str(box["label"]))
            if state is None:
                raise TlrError(f"{bw}: label {box['label']!r} should start with Red, Yellow, Green or off")
            if box.get("occluded"):
                state = LightState.UNKNOWN
            b.add(xyxy, state, str(box["label"]))
        samples.append(b.build())
    return samples
